#include "common/model_picture.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace scm {
namespace {

// The number of pixels of a region that differ from the panels' plain
// background.
int Drawn(const cv::Mat& picture, const cv::Rect& region) {
  cv::Mat diff;
  cv::absdiff(picture(region), cv::Scalar(32, 32, 32), diff);
  cv::Mat gray;
  cv::cvtColor(diff, gray, cv::COLOR_BGR2GRAY);
  return cv::countNonZero(gray > 10);
}

// Points only in one corner of the object's top face: seen from above they
// are drawn in that corner of the first panel and nowhere else in it.
TEST(ModelPicture, DrawsThePointsWhereTheyAreAndTheCameras) {
  ObjectModel m;
  m.name = "cube";
  for (int i = 0; i < 20; ++i) {
    for (int j = 0; j < 20; ++j) {
      m.points.emplace_back(0.5f + 0.025f * i, 0.5f + 0.025f * j, 1.0f);
      PointStats s;
      s.track_length = 2 + (i + j) % 30;
      m.stats.push_back(s);
    }
  }
  // Two cameras spanning the panel: at (-1, -1, 2) and (1, 1, 2).
  for (const double c : {-1.0, 1.0}) {
    ModelCamera cam;
    cam.cam_from_object.translation = -Eigen::Vector3d(c, c, 2);
    m.cameras.push_back(cam);
  }
  const int px = 200;
  const cv::Mat picture = DrawModelPicture(m, px);
  ASSERT_EQ(picture.type(), CV_8UC3);
  EXPECT_EQ(picture.cols, 3 * px);
  EXPECT_GT(picture.rows, px);
  // From above (x right, y up): the points fill the upper right quarter
  // of the frame spanned by the cameras, away from its centre.
  const int top = 28, h = px - top;
  const cv::Rect upper_right(px / 2 + 4, top + 4, px / 2 - 20, h / 2 - 20);
  const cv::Rect lower_left(4, top + h / 2 + 12, px / 2 - 20, h / 2 - 12);
  EXPECT_GT(Drawn(picture, upper_right), 1000);
  EXPECT_LT(Drawn(picture, lower_left), 200);  // A camera, no points.
  EXPECT_GT(Drawn(picture, lower_left), 0);
  // Points seen by more photos have another colour than those seen twice.
  cv::Mat panel = picture(cv::Rect(0, 0, px, px)).clone();
  std::vector<cv::Vec3b> colours;
  for (int y = 0; y < px; ++y)
    for (int x = px / 2; x < px; ++x)
      colours.push_back(panel.at<cv::Vec3b>(y, x));
  std::sort(colours.begin(), colours.end(),
            [](const cv::Vec3b& a, const cv::Vec3b& b) {
              return std::lexicographical_compare(a.val, a.val + 3, b.val,
                                                  b.val + 3);
            });
  colours.erase(std::unique(colours.begin(), colours.end()), colours.end());
  EXPECT_GT(colours.size(), 10u);
}

TEST(ModelPicture, AModelWithoutPointsAndSmallPanels) {
  ObjectModel empty;
  const cv::Mat picture = DrawModelPicture(empty, 160);
  EXPECT_EQ(picture.cols, 3 * 160);
  // "no points" written in each panel.
  EXPECT_GT(Drawn(picture, cv::Rect(0, 60, 160, 40)), 20);
  EXPECT_THROW(DrawModelPicture(empty, 100), std::invalid_argument);
}

}  // namespace
}  // namespace scm
