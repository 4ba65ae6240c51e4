#include "builder/object_frame.h"

#include <algorithm>
#include <stdexcept>

#include <Eigen/SVD>

namespace scm {
namespace {

double Median(std::vector<double> v) {
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

}  // namespace

void ObjectFrameOptions::Check() const {
  if (!(max_ring_flatness >= 0))
    throw std::invalid_argument("frame: flatness < 0");
  if (known_distance && !(known_distance->distance > 0)) {
    throw std::invalid_argument("frame: known distance must be positive");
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
  Eigen::Vector3d x = centres[0] - origin;
  x -= x.dot(z) * z;
  if (x.norm() < 1e-12) x = z.unitOrthogonal();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_to_object;
  world_to_object.row(0) = x.transpose();
  world_to_object.row(1) = y.transpose();
  world_to_object.row(2) = z.transpose();

  double scale = 1.0;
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
  frame.object_from_world.scale = scale;
  frame.object_from_world.rotation =
      Eigen::Quaterniond(world_to_object).normalized();
  frame.object_from_world.translation = -scale * (world_to_object * origin);
  return frame;
}

}  // namespace scm
