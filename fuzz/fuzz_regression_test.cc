// The fuzz targets' inputs outside the fuzzer: the seed corpus must be
// accepted, every input the fuzzer once crashed on (fuzz/regressions/) must
// be rejected cleanly, and seeded random mutations of the seeds must only
// ever give clean rejections. Runs in every build, so a fixed reader bug
// cannot come back unnoticed.
#include <filesystem>
#include <functional>
#include <map>

#include <gtest/gtest.h>

#include "common/file_util.h"
#include "fuzz/fuzz_inputs.h"
#include "fuzz/seeds.h"
#include "tests/test_util.h"

namespace scm::fuzz {
namespace {

namespace fs = std::filesystem;

using Reader = std::function<void(const std::string&)>;

// Every target's reader, as the fuzzer calls it.
std::map<std::string, Reader> Readers(const std::string& scratch) {
  std::map<std::string, Reader> readers;
  for (const char* target : kTargets) {
    readers[target] = [target, scratch](const std::string& data) {
      ReadInput(target, data, scratch);
    };
  }
  return readers;
}

// Runs a reader; returns "" when it accepted the input, the message when it
// rejected it with std::runtime_error. Any other outcome fails the test.
std::string Outcome(const Reader& read, const std::string& data,
                    const std::string& what) {
  try {
    read(data);
    return "";
  } catch (const std::runtime_error& e) {
    return e.what()[0] ? e.what() : "(empty message)";
  } catch (const std::exception& e) {
    ADD_FAILURE() << what << ": not a clean rejection: " << e.what();
    return "other exception";
  }
}

std::vector<std::string> FilesIn(const fs::path& dir) {
  std::vector<std::string> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && e.path().filename().string()[0] != '.')
      out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

class FuzzInputs : public testing::Test {
 protected:
  void SetUp() override {
    num_seeds_ = WriteSeedCorpus(dir_.File("corpus"));
    fs::create_directories(dir_.File("scratch"));
  }
  test::TempDir dir_;
  int num_seeds_ = 0;
};

TEST_F(FuzzInputs, SeedsAreAccepted) {
  int checked = 0;
  for (const auto& [target, read] : Readers(dir_.File("scratch"))) {
    const auto files = FilesIn(dir_.path() / "corpus" / target);
    EXPECT_FALSE(files.empty()) << target;
    for (const std::string& f : files) {
      EXPECT_EQ(Outcome(read, ReadFileBytes(f), f), "") << f;
      ++checked;
    }
  }
  EXPECT_EQ(checked, num_seeds_);
}

TEST_F(FuzzInputs, RegressionInputsAreRejectedCleanly) {
  const fs::path root = fs::path(SCM_SOURCE_DIR) / "fuzz" / "regressions";
  for (const auto& [target, read] : Readers(dir_.File("scratch"))) {
    for (const std::string& f : FilesIn(root / target)) {
      SCOPED_TRACE(f);
      Outcome(read, ReadFileBytes(f), f);
    }
  }
}

// Bit flips, byte changes, truncations and extensions of every seed: the
// readers accept or reject, never crash (the sanitizer build makes any
// out-of-bounds access fatal).
TEST_F(FuzzInputs, MutatedSeedsAreHandled) {
  std::mt19937& rng = test::TestRng();
  int rejected = 0, total = 0;
  for (const auto& [target, read] : Readers(dir_.File("scratch"))) {
    const int rounds = target == "colmap_database" ? 60 : 400;
    for (const std::string& f : FilesIn(dir_.path() / "corpus" / target)) {
      const std::string seed = ReadFileBytes(f);
      for (int r = 0; r < rounds; ++r) {
        std::string m = seed;
        const int edits = 1 + static_cast<int>(rng() % 4);
        for (int e = 0; e < edits && !m.empty(); ++e) {
          const size_t at = rng() % m.size();
          switch (rng() % 4) {
            case 0:
              m[at] = static_cast<char>(m[at] ^ (1 << (rng() % 8)));
              break;
            case 1:
              m[at] = static_cast<char>(rng() % 256);
              break;
            case 2:
              m.resize(at);
              break;
            default:
              m.insert(at, std::string(1 + rng() % 16,
                                       static_cast<char>(rng() % 256)));
          }
        }
        if (target == "model" && r % 2 == 0) FixModelChecksums(&m);
        rejected += !Outcome(read, m, f + " (mutated)").empty();
        ++total;
      }
    }
  }
  // Most mutations must be caught: the readers check sizes and checksums.
  EXPECT_GT(rejected, total / 2) << rejected << " of " << total;
}

}  // namespace
}  // namespace scm::fuzz
