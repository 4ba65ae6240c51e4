#include "builder/self_detection.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

#include "common/nearest_neighbors.h"

namespace scm {

void SelfDetectionOptions::Check() const {
  if (min_photos < 0)
    throw std::invalid_argument("--min-photos-found must be 0 or more, not " +
                                std::to_string(min_photos));
  if (!(max_ratio > 0 && max_ratio <= 1))
    throw std::invalid_argument("self-detection: ratio outside (0, 1]");
  if (!(max_pixel_error > 0))
    throw std::invalid_argument("self-detection: pixel error <= 0");
}

std::vector<int> CountSelfDetections(const ObjectModel& model,
                                     const std::vector<FeatureSet>& photos,
                                     const SelfDetectionOptions& options) {
  options.Check();
  if (photos.size() != model.cameras.size()) {
    throw std::invalid_argument(
        "self-detection: " + std::to_string(photos.size()) + " photos for " +
        std::to_string(model.cameras.size()) + " cameras");
  }
  std::vector<int> found(model.points.size(), 0);
  if (model.views.size() < 2) return found;
  // The detector's default search and ratio test.
  const NearestNeighborIndex index(
      model.descriptors,
      AutoSearchMethod(static_cast<long>(model.views.size())));
  std::vector<int64_t> point_of_row(model.views.size());
  for (size_t v = 0; v < model.views.size(); ++v)
    point_of_row[v] = model.views[v].point_index;
  const double max_error2 = options.max_pixel_error * options.max_pixel_error;
  // The photo index that last counted a point: once per photo.
  std::vector<int> counted_in(model.points.size(), -1);
  for (size_t c = 0; c < photos.size(); ++c) {
    const FeatureSet& photo = photos[c];
    if (photo.size() == 0) continue;
    if (static_cast<size_t>(photo.descriptors.rows()) != photo.size()) {
      throw std::invalid_argument("self-detection: photo " + std::to_string(c) +
                                  " has keypoints and descriptors apart");
    }
    const ModelCamera& camera = model.cameras[c];
    const std::vector<DescriptorMatch> matches = DistinctiveMatches(
        index.Search(photo.descriptors), point_of_row, options.max_ratio);
    for (const DescriptorMatch& m : matches) {
      const size_t q = static_cast<size_t>(m.query);
      const uint32_t point = model.views[m.row].point_index;
      if (counted_in[point] == static_cast<int>(c)) continue;
      const Eigen::Vector3d x =
          camera.cam_from_object * model.points[point].cast<double>();
      if (!(x.z() > 0)) continue;
      const Eigen::Vector2d pixel = camera.intrinsics.Project(x);
      const Eigen::Vector2d keypoint(photo.keypoints[q].x,
                                     photo.keypoints[q].y);
      if ((pixel - keypoint).squaredNorm() > max_error2) continue;
      counted_in[point] = static_cast<int>(c);
      ++found[point];
    }
  }
  return found;
}

void KeepPoints(ObjectModel* model, const std::vector<bool>& keep) {
  if (keep.size() != model->points.size())
    throw std::invalid_argument("KeepPoints: one flag per point needed");
  if (!model->quantizer.empty())
    throw std::invalid_argument(
        "KeepPoints: the descriptors are quantized; select points first");
  std::vector<int64_t> new_index(model->points.size(), -1);
  std::vector<Eigen::Vector3f> points;
  std::vector<PointStats> stats;
  for (size_t i = 0; i < keep.size(); ++i) {
    if (!keep[i]) continue;
    new_index[i] = static_cast<int64_t>(points.size());
    points.push_back(model->points[i]);
    stats.push_back(model->stats[i]);
  }
  std::vector<ModelView> views;
  std::vector<Eigen::Index> rows;
  for (size_t v = 0; v < model->views.size(); ++v) {
    const int64_t p = new_index[model->views[v].point_index];
    if (p < 0) continue;
    ModelView view = model->views[v];
    view.point_index = static_cast<uint32_t>(p);
    views.push_back(view);
    rows.push_back(static_cast<Eigen::Index>(v));
  }
  DescriptorMatrix descriptors(static_cast<Eigen::Index>(rows.size()), 128);
  for (size_t r = 0; r < rows.size(); ++r)
    descriptors.row(static_cast<Eigen::Index>(r)) =
        model->descriptors.row(rows[r]);
  model->points = std::move(points);
  model->stats = std::move(stats);
  model->views = std::move(views);
  model->descriptors = std::move(descriptors);
  model->bbox_min =
      Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
  model->bbox_max =
      Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
  for (const Eigen::Vector3f& p : model->points) {
    model->bbox_min = model->bbox_min.cwiseMin(p);
    model->bbox_max = model->bbox_max.cwiseMax(p);
  }
  if (model->points.empty())
    model->bbox_min = model->bbox_max = Eigen::Vector3f::Zero();
}

}  // namespace scm
