// libFuzzer target: scripts/fuzz.sh runs it (docs/RELIABILITY.md).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "fuzz/fuzz_inputs.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const char* tmp = std::getenv("TMPDIR");
  try {
    scm::fuzz::ReadColmapDatabaseInput(
        std::string(reinterpret_cast<const char*>(data), size),
        tmp ? tmp : "/tmp");
  } catch (const std::runtime_error&) {
    // A clear rejection: the expected outcome for most inputs.
  }
  return 0;
}
