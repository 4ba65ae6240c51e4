#pragma once

#include <vector>

#include <Eigen/Core>

namespace scm {

// The SIFT-Cloud-Model paper's 2D check (after Hess): the matched model
// points are projected with the training camera most matches voted for, a
// homography from those projections to the frame's keypoints is fitted by
// RANSAC, and matches off it are dropped before PnP. A homography models a
// plane (or a distant object), not a 3D object, so the threshold is loose;
// the option exists for comparison with the paper (off by default).
struct HessCheckOptions {
  bool enabled = false;
  double max_error_px = 15;  // RANSAC threshold in the frame, pixels.
  int min_matches = 8;       // Fewer: the check keeps every match.

  void Check() const;
};

// Indices of the matches consistent with one homography from
// `in_training_view` (the model points projected into the chosen training
// camera) to `in_frame` (their frame keypoints). Deterministic.
std::vector<int> HessCheck(const std::vector<Eigen::Vector2d>& in_training_view,
                           const std::vector<Eigen::Vector2d>& in_frame,
                           const HessCheckOptions& options);

}  // namespace scm
