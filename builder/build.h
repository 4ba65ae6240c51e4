#pragma once

#include <functional>
#include <optional>
#include <string>

#include "builder/board_frame.h"
#include "builder/object_frame.h"
#include "builder/self_detection.h"
#include "builder/sfm.h"
#include "builder/tracks.h"
#include "builder/video_frames.h"
#include "common/model.h"

namespace scm {

struct BuildOptions {
  std::string images_dir;
  // Instead of images: an existing COLMAP workspace (database.db +
  // sparse/N), e.g. made with GPU SIFT elsewhere.
  std::string from_colmap;
  // Instead of images: a walk-around video; frames are sampled by motion
  // and sharpness into <workspace>/frames.
  std::string video_path;
  VideoSamplingOptions video;
  std::string masks_dir;    // Optional.
  std::string camera_path;  // Optional OpenCV calibration file.
  std::string workspace;    // Default: <out without extension>_workspace.
  std::string out;          // The .scm file.
  std::string name;         // Default: the images folder's name.
  std::string ply_path;     // Optional PLY export.
  bool force = false;       // Overwrite an existing model. Finished
                            // stages are still reused (sfm.rerun_all
                            // redoes them).
  int max_images = 5000;
  SfmOptions sfm;  // Its workspace, camera and features are set
                   // from the fields above.
  // Below this median number of features per photo (a sample of 8) the
  // contrast threshold is halved until it is reached (weakly textured
  // objects; ChooseContrastThreshold); 0 keeps sfm.features' threshold.
  int min_features_per_photo = 400;
  TrackCollapseOptions tracks;
  // Points the detector's matching finds in fewer training photos are
  // dropped (builder/self_detection.h).
  SelfDetectionOptions self_detection;
  // Descriptors stored product-quantized (16 bytes each after a rotation
  // onto principal components by default: "opq16") unless quantize is false
  // (128 bytes each, as extracted).
  bool quantize = true;
  ProductQuantizerOptions quantizer = DefaultModelQuantizer();
  ObjectFrameOptions frame;
  // Optional ChArUco board (scm-board's YAML) under the object: metric
  // scale, object frame and board points left out of the model.
  std::string board_path;
  BoardFrameOptions board;

  void Check() const;
};

struct BuildReport {
  int num_images = 0;
  int num_registered = 0;
  int64_t num_features = 0;
  int64_t raw_feature_bytes = 0;  // Keypoints + descriptors extracted.
  int num_points = 0;
  int num_views = 0;
  double mean_track_length = 0;
  double mean_reproj_error_px = 0;
  int64_t model_bytes = 0;
  double total_s = 0;
  std::string workspace;
  std::string up_source;
  std::string units = "unknown";
  std::string scale_source;
  std::optional<BoardFit> board;  // With a board.
  int num_dropped_below_board = 0;
  int num_dropped_unfound = 0;  // By the self-detection filter.
};

// The whole builder: image folder -> SfM -> track collapse -> object frame
// -> model file (atomically; never overwrites without force). Progress lines
// go to `progress`. Throws std::runtime_error for bad input or a failed
// stage, leaving any previous model file untouched.
BuildReport RunBuild(const BuildOptions& options,
                     const std::function<void(const std::string&)>& progress);

// Assembles the model from the stages' results (exposed for tests).
ObjectModel AssembleModel(const SfmModel& sfm,
                          const TrackCollapseReport& tracks,
                          const ObjectFrame& frame,
                          const FeatureOptions& features,
                          const std::string& name);

}  // namespace scm
