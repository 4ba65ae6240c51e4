#include "builder/object_frame.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <random>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SVD>

namespace scm {
namespace {

double Median(std::vector<double> v) {
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

// The spread between the 0.5th and 99.5th percentiles.
double Extent(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) {
    return v[static_cast<size_t>(std::lround(q * (v.size() - 1)))];
  };
  return at(0.995) - at(0.005);
}

// The radius of the circle through 2D points (algebraic least squares,
// Kasa's fit), or 0 when they do not define one.
double CircleRadius(const std::vector<Eigen::Vector2d>& p) {
  if (p.size() < 3) return 0;
  Eigen::MatrixXd a(p.size(), 3);
  Eigen::VectorXd b(p.size());
  for (size_t i = 0; i < p.size(); ++i) {
    a.row(i) << 2 * p[i].x(), 2 * p[i].y(), 1;
    b(i) = p[i].squaredNorm();
  }
  const Eigen::Vector3d x = a.colPivHouseholderQr().solve(b);
  const double r2 = x(2) + x.head<2>().squaredNorm();
  return r2 > 0 && std::isfinite(r2) ? std::sqrt(r2) : 0;
}

// A plane the object stands on: the plane through the most points (seeded
// RANSAC over point triples, then least squares on its inliers) among those
// whose normal is within max_tilt_deg of `up`, holding at least
// min_fraction of the points with at least min_fraction of them above it
// (the object) and few below. Returns its upward unit normal, or nullopt.
std::optional<Eigen::Vector3d> SupportingPlane(
    const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& origin,
    const Eigen::Vector3d& up, const ObjectFrameOptions& options) {
  const size_t n = points.size();
  if (n < 30) return std::nullopt;
  std::vector<double> d;
  for (const auto& p : points) d.push_back((p - origin).norm());
  const double tol = options.plane_tolerance * Median(d);
  if (!(tol > 0)) return std::nullopt;
  const double cos_tilt = std::cos(options.plane_max_tilt_deg * M_PI / 180);
  std::mt19937 rng(20261215u);
  std::uniform_int_distribution<size_t> pick(0, n - 1);
  size_t best_count = 0;
  Eigen::Vector3d best_normal = up, best_point = origin;
  for (int it = 0; it < 500; ++it) {
    const Eigen::Vector3d& a = points[pick(rng)];
    const Eigen::Vector3d& b = points[pick(rng)];
    const Eigen::Vector3d& c = points[pick(rng)];
    Eigen::Vector3d normal = (b - a).cross(c - a);
    if (normal.norm() < 1e-12) continue;
    normal.normalize();
    if (normal.dot(up) < 0) normal = -normal;
    if (normal.dot(up) < cos_tilt) continue;
    size_t count = 0;
    for (const auto& p : points) count += std::abs(normal.dot(p - a)) <= tol;
    if (count > best_count) {
      best_count = count;
      best_normal = normal;
      best_point = a;
    }
  }
  if (best_count < options.plane_min_fraction * n) return std::nullopt;
  // Least squares on the inliers.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> in;
  for (const auto& p : points) {
    if (std::abs(best_normal.dot(p - best_point)) <= tol) in.push_back(p);
  }
  for (const auto& p : in) mean += p / in.size();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : in) cov += (p - mean) * (p - mean).transpose();
  Eigen::Vector3d normal =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors().col(0);
  if (normal.dot(up) < 0) normal = -normal;
  size_t above = 0, below = 0;
  for (const auto& p : points) {
    const double h = normal.dot(p - mean);
    above += h > 3 * tol;
    below += h < -3 * tol;
  }
  if (above < options.plane_min_fraction * n || below > 0.5 * above) {
    return std::nullopt;
  }
  return normal;
}

}  // namespace

void ObjectFrameOptions::Check() const {
  if (!(max_ring_flatness >= 0))
    throw std::invalid_argument("frame: flatness < 0");
  if (!(plane_min_fraction > 0 && plane_min_fraction < 0.5) ||
      !(plane_tolerance > 0) ||
      !(plane_max_tilt_deg > 0 && plane_max_tilt_deg < 90))
    throw std::invalid_argument("frame: bad supporting-plane thresholds");
  if (known_distance && !(known_distance->distance > 0)) {
    throw std::invalid_argument("frame: known distance must be positive");
  }
  if (object_size && !(*object_size > 0)) {
    throw std::invalid_argument("--object-size must be positive");
  }
  if (ring_radius && !(*ring_radius > 0)) {
    throw std::invalid_argument("--ring-radius must be positive");
  }
  if (int(known_distance.has_value()) + int(object_size.has_value()) +
          int(ring_radius.has_value()) >
      1) {
    throw std::invalid_argument(
        "give one scale: --known-distance, --object-size or --ring-radius");
  }
}

ObjectFrame EstimateObjectFrame(const std::vector<Eigen::Vector3d>& points,
                                const std::vector<Rigid3d>& cams_from_world,
                                const std::vector<std::string>& camera_names,
                                const ObjectFrameOptions& options) {
  options.Check();
  if (points.empty() || cams_from_world.empty() ||
      camera_names.size() != cams_from_world.size()) {
    throw std::invalid_argument(
        "EstimateObjectFrame: needs points and named cameras");
  }
  ObjectFrame frame;
  Eigen::Vector3d origin;
  for (int k = 0; k < 3; ++k) {
    std::vector<double> c;
    for (const auto& p : points) c.push_back(p[k]);
    origin[k] = Median(c);
  }
  std::vector<Eigen::Vector3d> centres;
  Eigen::Vector3d mean_up = Eigen::Vector3d::Zero();
  for (const Rigid3d& cam : cams_from_world) {
    centres.push_back(cam.SourceCentreOfTarget());
    // Image up (-y) expressed in the world.
    mean_up += cam.rotation.inverse() * Eigen::Vector3d(0, -1, 0);
  }
  mean_up.normalize();

  Eigen::Vector3d z = mean_up;
  frame.up_source = "camera-up";
  if (centres.size() >= 3) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& c : centres) mean += c;
    mean /= centres.size();
    Eigen::MatrixXd a(centres.size(), 3);
    for (size_t i = 0; i < centres.size(); ++i)
      a.row(i) = (centres[i] - mean).transpose();
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeThinV);
    const Eigen::Vector3d sv = svd.singularValues();
    frame.ring_flatness = sv(0) > 0 ? sv(2) / sv(0) : 1.0;
    // A ring: flat, and spread in two directions (not a line of cameras).
    if (frame.ring_flatness <= options.max_ring_flatness &&
        sv(1) > 0.3 * sv(0)) {
      z = svd.matrixV().col(2);
      if (z.dot(mean_up) < 0) z = -z;
      frame.up_source = "ring";
    }
  }
  if (frame.up_source != "ring") {
    if (const auto plane = SupportingPlane(points, origin, mean_up, options)) {
      z = *plane;
      frame.up_source = "plane";
    }
  }
  Eigen::Vector3d x = centres[0] - origin;
  x -= x.dot(z) * z;
  if (x.norm() < 1e-12) x = z.unitOrthogonal();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_to_object;
  world_to_object.row(0) = x.transpose();
  world_to_object.row(1) = y.transpose();
  world_to_object.row(2) = z.transpose();

  // Extents in SfM units: height along z, length and width of the
  // footprint along the directions of its smallest bounding rectangle
  // (searched in half-degree steps; principal axes of a few thousand points
  // wander by a degree or two, which lengthens a box's sides by up to 3%).
  {
    std::vector<double> h;
    std::vector<Eigen::Vector2d> xy;
    for (const auto& p : points) {
      const Eigen::Vector3d q = world_to_object * (p - origin);
      h.push_back(q.z());
      xy.push_back(q.head<2>());
    }
    double best_area = std::numeric_limits<double>::infinity();
    double length = 0, width = 0;
    std::vector<double> u(xy.size()), v(xy.size());
    for (int step = 0; step < 180; ++step) {
      const double a = step * 0.5 * M_PI / 180;
      const Eigen::Vector2d du(std::cos(a), std::sin(a)), dv(-du.y(), du.x());
      for (size_t i = 0; i < xy.size(); ++i) {
        u[i] = du.dot(xy[i]);
        v[i] = dv.dot(xy[i]);
      }
      const double eu = Extent(u), ev = Extent(v);
      if (eu * ev < best_area) {
        best_area = eu * ev;
        length = std::max(eu, ev);
        width = std::min(eu, ev);
      }
    }
    Eigen::Vector3d e(Extent(h), length, width);
    std::sort(e.data(), e.data() + 3, std::greater<double>());
    frame.extents = e;
  }
  if (frame.up_source == "ring") {
    std::vector<Eigen::Vector2d> ring;
    for (const auto& c : centres)
      ring.push_back((world_to_object * (c - origin)).head<2>());
    frame.ring_radius = CircleRadius(ring);
  }

  double scale = 1.0;
  if (options.object_size) {
    if (!(frame.extents(0) > 0)) {
      throw std::runtime_error(
          "--object-size: the model's points have no extent");
    }
    scale = *options.object_size / frame.extents(0);
    frame.units = "mm";
    char buf[96];
    std::snprintf(buf, sizeof(buf), "object-size %.6g mm",
                  *options.object_size);
    frame.scale_source = buf;
  }
  if (options.ring_radius) {
    if (frame.up_source != "ring" || !(frame.ring_radius > 0)) {
      throw std::runtime_error(
          "--ring-radius: the cameras do not form a ring (flatness " +
          std::to_string(frame.ring_flatness) +
          "); it needs a turntable or a circle of photos around the object");
    }
    scale = *options.ring_radius / frame.ring_radius;
    frame.units = "mm";
    char buf[96];
    std::snprintf(buf, sizeof(buf), "ring-radius %.6g mm",
                  *options.ring_radius);
    frame.scale_source = buf;
  }
  if (options.known_distance) {
    const KnownDistance& kd = *options.known_distance;
    auto find = [&](const std::string& name) {
      const auto it = std::find(camera_names.begin(), camera_names.end(), name);
      if (it == camera_names.end()) {
        throw std::runtime_error("--known-distance: image '" + name +
                                 "' is not among the registered images");
      }
      return centres[it - camera_names.begin()];
    };
    const double d = (find(kd.image_a) - find(kd.image_b)).norm();
    if (!(d > 1e-12)) {
      throw std::runtime_error(
          "--known-distance: the two cameras coincide in the reconstruction");
    }
    scale = kd.distance / d;
    frame.units = kd.units;
    frame.scale_source = "known-distance " + kd.image_a + " " + kd.image_b;
  }
  frame.extents *= scale;
  frame.ring_radius *= scale;
  frame.object_from_world.scale = scale;
  frame.object_from_world.rotation =
      Eigen::Quaterniond(world_to_object).normalized();
  frame.object_from_world.translation = -scale * (world_to_object * origin);
  return frame;
}

}  // namespace scm
