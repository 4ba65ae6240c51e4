#include "detector/hess_check.h"

#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

TEST(HessCheck, KeepsMatchesOnTheHomographyAndDropsOutliers) {
  auto& rng = test::TestRng();
  std::uniform_real_distribution<double> u(0, 640);
  std::normal_distribution<double> noise(0, 1.0);
  Eigen::Matrix3d h;
  h << 0.9, 0.1, 30, -0.05, 1.1, -20, 1e-4, -5e-5, 1;
  std::vector<Eigen::Vector2d> train, frame;
  for (int i = 0; i < 80; ++i) {
    const Eigen::Vector2d p(u(rng), 0.75 * u(rng));
    Eigen::Vector2d q = (h * p.homogeneous()).hnormalized();
    if (i % 4 == 3) q = Eigen::Vector2d(u(rng), 0.75 * u(rng));  // Outlier.
    train.push_back(p);
    frame.push_back(q + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  HessCheckOptions options;
  options.max_error_px = 5;
  const std::vector<int> kept = HessCheck(train, frame, options);
  int inliers = 0, outliers = 0;
  for (int i : kept) (i % 4 == 3 ? outliers : inliers) += 1;
  EXPECT_GE(inliers, 58);  // Of 60.
  EXPECT_LE(outliers, 1);  // Of 20 (one may fall near the homography).
  // Repeatable.
  EXPECT_EQ(HessCheck(train, frame, options), kept);
}

TEST(HessCheck, TooFewMatchesAreAllKeptAndBadInputIsRejected) {
  const std::vector<Eigen::Vector2d> a = {{0, 0}, {1, 0}, {0, 1}};
  EXPECT_EQ(HessCheck(a, a, HessCheckOptions()).size(), 3u);
  EXPECT_THROW(HessCheck(a, {{0, 0}}, HessCheckOptions()),
               std::invalid_argument);
  HessCheckOptions bad;
  bad.max_error_px = 0;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace scm
