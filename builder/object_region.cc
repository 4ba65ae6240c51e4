#include "builder/object_region.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <random>
#include <set>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace scm {
namespace {

// The plane through the most of `points` within `band` (RANSAC over 3-point
// samples, seeded), as a unit normal n and offset d with n.x = d; and its
// support.
struct PlaneFit {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0;
  int support = 0;
};
PlaneFit DominantPlane(const std::vector<Eigen::Vector3d>& points,
                       double band) {
  PlaneFit best;
  const int n = static_cast<int>(points.size());
  if (n < 3) return best;
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> pick(0, n - 1);
  constexpr int kIterations = 500;
  for (int it = 0; it < kIterations; ++it) {
    const Eigen::Vector3d& a = points[pick(rng)];
    const Eigen::Vector3d& b = points[pick(rng)];
    const Eigen::Vector3d& c = points[pick(rng)];
    const Eigen::Vector3d normal = (b - a).cross(c - a);
    if (normal.norm() < 1e-12) continue;
    const Eigen::Vector3d unit = normal.normalized();
    const double offset = unit.dot(a);
    int support = 0;
    for (const Eigen::Vector3d& p : points)
      support += std::abs(unit.dot(p) - offset) <= band;
    if (support > best.support) best = {unit, offset, support};
  }
  return best;
}

// Median distance of `points` from their coordinate-wise median.
double Spread(const std::vector<Eigen::Vector3d>& points) {
  if (points.empty()) return 0;
  Eigen::Vector3d centre;
  for (int k = 0; k < 3; ++k) {
    std::vector<double> c;
    for (const Eigen::Vector3d& p : points) c.push_back(p[k]);
    std::nth_element(c.begin(), c.begin() + c.size() / 2, c.end());
    centre[k] = c[c.size() / 2];
  }
  std::vector<double> d;
  for (const Eigen::Vector3d& p : points) d.push_back((p - centre).norm());
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2];
}

// The point nearest to every camera's optical axis (least squares), or
// `fallback` when the axes are (nearly) parallel.
Eigen::Vector3d Convergence(const SfmModel& model,
                            const Eigen::Vector3d& fallback) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& [id, image] : model.images) {
    const Eigen::Vector3d centre = image.cam_from_world.SourceCentreOfTarget();
    const Eigen::Vector3d axis =
        (image.cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ())
            .normalized();
    const Eigen::Matrix3d off_axis =
        Eigen::Matrix3d::Identity() - axis * axis.transpose();
    a += off_axis;
    b += off_axis * centre;
  }
  // Symmetric: its eigenvalues (ascending) say how well the axes pin the
  // point down.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(a);
  const Eigen::Vector3d values = eigen.eigenvalues();
  if (!(values(0) > 1e-3 * values(2))) return fallback;
  return a.ldlt().solve(b);
}

// Drops `ids` from the model's points and their observations.
void RemovePoints(const std::set<int64_t>& ids, SfmModel* model) {
  for (const int64_t id : ids) model->points.erase(id);
  for (auto& [id, image] : model->images) {
    for (int64_t& point : image.point3D_ids)
      if (point >= 0 && ids.count(point)) point = -1;
  }
}

}  // namespace

void ObjectRect::Check() const {
  if (image.empty())
    throw std::invalid_argument("object rectangle: no photo named");
  if (!(width > 0) || !(height > 0) || !std::isfinite(x) || !std::isfinite(y) ||
      !std::isfinite(width) || !std::isfinite(height)) {
    throw std::invalid_argument(
        "object rectangle on " + image +
        ": the position must be finite and the size positive");
  }
}

ObjectRegionReport KeepInsideRect(const ObjectRect& rect, SfmModel* model) {
  rect.Check();
  const SfmImage* photo = nullptr;
  for (const auto& [id, image] : model->images)
    if (image.name == rect.image) photo = &image;
  if (!photo) {
    throw std::runtime_error("object rectangle: " + rect.image +
                             " is not a registered photo of the "
                             "reconstruction (choose one the mapping "
                             "registered)");
  }
  const SfmCamera& sfm_camera = model->cameras.at(photo->camera_id);
  if (rect.x >= sfm_camera.width || rect.y >= sfm_camera.height ||
      rect.x + rect.width <= 0 || rect.y + rect.height <= 0) {
    throw std::runtime_error("object rectangle: outside " + rect.image + " (" +
                             std::to_string(sfm_camera.width) + "x" +
                             std::to_string(sfm_camera.height) + ")");
  }
  const CameraIntrinsics camera = ToIntrinsics(sfm_camera);
  const auto inside = [&](const Eigen::Vector3d& xyz, double* depth) {
    const Eigen::Vector3d p = photo->cam_from_world * xyz;
    if (p.z() <= 0) return false;
    const Eigen::Vector2d px = camera.Project(p);
    *depth = p.z();
    return px.x() >= rect.x && px.x() <= rect.x + rect.width &&
           px.y() >= rect.y && px.y() <= rect.y + rect.height;
  };
  // The depths of the points the photo sees inside the rectangle.
  const std::set<int64_t> observed(photo->point3D_ids.begin(),
                                   photo->point3D_ids.end());
  std::vector<double> seen;
  for (const int64_t id : observed) {
    auto it = model->points.find(id);
    double depth = 0;
    if (it != model->points.end() && inside(it->second.xyz, &depth))
      seen.push_back(depth);
  }
  if (seen.empty()) {
    throw std::runtime_error("object rectangle: none of the points " +
                             rect.image + " observes lies inside it");
  }
  std::nth_element(seen.begin(), seen.begin() + seen.size() / 2, seen.end());
  const double median = seen[seen.size() / 2];
  const double half_size = 0.5 * std::hypot(rect.width, rect.height) * median /
                           (0.5 * (camera.fx + camera.fy));
  ObjectRegionReport report;
  report.total = static_cast<int>(model->points.size());
  report.near = median - half_size;
  report.far = median + 1.5 * half_size;
  std::vector<Eigen::Vector3d> all;
  for (const auto& [id, p] : model->points) all.push_back(p.xyz);
  const double band = 0.01 * median;
  const PlaneFit plane = DominantPlane(all, band);
  const auto on_plane = [&](const Eigen::Vector3d& xyz) {
    return std::abs(plane.normal.dot(xyz) - plane.offset) <= band;
  };
  // The region before the plane; the plane counts as the support when it
  // holds a quarter of all points and more of them outside the region than
  // inside (a table reaches beyond the object; the object's own face does
  // not).
  std::set<int64_t> region;
  int plane_inside = 0;
  for (const auto& [id, p] : model->points) {
    double depth = 0;
    const bool in_rect = inside(p.xyz, &depth);
    report.in_rect += in_rect;
    if (in_rect && depth >= report.near && depth <= report.far) {
      region.insert(id);
      plane_inside += on_plane(p.xyz);
    }
  }
  report.plane_found = 4 * plane.support >= report.total &&
                       plane.support - plane_inside > plane_inside;
  for (auto it = model->points.begin(); it != model->points.end();) {
    bool keep = region.count(it->first) > 0;
    if (keep && report.plane_found && on_plane(it->second.xyz)) {
      ++report.on_plane;
      keep = false;
    }
    it = keep ? std::next(it) : model->points.erase(it);
  }
  report.kept = static_cast<int>(model->points.size());
  for (auto& [id, image] : model->images) {
    for (int64_t& point : image.point3D_ids)
      if (point >= 0 && !model->points.count(point)) point = -1;
  }
  return report;
}

// A support's points spread this much more than the rest near the focus.
// Measured (2026-12-22): tables under walked-around boxes 1.52-1.69 and
// above; the largest planes of the real sets, which are not supports
// (temple, kermit, squirrel), 0.60-0.73.
constexpr double kMinSpreadRatio = 1.25;

SupportPlaneReport RemoveSupportingPlane(SfmModel* model) {
  SupportPlaneReport report;
  report.total = static_cast<int>(model->points.size());
  constexpr int kMinLeft = 30;
  if (report.total < kMinLeft || model->images.empty()) return report;
  std::vector<Eigen::Vector3d> all;
  std::vector<int64_t> ids;
  for (const auto& [id, p] : model->points) {
    all.push_back(p.xyz);
    ids.push_back(id);
  }
  // The scale: the median distance from the cameras to the points' middle.
  const double spread_all = Spread(all);
  Eigen::Vector3d middle = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : all) middle += p / all.size();
  std::vector<double> distances;
  std::vector<Eigen::Vector3d> centres;
  for (const auto& [id, image] : model->images) {
    centres.push_back(image.cam_from_world.SourceCentreOfTarget());
    distances.push_back((centres.back() - middle).norm());
  }
  std::nth_element(distances.begin(), distances.begin() + distances.size() / 2,
                   distances.end());
  const double band = 0.01 * distances[distances.size() / 2];
  if (!(band > 0) || !(spread_all > 0)) return report;
  const PlaneFit plane = DominantPlane(all, band);
  std::vector<Eigen::Vector3d> on, off;
  std::set<int64_t> on_ids;
  for (size_t i = 0; i < all.size(); ++i) {
    if (std::abs(plane.normal.dot(all[i]) - plane.offset) <= band) {
      on.push_back(all[i]);
      on_ids.insert(ids[i]);
    } else {
      off.push_back(all[i]);
    }
  }
  int above = 0;
  for (const Eigen::Vector3d& c : centres)
    above += plane.normal.dot(c) - plane.offset > 0;
  report.camera_side_fraction =
      static_cast<double>(std::max<int>(above, centres.size() - above)) /
      centres.size();
  report.on_plane = static_cast<int>(on.size());
  // The spreads near what the cameras look at (within the median camera
  // distance of their optical axes' convergence), so that a far room does
  // not count as the object.
  std::vector<Eigen::Vector3d> near_on, near_off;
  const Eigen::Vector3d focus = Convergence(*model, middle);
  std::vector<double> camera_distances;
  for (const Eigen::Vector3d& c : centres)
    camera_distances.push_back((c - focus).norm());
  std::nth_element(camera_distances.begin(),
                   camera_distances.begin() + camera_distances.size() / 2,
                   camera_distances.end());
  const double reach = camera_distances[camera_distances.size() / 2];
  for (const Eigen::Vector3d& p : on)
    if ((p - focus).norm() <= reach) near_on.push_back(p);
  for (const Eigen::Vector3d& p : off)
    if ((p - focus).norm() <= reach) near_off.push_back(p);
  const double spread_off = Spread(near_off);
  report.spread_ratio = spread_off > 0 ? Spread(near_on) / spread_off : 0;
  report.found = 4 * static_cast<int>(on.size()) >= report.total &&
                 report.camera_side_fraction >= 0.9 &&
                 report.spread_ratio >= kMinSpreadRatio &&
                 static_cast<int>(off.size()) >= kMinLeft;
  if (!report.found) return report;
  RemovePoints(on_ids, model);
  report.removed = static_cast<int>(on_ids.size());
  return report;
}

}  // namespace scm
