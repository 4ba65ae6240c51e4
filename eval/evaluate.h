#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

#include "common/detection_record.h"
#include "common/rigid3.h"
#include "eval/calibration.h"

namespace scm {

// Ground truth of one test frame.
struct FrameTruth {
  std::string file;
  bool object_present = true;
  Rigid3d cam_from_object;
  double requested_occlusion = 0;
  double occluded_fraction = 0;
  // Pinhole intrinsics of the frame (pixels; fx = 0: unknown), for the 2D
  // projection error.
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

// One detection of a frame's JSON line (common/detection_record.h).
using ReportedDetection = DetectionRecord;

// What the detector reported for a frame: its best detection (none:
// absent) and all of them.
struct FrameResult {
  std::string frame;
  std::optional<Rigid3d> cam_from_object;   // Model units and frame.
  std::map<std::string, double> timing_ms;  // The line's timing_ms.
  int num_features = -1;  // The frame's features (-1: not recorded).
  std::vector<ReportedDetection> detections;  // Every one, as listed.
  // The best detection's confidence (-1: none) and figures.
  double confidence = -1;
  std::vector<double> confidence_features;
};

// Reads a synthetic scene.json's per-image truth (and, for training sets,
// the poses used for alignment). Throws std::runtime_error naming the file.
std::vector<FrameTruth> ReadSceneTruth(const std::string& path);

// Reads a dataset's cams.txt (../shared/data/README.md) as truth: every
// image shows the object, whose frame is the dataset's world frame.
std::vector<FrameTruth> ReadCamsTxtTruth(const std::string& path);

// Either of the above, by content: a file whose first non-space character
// is '{' is a scene.json, anything else a cams.txt. `units`, when given,
// receives the truth's units per centimetre (10 for millimetres, 0.01 for
// metres, 0 when unknown).
std::vector<FrameTruth> ReadTruth(const std::string& path,
                                  double* units_per_cm = nullptr);

// Reads scm-detect's JSON Lines: each frame's detections and the
// highest-scoring one. Throws std::runtime_error naming the file and line.
std::vector<FrameResult> ReadDetections(const std::string& path);
// One line's frame result (ParseJsonLine's record, the best detection
// picked).
FrameResult FrameResultOf(const FrameRecord& record);

// Names detection lines after truth frames, for inputs whose frames are
// numbered (a video: "0", "1", ...) while the truth names files: the k-th
// line gets names[k]. Throws std::runtime_error naming `source` when the
// counts differ.
void RenameFrames(const std::vector<std::string>& names,
                  const std::string& source, std::vector<FrameResult>* results);

// Reads a list of frame names, one per line (blank lines skipped). Throws
// std::runtime_error naming the file.
std::vector<std::string> ReadFrameNames(const std::string& path);

// Throws std::runtime_error, naming both files, an example of each side's
// names and the options that map them, when no detection line is named like
// a truth frame: scoring would give an all-zero table.
void RequireMatchingFrames(const std::vector<FrameResult>& results,
                           const std::vector<std::string>& truth_names,
                           const std::string& detections_path,
                           const std::string& truth_path);

struct Alignment {
  Sim3d gt_from_model;
  double rms_residual = 0;  // Of the camera centres, ground-truth units.
  int num_cameras = 0;
};

// Similarity from the model frame to the ground-truth frame through the
// model's training cameras and their ground-truth poses (matched by name).
// With rigid, no scale is fitted: the model's units are taken as the
// truth's (a metric model's own scale error then shows in the errors).
Alignment AlignModelToTruth(
    const std::vector<std::pair<std::string, Rigid3d>>& model_cameras,
    const std::vector<FrameTruth>& training_truth, bool rigid = false);

struct EvaluationOptions {
  double max_rotation_deg = 5;          // A detection is correct within
  double max_translation_ratio = 0.05;  // these (translation / distance).
  // The object's centre in the truth frame: the "distance" of the ratio is
  // the camera's distance to it. Without it, to the truth frame's origin
  // (the object's centre in synthetic scenes).
  std::optional<Eigen::Vector3d> object_centre;
  // The object's points in the truth frame (e.g. the model's, aligned), for
  // ADD and ADD-S (Hinterstoisser et al., ACCV 2012): a detection passes
  // when the mean point distance is below add_fraction of the diameter.
  // Empty: not computed. At most max_add_points are used (evenly chosen).
  std::vector<Eigen::Vector3d> object_points;
  double add_fraction = 0.1;
  // The 2D projection metric (Brachmann et al., CVPR 2016): a detection
  // passes when the mean pixel distance between the points projected with
  // the estimated and the true pose is below this. Needs the frame's
  // intrinsics and object_points.
  double max_projection_px = 5;
  int max_add_points = 500;
  // Truth units per centimetre (10 for millimetres), for the n cm / n
  // degree metrics; 0 when the units are unknown (not computed).
  double units_per_cm = 0;
  // The model's training views as unit directions from the object's centre
  // to each training camera (truth frame), for each frame's angle to the
  // nearest of them; empty: not computed.
  std::vector<Eigen::Vector3d> training_view_directions;
};

struct BinStats {
  int frames = 0;
  int detected = 0;
  int correct = 0;
  int add_pass = 0, add_s_pass = 0;       // When object_points are given.
  int cm_deg_pass[3] = {0, 0, 0};         // 1cm1deg, 3cm3deg, 5cm5deg.
  int proj_pass = 0;                      // 2D projection below the limit.
  std::vector<double> rotation_deg;       // Of correct detections.
  std::vector<double> translation_ratio;  // Of correct detections.
};

// One test frame's outcome.
struct FrameEvaluation {
  std::string file;
  bool object_present = true;
  double requested_occlusion = 0;
  double occluded_fraction = 0;
  bool detected = false;
  bool correct = false;
  // When detected: errors after alignment (NaN otherwise).
  double rotation_deg = 0;
  double translation = 0;        // Ground-truth units.
  double translation_ratio = 0;  // Of the ground-truth camera distance.
  // Its parts along the viewing direction and across it (PoseError).
  double translation_along = 0, translation_lateral = 0;
  double distance = 0;        // Ground-truth camera-object distance.
  double add = 0, add_s = 0;  // Truth units; NaN when not computed.
  double projection_px = 0;   // Mean 2D projection error; NaN when not
                              // computed.
  // The true viewing direction: the camera centre seen from the object's
  // centre, as elevation above the object's x-y plane and azimuth from its
  // x axis, degrees.
  double view_elevation_deg = 0, view_azimuth_deg = 0;
  // The angle between that direction and the nearest training view's
  // (EvaluationOptions::training_view_directions), degrees; NaN when not
  // computed.
  double nearest_training_view_deg = 0;
  int num_features = -1;   // The frame's, from its detection line.
  double confidence = -1;  // The best detection's; -1 when none.
  std::vector<double> confidence_features;
};

struct Evaluation {
  std::vector<FrameEvaluation> frames;  // In truth order.
  double diameter = 0;  // Of the ADD points (0 when none were given).
  bool has_add = false, has_cm_deg = false;
  bool has_projection = false;  // Some frame had intrinsics and points.
  std::map<double, BinStats> by_occlusion;  // Requested occlusion level.
  BinStats all;
  int negatives = 0;
  int false_positives = 0;
  int missing_frames = 0;  // Truth frames absent from the detections.
  // Per stage ("features", "match", ..., "total"), every frame's time, ms.
  std::map<std::string, std::vector<double>> timing_ms;
};

Evaluation Evaluate(const std::vector<FrameTruth>& truth,
                    const std::vector<FrameResult>& results,
                    const Alignment& alignment,
                    const EvaluationOptions& options);

// The unit directions from `object_centre` (truth frame) to the cameras of
// the training truth frames named in `names` (others are skipped).
std::vector<Eigen::Vector3d> TrainingViewDirections(
    const std::vector<FrameTruth>& training_truth,
    const std::vector<std::string>& names,
    const Eigen::Vector3d& object_centre);

// One CSV row per frame (header first).
std::string PerFrameCsv(const Evaluation& e);

// The confidence of the best detection of every frame with the object
// against whether its pose was right (calibration.h).
CalibrationReport CalibrationOf(const Evaluation& e);

// A markdown report of the evaluation.
std::string EvaluationMarkdown(const Evaluation& e, const Alignment& alignment,
                               const EvaluationOptions& options);

// Latency per stage (p50, p95, mean) and the throughput from the mean
// total, as markdown; empty when no frame recorded timings.
std::string TimingMarkdown(
    const std::map<std::string, std::vector<double>>& timing_ms);

// Rotation (geodesic degrees) and translation errors of an estimated pose
// in model units and frame against the truth, through the alignment.
struct PoseError {
  double rotation_deg = 0;
  double translation = 0;  // Ground-truth units.
  // The translation error split along the true viewing direction (the
  // camera's ray through the object's centre) and across it.
  double translation_along = 0, translation_lateral = 0;
  double translation_ratio = 0;  // Of the distance.
  double distance = 0;           // Truth camera to the object's centre.
};
PoseError ComparePose(const Rigid3d& estimated_cam_from_model,
                      const Rigid3d& truth_cam_from_object,
                      const Alignment& alignment,
                      const Eigen::Vector3d& object_centre);

// The middle element (0 for none).
double Median(std::vector<double> v);

}  // namespace scm
