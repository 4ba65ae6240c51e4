#include "builder/image_set.h"

#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/test_util.h"

namespace scm {
namespace {

TEST(LoadImageSet, Nominal) {
  test::TempDir dir;
  std::filesystem::create_directory(dir.File("masks"));
  const cv::Mat image(48, 64, CV_8UC3, cv::Scalar(10, 20, 30));
  cv::imwrite(dir.File("b.png"), image);
  cv::imwrite(dir.File("a.jpg"), image);
  std::ofstream(dir.File("broken.png")) << "not a png";
  std::ofstream(dir.File("readme.txt")) << "hello";
  cv::imwrite(dir.File("masks/a.jpg.png"),
              cv::Mat(48, 64, CV_8UC1, cv::Scalar(255)));

  ImageSetOptions options;
  options.images_dir = dir.path().string();
  options.masks_dir = dir.File("masks");
  const ImageSet set = LoadImageSet(options);
  ASSERT_EQ(set.images.size(), 2u);
  EXPECT_EQ(set.images[0].name, "a.jpg");
  EXPECT_EQ(set.images[0].width, 64);
  EXPECT_EQ(set.images[0].height, 48);
  EXPECT_EQ(set.images[0].mask_path, dir.File("masks/a.jpg.png"));
  EXPECT_EQ(set.images[1].name, "b.png");
  EXPECT_TRUE(set.images[1].mask_path.empty());
  ASSERT_EQ(set.missing_masks.size(), 1u);
  EXPECT_EQ(set.missing_masks[0], "b.png");
  ASSERT_EQ(set.unreadable.size(), 1u);
  EXPECT_NE(set.unreadable[0].find("broken.png"), std::string::npos);
  ASSERT_EQ(set.skipped.size(), 1u);
}

TEST(LoadImageSet, Errors) {
  test::TempDir dir;
  ImageSetOptions options;
  options.images_dir = dir.File("nowhere");
  EXPECT_THROW(LoadImageSet(options), std::runtime_error);

  options.images_dir = dir.path().string();
  for (int i = 0; i < 3; ++i) {
    cv::imwrite(dir.File("img" + std::to_string(i) + ".png"),
                cv::Mat(8, 8, CV_8UC1, cv::Scalar(0)));
  }
  options.max_images = 2;
  EXPECT_THROW(LoadImageSet(options), std::runtime_error);

  options.max_images = 10;
  std::filesystem::create_directory(dir.File("masks"));
  cv::imwrite(dir.File("masks/img0.png.png"),
              cv::Mat(4, 4, CV_8UC1, cv::Scalar(0)));
  options.masks_dir = dir.File("masks");
  try {
    LoadImageSet(options);
    FAIL() << "mask size mismatch not reported";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("img0.png.png"), std::string::npos);
  }
  options.masks_dir = dir.File("no_masks_here");
  EXPECT_THROW(LoadImageSet(options), std::runtime_error);
  options.images_dir.clear();
  EXPECT_THROW(LoadImageSet(options), std::invalid_argument);
}

}  // namespace
}  // namespace scm
