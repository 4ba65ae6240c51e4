#pragma once

// A depth camera registered to the colour camera, for RGB-D test frames
// (issue 24): the renderer's exact camera-frame depth turned into what a
// structured-light sensor (Kinect-like) delivers. Noise and quantization
// grow with the square of the distance (Khoshelham & Oude Elberink,
// "Accuracy and resolution of Kinect depth data", Sensors 2012: about
// 1.5 mm of noise and 2.9 mm steps at 1 m), there are holes at depth
// edges, on dark surfaces and at random, and the value is written as
// BOP's 16-bit depth (value x depth_scale = millimetres, 0 = none).

#include <cstdint>

#include <opencv2/core.hpp>

namespace scm::synth {

struct DepthSensorOptions {
  double depth_scale_mm = 0.1;          // Millimetres per stored unit.
  double noise_mm_at_1m = 1.5;          // Gaussian sigma at 1 m, ~z^2.
  double quantization_mm_at_1m = 2.85;  // Depth step at 1 m, ~z^2.
  // Pixels within edge_radius_px of a depth jump of more than
  // edge_jump_mm return nothing (the projector's shadow, mixed pixels).
  double edge_jump_mm = 15;
  int edge_radius_px = 1;
  // Surfaces darker than this grey level (0-255) return nothing.
  double dark_grey = 20;
  double dropout = 0.005;  // Random holes, a fraction of the pixels.
  // Where the scene has nothing (the renderer's infinite depth): a wall at
  // this distance, or no return when 0.
  double background_mm = 1500;
  uint32_t seed = 1;

  void Check() const;
};

// `depth_mm` is the renderer's camera z (CV_32F, millimetres, +inf where
// nothing was drawn), `gray` the colour frame as 8-bit grey (for the dark
// surfaces), same size. Returns CV_16U: round(measured / depth_scale_mm),
// 0 for no return.
cv::Mat SimulateDepthSensor(const cv::Mat& depth_mm, const cv::Mat& gray,
                            const DepthSensorOptions& options);

}  // namespace scm::synth
