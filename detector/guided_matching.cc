#include "detector/guided_matching.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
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

// A grid cell's key, for any signed cell coordinates (a predicted point
// may lie up to a radius outside the frame).
int64_t CellKey(int cx, int cy) {
  return static_cast<int64_t>(
      (static_cast<uint64_t>(static_cast<uint32_t>(cx)) << 32) |
      static_cast<uint32_t>(cy));
}

// The frame's keypoints in a grid of radius-sized cells.
class KeypointGrid {
 public:
  KeypointGrid(const FeatureSet& features, double cell) : cell_(cell) {
    for (int i = 0; i < static_cast<int>(features.size()); ++i) {
      const Keypoint& kp = features.keypoints[i];
      cells_[CellKey(Cell(kp.x), Cell(kp.y))].push_back(i);
    }
  }
  int Cell(double v) const { return static_cast<int>(std::floor(v / cell_)); }
  // The keypoints of the cell (cx, cy); null for an empty one.
  const std::vector<int>* At(int cx, int cy) const {
    const auto it = cells_.find(CellKey(cx, cy));
    return it == cells_.end() ? nullptr : &it->second;
  }

 private:
  double cell_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

// The two nearest keypoint descriptors to `descriptor` among the keypoints
// within radius_px of `px` (d1 <= d2; max() when there is none).
struct LocalNearest {
  float d1 = std::numeric_limits<float>::max();
  float d2 = std::numeric_limits<float>::max();
  int k1 = -1;
};

LocalNearest NearestWithin(const KeypointGrid& grid, const FeatureSet& features,
                           const uint8_t* descriptor, const Eigen::Vector2d& px,
                           double radius_px) {
  LocalNearest n;
  const double r2 = radius_px * radius_px;
  const int gx = grid.Cell(px.x()), gy = grid.Cell(px.y());
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const std::vector<int>* cell = grid.At(gx + dx, gy + dy);
      if (!cell) continue;
      for (int k : *cell) {
        const Keypoint& kp = features.keypoints[k];
        if ((Eigen::Vector2d(kp.x, kp.y) - px).squaredNorm() > r2) continue;
        const float d =
            SquaredDistance(features.descriptors.row(k).data(), descriptor);
        if (d < n.d1) {
          n.d2 = n.d1;
          n.d1 = d;
          n.k1 = k;
        } else if (d < n.d2) {
          n.d2 = d;
        }
      }
    }
  }
  return n;
}

// Where the pose projects a view's point, when the view faces the camera
// (its direction's cosine to the camera at least cos_view) and lands within
// radius_px of the frame.
std::optional<Eigen::Vector2d> PredictedPixel(
    const ObjectModel& model, const ModelView& view,
    const Rigid3d& cam_from_object, const Eigen::Vector3d& centre,
    const CameraIntrinsics& camera, double cos_view,
    const GuidedMatchingOptions& options) {
  const Eigen::Vector3d p = model.points[view.point_index].cast<double>();
  if ((centre - p).normalized().dot(view.direction.cast<double>()) < cos_view)
    return std::nullopt;
  const Eigen::Vector3d in_cam = cam_from_object * p;
  if (!(in_cam.z() > 0)) return std::nullopt;
  const Eigen::Vector2d px = camera.Project(in_cam);
  if (!(px.x() >= -options.radius_px &&
        px.x() < camera.width + options.radius_px &&
        px.y() >= -options.radius_px &&
        px.y() < camera.height + options.radius_px))
    return std::nullopt;
  return px;
}

// One match per model point from each keypoint's best (distance, view):
// the lowest distance, in keypoint order.
std::vector<GuidedMatch> OneMatchPerPoint(
    const ObjectModel& model,
    const std::vector<std::pair<float, int>>& best_for_keypoint) {
  std::unordered_map<uint32_t, std::pair<float, GuidedMatch>> per_point;
  for (int k = 0; k < static_cast<int>(best_for_keypoint.size()); ++k) {
    const auto [d, v] = best_for_keypoint[k];
    if (v < 0) continue;
    const uint32_t p = model.views[v].point_index;
    auto it = per_point.find(p);
    if (it == per_point.end() || d < it->second.first)
      per_point[p] = {d, GuidedMatch{k, v}};
  }
  std::vector<GuidedMatch> out;
  for (const auto& [p, dm] : per_point) out.push_back(dm.second);
  std::sort(out.begin(), out.end(),
            [](const GuidedMatch& a, const GuidedMatch& b) {
              return a.keypoint < b.keypoint;
            });
  return out;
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
    const CameraIntrinsics& camera, const GuidedMatchingOptions& options,
    int* predicted_points) {
  if (predicted_points) *predicted_points = 0;
  if (features.size() == 0 ||
      (!nearest.empty() && nearest.size() != features.size()))
    return {};
  std::vector<bool> predicted;
  if (predicted_points) predicted.assign(model.points.size(), false);
  const KeypointGrid grid(features, options.radius_px);
  const float ratio2 =
      static_cast<float>(options.max_ratio * options.max_ratio);
  // Best match per keypoint: (distance, view).
  std::vector<std::pair<float, int>> best_for_keypoint(
      features.size(), {std::numeric_limits<float>::max(), -1});
  for (const PredictedView& p :
       PredictViews(model, cam_from_object, camera, options)) {
    const int v = p.view;
    if (predicted_points && !predicted[model.views[v].point_index]) {
      predicted[model.views[v].point_index] = true;
      ++*predicted_points;
    }
    const LocalNearest n =
        NearestWithin(grid, features, model.descriptors.row(v).data(), p.pixel,
                      options.radius_px);
    if (n.k1 < 0 ||
        !(n.d1 < ratio2 * n.d2 || n.d2 == std::numeric_limits<float>::max()))
      continue;
    // Among the keypoint's two nearest model descriptors overall (the index
    // search is approximate: its second distance bounds from above).
    if (!nearest.empty()) {
      const NearestTwo& nn = nearest[n.k1];
      const bool is_nearest = nn.first == model_row_offset + v;
      if (!is_nearest && !(nn.second >= 0 && n.d1 <= nn.second_d2)) continue;
    }
    if (n.d1 < best_for_keypoint[n.k1].first)
      best_for_keypoint[n.k1] = {n.d1, v};
  }
  return OneMatchPerPoint(model, best_for_keypoint);
}

std::vector<PredictedView> PredictViews(const ObjectModel& model,
                                        const Rigid3d& cam_from_object,
                                        const CameraIntrinsics& camera,
                                        const GuidedMatchingOptions& options) {
  const Eigen::Vector3d centre = cam_from_object.SourceCentreOfTarget();
  const double cos_view = std::cos(options.max_view_angle_deg * M_PI / 180.0);
  std::vector<PredictedView> out;
  for (int v = 0; v < static_cast<int>(model.views.size()); ++v) {
    const std::optional<Eigen::Vector2d> px =
        PredictedPixel(model, model.views[v], cam_from_object, centre, camera,
                       cos_view, options);
    if (px) out.push_back({v, *px});
  }
  return out;
}

namespace {

// A pose's predicted views in a grid of radius-sized cells, for the
// nearest of their descriptors to a keypoint among those predicted near it.
class PredictionGrid {
 public:
  PredictionGrid(const ObjectModel& model, std::vector<PredictedView> views,
                 double radius)
      : model_(model), views_(std::move(views)), radius_(radius) {
    for (int i = 0; i < static_cast<int>(views_.size()); ++i)
      cells_[CellKey(Cell(views_[i].pixel.x()), Cell(views_[i].pixel.y()))]
          .push_back(i);
  }
  // The smallest squared descriptor distance from `descriptor` to a view
  // predicted within the radius of `px`; max() when none is.
  float Nearest(const uint8_t* descriptor, const Eigen::Vector2d& px) const {
    float best = std::numeric_limits<float>::max();
    const int gx = Cell(px.x()), gy = Cell(px.y());
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const auto it = cells_.find(CellKey(gx + dx, gy + dy));
        if (it == cells_.end()) continue;
        for (const int i : it->second) {
          if ((views_[i].pixel - px).squaredNorm() > radius_ * radius_)
            continue;
          best = std::min(
              best,
              SquaredDistance(model_.descriptors.row(views_[i].view).data(),
                              descriptor));
        }
      }
    }
    return best;
  }

 private:
  int Cell(double v) const { return static_cast<int>(std::floor(v / radius_)); }
  const ObjectModel& model_;
  std::vector<PredictedView> views_;
  double radius_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

}  // namespace

PoseVotes VoteBetweenPoses(const ObjectModel& model_a, const Rigid3d& pose_a,
                           const ObjectModel& model_b, const Rigid3d& pose_b,
                           const FeatureSet& features,
                           const CameraIntrinsics& camera,
                           const GuidedMatchingOptions& options) {
  PoseVotes votes;
  const PredictionGrid a(model_a,
                         PredictViews(model_a, pose_a, camera, options),
                         options.radius_px);
  const PredictionGrid b(model_b,
                         PredictViews(model_b, pose_b, camera, options),
                         options.radius_px);
  const float ratio2 =
      static_cast<float>(options.max_ratio * options.max_ratio);
  for (int k = 0; k < static_cast<int>(features.size()); ++k) {
    const Keypoint& kp = features.keypoints[k];
    const Eigen::Vector2d px(kp.x, kp.y);
    const uint8_t* descriptor = features.descriptors.row(k).data();
    const float da = a.Nearest(descriptor, px);
    if (da == std::numeric_limits<float>::max()) continue;
    const float db = b.Nearest(descriptor, px);
    if (db == std::numeric_limits<float>::max()) continue;
    if (da < ratio2 * db)
      ++votes.a;
    else if (db < ratio2 * da)
      ++votes.b;
  }
  return votes;
}

}  // namespace scm
