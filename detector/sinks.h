#pragma once

#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "common/camera.h"
#include "common/model.h"
#include "detector/detector.h"

namespace scm {

// How a model appears in BOP19 results: its object id and the millimetres in
// one of its units (BOP's t is in millimetres).
struct BopObject {
  int obj_id = 0;
  double mm_per_unit = 1;
};

// BOP's conventions, resolved from what the user has (docs: README).
// The image id from a frame's name: the last run of digits in its stem
// ("000039.jpg" -> 39, "frame_0039.png" -> 39, a video's "39" -> 39); none
// when the name has no digits.
std::optional<int> BopImageId(const std::string& frame_name);
// The scene id from the input: a folder (or an image in one) named by a
// number, or the parent of such a folder's rgb/gray folder (BOP's layout
// test/000048/rgb/000039.png -> 48); none otherwise.
std::optional<int> BopSceneId(const std::string& input);
// Millimetres per model unit: "mm" 1, "cm" 10, "m" 1000; none for a model
// without metric units ("unknown").
std::optional<double> MillimetresPerUnit(const std::string& units);
// The BOP object of each model: obj_id from `obj_ids` ("NAME=ID", naming the
// model by its name or file stem), else the last number in the model's name
// ("obj_000005" -> 5); millimetres from the model's units, else
// `mm_per_unit` when given (> 0). Throws std::invalid_argument naming the
// model and what to give when either is missing or an id is used twice.
std::vector<BopObject> ResolveBopObjects(
    const std::vector<ObjectModel>& models,
    const std::vector<std::string>& model_paths,
    const std::vector<std::string>& obj_ids, double mm_per_unit);

// BOP19 results CSV (the BOP toolkit's format): a header, then one row per
// estimate "scene_id,im_id,obj_id,score,R,t,time", R row-major and t in
// millimetres, each space-separated, time the seconds spent on the image;
// score is the detection's calibrated confidence.
class BopCsvSink {
 public:
  // Throws std::runtime_error naming the file when it cannot be created.
  BopCsvSink(const std::string& path, std::vector<BopObject> objects);
  // Appends a frame's rows and flushes them; throws std::runtime_error
  // naming the file when the write fails (a full disk).
  void Write(int scene_id, int image_id,
             const std::vector<Detection>& detections, double seconds);

 private:
  std::string path_;
  std::vector<BopObject> objects_;
  std::ofstream out_;
};

// Draws detections onto frames: the inliers, the object's axes, the box of
// its points' robust extent, and a label (model, inliers, confidence,
// tracked or flow) kept inside the image on a dark backing; a frame without
// a detection is marked "not found". Writes PNGs into a folder, or a video
// when the path ends in .mp4 / .avi; any other extension is refused
// (std::invalid_argument) rather than taken as a folder name.
class OverlaySink {
 public:
  OverlaySink(const std::string& path, const std::vector<ObjectModel>* models);
  void Write(const std::string& frame_name, const cv::Mat& image,
             const CameraIntrinsics& camera,
             const std::vector<Detection>& detections);

 private:
  std::string path_;
  bool video_ = false, avi_ = false;
  const std::vector<ObjectModel>* models_;
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> extents_;
  cv::VideoWriter writer_;
};

// The box of a model's points without their outliers: per axis, from the
// `fraction` quantile to the 1 - `fraction` one (the stored bounding box
// for models of fewer than 20 points).
std::pair<Eigen::Vector3d, Eigen::Vector3d> RobustExtent(
    const ObjectModel& model, double fraction = 0.02);

// The overlay drawing itself (also used by tests); `extents` per model
// (RobustExtent), computed from `models` when not given.
cv::Mat DrawDetections(const cv::Mat& image, const CameraIntrinsics& camera,
                       const std::vector<Detection>& detections,
                       const std::vector<ObjectModel>& models);
cv::Mat DrawDetections(
    const cv::Mat& image, const CameraIntrinsics& camera,
    const std::vector<Detection>& detections,
    const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& extents);

}  // namespace scm
