#include "detector/frame_source.h"

#include <cctype>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>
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
              std::string description, bool live)
      : capture_(std::move(capture)),
        description_(std::move(description)),
        live_(live) {
    if (!live_) {
      const double n = capture_->get(cv::CAP_PROP_FRAME_COUNT);
      if (n > 0 && n < 1e9) expected_frames_ = static_cast<int64_t>(n);
    }
  }

  bool Next(Frame* frame) override {
    if (ended_) return false;
    cv::Mat image;
    bool ok = false;
    // A live camera may drop a frame; a file that fails to decode is over.
    const int attempts = live_ ? kCameraRetries : 1;
    for (int a = 0; a < attempts && !ok; ++a) {
      if (a > 0) std::this_thread::sleep_for(std::chrono::milliseconds(20));
      try {
        ok = capture_->read(image) && !image.empty();
      } catch (const cv::Exception&) {
        ok = false;
      }
    }
    if (!ok) {
      ended_ = true;
      if (live_) {
        end_note_ = description_ + ": no frame for about a second after " +
                    std::to_string(index_) + " frames; stream closed";
      } else if (expected_frames_ > 0 && index_ < expected_frames_ - 1) {
        end_note_ = description_ + ": ended after " + std::to_string(index_) +
                    " of the " + std::to_string(expected_frames_) +
                    " frames its header announces (file cut or corrupt)";
      }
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
  std::string EndNote() const override { return end_note_; }
  bool IsLive() const override { return live_; }
  double FramesPerSecond() const override {
    const double fps = capture_->get(cv::CAP_PROP_FPS);
    return std::isfinite(fps) && fps > 0 && fps < 1000 ? fps : 0;
  }

 private:
  static constexpr int kCameraRetries = 50;
  std::unique_ptr<cv::VideoCapture> capture_;
  std::string description_;
  bool live_ = false;
  int64_t expected_frames_ = 0;
  int index_ = 0;
  bool ended_ = false;
  std::string end_note_;
};

// A source read on a reader thread (the only user of the source) into a
// queue: up to `depth` frames ahead, the reader waiting while they wait
// for the caller (ReadAhead); or, latest_only, as fast as the source
// delivers, a newer frame replacing one the caller has not taken, which is
// counted in the next frame's `skipped` (LatestOnly).
class ReaderThreadSource : public FrameSource {
 public:
  ReaderThreadSource(std::unique_ptr<FrameSource> source, int depth,
                     bool latest_only)
      : source_(std::move(source)),
        depth_(static_cast<size_t>(depth)),
        latest_only_(latest_only),
        description_(source_->Describe()),
        live_(latest_only || source_->IsLive()),
        reader_([this] { Read(); }) {}

  ~ReaderThreadSource() override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    changed_.notify_all();
    reader_.join();  // After the frame the source is delivering.
  }

  bool Next(Frame* frame) override {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [this] { return !ready_.empty() || ended_; });
    if (ready_.empty()) return false;
    *frame = std::move(ready_.front());
    ready_.pop_front();
    if (latest_only_) {
      frame->skipped = dropped_;
      dropped_ = 0;
    }
    changed_.notify_all();
    return true;
  }

  std::string Describe() const override { return description_; }
  std::string EndNote() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    return ended_ ? end_note_ : std::string();
  }
  bool IsLive() const override { return live_; }

 private:
  void Read() {
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        changed_.wait(lock, [this] {
          return stop_ || latest_only_ || ready_.size() < depth_;
        });
        if (stop_) break;
      }
      Frame frame;
      bool more = false;
      try {
        more = source_->Next(&frame);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(mutex_);
        end_note_ = description_ + ": " + e.what();
      }
      std::lock_guard<std::mutex> lock(mutex_);
      if (!more) break;
      if (latest_only_ && !ready_.empty()) {
        ++dropped_;  // Replaced before the caller took it.
        ready_.clear();
      }
      ready_.push_back(std::move(frame));
      changed_.notify_all();
    }
    std::lock_guard<std::mutex> lock(mutex_);
    if (end_note_.empty()) end_note_ = source_->EndNote();
    ended_ = true;
    changed_.notify_all();
  }

  std::unique_ptr<FrameSource> source_;
  const size_t depth_;
  const bool latest_only_;
  const std::string description_;
  const bool live_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Frame> ready_;
  int dropped_ = 0;
  bool stop_ = false, ended_ = false;
  std::string end_note_;
  std::thread reader_;  // Last: started once the rest is constructed.
};

class AtFrameRateSource : public FrameSource {
 public:
  AtFrameRateSource(std::unique_ptr<FrameSource> source, double fps)
      : source_(std::move(source)), period_s_(1.0 / fps) {}

  bool Next(Frame* frame) override {
    const auto now = std::chrono::steady_clock::now();
    if (!start_) start_ = now;
    const auto due =
        *start_ +
        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
            std::chrono::duration<double>(period_s_ * count_));
    if (due > now) std::this_thread::sleep_until(due);
    ++count_;
    return source_->Next(frame);
  }
  std::string Describe() const override {
    char rate[32];
    std::snprintf(rate, sizeof(rate), "%.4g", 1.0 / period_s_);
    return source_->Describe() + " at " + rate + " frames/s (as live)";
  }
  std::string EndNote() const override { return source_->EndNote(); }
  bool IsLive() const override { return true; }
  double FramesPerSecond() const override { return 1.0 / period_s_; }

 private:
  std::unique_ptr<FrameSource> source_;
  const double period_s_;
  std::optional<std::chrono::steady_clock::time_point> start_;
  int64_t count_ = 0;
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
    return std::make_unique<VideoSource>(std::move(capture), "video " + input,
                                         /*live=*/false);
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
    return std::make_unique<VideoSource>(std::move(capture), "camera " + input,
                                         /*live=*/true);
  }
  throw std::runtime_error(input + ": no such file or folder");
}

std::unique_ptr<FrameSource> ReadAhead(std::unique_ptr<FrameSource> source,
                                       int depth) {
  if (!source) throw std::invalid_argument("ReadAhead: no source");
  if (depth < 1) throw std::invalid_argument("ReadAhead: depth must be >= 1");
  return std::make_unique<ReaderThreadSource>(std::move(source), depth,
                                              /*latest_only=*/false);
}

std::unique_ptr<FrameSource> LatestOnly(std::unique_ptr<FrameSource> source) {
  if (!source) throw std::invalid_argument("LatestOnly: no source");
  return std::make_unique<ReaderThreadSource>(std::move(source), 1,
                                              /*latest_only=*/true);
}

namespace {

// Two sources read in step, each pair one side-by-side frame (SideBySide).
class SideBySideSource : public FrameSource {
 public:
  SideBySideSource(std::unique_ptr<FrameSource> left,
                   std::unique_ptr<FrameSource> right)
      : left_(std::move(left)), right_(std::move(right)) {}

  bool Next(Frame* frame) override {
    Frame right;
    if (!left_->Next(frame)) return false;
    if (!right_->Next(&right)) {
      ended_ = true;
      return false;
    }
    if (!frame->error.empty() || frame->image.empty()) return true;
    if (!right.error.empty() || right.image.empty()) {
      frame->image.release();
      frame->error = "right frame " + right.name + ": " +
                     (right.error.empty() ? "empty" : right.error);
      return true;
    }
    if (right.image.size() != frame->image.size() ||
        right.image.type() != frame->image.type()) {
      frame->error = "right frame " + right.name + " is " +
                     std::to_string(right.image.cols) + "x" +
                     std::to_string(right.image.rows) + ", the left one " +
                     std::to_string(frame->image.cols) + "x" +
                     std::to_string(frame->image.rows) +
                     " (a stereo pair's frames must have one size)";
      frame->image.release();
      return true;
    }
    cv::Mat both;
    cv::hconcat(frame->image, right.image, both);
    frame->image = both;
    frame->skipped += right.skipped;
    return true;
  }

  std::string Describe() const override {
    return left_->Describe() + " with right frames from " + right_->Describe();
  }
  std::string EndNote() const override {
    if (ended_)
      return "the right frames (" + right_->Describe() +
             ") ended before the left ones";
    const std::string l = left_->EndNote(), r = right_->EndNote();
    return l.empty() ? r : (r.empty() ? l : l + "; " + r);
  }
  bool IsLive() const override { return left_->IsLive() || right_->IsLive(); }
  double FramesPerSecond() const override { return left_->FramesPerSecond(); }

 private:
  std::unique_ptr<FrameSource> left_, right_;
  bool ended_ = false;
};

}  // namespace

std::unique_ptr<FrameSource> SideBySide(std::unique_ptr<FrameSource> left,
                                        std::unique_ptr<FrameSource> right) {
  if (!left || !right) throw std::invalid_argument("SideBySide: no source");
  return std::make_unique<SideBySideSource>(std::move(left), std::move(right));
}

std::unique_ptr<FrameSource> AtFrameRate(std::unique_ptr<FrameSource> source,
                                         double fps) {
  if (!source) throw std::invalid_argument("AtFrameRate: no source");
  if (!std::isfinite(fps) || fps <= 0)
    throw std::invalid_argument("AtFrameRate: the rate must be positive");
  return std::make_unique<AtFrameRateSource>(std::move(source), fps);
}

}  // namespace scm
