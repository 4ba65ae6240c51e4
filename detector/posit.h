#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "common/rigid3.h"

namespace scm {

// POSIT (DeMenthon & Davis, "Model-Based Object Pose in 25 Lines of Code",
// IJCV 1995): the pose from scaled-orthographic approximations refined to
// full perspective. `normalized` are normalized image coordinates
// ((u - cx) / fx, (v - cy) / fy). Needs at least four points that are not
// coplanar; returns nullopt for degenerate input or when it does not
// converge.
std::optional<Rigid3d> Posit(const std::vector<Eigen::Vector3d>& points,
                             const std::vector<Eigen::Vector2d>& normalized,
                             int max_iterations = 100);

}  // namespace scm
