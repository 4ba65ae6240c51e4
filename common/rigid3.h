#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace scm {

// A rigid transform x_target = R * x_source + t, named target_from_source
// at the use site (cam_from_object, object_from_world).
struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& r, const Eigen::Vector3d& t)
      : rotation(r.normalized()), translation(t) {}
  // From a rotation matrix (re-orthonormalized through the quaternion).
  Rigid3d(const Eigen::Matrix3d& r, const Eigen::Vector3d& t)
      : rotation(Eigen::Quaterniond(r).normalized()), translation(t) {}

  Eigen::Matrix3d RotationMatrix() const { return rotation.toRotationMatrix(); }
  // The 3x4 matrix [R | t].
  Eigen::Matrix<double, 3, 4> ToMatrix() const;
  Rigid3d Inverse() const;
  // Applies the transform to a point.
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return rotation * x + translation;
  }
  // Composition: (a_from_b * b_from_c) is a_from_c.
  Rigid3d operator*(const Rigid3d& b_from_c) const;

  // The centre of the source frame's origin seen from the target, i.e. for
  // cam_from_object the camera centre in object coordinates: -R^T t.
  Eigen::Vector3d SourceCentreOfTarget() const {
    return -(rotation.inverse() * translation);
  }
};

// A similarity x_target = s * R * x_source + t.
struct Sim3d {
  double scale = 1.0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
  Sim3d Inverse() const;
  // Maps a pose cam_from_source into cam_from_target, where this similarity
  // is target_from_source; the translation is scaled so the result is rigid
  // in target units.
  Rigid3d TransformCamFromSource(const Rigid3d& cam_from_source) const;
};

// Geodesic angle between two rotations, in degrees, in [0, 180].
double RotationAngleDeg(const Eigen::Quaterniond& a,
                        const Eigen::Quaterniond& b);
// Angle of a single rotation (from identity), in degrees.
double RotationAngleDeg(const Eigen::Quaterniond& r);

// Rotation about an axis (need not be unit) by an angle in degrees.
Eigen::Quaterniond AngleAxisDeg(double angle_deg, const Eigen::Vector3d& axis);

// Roll, pitch and yaw of a rotation matrix, degrees, in the convention
// R = Rz(yaw) * Ry(pitch) * Rx(roll): rotations about the fixed x, y and z
// axes in that order (extrinsic x-y-z), which is the same as yaw about z,
// then pitch about the new y, then roll about the newest x (intrinsic
// z-y'-x''). Roll and yaw are in (-180, 180], pitch in [-90, 90]; at pitch
// +-90 (gimbal lock) roll and yaw are not unique and roll is reported 0.
Eigen::Vector3d RollPitchYawDeg(const Eigen::Matrix3d& r);
// The inverse: Rz(yaw) * Ry(pitch) * Rx(roll) from degrees.
Eigen::Matrix3d FromRollPitchYawDeg(const Eigen::Vector3d& roll_pitch_yaw_deg);

// Least-squares similarity dst ~ s R src + t (Umeyama, "Least-squares
// estimation of transformation parameters between two point patterns",
// PAMI 1991). Needs at least three non-collinear pairs; returns nullopt for
// degenerate input. With estimate_scale = false, s = 1 (rigid fit).
std::optional<Sim3d> EstimateSim3dUmeyama(
    const std::vector<Eigen::Vector3d>& src,
    const std::vector<Eigen::Vector3d>& dst, bool estimate_scale = true);

// Root-mean-square distance between sim * src and dst.
double AlignmentRmsError(const Sim3d& sim,
                         const std::vector<Eigen::Vector3d>& src,
                         const std::vector<Eigen::Vector3d>& dst);

// A camera pose looking from eye towards target with the given up direction
// (image y points opposite to up). Returns cam_from_world.
Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
               const Eigen::Vector3d& up);

}  // namespace scm
