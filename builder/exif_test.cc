#include "builder/exif.h"

#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/test_util.h"

namespace scm {
namespace {

// Builds a little-endian TIFF block with IFD0 -> Exif IFD holding the given
// FocalLength (rational) and FocalLengthIn35mmFilm (short, 0 = absent).
std::string ExifBlock(double focal_mm, int focal_35mm) {
  std::string t;
  auto u16 = [&](uint16_t v) {
    t.push_back(static_cast<char>(v & 0xFF));
    t.push_back(static_cast<char>(v >> 8));
  };
  auto u32 = [&](uint32_t v) {
    for (int k = 0; k < 4; ++k) t.push_back(static_cast<char>(v >> (8 * k)));
  };
  t += "II";
  u16(42);
  u32(8);  // IFD0 at 8.
  // IFD0: one entry, ExifIFD pointer -> 26.
  u16(1);
  u16(0x8769);
  u16(4);
  u32(1);
  u32(26);
  u32(0);  // Next IFD.
  // Exif IFD at 26: FocalLength (rational at 26 + 2 + 2*12 + 4 = 56), 35 mm.
  const uint16_t entries = focal_35mm > 0 ? 2 : 1;
  u16(entries);
  const uint32_t rational_at = 26 + 2 + 12 * entries + 4;
  u16(0x920A);
  u16(5);
  u32(1);
  u32(rational_at);
  if (focal_35mm > 0) {
    u16(0xA405);
    u16(3);
    u32(1);
    u16(static_cast<uint16_t>(focal_35mm));
    u16(0);
  }
  u32(0);
  u32(static_cast<uint32_t>(focal_mm * 1000));
  u32(1000);
  return "Exif" + std::string(2, '\0') + t;
}

std::string JpegWithExif(const std::string& exif) {
  std::vector<uchar> jpeg;
  cv::imencode(".jpg", cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3)), jpeg);
  std::string bytes(jpeg.begin(), jpeg.end());
  const size_t len = exif.size() + 2;
  std::string app1 = "\xFF\xE1";
  app1.push_back(static_cast<char>(len >> 8));
  app1.push_back(static_cast<char>(len & 0xFF));
  return bytes.substr(0, 2) + app1 + exif + bytes.substr(2);
}

TEST(Exif, FocalLengthFrom35mmEquivalent) {
  const std::optional<ExifFocal> e =
      ParseJpegExif(JpegWithExif(ExifBlock(4.25, 28)));
  ASSERT_TRUE(e.has_value());
  EXPECT_DOUBLE_EQ(*e->focal_length_mm, 4.25);
  EXPECT_DOUBLE_EQ(*e->focal_length_35mm, 28);
  EXPECT_NEAR(*ExifFocalLengthPx(*e, 4000, 3000), 28.0 / 36.0 * 4000, 1e-9);
  // The same file read from disk, and a decodable JPEG still.
  test::TempDir dir;
  const std::string path = dir.File("photo.jpg");
  std::ofstream(path, std::ios::binary) << JpegWithExif(ExifBlock(4.25, 28));
  EXPECT_FALSE(cv::imread(path).empty());
  EXPECT_NEAR(*ReadExifFocalLengthPx(path, 64, 48), 28.0 / 36.0 * 64, 1e-9);
}

TEST(Exif, MissingOrMalformedIsNotAnError) {
  // Focal length alone, without a sensor size, cannot give pixels.
  const std::optional<ExifFocal> e =
      ParseJpegExif(JpegWithExif(ExifBlock(4.25, 0)));
  ASSERT_TRUE(e.has_value());
  EXPECT_FALSE(ExifFocalLengthPx(*e, 640, 480).has_value());
  std::vector<uchar> png;
  cv::imencode(".png", cv::Mat(8, 8, CV_8UC1, cv::Scalar(0)), png);
  EXPECT_FALSE(ParseJpegExif(std::string(png.begin(), png.end())).has_value());
  // Every truncation of a file with EXIF is handled without a crash.
  const std::string good = JpegWithExif(ExifBlock(4.25, 28));
  for (size_t n = 0; n < 120; ++n) ParseJpegExif(good.substr(0, n));
  std::string corrupt = good;
  corrupt[20] = '\x7F';  // IFD0 offset far past the end.
  ParseJpegExif(corrupt);
  test::TempDir dir;
  EXPECT_FALSE(
      ReadExifFocalLengthPx(dir.File("none.jpg"), 640, 480).has_value());
}

TEST(Exif, SharedPhotos) {
  const std::string path = "../shared/data/kermit_clutter/images/kermit000.jpg";
  if (!std::ifstream(path)) GTEST_SKIP() << path << " not present";
  const cv::Mat image = cv::imread(path);
  const std::optional<double> f =
      ReadExifFocalLengthPx(path, image.cols, image.rows);
  if (f) {
    EXPECT_GT(*f, 0.3 * image.cols);
    EXPECT_LT(*f, 5.0 * image.cols);
  }
}

}  // namespace
}  // namespace scm
