#pragma once

#include <string>
#include <vector>

#include "common/rigid3.h"

namespace scm {

// One line of a dataset's cams.txt (../shared/data/README.md):
// name fx fy cx cy r11..r33 t1 t2 t3, with x_cam = R * X_world + t.
struct GroundTruthCamera {
  std::string name;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Rigid3d cam_from_world;
};

struct GroundTruthCameras {
  std::vector<GroundTruthCamera> cameras;
  std::string units;  // From the "world units:" comment, or "unknown".

  // nullptr when no camera has this name.
  const GroundTruthCamera* Find(const std::string& name) const;
};

// Reads a cams.txt file. Throws std::runtime_error naming the file and line
// for malformed lines (wrong field count, non-numbers, non-rotation R).
GroundTruthCameras ReadCamsTxt(const std::string& path);

}  // namespace scm
