#include "detector/frame_source.h"

#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "tests/test_util.h"

namespace scm {
namespace {

TEST(FrameSource, FolderInOrderWithBadFrame) {
  test::TempDir dir;
  cv::imwrite(dir.File("f2.png"), cv::Mat(32, 48, CV_16UC1, cv::Scalar(4000)));
  cv::imwrite(dir.File("f1.png"),
              cv::Mat(32, 48, CV_8UC4, cv::Scalar(1, 2, 3, 4)));
  std::ofstream(dir.File("f3.png")) << "corrupt";
  std::ofstream(dir.File("list.txt")) << "not an image";
  auto source = OpenFrameSource(dir.path().string());
  Frame frame;
  ASSERT_TRUE(source->Next(&frame));
  EXPECT_EQ(frame.name, "f1.png");
  EXPECT_EQ(frame.image.type(), CV_8UC3);
  EXPECT_TRUE(frame.error.empty());
  ASSERT_TRUE(source->Next(&frame));
  EXPECT_EQ(frame.name, "f2.png");
  EXPECT_EQ(frame.image.type(), CV_8UC3);
  ASSERT_TRUE(source->Next(&frame));
  EXPECT_EQ(frame.name, "f3.png");
  EXPECT_EQ(frame.index, 2);
  EXPECT_TRUE(frame.image.empty());
  EXPECT_NE(frame.error.find("f3.png"), std::string::npos);
  EXPECT_FALSE(source->Next(&frame));
  EXPECT_FALSE(source->Next(&frame));
}

TEST(FrameSource, SingleImageAndVideo) {
  test::TempDir dir;
  cv::imwrite(dir.File("one.jpg"),
              cv::Mat(32, 48, CV_8UC3, cv::Scalar(9, 9, 9)));
  auto image = OpenFrameSource(dir.File("one.jpg"));
  Frame frame;
  ASSERT_TRUE(image->Next(&frame));
  EXPECT_EQ(frame.name, "one.jpg");
  EXPECT_FALSE(image->Next(&frame));

  const std::string video = dir.File("clip.avi");
  {
    cv::VideoWriter writer(video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                           10, cv::Size(64, 48));
    ASSERT_TRUE(writer.isOpened());
    for (int i = 0; i < 5; ++i) {
      writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(i * 40, 0, 0)));
    }
  }
  auto clip = OpenFrameSource(video);
  int n = 0;
  while (clip->Next(&frame)) {
    EXPECT_EQ(frame.index, n);
    EXPECT_EQ(frame.name, std::to_string(n));
    EXPECT_EQ(frame.image.size(), cv::Size(64, 48));
    ++n;
  }
  EXPECT_EQ(n, 5);
  EXPECT_EQ(clip->EndNote(), "");
}

// A video cut mid-file (a copy that did not finish): the frames before the
// cut, then a clean end that says what happened.
TEST(FrameSource, VideoCutMidFile) {
  test::TempDir dir;
  const std::string video = dir.File("clip.avi");
  {
    cv::VideoWriter writer(video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                           10, cv::Size(160, 120));
    ASSERT_TRUE(writer.isOpened());
    cv::Mat noise(120, 160, CV_8UC3);
    for (int i = 0; i < 30; ++i) {
      cv::randu(noise, 0, 255);
      writer.write(noise);
    }
  }
  std::ifstream in(video, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::ofstream(dir.File("cut.avi"), std::ios::binary)
      << bytes.substr(0, bytes.size() / 2);
  auto clip = OpenFrameSource(dir.File("cut.avi"));
  Frame frame;
  int n = 0;
  while (clip->Next(&frame)) ++n;
  EXPECT_GT(n, 5);
  EXPECT_LT(n, 30);
  EXPECT_NE(clip->EndNote().find("file cut or corrupt"), std::string::npos)
      << clip->EndNote();
  EXPECT_FALSE(clip->Next(&frame));
}

TEST(FrameSource, Errors) {
  test::TempDir dir;
  EXPECT_THROW(OpenFrameSource(dir.File("none.png")), std::runtime_error);
  EXPECT_THROW(OpenFrameSource(dir.path().string()), std::runtime_error);
  std::ofstream(dir.File("data.bin")) << "garbage bytes";
  try {
    OpenFrameSource(dir.File("data.bin"));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("data.bin"), std::string::npos);
  }
}

}  // namespace
}  // namespace scm
