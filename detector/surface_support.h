#pragma once

#include <vector>

#include <Eigen/Core>

#include "common/features.h"

namespace scm {

// Surface support (issue 18): a pose says where the object's surface lies
// in the frame (its model points that face the camera, projected), and a
// surface textured enough to have been modelled shows keypoints there. A
// pose fitted to a look-alike (one face's texture printed on something
// else, on a can, on a poster) explains its inliers but predicts the rest
// of the object where the frame is blank. The frame is cut into square
// cells; the support is the fraction of the cells holding a predicted
// point that also hold a frame keypoint. An occluder in front of the
// object has keypoints of its own, so occlusion alone keeps the support;
// a blank occluder (a plain card over most of the object) lowers it, and
// such a pose is then not reported: "absent" is acceptable, a wrong pose
// is not.
struct SurfaceSupportOptions {
  bool enabled = true;
  double cell_px = 32;  // Cell side, frame pixels.
  // A pose whose support is below this is not reported. Measured
  // (docs/experiments.md, 2026-12-22): right poses 0.66 and above (rendered
  // clutter, 0-80% occlusion; dtu_scan37, the squirrel, the temple),
  // look-alikes on a plain background 0.20-0.45.
  double min_fraction = 0.55;
  // With fewer predicted cells (an object a few cells across) the support
  // says too little: the pose is kept.
  int min_cells = 8;

  void Check() const;
};

struct SurfaceSupport {
  int cells = 0;           // Cells holding a predicted point.
  int textured_cells = 0;  // Of those, cells holding a frame keypoint.

  // textured_cells / cells; 1 when there are no cells.
  double Fraction() const;
};

// The support of a pose's predicted points (frame pixels; points outside
// the width x height frame are skipped) by the frame's keypoints.
SurfaceSupport MeasureSurfaceSupport(
    const std::vector<Eigen::Vector2d>& predicted,
    const std::vector<Keypoint>& keypoints, int width, int height,
    double cell_px);

// Whether a pose with this support may be reported.
bool IsSupported(const SurfaceSupport& support,
                 const SurfaceSupportOptions& options);

}  // namespace scm
