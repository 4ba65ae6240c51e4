#include "detector/confidence.h"

#include <gtest/gtest.h>

#include "common/model.h"
#include "detector/detector.h"

namespace scm {
namespace {

Detection MakeDetection(int inliers, int gated, double reproj_px,
                        double rotation_std_deg, bool guided) {
  Detection d;
  d.num_inliers = inliers;
  d.num_gated = gated;
  d.mean_reproj_px = reproj_px;
  d.rotation_std_deg = rotation_std_deg;
  d.guided = guided;
  return d;
}

TEST(Confidence, FeaturesAreTheDocumentedFigures) {
  const ConfidenceFeatures f =
      ConfidenceFeaturesOf(MakeDetection(20, 40, 0.6, 0.5, true), 0.3);
  EXPECT_NEAR(f[0], std::log(20.0), 1e-12);
  EXPECT_NEAR(f[1], 2.0, 1e-12);
  EXPECT_NEAR(f[2], std::log(0.5), 1e-12);
  EXPECT_NEAR(f[3], 0.5, 1e-12);
  EXPECT_EQ(f[4], 1.0);
  // Degenerate figures stay finite.
  const ConfidenceFeatures g =
      ConfidenceFeaturesOf(MakeDetection(0, 0, 0, 0, false), 0);
  for (double v : g) EXPECT_TRUE(std::isfinite(v));
}

TEST(Confidence, LogisticOfTheWeightedFigures) {
  const ConfidenceFeatures f = {1, 2, 3, 4, 5};
  EXPECT_DOUBLE_EQ(ConfidenceFromFeatures(f, {0, 0, 0, 0, 0, 0}), 0.5);
  // w0 + w.f = 1 + 0 * 1 - 1 * 2 = -1.
  EXPECT_NEAR(ConfidenceFromFeatures(f, {1, 0, -1, 0, 0, 0}),
              1.0 / (1.0 + std::exp(1.0)), 1e-12);
}

// The fitted weights order detections the way the evidence does: more
// inliers, a smaller error and a smaller uncertainty mean more confidence.
TEST(Confidence, FittedWeightsFollowTheEvidence) {
  const double few =
      DetectionConfidence(MakeDetection(13, 30, 0.4, 1, false), 0.25);
  const double many =
      DetectionConfidence(MakeDetection(150, 170, 0.4, 0.2, false), 0.25);
  const double imprecise =
      DetectionConfidence(MakeDetection(13, 30, 1.2, 1, false), 0.25);
  EXPECT_GT(many, few);
  EXPECT_GT(few, imprecise);
  EXPECT_GT(many, 0.95);
  for (double c : {few, many, imprecise}) {
    EXPECT_GT(c, 0);
    EXPECT_LT(c, 1);
  }
}

TEST(Confidence, ModelNoiseIsTheMeanPointError) {
  ObjectModel m;
  EXPECT_EQ(ModelNoisePx(m), 0.5);  // No statistics.
  m.stats.resize(4);
  for (int i = 0; i < 4; ++i) m.stats[i].reproj_error_px = 0.1f * (i + 1);
  EXPECT_NEAR(ModelNoisePx(m), 0.25, 1e-6);
  for (PointStats& s : m.stats) s.reproj_error_px = 0;
  EXPECT_EQ(ModelNoisePx(m), 0.1);  // The floor.
}

}  // namespace
}  // namespace scm
