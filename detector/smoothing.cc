#include "detector/smoothing.h"

#include <stdexcept>

namespace scm {

PoseSmoother::PoseSmoother(double weight) : weight_(weight) {
  if (!(weight > 0 && weight <= 1))
    throw std::invalid_argument("pose smoothing: weight must be in (0, 1]");
}

Rigid3d PoseSmoother::Update(int key, const Rigid3d& pose) {
  auto it = state_.find(key);
  if (it == state_.end()) {
    state_[key] = pose;
    return pose;
  }
  Rigid3d& s = it->second;
  s.rotation =
      s.rotation.normalized().slerp(weight_, pose.rotation.normalized());
  s.translation += weight_ * (pose.translation - s.translation);
  return s;
}

void PoseSmoother::Reset(int key) { state_.erase(key); }

}  // namespace scm
