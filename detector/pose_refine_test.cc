#include "detector/pose_refine.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include <gtest/gtest.h>

#include "detector/posit.h"
#include "tests/test_util.h"

namespace scm {
namespace {

const PinholeK kK{600, 610, 320, 240};
const Rigid3d kTruth(AngleAxisDeg(25, {0.2, 1, 0.1}),
                     Eigen::Vector3d(15, -5, 450));

void MakePoints(int n, double noise_px, std::vector<Eigen::Vector3d>* points,
                std::vector<Eigen::Vector2d>* pixels) {
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> u(-60, 60);
  std::normal_distribution<double> noise(0, noise_px);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    const Eigen::Vector3d c = kTruth * p;
    points->push_back(p);
    pixels->emplace_back(kK.fx * c.x() / c.z() + kK.cx + noise(rng),
                         kK.fy * c.y() / c.z() + kK.cy + noise(rng));
  }
}

TEST(RefinePoseCeres, LowersTheCostAndRecoversThePose) {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  MakePoints(80, 0.0, &points, &pixels);
  Rigid3d pose(kTruth.rotation * AngleAxisDeg(3, {1, 0, 0}),
               kTruth.translation + Eigen::Vector3d(4, -3, 10));
  const double before = RobustReprojectionCost(points, pixels, kK, pose, 1.0);
  const RefinementSummary s =
      RefinePoseCeres(points, pixels, kK, RefinementOptions(), &pose);
  ASSERT_TRUE(s.usable);
  EXPECT_NEAR(s.initial_cost, before, 1e-6 * before);
  EXPECT_LT(s.final_cost, 1e-9);
  EXPECT_LT(RobustReprojectionCost(points, pixels, kK, pose, 1.0), 1e-9);
  EXPECT_THAT(pose, test::PoseNear(kTruth, 1e-5, 1e-4));
}

TEST(RefinePoseCeres, RobustLossIgnoresOutliers) {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  MakePoints(100, 0.3, &points, &pixels);
  // A quarter of the observations moved by 30-80 px.
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> shift(30, 80);
  for (int i = 0; i < 25; ++i)
    pixels[i] += Eigen::Vector2d(shift(rng), -shift(rng));
  Rigid3d pose(kTruth.rotation * AngleAxisDeg(1, {0, 1, 0}),
               kTruth.translation + Eigen::Vector3d(1, 1, 3));
  RefinementOptions options;
  options.loss_scale_px = 1.0;
  ASSERT_TRUE(RefinePoseCeres(points, pixels, kK, options, &pose).usable);
  EXPECT_THAT(pose, test::PoseNear(kTruth, 0.1, 0.5));
}

TEST(RobustReprojectionCost, PointsBehindTheCameraCostLikeOutliers) {
  const std::vector<Eigen::Vector3d> points = {{0, 0, -1000}};
  const std::vector<Eigen::Vector2d> pixels = {{320, 240}};
  const double behind = RobustReprojectionCost(points, pixels, kK, kTruth, 1.0);
  const std::vector<Eigen::Vector3d> front = {{0, 0, 0}};
  const std::vector<Eigen::Vector2d> far = {{1e3, 1e3}};
  EXPECT_GT(behind, RobustReprojectionCost(front, far, kK, kTruth, 1.0));
}

// The predicted standard deviations agree with the spread of poses refined
// from many noisy copies of the same observations.
TEST(EstimatePoseUncertainty, MatchesMonteCarloSpread) {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> exact;
  MakePoints(20, 0.0, &points, &exact);
  auto& rng = test::TestRng();
  std::normal_distribution<double> noise(0, 1.0);
  std::vector<double> rot_err, trans_err;
  double predicted_rot = 0, predicted_trans = 0;
  const int trials = 300;
  for (int t = 0; t < trials; ++t) {
    std::vector<Eigen::Vector2d> pixels = exact;
    for (auto& p : pixels) p += Eigen::Vector2d(noise(rng), noise(rng));
    Rigid3d pose = kTruth;
    RefinementOptions options;
    options.loss_scale_px = 100;  // Nearly least squares.
    RefinePoseCeres(points, pixels, kK, options, &pose);
    // Rotation error in the camera frame, about the worst axis: collect the
    // vector and take the largest per-axis spread below.
    const Eigen::AngleAxisd d(pose.rotation * kTruth.rotation.inverse());
    rot_err.push_back(d.angle() * 180 / M_PI);
    trans_err.push_back((pose.translation - kTruth.translation).norm());
    const PoseUncertainty u = EstimatePoseUncertainty(points, pixels, kK, pose);
    ASSERT_TRUE(u.valid);
    predicted_rot += u.rotation_deg / trials;
    predicted_trans += u.translation / trials;
  }
  // The worst-axis std bounds the RMS of the total error from below
  // (one axis) and above (sqrt(3) times, all axes equal).
  auto rms = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x * x;
    return std::sqrt(s / v.size());
  };
  EXPECT_GT(rms(rot_err), 0.7 * predicted_rot);
  EXPECT_LT(rms(rot_err), 1.3 * std::sqrt(3.0) * predicted_rot);
  EXPECT_GT(rms(trans_err), 0.7 * predicted_trans);
  EXPECT_LT(rms(trans_err), 1.3 * std::sqrt(3.0) * predicted_trans);
  // Fewer, clustered points are less certain.
  std::vector<Eigen::Vector3d> few;
  std::vector<Eigen::Vector2d> few_px;
  for (int i = 0; i < 6; ++i) {
    few.push_back(0.1 * points[i]);
    const Eigen::Vector3d c = kTruth * few.back();
    few_px.emplace_back(kK.fx * c.x() / c.z() + kK.cx,
                        kK.fy * c.y() / c.z() + kK.cy);
  }
  EXPECT_GT(EstimatePoseUncertainty(few, few_px, kK, kTruth).rotation_deg,
            5 * predicted_rot);
}

TEST(Posit, RecoversThePoseFromExactPoints) {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  MakePoints(12, 0.0, &points, &pixels);
  std::vector<Eigen::Vector2d> normalized;
  for (const auto& p : pixels)
    normalized.emplace_back((p.x() - kK.cx) / kK.fx, (p.y() - kK.cy) / kK.fy);
  const std::optional<Rigid3d> pose = Posit(points, normalized);
  ASSERT_TRUE(pose.has_value());
  EXPECT_THAT(*pose, test::PoseNear(kTruth, 1e-4, 1e-3));
  // Four points suffice.
  const std::vector<Eigen::Vector3d> four(points.begin(), points.begin() + 4);
  const std::vector<Eigen::Vector2d> four_n(normalized.begin(),
                                            normalized.begin() + 4);
  ASSERT_TRUE(Posit(four, four_n).has_value());
  EXPECT_THAT(*Posit(four, four_n), test::PoseNear(kTruth, 1e-3, 1e-2));
}

TEST(Posit, RejectsCoplanarAndTooFewPoints) {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> normalized;
  for (int i = 0; i < 6; ++i) {
    points.emplace_back(10.0 * i, 7.0 * (i % 3), 0);
    normalized.emplace_back(0.01 * i, 0.02 * (i % 3));
  }
  EXPECT_FALSE(Posit(points, normalized).has_value());
  points.resize(3);
  normalized.resize(3);
  EXPECT_FALSE(Posit(points, normalized).has_value());
}

}  // namespace
}  // namespace scm
