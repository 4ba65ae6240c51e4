// Metric scale and object frame from a ChArUco board, end to end and against
// exact ground truth: rendered turntable (and walk-around) photos with a
// board under the object -> scm-build's pipeline with --board -> model in
// millimetres, compared with the truth directly (no alignment fitted) ->
// detector translations in millimetres on rendered test frames.
#include <algorithm>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "builder/build.h"
#include "common/board.h"
#include "common/file_util.h"
#include "common/model.h"
#include "detector/detector.h"
#include "eval/evaluate.h"
#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The board as the tests place it: off the object's centre and turned, so
// an origin at the board's centre or axes along the object's would show.
synth::BoardPlacement TestBoard(double yaw_deg) {
  synth::BoardPlacement board;
  board.offset_mm = {15, -10};
  board.yaw_deg = yaw_deg;
  return board;
}

// How the model frame sits in the truth frame, measured through the
// model's training cameras, against what the board defines: origin at the
// object's base centre (the truth frame's origin), z up, x along the
// board's x axis (the truth's x turned by the board's yaw).
struct FrameErrors {
  double scale_error = 0;   // |s - 1| of the fitted similarity.
  double up_error_deg = 0;  // Model z against truth z.
  double x_error_deg = 0;   // Model x against the board's x.
  double origin_error = 0;  // mm.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // Model origin, truth.
  double median_centre_error = 0;  // Cameras, mm, without any fit.
  int num_cameras = 0;
};

FrameErrors MeasureFrame(const ObjectModel& model, const synth::Scene& scene,
                         double yaw_deg) {
  const Rigid3d truth_from_model(AngleAxisDeg(yaw_deg, {0, 0, 1}),
                                 Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d> model_centres, truth_centres;
  std::vector<double> direct;
  for (const ModelCamera& c : model.cameras) {
    for (const synth::ImageTruth& t : scene.images) {
      if (t.file != c.name) continue;
      model_centres.push_back(c.cam_from_object.SourceCentreOfTarget());
      truth_centres.push_back(t.cam_from_object.SourceCentreOfTarget());
      direct.push_back(
          (truth_from_model * model_centres.back() - truth_centres.back())
              .norm());
    }
  }
  FrameErrors e;
  e.num_cameras = static_cast<int>(direct.size());
  const std::optional<Sim3d> fit =
      EstimateSim3dUmeyama(model_centres, truth_centres, true);
  if (!fit) {
    ADD_FAILURE() << "cannot align the cameras";
    return e;
  }
  e.scale_error = std::abs(fit->scale - 1.0);
  const Eigen::Vector3d z = fit->rotation * Eigen::Vector3d::UnitZ();
  e.up_error_deg = std::acos(std::clamp(z.z(), -1.0, 1.0)) * 180 / M_PI;
  const Eigen::Vector3d x = fit->rotation * Eigen::Vector3d::UnitX();
  const Eigen::Vector3d board_x =
      truth_from_model.rotation * Eigen::Vector3d::UnitX();
  e.x_error_deg = std::acos(std::clamp(x.dot(board_x), -1.0, 1.0)) * 180 / M_PI;
  e.origin = fit->translation;
  e.origin_error = fit->translation.norm();
  e.median_centre_error = Median(direct);
  return e;
}

void ExpectFrameWithinTargets(const FrameErrors& e, double object_size,
                              const char* what) {
  std::fprintf(stderr,
               "%s: %d cameras; scale error %.3f%%, up axis %.3f deg, x axis "
               "%.3f deg, origin %.2f mm (%.2f%% of the object's %.0f mm; "
               "at %.2f %.2f %.2f), camera centres %.2f mm (median, no "
               "fit)\n",
               what, e.num_cameras, 100 * e.scale_error, e.up_error_deg,
               e.x_error_deg, e.origin_error,
               100 * e.origin_error / object_size, object_size, e.origin.x(),
               e.origin.y(), e.origin.z(), e.median_centre_error);
  // The targets.
  EXPECT_LT(e.scale_error, 0.005) << what;
  EXPECT_LT(e.up_error_deg, 1.0) << what;
  EXPECT_LT(e.origin_error, 0.01 * object_size) << what;
  EXPECT_LT(e.x_error_deg, 1.0) << what;
}

BuildOptions BoardBuild(const test::TempDir& dir, const std::string& images) {
  BuildOptions options;
  options.images_dir = dir.File(images);
  options.camera_path = dir.File(images + "/camera.yaml");
  options.board_path = dir.File("board.yaml");
  options.out = dir.File(images + ".scm");
  options.sfm.pairs = PairSelection::kSequential;
  return options;
}

TEST(BoardEndToEnd, TurntableModelInMillimetresAndDetectorTranslations) {
  test::TempDir dir;
  const synth::BoardPlacement board = TestBoard(20);
  WriteBoard(dir.File("board.yaml"), board.spec);
  synth::TurntableOptions render;
  render.num_views = 36;
  render.elevations_deg = {30};
  render.board = board;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderTurntable(render, &images);
  synth::WriteScene(dir.File("train"), scene, images, /*write_masks=*/false);

  BuildOptions options = BoardBuild(dir, "train");
  std::vector<std::string> progress;
  const BuildReport report =
      RunBuild(options, [&](const std::string& s) { progress.push_back(s); });
  ASSERT_TRUE(report.board.has_value());
  EXPECT_EQ(report.units, "mm");
  EXPECT_EQ(report.up_source, "board");
  EXPECT_GE(report.board->num_views, 30);
  EXPECT_GT(report.num_dropped_below_board, 100);
  EXPECT_LT(report.board->rotation_median_deg, 0.5);
  const ObjectModel model = ReadModel(options.out);
  EXPECT_EQ(model.units, "mm");
  EXPECT_NE(model.scale_source.find("charuco board"), std::string::npos);
  EXPECT_EQ(model.source["board"]["squares_x"], 8);
  // Nothing of the board in the model: every point stands above it.
  for (const auto& p : model.points) EXPECT_GT(p.z(), 3.0f);
  ExpectFrameWithinTargets(MeasureFrame(model, scene, board.yaw_deg),
                           scene.object_diameter, "turntable with board");

  // The detector's translations are millimetres of the board's frame: on
  // test frames of the object alone (no board), compared with the truth
  // mapped into that frame.
  synth::TestFramesOptions frames;
  frames.num_frames = 30;
  frames.min_elevation_deg = 15;
  frames.max_elevation_deg = 45;
  frames.min_distance = 400;
  frames.max_distance = 700;
  frames.max_distractors = 1;
  frames.seed = 5;
  std::vector<cv::Mat> test_images;
  const synth::Scene test_scene = synth::RenderTestFrames(frames, &test_images);
  const Detector detector({model}, DetectorOptions());
  const Rigid3d truth_from_model(AngleAxisDeg(board.yaw_deg, {0, 0, 1}),
                                 Eigen::Vector3d::Zero());
  std::vector<double> ratios;
  for (size_t i = 0; i < test_images.size(); ++i) {
    const DetectionReport r =
        detector.Detect(test_images[i], test_scene.camera);
    if (r.detections.empty()) continue;
    const Rigid3d expected =
        test_scene.images[i].cam_from_object * truth_from_model;
    ratios.push_back(
        (r.detections[0].cam_from_object.translation - expected.translation)
            .norm() /
        expected.translation.norm());
  }
  ASSERT_GE(ratios.size(), 27u) << "detected in " << ratios.size() << " of 30";
  const double median = Median(ratios);
  std::fprintf(stderr,
               "detector on %zu of 30 test frames: translation error %.3f%% "
               "of the distance (median), in millimetres without alignment\n",
               ratios.size(), 100 * median);
  EXPECT_LT(median, 0.01);

  // The board's own features are not in the model: a frame of the board
  // alone (the printed page, in perspective) shows no object.
  const cv::Mat page = DrawBoard(board.spec, 2.0);
  cv::Mat frame(480, 640, CV_8UC1, cv::Scalar(128));
  const std::vector<cv::Point2f> from = {
      {0, 0},
      {static_cast<float>(page.cols), 0},
      {static_cast<float>(page.cols), static_cast<float>(page.rows)},
      {0, static_cast<float>(page.rows)}};
  const std::vector<cv::Point2f> to = {
      {110, 90}, {540, 70}, {600, 420}, {60, 400}};
  cv::warpPerspective(page, frame, cv::getPerspectiveTransform(from, to),
                      frame.size(), cv::INTER_AREA, cv::BORDER_TRANSPARENT);
  ASSERT_GE(DetectBoard(frame, board.spec).num_chessboard_corners, 20);
  EXPECT_TRUE(detector.Detect(frame, test_scene.camera).detections.empty());

  // A board file that does not describe the printed board: a clear error,
  // the model untouched. (The workspace's stages are reused: no new SfM.)
  BoardSpec wrong = board.spec;
  wrong.dictionary = "DICT_6X6_100";
  WriteBoard(dir.File("board.yaml"), wrong);
  const std::string before = ReadFileBytes(options.out);
  options.force = true;
  try {
    RunBuild(options, nullptr);
    ADD_FAILURE() << "built with a board that is not in the photos";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("was found in 0 of 36 registered images"),
              std::string::npos)
        << what;
    EXPECT_NE(what.find("DICT_6X6_100"), std::string::npos) << what;
  }
  EXPECT_EQ(ReadFileBytes(options.out), before);
}

TEST(BoardEndToEnd, WalkaroundOnABoardOnTheTable) {
  test::TempDir dir;
  const synth::BoardPlacement board = TestBoard(0);
  WriteBoard(dir.File("board.yaml"), board.spec);
  synth::WalkaroundOptions render;
  render.num_views = 30;
  render.elevations_deg = {35};
  render.board = board;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderWalkaround(render, &images);
  synth::WriteScene(dir.File("walk"), scene, images, /*write_masks=*/false);
  const BuildReport report = RunBuild(BoardBuild(dir, "walk"), nullptr);
  EXPECT_EQ(report.units, "mm");
  ExpectFrameWithinTargets(
      MeasureFrame(ReadModel(dir.File("walk.scm")), scene, board.yaw_deg),
      scene.object_diameter, "walk-around with board");
}

}  // namespace
}  // namespace scm
