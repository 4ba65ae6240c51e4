// The test main: seeds every random number generator before each test, so
// each test is reproducible on its own and independent of test order.
#include <cstdlib>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "common/image_io.h"
#include "tests/test_util.h"

namespace {

class SeedEveryTest : public testing::EmptyTestEventListener {
 public:
  void OnTestStart(const testing::TestInfo& /*info*/) override {
    std::srand(scm::test::kTestSeed);
    cv::theRNG().state = scm::test::kTestSeed;
    scm::test::TestRng().seed(scm::test::kTestSeed);
  }
};

}  // namespace

int main(int argc, char** argv) {
  // As the tools do at their start: OpenCV's decoder limit is the project's.
  scm::SetDecoderPixelLimit();
  testing::InitGoogleTest(&argc, argv);
  testing::UnitTest::GetInstance()->listeners().Append(new SeedEveryTest);
  return RUN_ALL_TESTS();
}
