#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "builder/affine_views.h"
#include "builder/board_frame.h"
#include "builder/depth_scale.h"
#include "builder/object_frame.h"
#include "builder/object_region.h"
#include "builder/self_detection.h"
#include "builder/sfm.h"
#include "builder/surface_fusion.h"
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
  // Oblique views simulated from the photos (builder/affine_views.h) add
  // descriptors of views far from every photo; off by default.
  bool affine_views = false;
  AffineViewOptions affine;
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
  // RGB-D training photos: a folder of depth frames registered to them
  // (the photo's name, else its stem with .png; value x depth_scale = mm):
  // the model's metric scale is measured from them (depth_scale.h).
  std::string depth_dir;
  double depth_scale = 1;
  // With depth_dir: the object's surface fused from the depth frames (and
  // masks) into the model (surface_fusion.h), for the detector's
  // point-to-plane refinement.
  bool fuse_surface = true;
  SurfaceFusionOptions surface;
  // A rectangle drawn on one photo around the object: only the points it
  // outlines are kept (builder/object_region.h).
  std::optional<ObjectRect> object_rect;
  // Without masks, a rectangle or a board: the points of the plane the
  // object stands on (a table reaching beyond it) are dropped
  // (RemoveSupportingPlane).
  bool remove_support_plane = true;

  void Check() const;
};

struct BuildReport {
  int num_images = 0;
  int num_registered = 0;
  std::vector<UnregisteredPhoto> unregistered;  // The photos left out, why.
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
  int num_dropped_unfound = 0;      // By the self-detection filter.
  int num_outside_object_rect = 0;  // Points outside BuildOptions::object_rect.
  int num_on_support_plane = 0;     // On the plane the object stands on.
  std::optional<AffineViewReport> affine;       // With affine_views.
  std::optional<DepthScaleReport> depth_scale;  // With depth_dir.
};

// The whole builder: image folder -> SfM -> track collapse -> object frame
// -> model file (atomically; never overwrites without force). Progress lines
// go to `progress`. Throws std::runtime_error for bad input or a failed
// stage, leaving any previous model file untouched.
BuildReport RunBuild(const BuildOptions& options,
                     const std::function<void(const std::string&)>& progress);

// The stages RunBuild runs, in order (exposed for tests). `say` receives
// progress lines and may be null.
using ProgressFn = std::function<void(const std::string&)>;

// 1. The sparse reconstruction a model is made from, and where its
// features are.
struct SparseReconstruction {
  SfmModel model;
  std::string database;        // database.db holding the features.
  std::string log_path;        // Named when a later stage fails.
  std::string colmap_version;  // "external workspace" for --from-colmap.
  std::string images_dir;      // The photos (video frames); empty for
                               // --from-colmap.
  DescriptorKind descriptor_kind = DescriptorKind::kRootSiftU8;
  FeatureOptions features;  // As extracted (the contrast threshold adapted).
  int num_images = 0;
  int num_registered = 0;
  int64_t num_features = 0;  // Extracted; 0 for --from-colmap.
  // The photos left out, and why (empty for --from-colmap).
  std::vector<UnregisteredPhoto> unregistered;
  int num_on_support_plane = 0;  // Points dropped with the support plane.
};

// A COLMAP workspace made elsewhere: database.db and the largest binary
// sparse model (in the folder, sparse/ or sparse/N). Throws
// std::runtime_error naming the folder when either is missing.
SparseReconstruction ReadColmapWorkspace(const std::string& dir,
                                         const FeatureOptions& features,
                                         const ProgressFn& say);

// Photos (or a video's sampled frames, into <workspace>/frames) -> contrast
// threshold for weak texture -> calibration -> RunStructureFromMotion in
// `workspace`.
SparseReconstruction ReconstructFromPhotos(const BuildOptions& options,
                                           const std::string& workspace,
                                           const ProgressFn& say);

// The training set in `images_dir` (options' masks and image limit), its
// skipped files and missing masks said as warnings. Throws
// std::runtime_error when no image is readable.
ImageSet LoadTrainingImages(const std::string& images_dir,
                            const BuildOptions& options, const ProgressFn& say);

// `features` with the contrast threshold ChooseContrastThreshold picks for
// min_features_per_photo (unchanged when 0 or the texture is strong).
FeatureOptions AdaptContrastThreshold(const ImageSet& images,
                                      const FeatureOptions& features,
                                      int min_features_per_photo,
                                      const ProgressFn& say);

// The calibration file for these photos: read, and checked against each
// photo size (another size is rescaled with a warning, another aspect ratio
// refused) before any work is done.
CameraIntrinsics ReadTrainingCalibration(const std::string& path,
                                         const ImageSet& images,
                                         const ProgressFn& say);

// 2. The registered images' features, from the database, by image id of
// the sparse model (matched by name: ids in an external workspace need not
// follow ours).
struct RegisteredFeatures {
  std::map<int64_t, DescriptorMatrix> descriptors;
  std::map<int64_t, std::vector<Keypoint>> keypoints;  // with_keypoints.
};
RegisteredFeatures ReadRegisteredFeatures(const SparseReconstruction& sparse,
                                          bool with_keypoints);

// 3. Track collapse. Throws std::runtime_error when no point survives.
TrackCollapseReport CollapseRegisteredTracks(
    const SparseReconstruction& sparse, const RegisteredFeatures& features,
    const TrackCollapseOptions& options, const ProgressFn& say);

// 3b. With options.affine_views: oblique representatives from simulated
// views of the registered photos (features with keypoints).
AffineViewReport AddSimulatedViews(const BuildOptions& options,
                                   const SparseReconstruction& sparse,
                                   const RegisteredFeatures& features,
                                   TrackCollapseReport* tracks,
                                   const ProgressFn& say);

// 3c. With options.depth_dir: the reconstruction's scale from the
// photos' depth frames. Throws std::runtime_error naming the folder when
// fewer than 20 observations have a depth.
DepthScaleReport MeasureTrainingDepthScale(const BuildOptions& options,
                                           const SparseReconstruction& sparse,
                                           const ProgressFn& say);

// 4. The object frame: from the board (which also drops the tracks' points
// of the board and below it) or estimated (object_frame.h).
struct FrameStageResult {
  ObjectFrame frame;
  std::optional<BoardFit> board;  // With a board.
  int num_dropped_below_board = 0;
};
FrameStageResult EstimateModelFrame(const BuildOptions& options,
                                    const std::optional<BoardSpec>& board,
                                    const SparseReconstruction& sparse,
                                    TrackCollapseReport* tracks,
                                    const ProgressFn& say);

// 5. Assembles the model from the stages' results.
ObjectModel AssembleModel(const SfmModel& sfm,
                          const TrackCollapseReport& tracks,
                          const ObjectFrame& frame,
                          const FeatureOptions& features,
                          const std::string& name);

// The model's name: options.name, else the images' (or COLMAP workspace's)
// folder name, or its parent's when that name only says what the folder
// holds ("images", "photos", "frames", ...: data/squirrel/images ->
// "squirrel"), else "object".
std::string ModelName(const BuildOptions& options);

// The model's record of its source (the "source" JSON of the .scm header).
nlohmann::json ModelSource(const BuildOptions& options,
                           const SparseReconstruction& sparse,
                           const FrameStageResult& frame,
                           const std::optional<BoardSpec>& board);

// 6. Drops the points the detector's matching finds in fewer than
// options.min_photos of the training photos (self_detection.h), unless that
// would drop them all. Consumes `features` (with keypoints). Returns how
// many were dropped.
int DropUnfoundPoints(const SparseReconstruction& sparse,
                      RegisteredFeatures features,
                      const SelfDetectionOptions& options, ObjectModel* model,
                      const ProgressFn& say);

// 7. Product-quantizes the model's descriptors.
void QuantizeModel(const ProductQuantizerOptions& options, ObjectModel* model,
                   const ProgressFn& say);

}  // namespace scm
