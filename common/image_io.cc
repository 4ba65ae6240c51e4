#include "common/image_io.h"

#include <sys/stat.h>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace scm {
namespace {

std::string LowerExtension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash))
    return "";
  std::string ext = path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext;
}

uint32_t BigEndian(const unsigned char* p, int bytes) {
  uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  return v;
}

// The pixel size from a PNG or JPEG header, without decoding; false for
// other formats or a header that cannot be read (the decoder then judges).
bool PeekImageSize(const std::string& path, int64_t* width, int64_t* height) {
  std::ifstream in(path, std::ios::binary);
  unsigned char head[24];
  if (!in.read(reinterpret_cast<char*>(head), 24)) return false;
  static const unsigned char kPng[8] = {0x89, 'P',  'N',  'G',
                                        '\r', '\n', 0x1a, '\n'};
  if (std::memcmp(head, kPng, 8) == 0 &&
      std::memcmp(head + 12, "IHDR", 4) == 0) {
    *width = BigEndian(head + 16, 4);
    *height = BigEndian(head + 20, 4);
    return true;
  }
  if (head[0] != 0xFF || head[1] != 0xD8) return false;
  // JPEG: walk the marker segments to the first start-of-frame.
  in.seekg(2);
  for (int segments = 0; segments < 1000; ++segments) {
    unsigned char m[4];
    if (!in.read(reinterpret_cast<char*>(m), 4) || m[0] != 0xFF) return false;
    const int marker = m[1];
    const uint32_t length = BigEndian(m + 2, 2);
    if (length < 2) return false;
    const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 &&
                     marker != 0xC8 && marker != 0xCC;
    if (sof) {
      unsigned char f[5];
      if (!in.read(reinterpret_cast<char*>(f), 5)) return false;
      *height = BigEndian(f + 1, 2);
      *width = BigEndian(f + 3, 2);
      return true;
    }
    if (marker == 0xDA) return false;  // Scan data before any frame header.
    in.seekg(length - 2, std::ios::cur);
  }
  return false;
}

cv::Mat ReadAnyDepth(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) {
    throw std::runtime_error(path + ": image file not found");
  }
  if (!S_ISREG(st.st_mode)) {
    throw std::runtime_error(path + ": not a regular file");
  }
  if (st.st_size == 0) {
    throw std::runtime_error(path + ": image file is empty");
  }
  int64_t width = 0, height = 0;
  if (PeekImageSize(path, &width, &height) &&
      (width * height > kMaxImagePixels || width == 0 || height == 0)) {
    throw std::runtime_error(
        path + ": " + std::to_string(width) + "x" + std::to_string(height) +
        " pixels " +
        (width * height > 0 ? "exceed the limit of " +
                                  std::to_string(kMaxImagePixels / 1000000) +
                                  " megapixels per image"
                            : "is not a valid image size"));
  }
  cv::Mat image;
  try {
    image = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path + ": cannot decode image: " + e.msg);
  }
  if (image.empty()) {
    throw std::runtime_error(
        path +
        ": cannot decode image (corrupt, truncated, unsupported format, or "
        "more than " +
        std::to_string(kMaxImagePixels / 1000000) + " megapixels)");
  }
  try {
    return To8Bit(image);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
}

}  // namespace

void SetDecoderPixelLimit() {
  setenv("OPENCV_IO_MAX_IMAGE_PIXELS", std::to_string(kMaxImagePixels).c_str(),
         /*overwrite=*/0);
}

bool HasImageExtension(const std::string& path) {
  static const char* kExtensions[] = {"png",  "jpg",  "jpeg", "tif",
                                      "tiff", "bmp",  "pgm",  "ppm",
                                      "pnm",  "webp", "exr"};
  const std::string ext = LowerExtension(path);
  for (const char* e : kExtensions) {
    if (ext == e) return true;
  }
  return false;
}

std::vector<std::string> ListImageFiles(const std::string& folder,
                                        std::vector<std::string>* skipped) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) {
    throw std::runtime_error(folder + ": not a folder (or does not exist)");
  }
  std::vector<std::string> images, others;
  fs::directory_iterator it(folder, ec);
  if (ec)
    throw std::runtime_error(folder + ": cannot list folder: " + ec.message());
  for (const fs::directory_entry& entry : it) {
    if (!entry.is_regular_file(ec)) continue;
    const std::string path = entry.path().string();
    (HasImageExtension(path) ? images : others).push_back(path);
  }
  std::sort(images.begin(), images.end());
  std::sort(others.begin(), others.end());
  if (skipped) skipped->insert(skipped->end(), others.begin(), others.end());
  return images;
}

cv::Mat To8Bit(const cv::Mat& image) {
  if (image.empty()) throw std::invalid_argument("image is empty");
  const int channels = image.channels();
  if (channels != 1 && channels != 3 && channels != 4) {
    throw std::invalid_argument("image has " + std::to_string(channels) +
                                " channels; expected 1, 3 or 4");
  }
  cv::Mat out;
  switch (image.depth()) {
    case CV_8U:
      out = image;
      break;
    case CV_8S:
      image.convertTo(out, CV_8U, 1.0, 128.0);
      break;
    case CV_16U:
      image.convertTo(out, CV_8U, 1.0 / 257.0);
      break;
    case CV_16S:
      image.convertTo(out, CV_8U, 1.0 / 257.0, 128.0);
      break;
    case CV_32F:
    case CV_64F:
      image.convertTo(out, CV_8U, 255.0);
      break;
    default:
      throw std::invalid_argument("image has an unsupported pixel depth");
  }
  if (channels == 4) {
    cv::cvtColor(out, out, cv::COLOR_BGRA2BGR);
  }
  return out;
}

cv::Mat ToGray8(const cv::Mat& image) {
  cv::Mat out = To8Bit(image);
  if (out.channels() == 3) cv::cvtColor(out, out, cv::COLOR_BGR2GRAY);
  return out;
}

cv::Mat ToBgr8(const cv::Mat& image) {
  cv::Mat out = To8Bit(image);
  if (out.channels() == 1) cv::cvtColor(out, out, cv::COLOR_GRAY2BGR);
  return out;
}

cv::Mat ReadImageGray(const std::string& path) {
  return ToGray8(ReadAnyDepth(path));
}

cv::Mat ReadImageColor(const std::string& path) {
  return ToBgr8(ReadAnyDepth(path));
}

cv::Mat ReadDepthFrame(const std::string& path, double depth_scale) {
  if (!(depth_scale > 0) || !std::isfinite(depth_scale))
    throw std::invalid_argument("depth scale must be positive");
  const cv::Mat raw = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (raw.empty())
    throw std::runtime_error(path + ": cannot read the depth frame");
  if (raw.type() != CV_16UC1) {
    throw std::runtime_error(
        path + ": a depth frame must be a 16-bit single-channel image (" +
        std::to_string(raw.channels()) + " channels, " +
        std::to_string(8 * static_cast<int>(raw.elemSize1())) + "-bit here)");
  }
  cv::Mat mm;
  raw.convertTo(mm, CV_32F, depth_scale);
  return mm;
}

double DepthAtPixel(const cv::Mat& depth_mm, double px, double py) {
  if (!(px > -2 && py > -2 && px < depth_mm.cols + 1 && py < depth_mm.rows + 1))
    return 0;
  const int x = static_cast<int>(std::lround(px));
  const int y = static_cast<int>(std::lround(py));
  float values[9];
  int n = 0;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const int u = x + dx, v = y + dy;
      if (u < 0 || v < 0 || u >= depth_mm.cols || v >= depth_mm.rows) continue;
      const float d = depth_mm.at<float>(v, u);
      if (d > 0 && std::isfinite(d)) values[n++] = d;
    }
  }
  if (n < 5) return 0;
  std::nth_element(values, values + n / 2, values + n);
  return values[n / 2];
}

}  // namespace scm
