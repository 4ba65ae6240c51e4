#include "detector/stereo.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include <Eigen/LU>
#include <opencv2/video/tracking.hpp>

#include "common/options_check.h"
#include "detector/guided_matching.h"
#include "detector/pose_refine.h"
#include "detector/ransac.h"

namespace scm {

void StereoOptions::Check() const {
  const char* s = "StereoOptions";
  RequireOption(mm_per_unit > 0 && std::isfinite(mm_per_unit), s, "mm_per_unit",
                mm_per_unit, "> 0");
  RequireOption(epipolar_px > 0, s, "epipolar_px", epipolar_px, "> 0");
  RequireOption(depth_range > 1, s, "depth_range", depth_range, "> 1");
  RequireOption(max_ratio > 0 && max_ratio <= 1, s, "max_ratio", max_ratio,
                "in (0, 1]");
  RequireOption(max_distance > 0, s, "max_distance", max_distance, "> 0");
  RequireOption(patch_window_px >= 5 && patch_window_px <= 101, s,
                "patch_window_px", patch_window_px, "in [5, 101]");
  RequireOption(patch_levels >= 0 && patch_levels <= 6, s, "patch_levels",
                patch_levels, "in [0, 6]");
  RequireOption(max_back_px > 0, s, "max_back_px", max_back_px, "> 0");
  RequireOption(pixel_sigma > 0, s, "pixel_sigma", pixel_sigma, "> 0");
  RequireOption(model_sigma_mm >= 0, s, "model_sigma_mm", model_sigma_mm,
                ">= 0");
  RequireOption(inlier_sigma > 0, s, "inlier_sigma", inlier_sigma, "> 0");
  RequireOption(min_points >= 3, s, "min_points", min_points, ">= 3");
  RequireOption(ransac_iterations >= 1, s, "ransac_iterations",
                ransac_iterations, ">= 1");
  RequireOption(max_iterations >= 1, s, "max_iterations", max_iterations,
                ">= 1");
  RequireOption(roi_margin_px >= 0, s, "roi_margin_px", roi_margin_px, ">= 0");
  guided.Check();
  RequireOption(pixel_scale > 0, s, "pixel_scale", pixel_scale, "> 0");
}

namespace {

// The midpoint of the shortest segment between the two pixels' rays, in
// the left camera's frame; false when the rays are parallel or the point
// is behind either camera.
bool Midpoint(const StereoCalibration& rig, const Eigen::Vector2d& left,
              const Eigen::Vector2d& right, Eigen::Vector3d* point) {
  const Eigen::Matrix3d rt = rig.right_from_left.RotationMatrix().transpose();
  const Eigen::Vector3d a = rig.left.Unproject(left).normalized();
  const Eigen::Vector3d b = (rt * rig.right.Unproject(right)).normalized();
  const Eigen::Vector3d c = -(rt * rig.right_from_left.translation);
  // Minimise |s a - (c + u b)|^2 over s and u.
  const double ab = a.dot(b), ac = a.dot(c), bc = b.dot(c);
  const double denom = 1 - ab * ab;
  if (!(denom > 1e-12)) return false;
  const double s = (ac - ab * bc) / denom;
  const double u = (ab * ac - bc) / denom;
  if (!(s > 0 && u > 0)) return false;
  *point = 0.5 * (s * a + c + u * b);
  return point->allFinite();
}

PinholeK KOf(const CameraIntrinsics& c) { return {c.fx, c.fy, c.cx, c.cy}; }

Eigen::Vector2d Ideal(const CameraIntrinsics& c, const Eigen::Vector2d& px) {
  return c.HasDistortion() ? c.UndistortPixel(px) : px;
}

int SquaredDistance(const uint8_t* a, const uint8_t* b) {
  int sum = 0;
  for (int i = 0; i < 128; ++i) {
    const int d = static_cast<int>(a[i]) - static_cast<int>(b[i]);
    sum += d * d;
  }
  return sum;
}

// Distance of p from the segment q0-q1.
double SegmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& q0,
                       const Eigen::Vector2d& q1) {
  const Eigen::Vector2d d = q1 - q0;
  const double len2 = d.squaredNorm();
  const double t =
      len2 > 0 ? std::clamp((p - q0).dot(d) / len2, 0.0, 1.0) : 0.0;
  return (q0 + t * d - p).norm();
}

// An inlier of the detection found in the right frame.
struct RightMatch {
  int inlier = 0;     // Index among the detection's inliers.
  int keypoint = -1;  // Right keypoint (-1: found by its patch alone).
  int distance = 0;   // Squared descriptor distance.
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // Right, as detected.
};

// Where each inlier can lie in the right frame: its epipolar segment (ideal
// pixels) over the depths searched, and where the pose puts it (as
// detected); valid false where the segment is behind the right camera.
struct EpipolarSegment {
  bool valid = false;
  Eigen::Vector2d q0, q1;
  Eigen::Vector2d predicted;
};

std::vector<EpipolarSegment> EpipolarSegments(const ObjectModel& model,
                                              const Detection& detection,
                                              const StereoCalibration& rig,
                                              const StereoOptions& options) {
  const size_t n =
      std::min(detection.inlier_pixels.size(), detection.inlier_views.size());
  std::vector<EpipolarSegment> segments(n);
  for (size_t i = 0; i < n; ++i) {
    const int v = detection.inlier_views[i];
    if (v < 0 || v >= static_cast<int>(model.views.size())) continue;
    const Eigen::Vector3d x =
        detection.cam_from_object *
        model.points[model.views[v].point_index].cast<double>() *
        options.mm_per_unit;
    if (!(x.z() > 0)) continue;
    const Eigen::Vector3d ray =
        rig.left.Unproject(detection.inlier_pixels[i].cast<double>());
    const Eigen::Vector3d e0 =
        rig.right_from_left * (ray * (x.z() / options.depth_range));
    const Eigen::Vector3d e1 =
        rig.right_from_left * (ray * (x.z() * options.depth_range));
    const Eigen::Vector3d on_ray = rig.right_from_left * (ray * x.z());
    if (!(e0.z() > 0) || !(e1.z() > 0) || !(on_ray.z() > 0)) continue;
    segments[i] = {true, rig.right.ProjectIdeal(e0), rig.right.ProjectIdeal(e1),
                   rig.right.Project(on_ray)};
  }
  return segments;
}

// Each inlier's nearest right keypoint along its epipolar segment, by its
// descriptor; a keypoint claimed by several inliers goes to the nearest.
std::vector<RightMatch> MatchAlongEpipolarLines(
    const ObjectModel& model, const Detection& detection,
    const std::vector<EpipolarSegment>& segments, const FeatureSet& right,
    const std::vector<Eigen::Vector2d>& right_ideal,
    const StereoOptions& options) {
  std::vector<RightMatch> matches;
  const double max_d2 = options.max_distance * options.max_distance;
  const double ratio2 = options.max_ratio * options.max_ratio;
  const size_t n = segments.size();
  for (size_t i = 0; i < n; ++i) {
    if (!segments[i].valid) continue;
    const int v = detection.inlier_views[i];
    const Eigen::Vector2d& q0 = segments[i].q0;
    const Eigen::Vector2d& q1 = segments[i].q1;
    const Eigen::Vector2d lo = q0.cwiseMin(q1).array() - options.epipolar_px;
    const Eigen::Vector2d hi = q0.cwiseMax(q1).array() + options.epipolar_px;
    // The inlier's own descriptor (the right view is nearly the same
    // view), else the model's it matched.
    const uint8_t* descriptor =
        detection.inlier_descriptors.rows() == static_cast<Eigen::Index>(n)
            ? detection.inlier_descriptors.row(i).data()
            : model.descriptors.row(v).data();
    int best = std::numeric_limits<int>::max(), second = best, best_k = -1;
    for (size_t k = 0; k < right_ideal.size(); ++k) {
      const Eigen::Vector2d& p = right_ideal[k];
      if (p.x() < lo.x() || p.y() < lo.y() || p.x() > hi.x() || p.y() > hi.y())
        continue;
      if (SegmentDistance(p, q0, q1) > options.epipolar_px) continue;
      const int d =
          SquaredDistance(descriptor, right.descriptors.row(k).data());
      if (d < best) {
        second = best;
        best = d;
        best_k = static_cast<int>(k);
      } else if (d < second) {
        second = d;
      }
    }
    if (best_k < 0 || best > max_d2) continue;
    if (second != std::numeric_limits<int>::max() && best > ratio2 * second)
      continue;
    matches.push_back({static_cast<int>(i), best_k, best,
                       Eigen::Vector2d(right.keypoints[best_k].x,
                                       right.keypoints[best_k].y)});
  }
  // One inlier per right keypoint: the nearest descriptor keeps it.
  std::sort(matches.begin(), matches.end(), [](const auto& a, const auto& b) {
    return a.keypoint != b.keypoint ? a.keypoint < b.keypoint
                                    : a.distance < b.distance;
  });
  std::vector<RightMatch> unique;
  for (const RightMatch& m : matches)
    if (unique.empty() || unique.back().keypoint != m.keypoint)
      unique.push_back(m);
  return unique;
}

// Patch matching for the inliers without a descriptor match: each one's
// patch followed from the left frame into the right (pyramidal
// Lucas-Kanade) from where the pose puts it, and back; kept when it
// returns within max_back_px and lands on its epipolar segment. The
// descriptor matches are kept as they are.
std::vector<RightMatch> MatchPatches(
    const Detection& detection, const std::vector<EpipolarSegment>& segments,
    const std::vector<RightMatch>& by_descriptor, const StereoFrames& frames,
    const StereoCalibration& rig, const StereoOptions& options) {
  std::vector<int> start(segments.size(), -1);  // Descriptor match.
  for (size_t m = 0; m < by_descriptor.size(); ++m)
    start[by_descriptor[m].inlier] = static_cast<int>(m);
  std::vector<cv::Point2f> from, to;
  std::vector<int> inlier;
  const float edge = 2;
  for (size_t i = 0; i < segments.size(); ++i) {
    if (!segments[i].valid || start[i] >= 0) continue;
    const Eigen::Vector2d guess = segments[i].predicted;
    if (!(guess.x() >= edge && guess.y() >= edge &&
          guess.x() <= frames.right.cols - 1 - edge &&
          guess.y() <= frames.right.rows - 1 - edge))
      continue;
    from.emplace_back(detection.inlier_pixels[i].x(),
                      detection.inlier_pixels[i].y());
    to.emplace_back(static_cast<float>(guess.x()),
                    static_cast<float>(guess.y()));
    inlier.push_back(static_cast<int>(i));
  }
  std::vector<RightMatch> matches;
  std::vector<char> found(segments.size(), 0);
  if (!from.empty()) {
    const cv::Size window(options.patch_window_px, options.patch_window_px);
    const cv::TermCriteria stop(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                30, 0.01);
    std::vector<uchar> ok, ok_back;
    std::vector<float> err;
    cv::calcOpticalFlowPyrLK(frames.left, frames.right, from, to, ok, err,
                             window, options.patch_levels, stop,
                             cv::OPTFLOW_USE_INITIAL_FLOW);
    std::vector<cv::Point2f> back = from;
    cv::calcOpticalFlowPyrLK(frames.right, frames.left, to, back, ok_back, err,
                             window, options.patch_levels, stop,
                             cv::OPTFLOW_USE_INITIAL_FLOW);
    for (size_t j = 0; j < from.size(); ++j) {
      if (!ok[j] || !ok_back[j]) continue;
      if (!(std::hypot(back[j].x - from[j].x, back[j].y - from[j].y) <=
            options.max_back_px))
        continue;
      const Eigen::Vector2d px(to[j].x, to[j].y);
      const EpipolarSegment& s = segments[inlier[j]];
      if (!(SegmentDistance(Ideal(rig.right, px), s.q0, s.q1) <=
            options.epipolar_px))
        continue;
      matches.push_back({inlier[j], -1, 0, px});
      found[inlier[j]] = 1;
    }
  }
  for (const RightMatch& m : by_descriptor)
    if (!found[m.inlier]) matches.push_back(m);
  return matches;
}

// Rigid fits of model points (mm) to triangulated ones, residuals in
// standard deviations of each triangulated point's uncertainty.
struct RigidFitEstimator {
  using Model = Rigid3d;
  static constexpr int kSampleSize = 3;

  const std::vector<Eigen::Vector3d>& source;  // Model points, mm.
  const std::vector<Eigen::Vector3d>& target;  // Triangulated, mm.
  const std::vector<Eigen::Matrix3d>& information;

  int NumData() const { return static_cast<int>(source.size()); }

  std::optional<Rigid3d> Fit(const std::vector<int>& indices) const {
    std::vector<Eigen::Vector3d> src, dst;
    for (int i : indices) {
      src.push_back(source[i]);
      dst.push_back(target[i]);
    }
    const std::optional<Sim3d> sim =
        EstimateSim3dUmeyama(src, dst, /*estimate_scale=*/false);
    if (!sim) return std::nullopt;
    return Rigid3d(sim->rotation, sim->translation);
  }

  std::vector<Model> Estimate(const int* sample) const {
    std::optional<Rigid3d> fit = Fit({sample[0], sample[1], sample[2]});
    if (!fit) return {};
    return {*fit};
  }

  void SquaredErrors(const Model& model, std::vector<double>* errors) const {
    errors->resize(source.size());
    for (size_t i = 0; i < source.size(); ++i) {
      const Eigen::Vector3d r = target[i] - model * source[i];
      (*errors)[i] = r.dot(information[i] * r);
    }
  }

  std::optional<Model> Refit(const std::vector<int>& inliers) const {
    return Fit(inliers);
  }
};

}  // namespace

TriangulatedPoint TriangulateStereo(const StereoCalibration& rig,
                                    const Eigen::Vector2d& left_pixel,
                                    const Eigen::Vector2d& right_pixel,
                                    double pixel_sigma) {
  TriangulatedPoint t;
  if (!Midpoint(rig, left_pixel, right_pixel, &t.point)) return t;
  // First-order propagation of the four pixel coordinates' noise.
  const double h = 0.25;
  Eigen::Matrix<double, 3, 4> j;
  for (int c = 0; c < 4; ++c) {
    Eigen::Vector2d l = left_pixel, r = right_pixel;
    Eigen::Vector2d& moved = c < 2 ? l : r;
    moved[c % 2] += h;
    Eigen::Vector3d plus, minus;
    if (!Midpoint(rig, l, r, &plus)) return t;
    moved[c % 2] -= 2 * h;
    if (!Midpoint(rig, l, r, &minus)) return t;
    j.col(c) = (plus - minus) / (2 * h);
  }
  t.covariance = pixel_sigma * pixel_sigma * j * j.transpose();
  const Eigen::Vector3d a = t.point.normalized();
  const double along = a.dot(t.covariance * a);
  t.sigma_along_mm = std::sqrt(std::max(0.0, along));
  t.sigma_across_mm =
      std::sqrt(std::max(0.0, (t.covariance.trace() - along) / 2));
  t.ok = t.covariance.allFinite();
  return t;
}

cv::Rect RightSearchRegion(const ObjectModel& model, const Detection& detection,
                           const StereoCalibration& rig,
                           const StereoOptions& options) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (int v : detection.inlier_views) {
    if (v < 0 || v >= static_cast<int>(model.views.size())) continue;
    const Eigen::Vector3d x =
        detection.cam_from_object *
        model.points[model.views[v].point_index].cast<double>() *
        options.mm_per_unit;
    for (double k : {1 / options.depth_range, 1.0, options.depth_range}) {
      const Eigen::Vector3d p = rig.right_from_left * (x * k);
      if (!(p.z() > 0)) continue;
      const Eigen::Vector2d q = rig.right.Project(p);
      if (!q.allFinite()) continue;
      x0 = std::min(x0, q.x());
      y0 = std::min(y0, q.y());
      x1 = std::max(x1, q.x());
      y1 = std::max(y1, q.y());
    }
  }
  if (x1 < x0) return {};
  const double m = options.roi_margin_px;
  const cv::Rect2d box(x0 - m, y0 - m, x1 - x0 + 2 * m, y1 - y0 + 2 * m);
  const cv::Rect2d frame(0, 0, rig.right.width, rig.right.height);
  const cv::Rect2d clipped = box & frame;
  if (clipped.width < 1 || clipped.height < 1) return {};
  return cv::Rect(static_cast<int>(std::floor(clipped.x)),
                  static_cast<int>(std::floor(clipped.y)),
                  static_cast<int>(std::ceil(clipped.width)),
                  static_cast<int>(std::ceil(clipped.height))) &
         cv::Rect(0, 0, rig.right.width, rig.right.height);
}

StereoReport RefineWithStereo(const ObjectModel& model,
                              const Detection& detection,
                              const StereoFrames& frames,
                              const StereoCalibration& rig,
                              const StereoOptions& options) {
  options.Check();
  StereoReport report;
  report.cam_from_object = detection.cam_from_object;
  const double mm = options.mm_per_unit;

  const std::vector<EpipolarSegment> segments =
      EpipolarSegments(model, detection, rig, options);
  std::vector<RightMatch> matches;
  if (frames.right_features) {
    const FeatureSet& right = *frames.right_features;
    std::vector<Eigen::Vector2d> right_ideal;
    right_ideal.reserve(right.size());
    for (const Keypoint& k : right.keypoints)
      right_ideal.push_back(Ideal(rig.right, Eigen::Vector2d(k.x, k.y)));
    matches = MatchAlongEpipolarLines(model, detection, segments, right,
                                      right_ideal, options);
  }
  if (!frames.left.empty() && !frames.right.empty())
    matches = MatchPatches(detection, segments, matches, frames, rig, options);

  // Triangulated pairs and the model points they measure (mm).
  std::vector<Eigen::Vector3d> source, target;
  std::vector<Eigen::Matrix3d> information;
  std::vector<const RightMatch*> used;
  const Eigen::Matrix3d model_noise = options.model_sigma_mm *
                                      options.model_sigma_mm *
                                      Eigen::Matrix3d::Identity();
  for (const RightMatch& m : matches) {
    const TriangulatedPoint t =
        TriangulateStereo(rig, detection.inlier_pixels[m.inlier].cast<double>(),
                          m.pixel, options.pixel_sigma);
    if (!t.ok) continue;
    const Eigen::Matrix3d cov = t.covariance + model_noise;
    if (!(std::abs(cov.determinant()) > 0)) continue;
    const int v = detection.inlier_views[m.inlier];
    source.push_back(model.points[model.views[v].point_index].cast<double>() *
                     mm);
    target.push_back(t.point);
    information.push_back(cov.inverse());
    used.push_back(&m);
  }
  report.num_matches = static_cast<int>(source.size());
  if (report.num_matches < options.min_points) return report;

  RansacOptions ransac;
  ransac.max_error_px = options.inlier_sigma;  // Standard deviations here.
  ransac.max_iterations = options.ransac_iterations;
  const RigidFitEstimator estimator{source, target, information};
  const auto fit = Ransac(estimator, ransac, options.min_points);
  if (!fit || static_cast<int>(fit->inliers.size()) < options.min_points)
    return report;
  report.num_inliers = static_cast<int>(fit->inliers.size());

  // Both images' reprojection errors, from the 3D fit (model units).
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  const size_t n =
      std::min(detection.inlier_pixels.size(), detection.inlier_views.size());
  std::vector<int> point_of_inlier(n, -1);
  for (size_t i = 0; i < n; ++i) {
    const int v = detection.inlier_views[i];
    if (v < 0 || v >= static_cast<int>(model.views.size())) continue;
    point_of_inlier[i] = static_cast<int>(points.size());
    points.push_back(model.points[model.views[v].point_index].cast<double>());
    pixels.push_back(
        Ideal(rig.left, detection.inlier_pixels[i].cast<double>()));
  }
  SecondViewObservations second;
  second.second_from_first = Rigid3d(rig.right_from_left.rotation,
                                     rig.right_from_left.translation / mm);
  second.k = KOf(rig.right);
  std::vector<char> in_right(model.views.size(), 0);
  for (int i : fit->inliers) {
    second.points.push_back(points[point_of_inlier[used[i]->inlier]]);
    second.pixels.push_back(Ideal(rig.right, used[i]->pixel));
    in_right[detection.inlier_views[used[i]->inlier]] = 1;
  }
  Rigid3d pose(fit->model.rotation, fit->model.translation / mm);
  RefinementOptions refine;
  refine.max_iterations = options.max_iterations;
  if (!RefinePoseStereoCeres(points, pixels, KOf(rig.left), second, refine,
                             &pose)
           .usable)
    return report;
  // The right frame's own view of the object: the model points the pose
  // puts facing the right camera, matched near where it puts them (guided
  // matching; they include parts the left frame's occluders hide), join
  // the refinement.
  if (frames.right_features && options.guided.enabled) {
    const std::vector<GuidedMatch> guided = MatchGuidedByPose(
        model, 0, *frames.right_features, {}, second.second_from_first * pose,
        rig.right, options.guided);
    const size_t before = second.points.size();
    for (const GuidedMatch& g : guided) {
      // Alone in the radius, a keypoint passes the local ratio test
      // whatever its descriptor: it must be near the model's too.
      if (in_right[g.view] ||
          SquaredDistance(
              model.descriptors.row(g.view).data(),
              frames.right_features->descriptors.row(g.keypoint).data()) >
              options.max_distance * options.max_distance)
        continue;
      const Keypoint& k = frames.right_features->keypoints[g.keypoint];
      second.points.push_back(
          model.points[model.views[g.view].point_index].cast<double>());
      second.pixels.push_back(Ideal(rig.right, Eigen::Vector2d(k.x, k.y)));
      // Located by the right frame's keypoint alone: as well as its scale
      // allows (the triangulated pairs' are 1 pixel).
      second.sigma_px.resize(second.points.size() - 1, 1.0);
      second.sigma_px.push_back(std::max(1.0, k.scale / options.pixel_scale));
    }
    report.num_guided = static_cast<int>(second.points.size() - before);
    if (report.num_guided > 0) {
      Rigid3d again = pose;
      if (RefinePoseStereoCeres(points, pixels, KOf(rig.left), second, refine,
                                &again)
              .usable)
        pose = again;
    }
  }

  double left_sq = 0, right_sq = 0, mm_sq = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d x = pose * points[i];
    if (x.z() > 0)
      left_sq += (rig.left.ProjectIdeal(x) - pixels[i]).squaredNorm();
  }
  for (size_t j = 0; j < second.points.size(); ++j) {
    const Eigen::Vector3d x =
        second.second_from_first * (pose * second.points[j]);
    if (x.z() > 0)
      right_sq += (rig.right.ProjectIdeal(x) - second.pixels[j]).squaredNorm();
  }
  for (int i : fit->inliers) {
    const Eigen::Vector3d r =
        target[i] - Rigid3d(pose.rotation, pose.translation * mm) * source[i];
    mm_sq += r.squaredNorm();
  }
  const double left_rms =
      std::sqrt(left_sq / std::max<size_t>(1, points.size()));
  // The left image's inliers must still fit (the right frame's matches do
  // not override what the detection verified).
  if (left_rms > std::max(2.0, 2 * detection.mean_reproj_px + 1)) return report;
  report.refined = true;
  report.cam_from_object = pose;
  report.reproj_left_px = left_rms;
  report.reproj_right_px =
      std::sqrt(right_sq / std::max<size_t>(1, second.points.size()));
  report.rms_mm = std::sqrt(mm_sq / fit->inliers.size());
  return report;
}

}  // namespace scm
