#include "builder/colmap_model.h"

#include <cstring>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "builder/colmap_runner.h"
#include "common/file_util.h"
#include "tests/test_util.h"

namespace scm {
namespace {

// A small text model, converted to COLMAP's binary format by the pinned
// `colmap model_converter`: the reader must read back what was written.
class ColmapModelFixture : public testing::Test {
 protected:
  void SetUp() override {
    const std::string txt = dir_.File("txt"), bin = dir_.File("bin");
    std::filesystem::create_directories(txt);
    std::filesystem::create_directories(bin);
    std::ofstream(txt + "/cameras.txt")
        << "# cameras\n"
        << "1 PINHOLE 640 480 600 601 320.5 240.5\n"
        << "2 SIMPLE_RADIAL 800 600 700 400 300 -0.05\n";
    std::ofstream(txt + "/images.txt")
        << "# images\n"
        << "1 1 0 0 0 0.1 0.2 3 1 a.png\n"
        << "10.5 20.5 7 30.5 40.5 -1\n"
        << "2 0.7071067811865476 0 0.7071067811865476 0 -1 0 4 2 b.png\n"
        << "50.5 60.5 7\n";
    std::ofstream(txt + "/points3D.txt")
        << "# points\n"
        << "7 0.5 -0.25 2.0 10 20 30 0.75 1 0 2 0\n";
    const ColmapRunner colmap;
    colmap.Run(
        "model_converter",
        {"--input_path", txt, "--output_path", bin, "--output_type", "BIN"},
        dir_.File("log.txt"));
    bin_ = bin;
  }
  test::TempDir dir_;
  std::string bin_;
};

TEST_F(ColmapModelFixture, ReadsWhatColmapWrote) {
  const SfmModel m = ReadColmapBinaryModel(bin_);
  ASSERT_EQ(m.cameras.size(), 2u);
  EXPECT_EQ(m.cameras.at(1).model, 1);
  EXPECT_EQ(m.cameras.at(1).params[1], 601);
  const CameraIntrinsics k = ToIntrinsics(m.cameras.at(1));
  EXPECT_DOUBLE_EQ(k.cx, 320.0);  // COLMAP's +0.5 convention removed.
  EXPECT_DOUBLE_EQ(k.fy, 601);
  const CameraIntrinsics r = ToIntrinsics(m.cameras.at(2));
  EXPECT_DOUBLE_EQ(r.distortion[0], -0.05);
  EXPECT_DOUBLE_EQ(r.fx, 700);
  ASSERT_EQ(m.images.size(), 2u);
  const SfmImage& a = m.images.at(1);
  EXPECT_EQ(a.name, "a.png");
  EXPECT_LT(
      (a.cam_from_world.translation - Eigen::Vector3d(0.1, 0.2, 3)).norm(),
      1e-12);
  ASSERT_EQ(a.points2D.size(), 2u);
  EXPECT_DOUBLE_EQ(a.points2D[0].x(), 10.0);  // Pixel convention converted.
  EXPECT_EQ(a.point3D_ids[0], 7);
  EXPECT_EQ(a.point3D_ids[1], -1);
  EXPECT_NEAR(RotationAngleDeg(m.images.at(2).cam_from_world.rotation), 90,
              1e-9);
  ASSERT_EQ(m.points.size(), 1u);
  const SfmPoint& p = m.points.at(7);
  EXPECT_LT((p.xyz - Eigen::Vector3d(0.5, -0.25, 2)).norm(), 1e-12);
  EXPECT_EQ(p.rgb[2], 30);
  EXPECT_DOUBLE_EQ(p.error, 0.75);
  ASSERT_EQ(p.track.size(), 2u);
  EXPECT_EQ(p.track[1].image_id, 2);
  EXPECT_DOUBLE_EQ(m.MeanTrackLength(), 2.0);
}

TEST_F(ColmapModelFixture, RejectsEveryTruncation) {
  const std::string cams = ReadFileBytes(bin_ + "/cameras.bin");
  const std::string ims = ReadFileBytes(bin_ + "/images.bin");
  const std::string pts = ReadFileBytes(bin_ + "/points3D.bin");
  for (size_t n = 0; n < cams.size(); ++n) {
    EXPECT_THROW(ParseColmapBinaryModel(cams.substr(0, n), ims, pts, "m"),
                 std::runtime_error);
  }
  for (size_t n = 0; n < ims.size(); ++n) {
    EXPECT_THROW(ParseColmapBinaryModel(cams, ims.substr(0, n), pts, "m"),
                 std::runtime_error);
  }
  for (size_t n = 0; n < pts.size(); ++n) {
    EXPECT_THROW(ParseColmapBinaryModel(cams, ims, pts.substr(0, n), "m"),
                 std::runtime_error);
  }
  // A huge count cannot make the reader allocate: it is checked against
  // the bytes left.
  std::string huge = pts;
  const uint64_t n = uint64_t{1} << 60;
  std::memcpy(&huge[0], &n, 8);
  try {
    ParseColmapBinaryModel(cams, ims, huge, "m");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("m/points3D.bin"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(ReadColmapBinaryModel(dir_.File("txt")), std::runtime_error);
}

TEST(ColmapCamerasText, ParsesEveryModelAndConvertsThePixelConvention) {
  const std::string text =
      "# Camera list with one line of data per camera:\n"
      "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
      "1 PINHOLE 640 480 600 610 320 240\n"
      "\n"
      "2 SIMPLE_RADIAL 800 600 1441.6 400 300 -0.05\n"
      "3 OPENCV 800 600 1400 1410 400 300 -0.1 0.01 0.001 0.002\n";
  const std::vector<SfmCamera> cams = ParseColmapCamerasText(text, "c.txt");
  ASSERT_EQ(cams.size(), 3u);
  const CameraIntrinsics a = ToIntrinsics(cams[0]);
  EXPECT_EQ(a.width, 640);
  EXPECT_EQ(a.fx, 600);
  EXPECT_EQ(a.fy, 610);
  EXPECT_EQ(a.cx, 319.5);  // COLMAP's origin is the pixel's corner.
  EXPECT_EQ(a.cy, 239.5);
  const CameraIntrinsics b = ToIntrinsics(cams[1]);
  EXPECT_EQ(b.fy, 1441.6);
  EXPECT_EQ(b.distortion[0], -0.05);
  const CameraIntrinsics c = ToIntrinsics(cams[2]);
  EXPECT_EQ(c.distortion[3], 0.002);
}

TEST(ColmapCamerasText, ErrorsNameTheLine) {
  for (const auto& [text, fragment] :
       std::vector<std::pair<std::string, std::string>>{
           {"1 PINHOLE 640 480 600 600 320\n", "c.txt:1: PINHOLE has 4"},
           {"# c\n1 FISHEYE 640 480 600 320 240\n", "c.txt:2: camera model"},
           {"1 PINHOLE 640 -480 600 600 320 240\n", "c.txt:1: expected"},
           {"1 PINHOLE 640 480 600 nan 320 240\n", "c.txt:1: a parameter"},
           {"1 PINHOLE 640 480 600 600 320 x\n", "c.txt:1: a parameter"},
           {"# nothing\n", "c.txt: no cameras"}}) {
    try {
      ParseColmapCamerasText(text, "c.txt");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
          << e.what();
    }
  }
}

}  // namespace
}  // namespace scm
