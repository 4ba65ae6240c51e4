#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace scm {

// The largest image the project decodes (width x height). Larger files are
// refused with a message before decoding: PNG and JPEG from their headers,
// other formats through OpenCV's decoder limit (OPENCV_IO_MAX_IMAGE_PIXELS,
// which a user may set lower). docs/RELIABILITY.md lists every limit.
inline constexpr int64_t kMaxImagePixels = 120'000'000;

// Sets OpenCV's decoder limit (the environment variable
// OPENCV_IO_MAX_IMAGE_PIXELS, which OpenCV reads once, at its first decode)
// to kMaxImagePixels, unless the environment already sets it. A program
// calls it at its start, before any image is read: the project's tools do
// (common/cli.h's RunTool), the library never changes the environment
// itself. Without it, formats other than PNG and JPEG are bounded by
// OpenCV's own default (2^30 pixels).
void SetDecoderPixelLimit();

// True when the file name has an image extension OpenCV reads (png, jpg,
// jpeg, tif, tiff, bmp, pgm, ppm, pnm, webp, exr; case-insensitive).
bool HasImageExtension(const std::string& path);

// The image files directly inside a folder (by extension, see
// HasImageExtension), sorted by name, as full paths. Other regular files are
// appended to *skipped (when given); sub-folders are ignored. Throws
// std::runtime_error naming the folder when it does not exist or cannot be
// read.
std::vector<std::string> ListImageFiles(const std::string& folder,
                                        std::vector<std::string>* skipped);

// Converts any OpenCV image (8- or 16-bit or float; 1, 3 or 4 channels) to
// 8-bit. 16-bit values are scaled by 1/257 and floats in [0, 1] by 255; an
// alpha channel is dropped. Throws std::invalid_argument for an empty image
// or an unsupported layout.
cv::Mat To8Bit(const cv::Mat& image);

// To8Bit followed by conversion to one gray channel.
cv::Mat ToGray8(const cv::Mat& image);

// To8Bit followed by conversion to three BGR channels.
cv::Mat ToBgr8(const cv::Mat& image);

// Loads an image file as 8-bit gray (ReadImageGray) or 8-bit BGR
// (ReadImageColor), accepting 8/16-bit, gray/colour/alpha files. Throws
// std::runtime_error naming the file when it is missing, empty or cannot be
// decoded.
cv::Mat ReadImageGray(const std::string& path);
cv::Mat ReadImageColor(const std::string& path);

// A depth frame as a depth camera writes it: a 16-bit single-channel image
// (PNG), value x depth_scale = millimetres (BOP's depth_scale convention),
// 0 = no measurement. Returns CV_32F millimetres, 0 where there is none.
// Throws std::runtime_error naming the file when it cannot be read or is not
// 16-bit single-channel, and std::invalid_argument for depth_scale <= 0.
cv::Mat ReadDepthFrame(const std::string& path, double depth_scale);

// The depth a depth frame (ReadDepthFrame's CV_32F millimetres, 0 = none)
// measures at pixel (x, y): the median of the valid values of its 3x3
// neighbourhood, so one hole or an edge pixel does not decide; 0 when fewer
// than 5 are valid or the pixel is outside the frame (or not finite).
double DepthAtPixel(const cv::Mat& depth_mm, double x, double y);

}  // namespace scm
