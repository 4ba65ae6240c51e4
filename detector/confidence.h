#pragma once

// A calibrated confidence for a detection: the probability that its pose is
// within 5 degrees and 5% of the distance of the truth, from a logistic
// model over figures every detection has (inliers, their error against the
// model's own reconstruction error, pose uncertainty, inlier ratio, guided
// matching). The weights are fitted on rendered frames
// (scm-fit-confidence, docs/RESULTS.md) and checked on real ones.

#include <array>

namespace scm {

struct Detection;
struct ObjectModel;

constexpr int kNumConfidenceFeatures = 5;
using ConfidenceFeatures = std::array<double, kNumConfidenceFeatures>;

// The figures the confidence is computed from:
//   log(inliers), mean reprojection error / the model's noise,
//   log(first-order rotation standard deviation in degrees),
//   inliers / gated matches, 1 when found by guided matching.
// `noise_px` is the model's mean point reprojection error from its
// reconstruction (ModelNoisePx).
ConfidenceFeatures ConfidenceFeaturesOf(const Detection& detection,
                                        double noise_px);

// The logistic model: sigmoid(w0 + w . features), in (0, 1). `weights` has
// kNumConfidenceFeatures + 1 entries, the intercept first.
double ConfidenceFromFeatures(
    const ConfidenceFeatures& features,
    const std::array<double, kNumConfidenceFeatures + 1>& weights);

// With the project's fitted weights.
double DetectionConfidence(const Detection& detection, double noise_px);

// The model's keypoint noise: the mean reprojection error of its points in
// the reconstruction, pixels, at least 0.1 (a model without statistics
// gets 0.5, a typical real capture).
double ModelNoisePx(const ObjectModel& model);

}  // namespace scm
