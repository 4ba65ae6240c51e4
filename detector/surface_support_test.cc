#include "detector/surface_support.h"

#include <gtest/gtest.h>

namespace scm {
namespace {

Keypoint At(float x, float y) {
  Keypoint k;
  k.x = x;
  k.y = y;
  return k;
}

TEST(MeasureSurfaceSupport, Nominal) {
  // Predicted points in four 32-pixel cells, keypoints in two of them and
  // in a cell with no predicted point.
  const std::vector<Eigen::Vector2d> predicted = {
      {10, 10}, {20, 12}, {40, 10}, {10, 40}, {40, 40}};
  const std::vector<Keypoint> keypoints = {At(5, 5), At(45, 50), At(200, 200)};
  const SurfaceSupport s =
      MeasureSurfaceSupport(predicted, keypoints, 640, 480, 32);
  EXPECT_EQ(s.cells, 4);
  EXPECT_EQ(s.textured_cells, 2);
  EXPECT_DOUBLE_EQ(s.Fraction(), 0.5);
}

TEST(MeasureSurfaceSupport, PointsOutsideTheFrameAreSkipped) {
  const std::vector<Eigen::Vector2d> predicted = {
      {-1, 10}, {10, -0.5}, {640, 10}, {10, 480}, {639.5, 479.5}};
  const SurfaceSupport s = MeasureSurfaceSupport(
      predicted, {At(639, 479), At(-3, 10)}, 640, 480, 32);
  EXPECT_EQ(s.cells, 1);  // Only the last, in the bottom-right cell.
  EXPECT_EQ(s.textured_cells, 1);
  EXPECT_EQ(MeasureSurfaceSupport({}, {}, 640, 480, 32).Fraction(), 1);
}

TEST(IsSupported, ThresholdMinimumCellsAndOff) {
  SurfaceSupportOptions options;
  EXPECT_TRUE(IsSupported({20, 12}, options));   // 0.6
  EXPECT_FALSE(IsSupported({20, 10}, options));  // 0.5
  // Too few cells to judge: kept.
  EXPECT_TRUE(IsSupported({options.min_cells - 1, 0}, options));
  EXPECT_FALSE(IsSupported({options.min_cells, 0}, options));
  options.enabled = false;
  EXPECT_TRUE(IsSupported({20, 0}, options));
  options = SurfaceSupportOptions();
  options.min_fraction = 0;  // scm-detect --min-surface-support 0.
  EXPECT_TRUE(IsSupported({20, 0}, options));
  options.min_fraction = 1.5;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace scm
