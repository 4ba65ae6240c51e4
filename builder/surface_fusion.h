#pragma once

// The object's surface from RGB-D training photos (issue 24): every depth
// frame's pixels (a stride apart) back-projected through its photo's
// camera into the object frame, kept inside the model's box (and the
// photo's mask where there is one), averaged on a grid, the cells seen by
// several photos kept, and each point's normal from its neighbours
// (principal axes), turned towards the cameras that saw it.

#include <functional>
#include <string>

#include <opencv2/core.hpp>

#include "common/model.h"
#include "common/surface_cloud.h"

namespace scm {

struct SurfaceFusionOptions {
  double spacing_mm = 3;     // The grid's cell.
  int stride_px = 2;         // Every n-th pixel of each row and column.
  int min_photos = 2;        // A cell must be seen by this many photos.
  int min_neighbours = 6;    // For a normal: cells within 2 cells around.
  double box_margin = 0.05;  // The model's box grown by this of its size.

  void Check() const;
};

struct SurfaceFusionReport {
  int num_photos = 0;       // Photos with a depth frame.
  int64_t num_samples = 0;  // Depth pixels inside the box (and mask).
  size_t num_points = 0;    // Points of the cloud.
};

// `depth_of(photo)` is the photo's depth frame (CV_32F millimetres, 0 =
// none, the photo's size) or empty; `mask_of(photo)` its mask (8-bit, 0 =
// not the object) or empty. The model's cameras are in its frame and
// units, mm_per_unit millimetres each. Throws std::runtime_error naming
// the photo whose depth frame does not fit its camera.
SurfaceCloud FuseSurface(
    const ObjectModel& model, double mm_per_unit,
    const std::function<cv::Mat(const std::string&)>& depth_of,
    const std::function<cv::Mat(const std::string&)>& mask_of,
    const SurfaceFusionOptions& options, SurfaceFusionReport* report);

}  // namespace scm
