#include "builder/sfm.h"

#include <algorithm>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

TEST(SelectPairs, ExhaustiveAndSequential) {
  SfmOptions options;
  options.workspace = "unused";
  EXPECT_EQ(SelectPairs(10, options).size(), 45u);
  options.pairs = PairSelection::kSequential;
  options.sequential_overlap = 3;
  const auto pairs = SelectPairs(10, options);
  EXPECT_EQ(pairs.size(), 30u);
  // The ring closes.
  EXPECT_NE(std::find(pairs.begin(), pairs.end(), std::make_pair(0, 9)),
            pairs.end());
  EXPECT_EQ(std::find(pairs.begin(), pairs.end(), std::make_pair(0, 5)),
            pairs.end());
}

}  // namespace
}  // namespace scm
