#pragma once

#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "common/camera.h"
#include "common/model.h"
#include "detector/detector.h"

namespace scm {

// BOP19 results CSV: scene_id,im_id,obj_id,score,R,t,time with R row-major
// and t space-separated, t in model units (millimetres for metric models),
// time in seconds per image.
class BopCsvSink {
 public:
  // Throws std::runtime_error naming the file when it cannot be created.
  explicit BopCsvSink(const std::string& path);
  // Appends a frame's rows and flushes them; throws std::runtime_error
  // naming the file when the write fails (a full disk).
  void Write(int scene_id, int image_id,
             const std::vector<Detection>& detections, double seconds);

 private:
  std::string path_;
  std::ofstream out_;
};

// Draws detections onto frames: the object's axes, its projected 3D bounding
// box, and a label with inlier count and score. Writes PNGs into a folder,
// or a video when the path ends in .mp4 / .avi.
class OverlaySink {
 public:
  OverlaySink(const std::string& path, const std::vector<ObjectModel>* models);
  void Write(const std::string& frame_name, const cv::Mat& image,
             const CameraIntrinsics& camera,
             const std::vector<Detection>& detections);

 private:
  std::string path_;
  bool video_ = false;
  const std::vector<ObjectModel>* models_;
  cv::VideoWriter writer_;
};

// The overlay drawing itself (also used by tests).
cv::Mat DrawDetections(const cv::Mat& image, const CameraIntrinsics& camera,
                       const std::vector<Detection>& detections,
                       const std::vector<ObjectModel>& models);

}  // namespace scm
