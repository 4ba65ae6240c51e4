#include "builder/colmap_database.h"

#include <gtest/gtest.h>

#include "builder/colmap_runner.h"
#include "common/features.h"
#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

TEST(ColmapDatabase, RoundTrip) {
  test::TempDir dir;
  const std::string path = dir.File("database.db");
  std::vector<Keypoint> keypoints(3);
  for (int i = 0; i < 3; ++i) {
    keypoints[i].x = 10.25f * i;
    keypoints[i].y = 5.5f + i;
    keypoints[i].scale = 1.5f + i;
    keypoints[i].orientation = 0.25f * i;
  }
  DescriptorMatrix descriptors(3, 128);
  for (int i = 0; i < descriptors.size(); ++i) descriptors.data()[i] = i % 251;
  {
    ColmapDatabase db(path);
    db.BeginTransaction();
    ColmapCameraRow cam;
    cam.model = static_cast<int>(ColmapCameraModel::kPinhole);
    cam.width = 640;
    cam.height = 480;
    cam.params = {600, 601, 320, 240};
    cam.prior_focal_length = true;
    const int64_t camera_id = db.AddCamera(cam);
    EXPECT_EQ(camera_id, 1);
    EXPECT_EQ(db.AddImage("a.png", camera_id), 1);
    EXPECT_EQ(db.AddImage("b.png", camera_id), 2);
    db.WriteKeypoints(1, keypoints);
    db.WriteDescriptors(1, descriptors);
    db.WriteMatches(2, 1, {{0, 2}, {1, 0}});
    db.Commit();
    EXPECT_THROW(db.AddImage("a.png", camera_id),
                 std::runtime_error);  // UNIQUE
    cam.params.pop_back();
    EXPECT_THROW(db.AddCamera(cam), std::runtime_error);
  }
  ColmapDatabase db(path);
  const auto cameras = db.ReadCameras();
  ASSERT_EQ(cameras.size(), 1u);
  EXPECT_EQ(cameras[0].params[1], 601);
  EXPECT_TRUE(cameras[0].prior_focal_length);
  const auto images = db.ReadImages();
  ASSERT_EQ(images.size(), 2u);
  EXPECT_EQ(images[1].name, "b.png");
  const auto kp = db.ReadKeypoints(1);
  ASSERT_EQ(kp.size(), 3u);
  EXPECT_FLOAT_EQ(kp[2].x, 20.5f);
  EXPECT_FLOAT_EQ(kp[2].y, 7.5f);
  EXPECT_FLOAT_EQ(kp[2].scale, 3.5f);
  EXPECT_TRUE(db.ReadDescriptors(1) == descriptors);
  EXPECT_EQ(db.ReadDescriptors(2).rows(), 0);
  // Matches come back in the orientation asked for.
  const FeatureMatches m21 = db.ReadMatches(2, 1);
  ASSERT_EQ(m21.size(), 2u);
  EXPECT_EQ(m21[0], std::make_pair(0u, 2u));
  const FeatureMatches m12 = db.ReadMatches(1, 2);
  EXPECT_EQ(m12[0], std::make_pair(2u, 0u));
  EXPECT_EQ(db.NumRows("images"), 2);
  // Clearing the matches (before matching again) keeps everything else.
  ColmapDatabase(path).ClearMatches();
  EXPECT_EQ(db.NumRows("matches"), 0);
  EXPECT_EQ(db.NumRows("two_view_geometries"), 0);
  EXPECT_EQ(db.ReadKeypoints(1).size(), 3u);
  const std::pair<int64_t, int64_t> expected(3, 7);
  EXPECT_EQ(ColmapPairFromId(ColmapPairId(7, 3)), expected);
}

TEST(ColmapDatabase, ErrorsNameTheFile) {
  test::TempDir dir;
  const std::string path = dir.File("no/such/folder/database.db");
  try {
    ColmapDatabase db(path);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
}

// The real colmap program accepts the project's database: its matcher reads
// our cameras, images, keypoints and descriptors and writes verified
// geometry that our reader reads back.
TEST(ColmapDatabase, AcceptedByColmap) {
  test::TempDir dir;
  synth::TurntableOptions options;
  options.num_views = 12;
  options.textured_background = false;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderTurntable(options, &images);
  const std::string path = dir.File("database.db");
  {
    ColmapDatabase db(path);
    ColmapCameraRow cam;
    cam.model = static_cast<int>(ColmapCameraModel::kPinhole);
    cam.width = 640;
    cam.height = 480;
    cam.params = {600, 600, 320, 240};
    const int64_t camera_id = db.AddCamera(cam);
    FeatureOptions fo;
    fo.max_num_features = 1500;
    for (int i = 0; i < 2; ++i) {
      const int64_t id = db.AddImage(scene.images[i].file, camera_id);
      const FeatureSet f = ExtractFeatures(images[i], fo);
      db.WriteKeypoints(id, f.keypoints);
      db.WriteDescriptors(id, f.descriptors);
    }
  }
  const ColmapRunner colmap;
  colmap.Run("exhaustive_matcher",
             {"--database_path", path, "--SiftMatching.use_gpu", "0"},
             dir.File("colmap.log"));
  ColmapDatabase db(path);
  const auto geometries = db.ReadTwoViewGeometries();
  ASSERT_EQ(geometries.size(), 1u);
  EXPECT_EQ(geometries.begin()->first, ColmapPairId(1, 2));
  EXPECT_GT(geometries.begin()->second.size(), 50u);
  EXPECT_GT(db.ReadMatches(1, 2).size(), geometries.begin()->second.size() / 2);
}

}  // namespace
}  // namespace scm
