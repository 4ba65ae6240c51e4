#include "detector/ransac.h"

#include <cmath>
#include <optional>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>

namespace scm {
namespace {

// A line y = a x + b through 2-point samples; the errors are vertical
// distances in "pixels".
struct Line {
  double a = 0, b = 0;
};

class LineEstimator {
 public:
  using Model = Line;
  static constexpr int kSampleSize = 2;

  explicit LineEstimator(std::vector<Eigen::Vector2d> xy, bool refit = false)
      : xy_(std::move(xy)), refit_(refit) {}
  int NumData() const { return static_cast<int>(xy_.size()); }
  std::vector<Line> Estimate(const int* s) const {
    ++calls;
    const Eigen::Vector2d& p = xy_[s[0]];
    const Eigen::Vector2d& q = xy_[s[1]];
    if (std::abs(q.x() - p.x()) < 1e-12) return {};
    const double a = (q.y() - p.y()) / (q.x() - p.x());
    return {Line{a, p.y() - a * p.x()}};
  }
  void SquaredErrors(const Line& l, std::vector<double>* errors) const {
    errors->resize(xy_.size());
    for (size_t i = 0; i < xy_.size(); ++i) {
      const double e = xy_[i].y() - (l.a * xy_[i].x() + l.b);
      (*errors)[i] = e * e;
    }
  }
  // Least squares over the inliers.
  std::optional<Line> Refit(const std::vector<int>& inliers) const {
    if (!refit_) return std::nullopt;
    ++refits;
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (int i : inliers) {
      sx += xy_[i].x();
      sy += xy_[i].y();
      sxx += xy_[i].x() * xy_[i].x();
      sxy += xy_[i].x() * xy_[i].y();
    }
    const double n = static_cast<double>(inliers.size());
    const double a = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    return Line{a, (sy - a * sx) / n};
  }

  mutable int calls = 0;
  mutable int refits = 0;

 private:
  std::vector<Eigen::Vector2d> xy_;
  bool refit_;
};

// `inliers` points on y = 2x + 1 (noise below 0.5), then `outliers`
// anywhere.
std::vector<Eigen::Vector2d> LineData(int inliers, int outliers,
                                      unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> x(0, 100), y(-300, 300),
      noise(-0.5, 0.5);
  std::vector<Eigen::Vector2d> xy;
  for (int i = 0; i < inliers; ++i) {
    const double xi = x(rng);
    xy.emplace_back(xi, 2 * xi + 1 + noise(rng));
  }
  for (int i = 0; i < outliers; ++i) xy.emplace_back(x(rng), y(rng));
  return xy;
}

TEST(Ransac, FindsTheConsensusAmongOutliers) {
  const LineEstimator estimator(LineData(60, 40, 3));
  RansacOptions options;
  options.max_error_px = 2;
  const auto result = Ransac(estimator, options, 10);
  ASSERT_TRUE(result);
  EXPECT_NEAR(result->model.a, 2, 0.05);
  EXPECT_NEAR(result->model.b, 1, 3);
  EXPECT_GE(result->stats.num_inliers, 60);
  EXPECT_LE(result->stats.num_inliers, 62);  // A chance outlier or two.
  EXPECT_EQ(result->stats.num_inliers,
            static_cast<int>(result->inliers.size()));
  for (int i = 0; i < 60; ++i) {
    EXPECT_TRUE(std::find(result->inliers.begin(), result->inliers.end(), i) !=
                result->inliers.end())
        << i;
  }
}

TEST(Ransac, IsDeterministicForASeedAndAdaptsItsIterations) {
  RansacOptions options;
  options.max_error_px = 2;
  const std::vector<Eigen::Vector2d> data = LineData(90, 10, 5);
  const LineEstimator a(data), b(data);
  const auto ra = Ransac(a, options, 10);
  const auto rb = Ransac(b, options, 10);
  ASSERT_TRUE(ra && rb);
  EXPECT_EQ(ra->inliers, rb->inliers);
  EXPECT_EQ(ra->model.a, rb->model.a);
  EXPECT_EQ(ra->stats.num_iterations, rb->stats.num_iterations);
  // 90% inliers: a handful of samples reach 0.999 confidence, far below
  // the cap that 10 inliers of 100 would need.
  EXPECT_LT(ra->stats.num_iterations, 20);
  EXPECT_EQ(ra->stats.max_iterations,
            RequiredIterations(100, 10, 2, 0.999, 2000));
  EXPECT_GT(ra->stats.max_iterations, 500);
  EXPECT_EQ(a.calls, ra->stats.num_iterations);
}

TEST(Ransac, RefitIsKeptOnlyWithAtLeastAsManyInliers) {
  RansacOptions options;
  options.max_error_px = 1;
  const LineEstimator plain(LineData(50, 50, 7));
  const LineEstimator refit(LineData(50, 50, 7), true);
  const auto rp = Ransac(plain, options, 10);
  const auto rr = Ransac(refit, options, 10);
  ASSERT_TRUE(rp && rr);
  EXPECT_EQ(refit.refits, 1);
  EXPECT_GE(rr->inliers.size(), rp->inliers.size());
}

TEST(Ransac, NoModelWithTooFewData) {
  RansacOptions options;
  const LineEstimator one({Eigen::Vector2d(1, 1)});
  EXPECT_FALSE(Ransac(one, options, 2));
  // Every sample degenerate (all x equal): no model at all.
  const LineEstimator vertical(
      {Eigen::Vector2d(1, 1), Eigen::Vector2d(1, 2), Eigen::Vector2d(1, 3)});
  EXPECT_FALSE(Ransac(vertical, options, 2));
}

TEST(RequiredIterations, FollowsTheSampleFormulaUpToTheCap) {
  // 50% inliers, 4-point samples, 0.999: log(0.001) / log(1 - 1/16) = 107.
  EXPECT_EQ(RequiredIterations(100, 50, 4, 0.999, 2000), 108);
  EXPECT_EQ(RequiredIterations(100, 5, 4, 0.999, 2000), 2000);
  EXPECT_EQ(RequiredIterations(10, 10, 4, 0.999, 2000), 1);
  EXPECT_EQ(RequiredIterations(0, 10, 4, 0.999, 2000), 2000);
}

TEST(RansacOptions, CheckNamesTheField) {
  RansacOptions o;
  EXPECT_NO_THROW(o.Check());
  o.confidence = 1;
  try {
    o.Check();
    ADD_FAILURE() << "confidence 1 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ransac: confidence = 1"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace scm
