#include "builder/video_frames.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <opencv2/videoio.hpp>

#include "common/file_util.h"
#include "common/image_io.h"
#include "common/strings.h"

namespace scm {
namespace {

double Sharpness(const cv::Mat& gray) {
  cv::Mat lap;
  cv::Laplacian(gray, lap, CV_32F);
  cv::Scalar mean, stddev;
  cv::meanStdDev(lap, mean, stddev);
  return stddev[0] * stddev[0];
}

cv::Mat Small(const cv::Mat& frame, int width) {
  cv::Mat gray = ToGray8(frame), small;
  const double s = static_cast<double>(width) / gray.cols;
  cv::resize(gray, small, cv::Size(width, std::max(1, cvRound(gray.rows * s))),
             0, 0, cv::INTER_AREA);
  return small;
}

// Median displacement (pixels) of corners tracked from `a` to `b` with
// pyramidal Lucas-Kanade: the apparent motion of the scene, which on an
// orbit around an object is not a global translation.
double MedianMotion(const cv::Mat& a, const cv::Mat& b) {
  std::vector<cv::Point2f> corners;
  cv::goodFeaturesToTrack(a, corners, /*maxCorners=*/300, /*qualityLevel=*/0.01,
                          /*minDistance=*/5);
  if (corners.size() < 8) return 0;
  std::vector<cv::Point2f> moved;
  std::vector<uchar> status;
  std::vector<float> error;
  cv::calcOpticalFlowPyrLK(a, b, corners, moved, status, error);
  std::vector<double> d;
  for (size_t i = 0; i < corners.size(); ++i) {
    if (status[i])
      d.push_back(
          std::hypot(moved[i].x - corners[i].x, moved[i].y - corners[i].y));
  }
  if (d.size() < 8) return a.cols;  // Lost track: a large jump.
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2];
}

// Pass 1: sharpness and frame-to-frame motion at low resolution.
struct FrameMeasures {
  std::vector<double> sharpness;   // Per frame, variance of the Laplacian.
  std::vector<double> cumulative;  // Motion since frame 0, image widths.
};

FrameMeasures MeasureFrames(const std::string& video_path,
                            const VideoSamplingOptions& options) {
  cv::VideoCapture capture;
  if (!capture.open(video_path)) {
    throw std::runtime_error(video_path + ": cannot open as a video");
  }
  FrameMeasures m;
  cv::Mat previous;
  double total = 0;
  cv::Mat frame;
  while (capture.read(frame) && !frame.empty()) {
    const cv::Mat small = Small(frame, options.analysis_width);
    if (!previous.empty())
      total += MedianMotion(previous, small) / options.analysis_width;
    previous = small;
    m.sharpness.push_back(Sharpness(small));
    m.cumulative.push_back(total);
  }
  return m;
}

// A frame is blurred when sharper frames surround it: below
// min_sharpness_ratio of the median over the 31 frames centred on it.
std::vector<bool> MarkBlurred(const std::vector<double>& sharpness,
                              const VideoSamplingOptions& options) {
  const int n = static_cast<int>(sharpness.size());
  std::vector<bool> blurred(n, false);
  for (int i = 0; i < n; ++i) {
    std::vector<double> local;
    for (int j = std::max(0, i - 15); j <= std::min(n - 1, i + 15); ++j)
      local.push_back(sharpness[j]);
    std::nth_element(local.begin(), local.begin() + local.size() / 2,
                     local.end());
    blurred[i] =
        sharpness[i] < options.min_sharpness_ratio * local[local.size() / 2];
  }
  return blurred;
}

// Greedy: from the last kept frame, the sharpest unblurred frame whose
// motion lies in [min, max]; if every frame there is blurred, the
// sharpest of them. Starts at the first unblurred frame.
std::vector<int> SelectFrames(const FrameMeasures& m,
                              const std::vector<bool>& blurred,
                              const VideoSamplingOptions& options) {
  const std::vector<double>& sharpness = m.sharpness;
  const std::vector<double>& cumulative = m.cumulative;
  const int n = static_cast<int>(sharpness.size());
  std::vector<int> kept;
  int last = 0;
  while (last < n && blurred[last]) ++last;
  if (last == n) last = 0;
  kept.push_back(last);
  while (static_cast<int>(kept.size()) < options.max_frames) {
    int best = -1;
    bool best_blurred = true;
    for (int i = last + 1; i < n; ++i) {
      const double motion = cumulative[i] - cumulative[last];
      if (motion < options.min_motion) continue;
      if (motion > options.max_motion && best >= 0) break;
      const bool better =
          best < 0 || (best_blurred && !blurred[i]) ||
          (best_blurred == blurred[i] && sharpness[i] > sharpness[best]);
      if (better) {
        best = i;
        best_blurred = blurred[i];
      }
      if (motion > options.max_motion) break;
    }
    if (best < 0) break;
    kept.push_back(best);
    last = best;
  }
  return kept;
}

// Pass 2: writes the kept frames (ascending indices) at full resolution to
// out_dir; returns their paths.
std::vector<std::string> WriteKeptFrames(const std::string& video_path,
                                         const std::string& out_dir,
                                         const std::vector<int>& kept) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec)
    throw std::runtime_error(out_dir +
                             ": cannot create folder: " + ec.message());
  cv::VideoCapture capture;
  if (!capture.open(video_path))
    throw std::runtime_error(video_path + ": cannot reopen");
  std::vector<std::string> files;
  cv::Mat frame;
  size_t next = 0;
  for (int i = 0; next < kept.size() && capture.read(frame); ++i) {
    if (i != kept[next]) continue;
    const std::string name = Format("frame_%06d.png", i);
    std::vector<uchar> png;
    cv::imencode(".png", ToBgr8(frame), png);
    const std::string path = (fs::path(out_dir) / name).string();
    WriteFileAtomic(path,
                    std::string_view(reinterpret_cast<const char*>(png.data()),
                                     png.size()));
    files.push_back(path);
    ++next;
  }
  return files;
}

}  // namespace

void VideoSamplingOptions::Check() const {
  if (!(min_motion > 0) || !(max_motion > min_motion) || max_motion > 1) {
    throw std::invalid_argument(
        "video sampling: need 0 < min_motion < max_motion <= 1");
  }
  if (!(min_sharpness_ratio >= 0 && min_sharpness_ratio < 1)) {
    throw std::invalid_argument(
        "video sampling: min_sharpness_ratio must be in [0, 1)");
  }
  if (max_frames < 2 || analysis_width < 32) {
    throw std::invalid_argument(
        "video sampling: max_frames >= 2, analysis_width >= 32");
  }
}

VideoSamplingReport SampleVideoFrames(const std::string& video_path,
                                      const std::string& out_dir,
                                      const VideoSamplingOptions& options) {
  options.Check();
  if (!FileExists(video_path))
    throw std::runtime_error(video_path + ": video file not found");
  const FrameMeasures measures = MeasureFrames(video_path, options);
  VideoSamplingReport report;
  report.num_frames_read = static_cast<int>(measures.sharpness.size());
  if (report.num_frames_read < 2) {
    throw std::runtime_error(video_path + ": fewer than two decodable frames");
  }
  const std::vector<bool> blurred = MarkBlurred(measures.sharpness, options);
  report.num_blurred =
      static_cast<int>(std::count(blurred.begin(), blurred.end(), true));
  report.kept_indices = SelectFrames(measures, blurred, options);
  report.files = WriteKeptFrames(video_path, out_dir, report.kept_indices);
  if (report.files.size() != report.kept_indices.size()) {
    throw std::runtime_error(video_path +
                             ": the video ended early on the second read");
  }
  return report;
}

}  // namespace scm
