#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "common/box.h"
#include "common/camera.h"
#include "common/model.h"
#include "common/rigid3.h"
#include "detector/descriptor_index.h"
#include "detector/gating.h"
#include "detector/guided_matching.h"
#include "detector/hess_check.h"
#include "detector/pose.h"
#include "detector/surface_support.h"

namespace scm {

// Tracking through a sequence (Detector::Track).
struct TrackingOptions {
  // Features are extracted in the previous poses' projected bounding boxes,
  // grown by this fraction of their size (and 16 px) on every side.
  double margin = 0.15;
  // Matching near the previous pose's projections, pixels (frame motion).
  double radius_px = 15;
  // A pose found near the previous one is kept only when it is strong;
  // otherwise the frame gets a full detection. Tracking never lowers the
  // bar: a local search around a wrong prediction finds a few chance
  // matches that fit a pose close to the prediction (measured on the dtu
  // views in order: 13-21 inliers at 1.3-1.8 px mean error, 9-35 degrees
  // off, against 30+ inliers at under 1 px for the right local fits).
  int min_inliers = 24;
  double max_mean_reproj_error_px = 1.0;
  // And with at least this fraction of the local matches as inliers: near
  // a right prediction most matches within radius_px are right (the
  // squirrel turntable's views in order: 0.39-0.49 for the poses kept),
  // near a wrong one few are, and RANSAC need not look for a pose on fewer
  // (it then stops within a few hundred samples instead of 2000).
  double min_inlier_ratio = 0.25;
  // The most a tracked pose (local search or optical flow) may move from
  // the previous frame's: rotation, degrees, and translation, as a fraction
  // of the previous camera-object distance. A larger move is confirmed by a
  // full detection.
  double max_jump_deg = 15;
  double max_jump_ratio = 0.15;

  void Check() const;
};

// True when `pose`, found by tracking from `previous`, moved no more than
// the tracking options allow.
bool WithinTrackingJump(const Rigid3d& previous, const Rigid3d& pose,
                        const TrackingOptions& options);

struct DetectorOptions {
  DescriptorIndexOptions index;
  double max_ratio = 0.8;  // Lowe's ratio test on the two nearest points.
  // With several models: kPerObject takes the ratio test within each
  // model (its nearest descriptor of another point), and gives a match to
  // every model whose nearest descriptor is within max_ratio of the best
  // (alike objects: each gets the shared label's matches, their poses and
  // ResolveObjectConflicts decide); kGlobal is Lowe's test over all models
  // at once (a match nearly as close to another model is no match).
  // Measured in docs/experiments.md (2026-12-21, catalogs).
  enum class RatioTest { kPerObject, kGlobal };
  RatioTest ratio_test = RatioTest::kPerObject;
  // With several models: detections of different models whose projected
  // model boxes overlap this much (intersection over union), or that share
  // this fraction of the smaller one's inlier keypoints, are one object
  // seen twice: the frame's descriptors vote between the two poses where
  // both predict their surface (VoteBetweenPoses, guided_matching.h), and
  // the one with at least min_vote_ratio times the other's votes is kept
  // (the other model is searched again outside the frame's detections).
  // Closer than that, the object could be either (alike objects seen where
  // they are alike): neither is reported. Measured on label twins
  // (docs/experiments.md, 2026-12-22): wrong winners had 1.04-1.38 times
  // the loser's votes, right ones 1.08-5.3.
  double max_box_overlap = 0.5;
  double max_shared_inliers = 0.3;
  double min_vote_ratio = 2;
  // Extract frames from this SIFT octave instead of the model's (e.g. 0 for
  // a model built at -1: about 3x faster extraction, without the finest
  // scales). Descriptors are otherwise the model's.
  std::optional<int> first_octave;
  // Without first_octave: for frames at least 1.5x wider than the model's
  // training photos, start round(log2(ratio)) octaves later (measured at
  // 1024x768 against 640x480 photos: 2x faster extraction, the same
  // detections).
  bool auto_first_octave = true;
  // Without first_octave, for the project's SIFT: search each frame from
  // the octave after the one above first (a quarter of the pixels, about
  // 3x faster), and again from the finest octave only for the models that
  // this finds absent or finds only by guided matching (small, far or
  // heavily occluded objects). Tracking's search near the previous poses
  // is from the finest octave in its region, unless that region is larger
  // than an 800x600 frame. kOff: every frame from the finest octave.
  // kAuto: on with one model, off with several, as in a catalog some model
  // is nearly always absent and so the finest search ran on nearly every
  // frame after the coarse one (100 rendered objects: 94.2 ms a frame
  // against 69.5 ms from the finest at once, 134 copies found against
  // 133; docs/experiments.md, 2026-12-22); tracking's large regions start
  // coarse with kAuto too.
  enum class CoarseFirst { kAuto, kOn, kOff };
  CoarseFirst coarse_first = CoarseFirst::kAuto;
  // Keep at most this many frame features (strongest first) instead of the
  // model's limit; 0 keeps the model's.
  int max_num_features = 0;
  GatingOptions gating;
  // The paper's homography check after gating (off: for comparison).
  HessCheckOptions hess_check;
  PoseOptions pose;
  // When the distinctive matches give no verified pose, match again near
  // the points projected by a loose seed pose (guided_matching.h).
  GuidedMatchingOptions guided;
  // Instances of each model to look for (side-by-side copies): after a
  // detection its keypoints are set aside and the search repeats.
  int max_instances = 1;
  TrackingOptions tracking;
  // Detections whose calibrated confidence (confidence.h: the probability
  // that the pose is within 5 degrees / 5%) is below this are not reported;
  // tracked poses below it go to full detection, and a model whose coarse
  // search found it only so is searched again from the finest octave. The
  // default reports a pose only when it is more likely right than wrong (a
  // wrong pose is worse than "absent"; docs/experiments.md, 2026-12-18,
  // has what it costs). 0 reports every verified pose.
  double min_confidence = 0.5;
  // A pose that predicts the object's surface where the frame is blank is
  // not reported (surface_support.h: look-alikes); tracked poses failing it
  // go to full detection.
  SurfaceSupportOptions support;

  void Check() const;
};

struct Detection {
  int model_index = 0;
  std::string model_name;
  Rigid3d cam_from_object;  // x_cam = R * X_object + t, model units.
  int num_matches = 0;      // Putative matches to this model.
  int num_gated = 0;        // After view-vector gating.
  int num_inliers = 0;
  bool guided = false;   // Found by guided matching.
  bool tracked = false;  // Found by Track from the previous frame.
  double mean_reproj_px = 0;
  // Mean angle between the inliers' view vectors and the direction to the
  // estimated camera, degrees (pose.h).
  double mean_view_angle_deg = 0;
  // The planar alternative's RMS error over the inliers over the pose's,
  // less the keypoint that favours the pose most (pose.h; 0 when the
  // inliers were not planar).
  double alternative_rms_ratio = 0;
  double score = 0;  // In [0, 1], for ranking.
  // With several models, when this detection overlapped one of another
  // model (alike objects): the frame keypoints that voted for its pose
  // against the other's (VoteBetweenPoses: its descriptors clearly nearer
  // where both predict their surface), the evidence that decided between
  // them; -1 when not measured.
  int exclusive_support = -1;
  // Calibrated: the probability that the pose is within 5 degrees and 5%
  // of the distance (confidence.h).
  double confidence = 0;
  double rotation_std_deg = 0;       // First-order pose uncertainty
  double translation_std_ratio = 0;  // (pose.h).
  bool flow = false;  // Found by optical-flow tracking (SequenceTracker).
  // The fraction of the cells where the pose predicts the object's surface
  // that hold frame keypoints (surface_support.h); -1 when not measured.
  double surface_support = -1;
  // With a depth frame (depth.h): the inliers whose depth refined the pose
  // (-1: no depth frame), their depth error after it, the inliers'
  // reprojection error after it, and the fraction of the predicted surface
  // points the sensor saw through.
  int depth_points = -1;
  double depth_rms_mm = 0;
  double depth_reproj_px = 0;
  double depth_free_space = 0;
  bool depth_surface = false;  // Refined against the model's surface (ICP).
  // With a stereo pair (stereo.h): the inliers found in the right frame and
  // triangulated (-1: no right frame), the 3D fit's inliers, their 3D error
  // and both images' reprojection errors after the refinement, and whether
  // the pose was refined (false: too few, the monocular pose kept).
  int stereo_matches = -1;
  int stereo_inliers = 0;
  double stereo_rms_mm = 0;
  double stereo_reproj_left_px = 0, stereo_reproj_right_px = 0;
  bool stereo_refined = false;
  // The inliers: frame pixels (distorted, as detected) and the rows of the
  // model's views they matched, in the same order.
  std::vector<Eigen::Vector2f> inlier_pixels;
  std::vector<int> inlier_views;
  // Their frame descriptors, one row each (empty where not kept: poses
  // tracked by optical flow).
  DescriptorMatrix inlier_descriptors;
};

// A verified pose's figures (pose, inliers, errors, score, uncertainty) in
// a detection; its inlier lists are the caller's.
void CopyPoseFigures(const PoseReport& pose, Detection* det);

struct DetectionReport {
  std::vector<Detection> detections;  // Empty: nothing found ("absent").
  int num_features = 0;
  std::map<std::string, double> timing_ms;
};

// Finds the loaded models in single frames. Thread-compatible: Detect is
// const and may run concurrently on different frames.
class Detector {
 public:
  // All models must share feature options (they are extracted once per
  // frame); throws std::invalid_argument otherwise.
  Detector(std::vector<ObjectModel> models, const DetectorOptions& options);

  // Detects every model in an image (any layout To8Bit accepts) seen by
  // `camera` (rescaled by the caller to the image size). Never throws for
  // image content; an empty or featureless image is simply "absent".
  DetectionReport Detect(const cv::Mat& image,
                         const CameraIntrinsics& camera) const;

  // Tracking in a sequence: the previous frame's detections predict where
  // the objects are; features are extracted only there and matched near
  // the predicted points. When any model seen before is not found so, or
  // its pose is weak or jumps (TrackingOptions), the frame gets a full
  // Detect and reports its answer (timing "fallback"). With no previous
  // detections this is Detect.
  DetectionReport Track(const cv::Mat& image, const CameraIntrinsics& camera,
                        const std::vector<Detection>& previous) const;

  const std::vector<ObjectModel>& models() const { return models_; }
  const DetectorOptions& options() const { return options_; }
  const FeatureOptions& feature_options() const { return feature_options_; }
  // The extraction options used for a frame of this width.
  FeatureOptions FrameFeatureOptions(int frame_width) const;
  // The calibrated confidence of a detection of one of the models.
  double Confidence(const Detection& detection) const;

  // A frame keypoint matched to a row of a model's views.
  struct Match {
    int keypoint = 0;
    int view = 0;  // Row within the model's views.
  };

 private:
  // A model's pose from its gated matches, and the matches it was verified
  // on (the gated ones, or those guided matching found).
  struct InstancePose {
    PoseReport pose;
    std::vector<Match> used;
    bool guided = false;
    double pose_ms = 0, guided_ms = 0;
  };

  DetectionReport DetectImpl(const cv::Mat& image,
                             const CameraIntrinsics& camera) const;
  // The distinctive matches of a frame's descriptors, per model, and
  // their two nearest model descriptors overall (for guided matching):
  // the ratio test as options' ratio_test says.
  std::vector<std::vector<Match>> MatchToModels(
      const DescriptorMatrix& descriptors,
      std::vector<NearestTwo>* nearest) const;

  // Every instance of one model among its matches, into `report`.
  void DetectModel(int model_index, const FeatureSet& features,
                   const std::vector<NearestTwo>& nearest,
                   std::vector<Match> remaining, const CameraIntrinsics& camera,
                   DetectionReport* report) const;
  InstancePose SolveInstance(int model_index, const FeatureSet& features,
                             const std::vector<NearestTwo>& nearest,
                             const std::vector<Match>& gated,
                             const CameraIntrinsics& camera) const;
  // The pose's surface support in the frame of `features` (the camera's
  // size), into det->surface_support; whether it may be reported.
  bool SupportedPose(const ObjectModel& model, const FeatureSet& features,
                     const CameraIntrinsics& camera, Detection* det) const;
  // The fewest gated matches worth a pose (a guided seed needs fewer).
  int MinMatches() const;
  // The frame's features in `region` with `options`, their count and time
  // in `report` (under `stage`); none for an image layout that cannot be
  // read.
  FeatureSet FrameFeatures(const cv::Mat& image, const FeatureOptions& options,
                           const ExtractionRegion& region,
                           DetectionReport* report,
                           const char* stage = "features") const;
  // The octave after the finest for frames of this width, where the
  // coarse octave may be used at all (coarse_first not kOff, the project's
  // SIFT, no fixed first_octave).
  std::optional<int> CoarseOctave(int frame_width) const;
  // Whether full detection searches such frames coarse first
  // (coarse_first, its kAuto by the number of models).
  bool SearchesCoarseFirst() const;
  // A frame's features with `options`, their nearest neighbours in the
  // index, and the models' matches; the times under the two stage names.
  struct FrameSearch {
    FeatureSet features;
    std::vector<NearestTwo> nearest;
    std::vector<std::vector<Match>> per_model;
  };
  // Detections of different models on one object (alike objects): the
  // one the votes clearly favour kept, or neither (options'
  // min_vote_ratio). Returns the models that lost one; `ambiguous`, when
  // given, receives the projected boxes of the pairs that were both
  // dropped.
  std::vector<int> ResolveObjectConflicts(
      const FrameSearch& search, const CameraIntrinsics& camera,
      std::vector<Detection>* detections,
      std::vector<Box2<double>>* ambiguous = nullptr) const;
  // Each detection challenged by the models that also matched its inlier
  // keypoints (max_shared_inliers of them; alike objects share a label)
  // and have no detection on it: such a model's verified pose from its
  // matches inside the detection's box joins the detections, for
  // ResolveObjectConflicts to decide between them (twins side by side in
  // a frame may otherwise each be reported on the other's copy).
  void ChallengeByAlikeModels(const FrameSearch& search,
                              const CameraIntrinsics& camera,
                              DetectionReport* report) const;
  // The losers searched again outside the frame's detections and the
  // `ambiguous` boxes.
  void SearchAgainAfterConflicts(const FrameSearch& search,
                                 const CameraIntrinsics& camera,
                                 const std::vector<int>& losers,
                                 const std::vector<Box2<double>>& ambiguous,
                                 DetectionReport* report) const;
  FrameSearch Search(const cv::Mat& image, const FeatureOptions& options,
                     DetectionReport* report, const char* features_stage,
                     const char* match_stage) const;
  // Track's local search (from the finest octave in the region, or the
  // coarse one for a large region); no
  // detections unless every previous model is found again, strongly.
  DetectionReport TrackNearPrevious(
      const cv::Mat& image, const CameraIntrinsics& camera,
      const std::vector<Detection>& previous) const;
  // Track's matching near the previous poses among `features`: every
  // previous model, strongly and near where it was, or nothing.
  std::vector<Detection> MatchNearPrevious(
      const FeatureSet& features, const CameraIntrinsics& camera,
      const std::vector<Detection>& previous, DetectionReport* report) const;
  cv::Rect TrackingRegion(const std::vector<Detection>& previous,
                          const CameraIntrinsics& camera, int width,
                          int height) const;

  std::vector<ObjectModel> models_;
  DetectorOptions options_;
  FeatureOptions feature_options_;
  int training_width_ = 0;              // Widest training photo of the models.
  std::vector<double> model_noise_px_;  // ModelNoisePx, per model.
  // RobustExtent (sinks.h) per model: lowest and highest corners.
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> model_extent_;
  DescriptorMatrix all_descriptors_;
  std::vector<std::pair<int, int>> row_owner_;  // Index row -> (model, view).
  std::vector<int64_t> row_point_;  // Index row -> point id over all models.
  std::vector<int> row_model_;      // Index row -> model.
  std::vector<int> row_offset_;     // Model -> its first row.
  std::unique_ptr<DescriptorIndex> index_;
};

}  // namespace scm
