#pragma once

// The project's robust-estimation loop: one RANSAC for every minimal solver
// it runs itself (Grunert's P3P, POSIT and any future one), in the pattern
// of COLMAP's RANSAC<Estimator> and PoseLib's RansacOptions -> stats.

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <vector>

namespace scm {

struct RansacOptions {
  double max_error_px = 4.0;  // Inlier threshold, pixels.
  int max_iterations = 2000;
  double confidence = 0.999;  // Of drawing one all-inlier sample.
  unsigned random_seed = 1;   // The sampler's.

  void Check() const;
};

struct RansacStats {
  int num_iterations = 0;
  int num_inliers = 0;
  // The iteration cap the loop ran under (RequiredIterations).
  int max_iterations = 0;
};

// Iterations that draw at least one all-inlier sample of `sample` points
// with probability `confidence` when `min_inliers` of `n` are inliers, at
// most `cap`. A model is accepted only with min_inliers inliers, so more
// iterations cannot find an acceptable one that these would miss (with few
// correspondences, as on frames without the object, the full cap would be
// spent for nothing).
int RequiredIterations(int n, int min_inliers, int sample, double confidence,
                       int cap);

template <typename Model>
struct RansacResult {
  Model model;
  std::vector<int> inliers;  // Indices of the data, ascending.
  RansacStats stats;
};

// An estimator supplies:
//   using Model = ...;
//   static constexpr int kSampleSize;
//   int NumData() const;
//   // The models of a minimal sample (kSampleSize distinct indices); none
//   // for a degenerate one.
//   std::vector<Model> Estimate(const int* sample) const;
//   // Squared errors of every datum under `model` (infinite: unusable).
//   void SquaredErrors(const Model& model, std::vector<double>* errors) const;
//   // A model from all inliers of the best sample, or nullopt to keep it
//   // (local optimisation); kept only when it has at least as many inliers.
//   std::optional<Model> Refit(const std::vector<int>& inliers) const;
//
// Samples are drawn by a seeded Mersenne Twister; every model of a sample
// is scored by its inlier count, and the iteration count adapts to the
// best inlier ratio so far, at most what a model with `min_inliers`
// inliers needs. nullopt when no model has kSampleSize inliers.
template <typename Estimator>
std::optional<RansacResult<typename Estimator::Model>> Ransac(
    const Estimator& estimator, const RansacOptions& options, int min_inliers) {
  using Model = typename Estimator::Model;
  constexpr int kSample = Estimator::kSampleSize;
  const int n = estimator.NumData();
  if (n < kSample) return std::nullopt;
  const double max_error2 = options.max_error_px * options.max_error_px;
  std::vector<double> errors;
  auto inliers_of = [&](const Model& model, std::vector<int>* inliers) {
    estimator.SquaredErrors(model, &errors);
    int count = 0;
    for (int i = 0; i < n; ++i) {
      if (!(errors[i] <= max_error2)) continue;
      ++count;
      if (inliers) inliers->push_back(i);
    }
    return count;
  };

  RansacStats stats;
  stats.max_iterations = RequiredIterations(
      n, min_inliers, kSample, options.confidence, options.max_iterations);
  std::mt19937 rng(options.random_seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  int best_count = 0;
  std::optional<Model> best;
  double needed = stats.max_iterations;
  int sample[kSample];
  for (; stats.num_iterations < needed &&
         stats.num_iterations < stats.max_iterations;
       ++stats.num_iterations) {
    for (int j = 0; j < kSample; ++j) {
      do {
        sample[j] = pick(rng);
      } while (std::find(sample, sample + j, sample[j]) != sample + j);
    }
    for (const Model& model : estimator.Estimate(sample)) {
      const int count = inliers_of(model, nullptr);
      if (count <= best_count) continue;
      best_count = count;
      best = model;
      const double w = static_cast<double>(count) / n;
      const double miss = 1 - std::pow(w, kSample);
      needed =
          miss <= 0 ? 0 : std::log(1 - options.confidence) / std::log(miss);
    }
  }
  if (!best || best_count < kSample) return std::nullopt;
  RansacResult<Model> result{*best, {}, stats};
  inliers_of(result.model, &result.inliers);
  if (std::optional<Model> refit = estimator.Refit(result.inliers)) {
    std::vector<int> inliers;
    if (inliers_of(*refit, &inliers) >=
        static_cast<int>(result.inliers.size())) {
      result.model = *refit;
      result.inliers = std::move(inliers);
    }
  }
  result.stats.num_inliers = static_cast<int>(result.inliers.size());
  return result;
}

}  // namespace scm
