#include "builder/static_background.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

// Extracts features from every image and runs the static-feature search.
StaticSuppressionReport ExtractAndFind(const std::vector<cv::Mat>& images,
                                       int max_features,
                                       std::vector<FeatureSet>* features) {
  FeatureOptions fo;
  fo.max_num_features = max_features;
  std::vector<cv::Size> sizes;
  for (const cv::Mat& im : images) {
    features->push_back(ExtractFeatures(im, fo));
    sizes.push_back(im.size());
  }
  return FindStaticFeatures(*features, sizes, StaticSuppressionOptions());
}

// On a rendered fixed-camera turntable in a textured room, the room's
// features are flagged and the object's are not.
TEST(FindStaticFeatures, SyntheticTurntableRoom) {
  synth::TurntableOptions render;
  render.num_views = 36;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderTurntable(render, &images);
  std::vector<FeatureSet> features;
  const StaticSuppressionReport r = ExtractAndFind(images, 2000, &features);
  ASSERT_TRUE(r.applied);
  // Classify by the ground-truth object mask, dilated by 3 px to count
  // features on the silhouette edge as neither.
  int64_t object_total = 0, object_flagged = 0, room_total = 0,
          room_flagged = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    cv::Mat near;
    cv::dilate(scene.images[i].object_mask, near, cv::Mat(), cv::Point(-1, -1),
               3);
    const cv::Mat& inside = scene.images[i].object_mask;
    for (size_t k = 0; k < features[i].size(); ++k) {
      const int x = cvRound(features[i].keypoints[k].x),
                y = cvRound(features[i].keypoints[k].y);
      // The upper part of the frame sees only the room (above the object).
      const bool room = y < 100 && !near.at<uchar>(y, x);
      if (inside.at<uchar>(y, x)) {
        ++object_total;
        object_flagged += r.is_static[i][k];
      } else if (room) {
        ++room_total;
        room_flagged += r.is_static[i][k];
      }
    }
  }
  std::cerr << "room features flagged " << room_flagged << "/" << room_total
            << ", object features flagged " << object_flagged << "/"
            << object_total << "\n";
  ASSERT_GT(object_total, 1000);
  ASSERT_GT(room_total, 1000);
  EXPECT_GT(room_flagged, 0.8 * room_total);
  EXPECT_LT(object_flagged, 0.02 * object_total);
}

// A moving camera (walk-around) has no static background: nothing dropped.
TEST(FindStaticFeatures, WalkaroundIsNotStatic) {
  synth::WalkaroundOptions render;
  render.num_views = 18;
  render.elevations_deg = {30};
  std::vector<cv::Mat> images;
  synth::RenderWalkaround(render, &images);
  std::vector<FeatureSet> features;
  const StaticSuppressionReport r = ExtractAndFind(images, 1500, &features);
  EXPECT_FALSE(r.applied);
  EXPECT_LT(r.num_static, 0.02 * r.num_features);
}

TEST(RemoveFlagged, KeepsRowsAligned) {
  FeatureSet f;
  f.keypoints.resize(3);
  f.descriptors = DescriptorMatrix::Zero(3, 128);
  for (int i = 0; i < 3; ++i) {
    f.keypoints[i].x = static_cast<float>(i);
    f.descriptors(i, 0) = static_cast<uint8_t>(10 + i);
  }
  const FeatureSet out = RemoveFlagged(f, {false, true, false});
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out.keypoints[1].x, 2.0f);
  EXPECT_EQ(out.descriptors(1, 0), 12);
}

}  // namespace
}  // namespace scm
