#pragma once

#include <vector>

#include <Eigen/Core>

#include "common/rigid3.h"

namespace scm {

// The perspective-three-point problem by Grunert's elimination (J. A.
// Grunert, 1841; as reviewed by Haralick et al., "Review and analysis of
// solutions of the three point perspective pose estimation problem", IJCV
// 1994): the distances of the three points from the camera follow from a
// quartic in the ratio of two of them, and each real root gives a pose by
// aligning the two triangles.
//
// points: three object points; bearings: their unit viewing directions in
// the camera (x right, y down, z forward). Returns every pose cam_from_object
// (up to four) that puts the points in front of the camera along their
// bearings; none for degenerate input (collinear points, coincident
// bearings). No allocation beyond the result.
std::vector<Rigid3d> SolveP3P(const Eigen::Vector3d points[3],
                              const Eigen::Vector3d bearings[3]);

}  // namespace scm
