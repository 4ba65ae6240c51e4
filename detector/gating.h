#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace scm {

// View-vector gating (SIFT-Cloud-Model): matches vote for the training
// cameras their representatives came from; only matches whose view vector
// lies within max_angle_deg of the dominant viewing direction go on to
// RANSAC, so matches to the far side of the object are dropped first.
struct GatingOptions {
  bool enabled = true;
  double max_angle_deg = 70;  // Degrees.

  void Check() const;
};

// One putative match as gating sees it.
struct GatingInput {
  Eigen::Vector3f view_direction;  // Unit, object frame.
  uint32_t camera_index = 0;       // Training camera of the representative.
};

// Indices of the matches kept. The dominant direction is the mean view
// vector of the matches that vote for the most-voted camera.
std::vector<int> GateByViewVectors(const std::vector<GatingInput>& matches,
                                   int num_cameras,
                                   const GatingOptions& options);

}  // namespace scm
