// libFuzzer target: scripts/fuzz.sh runs it (docs/RELIABILITY.md).
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "fuzz/fuzz_inputs.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    scm::fuzz::ReadModelInput(
        std::string(reinterpret_cast<const char*>(data), size));
  } catch (const std::runtime_error&) {
    // A clear rejection: the expected outcome for most inputs.
  }
  return 0;
}
