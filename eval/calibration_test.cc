#include "eval/calibration.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace scm {
namespace {

// Samples drawn from a known logistic model are fitted back to it.
TEST(FitLogistic, RecoversTheWeightsOfItsOwnModel) {
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0, 1);
  std::uniform_real_distribution<double> uniform(0, 1);
  const double w0 = -0.5, w1 = 2.0, w2 = -1.0;
  std::vector<std::vector<double>> x;
  std::vector<int> y;
  for (int i = 0; i < 20000; ++i) {
    const double a = normal(rng), b = normal(rng);
    const double p = 1 / (1 + std::exp(-(w0 + w1 * a + w2 * b)));
    x.push_back({a, b});
    y.push_back(uniform(rng) < p);
  }
  const std::vector<double> w = FitLogistic(x, y, /*l2=*/0);
  ASSERT_EQ(w.size(), 3u);
  EXPECT_NEAR(w[0], w0, 0.08);
  EXPECT_NEAR(w[1], w1, 0.1);
  EXPECT_NEAR(w[2], w2, 0.08);
}

// Separable data: the penalty keeps the weights finite and the order right.
TEST(FitLogistic, SeparableDataStaysFinite) {
  const std::vector<std::vector<double>> x = {{0}, {1}, {2}, {3}};
  const std::vector<int> y = {0, 0, 1, 1};
  const std::vector<double> w = FitLogistic(x, y, /*l2=*/1e-2);
  for (double v : w) EXPECT_TRUE(std::isfinite(v));
  EXPECT_GT(w[1], 0);
  EXPECT_THROW(FitLogistic({}, {}), std::invalid_argument);
  EXPECT_THROW(FitLogistic({{1}, {1, 2}}, {0, 1}), std::invalid_argument);
}

TEST(Calibrate, ReliabilityTableAndAveragePrecision) {
  // Ten poses at 0.95 (nine right), ten at 0.15 (two right); 25 frames.
  std::vector<double> c;
  std::vector<int> ok;
  for (int i = 0; i < 10; ++i) {
    c.push_back(0.95);
    ok.push_back(i < 9);
    c.push_back(0.15);
    ok.push_back(i < 2);
  }
  const CalibrationReport r = Calibrate(c, ok, /*positives=*/25);
  EXPECT_EQ(r.detections, 20);
  EXPECT_EQ(r.correct, 11);
  EXPECT_EQ(r.bins[9].detections, 10);
  EXPECT_EQ(r.bins[9].correct, 9);
  EXPECT_NEAR(r.bins[9].mean_confidence, 0.95, 1e-12);
  EXPECT_EQ(r.bins[1].detections, 10);
  // |0.9 - 0.95| / 2 + |0.2 - 0.15| / 2.
  EXPECT_NEAR(r.expected_calibration_error, 0.05, 1e-12);
  // Ties rank the wrong pose first: the 0.95 group's right poses sit at
  // ranks 2..10, the 0.15 group's at ranks 19 and 20.
  double ap = 0;
  for (int k = 1; k <= 9; ++k) ap += k / (k + 1.0);
  ap += 10 / 19.0 + 11 / 20.0;
  EXPECT_NEAR(r.average_precision, ap / 25, 1e-12);
  // A perfect ranking of every frame scores 1.
  EXPECT_NEAR(Calibrate({0.9, 0.8, 0.1}, {1, 1, 0}, 2).average_precision, 1,
              1e-12);
  EXPECT_NE(CalibrationMarkdown(r).find("| 0.9-1.0"), std::string::npos);
}

}  // namespace
}  // namespace scm
