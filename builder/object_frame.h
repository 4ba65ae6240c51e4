#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/rigid3.h"

namespace scm {

// A known distance between two training cameras' centres, for metric scale.
struct KnownDistance {
  std::string image_a;
  std::string image_b;
  double distance = 0;  // In `units`.
  std::string units = "mm";
};

struct ObjectFrameOptions {
  // Camera centres this close to a plane (smallest / largest spread of the
  // centres) count as a ring, and its normal becomes the z axis.
  double max_ring_flatness = 0.2;
  // Without a ring, a plane holding plane_min_fraction of the points (within
  // plane_tolerance of their median distance from the centre), tilted at
  // most plane_max_tilt_deg from the cameras' up direction, with as many of
  // the points above it, is the surface the object stands on: its normal
  // becomes the z axis.
  double plane_min_fraction = 0.15;
  double plane_tolerance = 0.01;
  double plane_max_tilt_deg = 40;
  // At most one of the scale sources below (millimetres):
  std::optional<KnownDistance> known_distance;
  // The object's size along its longest axis: the largest of its height
  // (along z) and its length and width (the sides of the smallest rectangle
  // around its points' footprint), each measured between the 0.5th and
  // 99.5th percentiles of the points.
  std::optional<double> object_size;
  // For a fixed camera over a turntable: the camera centre's distance from
  // the turntable axis (the radius of the ring the cameras form in the
  // object frame). Needs a ring.
  std::optional<double> ring_radius;
  // Millimetres per SfM unit as measured elsewhere (from RGB-D training
  // photos: depth_scale.h); `scale_source` names how.
  std::optional<double> mm_per_sfm_unit;
  std::string measured_scale_source = "depth";

  void Check() const;
};

struct ObjectFrame {
  Sim3d object_from_world;
  std::string up_source;  // "ring", "plane", "camera-up" or "board".
  std::string units = "unknown";
  std::string scale_source = "sfm";
  double ring_flatness = 0;  // As measured (0 = perfectly planar).
  double ring_radius = 0;    // Of a ring, in the frame's units.
  // The object's height and its footprint's length and width (the longest
  // first), in the frame's units.
  Eigen::Vector3d extents = Eigen::Vector3d::Zero();
};

// The object frame of a reconstruction: origin at the robust centre
// (coordinate-wise median) of the object points; z along the turntable axis
// when the cameras form a ring (the normal of the plane through their
// centres), else the normal of a supporting plane among the points (a
// table) when there is one, else the cameras' mean up direction, pointing
// up in the images in every case; x towards the first camera, projected into
// the plane normal to z. Scale 1 (SfM units) unless a known distance, object
// size or ring radius is given. `camera_names[i]` names `cams_from_world[i]`.
// Throws std::runtime_error for a known distance naming an unknown image or
// coincident cameras, and for a ring radius without a ring.
ObjectFrame EstimateObjectFrame(const std::vector<Eigen::Vector3d>& points,
                                const std::vector<Rigid3d>& cams_from_world,
                                const std::vector<std::string>& camera_names,
                                const ObjectFrameOptions& options);

}  // namespace scm
