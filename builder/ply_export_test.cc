#include "builder/ply_export.h"

#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/file_util.h"
#include "tests/test_util.h"

namespace scm {
namespace {

ObjectModel ThreePoints(const std::string& name) {
  ObjectModel m;
  m.name = name;
  m.units = "mm";
  m.points = {{1.5f, -2, 3}, {0, 0, 0}, {10, 20, 30}};
  for (int i = 0; i < 3; ++i) {
    PointStats s;
    s.rgb = {static_cast<uint8_t>(10 * i), 128, 255};
    m.stats.push_back(s);
  }
  ModelView a, b, c;
  a.point_index = 0;
  a.direction = {0, 0, 1};
  b.point_index = 0;  // A second view of point 0: not its normal.
  b.direction = {1, 0, 0};
  c.point_index = 2;
  c.direction = {0, 1, 0};
  m.views = {a, b, c};  // Point 1 has no view.
  return m;
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

TEST(WritePly, HeaderAndVertices) {
  test::TempDir dir;
  WritePly(dir.File("m.ply"), ThreePoints("mug"));
  const std::vector<std::string> lines =
      Lines(ReadFileBytes(dir.File("m.ply")));
  ASSERT_EQ(lines.size(), 14u + 3u);
  EXPECT_EQ(lines[0], "ply");
  EXPECT_EQ(lines[1], "format ascii 1.0");
  EXPECT_EQ(lines[3], "element vertex 3");
  EXPECT_EQ(lines[13], "end_header");
  // x y z, red green blue, the first view vector as the normal.
  EXPECT_EQ(lines[14], "1.5 -2 3 0 128 255 0 0 1");
  EXPECT_EQ(lines[15], "0 0 0 10 128 255 0 0 0");
  EXPECT_EQ(lines[16], "10 20 30 20 128 255 0 1 0");
}

TEST(WritePly, NameCannotBreakTheHeader) {
  test::TempDir dir;
  WritePly(dir.File("m.ply"), ThreePoints("evil\nend_header\r\n1 2 3"));
  const std::vector<std::string> lines =
      Lines(ReadFileBytes(dir.File("m.ply")));
  ASSERT_EQ(lines.size(), 14u + 3u);
  EXPECT_EQ(lines[2].rfind("comment ", 0), 0u) << lines[2];
  EXPECT_EQ(lines[3], "element vertex 3");
  EXPECT_EQ(lines[13], "end_header");
}

}  // namespace
}  // namespace scm
