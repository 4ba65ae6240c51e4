#include "detector/ransac.h"

#include "common/options_check.h"

namespace scm {

void RansacOptions::Check() const {
  const char* s = "ransac";
  RequireOption(max_error_px > 0, s, "max_error_px", max_error_px, "> 0");
  RequireOption(max_iterations >= 1, s, "max_iterations", max_iterations,
                ">= 1");
  RequireOption(confidence > 0 && confidence < 1, s, "confidence", confidence,
                "in (0, 1)");
}

int RequiredIterations(int n, int min_inliers, int sample, double confidence,
                       int cap) {
  if (n <= 0) return cap;
  const double w = std::min(1.0, static_cast<double>(min_inliers) / n);
  const double all_in = std::pow(w, sample);
  if (all_in >= 1.0) return 1;
  const double k = std::log(1.0 - confidence) / std::log(1.0 - all_in);
  if (!(k < cap)) return cap;
  return std::max(1, static_cast<int>(std::ceil(k)));
}

}  // namespace scm
