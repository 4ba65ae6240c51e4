#pragma once

// scm-detect's frame loop as a library: each frame of a FrameSource gets its
// camera (a calibration rescaled to the frame's size, or a pinhole), is
// detected (or tracked through the sequence, with optional pose smoothing)
// and goes to the sinks: a JSON Lines line (common/detection_record.h), BOP
// CSV rows and an overlay. A frame that cannot be read or detected is a line
// with an error, and the stream goes on; only a failed write stops it.

#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "common/camera.h"
#include "common/detection_record.h"
#include "detector/depth.h"
#include "detector/detector.h"
#include "detector/flow_tracker.h"
#include "detector/frame_source.h"
#include "detector/live_window.h"
#include "detector/sinks.h"
#include "detector/smoothing.h"
#include "detector/stereo.h"

namespace scm {

// The process's resident memory (VmRSS), in MiB; -1 where /proc is absent.
double ResidentMegabytes();

// How each frame's camera is found.
struct FrameCameraOptions {
  // A calibration (ReadCalibration), applied to each frame by
  // CalibrationForImage: another size is rescaled, another aspect ratio is
  // an error of that frame. None: a pinhole from the numbers below.
  std::optional<CameraIntrinsics> calibration;
  std::string calibration_path;  // Names the calibration in messages.
  double fx = 0;            // Focal length, pixels (without a calibration).
  double fy = 0;            // Pixels; 0: fx.
  double cx = -1, cy = -1;  // Principal point, pixels; < 0: image centre.

  // Throws std::invalid_argument without a calibration and fx > 0.
  void Check() const;
  // The camera of a width x height frame. Throws std::runtime_error for a
  // calibration of another aspect ratio; *note (when given) receives the
  // rescaling warning when the calibration was made at another size.
  CameraIntrinsics ForFrame(int width, int height, std::string* note) const;
};

struct DetectionStreamOptions {
  int every = 1;       // Process every N-th frame of the source (>= 1).
  int max_frames = 0;  // Stop after N processed frames; 0: all.
  // Tracking through the sequence (SequenceTracker) instead of detecting
  // each frame on its own.
  bool track = false;
  FlowTrackingOptions flow;  // With track.
  // With track: exponential SE(3) smoothing of each model's first instance,
  // the weight of each new pose in (0, 1]; 1: none (PoseSmoother).
  double smooth = 1.0;
  bool log_memory = false;  // Add the resident memory (rss_mb) to each line.
  // RGB-D: each frame's registered depth frame is read from this folder
  // (the frame's file name, else its stem with .png), value x depth_scale =
  // millimetres, and each detection is refined and checked with it
  // (depth.h; a pose the sensor sees through is not reported). A frame
  // without its depth frame is an error line.
  std::string depth_dir;
  double depth_scale = 1;
  // Its mm_per_unit is each model's (1 for a model in millimetres) unless
  // depth_mm_per_unit is set.
  DepthOptions depth;
  std::optional<double> depth_mm_per_unit;
  // Depth frames not registered to the colour frames: the colour (left)
  // and depth (right) cameras' calibration; each depth frame is mapped
  // onto the colour frame first (RegisterDepthToColour).
  std::optional<StereoCalibration> depth_rig;
  std::string depth_rig_path;  // Names it in messages.
  // Stereo: the rig (its left camera is the frames'; `camera` should be
  // its left calibration) and each frame's right frame, from right_dir
  // (the frame's file name) or, with side_by_side, the frame's right half
  // (the left half is the frame). Each detection is refined with it
  // (stereo.h). A frame without its right frame is an error line.
  std::optional<StereoCalibration> stereo;
  std::string stereo_path;  // Names the rig in messages.
  std::string right_dir;
  bool side_by_side = false;
  // Its mm_per_unit is each model's (1 for a model in millimetres) unless
  // stereo_mm_per_unit is set; the rig's T is millimetres.
  StereoOptions stereo_options;
  std::optional<double> stereo_mm_per_unit;
  FrameCameraOptions camera;

  // Throws std::invalid_argument naming the field that is out of range.
  void Check() const;
};

// Where the results go. None is owned; each may be null (not written).
struct DetectionStreamSinks {
  std::ostream* jsonl = nullptr;  // One line per processed frame, flushed.
  std::string jsonl_path;         // For messages; empty: standard output.
  BopCsvSink* bop = nullptr;
  int bop_scene_id = 0;
  OverlaySink* overlay = nullptr;
  // A live window; the run stops (successfully) when its user quits.
  LiveWindow* window = nullptr;
  // Warnings (once each) and errors, each line "<tool>: ...".
  std::ostream* log = nullptr;
  std::string tool = "scm-detect";
};

// What a run did, for the closing message.
struct DetectionStreamSummary {
  int processed = 0;
  int errors = 0;          // Frames unreadable or failed.
  int skipped = 0;         // Frames of a live source dropped, unprocessed.
  std::vector<int> found;  // Detections reported per model.
  // With tracking: frames tracked by optical flow and by SIFT.
  int flow_frames = 0, detector_frames = 0;
};

// Not thread-safe; one per sequence.
class DetectionStream {
 public:
  // `detector` and the sinks must outlive the stream. Calls options.Check().
  DetectionStream(const Detector& detector,
                  const DetectionStreamOptions& options,
                  const DetectionStreamSinks& sinks);
  ~DetectionStream();

  // Processes the source's frames (every `every`-th, at most max_frames) to
  // its end, or until the window's user quits. Returns false when a write
  // to a sink failed (logged); the frames before it are written.
  bool Run(FrameSource* source);
  // Processes one frame: false when a write failed (logged).
  bool Process(const Frame& frame);

  // The counts so far.
  DetectionStreamSummary summary() const;
  bool tracking() const { return tracker_ != nullptr; }
  // Whether the window's user quit before the source's end.
  bool quit() const { return quit_; }

 private:
  // Process after the side-by-side split: `right` is the right half (or
  // empty).
  bool ProcessFrame(const Frame& frame, const cv::Mat& right,
                    FrameRecord* record);
  // The frame's camera, or none after writing its error line (*ok: whether
  // that write succeeded).
  std::optional<CameraIntrinsics> CameraOf(const Frame& frame,
                                           FrameRecord* record, bool* ok);
  // Runs the detector (or the tracker); none after writing the error line.
  std::optional<DetectionReport> Detect(const Frame& frame,
                                        const CameraIntrinsics& camera,
                                        FrameRecord* record, bool* ok);
  // With depth_dir: the frame's depth frame, refining and checking
  // `detections` (those the sensor sees through are removed); false after
  // writing the frame's error line (*ok: whether that write succeeded).
  bool ApplyDepth(const Frame& frame, const CameraIntrinsics& camera,
                  std::vector<Detection>* detections, FrameRecord* record,
                  bool* ok);
  // With a stereo rig: the frame's right frame (`right`: the side-by-side
  // frame's right half, else read from right_dir), refining `detections`;
  // false after writing the frame's error line.
  bool ApplyStereo(const Frame& frame, const CameraIntrinsics& camera,
                   const cv::Mat& right, std::vector<Detection>* detections,
                   FrameRecord* record, bool* ok);
  // Smooths each model's first instance; resets the models not seen.
  void Smooth(std::vector<Detection>* detections);
  // The line of a frame that gave no result: tracking restarts.
  bool Fail(const std::string& error, FrameRecord* record);
  bool WriteLine(FrameRecord* record);
  bool WriteBopAndOverlay(const Frame& frame, const CameraIntrinsics& camera,
                          const std::vector<Detection>& shown, double total_ms);
  void Log(const std::string& kind, const std::string& message);
  DetectionRecord RecordOf(const Detection& d) const;

  const Detector& detector_;
  DetectionStreamOptions options_;
  DetectionStreamSinks sinks_;
  std::vector<double> noise_px_;  // Per model, for the confidence figures.
  std::unique_ptr<SequenceTracker> tracker_;
  std::unique_ptr<PoseSmoother> smoother_;
  DetectionStreamSummary summary_;
  bool warned_size_ = false, warned_aspect_ = false;
  bool warned_image_id_ = false;
  bool warned_depth_scale_ = false;
  bool warned_right_size_ = false;
  bool quit_ = false;
};

}  // namespace scm
