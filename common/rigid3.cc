#include "common/rigid3.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/SVD>

namespace scm {

Eigen::Matrix<double, 3, 4> Rigid3d::ToMatrix() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = RotationMatrix();
  m.col(3) = translation;
  return m;
}

Rigid3d Rigid3d::Inverse() const {
  const Eigen::Quaterniond r_inv = rotation.inverse();
  return Rigid3d(r_inv, -(r_inv * translation));
}

Rigid3d Rigid3d::operator*(const Rigid3d& b_from_c) const {
  return Rigid3d(rotation * b_from_c.rotation,
                 rotation * b_from_c.translation + translation);
}

Sim3d Sim3d::Inverse() const {
  Sim3d inv;
  inv.scale = 1.0 / scale;
  inv.rotation = rotation.inverse();
  inv.translation = -(inv.rotation * translation) * inv.scale;
  return inv;
}

Rigid3d Sim3d::TransformCamFromSource(const Rigid3d& cam_from_source) const {
  // x_cam = R_c x_s + t_c and x_s = (R^T (x_t - t)) / s, so in target units
  // scaled by s: s x_cam = R_c R^T x_t + (s t_c - R_c R^T t).
  const Eigen::Quaterniond r = cam_from_source.rotation * rotation.inverse();
  const Eigen::Vector3d t =
      scale * cam_from_source.translation - (r * translation);
  return Rigid3d(r, t);
}

double RotationAngleDeg(const Eigen::Quaterniond& a,
                        const Eigen::Quaterniond& b) {
  return RotationAngleDeg(a.normalized().inverse() * b.normalized());
}

Eigen::Vector3d RollPitchYawDeg(const Eigen::Matrix3d& r) {
  constexpr double kDeg = 180.0 / M_PI;
  // cos(pitch) from the first column: atan2 stays accurate near +-90
  // degrees, where asin(-r(2, 0)) does not.
  const double cos_pitch = std::hypot(r(0, 0), r(1, 0));
  const double pitch = std::atan2(-r(2, 0), cos_pitch);
  // Gimbal lock: only roll - yaw (or roll + yaw) is defined; take roll 0.
  if (cos_pitch < 1e-9) {
    return {0, pitch * kDeg, std::atan2(-r(0, 1), r(1, 1)) * kDeg};
  }
  return {std::atan2(r(2, 1), r(2, 2)) * kDeg, pitch * kDeg,
          std::atan2(r(1, 0), r(0, 0)) * kDeg};
}

Eigen::Matrix3d FromRollPitchYawDeg(const Eigen::Vector3d& rpy) {
  return (AngleAxisDeg(rpy.z(), Eigen::Vector3d::UnitZ()) *
          AngleAxisDeg(rpy.y(), Eigen::Vector3d::UnitY()) *
          AngleAxisDeg(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

double RotationAngleDeg(const Eigen::Quaterniond& r) {
  const Eigen::Quaterniond q = r.normalized();
  // atan2 of the vector and scalar parts is accurate near 0 and 180 degrees,
  // unlike acos of the trace.
  const double angle = 2.0 * std::atan2(q.vec().norm(), std::abs(q.w()));
  return angle * 180.0 / M_PI;
}

Eigen::Quaterniond AngleAxisDeg(double angle_deg, const Eigen::Vector3d& axis) {
  return Eigen::Quaterniond(
      Eigen::AngleAxisd(angle_deg * M_PI / 180.0, axis.normalized()));
}

std::optional<Sim3d> EstimateSim3dUmeyama(
    const std::vector<Eigen::Vector3d>& src,
    const std::vector<Eigen::Vector3d>& dst, bool estimate_scale) {
  if (src.size() != dst.size()) {
    throw std::invalid_argument("Umeyama: point sets differ in size");
  }
  const size_t n = src.size();
  if (n < 3) return std::nullopt;
  Eigen::Vector3d mean_src = Eigen::Vector3d::Zero();
  Eigen::Vector3d mean_dst = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    mean_src += src[i];
    mean_dst += dst[i];
  }
  mean_src /= n;
  mean_dst /= n;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double var_src = 0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d a = src[i] - mean_src;
    const Eigen::Vector3d b = dst[i] - mean_dst;
    cov += b * a.transpose();
    var_src += a.squaredNorm();
  }
  cov /= n;
  var_src /= n;
  if (var_src <= 0) return std::nullopt;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(
      cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Collinear (or coincident) points leave the rotation about their line
  // undetermined.
  if (sv(1) <= 1e-12 * std::max(1.0, sv(0))) return std::nullopt;
  Eigen::Vector3d d = Eigen::Vector3d::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) d(2) = -1;
  const Eigen::Matrix3d r =
      svd.matrixU() * d.asDiagonal() * svd.matrixV().transpose();
  Sim3d sim;
  sim.scale = estimate_scale ? sv.dot(d) / var_src : 1.0;
  sim.rotation = Eigen::Quaterniond(r).normalized();
  sim.translation = mean_dst - sim.scale * (r * mean_src);
  return sim;
}

double AlignmentRmsError(const Sim3d& sim,
                         const std::vector<Eigen::Vector3d>& src,
                         const std::vector<Eigen::Vector3d>& dst) {
  if (src.size() != dst.size() || src.empty()) {
    throw std::invalid_argument("AlignmentRmsError: bad point sets");
  }
  double sum = 0;
  for (size_t i = 0; i < src.size(); ++i) {
    sum += (sim * src[i] - dst[i]).squaredNorm();
  }
  return std::sqrt(sum / src.size());
}

Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
               const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(up);
  if (x.norm() < 1e-9) {
    // Looking along up: pick any perpendicular.
    x = z.unitOrthogonal();
  }
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.row(0) = x.transpose();
  r.row(1) = y.transpose();
  r.row(2) = z.transpose();
  return Rigid3d(r, -(r * eye));
}

}  // namespace scm
