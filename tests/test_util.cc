#include "tests/test_util.h"

#include <unistd.h>

namespace scm::test {

std::mt19937& TestRng() {
  static std::mt19937 rng(kTestSeed);
  return rng;
}

TempDir::TempDir() {
  std::string pattern =
      (std::filesystem::temp_directory_path() / "scm_test_XXXXXX").string();
  if (::mkdtemp(pattern.data()) == nullptr) {
    throw std::runtime_error("cannot create a temporary folder");
  }
  path_ = pattern;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

}  // namespace scm::test
