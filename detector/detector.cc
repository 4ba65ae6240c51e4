#include "detector/detector.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <numeric>
#include <optional>
#include <stdexcept>

#include "common/box.h"
#include "common/image_io.h"
#include "common/options_check.h"
#include "common/timing.h"
#include "detector/confidence.h"
#include "detector/sinks.h"

namespace scm {
namespace {

using timing::Clock;
using timing::Ms;

using Match = Detector::Match;

// The 2D-3D correspondences of matches (Match or GuidedMatch: a keypoint
// and a row of the model's views).
struct Correspondences {
  std::vector<Eigen::Vector3d> points, views;
  std::vector<Eigen::Vector2d> pixels;
};

template <typename M>
Correspondences ToCorrespondences(const ObjectModel& model,
                                  const FeatureSet& features,
                                  const std::vector<M>& matches) {
  Correspondences c;
  for (const M& m : matches) {
    const ModelView& view = model.views[m.view];
    c.points.push_back(model.points[view.point_index].cast<double>());
    c.views.push_back(view.direction.cast<double>());
    const Keypoint& kp = features.keypoints[m.keypoint];
    c.pixels.emplace_back(kp.x, kp.y);
  }
  return c;
}

// Tracking searches its region from the finest octave up to this many base
// pixels (800x600 upsampled: 1.92 M).
constexpr int64_t kMaxFinestRegionPixels = 2000000;

// The pose of a model from matches, estimated (EstimatePose, pose.h) for
// verifications down to `min_support` inliers.
template <typename M>
PoseReport EstimateModelPose(const ObjectModel& model,
                             const FeatureSet& features,
                             const std::vector<M>& matches,
                             const CameraIntrinsics& camera,
                             const PoseOptions& options, int min_support) {
  const Correspondences c = ToCorrespondences(model, features, matches);
  return EstimatePose(c.points, c.pixels, c.views, camera, options,
                      min_support);
}

// The verified pose of a model from matches.
template <typename M>
PoseReport SolvePose(const ObjectModel& model, const FeatureSet& features,
                     const std::vector<M>& matches,
                     const CameraIntrinsics& camera,
                     const PoseOptions& options) {
  return VerifyPose(EstimateModelPose(model, features, matches, camera, options,
                                      options.min_inliers),
                    options);
}

// A verified pose's figures in a detection, with its inlier keypoints and
// the model views they matched.
template <typename M>
void SetPose(const PoseReport& pose, const FeatureSet& features,
             const std::vector<M>& matches, Detection* det) {
  det->inlier_pixels.clear();
  det->inlier_views.clear();
  std::vector<int> rows;
  for (size_t i = 0; i < matches.size() && i < pose.inlier_mask.size(); ++i) {
    if (!pose.inlier_mask[i]) continue;
    const Keypoint& kp = features.keypoints[matches[i].keypoint];
    det->inlier_pixels.emplace_back(kp.x, kp.y);
    det->inlier_views.push_back(matches[i].view);
    rows.push_back(matches[i].keypoint);
  }
  det->inlier_descriptors.resize(static_cast<Eigen::Index>(rows.size()), 128);
  for (size_t r = 0; r < rows.size(); ++r)
    det->inlier_descriptors.row(static_cast<Eigen::Index>(r)) =
        features.descriptors.row(rows[r]);
  CopyPoseFigures(pose, det);
}

// A 3D point matched by several keypoints: the first (best-ranked
// keypoint) is kept, so RANSAC sees each point once.
std::vector<Match> OneMatchPerPoint(const ObjectModel& model,
                                    const std::vector<Match>& matches) {
  std::vector<bool> seen(model.points.size(), false);
  std::vector<Match> out;
  for (const Match& m : matches) {
    const uint32_t p = model.views[m.view].point_index;
    if (seen[p]) continue;
    seen[p] = true;
    out.push_back(m);
  }
  return out;
}

// The paper's homography check (hess_check.h) against the training camera
// most of the matches came from.
std::vector<Match> HessChecked(const ObjectModel& model,
                               const FeatureSet& features,
                               const std::vector<Match>& matches,
                               const HessCheckOptions& options) {
  std::vector<int> votes(model.cameras.size(), 0);
  for (const Match& m : matches) ++votes[model.views[m.view].camera_index];
  const ModelCamera& cam =
      model.cameras[std::max_element(votes.begin(), votes.end()) -
                    votes.begin()];
  std::vector<Eigen::Vector2d> projected, observed;
  std::vector<Match> in_front;
  for (const Match& m : matches) {
    const Eigen::Vector3d p =
        cam.cam_from_object *
        model.points[model.views[m.view].point_index].cast<double>();
    if (p.z() <= 0) continue;
    projected.push_back(cam.intrinsics.ProjectIdeal(p));
    observed.emplace_back(features.keypoints[m.keypoint].x,
                          features.keypoints[m.keypoint].y);
    in_front.push_back(m);
  }
  std::vector<Match> out;
  for (int i : HessCheck(projected, observed, options))
    out.push_back(in_front[i]);
  return out;
}

// View-vector gating around the dominant viewing direction, then the
// homography check when it is on.
std::vector<Match> GateMatches(const ObjectModel& model,
                               const FeatureSet& features,
                               const std::vector<Match>& matches,
                               const DetectorOptions& options) {
  std::vector<GatingInput> gating_input;
  for (const Match& m : matches) {
    gating_input.push_back(
        {model.views[m.view].direction, model.views[m.view].camera_index});
  }
  std::vector<Match> gated;
  for (int i :
       GateByViewVectors(gating_input, static_cast<int>(model.cameras.size()),
                         options.gating)) {
    gated.push_back(matches[i]);
  }
  if (options.hess_check.enabled && !gated.empty())
    gated = HessChecked(model, features, gated, options.hess_check);
  return gated;
}

// Two guided poses from the two planar seeds are one answer when this
// close (degrees).
constexpr double kSameGuidedPoseDeg = 2;

// The loose verification of a seed pose for guided matching: a few
// inliers, any ratio, ambiguity and uncertainty.
PoseOptions SeedPoseOptions(const DetectorOptions& options) {
  PoseOptions seed = options.pose;
  seed.min_inliers = options.guided.min_seed_inliers;
  seed.min_inlier_ratio = 0;
  seed.reject_ambiguous = false;
  seed.max_rotation_std_deg = 180;
  return seed;
}

// The matches of `matches` whose keypoints lie outside the box of the
// pose's inliers among `used` (grown by 10%): what is left for the next
// instance of the model.
std::vector<Match> OutsideInlierBox(const std::vector<Match>& matches,
                                    const std::vector<Match>& used,
                                    const PoseReport& pose,
                                    const FeatureSet& features) {
  Box2<float> box;
  for (size_t i = 0; i < used.size(); ++i) {
    if (!pose.inlier_mask[i]) continue;
    const Keypoint& kp = features.keypoints[used[i].keypoint];
    box.Extend(kp.x, kp.y);
  }
  const Box2<float> grown = box.Grown(0.1f);
  std::vector<Match> rest;
  for (const Match& m : matches) {
    const Keypoint& kp = features.keypoints[m.keypoint];
    if (!grown.Contains(kp.x, kp.y)) rest.push_back(m);
  }
  return rest;
}

}  // namespace

void TrackingOptions::Check() const {
  const char* s = "tracking";
  RequireOption(margin >= 0, s, "margin", margin, ">= 0");
  RequireOption(radius_px > 0, s, "radius_px", radius_px, "> 0");
  RequireOption(min_inliers >= 4, s, "min_inliers", min_inliers, ">= 4");
  RequireOption(max_mean_reproj_error_px > 0, s, "max_mean_reproj_error_px",
                max_mean_reproj_error_px, "> 0");
  RequireOption(min_inlier_ratio >= 0 && min_inlier_ratio <= 1, s,
                "min_inlier_ratio", min_inlier_ratio, "in [0, 1]");
  RequireOption(max_jump_deg > 0, s, "max_jump_deg", max_jump_deg, "> 0");
  RequireOption(max_jump_ratio > 0, s, "max_jump_ratio", max_jump_ratio, "> 0");
}

void CopyPoseFigures(const PoseReport& pose, Detection* det) {
  det->cam_from_object = pose.cam_from_object;
  det->num_inliers = pose.num_inliers;
  det->mean_reproj_px = pose.mean_reproj_px;
  det->mean_view_angle_deg = pose.mean_view_angle_deg;
  det->alternative_rms_ratio = pose.alternative_rms_ratio;
  det->score = pose.score;
  det->rotation_std_deg = pose.rotation_std_deg;
  det->translation_std_ratio = pose.translation_std_ratio;
}

bool WithinTrackingJump(const Rigid3d& previous, const Rigid3d& pose,
                        const TrackingOptions& options) {
  const double distance = previous.translation.norm();
  return RotationAngleDeg(previous.rotation, pose.rotation) <=
             options.max_jump_deg &&
         (pose.translation - previous.translation).norm() <=
             options.max_jump_ratio * distance;
}

void DetectorOptions::Check() const {
  tracking.Check();
  index.Check();
  gating.Check();
  hess_check.Check();
  pose.Check();
  const char* s = "detector";
  RequireOption(max_ratio > 0 && max_ratio <= 1, s, "max_ratio", max_ratio,
                "in (0, 1]");
  RequireOption(max_num_features >= 0, s, "max_num_features", max_num_features,
                ">= 0");
  RequireOption(max_instances >= 1, s, "max_instances", max_instances, ">= 1");
  RequireOption(max_shared_inliers > 0 && max_shared_inliers <= 1, s,
                "max_shared_inliers", max_shared_inliers, "in (0, 1]");
  RequireOption(min_vote_ratio >= 1, s, "min_vote_ratio", min_vote_ratio,
                ">= 1");
  RequireOption(max_box_overlap > 0 && max_box_overlap <= 1, s,
                "max_box_overlap", max_box_overlap, "in (0, 1]");
  RequireOption(min_confidence >= 0 && min_confidence <= 1, s, "min_confidence",
                min_confidence, "in [0, 1]");
  guided.Check();
  support.Check();
}

Detector::Detector(std::vector<ObjectModel> models,
                   const DetectorOptions& options)
    : models_(std::move(models)), options_(options) {
  options_.Check();
  if (models_.empty()) throw std::invalid_argument("detector: no models");
  // Models may differ in the contrast threshold (the builder lowers it for
  // weakly textured objects): frames are extracted at the lowest, which
  // finds every feature the others would, and more.
  Eigen::Index rows = 0;
  double contrast = models_[0].feature_options.contrast_threshold;
  for (const ObjectModel& m : models_) {
    FeatureOptions same = m.feature_options;
    same.contrast_threshold = models_[0].feature_options.contrast_threshold;
    if (same != models_[0].feature_options) {
      throw std::invalid_argument(
          "models '" + models_[0].name + "' and '" + m.name +
          "' were built with different feature options; load models "
          "built with the same options (apart from the contrast threshold) "
          "together");
    }
    contrast = std::min(contrast, m.feature_options.contrast_threshold);
    rows += m.descriptors.rows();
  }
  feature_options_ = models_[0].feature_options;
  feature_options_.contrast_threshold = contrast;
  if (options_.first_octave)
    feature_options_.first_octave = *options_.first_octave;
  if (options_.max_num_features > 0)
    feature_options_.max_num_features = options_.max_num_features;
  feature_options_.Check();
  for (const ObjectModel& m : models_) {
    for (const ModelCamera& c : m.cameras)
      training_width_ = std::max(training_width_, c.intrinsics.width);
    model_noise_px_.push_back(ModelNoisePx(m));
    model_extent_.push_back(RobustExtent(m));
  }
  all_descriptors_.resize(rows, 128);
  Eigen::Index at = 0;
  int64_t total_points = 0;
  for (size_t k = 0; k < models_.size(); ++k) {
    const ObjectModel& m = models_[k];
    all_descriptors_.middleRows(at, m.descriptors.rows()) = m.descriptors;
    row_offset_.push_back(static_cast<int>(at));
    at += m.descriptors.rows();
    // Points get ids unique over the models, for the ratio test.
    const int64_t first_point = total_points;
    for (int v = 0; v < static_cast<int>(m.views.size()); ++v) {
      row_owner_.emplace_back(static_cast<int>(k), v);
      row_model_.push_back(static_cast<int>(k));
      row_point_.push_back(first_point + m.views[v].point_index);
    }
    total_points += static_cast<int64_t>(m.points.size());
  }
  // Several models beyond the PCA search's size (a catalog): the inverted
  // file, measured faster than the kd-trees there with the same copies
  // found (docs/experiments.md, 2026-12-21); one model keeps the kd-trees.
  DescriptorIndexOptions index = options_.index;
  if (index.backend == DescriptorIndexOptions::Backend::kAuto &&
      models_.size() > 1 && rows > index.auto_pca_max_rows)
    index.backend = DescriptorIndexOptions::Backend::kIvf;
  index_ = MakeDescriptorIndex(all_descriptors_, index);
}

FeatureOptions Detector::FrameFeatureOptions(int frame_width) const {
  FeatureOptions o = feature_options_;
  if (options_.first_octave || !options_.auto_first_octave ||
      training_width_ <= 0)
    return o;
  // Frames much larger than the training photos: start that many octaves
  // later, so the object's features are sought at the scales the model has.
  const double ratio = static_cast<double>(frame_width) / training_width_;
  if (ratio >= 1.5) {
    o.first_octave += static_cast<int>(std::floor(std::log2(ratio) + 0.5));
  }
  return o;
}

double Detector::Confidence(const Detection& detection) const {
  return DetectionConfidence(detection,
                             model_noise_px_.at(detection.model_index));
}

DetectionReport Detector::Detect(const cv::Mat& image,
                                 const CameraIntrinsics& camera) const {
  return DetectImpl(image, camera);
}

DetectionReport Detector::Track(const cv::Mat& image,
                                const CameraIntrinsics& camera,
                                const std::vector<Detection>& previous) const {
  if (previous.empty() || image.empty()) return Detect(image, camera);
  DetectionReport report = TrackNearPrevious(image, camera, previous);
  if (!report.detections.empty()) return report;
  const auto t0 = Clock::now();
  DetectionReport full = Detect(image, camera);
  for (const auto& [stage, ms] : report.timing_ms)
    full.timing_ms["track_" + stage] = ms;
  full.timing_ms["fallback"] = Ms(t0);
  return full;
}

cv::Rect Detector::TrackingRegion(const std::vector<Detection>& previous,
                                  const CameraIntrinsics& camera, int width,
                                  int height) const {
  Box2<double> box;
  for (const Detection& d : previous) {
    const ObjectModel& m = models_.at(d.model_index);
    for (const Eigen::Vector3d& corner :
         BoxCorners(m.bbox_min.cast<double>(), m.bbox_max.cast<double>())) {
      const Eigen::Vector3d in_cam = d.cam_from_object * corner;
      if (!(in_cam.z() > 0)) return cv::Rect(0, 0, width, height);
      const Eigen::Vector2d px = camera.Project(in_cam);
      box.Extend(px.x(), px.y());
    }
  }
  if (box.empty()) return cv::Rect();
  const Box2<double> g = box.Grown(options_.tracking.margin, 16);
  const cv::Rect grown(cv::Point(static_cast<int>(std::floor(g.x0)),
                                 static_cast<int>(std::floor(g.y0))),
                       cv::Point(static_cast<int>(std::ceil(g.x1)),
                                 static_cast<int>(std::ceil(g.y1))));
  return grown & cv::Rect(0, 0, width, height);
}

FeatureSet Detector::FrameFeatures(const cv::Mat& image,
                                   const FeatureOptions& options,
                                   const ExtractionRegion& region,
                                   DetectionReport* report,
                                   const char* stage) const {
  const auto t0 = Clock::now();
  FeatureSet features;
  try {
    features = ExtractFeatures(image, options, region);
  } catch (const std::invalid_argument&) {
    features = FeatureSet();  // An unusable layout is an empty frame.
  }
  report->timing_ms[stage] = Ms(t0);
  return features;
}

std::optional<int> Detector::CoarseOctave(int frame_width) const {
  if (options_.coarse_first == DetectorOptions::CoarseFirst::kOff ||
      options_.first_octave ||
      feature_options_.extractor != SiftImplementation::kNative) {
    return std::nullopt;
  }
  return FrameFeatureOptions(frame_width).first_octave + 1;
}

bool Detector::SearchesCoarseFirst() const {
  switch (options_.coarse_first) {
    case DetectorOptions::CoarseFirst::kOn:
      return true;
    case DetectorOptions::CoarseFirst::kOff:
      return false;
    case DetectorOptions::CoarseFirst::kAuto:
      break;
  }
  return models_.size() == 1;
}

Detector::FrameSearch Detector::Search(const cv::Mat& image,
                                       const FeatureOptions& options,
                                       DetectionReport* report,
                                       const char* features_stage,
                                       const char* match_stage) const {
  FrameSearch search;
  search.features =
      FrameFeatures(image, options, ExtractionRegion(), report, features_stage);
  const auto t0 = Clock::now();
  search.per_model =
      MatchToModels(search.features.descriptors, &search.nearest);
  report->timing_ms[match_stage] = Ms(t0);
  return search;
}

DetectionReport Detector::TrackNearPrevious(
    const cv::Mat& image, const CameraIntrinsics& camera,
    const std::vector<Detection>& previous) const {
  DetectionReport report;
  ExtractionRegion region;
  region.roi = TrackingRegion(previous, camera, image.cols, image.rows);
  if (region.roi.area() <= 0) return report;
  // From the finest octave while its base for the region stays within
  // what an 800x600 frame's does (the coarse octave finds fewer of the
  // points the next frames' flow follows: on the rendered turntable one
  // frame in 23 more went to full detection); a larger region from the
  // coarse octave, as Detect (the squirrel's 1280x960 views in order: mean
  // 91 ms a frame from the finest octave against 40 ms).
  FeatureOptions options = FrameFeatureOptions(image.cols);
  const std::optional<int> coarse = CoarseOctave(image.cols);
  const int64_t base_pixels = static_cast<int64_t>(region.roi.area()) *
                              (options.first_octave < 0 ? 4 : 1);
  if (coarse && base_pixels > kMaxFinestRegionPixels)
    options.first_octave = *coarse;
  const FeatureSet features = FrameFeatures(image, options, region, &report);
  report.detections = MatchNearPrevious(features, camera, previous, &report);
  report.num_features = static_cast<int>(features.size());
  return report;
}

std::vector<Detection> Detector::MatchNearPrevious(
    const FeatureSet& features, const CameraIntrinsics& camera,
    const std::vector<Detection>& previous, DetectionReport* report) const {
  if (features.size() < 4) return {};
  // Matching near the previous poses' projections alone, without the index
  // search; every model must be found so, strongly and near where it was.
  const auto t0 = Clock::now();
  GuidedMatchingOptions near = options_.guided;
  near.radius_px = options_.tracking.radius_px;
  const TrackingOptions& tracking = options_.tracking;
  std::vector<Detection> found;
  for (const Detection& prior : previous) {
    const ObjectModel& model = models_.at(prior.model_index);
    const std::vector<GuidedMatch> matches =
        MatchGuidedByPose(model, row_offset_[prior.model_index], features, {},
                          prior.cam_from_object, camera, near);
    // RANSAC needs to look only for poses the tracking bar would keep.
    const int min_support = std::max(
        {options_.pose.min_inliers, tracking.min_inliers,
         static_cast<int>(std::ceil(tracking.min_inlier_ratio *
                                    static_cast<double>(matches.size())))});
    const PoseReport pose =
        VerifyPose(EstimateModelPose(model, features, matches, camera,
                                     options_.pose, min_support),
                   options_.pose);
    Detection det;
    det.model_index = prior.model_index;
    det.model_name = model.name;
    det.num_matches = det.num_gated = static_cast<int>(matches.size());
    det.guided = det.tracked = true;
    bool supported = false;
    if (pose.success) {
      SetPose(pose, features, matches, &det);
      det.confidence = Confidence(det);
      supported = SupportedPose(model, features, camera, &det);
    }
    if (!pose.success || !supported ||
        pose.num_inliers < tracking.min_inliers ||
        pose.mean_reproj_px > tracking.max_mean_reproj_error_px ||
        det.confidence < options_.min_confidence ||
        !WithinTrackingJump(prior.cam_from_object, pose.cam_from_object,
                            tracking)) {
      found.clear();
      break;
    }
    found.push_back(det);
  }
  report->timing_ms["track"] += Ms(t0);
  return found;
}

std::vector<std::vector<Detector::Match>> Detector::MatchToModels(
    const DescriptorMatrix& descriptors,
    std::vector<NearestTwo>* nearest) const {
  std::vector<std::vector<Match>> per_model(models_.size());
  nearest->clear();
  if (descriptors.rows() == 0) return per_model;
  std::vector<DescriptorMatch> matches;
  if (models_.size() > 1 &&
      options_.ratio_test == DetectorOptions::RatioTest::kPerObject) {
    // Eight nearest: enough to find, for most queries, each nearby model's
    // nearest descriptor of a second point (with four, the rows of other
    // objects crowd out a weak copy's in a catalog of 30: docs/
    // experiments.md, 2026-12-22, "the default solver").
    constexpr int k = 8;
    const std::vector<std::pair<float, int>> knn =
        index_->SearchKnn(descriptors, k);
    *nearest = NearestTwoOfKnn(knn, k);
    matches = DistinctiveMatchesPerGroup(
        knn, k, row_point_, row_model_, options_.max_ratio, options_.max_ratio);
  } else {
    *nearest = index_->Search(descriptors);
    matches = DistinctiveMatches(*nearest, row_point_, options_.max_ratio);
  }
  for (const DescriptorMatch& m : matches) {
    const auto [model, view] = row_owner_[m.row];
    per_model[model].push_back({m.query, view});
  }
  return per_model;
}

namespace {

// A model box [lo, hi] projected by a pose (empty when a corner is behind
// the camera).
Box2<double> ProjectedBox(
    const std::pair<Eigen::Vector3d, Eigen::Vector3d>& extent,
    const Rigid3d& cam_from_object, const CameraIntrinsics& camera) {
  Box2<double> box;
  for (const Eigen::Vector3d& c : BoxCorners(extent.first, extent.second)) {
    const Eigen::Vector3d in_cam = cam_from_object * c;
    if (!(in_cam.z() > 0)) return Box2<double>();
    const Eigen::Vector2d px = camera.Project(in_cam);
    box.Extend(px.x(), px.y());
  }
  return box;
}

// Intersection over union of two boxes (0 when either is empty).
double BoxOverlap(const Box2<double>& a, const Box2<double>& b) {
  if (a.empty() || b.empty()) return 0;
  const double w = std::min(a.x1, b.x1) - std::max(a.x0, b.x0);
  const double h = std::min(a.y1, b.y1) - std::max(a.y0, b.y0);
  if (!(w > 0 && h > 0)) return 0;
  const double inter = w * h;
  return inter / (a.width() * a.height() + b.width() * b.height() - inter);
}

// Whether a keypoint at `p` is one of d's inliers (within 1.5 px: the
// coarse and the fine search extract them apart).
bool IsInlierOf(const Detection& d, const Eigen::Vector2f& p) {
  return std::any_of(
      d.inlier_pixels.begin(), d.inlier_pixels.end(),
      [&](const Eigen::Vector2f& q) { return (p - q).squaredNorm() <= 2.25f; });
}

// How many of b's inlier keypoints are inliers of a.
int SharedInliers(const Detection& a, const Detection& b) {
  int n = 0;
  for (const Eigen::Vector2f& p : b.inlier_pixels) n += IsInlierOf(a, p);
  return n;
}

}  // namespace

std::vector<int> Detector::ResolveObjectConflicts(
    const FrameSearch& search, const CameraIntrinsics& camera,
    std::vector<Detection>* detections,
    std::vector<Box2<double>>* ambiguous) const {
  std::vector<Detection>& dets = *detections;
  if (models_.size() < 2 || dets.size() < 2) return {};
  const size_t n = dets.size();
  std::vector<Box2<double>> boxes;
  for (const Detection& d : dets)
    boxes.push_back(
        ProjectedBox(model_extent_[d.model_index], d.cam_from_object, camera));
  // Two detections of different models are one object seen twice when
  // their projected model boxes overlap or they share inliers.
  auto conflict = [&](size_t i, size_t j) {
    if (dets[i].model_index == dets[j].model_index) return false;
    if (BoxOverlap(boxes[i], boxes[j]) >= options_.max_box_overlap) return true;
    const size_t smaller =
        std::min(dets[i].inlier_pixels.size(), dets[j].inlier_pixels.size());
    return smaller > 0 && std::max(SharedInliers(dets[i], dets[j]),
                                   SharedInliers(dets[j], dets[i])) >=
                              options_.max_shared_inliers * smaller;
  };
  // Conflicting pairs, the strongest (most inliers together) first; of
  // each pair still kept, the one the frame's descriptors clearly favour
  // where both poses predict the object's surface is kept (alike objects
  // share a label; the right one also explains its other faces). Neither
  // when the votes are close: the object could be either.
  std::vector<std::pair<size_t, size_t>> pairs;
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j)
      if (conflict(i, j)) pairs.emplace_back(i, j);
  std::stable_sort(pairs.begin(), pairs.end(), [&](auto a, auto b) {
    return dets[a.first].num_inliers + dets[a.second].num_inliers >
           dets[b.first].num_inliers + dets[b.second].num_inliers;
  });
  std::vector<bool> keep(n, true);
  std::vector<int> losers;
  for (const auto& [i, j] : pairs) {
    if (!keep[i] || !keep[j]) continue;
    const PoseVotes votes =
        VoteBetweenPoses(models_[dets[i].model_index], dets[i].cam_from_object,
                         models_[dets[j].model_index], dets[j].cam_from_object,
                         search.features, camera, options_.guided);
    dets[i].exclusive_support = votes.a;
    dets[j].exclusive_support = votes.b;
    const bool i_wins =
        votes.a >= options_.min_vote_ratio * votes.b && votes.a > votes.b;
    const bool j_wins =
        votes.b >= options_.min_vote_ratio * votes.a && votes.b > votes.a;
    if (!j_wins) {
      keep[j] = false;
      losers.push_back(dets[j].model_index);
    }
    if (!i_wins) {
      keep[i] = false;
      losers.push_back(dets[i].model_index);
      if (!j_wins && ambiguous) {
        ambiguous->push_back(boxes[i]);
        ambiguous->push_back(boxes[j]);
      }
    }
  }
  std::vector<Detection> kept;
  for (size_t i = 0; i < n; ++i)
    if (keep[i]) kept.push_back(std::move(dets[i]));
  dets = std::move(kept);
  std::sort(losers.begin(), losers.end());
  losers.erase(std::unique(losers.begin(), losers.end()), losers.end());
  return losers;
}

void Detector::ChallengeByAlikeModels(const FrameSearch& search,
                                      const CameraIntrinsics& camera,
                                      DetectionReport* report) const {
  const std::vector<Detection>& dets = report->detections;
  std::vector<Box2<double>> boxes;
  for (const Detection& d : dets)
    boxes.push_back(
        ProjectedBox(model_extent_[d.model_index], d.cam_from_object, camera));
  DetectionReport challengers;
  for (size_t i = 0; i < dets.size(); ++i) {
    const Detection& d = dets[i];
    const Box2<double> box = boxes[i].Grown(0.1);
    for (size_t k = 0; k < models_.size(); ++k) {
      if (static_cast<int>(k) == d.model_index) continue;
      bool seen = false;
      for (size_t o = 0; o < dets.size() && !seen; ++o)
        seen = dets[o].model_index == static_cast<int>(k) &&
               BoxOverlap(boxes[o], box) >= options_.max_box_overlap;
      if (seen) continue;
      std::vector<Match> inside;
      int shared = 0;
      for (const Match& m : search.per_model[k]) {
        const Keypoint& kp = search.features.keypoints[m.keypoint];
        if (!box.Contains(kp.x, kp.y)) continue;
        inside.push_back(m);
        shared += IsInlierOf(d, Eigen::Vector2f(kp.x, kp.y));
      }
      if (shared < MinMatches() ||
          shared < options_.max_shared_inliers * d.num_inliers)
        continue;
      DetectModel(static_cast<int>(k), search.features, search.nearest, inside,
                  camera, &challengers);
    }
  }
  for (const auto& [stage, ms] : challengers.timing_ms)
    report->timing_ms[stage] += ms;
  for (Detection& c : challengers.detections)
    report->detections.push_back(std::move(c));
}

void Detector::SearchAgainAfterConflicts(
    const FrameSearch& search, const CameraIntrinsics& camera,
    const std::vector<int>& losers, const std::vector<Box2<double>>& ambiguous,
    DetectionReport* report) const {
  // A model that lost its detection to another model's may still be
  // elsewhere in the frame (its twin stands beside it): searched again
  // without the matches inside the boxes of the frame's detections.
  std::vector<Box2<double>> taken;
  for (const Box2<double>& b : ambiguous) taken.push_back(b.Grown(0.1));
  for (const Detection& d : report->detections)
    taken.push_back(
        ProjectedBox(model_extent_[d.model_index], d.cam_from_object, camera)
            .Grown(0.1));
  DetectionReport again;
  for (const int k : losers) {
    std::vector<Match> rest;
    for (const Match& m : search.per_model[k]) {
      const Keypoint& kp = search.features.keypoints[m.keypoint];
      if (std::none_of(taken.begin(), taken.end(), [&](const Box2<double>& b) {
            return b.Contains(kp.x, kp.y);
          }))
        rest.push_back(m);
    }
    DetectModel(k, search.features, search.nearest, rest, camera, &again);
  }
  for (const auto& [stage, ms] : again.timing_ms)
    report->timing_ms[stage] += ms;
  if (again.detections.empty()) return;
  for (Detection& d : again.detections)
    report->detections.push_back(std::move(d));
  // The new ones against the kept ones, once (no third search).
  ResolveObjectConflicts(search, camera, &report->detections);
}

bool Detector::SupportedPose(const ObjectModel& model,
                             const FeatureSet& features,
                             const CameraIntrinsics& camera,
                             Detection* det) const {
  std::vector<Eigen::Vector2d> predicted;
  for (const PredictedView& p :
       PredictViews(model, det->cam_from_object, camera, options_.guided))
    predicted.push_back(p.pixel);
  const SurfaceSupport support =
      MeasureSurfaceSupport(predicted, features.keypoints, camera.width,
                            camera.height, options_.support.cell_px);
  det->surface_support = support.Fraction();
  return IsSupported(support, options_.support);
}

int Detector::MinMatches() const {
  return options_.guided.enabled ? std::min(options_.pose.min_inliers,
                                            options_.guided.min_seed_inliers)
                                 : options_.pose.min_inliers;
}

Detector::InstancePose Detector::SolveInstance(
    int model_index, const FeatureSet& features,
    const std::vector<NearestTwo>& nearest, const std::vector<Match>& gated,
    const CameraIntrinsics& camera) const {
  const ObjectModel& model = models_[model_index];
  InstancePose out;
  out.used = gated;
  // One estimate for both verifications: the strict one, and the loose
  // seed of guided matching when that fails.
  auto t0 = Clock::now();
  const PoseReport estimate = EstimateModelPose(model, features, gated, camera,
                                                options_.pose, MinMatches());
  out.pose = VerifyPose(estimate, options_.pose);
  out.pose_ms = Ms(t0);
  if (out.pose.success || !options_.guided.enabled) return out;
  // Too few distinctive matches (occlusion, small object): a loose seed
  // pose from a few inliers, then matching near the projected model
  // points, then the full verification on those matches.
  t0 = Clock::now();
  const PoseReport seed = VerifyPose(estimate, SeedPoseOptions(options_));
  if (seed.success) {
    // A seed on a planar patch may be either of its two poses (the seed's
    // verification does not decide): match near each, and let the full
    // verification of the matches found decide. Both verified and apart
    // is still ambiguous: no detection.
    std::vector<Rigid3d> seeds = {seed.cam_from_object};
    if (seed.alternative_pose) seeds.push_back(*seed.alternative_pose);
    std::vector<InstancePose> verified;
    for (const Rigid3d& seed_pose : seeds) {
      std::vector<Match> near;
      for (const GuidedMatch& g :
           MatchGuidedByPose(model, row_offset_[model_index], features, nearest,
                             seed_pose, camera, options_.guided)) {
        near.push_back({g.keypoint, g.view});
      }
      if (static_cast<int>(near.size()) < options_.pose.min_inliers) continue;
      InstancePose candidate;
      candidate.pose = SolvePose(model, features, near, camera, options_.pose);
      candidate.used = std::move(near);
      candidate.guided = true;
      if (candidate.pose.success) verified.push_back(std::move(candidate));
    }
    if (verified.size() == 2 &&
        RotationAngleDeg(verified[0].pose.cam_from_object.rotation,
                         verified[1].pose.cam_from_object.rotation) >
            kSameGuidedPoseDeg) {
      out.pose.reason = "ambiguous: both planar seeds verified";
    } else if (!verified.empty()) {
      const InstancePose& best =
          *std::max_element(verified.begin(), verified.end(),
                            [](const InstancePose& a, const InstancePose& b) {
                              return a.pose.num_inliers < b.pose.num_inliers;
                            });
      out.pose = best.pose;
      out.used = best.used;
      out.guided = true;
    }
  }
  out.guided_ms = Ms(t0);
  return out;
}

void Detector::DetectModel(int model_index, const FeatureSet& features,
                           const std::vector<NearestTwo>& nearest,
                           std::vector<Match> remaining,
                           const CameraIntrinsics& camera,
                           DetectionReport* report) const {
  const ObjectModel& model = models_[model_index];
  const int min_matches = MinMatches();
  // Instances closer than half the object's size to an earlier one are
  // that one again (two copies cannot overlap in space), found from its
  // matches outside the earlier inliers' box: not reported, and not
  // counted against max_instances (at most that many such repeats).
  const double same_instance =
      0.5 * (model.bbox_max - model.bbox_min).cast<double>().norm();
  std::vector<Eigen::Vector3d> centres;
  int repeats = 0;
  for (int instance = 0; instance < options_.max_instances; ++instance) {
    if (static_cast<int>(remaining.size()) < min_matches) break;
    const std::vector<Match> matches = OneMatchPerPoint(model, remaining);
    Detection det;
    det.model_index = model_index;
    det.model_name = model.name;
    det.num_matches = static_cast<int>(matches.size());
    auto tg = Clock::now();
    const std::vector<Match> gated =
        GateMatches(model, features, matches, options_);
    det.num_gated = static_cast<int>(gated.size());
    report->timing_ms["gate"] += Ms(tg);
    if (det.num_gated < min_matches) break;

    const InstancePose found =
        SolveInstance(model_index, features, nearest, gated, camera);
    report->timing_ms["pose"] += found.pose_ms;
    report->timing_ms["guided"] += found.guided_ms;
    if (!found.pose.success) break;
    if (found.guided) {
      det.guided = true;
      det.num_matches = det.num_gated = static_cast<int>(found.used.size());
    }
    SetPose(found.pose, features, found.used, &det);
    det.confidence = Confidence(det);
    const bool supported = SupportedPose(model, features, camera, &det);
    const Eigen::Vector3d centre = det.cam_from_object.translation;
    const bool repeat = std::any_of(
        centres.begin(), centres.end(), [&](const Eigen::Vector3d& c) {
          return (c - centre).norm() < same_instance;
        });
    if (repeat) {
      --instance;
      if (++repeats > options_.max_instances) break;
    } else {
      centres.push_back(centre);
      // Below min_confidence, or predicting the object's surface where the
      // frame is blank: not reported, but its matches are set aside like a
      // reported instance's.
      if (det.confidence >= options_.min_confidence && supported)
        report->detections.push_back(det);
      if (instance + 1 == options_.max_instances) break;
    }
    remaining = OutsideInlierBox(remaining, found.used, found.pose, features);
  }
}

DetectionReport Detector::DetectImpl(const cv::Mat& image,
                                     const CameraIntrinsics& camera) const {
  DetectionReport report;
  if (image.empty()) return report;
  const std::optional<int> coarse =
      SearchesCoarseFirst() ? CoarseOctave(image.cols) : std::nullopt;
  FeatureOptions first = FrameFeatureOptions(image.cols);
  if (coarse) first.first_octave = *coarse;
  for (const char* stage : {"gate", "pose", "guided"})
    report.timing_ms[stage] = 0;
  FrameSearch search = Search(image, first, &report, "features", "match");
  for (size_t k = 0; k < models_.size(); ++k) {
    DetectModel(static_cast<int>(k), search.features, search.nearest,
                search.per_model[k], camera, &report);
  }
  if (coarse) {
    // The models the coarse search did not find, or found only by guided
    // matching (weak evidence: a seed pose on a few inliers), again from
    // the finest octave, as with coarse_first kOff.
    std::vector<bool> again(models_.size(), true);
    for (const Detection& d : report.detections)
      if (!d.guided) again[d.model_index] = false;
    if (std::find(again.begin(), again.end(), true) != again.end()) {
      std::vector<Detection> kept;
      for (const Detection& d : report.detections)
        if (!again[d.model_index]) kept.push_back(d);
      report.detections = kept;
      search = Search(image, FrameFeatureOptions(image.cols), &report,
                      "fine_features", "fine_match");
      for (size_t k = 0; k < models_.size(); ++k) {
        if (!again[k]) continue;
        DetectModel(static_cast<int>(k), search.features, search.nearest,
                    search.per_model[k], camera, &report);
      }
    }
  }
  report.num_features = static_cast<int>(search.features.size());
  if (models_.size() > 1) {
    const auto t0 = Clock::now();
    ChallengeByAlikeModels(search, camera, &report);
    std::vector<Box2<double>> ambiguous;
    const std::vector<int> losers =
        ResolveObjectConflicts(search, camera, &report.detections, &ambiguous);
    if (!losers.empty())
      SearchAgainAfterConflicts(search, camera, losers, ambiguous, &report);
    report.timing_ms["conflicts"] = Ms(t0);
  }
  std::sort(
      report.detections.begin(), report.detections.end(),
      [](const Detection& a, const Detection& b) { return a.score > b.score; });
  return report;
}

}  // namespace scm
