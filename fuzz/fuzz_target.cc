// The libFuzzer entry point of every fuzz target; CMake builds it once per
// target with SCM_FUZZ_TARGET naming the reader (fuzz/seeds.h).
// scripts/fuzz.sh runs them (docs/RELIABILITY.md).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "fuzz/fuzz_inputs.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const char* tmp = std::getenv("TMPDIR");
  try {
    scm::fuzz::ReadInput(SCM_FUZZ_TARGET,
                         std::string(reinterpret_cast<const char*>(data), size),
                         tmp ? tmp : "/tmp");
  } catch (const std::runtime_error&) {
    // A clear rejection: the expected outcome for most inputs.
  }
  return 0;
}
