#include "common/strings.h"

#include <cstdio>
#include <string>

#include <gtest/gtest.h>

namespace scm {
namespace {

TEST(Format, Nominal) {
  EXPECT_EQ(Format("%s has %d points, residual %.3f mm", "board", 42, 0.12345),
            "board has 42 points, residual 0.123 mm");
}

TEST(Format, LongResultIsNotTruncated) {
  const std::string long_text(1500, 'x');
  const std::string out = Format("[%s] %d", long_text.c_str(), 7);
  EXPECT_EQ(out.size(), 1500u + 4);
  EXPECT_EQ(out, "[" + long_text + "] 7");
}

TEST(Format, EmptyResult) {
  EXPECT_EQ(Format("%s", ""), "");
  EXPECT_TRUE(Format("%.0s", "hidden").empty());
}

TEST(Format, MatchesSnprintfForNumbers) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6g,%.9f,%zu,%6.1f%%", 1.0 / 3, -2.5,
                static_cast<size_t>(12), 99.95);
  EXPECT_EQ(Format("%.6g,%.9f,%zu,%6.1f%%", 1.0 / 3, -2.5,
                   static_cast<size_t>(12), 99.95),
            buf);
}

}  // namespace
}  // namespace scm
