#include "detector/frame_source.h"

#include <cctype>
#include <filesystem>
#include <stdexcept>
#include <vector>

#include <opencv2/videoio.hpp>

#include "common/image_io.h"

namespace scm {
namespace {

class ImageListSource : public FrameSource {
 public:
  ImageListSource(std::vector<std::string> paths, std::string description)
      : paths_(std::move(paths)), description_(std::move(description)) {}

  bool Next(Frame* frame) override {
    if (next_ >= paths_.size()) return false;
    const std::string& path = paths_[next_];
    frame->index = static_cast<int>(next_++);
    frame->name = std::filesystem::path(path).filename().string();
    frame->error.clear();
    try {
      frame->image = ReadImageColor(path);
    } catch (const std::runtime_error& e) {
      frame->image.release();
      frame->error = e.what();
    }
    return true;
  }

  std::string Describe() const override { return description_; }

 private:
  std::vector<std::string> paths_;
  std::string description_;
  size_t next_ = 0;
};

class VideoSource : public FrameSource {
 public:
  VideoSource(std::unique_ptr<cv::VideoCapture> capture,
              std::string description)
      : capture_(std::move(capture)), description_(std::move(description)) {}

  bool Next(Frame* frame) override {
    if (ended_) return false;
    cv::Mat image;
    bool ok = false;
    try {
      ok = capture_->read(image);
    } catch (const cv::Exception&) {
      ok = false;
    }
    if (!ok || image.empty()) {
      ended_ = true;
      return false;
    }
    frame->index = index_++;
    frame->name = std::to_string(frame->index);
    frame->error.clear();
    try {
      frame->image = ToBgr8(image);
    } catch (const std::invalid_argument& e) {
      frame->image.release();
      frame->error = e.what();
    }
    return true;
  }

  std::string Describe() const override { return description_; }

 private:
  std::unique_ptr<cv::VideoCapture> capture_;
  std::string description_;
  int index_ = 0;
  bool ended_ = false;
};

bool IsCameraIndex(const std::string& s) {
  if (s.empty() || s.size() > 4) return false;
  for (char c : s) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

}  // namespace

std::unique_ptr<FrameSource> OpenFrameSource(const std::string& input) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(input, ec)) {
    std::vector<std::string> images = ListImageFiles(input, nullptr);
    if (images.empty()) {
      throw std::runtime_error(input + ": folder holds no image files");
    }
    const std::string description =
        "folder " + input + " (" + std::to_string(images.size()) + " images)";
    return std::make_unique<ImageListSource>(std::move(images), description);
  }
  if (fs::exists(input, ec)) {
    if (HasImageExtension(input)) {
      return std::make_unique<ImageListSource>(std::vector<std::string>{input},
                                               "image " + input);
    }
    auto capture = std::make_unique<cv::VideoCapture>();
    bool opened = false;
    try {
      opened = capture->open(input);
    } catch (const cv::Exception&) {
      opened = false;
    }
    if (!opened) {
      throw std::runtime_error(input +
                               ": neither an image nor a video OpenCV can "
                               "open");
    }
    return std::make_unique<VideoSource>(std::move(capture), "video " + input);
  }
  if (IsCameraIndex(input)) {
    auto capture = std::make_unique<cv::VideoCapture>();
    bool opened = false;
    try {
      opened = capture->open(std::stoi(input));
    } catch (const cv::Exception&) {
      opened = false;
    }
    if (!opened) {
      throw std::runtime_error("camera " + input + ": cannot be opened");
    }
    return std::make_unique<VideoSource>(std::move(capture), "camera " + input);
  }
  throw std::runtime_error(input + ": no such file or folder");
}

}  // namespace scm
