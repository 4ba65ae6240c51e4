#include "builder/depth_scale.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/image_io.h"

namespace scm {
namespace {

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

DepthScaleReport MeasureDepthScale(
    const SfmModel& sfm,
    const std::function<cv::Mat(const std::string&)>& depth_of) {
  DepthScaleReport report;
  std::vector<double> ratios;
  for (const auto& [id, image] : sfm.images) {
    const cv::Mat depth = depth_of(image.name);
    if (depth.empty()) continue;
    auto camera = sfm.cameras.find(image.camera_id);
    if (depth.type() != CV_32FC1 || (camera != sfm.cameras.end() &&
                                     (depth.cols != camera->second.width ||
                                      depth.rows != camera->second.height))) {
      throw std::runtime_error(
          "the depth frame of " + image.name + " is " +
          std::to_string(depth.cols) + "x" + std::to_string(depth.rows) +
          (camera != sfm.cameras.end()
               ? ", the photo " + std::to_string(camera->second.width) + "x" +
                     std::to_string(camera->second.height)
               : std::string()) +
          " (depth frames must be registered to the photos)");
    }
    ++report.num_images;
    for (size_t j = 0; j < image.points2D.size(); ++j) {
      if (j >= image.point3D_ids.size() || image.point3D_ids[j] < 0) continue;
      auto it = sfm.points.find(image.point3D_ids[j]);
      if (it == sfm.points.end()) continue;
      const double z = (image.cam_from_world * it->second.xyz).z();
      const double d =
          DepthAtPixel(depth, image.points2D[j].x(), image.points2D[j].y());
      if (!(z > 0) || !(d > 0)) continue;
      ratios.push_back(d / z);
    }
  }
  report.num_observations = static_cast<int>(ratios.size());
  if (ratios.empty()) return report;
  report.mm_per_unit = Median(ratios);
  std::vector<double> deviation;
  for (double r : ratios) deviation.push_back(std::abs(r - report.mm_per_unit));
  report.spread = Median(deviation) / report.mm_per_unit;
  return report;
}

}  // namespace scm
