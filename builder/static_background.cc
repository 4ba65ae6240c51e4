#include "builder/static_background.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_map>
#include <vector>

namespace scm {
namespace {

// Keypoints of one image bucketed on a grid of radius-sized cells.
class KeypointGrid {
 public:
  KeypointGrid(const std::vector<Keypoint>& keypoints, double cell)
      : cell_(cell) {
    for (size_t i = 0; i < keypoints.size(); ++i) {
      cells_[Key(CellOf(keypoints[i].x), CellOf(keypoints[i].y))].push_back(
          static_cast<int>(i));
    }
  }
  // Whether pred(index) holds for a keypoint in the 3 x 3 cells around
  // (x, y); stops at the first that does.
  template <typename Pred>
  bool AnyNear(float x, float y, Pred&& pred) const {
    const int cx = CellOf(x), cy = CellOf(y);
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        auto it = cells_.find(Key(cx + dx, cy + dy));
        if (it == cells_.end()) continue;
        for (int i : it->second)
          if (pred(i)) return true;
      }
    }
    return false;
  }

 private:
  int CellOf(float v) const { return static_cast<int>(std::floor(v / cell_)); }
  static int64_t Key(int x, int y) {
    return (static_cast<int64_t>(x) << 32) ^ static_cast<uint32_t>(y);
  }
  double cell_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

double AngleDiffDeg(float a, float b) {
  double d = std::fmod(std::abs(static_cast<double>(a) - b), 2 * M_PI);
  if (d > M_PI) d = 2 * M_PI - d;
  return d * 180 / M_PI;
}

// When two keypoints of different images are the same fixed feature.
struct StaticMatchLimits {
  double r2;       // Squared radius, pixels^2.
  int64_t max_d2;  // Squared descriptor distance, quantized units.
  double max_scale_ratio;
  double max_orientation_diff_deg;
};

StaticMatchLimits LimitsOf(const StaticSuppressionOptions& options) {
  return {options.radius_px * options.radius_px,
          static_cast<int64_t>(
              std::pow(options.max_descriptor_distance * 512.0, 2)),
          options.max_scale_ratio, options.max_orientation_diff_deg};
}

// Whether keypoint m of fj matches `a` (descriptor da): near in position,
// scale, orientation and descriptor.
bool SameFeature(const Keypoint& a, const uint8_t* da, const FeatureSet& fj,
                 int m, const StaticMatchLimits& limits) {
  const Keypoint& b = fj.keypoints[m];
  const double dx = a.x - b.x, dy = a.y - b.y;
  if (dx * dx + dy * dy > limits.r2) return false;
  const double ratio =
      a.scale > b.scale ? a.scale / b.scale : b.scale / a.scale;
  if (ratio > limits.max_scale_ratio) return false;
  if (AngleDiffDeg(a.orientation, b.orientation) >
      limits.max_orientation_diff_deg)
    return false;
  const uint8_t* db = fj.descriptors.row(m).data();
  int64_t d2 = 0;
  for (int c = 0; c < 128 && d2 <= limits.max_d2; ++c) {
    const int d = static_cast<int>(da[c]) - static_cast<int>(db[c]);
    d2 += d * d;
  }
  return d2 <= limits.max_d2;
}

// Image i's static keypoints: those with the same feature in at least
// min_images (and min_image_fraction) of the other images of its size.
std::vector<bool> StaticInImage(size_t i,
                                const std::vector<FeatureSet>& features,
                                const std::vector<cv::Size>& sizes,
                                const std::vector<KeypointGrid>& grids,
                                const StaticSuppressionOptions& options) {
  const FeatureSet& fi = features[i];
  std::vector<bool> is_static(fi.size(), false);
  std::vector<size_t> others;
  for (size_t j = 0; j < features.size(); ++j)
    if (j != i && sizes[j] == sizes[i]) others.push_back(j);
  const int needed = std::max(
      options.min_images,
      static_cast<int>(std::ceil(options.min_image_fraction * others.size())));
  if (static_cast<int>(others.size()) < needed) return is_static;
  const StaticMatchLimits limits = LimitsOf(options);
  for (size_t k = 0; k < fi.size(); ++k) {
    const Keypoint& a = fi.keypoints[k];
    const uint8_t* da = fi.descriptors.row(static_cast<Eigen::Index>(k)).data();
    int found = 0;
    for (size_t idx = 0; idx < others.size(); ++idx) {
      // Stop early once the answer is known either way.
      if (found >= needed ||
          found + static_cast<int>(others.size() - idx) < needed)
        break;
      const size_t j = others[idx];
      const FeatureSet& fj = features[j];
      if (grids[j].AnyNear(a.x, a.y, [&](int m) {
            return SameFeature(a, da, fj, m, limits);
          }))
        ++found;
    }
    is_static[k] = found >= needed;
  }
  return is_static;
}

}  // namespace

void StaticSuppressionOptions::Check() const {
  if (!(radius_px > 0) || !(max_scale_ratio >= 1) ||
      !(max_orientation_diff_deg > 0) || !(max_descriptor_distance > 0) ||
      !(min_image_fraction > 0 && min_image_fraction <= 1) || min_images < 1 ||
      !(min_static_fraction >= 0)) {
    throw std::invalid_argument("static suppression: option out of range");
  }
}

nlohmann::json StaticSuppressionOptions::Fingerprint() const {
  // The binding lists every field: a field added to the struct stops this
  // compiling until it is written here too.
  const auto& [enabled, radius_px, max_scale_ratio, max_orientation_diff_deg,
               max_descriptor_distance, min_image_fraction, min_images,
               min_static_fraction] = *this;
  return {enabled,
          radius_px,
          max_scale_ratio,
          max_orientation_diff_deg,
          max_descriptor_distance,
          min_image_fraction,
          min_images,
          min_static_fraction};
}

StaticSuppressionReport FindStaticFeatures(
    const std::vector<FeatureSet>& features, const std::vector<cv::Size>& sizes,
    const StaticSuppressionOptions& options) {
  options.Check();
  if (features.size() != sizes.size()) {
    throw std::invalid_argument(
        "FindStaticFeatures: features and sizes differ in count");
  }
  const size_t n = features.size();
  StaticSuppressionReport report;
  report.is_static.resize(n);
  for (size_t i = 0; i < n; ++i) {
    report.is_static[i].assign(features[i].size(), false);
    report.num_features += static_cast<int64_t>(features[i].size());
  }
  if (!options.enabled || n < 3) return report;
  std::vector<KeypointGrid> grids;
  grids.reserve(n);
  for (size_t i = 0; i < n; ++i)
    grids.emplace_back(features[i].keypoints, options.radius_px);
  for (size_t i = 0; i < n; ++i) {
    report.is_static[i] = StaticInImage(i, features, sizes, grids, options);
    report.num_static += std::count(report.is_static[i].begin(),
                                    report.is_static[i].end(), true);
  }
  report.applied =
      report.num_features > 0 &&
      report.num_static >= options.min_static_fraction * report.num_features;
  if (!report.applied) {
    for (auto& v : report.is_static) std::fill(v.begin(), v.end(), false);
  }
  return report;
}

FeatureSet RemoveFlagged(const FeatureSet& features,
                         const std::vector<bool>& flagged) {
  FeatureSet out;
  const size_t kept = std::count(flagged.begin(), flagged.end(), false);
  out.descriptors.resize(static_cast<Eigen::Index>(kept), 128);
  for (size_t i = 0; i < features.size(); ++i) {
    if (flagged[i]) continue;
    out.descriptors.row(static_cast<Eigen::Index>(out.keypoints.size())) =
        features.descriptors.row(static_cast<Eigen::Index>(i));
    out.keypoints.push_back(features.keypoints[i]);
  }
  return out;
}

}  // namespace scm
