#include "detector/guided_matching.h"

#include <random>
#include <utility>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

// A model of random points with random descriptors, and a frame whose
// keypoints are the points' projections (same descriptors, slightly
// perturbed) plus clutter keypoints with unrelated descriptors.
struct Scenario {
  ObjectModel model;
  FeatureSet features;
  std::vector<NearestTwo> nearest;
  std::vector<int> keypoint_of_view;  // -1 when not visible.
};

const CameraIntrinsics kCamera = CameraIntrinsics::Pinhole(640, 480, 600);
const Rigid3d kTruth(AngleAxisDeg(20, {0.3, 1, 0}),
                     Eigen::Vector3d(10, 5, 600));

Scenario Make() {
  auto& rng = test::TestRng();
  std::uniform_real_distribution<float> u(-80, 80);
  std::uniform_int_distribution<int> byte(0, 255), jitter(-3, 3);
  std::uniform_real_distribution<float> ux(0, 640), uy(0, 480);
  Scenario s;
  const int n = 150;
  s.model.descriptors.resize(n, 128);
  const Eigen::Vector3d centre = kTruth.SourceCentreOfTarget();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f p(u(rng), u(rng), u(rng));
    s.model.points.push_back(p);
    ModelView v;
    v.point_index = i;
    v.direction = (centre - p.cast<double>()).normalized().cast<float>();
    s.model.views.push_back(v);
    for (int d = 0; d < 128; ++d) s.model.descriptors(i, d) = byte(rng);
  }
  std::vector<Eigen::Matrix<uint8_t, 1, 128>> rows;
  auto add = [&](float x, float y, const Eigen::Matrix<uint8_t, 1, 128>& d) {
    Keypoint kp;
    kp.x = x;
    kp.y = y;
    s.features.keypoints.push_back(kp);
    rows.push_back(d);
  };
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d px =
        kCamera.Project(kTruth * s.model.points[i].cast<double>());
    Eigen::Matrix<uint8_t, 1, 128> d = s.model.descriptors.row(i);
    for (int k = 0; k < 128; ++k)
      d[k] = static_cast<uint8_t>(std::clamp(d[k] + jitter(rng), 0, 255));
    s.keypoint_of_view.push_back(static_cast<int>(s.features.size()));
    add(static_cast<float>(px.x() + 0.5), static_cast<float>(px.y() - 0.5), d);
  }
  for (int i = 0; i < 400; ++i) {
    Eigen::Matrix<uint8_t, 1, 128> d;
    for (int k = 0; k < 128; ++k) d[k] = static_cast<uint8_t>(byte(rng));
    add(ux(rng), uy(rng), d);
  }
  s.features.descriptors.resize(static_cast<Eigen::Index>(rows.size()), 128);
  for (size_t i = 0; i < rows.size(); ++i)
    s.features.descriptors.row(i) = rows[i];
  const NearestNeighborIndex index(s.model.descriptors,
                                   NearestNeighborIndex::Method::kExact);
  s.nearest = index.Search(s.features.descriptors);
  return s;
}

// Matches that pair a point with its own projection's keypoint, and others.
std::pair<int, int> CountRightAndWrong(const Scenario& s,
                                       const std::vector<GuidedMatch>& m) {
  int right = 0, wrong = 0;
  for (const GuidedMatch& g : m) {
    (s.keypoint_of_view[g.view] == g.keypoint ? right : wrong)++;
  }
  return {right, wrong};
}

TEST(MatchGuidedByPose, RecoversTheMatchesNearASeedPose) {
  const Scenario s = Make();
  // A seed pose a little off (about 2 px at the object).
  const Rigid3d seed(kTruth.rotation * AngleAxisDeg(0.2, {0, 1, 0}),
                     kTruth.translation + Eigen::Vector3d(1, -1, 3));
  const std::vector<GuidedMatch> m =
      MatchGuidedByPose(s.model, 0, s.features, s.nearest, seed, kCamera,
                        GuidedMatchingOptions());
  const auto [right, wrong] = CountRightAndWrong(s, m);
  // Points facing away from the camera (view vectors are exact here, so
  // all face it) are all projected.
  EXPECT_GE(right, 140) << "of 150";
  EXPECT_EQ(wrong, 0);
}

TEST(MatchGuidedByPose, AWrongSeedFindsAlmostNothing) {
  const Scenario s = Make();
  const Rigid3d seed(kTruth.rotation * AngleAxisDeg(25, {1, 0, 0}),
                     kTruth.translation);
  const std::vector<GuidedMatch> m =
      MatchGuidedByPose(s.model, 0, s.features, s.nearest, seed, kCamera,
                        GuidedMatchingOptions());
  // Only points near the rotation axis stay within the radius; what is
  // found is still right (descriptors must agree too).
  const auto [right, wrong] = CountRightAndWrong(s, m);
  EXPECT_LE(right, 20);
  EXPECT_EQ(wrong, 0);
}

TEST(MatchGuidedByPose, ChecksOptions) {
  GuidedMatchingOptions o;
  o.radius_px = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = GuidedMatchingOptions();
  o.min_seed_inliers = 3;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

// Two models of one object's points (twins): where their descriptors are
// the same (a shared label) the frame's keypoints vote for neither; where
// they differ the keypoints vote for the model whose descriptors they
// carry, whichever pose is given first.
TEST(VoteBetweenPoses, SharedLabelGivesNoVotesAndTheOtherFacesDecide) {
  const Scenario s = Make();
  ObjectModel twin = s.model;
  auto& rng = test::TestRng();
  std::uniform_int_distribution<int> byte(0, 255);
  // The twin's first 100 points carry the frame's descriptors too; its
  // last 50 are other texture.
  for (int i = 100; i < 150; ++i)
    for (int d = 0; d < 128; ++d) twin.descriptors(i, d) = byte(rng);
  const GuidedMatchingOptions options;
  const PoseVotes votes = VoteBetweenPoses(s.model, kTruth, twin, kTruth,
                                           s.features, kCamera, options);
  // Every visible point of the last 50 votes for the frame's model, and
  // (nearly) none of the shared ones for either.
  int visible_other = 0;
  for (int i = 100; i < 150; ++i) visible_other += s.keypoint_of_view[i] >= 0;
  EXPECT_GE(votes.a, visible_other - 2);
  EXPECT_LE(votes.a, visible_other + 5);
  EXPECT_LE(votes.b, 3);
  const PoseVotes swapped = VoteBetweenPoses(twin, kTruth, s.model, kTruth,
                                             s.features, kCamera, options);
  EXPECT_EQ(swapped.a, votes.b);
  EXPECT_EQ(swapped.b, votes.a);
  // A pose elsewhere predicts no surface where the object is: no votes.
  const Rigid3d away(kTruth.rotation,
                     kTruth.translation + Eigen::Vector3d(2000, 0, 0));
  const PoseVotes apart = VoteBetweenPoses(s.model, kTruth, twin, away,
                                           s.features, kCamera, options);
  EXPECT_EQ(apart.a + apart.b, 0);
}

}  // namespace
}  // namespace scm
