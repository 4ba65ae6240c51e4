#include "builder/self_detection.h"

#include <random>

#include <gtest/gtest.h>

#include "common/rigid3.h"
#include "tests/test_util.h"

namespace scm {
namespace {

// 40 points in a cube seen by three cameras; one representative each with
// a random descriptor, except point 9, which has two close ones.
ObjectModel CubeModel() {
  ObjectModel m;
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  std::uniform_int_distribution<int> value(0, 60);
  auto& rng = test::TestRng();
  for (int c = 0; c < 3; ++c) {
    ModelCamera cam;
    cam.name = "img_" + std::to_string(c) + ".png";
    cam.cam_from_object = Rigid3d(AngleAxisDeg(20.0 * (c - 1), {0, 1, 0}),
                                  Eigen::Vector3d(0, 0, 5));
    cam.intrinsics = CameraIntrinsics::Pinhole(640, 480, 600);
    m.cameras.push_back(cam);
  }
  m.descriptors.resize(41, 128);
  for (int p = 0; p < 40; ++p) {
    m.points.emplace_back(u(rng), u(rng), u(rng));
    m.stats.emplace_back();
    m.stats.back().track_length = static_cast<uint32_t>(3 + p);
    for (int r = 0; r < (p == 9 ? 2 : 1); ++r) {
      const int row = static_cast<int>(m.views.size());
      for (int k = 0; k < 128; ++k)
        m.descriptors(row, k) = static_cast<uint8_t>(value(rng));
      if (r == 1) {  // Point 9's second representative: close to the first.
        m.descriptors.row(row) = m.descriptors.row(row - 1);
        m.descriptors(row, 0) = static_cast<uint8_t>(m.descriptors(row, 0) + 9);
      }
      ModelView v;
      v.point_index = static_cast<uint32_t>(p);
      v.camera_index = static_cast<uint32_t>(r);
      m.views.push_back(v);
    }
  }
  // Point 8 has point 7's descriptor: neither passes the ratio test.
  m.descriptors.row(8) = m.descriptors.row(7);
  return m;
}

// Each photo sees every point at its projection with its (first, for point
// 9 its second) descriptor plus noise; point 3 is missing from photo 2 and
// point 5 is 10 px off everywhere.
std::vector<FeatureSet> Photos(const ObjectModel& m) {
  std::uniform_int_distribution<int> noise(-2, 2);
  std::vector<FeatureSet> photos(m.cameras.size());
  for (size_t c = 0; c < m.cameras.size(); ++c) {
    FeatureSet& f = photos[c];
    std::vector<int> rows;
    for (int p = 0; p < 40; ++p) {
      if (p == 3 && c == 2) continue;
      const Eigen::Vector2d px = m.cameras[c].intrinsics.Project(
          m.cameras[c].cam_from_object * m.points[p].cast<double>());
      Keypoint k;
      k.x = static_cast<float>(px.x() + (p == 5 ? 10 : 0.5));
      k.y = static_cast<float>(px.y() - 0.5);
      f.keypoints.push_back(k);
      rows.push_back(p < 9 ? p : p + 1);  // Row p + 1 from point 9 on.
    }
    f.descriptors.resize(static_cast<Eigen::Index>(rows.size()), 128);
    for (size_t i = 0; i < rows.size(); ++i)
      for (int k = 0; k < 128; ++k)
        f.descriptors(static_cast<Eigen::Index>(i), k) = static_cast<uint8_t>(
            m.descriptors(rows[i], k) + noise(test::TestRng()) + 2);
  }
  return photos;
}

TEST(SelfDetection, CountsPhotosWhereTheDetectorFindsThePoint) {
  const ObjectModel m = CubeModel();
  const std::vector<int> found =
      CountSelfDetections(m, Photos(m), SelfDetectionOptions());
  ASSERT_EQ(found.size(), 40u);
  EXPECT_EQ(found[0], 3);
  EXPECT_EQ(found[3], 2);  // Missing from one photo.
  EXPECT_EQ(found[5], 0);  // Matched, but 10 px from its projection.
  EXPECT_EQ(found[7], 0);  // Two points with one descriptor: ambiguous.
  EXPECT_EQ(found[8], 0);
  EXPECT_EQ(found[9], 3);  // Its two close representatives are no ambiguity.
  int everywhere = 0;
  for (int n : found) everywhere += n == 3;
  EXPECT_EQ(everywhere, 36);
  // A 12 px tolerance finds point 5 too.
  SelfDetectionOptions loose;
  loose.max_pixel_error = 12;
  EXPECT_EQ(CountSelfDetections(m, Photos(m), loose)[5], 3);
  EXPECT_THROW(CountSelfDetections(m, {}, SelfDetectionOptions()),
               std::invalid_argument);
  SelfDetectionOptions negative;
  negative.min_photos = -1;
  EXPECT_THROW(negative.Check(), std::invalid_argument);
}

TEST(SelfDetection, KeepPointsKeepsViewsAndRowsTogether) {
  ObjectModel m = CubeModel();
  const ObjectModel before = m;
  const std::vector<int> found =
      CountSelfDetections(m, Photos(m), SelfDetectionOptions());
  std::vector<bool> keep(found.size());
  for (size_t i = 0; i < found.size(); ++i) keep[i] = found[i] >= 3;
  KeepPoints(&m, keep);
  ASSERT_EQ(m.points.size(), 36u);
  ASSERT_EQ(m.views.size(), 37u);  // Point 9 keeps both representatives.
  EXPECT_NO_THROW(m.Check());
  // Point 9 is now point 5 (3, 5, 7 and 8 went), its rows 9 and 10 now 5, 6.
  EXPECT_EQ(m.points[5], before.points[9]);
  EXPECT_EQ(m.stats[5].track_length, before.stats[9].track_length);
  EXPECT_EQ(m.views[5].point_index, 5u);
  EXPECT_EQ(m.views[6].point_index, 5u);
  EXPECT_EQ(m.views[6].camera_index, 1u);
  EXPECT_TRUE(m.descriptors.row(6) == before.descriptors.row(10));
  EXPECT_TRUE(m.descriptors.row(36) == before.descriptors.row(40));
  for (size_t v = 1; v < m.views.size(); ++v)
    EXPECT_LE(m.views[v - 1].point_index, m.views[v].point_index);
  for (const Eigen::Vector3f& p : m.points) {
    EXPECT_TRUE((p.array() >= m.bbox_min.array()).all());
    EXPECT_TRUE((p.array() <= m.bbox_max.array()).all());
  }
  // Quantized descriptors cannot be selected afterwards.
  ObjectModel q = before;
  ProductQuantizerOptions pq;
  pq.centroids = 8;
  QuantizeDescriptors(&q, pq);
  EXPECT_THROW(KeepPoints(&q, std::vector<bool>(40, true)),
               std::invalid_argument);
}

}  // namespace
}  // namespace scm
