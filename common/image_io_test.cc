#include "common/image_io.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/test_util.h"

namespace scm {
namespace {

cv::Mat Gradient(int type) {
  cv::Mat m(48, 64, CV_8UC3);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      m.at<cv::Vec3b>(y, x) = cv::Vec3b(x * 4, y * 5, 200);
  cv::Mat out;
  if (type == CV_16UC3) {
    m.convertTo(out, CV_16UC3, 257.0);
  } else if (type == CV_8UC4) {
    cv::cvtColor(m, out, cv::COLOR_BGR2BGRA);
  } else if (type == CV_8UC1) {
    cv::cvtColor(m, out, cv::COLOR_BGR2GRAY);
  } else {
    out = m;
  }
  return out;
}

TEST(ImageIo, ReadsAllLayouts) {
  test::TempDir dir;
  const cv::Mat reference = Gradient(CV_8UC3);
  struct Case {
    const char* name;
    int type;
  } cases[] = {{"c8.png", CV_8UC3},
               {"c16.png", CV_16UC3},
               {"alpha.png", CV_8UC4},
               {"gray.png", CV_8UC1},
               {"c16.tif", CV_16UC3}};
  for (const Case& c : cases) {
    const std::string path = dir.File(c.name);
    ASSERT_TRUE(cv::imwrite(path, Gradient(c.type)));
    const cv::Mat color = ReadImageColor(path);
    const cv::Mat gray = ReadImageGray(path);
    EXPECT_EQ(color.type(), CV_8UC3) << c.name;
    EXPECT_EQ(gray.type(), CV_8UC1) << c.name;
    EXPECT_EQ(color.size(), reference.size());
    if (c.type != CV_8UC1) {
      EXPECT_LE(cv::norm(color, reference, cv::NORM_INF), 1.0) << c.name;
    }
  }
}

TEST(ImageIo, ClearErrors) {
  test::TempDir dir;
  auto expect_error = [](const std::string& path, const char* fragment) {
    try {
      ReadImageGray(path);
      ADD_FAILURE() << "no error for " << path;
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(path), std::string::npos) << msg;
      EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
    }
  };
  expect_error(dir.File("missing.png"), "not found");
  std::ofstream(dir.File("empty.png")).close();
  expect_error(dir.File("empty.png"), "empty");
  std::ofstream(dir.File("junk.jpg")) << "this is not a jpeg at all";
  expect_error(dir.File("junk.jpg"), "cannot decode");
  // A truncated PNG.
  std::vector<uchar> png;
  cv::imencode(".png", Gradient(CV_8UC3), png);
  std::ofstream(dir.File("cut.png"), std::ios::binary)
      .write(reinterpret_cast<const char*>(png.data()), png.size() / 3);
  expect_error(dir.File("cut.png"), "cannot decode");
  expect_error(dir.path().string(), "not a regular file");

  // Resource limit: a PNG and a JPEG whose headers claim more pixels than
  // kMaxImagePixels are refused before decoding; a zero-width one too.
  auto with_size = [&](const std::string& ext, int w, int h) {
    std::vector<uchar> bytes;
    cv::imencode(ext, Gradient(CV_8UC3), bytes);
    auto put16 = [&](size_t at, int v) {
      bytes[at] = static_cast<uchar>(v >> 8);
      bytes[at + 1] = static_cast<uchar>(v);
    };
    if (ext == ".png") {
      for (int k = 0; k < 4; ++k) {
        bytes[16 + k] = static_cast<uchar>(w >> (24 - 8 * k));
        bytes[20 + k] = static_cast<uchar>(h >> (24 - 8 * k));
      }
    } else {
      for (size_t i = 2; i + 8 < bytes.size(); ++i) {
        if (bytes[i] == 0xFF && bytes[i + 1] == 0xC0) {  // baseline SOF
          put16(i + 5, h);
          put16(i + 7, w);
          break;
        }
      }
    }
    const std::string path = dir.File("sized_" + std::to_string(w) + ext);
    std::ofstream(path, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    return path;
  };
  expect_error(with_size(".png", 20000, 20000), "exceed the limit of 120");
  expect_error(with_size(".jpg", 60000, 60000), "exceed the limit of 120");
  expect_error(with_size(".png", 0, 48), "not a valid image size");
  EXPECT_EQ(ReadImageGray(with_size(".png", 64, 48)).cols, 64);
}

TEST(ImageIo, Extensions) {
  EXPECT_TRUE(HasImageExtension("a/b/IMG_001.JPG"));
  EXPECT_TRUE(HasImageExtension("x.tiff"));
  EXPECT_FALSE(HasImageExtension("notes.txt"));
  EXPECT_FALSE(HasImageExtension("dir.png/readme"));
  EXPECT_FALSE(HasImageExtension("noext"));
}

TEST(ImageIo, ConversionsRejectBadLayouts) {
  EXPECT_THROW(To8Bit(cv::Mat()), std::invalid_argument);
  EXPECT_THROW(To8Bit(cv::Mat(4, 4, CV_8UC2)), std::invalid_argument);
  cv::Mat f(2, 2, CV_32FC1, cv::Scalar(0.5));
  EXPECT_EQ(To8Bit(f).at<uchar>(0, 0), 128);
}

}  // namespace
}  // namespace scm

namespace scm {
namespace {

TEST(ListImageFiles, SortedImagesAndSkipped) {
  test::TempDir dir;
  for (const char* name : {"b.png", "a.JPG", "c.tif", "notes.txt", "z.ply"}) {
    std::ofstream(dir.File(name)) << "x";
  }
  std::filesystem::create_directory(dir.File("sub.png"));
  std::vector<std::string> skipped;
  const std::vector<std::string> images =
      ListImageFiles(dir.path().string(), &skipped);
  ASSERT_EQ(images.size(), 3u);
  EXPECT_EQ(images[0], dir.File("a.JPG"));
  EXPECT_EQ(images[1], dir.File("b.png"));
  EXPECT_EQ(images[2], dir.File("c.tif"));
  ASSERT_EQ(skipped.size(), 2u);
  EXPECT_EQ(skipped[0], dir.File("notes.txt"));
  EXPECT_THROW(ListImageFiles(dir.File("none"), nullptr), std::runtime_error);
}

}  // namespace
}  // namespace scm
