#include "detector/confidence.h"

#include <algorithm>
#include <cmath>

#include "common/model.h"
#include "detector/detector.h"

namespace scm {
namespace {

// Fitted by scm-fit-confidence (logistic regression, --l2 1) on the
// rendered evaluation frames of scripts/evaluate.sh (scm-synth frames
// --seed 5 and --seed 6, 300 each, 0-80% occlusion) detected with a
// relaxed verification (--min-inliers 6, and --min-inliers 5 --ratio 0.9)
// so that wrong poses are among the samples. Refitted on 2026-12-18 for
// the coarse-first search (DetectorOptions::coarse_first), whose poses from
// the coarse octave the earlier weights (0.940165, 1.95745, -2.30591,
// -0.25515, 0.615528, -0.939008) underrated: 1079 poses, 55 wrong; in
// sample, expected calibration error 0.020 against 0.077 with the earlier
// weights (docs/experiments.md). Intercept, then the weights of
// ConfidenceFeaturesOf's figures in order.
constexpr std::array<double, kNumConfidenceFeatures + 1> kWeights = {
    0.677958, 2.14665, -1.64743, 0.230674, 1.27364, -2.76886};

}  // namespace

ConfidenceFeatures ConfidenceFeaturesOf(const Detection& d, double noise_px) {
  const double inliers = std::max(1, d.num_inliers);
  return {std::log(inliers), d.mean_reproj_px / std::max(0.1, noise_px),
          std::log(std::clamp(d.rotation_std_deg, 1e-3, 180.0)),
          std::min(1.0, inliers / std::max(1, d.num_gated)),
          d.guided ? 1.0 : 0.0};
}

double ConfidenceFromFeatures(
    const ConfidenceFeatures& features,
    const std::array<double, kNumConfidenceFeatures + 1>& weights) {
  double z = weights[0];
  for (int i = 0; i < kNumConfidenceFeatures; ++i)
    z += weights[i + 1] * features[i];
  return 1.0 / (1.0 + std::exp(-z));
}

double DetectionConfidence(const Detection& detection, double noise_px) {
  return ConfidenceFromFeatures(ConfidenceFeaturesOf(detection, noise_px),
                                kWeights);
}

double ModelNoisePx(const ObjectModel& model) {
  if (model.stats.empty()) return 0.5;
  double sum = 0;
  for (const PointStats& s : model.stats) sum += s.reproj_error_px;
  return std::max(0.1, sum / model.stats.size());
}

}  // namespace scm
