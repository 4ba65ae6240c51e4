#include "tests/synth/scene.h"

#include <algorithm>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/camera.h"
#include "tests/test_util.h"

namespace scm::synth {
namespace {

// Projecting the ground-truth pose puts the object's bounding corners on
// the rendered silhouette: the silhouette is their projected convex hull
// within 1 px (for unoccluded boxes wholly in view).
void ExpectPoseMatchesMask(const Scene& scene, const ImageTruth& truth) {
  std::vector<Eigen::Vector2d> projected;
  for (const auto& c : scene.object_corners) {
    projected.push_back(scene.camera.ProjectIdeal(truth.cam_from_object * c));
  }
  const SilhouetteAgreement a =
      CompareMaskWithHull(truth.object_mask, projected);
  EXPECT_GT(a.mask_pixels, 500) << truth.file;
  EXPECT_LE(a.max_outside_px, 1.0) << truth.file;
  EXPECT_LE(a.max_missing_px, 1.0) << truth.file;
}

TEST(RenderTurntable, Nominal) {
  TurntableOptions options;
  options.num_views = 12;
  options.elevations_deg = {20, 45};
  std::vector<cv::Mat> images;
  const Scene scene = RenderTurntable(options, &images);
  ASSERT_EQ(images.size(), 24u);
  ASSERT_EQ(scene.images.size(), 24u);
  for (const ImageTruth& t : scene.images) {
    ExpectPoseMatchesMask(scene, t);
    EXPECT_DOUBLE_EQ(t.occluded_fraction, 0.0);
    // The camera is at the stated distance from the object centre.
    const Eigen::Vector3d centre = t.cam_from_object.SourceCentreOfTarget();
    EXPECT_NEAR((centre - Eigen::Vector3d(0, 0, 80)).norm(), options.distance,
                1e-6);
  }
  // Consecutive views: the object turns by 30 degrees.
  EXPECT_NEAR(RotationAngleDeg(scene.images[0].cam_from_object.rotation,
                               scene.images[1].cam_from_object.rotation),
              30.0, 1e-9);
}

TEST(RenderTurntable, StaticBackgroundDoesNotMove) {
  TurntableOptions options;
  options.num_views = 4;
  options.render.light_jitter_deg = 0;
  options.render.gain_jitter = 0;
  options.render.shading_jitter = 0;
  std::vector<cv::Mat> images;
  const Scene scene = RenderTurntable(options, &images);
  // The top-left corner sees only the room: identical up to noise across
  // views, while the object region changes.
  const cv::Rect room(0, 0, 120, 80);
  cv::Mat a, b;
  cv::cvtColor(images[0](room), a, cv::COLOR_BGR2GRAY);
  cv::cvtColor(images[2](room), b, cv::COLOR_BGR2GRAY);
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  EXPECT_LT(cv::mean(diff)[0], 4.0);
  cv::Scalar mean, stddev;
  cv::meanStdDev(a, mean, stddev);
  EXPECT_GT(stddev[0], 15.0) << "the room should be textured";
  const cv::Rect middle(280, 180, 80, 80);
  cv::absdiff(images[0](middle), images[2](middle), diff);
  EXPECT_GT(cv::mean(diff)[0], 10.0);
}

TEST(RenderTurntable, Deterministic) {
  TurntableOptions options;
  options.num_views = 3;
  std::vector<cv::Mat> a, b, c;
  RenderTurntable(options, &a);
  RenderTurntable(options, &b);
  options.seed = 2;
  RenderTurntable(options, &c);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(cv::norm(a[i], b[i], cv::NORM_INF), 0);
    EXPECT_GT(cv::norm(a[i], c[i], cv::NORM_INF), 0);
  }
}

TEST(RenderWalkaround, RingOfCameras) {
  WalkaroundOptions options;
  options.num_views = 8;
  options.elevations_deg = {30};
  options.object.shape = "cylinder";
  options.object.dimensions = {100, 100, 150};
  std::vector<cv::Mat> images;
  const Scene scene = RenderWalkaround(options, &images);
  ASSERT_EQ(images.size(), 8u);
  for (const ImageTruth& t : scene.images) {
    const Eigen::Vector3d centre = t.cam_from_object.SourceCentreOfTarget();
    EXPECT_NEAR(centre.z() - 75, options.distance * std::sin(M_PI / 6), 1e-6);
    EXPECT_GT(t.visible_pixels, 2000);
  }
}

TEST(RenderTestFrames, OcclusionMatchesRequest) {
  TestFramesOptions options;
  options.num_frames = 12;
  options.num_negatives = 3;
  options.occlusions = {0.0, 0.2, 0.4, 0.6, 0.8, 0.1};
  std::vector<cv::Mat> images;
  const Scene scene = RenderTestFrames(options, &images);
  ASSERT_EQ(images.size(), 15u);
  for (int i = 0; i < 12; ++i) {
    const ImageTruth& t = scene.images[i];
    ASSERT_TRUE(t.object_present);
    EXPECT_NEAR(t.occluded_fraction, t.requested_occlusion, 0.02) << t.file;
    EXPECT_NEAR(t.visible_fraction + t.occluded_fraction, 1.0, 1e-12);
    if (t.requested_occlusion == 0.0) ExpectPoseMatchesMask(scene, t);
    EXPECT_EQ(images[i].size(), cv::Size(640, 480));
  }
  for (int i = 12; i < 15; ++i) {
    EXPECT_FALSE(scene.images[i].object_present);
    EXPECT_EQ(cv::countNonZero(scene.images[i].object_mask), 0);
  }
}

TEST(WriteScene, FilesAndJson) {
  test::TempDir dir;
  TestFramesOptions options;
  options.num_frames = 2;
  options.num_negatives = 1;
  options.occlusions = {0.3};
  options.object.texture_seed = 9;
  std::vector<cv::Mat> images;
  const Scene scene = RenderTestFrames(options, &images);
  WriteScene(dir.path().string(), scene, images, /*write_masks=*/true);
  const cv::Mat read = cv::imread(dir.File("frame_0000.png"), cv::IMREAD_COLOR);
  ASSERT_FALSE(read.empty());
  EXPECT_EQ(cv::norm(read, images[0], cv::NORM_INF), 0);
  const cv::Mat mask =
      cv::imread(dir.File("masks/frame_0000.png.png"), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(mask.empty());
  EXPECT_EQ(cv::countNonZero(mask), scene.images[0].visible_pixels);

  const CameraIntrinsics camera = ReadCalibration(dir.File("camera.yaml"));
  EXPECT_DOUBLE_EQ(camera.fx, 600);
  EXPECT_DOUBLE_EQ(camera.cx, 319.5);

  std::ifstream in(dir.File("scene.json"));
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["layout"], "frames");
  EXPECT_EQ(j["seed"], 1);
  EXPECT_EQ(j["object"]["texture_seed"], 9);
  EXPECT_EQ(j["object"]["bounds_corners"].size(), 8u);
  ASSERT_EQ(j["images"].size(), 3u);
  const auto& e = j["images"][0];
  EXPECT_EQ(e["file"], "frame_0000.png");
  EXPECT_NEAR(e["occluded_fraction"].get<double>(), 0.3, 0.02);
  const auto r = e["cam_from_object"]["R"].get<std::vector<double>>();
  const auto t = e["cam_from_object"]["t"].get<std::vector<double>>();
  ASSERT_EQ(r.size(), 9u);
  const Eigen::Matrix3d rm = scene.images[0].cam_from_object.RotationMatrix();
  EXPECT_NEAR(r[1], rm(0, 1), 1e-12);
  EXPECT_NEAR(r[5], rm(1, 2), 1e-12);
  EXPECT_NEAR(t[2], scene.images[0].cam_from_object.translation.z(), 1e-9);
  EXPECT_FALSE(j["images"][2]["object_present"].get<bool>());
}

TEST(Options, RejectBadValues) {
  TurntableOptions tt;
  tt.num_views = 0;
  std::vector<cv::Mat> images;
  EXPECT_THROW(RenderTurntable(tt, &images), std::invalid_argument);
  TestFramesOptions fr;
  fr.occlusions = {1.5};
  EXPECT_THROW(RenderTestFrames(fr, &images), std::invalid_argument);
  ObjectSpec spec;
  spec.shape = "torus";
  EXPECT_THROW(spec.Check(), std::invalid_argument);
}

// The rendered board is where its truth says: corners found by the board
// detector lie on the projections of object_from_board's corners.
void ExpectBoardWhereTruthSays(const Scene& scene,
                               const std::vector<cv::Mat>& images,
                               int min_corners) {
  ASSERT_TRUE(scene.board.has_value());
  const BoardSpec& spec = scene.board->spec;
  const Rigid3d object_from_board = scene.board->ObjectFromBoard();
  // Chessboard corners and marker centres, separately.
  std::vector<double> errors[2];
  for (size_t i = 0; i < images.size(); ++i) {
    const BoardDetection d = DetectBoard(images[i], spec);
    EXPECT_GE(static_cast<int>(d.corners.size()), min_corners)
        << scene.images[i].file;
    // The board's pose from this one view.
    const std::optional<Rigid3d> pose = EstimateBoardPose(d, scene.camera);
    ASSERT_TRUE(pose.has_value()) << scene.images[i].file;
    EXPECT_THAT(*pose, test::PoseNear(
                           scene.images[i].cam_from_object * object_from_board,
                           0.5, 2.0))
        << scene.images[i].file;
    for (const BoardCorner& c : d.corners) {
      const Eigen::Vector3d in_cam =
          scene.images[i].cam_from_object * (object_from_board * c.board);
      errors[c.id < spec.NumCorners() ? 0 : 1].push_back(
          (scene.camera.ProjectIdeal(in_cam) - c.pixel).norm());
    }
  }
  const double max_median[2] = {0.1, 0.2}, max_p90[2] = {0.25, 0.5};
  for (int k = 0; k < 2; ++k) {
    ASSERT_GE(errors[k].size(), 20u) << k;
    std::sort(errors[k].begin(), errors[k].end());
    EXPECT_LT(errors[k][errors[k].size() / 2], max_median[k]) << k;
    EXPECT_LT(errors[k][errors[k].size() * 9 / 10], max_p90[k]) << k;
  }
}

BoardPlacement TestBoard() {
  BoardPlacement board;
  board.offset_mm = {15, -10};
  board.yaw_deg = 10;
  return board;
}

TEST(RenderTurntable, BoardOnTheTurntableIsWhereTruthSays) {
  TurntableOptions options;
  options.num_views = 6;
  options.elevations_deg = {30};
  options.board = TestBoard();
  std::vector<cv::Mat> images;
  const Scene scene = RenderTurntable(options, &images);
  ExpectBoardWhereTruthSays(scene, images, 6);
  // Recorded in scene.json, and the object still sits on the board.
  const nlohmann::json j = scene.ToJson();
  EXPECT_EQ(j["board"]["squares_x"], 8);
  EXPECT_EQ(j["board"]["yaw_deg"], 10.0);
  for (const ImageTruth& t : scene.images) ExpectPoseMatchesMask(scene, t);
}

TEST(RenderWalkaround, BoardOnTheTableIsWhereTruthSays) {
  WalkaroundOptions options;
  options.num_views = 6;
  options.elevations_deg = {35};
  options.board = TestBoard();
  std::vector<cv::Mat> images;
  const Scene scene = RenderWalkaround(options, &images);
  ExpectBoardWhereTruthSays(scene, images, 6);
}

MultiFramesOptions TwoObjects() {
  MultiFramesOptions options;
  ObjectSpec box;  // The default box, id 1.
  ObjectSpec small_box;
  small_box.dimensions = {70, 60, 100};
  small_box.texture_seed = 9;
  small_box.id = 2;
  small_box.name = "small_box";
  options.objects = {box, small_box};
  options.num_frames = 9;  // Every count of 0..2 copies of each.
  return options;
}

TEST(RenderMultiFrames, CopiesWhereTruthSays) {
  const MultiFramesOptions options = TwoObjects();
  std::vector<cv::Mat> images;
  const Scene scene = RenderMultiFrames(options, &images);
  ASSERT_EQ(images.size(), 9u);
  ASSERT_EQ(scene.objects.size(), 2u);
  int checked = 0;
  for (int i = 0; i < 9; ++i) {
    const ImageTruth& t = scene.images[i];
    // Frame i shows i % 3 copies of object 1 and i / 3 of object 2.
    int count[3] = {0, 0, 0};
    for (const InstanceTruth& c : t.instances) ++count[c.object_id];
    EXPECT_EQ(count[1], i % 3) << t.file;
    EXPECT_EQ(count[2], i / 3) << t.file;
    EXPECT_EQ(t.object_present, i > 0);
    for (size_t k = 0; k < t.instances.size(); ++k) {
      const InstanceTruth& c = t.instances[k];
      EXPECT_GT(c.silhouette_pixels, 500) << t.file;
      EXPECT_LE(c.visible_pixels, c.silhouette_pixels) << t.file;
      EXPECT_GE(c.occluded_fraction, 0) << t.file;
      // Every copy stands upright on the table: its z axis is the same as
      // the first copy's.
      const Eigen::Vector3d up =
          c.cam_from_object.rotation * Eigen::Vector3d::UnitZ();
      EXPECT_GT(up.dot(t.instances[0].cam_from_object.rotation *
                       Eigen::Vector3d::UnitZ()),
                1 - 1e-9);
      if (c.occluded_fraction > 0) continue;
      // An unhidden copy's pixels are its projected bounds' hull.
      cv::Mat mask;
      cv::compare(t.object_mask, cv::Scalar(static_cast<double>(k + 1)), mask,
                  cv::CMP_EQ);
      std::vector<Eigen::Vector2d> projected;
      for (const auto& corner : scene.objects[c.object_id - 1].corners)
        projected.push_back(
            scene.camera.ProjectIdeal(c.cam_from_object * corner));
      const SilhouetteAgreement a = CompareMaskWithHull(mask, projected);
      EXPECT_EQ(a.mask_pixels, c.visible_pixels) << t.file;
      EXPECT_LE(a.max_outside_px, 1.0) << t.file;
      EXPECT_LE(a.max_missing_px, 1.0) << t.file;
      ++checked;
    }
  }
  EXPECT_GE(checked, 12);
}

TEST(RenderMultiFrames, JsonAndObjectRoundTrip) {
  test::TempDir tmp;
  const std::string dir = tmp.path().string();
  TurntableOptions tt;
  tt.num_views = 3;
  tt.object.texture_seed = 5;
  tt.object.dimensions = {100, 80, 120};
  std::vector<cv::Mat> images;
  WriteScene(dir + "/train", RenderTurntable(tt, &images), images, false);
  const ObjectSpec read = ReadSceneObject(dir + "/train/scene.json");
  EXPECT_EQ(read.shape, tt.object.shape);
  EXPECT_EQ(read.texture_seed, 5u);
  EXPECT_EQ(read.dimensions, tt.object.dimensions);

  MultiFramesOptions options = TwoObjects();
  options.num_frames = 4;
  images.clear();
  WriteScene(dir + "/multi", RenderMultiFrames(options, &images), images,
             false);
  std::ifstream in(dir + "/multi/scene.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("layout"), "multi");
  EXPECT_FALSE(j.contains("object"));
  ASSERT_EQ(j.at("objects").size(), 2u);
  EXPECT_EQ(j.at("objects")[1].at("name"), "small_box");
  // Frame 3: no copy of object 1, one of object 2.
  ASSERT_EQ(j.at("images")[3].at("instances").size(), 1u);
  EXPECT_EQ(j.at("images")[3].at("instances")[0].at("object_id"), 2);
  EXPECT_THROW(ReadSceneObject(dir + "/multi/scene.json"), std::runtime_error);
}

TEST(RenderMultiFrames, RejectsBadOptions) {
  std::vector<cv::Mat> images;
  MultiFramesOptions options = TwoObjects();
  options.objects[1].id = 1;
  EXPECT_THROW(RenderMultiFrames(options, &images), std::invalid_argument);
  options = TwoObjects();
  options.objects.clear();
  EXPECT_THROW(RenderMultiFrames(options, &images), std::invalid_argument);
  options = TwoObjects();
  options.max_instances = 0;
  EXPECT_THROW(RenderMultiFrames(options, &images), std::invalid_argument);
  // Too many copies to fit at this distance: a clear error.
  options = TwoObjects();
  options.max_instances = 4;
  options.num_frames = 25;
  options.min_distance = options.max_distance = 300;
  EXPECT_THROW(RenderMultiFrames(options, &images), std::runtime_error);
}

}  // namespace
}  // namespace scm::synth
