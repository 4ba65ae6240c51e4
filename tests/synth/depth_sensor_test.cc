#include "tests/synth/depth_sensor.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace scm::synth {
namespace {

TEST(SimulateDepthSensor, NoiseStepsHolesAndTheWall) {
  // A plane at 1 m on the left half, nothing on the right; a dark patch.
  cv::Mat depth(200, 200, CV_32F, cv::Scalar(1000));
  depth(cv::Rect(100, 0, 100, 200))
      .setTo(cv::Scalar(std::numeric_limits<float>::infinity()));
  cv::Mat gray(200, 200, CV_8UC1, cv::Scalar(128));
  gray(cv::Rect(10, 10, 20, 20)).setTo(cv::Scalar(5));
  DepthSensorOptions options;
  const cv::Mat out = SimulateDepthSensor(depth, gray, options);
  ASSERT_EQ(out.type(), CV_16UC1);
  // The plane: mean 1 m, spread about the noise (1.5 mm) with the 2.85 mm
  // steps (their own sqrt(1/12) of a step), a value a step apart.
  double sum = 0, sq = 0;
  int n = 0;
  for (int y = 40; y < 200; ++y) {
    for (int x = 40; x < 90; ++x) {
      const uint16_t v = out.at<uint16_t>(y, x);
      if (v == 0) continue;
      const double mm = v * options.depth_scale_mm;
      sum += mm;
      sq += mm * mm;
      ++n;
    }
  }
  ASSERT_GT(n, 7500);
  const double mean = sum / n, sd = std::sqrt(sq / n - mean * mean);
  EXPECT_NEAR(mean, 1000, 0.3);
  EXPECT_GT(sd, 1.3);
  EXPECT_LT(sd, 2.2);
  // The dark patch and the edge at x = 100 return nothing; the empty half
  // is the wall at 1.5 m.
  EXPECT_EQ(cv::countNonZero(out(cv::Rect(12, 12, 16, 16))), 0);
  EXPECT_EQ(out.at<uint16_t>(100, 99), 0);
  EXPECT_EQ(out.at<uint16_t>(100, 100), 0);
  const double wall = out.at<uint16_t>(100, 150) * options.depth_scale_mm;
  EXPECT_NEAR(wall, 1500, 15);
  // No wall: no return there.
  options.background_mm = 0;
  EXPECT_EQ(SimulateDepthSensor(depth, gray, options).at<uint16_t>(100, 150),
            0);
  options.dropout = 1.5;
  EXPECT_THROW(SimulateDepthSensor(depth, gray, options),
               std::invalid_argument);
}

}  // namespace
}  // namespace scm::synth
