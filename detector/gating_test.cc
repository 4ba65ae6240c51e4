#include "detector/gating.h"

#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

Eigen::Vector3f Around(const Eigen::Vector3f& axis, double spread,
                       std::mt19937& rng) {
  std::normal_distribution<float> n(0, static_cast<float>(spread));
  return (axis + Eigen::Vector3f(n(rng), n(rng), n(rng))).normalized();
}

TEST(GateByViewVectors, DropsFarSideMatches) {
  auto& rng = test::TestRng();
  std::vector<GatingInput> matches;
  // 60 matches seen from the front (+x, cameras 0-2), 25 wrong matches to
  // the far side (-x, cameras 6-8).
  for (int i = 0; i < 60; ++i)
    matches.push_back({Around({1, 0, 0}, 0.3, rng), uint32_t(i % 3)});
  for (int i = 0; i < 25; ++i)
    matches.push_back({Around({-1, 0, 0}, 0.3, rng), uint32_t(6 + i % 3)});
  const std::vector<int> kept = GateByViewVectors(matches, 12, GatingOptions());
  int front = 0, back = 0;
  for (int i : kept) (i < 60 ? front : back)++;
  EXPECT_GE(front, 57);
  EXPECT_EQ(back, 0);
  // Disabled: everything passes.
  GatingOptions off;
  off.enabled = false;
  EXPECT_EQ(GateByViewVectors(matches, 12, off).size(), matches.size());
  EXPECT_TRUE(GateByViewVectors({}, 12, GatingOptions()).empty());
  off.max_angle_deg = 0;
  EXPECT_THROW(off.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace scm
