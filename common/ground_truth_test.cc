#include "common/ground_truth.h"

#include <fstream>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

TEST(ReadCamsTxt, Nominal) {
  test::TempDir dir;
  std::ofstream(dir.File("cams.txt"))
      << "# name fx fy cx cy r11 r12 r13 r21 r22 r23 r31 r32 r33 t1 t2 t3\n"
      << "# x_cam = R * X_world + t ; world units: mm (benchmark)\n"
      << "a.png 500 501 320 240 1 0 0 0 1 0 0 0 1 1 2 3\n"
      << "b.png 500 501 320 240 0 -1 0 1 0 0 0 0 1 0 0 5\n";
  const GroundTruthCameras c = ReadCamsTxt(dir.File("cams.txt"));
  EXPECT_EQ(c.units, "mm");
  ASSERT_EQ(c.cameras.size(), 2u);
  EXPECT_EQ(c.cameras[0].fy, 501);
  ASSERT_NE(c.Find("b.png"), nullptr);
  EXPECT_NEAR(RotationAngleDeg(c.Find("b.png")->cam_from_world.rotation), 90,
              1e-9);
  EXPECT_EQ(c.Find("c.png"), nullptr);
}

TEST(ReadCamsTxt, Errors) {
  test::TempDir dir;
  std::ofstream(dir.File("short.txt")) << "a.png 1 2 3\n";
  try {
    ReadCamsTxt(dir.File("short.txt"));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("short.txt:1"), std::string::npos);
  }
  std::ofstream(dir.File("notrot.txt"))
      << "a.png 1 1 1 1 2 0 0 0 1 0 0 0 1 0 0 0\n";
  EXPECT_THROW(ReadCamsTxt(dir.File("notrot.txt")), std::runtime_error);
  EXPECT_THROW(ReadCamsTxt(dir.File("none.txt")), std::runtime_error);
}

// The shared datasets parse.
TEST(ReadCamsTxt, SharedDatasets) {
  for (const char* name :
       {"squirrel_turntable", "dtu_scan37", "temple_sparse_ring"}) {
    const std::string path =
        std::string("../shared/data/") + name + "/cams.txt";
    if (!std::ifstream(path)) GTEST_SKIP() << path << " not present";
    const GroundTruthCameras c = ReadCamsTxt(path);
    EXPECT_GE(c.cameras.size(), 16u) << name;
  }
}

}  // namespace
}  // namespace scm
