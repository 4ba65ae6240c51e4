#include "detector/pose.h"

#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

struct Correspondences {
  std::vector<Eigen::Vector3d> points, views;
  std::vector<Eigen::Vector2d> pixels;
  std::vector<bool> is_outlier;

  // A correspondence of model point p, seen from `centre`, at `pixel`.
  void Add(const Eigen::Vector3d& p, const Eigen::Vector3d& centre,
           const Eigen::Vector2d& pixel) {
    points.push_back(p);
    views.push_back((centre - p).normalized());
    pixels.push_back(pixel);
  }
};

// Points on a 150 mm box seen from 500 mm, with pixel noise and a fraction
// of planted outliers (random pixels).
Correspondences Make(const Rigid3d& cam_from_object,
                     const CameraIntrinsics& cam, int n,
                     double outlier_fraction, double noise_px) {
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> u(-75, 75), ux(0, cam.width),
      uy(0, cam.height);
  std::normal_distribution<double> noise(0, noise_px);
  Correspondences c;
  const Eigen::Vector3d centre = cam_from_object.SourceCentreOfTarget();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    c.points.push_back(p);
    c.views.push_back((centre - p).normalized());
    const bool outlier = i < outlier_fraction * n;
    c.is_outlier.push_back(outlier);
    if (outlier) {
      c.pixels.emplace_back(ux(rng), uy(rng));
    } else {
      c.pixels.push_back(cam.Project(cam_from_object * p) +
                         Eigen::Vector2d(noise(rng), noise(rng)));
    }
  }
  return c;
}

const CameraIntrinsics kCamera = [] {
  CameraIntrinsics c = CameraIntrinsics::Pinhole(640, 480, 600);
  c.distortion = {-0.1, 0.02, 0, 0, 0};
  return c;
}();

const Rigid3d kTruth(AngleAxisDeg(35, {0.3, 1, -0.2}),
                     Eigen::Vector3d(20, -10, 500));

TEST(EstimateVerifiedPose, ExactData) {
  const Correspondences c = Make(kTruth, kCamera, 60, 0.0, 0.0);
  const PoseReport r =
      EstimateVerifiedPose(c.points, c.pixels, c.views, kCamera, PoseOptions());
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_THAT(r.cam_from_object, test::PoseNear(kTruth, 1e-6, 1e-5));
  EXPECT_EQ(r.num_inliers, 60);
  EXPECT_LT(r.mean_reproj_px, 1e-6);
}

TEST(EstimateVerifiedPose, PlantedOutliersRecoverPoseAndMask) {
  const Correspondences c = Make(kTruth, kCamera, 200, 0.6, 0.5);
  const PoseReport r =
      EstimateVerifiedPose(c.points, c.pixels, c.views, kCamera, PoseOptions());
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_THAT(r.cam_from_object, test::PoseNear(kTruth, 0.3, 1.5));
  int true_inliers_found = 0, outliers_accepted = 0;
  for (size_t i = 0; i < c.points.size(); ++i) {
    if (c.is_outlier[i]) {
      outliers_accepted += r.inlier_mask[i];
    } else {
      true_inliers_found += r.inlier_mask[i];
    }
  }
  EXPECT_GE(true_inliers_found, 78);  // Of 80.
  EXPECT_LE(outliers_accepted, 2);    // Random pixels rarely land within 3 px.
}

TEST(EstimateVerifiedPose, RejectsWrongSideAndDegenerateInput) {
  // View vectors pointing away from the camera: the surfaces face away.
  Correspondences c = Make(kTruth, kCamera, 60, 0.0, 0.3);
  for (auto& v : c.views) v = -v;
  PoseReport r =
      EstimateVerifiedPose(c.points, c.pixels, c.views, kCamera, PoseOptions());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.reason, "the camera is behind the matched surfaces");
  // All outliers: no pose.
  const Correspondences junk = Make(kTruth, kCamera, 100, 1.0, 0.0);
  r = EstimateVerifiedPose(junk.points, junk.pixels, junk.views, kCamera,
                           PoseOptions());
  EXPECT_FALSE(r.success);
  // Too few correspondences.
  const Correspondences few = Make(kTruth, kCamera, 8, 0.0, 0.0);
  EXPECT_FALSE(EstimateVerifiedPose(few.points, few.pixels, few.views, kCamera,
                                    PoseOptions())
                   .success);
  EXPECT_THROW(EstimateVerifiedPose(few.points, {}, {}, kCamera, PoseOptions()),
               std::invalid_argument);
}

// RANSAC stops after the iterations an acceptable pose needs (min_inliers
// of n inliers): a pose with barely more inliers than that, among as many
// outliers, is still found (an iteration bound that came out too low would
// miss it most of the time).
TEST(EstimateVerifiedPose, IterationBoundStillFindsAFewInliers) {
  for (PnpSolver solver : {PnpSolver::kAp3p, PnpSolver::kGrunert}) {
    int found = 0;
    for (int trial = 0; trial < 20; ++trial) {
      Correspondences c = Make(kTruth, kCamera, 30, 16.0 / 30, 0.3);
      PoseOptions options;
      options.solver = solver;
      options.min_inlier_ratio = 0;
      const PoseReport r =
          EstimateVerifiedPose(c.points, c.pixels, c.views, kCamera, options);
      found +=
          r.success && r.num_inliers >= 12 &&
          ::testing::Value(r.cam_from_object, test::PoseNear(kTruth, 1.0, 5.0));
    }
    EXPECT_GE(found, 19) << ToString(solver);
  }
}

TEST(EstimateVerifiedPose, EverySolverAndRefinementRecoversThePose) {
  const Correspondences c = Make(kTruth, kCamera, 150, 0.4, 0.5);
  for (PnpSolver solver : {PnpSolver::kAp3p, PnpSolver::kP3p, PnpSolver::kEpnp,
                           PnpSolver::kPosit, PnpSolver::kGrunert}) {
    for (PoseRefinement refinement :
         {PoseRefinement::kCeres, PoseRefinement::kLm, PoseRefinement::kNone}) {
      PoseOptions options;
      options.solver = solver;
      options.refinement = refinement;
      const PoseReport r =
          EstimateVerifiedPose(c.points, c.pixels, c.views, kCamera, options);
      const std::string what =
          std::string(ToString(solver)) + "+" + ToString(refinement);
      ASSERT_TRUE(r.success) << what << ": " << r.reason;
      // Unrefined RANSAC poses are looser.
      const double rot = refinement == PoseRefinement::kNone ? 2.0 : 0.3;
      const double trans = refinement == PoseRefinement::kNone ? 15.0 : 2.0;
      EXPECT_THAT(r.cam_from_object, test::PoseNear(kTruth, rot, trans))
          << what;
    }
  }
}

TEST(EstimateVerifiedPose, CeresRefinementLowersTheCostOfTheRansacPose) {
  const Correspondences c = Make(kTruth, kCamera, 150, 0.3, 0.7);
  PoseOptions none;
  none.refinement = PoseRefinement::kNone;
  none.resolve_planar_ambiguity = false;
  PoseOptions ceres = none;
  ceres.refinement = PoseRefinement::kCeres;
  const PoseReport a =
      EstimateVerifiedPose(c.points, c.pixels, c.views, kCamera, none);
  const PoseReport b =
      EstimateVerifiedPose(c.points, c.pixels, c.views, kCamera, ceres);
  ASSERT_TRUE(a.success && b.success);
  EXPECT_LT(b.cost, a.cost);
  EXPECT_GT(b.refinement_iterations, 0);
}

// A planar patch seen almost face-on has two poses that explain it nearly
// equally well (the mirror ambiguity). The flip must never be accepted: the
// right pose or, when the two cannot be told apart, none.
TEST(EstimateVerifiedPose, PlanarTargetsNeverGetTheFlippedPose) {
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> u(-60, 60), tilt(-25, 25);
  std::normal_distribution<double> noise(0, 0.7);
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(640, 480, 600);
  int flipped_with = 0, flipped_without = 0, accepted_with = 0;
  const int trials = 30;
  for (int trial = 0; trial < trials; ++trial) {
    // 120 mm patches from 500 to 1080 mm: 240 down to 67 pixels wide.
    const Rigid3d truth(
        AngleAxisDeg(180 + tilt(rng), {1, 0, 0}) *
            AngleAxisDeg(tilt(rng), {0, 1, 0}),
        Eigen::Vector3d(0.5 * u(rng), 0.5 * u(rng), 500 + 20 * trial));
    Correspondences c;
    const Eigen::Vector3d centre = truth.SourceCentreOfTarget();
    for (int i = 0; i < 40; ++i) {
      const Eigen::Vector3d p(u(rng), u(rng), 0);
      c.Add(p, centre,
            cam.Project(truth * p) + Eigen::Vector2d(noise(rng), noise(rng)));
    }
    for (bool resolve : {true, false}) {
      PoseOptions options;
      options.resolve_planar_ambiguity = resolve;
      const PoseReport r =
          EstimateVerifiedPose(c.points, c.pixels, c.views, cam, options);
      if (!r.success) continue;
      // Noise alone moves a small patch's pose by a few degrees; the flip
      // is tens of degrees away.
      const bool flipped =
          RotationAngleDeg(r.cam_from_object.rotation, truth.rotation) > 12;
      (resolve ? flipped_with : flipped_without) += flipped;
      accepted_with += resolve;
    }
  }
  EXPECT_EQ(flipped_with, 0) << "of " << trials;
  EXPECT_GE(accepted_with, 20) << "of " << trials;
  // Not a requirement, the reason for the option: without it the flip wins
  // some of the time.
  RecordProperty("flipped_without_resolution", flipped_without);
  std::printf(
      "planar patches: %d/%d accepted, flipped %d with resolution, %d "
      "without\n",
      accepted_with, trials, flipped_with, flipped_without);
}

// The mirror pose of a planar target in the z = 0 plane of `truth`, as the
// estimator builds it: the plane's normal reflected about the viewing ray
// of its origin, turning about the origin.
Rigid3d MirrorPose(const Rigid3d& truth) {
  const Eigen::Vector3d v = (truth * Eigen::Vector3d::Zero()).normalized();
  const Eigen::Vector3d n = truth.rotation * Eigen::Vector3d::UnitZ();
  const Eigen::Quaterniond flip =
      Eigen::Quaterniond::FromTwoVectors(n, 2 * n.dot(v) * v - n);
  return Rigid3d(flip * truth.rotation, truth * Eigen::Vector3d::Zero());
}

// The failure seen on synthetic frames with 60-80% of the object hidden:
// the only matches are on one small face (nearly planar, so both planar
// solutions fit them), and the other matches - outliers under both poses -
// happen to lie a little closer to the mirror pose's projections. The
// outliers must not decide: such a pose is rejected as ambiguous, never
// accepted flipped.
TEST(EstimateVerifiedPose, OutliersDoNotDecideThePlanarAmbiguity) {
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> u(-40, 40), tilt(20, 35),
      dir(0, 2 * M_PI);
  std::normal_distribution<double> noise(0, 0.4);
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(640, 480, 600);
  int flipped[2] = {0, 0}, accepted[2] = {0, 0};
  const int trials = 30;
  for (int trial = 0; trial < trials; ++trial) {
    // An 80 mm face 700-900 mm away (~60 pixels), turned 20-35 degrees.
    const Rigid3d truth(AngleAxisDeg(180 + tilt(rng), {1, 0, 0}),
                        Eigen::Vector3d(u(rng), u(rng), 700 + 7 * trial));
    const Eigen::Vector3d centre = truth.SourceCentreOfTarget();
    const Rigid3d mirror = MirrorPose(truth);
    Correspondences c;
    for (int i = 0; i < 30; ++i) {
      const Eigen::Vector3d p(u(rng), u(rng), 0);
      c.Add(p, centre,
            cam.Project(truth * p) + Eigen::Vector2d(noise(rng), noise(rng)));
    }
    // 18 outliers off the face: 15-20 pixels from their mirror-pose
    // projection (outliers under both poses, the refined mirror pose
    // being a few pixels from this one), further from their true one.
    for (int i = 0; i < 18; ++i) {
      const Eigen::Vector3d p(u(rng), u(rng), -40 - u(rng));
      const double a = dir(rng), r = 15 + std::abs(noise(rng)) * 6;
      const Eigen::Vector2d px = cam.Project(mirror * p) +
                                 r * Eigen::Vector2d(std::cos(a), std::sin(a));
      if ((px - cam.Project(truth * p)).norm() < 30) continue;
      c.Add(p, centre, px);
    }
    for (int k = 0; k < 2; ++k) {
      PoseOptions options;
      if (k == 1) options.min_ambiguity_rms_ratio = 1;  // Not checked.
      const PoseReport r =
          EstimateVerifiedPose(c.points, c.pixels, c.views, cam, options);
      if (!r.success) continue;
      ++accepted[k];
      flipped[k] +=
          RotationAngleDeg(r.cam_from_object.rotation, truth.rotation) > 12;
    }
  }
  EXPECT_EQ(flipped[0], 0) << "of " << accepted[0] << " accepted";
  std::printf(
      "planar face with biased outliers: accepted %d, flipped %d; without "
      "the check on the inliers: accepted %d, flipped %d (of %d)\n",
      accepted[0], flipped[0], accepted[1], flipped[1], trials);
}

// The wrong poses left on the evaluation's frames at 60-80% occlusion: a
// dozen right matches on a small patch of one face, and one stray match -
// on the face's plane far from the patch, or off it - that happens to lie
// where the mirror pose projects its point. Both poses fit the patch; the
// stray match alone picks the mirror, 60-80 degrees off. It must not
// decide: the pose is rejected as ambiguous, or the right one.
TEST(EstimateVerifiedPose, OneStrayMatchDoesNotDecideThePlanarAmbiguity) {
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> patch(-20, 20), u(-1, 1), tilt(15, 35),
      ux(0, 640), uy(0, 480);
  std::normal_distribution<double> noise(0, 0.3);
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(640, 480, 600);
  // [stray on the plane, stray off it][leave out 1 (default), 0].
  int flipped[2][2] = {{0, 0}, {0, 0}}, accepted[2][2] = {{0, 0}, {0, 0}};
  const int trials = 20;
  for (int trial = 0; trial < trials; ++trial) {
    // A 40 mm patch 650-750 mm away (about 35 pixels), turned 15-35 degrees.
    const Rigid3d truth(
        AngleAxisDeg(180 + tilt(rng), {1, 0.3 * u(rng), 0}),
        Eigen::Vector3d(40 * u(rng), 40 * u(rng), 650 + 5 * trial));
    const Eigen::Vector3d centre = truth.SourceCentreOfTarget();
    const Rigid3d mirror = MirrorPose(truth);
    Correspondences base;
    for (int i = 0; i < 12; ++i) {
      const Eigen::Vector3d p(patch(rng), patch(rng), 0);
      base.Add(
          p, centre,
          cam.Project(truth * p) + Eigen::Vector2d(noise(rng), noise(rng)));
    }
    // Outliers under both poses: random pixels.
    for (int i = 0; i < 14; ++i) {
      const Eigen::Vector3d p(60 * u(rng), 60 * u(rng), 0);
      base.Add(p, centre, Eigen::Vector2d(ux(rng), uy(rng)));
    }
    for (int off = 0; off < 2; ++off) {
      // The stray, where the mirror pose projects it: on the patch's plane
      // 150 mm away (where perspective sets the two poses apart), or 90 mm
      // away and 80 mm behind the plane.
      const double a = 2 * M_PI * u(rng);
      const double r = off ? 90 : 150;
      const Eigen::Vector3d p(r * std::cos(a), r * std::sin(a),
                              off ? -80.0 : 0.0);
      const Eigen::Vector2d px = cam.Project(mirror * p);
      if ((px - cam.Project(truth * p)).norm() < 6) continue;
      Correspondences c = base;
      c.Add(p, centre, px);
      for (int k = 0; k < 2; ++k) {
        PoseOptions options;
        options.min_inliers = 10;
        options.ambiguity_leave_out = k == 0 ? 1 : 0;
        const PoseReport r =
            EstimateVerifiedPose(c.points, c.pixels, c.views, cam, options);
        if (!r.success) continue;
        ++accepted[off][k];
        flipped[off][k] +=
            RotationAngleDeg(r.cam_from_object.rotation, truth.rotation) > 12;
      }
    }
  }
  for (int off = 0; off < 2; ++off) {
    EXPECT_EQ(flipped[off][0], 0)
        << (off ? "stray off the plane" : "stray on the plane") << ", of "
        << accepted[off][0] << " accepted";
    std::printf(
        "patch and a stray match %s: accepted %d, flipped %d; the stray "
        "match counted: accepted %d, flipped %d (of %d)\n",
        off ? "off its plane" : "on its plane", accepted[off][0],
        flipped[off][0], accepted[off][1], flipped[off][1], trials);
  }
  // The case is the hard one it stands for: counting the stray match, the
  // mirror pose is accepted.
  EXPECT_GT(flipped[0][1] + flipped[1][1], 0);
}

TEST(PoseOptions, CheckNamesTheFieldAndItsValue) {
  const std::vector<std::pair<std::string, std::function<void(PoseOptions*)>>>
      cases = {
          {"ransac: max_error_px = nan",
           [](PoseOptions* o) { o->ransac.max_error_px = std::nan(""); }},
          {"ransac: max_iterations = 0",
           [](PoseOptions* o) { o->ransac.max_iterations = 0; }},
          {"ransac: confidence = 1",
           [](PoseOptions* o) { o->ransac.confidence = 1; }},
          {"inlier_reproj_error_px = -1",
           [](PoseOptions* o) { o->inlier_reproj_error_px = -1; }},
          {"min_inliers = 3", [](PoseOptions* o) { o->min_inliers = 3; }},
          {"min_inlier_ratio = -0.5",
           [](PoseOptions* o) { o->min_inlier_ratio = -0.5; }},
          {"max_mean_reproj_error_px = 0",
           [](PoseOptions* o) { o->max_mean_reproj_error_px = 0; }},
          {"max_view_angle_deg = 0",
           [](PoseOptions* o) { o->max_view_angle_deg = 0; }},
          {"robust_loss_px = 0", [](PoseOptions* o) { o->robust_loss_px = 0; }},
          {"min_ambiguity_margin = -1",
           [](PoseOptions* o) { o->min_ambiguity_margin = -1; }},
          {"min_ambiguity_rms_ratio = 0.5",
           [](PoseOptions* o) { o->min_ambiguity_rms_ratio = 0.5; }},
          {"ambiguity_leave_out = -1",
           [](PoseOptions* o) { o->ambiguity_leave_out = -1; }},
          {"max_rotation_std_deg = -inf",
           [](PoseOptions* o) { o->max_rotation_std_deg = -INFINITY; }},
      };
  EXPECT_NO_THROW(PoseOptions().Check());
  for (const auto& [fragment, spoil] : cases) {
    PoseOptions o;
    spoil(&o);
    try {
      o.Check();
      ADD_FAILURE() << "accepted: " << fragment;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
          << e.what();
    }
  }
}

}  // namespace
}  // namespace scm
