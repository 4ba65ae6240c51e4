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

#include "common/strings.h"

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

// The centre of the camera named `name`; throws std::runtime_error (for
// --known-distance) when no registered image has that name.
const Eigen::Vector3d& CentreOfImage(
    const std::string& name, const std::vector<Eigen::Vector3d>& centres,
    const std::vector<std::string>& camera_names) {
  const auto it = std::find(camera_names.begin(), camera_names.end(), name);
  if (it == camera_names.end()) {
    throw std::runtime_error("--known-distance: image '" + name +
                             "' is not among the registered images");
  }
  return centres[it - camera_names.begin()];
}

// The coordinate-wise median of the points: a centre that the background
// points left in a model do not drag about.
Eigen::Vector3d MedianPoint(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d origin;
  for (int k = 0; k < 3; ++k) {
    std::vector<double> c;
    for (const auto& p : points) c.push_back(p[k]);
    origin[k] = Median(c);
  }
  return origin;
}

struct CameraLayout {
  std::vector<Eigen::Vector3d> centres;  // Camera centres in the world.
  Eigen::Vector3d mean_up;               // Unit mean of the images' up.
};

CameraLayout LayoutOfCameras(const std::vector<Rigid3d>& cams_from_world) {
  CameraLayout layout;
  layout.mean_up = Eigen::Vector3d::Zero();
  for (const Rigid3d& cam : cams_from_world) {
    layout.centres.push_back(cam.SourceCentreOfTarget());
    // Image up (-y) expressed in the world.
    layout.mean_up += cam.rotation.inverse() * Eigen::Vector3d(0, -1, 0);
  }
  layout.mean_up.normalize();
  return layout;
}

struct UpAxis {
  Eigen::Vector3d z;         // Unit, in the world.
  std::string source;        // "ring", "plane" or "camera-up".
  double ring_flatness = 0;  // Of the camera centres; 0 when under 3.
};

// The object's up: the axis of a ring of cameras, else the normal of a
// supporting plane, else the cameras' mean up.
UpAxis ChooseUpAxis(const std::vector<Eigen::Vector3d>& points,
                    const Eigen::Vector3d& origin, const CameraLayout& layout,
                    const ObjectFrameOptions& options) {
  const std::vector<Eigen::Vector3d>& centres = layout.centres;
  UpAxis up;
  up.z = layout.mean_up;
  up.source = "camera-up";
  if (centres.size() >= 3) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& c : centres) mean += c;
    mean /= centres.size();
    Eigen::MatrixXd a(centres.size(), 3);
    for (size_t i = 0; i < centres.size(); ++i)
      a.row(i) = (centres[i] - mean).transpose();
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeThinV);
    const Eigen::Vector3d sv = svd.singularValues();
    up.ring_flatness = sv(0) > 0 ? sv(2) / sv(0) : 1.0;
    // A ring: flat, and spread in two directions (not a line of cameras).
    if (up.ring_flatness <= options.max_ring_flatness && sv(1) > 0.3 * sv(0)) {
      up.z = svd.matrixV().col(2);
      if (up.z.dot(layout.mean_up) < 0) up.z = -up.z;
      up.source = "ring";
    }
  }
  if (up.source != "ring") {
    if (const auto plane =
            SupportingPlane(points, origin, layout.mean_up, options)) {
      up.z = *plane;
      up.source = "plane";
    }
  }
  return up;
}

// The rotation whose rows are the object axes: z up, x towards
// `first_centre` projected into the ground plane, y = z x x.
Eigen::Matrix3d WorldToObjectAxes(const Eigen::Vector3d& z,
                                  const Eigen::Vector3d& first_centre,
                                  const Eigen::Vector3d& origin) {
  Eigen::Vector3d x = first_centre - origin;
  x -= x.dot(z) * z;
  if (x.norm() < 1e-12) x = z.unitOrthogonal();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_to_object;
  world_to_object.row(0) = x.transpose();
  world_to_object.row(1) = y.transpose();
  world_to_object.row(2) = z.transpose();
  return world_to_object;
}

// Extents in SfM units, largest first: height along z, length and width of
// the footprint along the directions of its smallest bounding rectangle
// (searched in half-degree steps; principal axes of a few thousand points
// wander by a degree or two, which lengthens a box's sides by up to 3%).
Eigen::Vector3d ObjectExtents(const std::vector<Eigen::Vector3d>& points,
                              const Eigen::Vector3d& origin,
                              const Eigen::Matrix3d& world_to_object) {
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
  return e;
}

struct FrameScale {
  double scale = 1.0;  // Frame units per SfM unit.
  std::string units;
  std::string source;
};

// The scale the options ask for (at most one of them, per Check()), from the
// frame's SfM-unit extents and ring radius; the frame's own units and source
// when none is given. Throws std::runtime_error when the model cannot give it.
FrameScale ChooseScale(const ObjectFrame& frame,
                       const std::vector<Eigen::Vector3d>& centres,
                       const std::vector<std::string>& camera_names,
                       const ObjectFrameOptions& options) {
  FrameScale s{1.0, frame.units, frame.scale_source};
  if (options.object_size) {
    if (!(frame.extents(0) > 0)) {
      throw std::runtime_error(
          "--object-size: the model's points have no extent");
    }
    s.scale = *options.object_size / frame.extents(0);
    s.units = "mm";
    s.source = Format("object-size %.6g mm", *options.object_size);
  }
  if (options.ring_radius) {
    if (frame.up_source != "ring" || !(frame.ring_radius > 0)) {
      throw std::runtime_error(
          "--ring-radius: the cameras do not form a ring (flatness " +
          std::to_string(frame.ring_flatness) +
          "); it needs a turntable or a circle of photos around the object");
    }
    s.scale = *options.ring_radius / frame.ring_radius;
    s.units = "mm";
    s.source = Format("ring-radius %.6g mm", *options.ring_radius);
  }
  if (options.mm_per_sfm_unit) {
    s.scale = *options.mm_per_sfm_unit;
    s.units = "mm";
    s.source = options.measured_scale_source;
  }
  if (options.known_distance) {
    const KnownDistance& kd = *options.known_distance;
    const double d = (CentreOfImage(kd.image_a, centres, camera_names) -
                      CentreOfImage(kd.image_b, centres, camera_names))
                         .norm();
    if (!(d > 1e-12)) {
      throw std::runtime_error(
          "--known-distance: the two cameras coincide in the reconstruction");
    }
    s.scale = kd.distance / d;
    s.units = kd.units;
    s.source = "known-distance " + kd.image_a + " " + kd.image_b;
  }
  return s;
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
  if (mm_per_sfm_unit && !(*mm_per_sfm_unit > 0)) {
    throw std::invalid_argument("frame: a measured scale must be positive");
  }
  if (int(known_distance.has_value()) + int(object_size.has_value()) +
          int(ring_radius.has_value()) + int(mm_per_sfm_unit.has_value()) >
      1) {
    throw std::invalid_argument(
        "give one scale: --known-distance, --object-size, --ring-radius or "
        "--depth");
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
  const Eigen::Vector3d origin = MedianPoint(points);
  const CameraLayout layout = LayoutOfCameras(cams_from_world);
  const UpAxis up = ChooseUpAxis(points, origin, layout, options);
  const Eigen::Matrix3d world_to_object =
      WorldToObjectAxes(up.z, layout.centres[0], origin);

  ObjectFrame frame;
  frame.up_source = up.source;
  frame.ring_flatness = up.ring_flatness;
  frame.extents = ObjectExtents(points, origin, world_to_object);
  if (frame.up_source == "ring") {
    std::vector<Eigen::Vector2d> ring;
    for (const auto& c : layout.centres)
      ring.push_back((world_to_object * (c - origin)).head<2>());
    frame.ring_radius = CircleRadius(ring);
  }

  const FrameScale s =
      ChooseScale(frame, layout.centres, camera_names, options);
  frame.units = s.units;
  frame.scale_source = s.source;
  frame.extents *= s.scale;
  frame.ring_radius *= s.scale;
  frame.object_from_world.scale = s.scale;
  frame.object_from_world.rotation =
      Eigen::Quaterniond(world_to_object).normalized();
  frame.object_from_world.translation = -s.scale * (world_to_object * origin);
  return frame;
}

}  // namespace scm
