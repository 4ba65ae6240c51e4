#include "detector/hess_check.h"

#include <stdexcept>

#include <opencv2/calib3d.hpp>

#include "common/options_check.h"

namespace scm {

void HessCheckOptions::Check() const {
  RequireOption(max_error_px > 0, "2D check", "max_error_px", max_error_px,
                "> 0");
  RequireOption(min_matches >= 4, "2D check", "min_matches", min_matches,
                ">= 4");
}

std::vector<int> HessCheck(const std::vector<Eigen::Vector2d>& in_training_view,
                           const std::vector<Eigen::Vector2d>& in_frame,
                           const HessCheckOptions& options) {
  options.Check();
  if (in_training_view.size() != in_frame.size()) {
    throw std::invalid_argument("2D check: point lists differ in size");
  }
  std::vector<int> kept;
  const int n = static_cast<int>(in_frame.size());
  if (n < options.min_matches) {
    for (int i = 0; i < n; ++i) kept.push_back(i);
    return kept;
  }
  std::vector<cv::Point2f> src, dst;
  for (int i = 0; i < n; ++i) {
    src.emplace_back(static_cast<float>(in_training_view[i].x()),
                     static_cast<float>(in_training_view[i].y()));
    dst.emplace_back(static_cast<float>(in_frame[i].x()),
                     static_cast<float>(in_frame[i].y()));
  }
  std::vector<uchar> mask;
  // OpenCV's RANSAC here draws from a fixed-seed generator: repeatable.
  const cv::Mat h = cv::findHomography(src, dst, cv::RANSAC,
                                       options.max_error_px, mask, 2000, 0.995);
  if (h.empty()) return kept;  // No consistent homography: nothing kept.
  for (int i = 0; i < n; ++i) {
    if (mask[i]) kept.push_back(i);
  }
  return kept;
}

}  // namespace scm
