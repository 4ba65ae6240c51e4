#include "detector/gating.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>

#include "common/options_check.h"

namespace scm {

void GatingOptions::Check() const {
  RequireOption(max_angle_deg > 0 && max_angle_deg <= 180, "gating",
                "max_angle_deg", max_angle_deg, "in (0, 180]");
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
  // The dominant direction: the match view vector with the most others
  // within max_angle_deg (the densest viewing direction, robust to votes
  // spread over many neighbouring training cameras), refined to the mean of
  // those neighbours. O(n^2) in the matches, a few hundred at most.
  const double cos_limit = std::cos(options.max_angle_deg * M_PI / 180.0);
  const int n = static_cast<int>(matches.size());
  std::vector<Eigen::Vector3f> dirs(n);
  for (int i = 0; i < n; ++i) dirs[i] = matches[i].view_direction.normalized();
  int best = -1, best_count = -1;
  for (int i = 0; i < n; ++i) {
    int count = 0;
    for (int j = 0; j < n; ++j)
      count += dirs[i].dot(dirs[j]) >= static_cast<float>(cos_limit);
    if (count > best_count) {
      best_count = count;
      best = i;
    }
  }
  Eigen::Vector3d dominant = Eigen::Vector3d::Zero();
  for (int j = 0; j < n; ++j) {
    if (dirs[best].dot(dirs[j]) >= static_cast<float>(cos_limit))
      dominant += dirs[j].cast<double>();
  }
  if (!(dominant.norm() > 1e-9)) {
    for (int i = 0; i < n; ++i) kept.push_back(i);
    return kept;
  }
  dominant.normalize();
  for (int i = 0; i < static_cast<int>(matches.size()); ++i) {
    if (matches[i].view_direction.cast<double>().normalized().dot(dominant) >=
        cos_limit) {
      kept.push_back(i);
    }
  }
  return kept;
}

}  // namespace scm
