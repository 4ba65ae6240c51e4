#include "builder/surface_fusion.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_map>

#include <Eigen/Eigenvalues>

#include "common/options_check.h"

namespace scm {

void SurfaceFusionOptions::Check() const {
  const char* s = "SurfaceFusionOptions";
  RequireOption(spacing_mm > 0 && std::isfinite(spacing_mm), s, "spacing_mm",
                spacing_mm, "> 0");
  RequireOption(stride_px >= 1, s, "stride_px", stride_px, ">= 1");
  RequireOption(min_photos >= 1, s, "min_photos", min_photos, ">= 1");
  RequireOption(min_neighbours >= 3, s, "min_neighbours", min_neighbours,
                ">= 3");
  RequireOption(box_margin >= 0, s, "box_margin", box_margin, ">= 0");
}

namespace {

struct Cell {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Vector3d towards_cameras = Eigen::Vector3d::Zero();
  int samples = 0;
  int photos = 0;
  int last_photo = -1;
};

// A cell's integer coordinates packed into one key (21 bits each).
int64_t Key(int x, int y, int z) {
  const int64_t m = (1 << 21) - 1;
  return ((static_cast<int64_t>(x) & m) << 42) |
         ((static_cast<int64_t>(y) & m) << 21) | (static_cast<int64_t>(z) & m);
}

}  // namespace

SurfaceCloud FuseSurface(
    const ObjectModel& model, double mm_per_unit,
    const std::function<cv::Mat(const std::string&)>& depth_of,
    const std::function<cv::Mat(const std::string&)>& mask_of,
    const SurfaceFusionOptions& options, SurfaceFusionReport* report) {
  options.Check();
  if (!(mm_per_unit > 0))
    throw std::invalid_argument("FuseSurface: mm_per_unit must be positive");
  SurfaceFusionReport r;
  const double cell = options.spacing_mm / mm_per_unit;
  const Eigen::Vector3d size = (model.bbox_max - model.bbox_min).cast<double>();
  const Eigen::Vector3d lo =
      model.bbox_min.cast<double>() - options.box_margin * size;
  const Eigen::Vector3d hi =
      model.bbox_max.cast<double>() + options.box_margin * size;
  std::unordered_map<int64_t, Cell> cells;
  for (size_t c = 0; c < model.cameras.size(); ++c) {
    const ModelCamera& camera = model.cameras[c];
    const cv::Mat depth = depth_of(camera.name);
    if (depth.empty()) continue;
    const CameraIntrinsics& k = camera.intrinsics;
    if (depth.type() != CV_32FC1 || depth.cols != k.width ||
        depth.rows != k.height)
      throw std::runtime_error(
          camera.name + ": its depth frame is " + std::to_string(depth.cols) +
          "x" + std::to_string(depth.rows) + ", its camera " +
          std::to_string(k.width) + "x" + std::to_string(k.height));
    const cv::Mat mask = mask_of(camera.name);
    const bool masked =
        !mask.empty() && mask.cols == depth.cols && mask.rows == depth.rows;
    ++r.num_photos;
    const Rigid3d object_from_cam = camera.cam_from_object.Inverse();
    const Eigen::Vector3d centre = object_from_cam.translation;
    for (int y = 0; y < depth.rows; y += options.stride_px) {
      const float* row = depth.ptr<float>(y);
      for (int x = 0; x < depth.cols; x += options.stride_px) {
        const double d = row[x];
        if (!(d > 0) || !std::isfinite(d)) continue;
        if (masked && mask.at<uint8_t>(y, x) == 0) continue;
        const Eigen::Vector3d p =
            object_from_cam *
            (k.Unproject(Eigen::Vector2d(x, y)) * (d / mm_per_unit));
        if ((p.array() < lo.array()).any() || (p.array() > hi.array()).any())
          continue;
        ++r.num_samples;
        Cell& e = cells[Key(static_cast<int>(std::floor(p.x() / cell)),
                            static_cast<int>(std::floor(p.y() / cell)),
                            static_cast<int>(std::floor(p.z() / cell)))];
        e.sum += p;
        e.towards_cameras += (centre - p).normalized();
        ++e.samples;
        if (e.last_photo != static_cast<int>(c)) {
          e.last_photo = static_cast<int>(c);
          ++e.photos;
        }
      }
    }
  }
  // The cells seen often enough, and each one's normal from its
  // neighbours' means.
  std::unordered_map<int64_t, Eigen::Vector3d> kept;
  std::vector<int64_t> order;  // The cells in key order: a reproducible cloud.
  for (const auto& [key, e] : cells) {
    if (e.photos < options.min_photos) continue;
    kept[key] = e.sum / e.samples;
    order.push_back(key);
  }
  std::sort(order.begin(), order.end());
  SurfaceCloud cloud;
  cloud.spacing = static_cast<float>(cell);
  struct Candidate {
    Eigen::Vector3d point, normal;
    int samples = 0;
  };
  std::vector<Candidate> candidates;
  for (const int64_t key : order) {
    const Eigen::Vector3d& p = kept.at(key);
    const int cx = static_cast<int>(std::floor(p.x() / cell));
    const int cy = static_cast<int>(std::floor(p.y() / cell));
    const int cz = static_cast<int>(std::floor(p.z() / cell));
    // The neighbours' means weighted by their samples: the normal from
    // those within two cells, the local plane through those within one.
    Eigen::Vector3d mean = Eigen::Vector3d::Zero(), local = mean;
    double weight = 0, local_weight = 0;
    int count = 0;
    std::vector<std::pair<Eigen::Vector3d, double>> near;
    for (int dz = -2; dz <= 2; ++dz)
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          const int64_t k2 = Key(cx + dx, cy + dy, cz + dz);
          auto it = kept.find(k2);
          if (it == kept.end()) continue;
          const double w = cells.at(k2).samples;
          near.emplace_back(it->second, w);
          mean += w * it->second;
          weight += w;
          ++count;
          if (std::abs(dx) <= 1 && std::abs(dy) <= 1 && std::abs(dz) <= 1) {
            local += w * it->second;
            local_weight += w;
          }
        }
    if (count < options.min_neighbours) continue;
    mean /= weight;
    local /= local_weight;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& [q, w] : near)
      cov += w * (q - mean) * (q - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    // A surface: one axis much thinner than the other two.
    if (!(eig.eigenvalues()[0] < 0.25 * eig.eigenvalues()[1])) continue;
    Eigen::Vector3d n = eig.eigenvectors().col(0);
    if (n.dot(cells.at(key).towards_cameras) < 0) n = -n;
    // Onto the local plane: a surface split between two layers of cells
    // leaves each layer's mean off it, to either side.
    const Eigen::Vector3d on_plane = p - n * n.dot(p - local);
    candidates.push_back({on_plane, n.normalized(), cells.at(key).samples});
  }
  // A surface straddling a cell boundary fills two cells: of points closer
  // than half a cell, the one with more samples is kept.
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) {
                     return a.samples > b.samples;
                   });
  std::unordered_map<int64_t, std::vector<Eigen::Vector3d>> taken;
  const double min_gap2 = 0.25 * cell * cell;
  for (const Candidate& c : candidates) {
    const int cx = static_cast<int>(std::floor(c.point.x() / cell));
    const int cy = static_cast<int>(std::floor(c.point.y() / cell));
    const int cz = static_cast<int>(std::floor(c.point.z() / cell));
    bool near = false;
    for (int dz = -1; dz <= 1 && !near; ++dz)
      for (int dy = -1; dy <= 1 && !near; ++dy)
        for (int dx = -1; dx <= 1 && !near; ++dx) {
          auto it = taken.find(Key(cx + dx, cy + dy, cz + dz));
          if (it == taken.end()) continue;
          for (const Eigen::Vector3d& q : it->second)
            near = near || (q - c.point).squaredNorm() < min_gap2;
        }
    if (near) continue;
    taken[Key(cx, cy, cz)].push_back(c.point);
    cloud.points.push_back(c.point.cast<float>());
    cloud.normals.push_back(c.normal.cast<float>());
  }
  r.num_points = cloud.points.size();
  if (report) *report = r;
  return cloud;
}

}  // namespace scm
