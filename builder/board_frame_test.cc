#include "builder/board_frame.h"

#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

// A reconstruction in arbitrary units (0.01 per mm, turned and moved) of a
// ring of cameras looking down at a board; each view "detects" the board's
// points by projecting them, with noise.
struct Rig {
  BoardSpec spec;
  Sim3d world_from_board;
  std::vector<BoardView> views;
};

Rig MakeRig(int num_views, double noise_px, double outlier_fraction) {
  Rig rig;
  rig.world_from_board.scale = 0.01;
  rig.world_from_board.rotation = AngleAxisDeg(35, {1, 2, 3});
  rig.world_from_board.translation = {0.3, -0.2, 1.5};
  const CameraIntrinsics camera = CameraIntrinsics::Pinhole(640, 480, 600);
  auto& rng = test::TestRng();
  std::normal_distribution<double> noise(0, noise_px);
  std::uniform_real_distribution<double> u(0, 1);
  // Board points: the chessboard corners and the marker centres' grid.
  std::vector<Eigen::Vector3d> board_points;
  for (int id = 0; id < rig.spec.NumCorners(); ++id)
    board_points.push_back(rig.spec.Corner(id));
  const Eigen::Vector3d centre = rig.spec.Centre();
  for (int k = 0; k < num_views; ++k) {
    // Cameras 450 mm from the board's centre, 40 degrees up, on the side
    // the board's -z faces (the printed side: OpenCV's board z points into
    // the page).
    const double a = 2 * M_PI * k / num_views, e = 40 * M_PI / 180;
    const Eigen::Vector3d eye =
        centre + 450 * Eigen::Vector3d(std::cos(e) * std::cos(a),
                                       std::cos(e) * std::sin(a), -std::sin(e));
    const Rigid3d cam_from_board = LookAt(eye, centre, {0, 0, -1});
    BoardView v;
    v.name = "v" + std::to_string(k);
    v.camera = camera;
    // cam_from_world = cam_from_board * board_from_world, in world units.
    v.cam_from_world =
        rig.world_from_board.TransformCamFromSource(cam_from_board);
    for (size_t i = 0; i < board_points.size(); ++i) {
      const Eigen::Vector2d px =
          camera.Project(cam_from_board * board_points[i]);
      if (px.x() < 0 || px.y() < 0 || px.x() > 639 || px.y() > 479) continue;
      BoardCorner c;
      c.id = static_cast<int>(i);
      c.board = board_points[i];
      c.pixel = px + Eigen::Vector2d(noise(rng), noise(rng));
      if (u(rng) < outlier_fraction)
        c.pixel += Eigen::Vector2d(15 + 20 * u(rng), -10 - 20 * u(rng));
      v.detection.corners.push_back(c);
    }
    v.detection.num_chessboard_corners =
        static_cast<int>(v.detection.corners.size());
    rig.views.push_back(v);
  }
  return rig;
}

TEST(FitBoard, RecoversTheScaleAndPoseDespiteNoiseAndOutliers) {
  const Rig rig = MakeRig(12, 0.2, 0.05);
  const BoardFit fit = FitBoard(rig.views, rig.spec, BoardFrameOptions());
  EXPECT_EQ(fit.num_views, 12);
  EXPECT_GE(fit.num_points, rig.spec.NumCorners() - 2);
  EXPECT_NEAR(fit.world_from_board.scale, 0.01, 0.01 * 1e-3);
  EXPECT_LT(RotationAngleDeg(fit.world_from_board.rotation,
                             rig.world_from_board.rotation),
            0.05);
  EXPECT_LT(
      (fit.world_from_board.translation - rig.world_from_board.translation)
          .norm(),
      0.01 * 0.2);  // 0.2 mm.
  EXPECT_LT(fit.rms_residual_mm, 0.2);
  EXPECT_LT(fit.rotation_median_deg, 0.2);
  EXPECT_TRUE(fit.disagreeing_views.empty());
}

TEST(FitBoard, ReportsViewsWhoseRotationDisagrees) {
  Rig rig = MakeRig(10, 0.1, 0.0);
  // View 3's reconstructed pose is turned by 3 degrees: its board points no
  // longer fit and its rotation disagrees with the board's.
  rig.views[3].cam_from_world.rotation =
      AngleAxisDeg(3, {0, 1, 0}) * rig.views[3].cam_from_world.rotation;
  const BoardFit fit = FitBoard(rig.views, rig.spec, BoardFrameOptions());
  ASSERT_EQ(fit.disagreeing_views.size(), 1u);
  EXPECT_EQ(fit.disagreeing_views[0], "v3");
  EXPECT_GT(fit.rotation_max_deg, 2.0);
  EXPECT_NEAR(fit.world_from_board.scale, 0.01, 0.01 * 2e-3);
}

// A reconstruction gone wrong (seen when repetitive texture linked photos
// from opposite sides): most views' poses disagree with the board by tens
// of degrees. That is a failed build, not a warning.
TEST(FitBoard, AReconstructionThatDisagreesWithTheBoardFails) {
  Rig rig = MakeRig(10, 0.1, 0.0);
  for (size_t k = 0; k < rig.views.size(); k += 2) {
    rig.views[k].cam_from_world.rotation =
        AngleAxisDeg(30, {0, 1, 0}) * rig.views[k].cam_from_world.rotation;
  }
  try {
    FitBoard(rig.views, rig.spec, BoardFrameOptions());
    FAIL() << "accepted a reconstruction half of whose views are 30 deg off";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("disagrees with the board"),
              std::string::npos)
        << e.what();
  }
}

TEST(FitBoard, TooFewViewsIsAClearError) {
  Rig rig = MakeRig(6, 0.1, 0.0);
  for (size_t k = 2; k < rig.views.size(); ++k)
    rig.views[k].detection.corners.resize(3);  // Below min_points_per_view.
  try {
    FitBoard(rig.views, rig.spec, BoardFrameOptions());
    FAIL() << "fitted a board seen in two views";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("found in 2 of 6 registered images"), std::string::npos)
        << what;
    EXPECT_NE(what.find("8x6 squares of 30.00 mm, DICT_5X5_100"),
              std::string::npos)
        << what;
  }
  // Views too close together to triangulate anything.
  Rig narrow = MakeRig(3, 0.1, 0.0);
  for (BoardView& v : narrow.views)
    v.cam_from_world = narrow.views[0].cam_from_world;
  EXPECT_THROW(FitBoard(narrow.views, narrow.spec, BoardFrameOptions()),
               std::runtime_error);
}

TEST(ObjectFrameFromBoard, OriginUnderTheObjectZUpOnlyTheObjectKept) {
  const Rig rig = MakeRig(8, 0.0, 0.0);
  BoardFit fit;
  fit.world_from_board = rig.world_from_board;
  // Board frame points (mm; the printed side is -z): a 60 x 40 x 100 box
  // standing at board (130, 80); board points; noisy table points far out;
  // points under the board.
  const Eigen::Vector2d foot(130, 80);
  std::vector<Eigen::Vector3d> in_board;
  std::vector<bool> expected;
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 400; ++i) {
    const double h = 5 + 95 * u(rng);
    const double side = u(rng);
    Eigen::Vector3d p(foot.x() - 30 + 60 * u(rng), foot.y() - 20 + 40 * u(rng),
                      -h);
    if (side < 0.25)
      p.x() = foot.x() - 30;
    else if (side < 0.5)
      p.x() = foot.x() + 30;
    else if (side < 0.75)
      p.y() = foot.y() - 20;
    else
      p.y() = foot.y() + 20;
    in_board.push_back(p);
    expected.push_back(true);
  }
  for (int i = 0; i < 300; ++i) {  // On the board.
    in_board.emplace_back(240 * u(rng), 180 * u(rng), 0.5 - u(rng));
    expected.push_back(false);
  }
  for (int i = 0; i < 300; ++i) {  // Far table, heights noisy up to 6 mm.
    const double a = 2 * M_PI * u(rng), r = 400 + 400 * u(rng);
    in_board.emplace_back(120 + r * std::cos(a), 90 + r * std::sin(a),
                          -6 * u(rng));
    expected.push_back(false);
  }
  for (int i = 0; i < 50; ++i) {  // Under the board (turntable side).
    in_board.emplace_back(240 * u(rng), 180 * u(rng), 5 + 20 * u(rng));
    expected.push_back(false);
  }
  std::vector<Eigen::Vector3d> world;
  for (const auto& p : in_board) world.push_back(rig.world_from_board * p);
  std::vector<bool> keep;
  const ObjectFrame frame = ObjectFrameFromBoard(
      fit, world, rig.views, rig.spec, BoardFrameOptions(), &keep);
  EXPECT_EQ(frame.units, "mm");
  EXPECT_EQ(frame.up_source, "board");
  EXPECT_NEAR(frame.object_from_world.scale, 100.0, 1e-9);
  ASSERT_EQ(keep.size(), expected.size());
  int wrong = 0;
  for (size_t i = 0; i < keep.size(); ++i) wrong += keep[i] != expected[i];
  EXPECT_LE(wrong, 8);  // Box points below the 3 mm clearance are not kept.
  // The box's base centre is the origin, z is up (out of the printed side),
  // x is the board's x.
  const Sim3d object_from_board = [&] {
    Sim3d s = frame.object_from_world;
    const Sim3d& w = rig.world_from_board;
    Sim3d out;
    out.scale = s.scale * w.scale;
    out.rotation = s.rotation * w.rotation;
    out.translation = s.scale * (s.rotation * w.translation) + s.translation;
    return out;
  }();
  EXPECT_NEAR(object_from_board.scale, 1.0, 1e-9);
  const Eigen::Vector3d base =
      object_from_board * Eigen::Vector3d(foot.x(), foot.y(), 0);
  EXPECT_LT(base.norm(), 1.0) << base.transpose();
  const Eigen::Vector3d up =
      object_from_board.rotation * Eigen::Vector3d(0, 0, -1);
  EXPECT_GT(up.z(), 1 - 1e-9);
  const Eigen::Vector3d x =
      object_from_board.rotation * Eigen::Vector3d::UnitX();
  EXPECT_GT(x.x(), 1 - 1e-9);

  // No point above the board: a clear error.
  std::vector<Eigen::Vector3d> flat;
  for (size_t i = 400; i < 700; ++i) flat.push_back(world[i]);
  EXPECT_THROW(ObjectFrameFromBoard(fit, flat, rig.views, rig.spec,
                                    BoardFrameOptions(), &keep),
               std::runtime_error);
}

}  // namespace
}  // namespace scm
