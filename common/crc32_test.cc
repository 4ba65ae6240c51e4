#include "common/crc32.h"

#include <string>

#include <gtest/gtest.h>

namespace scm {
namespace {

TEST(Crc32, KnownValues) {
  // The standard check value of CRC-32 (zlib, PNG, IEEE 802.3).
  const std::string check = "123456789";
  EXPECT_EQ(Crc32(check.data(), check.size()), 0xCBF43926u);
  EXPECT_EQ(Crc32("", 0), 0u);
  const std::string fox = "The quick brown fox jumps over the lazy dog";
  EXPECT_EQ(Crc32(fox.data(), fox.size()), 0x414FA339u);
}

TEST(Crc32, ContinuesOverPieces) {
  const std::string text = "siftcloud model file, section table";
  for (size_t cut = 0; cut <= text.size(); ++cut) {
    const uint32_t first = Crc32(text.data(), cut);
    EXPECT_EQ(Crc32(text.data() + cut, text.size() - cut, first),
              Crc32(text.data(), text.size()))
        << cut;
  }
}

TEST(Crc32, SeesEveryBitFlip) {
  std::string bytes(64, '\0');
  for (size_t i = 0; i < bytes.size(); ++i)
    bytes[i] = static_cast<char>(i * 37);
  const uint32_t good = Crc32(bytes.data(), bytes.size());
  for (size_t i = 0; i < bytes.size(); ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      std::string bad = bytes;
      bad[i] = static_cast<char>(bad[i] ^ (1 << bit));
      EXPECT_NE(Crc32(bad.data(), bad.size()), good) << i << ":" << bit;
    }
  }
}

}  // namespace
}  // namespace scm
