#pragma once

// scm-detect's JSON Lines format (DESIGN.md, "JSON Lines output"): one
// object per frame. The detector writes it and the evaluation reads it, so
// both go through this one module; the evaluation links only scm_common.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "common/rigid3.h"

namespace scm {

// One detection of a frame's line.
struct DetectionRecord {
  std::string model;  // The model's name.
  double score = 0;   // In [0, 1], for ranking.
  // The calibrated confidence; -1 when a line has none (older lines, or a
  // non-finite value, which is written as null).
  double confidence = -1;
  // The confidence's figures (detector/confidence.h); may be empty.
  std::vector<double> confidence_features;
  Rigid3d cam_from_object;  // x_cam = R * X_object + t, model units.
  std::string units;        // The model's units ("mm", "unknown").
  int num_inliers = 0;
  int num_matches = 0;  // Putative matches to the model.
  int num_gated = 0;    // After view-vector gating.
  double mean_reproj_px = 0;
  double mean_view_angle_deg = 0;
  double alternative_rms_ratio = 0;
  // With several models, for detections that overlapped another model's:
  // Detection::exclusive_support (detector.h); absent otherwise.
  std::optional<int> exclusive_support;
  bool guided = false;
  bool tracked = false;
  bool flow = false;
  double rotation_std_deg = 0;
  double translation_std_ratio = 0;
  // Detection::surface_support (detector.h); absent when not measured.
  std::optional<double> surface_support;
  // With a depth frame: Detection::depth_* (detector.h), written as
  // "depth": {"points", "rms_mm", "reproj_px", "free_space", "surface"}.
  struct Depth {
    int points = 0;
    double rms_mm = 0, reproj_px = 0, free_space = 0;
    bool surface = false;  // "surface": ICP against the model's surface.
  };
  std::optional<Depth> depth;
  // With a stereo pair: Detection::stereo_* (detector.h), written as
  // "stereo": {"matches", "inliers", "rms_mm", "reproj_left_px",
  // "reproj_right_px", "refined"}.
  struct Stereo {
    int matches = 0, inliers = 0;
    double rms_mm = 0, reproj_left_px = 0, reproj_right_px = 0;
    bool refined = false;
  };
  std::optional<Stereo> stereo;
};

// One frame's line.
struct FrameRecord {
  // The frame's name: bytes, not necessarily UTF-8 (a file name). Written
  // as `frame` with invalid bytes as \xNN and, when it is not UTF-8, exactly
  // as `frame_hex`.
  std::string frame;
  // Why the frame gave no result (unreadable, another aspect ratio, a
  // failed detection); empty for a processed frame.
  std::string error;
  std::vector<DetectionRecord> detections;  // Empty: nothing found.
  // Per stage, milliseconds; written (with num_features) only for a frame
  // without an error.
  std::map<std::string, double> timing_ms;
  int num_features = -1;         // The frame's features (-1: not recorded).
  std::optional<double> rss_mb;  // The process's resident memory, MiB.
  // From a live source: the frames dropped just before this one (the
  // detector was still busy with the previous); written when > 0.
  int skipped = 0;
};

// The frame's line, without the line break. Text is made valid UTF-8
// (EscapeInvalidUtf8), so that no byte sequence can stop a run.
std::string WriteJsonLine(const FrameRecord& record);

// Parses one line. Fields added after the first format are optional (an
// older line has neither confidence nor timing). Throws (std::exception:
// nlohmann's or std::runtime_error) when the line is not JSON, has no
// `frame` (a string or a number) or `detections` list, or a detection has
// no pose.
FrameRecord ParseJsonLine(const std::string& line);

// A pose from JSON's row-major R[9] and t[3]. Throws std::runtime_error
// for other sizes.
Rigid3d PoseFromJson(const nlohmann::json& r, const nlohmann::json& t);

}  // namespace scm
