#include "detector/guided_matching.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unordered_map>

#include "common/options_check.h"

namespace scm {
namespace {

float SquaredDistance(const uint8_t* a, const uint8_t* b) {
  int32_t sum = 0;
  for (int i = 0; i < 128; ++i) {
    const int32_t d = static_cast<int32_t>(a[i]) - static_cast<int32_t>(b[i]);
    sum += d * d;
  }
  return static_cast<float>(sum);
}

}  // namespace

void GuidedMatchingOptions::Check() const {
  const char* s = "guided matching";
  RequireOption(min_seed_inliers >= 4, s, "min_seed_inliers", min_seed_inliers,
                ">= 4");
  RequireOption(radius_px > 0, s, "radius_px", radius_px, "> 0");
  RequireOption(max_ratio > 0 && max_ratio <= 1, s, "max_ratio", max_ratio,
                "in (0, 1]");
  RequireOption(max_view_angle_deg > 0 && max_view_angle_deg <= 180, s,
                "max_view_angle_deg", max_view_angle_deg, "in (0, 180]");
}

std::vector<GuidedMatch> MatchGuidedByPose(
    const ObjectModel& model, int model_row_offset, const FeatureSet& features,
    const std::vector<NearestTwo>& nearest, const Rigid3d& cam_from_object,
    const CameraIntrinsics& camera, const GuidedMatchingOptions& options) {
  std::vector<GuidedMatch> out;
  if (features.size() == 0 ||
      (!nearest.empty() && nearest.size() != features.size()))
    return out;
  // Keypoints in a grid of radius-sized cells.
  const double cell = options.radius_px;
  auto key = [](int cx, int cy) {
    return (static_cast<int64_t>(cx) << 32) ^ static_cast<uint32_t>(cy);
  };
  std::unordered_map<int64_t, std::vector<int>> grid;
  for (int i = 0; i < static_cast<int>(features.size()); ++i) {
    const Keypoint& kp = features.keypoints[i];
    grid[key(static_cast<int>(std::floor(kp.x / cell)),
             static_cast<int>(std::floor(kp.y / cell)))]
        .push_back(i);
  }
  const Eigen::Vector3d centre = cam_from_object.SourceCentreOfTarget();
  const double cos_view = std::cos(options.max_view_angle_deg * M_PI / 180.0);
  const float ratio2 =
      static_cast<float>(options.max_ratio * options.max_ratio);
  const double r2 = options.radius_px * options.radius_px;
  // Best match per keypoint: (distance, view).
  std::vector<std::pair<float, int>> best_for_keypoint(
      features.size(), {std::numeric_limits<float>::max(), -1});
  for (int v = 0; v < static_cast<int>(model.views.size()); ++v) {
    const ModelView& view = model.views[v];
    const Eigen::Vector3d p = model.points[view.point_index].cast<double>();
    if ((centre - p).normalized().dot(view.direction.cast<double>()) < cos_view)
      continue;
    const Eigen::Vector3d in_cam = cam_from_object * p;
    if (!(in_cam.z() > 0)) continue;
    const Eigen::Vector2d px = camera.Project(in_cam);
    if (!(px.x() >= -options.radius_px &&
          px.x() < camera.width + options.radius_px &&
          px.y() >= -options.radius_px &&
          px.y() < camera.height + options.radius_px))
      continue;
    const int gx = static_cast<int>(std::floor(px.x() / cell));
    const int gy = static_cast<int>(std::floor(px.y() / cell));
    float d1 = std::numeric_limits<float>::max(), d2 = d1;
    int k1 = -1;
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const auto it = grid.find(key(gx + dx, gy + dy));
        if (it == grid.end()) continue;
        for (int k : it->second) {
          const Keypoint& kp = features.keypoints[k];
          if ((Eigen::Vector2d(kp.x, kp.y) - px).squaredNorm() > r2) continue;
          const float d = SquaredDistance(features.descriptors.row(k).data(),
                                          model.descriptors.row(v).data());
          if (d < d1) {
            d2 = d1;
            d1 = d;
            k1 = k;
          } else if (d < d2) {
            d2 = d;
          }
        }
      }
    }
    if (k1 < 0 ||
        !(d1 < ratio2 * d2 || d2 == std::numeric_limits<float>::max()))
      continue;
    // Among the keypoint's two nearest model descriptors overall (the index
    // search is approximate: its second distance bounds from above).
    if (!nearest.empty()) {
      const NearestTwo& nn = nearest[k1];
      const bool is_nearest = nn.first == model_row_offset + v;
      if (!is_nearest && !(nn.second >= 0 && d1 <= nn.second_d2)) continue;
    }
    if (d1 < best_for_keypoint[k1].first) best_for_keypoint[k1] = {d1, v};
  }
  // One match per model point: the lowest distance.
  std::unordered_map<uint32_t, std::pair<float, GuidedMatch>> per_point;
  for (int k = 0; k < static_cast<int>(features.size()); ++k) {
    const auto [d, v] = best_for_keypoint[k];
    if (v < 0) continue;
    const uint32_t p = model.views[v].point_index;
    auto it = per_point.find(p);
    if (it == per_point.end() || d < it->second.first)
      per_point[p] = {d, GuidedMatch{k, v}};
  }
  for (const auto& [p, dm] : per_point) out.push_back(dm.second);
  std::sort(out.begin(), out.end(),
            [](const GuidedMatch& a, const GuidedMatch& b) {
              return a.keypoint < b.keypoint;
            });
  return out;
}

}  // namespace scm
