#include "detector/gating.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>

namespace scm {

void GatingOptions::Check() const {
  if (!(max_angle_deg > 0 && max_angle_deg <= 180)) {
    throw std::invalid_argument("gating: max_angle_deg must be in (0, 180]");
  }
}

std::vector<int> GateByViewVectors(const std::vector<GatingInput>& matches,
                                   int num_cameras,
                                   const GatingOptions& options) {
  std::vector<int> kept;
  if (!options.enabled || matches.empty() || num_cameras <= 0) {
    for (int i = 0; i < static_cast<int>(matches.size()); ++i)
      kept.push_back(i);
    return kept;
  }
  std::vector<int> votes(num_cameras, 0);
  for (const GatingInput& m : matches) {
    if (m.camera_index < static_cast<uint32_t>(num_cameras))
      ++votes[m.camera_index];
  }
  const uint32_t top = static_cast<uint32_t>(
      std::max_element(votes.begin(), votes.end()) - votes.begin());
  Eigen::Vector3d dominant = Eigen::Vector3d::Zero();
  for (const GatingInput& m : matches) {
    if (m.camera_index == top) dominant += m.view_direction.cast<double>();
  }
  if (dominant.norm() < 1e-9) {
    for (int i = 0; i < static_cast<int>(matches.size()); ++i)
      kept.push_back(i);
    return kept;
  }
  dominant.normalize();
  const double cos_limit = std::cos(options.max_angle_deg * M_PI / 180.0);
  for (int i = 0; i < static_cast<int>(matches.size()); ++i) {
    if (matches[i].view_direction.cast<double>().normalized().dot(dominant) >=
        cos_limit) {
      kept.push_back(i);
    }
  }
  return kept;
}

}  // namespace scm
