#include "common/box.h"

#include <gtest/gtest.h>

namespace scm {
namespace {

TEST(BoxCorners, EveryCornerOnceInBitOrder) {
  const auto c =
      BoxCorners(Eigen::Vector3d(0, 1, 2), Eigen::Vector3d(10, 11, 12));
  EXPECT_EQ(c[0], Eigen::Vector3d(0, 1, 2));
  EXPECT_EQ(c[1], Eigen::Vector3d(10, 1, 2));
  EXPECT_EQ(c[2], Eigen::Vector3d(0, 11, 2));
  EXPECT_EQ(c[4], Eigen::Vector3d(0, 1, 12));
  EXPECT_EQ(c[7], Eigen::Vector3d(10, 11, 12));
}

TEST(Box2, ExtendsGrowsAndContains) {
  Box2<double> box;
  EXPECT_TRUE(box.empty());
  box.Extend(10, 20);
  EXPECT_FALSE(box.empty());
  EXPECT_EQ(box.width(), 0);
  box.Extend(30, 60);
  box.Extend(20, 40);
  EXPECT_EQ(box.x0, 10);
  EXPECT_EQ(box.y1, 60);
  EXPECT_EQ(box.width(), 20);
  EXPECT_EQ(box.height(), 40);
  EXPECT_TRUE(box.Contains(10, 60));  // Edges are inside.
  EXPECT_FALSE(box.Contains(9.9, 30));
  const Box2<double> g = box.Grown(0.1, 2);  // 4 and 6 on each side.
  EXPECT_DOUBLE_EQ(g.x0, 6);
  EXPECT_DOUBLE_EQ(g.x1, 34);
  EXPECT_DOUBLE_EQ(g.y0, 14);
  EXPECT_DOUBLE_EQ(g.y1, 66);
  EXPECT_TRUE(g.Contains(9.9, 30));
  EXPECT_FALSE(Box2<float>().Grown(0.5f).Contains(0, 0));
}

}  // namespace
}  // namespace scm
