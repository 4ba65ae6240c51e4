#pragma once

// Metric scale from RGB-D training photos (issue 24): a depth frame
// registered to a photo measures, at each of its observations of a 3D
// point, the camera-frame depth that the reconstruction knows only up to
// scale. The median of the measured over the reconstructed depths is the
// reconstruction's scale in millimetres per unit: no board needed.

#include <functional>
#include <string>

#include <opencv2/core.hpp>

#include "builder/colmap_model.h"

namespace scm {

struct DepthScaleReport {
  int num_images = 0;        // Registered photos with a depth frame.
  int num_observations = 0;  // Observations with a measured depth.
  double mm_per_unit = 0;    // The median ratio; 0 when none was measured.
  // The ratios' median absolute deviation over their median: the
  // measurement's consistency (sensor noise and edges, a few percent).
  double spread = 0;
};

// `depth_of(image name)` returns the photo's depth frame (CV_32F
// millimetres, 0 = none, the photo's size) or an empty matrix when it has
// none. Each observation's depth is the median of the valid values in its
// 3x3 neighbourhood (5 of 9 needed). Throws std::runtime_error naming the
// photo when its depth frame is not CV_32F or not the photo's size.
DepthScaleReport MeasureDepthScale(
    const SfmModel& sfm,
    const std::function<cv::Mat(const std::string&)>& depth_of);

}  // namespace scm
