#include "tests/synth/depth_sensor.h"

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace scm::synth {

void DepthSensorOptions::Check() const {
  if (!(depth_scale_mm > 0))
    throw std::invalid_argument("depth sensor: depth scale must be > 0");
  if (noise_mm_at_1m < 0 || quantization_mm_at_1m < 0 || edge_jump_mm < 0 ||
      edge_radius_px < 0 || dark_grey < 0 || background_mm < 0)
    throw std::invalid_argument("depth sensor: negative option");
  if (!(dropout >= 0 && dropout < 1))
    throw std::invalid_argument("depth sensor: dropout must be in [0, 1)");
}

cv::Mat SimulateDepthSensor(const cv::Mat& depth_mm, const cv::Mat& gray,
                            const DepthSensorOptions& options) {
  options.Check();
  if (depth_mm.type() != CV_32FC1 || gray.type() != CV_8UC1 ||
      depth_mm.size() != gray.size())
    throw std::invalid_argument(
        "SimulateDepthSensor: CV_32F depth and 8-bit grey of one size");
  // The scene's depth, the background wall where nothing was drawn.
  cv::Mat z = depth_mm.clone();
  for (int y = 0; y < z.rows; ++y) {
    float* row = z.ptr<float>(y);
    for (int x = 0; x < z.cols; ++x)
      if (!std::isfinite(row[x]))
        row[x] = static_cast<float>(options.background_mm);
  }
  // Depth edges: the largest jump to a 4-neighbour, dilated.
  cv::Mat edge = cv::Mat::zeros(z.size(), CV_8UC1);
  for (int y = 0; y < z.rows; ++y) {
    for (int x = 0; x < z.cols; ++x) {
      const float c = z.at<float>(y, x);
      const float r = x + 1 < z.cols ? z.at<float>(y, x + 1) : c;
      const float d = y + 1 < z.rows ? z.at<float>(y + 1, x) : c;
      const bool jump = std::abs(r - c) > options.edge_jump_mm ||
                        std::abs(d - c) > options.edge_jump_mm;
      if (jump) edge.at<uint8_t>(y, x) = 255;
    }
  }
  if (options.edge_radius_px > 0) {
    const int k = 2 * options.edge_radius_px + 1;
    cv::dilate(edge, edge,
               cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
  }
  std::mt19937 rng(options.seed);
  std::normal_distribution<double> normal(0, 1);
  std::uniform_real_distribution<double> uniform(0, 1);
  cv::Mat out = cv::Mat::zeros(z.size(), CV_16UC1);
  for (int y = 0; y < z.rows; ++y) {
    for (int x = 0; x < z.cols; ++x) {
      const double depth = z.at<float>(y, x);
      const double dropped = uniform(rng);
      const double noise = normal(rng);
      if (!(depth > 0) || edge.at<uint8_t>(y, x) ||
          gray.at<uint8_t>(y, x) < options.dark_grey ||
          dropped < options.dropout)
        continue;
      const double m2 = (depth / 1000) * (depth / 1000);
      double measured = depth + options.noise_mm_at_1m * m2 * noise;
      const double step = options.quantization_mm_at_1m * m2;
      if (step > 0) measured = step * std::round(measured / step);
      const double value = std::round(measured / options.depth_scale_mm);
      if (value >= 1 && value <= 65535)
        out.at<uint16_t>(y, x) = static_cast<uint16_t>(value);
    }
  }
  return out;
}

}  // namespace scm::synth
