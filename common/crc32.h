#pragma once

#include <cstddef>
#include <cstdint>

namespace scm {

// CRC-32 (IEEE 802.3 polynomial, reflected, as zlib and PNG compute it).
// Pass a previous result as `crc` to continue over more bytes.
uint32_t Crc32(const void* data, size_t size, uint32_t crc = 0);

}  // namespace scm
