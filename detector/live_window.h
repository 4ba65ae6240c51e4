#pragma once

// scm-detect --show: a window (OpenCV highgui) with each frame's overlay
// (DrawDetections), the frame's name, the detector's time and the rate at
// which frames are shown, and the state (found, not found, paused).
// Keys: q or Esc quits; space pauses and resumes; n (or the right arrow)
// steps one frame while paused; s saves the frame shown, overlay included,
// as <save_dir>/<frame name>_shown.png.

#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "common/camera.h"
#include "common/model.h"
#include "detector/detector.h"

namespace scm {

class LiveWindow {
 public:
  // wait_ms: how long each frame stays at least (0: as fast as frames
  // come). Throws std::runtime_error when no window can be opened (no
  // display), saying so.
  LiveWindow(const std::vector<ObjectModel>* models, int wait_ms,
             std::string save_dir = ".");
  ~LiveWindow();
  LiveWindow(const LiveWindow&) = delete;
  LiveWindow& operator=(const LiveWindow&) = delete;

  // Shows a frame and handles the keys pressed meanwhile (waiting while
  // paused); false once the user asked to quit. `detector_ms`: the
  // detector's time on it.
  bool Show(const std::string& frame_name, const cv::Mat& image,
            const CameraIntrinsics& camera,
            const std::vector<Detection>& detections, double detector_ms);

  // The files saved by the s key.
  const std::vector<std::string>& saved() const { return saved_; }

 private:
  // Acts on a key; false for quit.
  bool OnKey(int key, const std::string& frame_name, const cv::Mat& shown);
  cv::Mat Compose(const std::string& frame_name, const cv::Mat& image,
                  const CameraIntrinsics& camera,
                  const std::vector<Detection>& detections,
                  double detector_ms) const;

  const std::vector<ObjectModel>* models_;
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> extents_;
  int wait_ms_ = 0;
  std::string save_dir_;
  bool paused_ = false, step_ = false;
  std::optional<std::chrono::steady_clock::time_point> last_shown_;
  double shown_fps_ = 0;  // Smoothed rate of frames shown.
  std::vector<std::string> saved_;
};

}  // namespace scm
