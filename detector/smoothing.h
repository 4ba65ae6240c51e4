#pragma once

#include <map>

#include "common/rigid3.h"

namespace scm {

// Exponential smoothing of poses in a sequence, on SE(3) as rotation and
// translation (never on Euler angles): each new pose moves the smoothed one
// by `weight` along the rotation geodesic (quaternion slerp) and the
// translation line. weight 1 is no smoothing. One state per key (model);
// Reset when the object is lost, so a re-detection starts afresh.
class PoseSmoother {
 public:
  explicit PoseSmoother(double weight);

  // The smoothed pose after observing `pose` for `key`.
  Rigid3d Update(int key, const Rigid3d& pose);
  void Reset(int key);

 private:
  double weight_;
  std::map<int, Rigid3d> state_;
};

}  // namespace scm
