#include "detector/pose.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>

#include "common/options_check.h"
#include "detector/p3p.h"
#include "detector/pose_refine.h"
#include "detector/posit.h"

namespace scm {
namespace {

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

double ReprojErrorPx(const Eigen::Vector3d& point, const Eigen::Vector2d& pixel,
                     const PinholeK& k, const Rigid3d& pose) {
  const Eigen::Vector3d p = pose * point;
  if (!(p.z() > 1e-9)) return std::numeric_limits<double>::infinity();
  return std::hypot(k.fx * p.x() / p.z() + k.cx - pixel.x(),
                    k.fy * p.y() / p.z() + k.cy - pixel.y());
}

Rigid3d FromRvecTvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r_mat;
  cv::Rodrigues(rvec, r_mat);
  Eigen::Matrix3d r;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r(a, b) = r_mat.at<double>(a, b);
  return Rigid3d(r, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1),
                                    tvec.at<double>(2)));
}

void ToRvecTvec(const Rigid3d& pose, cv::Mat* rvec, cv::Mat* tvec) {
  const Eigen::Matrix3d r = pose.RotationMatrix();
  cv::Mat r_mat(3, 3, CV_64F);
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r_mat.at<double>(a, b) = r(a, b);
  cv::Rodrigues(r_mat, *rvec);
  *tvec = (cv::Mat_<double>(3, 1) << pose.translation.x(), pose.translation.y(),
           pose.translation.z());
}

cv::Mat KMat(const PinholeK& k) {
  return (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
}

using PoseRansacResult = RansacResult<Rigid3d>;

// OpenCV's PnP-RANSAC on ideal pixels (its loop and fixed seed), with the
// iteration count RequiredIterations gives.
std::optional<PoseRansacResult> OpenCvRansac(
    const std::vector<cv::Point3d>& object_points,
    const std::vector<cv::Point2d>& image_points, const PinholeK& k,
    const PoseOptions& options, int min_support) {
  int flags = cv::SOLVEPNP_AP3P;
  if (options.solver == PnpSolver::kP3p) flags = cv::SOLVEPNP_P3P;
  if (options.solver == PnpSolver::kEpnp) flags = cv::SOLVEPNP_EPNP;
  const int sample = flags == cv::SOLVEPNP_EPNP ? 5 : 4;
  PoseRansacResult result;
  result.stats.max_iterations = RequiredIterations(
      static_cast<int>(object_points.size()), min_support, sample,
      options.ransac.confidence, options.ransac.max_iterations);
  cv::Mat rvec, tvec;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(object_points, image_points, KMat(k), cv::noArray(),
                            rvec, tvec, false, result.stats.max_iterations,
                            static_cast<float>(options.ransac.max_error_px),
                            options.ransac.confidence, result.inliers, flags);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok || rvec.empty() || tvec.empty()) return std::nullopt;
  rvec.convertTo(rvec, CV_64F);
  tvec.convertTo(tvec, CV_64F);
  result.model = FromRvecTvec(rvec, tvec);
  result.stats.num_inliers = static_cast<int>(result.inliers.size());
  return result;
}

// Squared reprojection errors of every point under `pose` (infinite
// behind the camera).
void SquaredReprojErrors(const std::vector<Eigen::Vector3d>& points,
                         const std::vector<Eigen::Vector2d>& pixels,
                         const PinholeK& k, const Rigid3d& pose,
                         std::vector<double>* errors) {
  const Eigen::Matrix3d r = pose.RotationMatrix();
  errors->resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d c = r * points[i] + pose.translation;
    if (!(c.z() > 0)) {
      (*errors)[i] = std::numeric_limits<double>::infinity();
      continue;
    }
    const double ex = k.fx * c.x() / c.z() + k.cx - pixels[i].x();
    const double ey = k.fy * c.y() / c.z() + k.cy - pixels[i].y();
    (*errors)[i] = ex * ex + ey * ey;
  }
}

// Grunert's P3P on 3-point samples, every solution of a sample scored.
class GrunertEstimator {
 public:
  using Model = Rigid3d;
  static constexpr int kSampleSize = 3;

  GrunertEstimator(const std::vector<Eigen::Vector3d>& points,
                   const std::vector<Eigen::Vector2d>& pixels,
                   const PinholeK& k)
      : points_(points), pixels_(pixels), k_(k), bearings_(points.size()) {
    for (size_t i = 0; i < points.size(); ++i) {
      bearings_[i] = Eigen::Vector3d((pixels[i].x() - k.cx) / k.fx,
                                     (pixels[i].y() - k.cy) / k.fy, 1.0)
                         .normalized();
    }
  }
  int NumData() const { return static_cast<int>(points_.size()); }
  std::vector<Rigid3d> Estimate(const int* s) const {
    const Eigen::Vector3d sp[3] = {points_[s[0]], points_[s[1]], points_[s[2]]};
    const Eigen::Vector3d sb[3] = {bearings_[s[0]], bearings_[s[1]],
                                   bearings_[s[2]]};
    return SolveP3P(sp, sb);
  }
  void SquaredErrors(const Rigid3d& pose, std::vector<double>* errors) const {
    SquaredReprojErrors(points_, pixels_, k_, pose, errors);
  }
  std::optional<Rigid3d> Refit(const std::vector<int>&) const {
    return std::nullopt;
  }

 private:
  const std::vector<Eigen::Vector3d>& points_;
  const std::vector<Eigen::Vector2d>& pixels_;
  const PinholeK k_;
  std::vector<Eigen::Vector3d> bearings_;
};

// POSIT on 4-point samples; the final pose is POSIT on all of the best
// sample's inliers.
class PositEstimator {
 public:
  using Model = Rigid3d;
  static constexpr int kSampleSize = 4;

  PositEstimator(const std::vector<Eigen::Vector3d>& points,
                 const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k)
      : points_(points), pixels_(pixels), k_(k), normalized_(points.size()) {
    for (size_t i = 0; i < points.size(); ++i) {
      normalized_[i] = {(pixels[i].x() - k.cx) / k.fx,
                        (pixels[i].y() - k.cy) / k.fy};
    }
  }
  int NumData() const { return static_cast<int>(points_.size()); }
  std::vector<Rigid3d> Estimate(const int* s) const {
    return Solve(std::vector<int>(s, s + kSampleSize));
  }
  void SquaredErrors(const Rigid3d& pose, std::vector<double>* errors) const {
    SquaredReprojErrors(points_, pixels_, k_, pose, errors);
  }
  std::optional<Rigid3d> Refit(const std::vector<int>& inliers) const {
    const std::vector<Rigid3d> all = Solve(inliers);
    if (all.empty()) return std::nullopt;
    return all[0];
  }

 private:
  std::vector<Rigid3d> Solve(const std::vector<int>& rows) const {
    std::vector<Eigen::Vector3d> p;
    std::vector<Eigen::Vector2d> x;
    for (int i : rows) {
      p.push_back(points_[i]);
      x.push_back(normalized_[i]);
    }
    if (const std::optional<Rigid3d> pose = Posit(p, x)) return {*pose};
    return {};
  }

  const std::vector<Eigen::Vector3d>& points_;
  const std::vector<Eigen::Vector2d>& pixels_;
  const PinholeK k_;
  std::vector<Eigen::Vector2d> normalized_;
};

// The consensus pose of the correspondences with the chosen solver.
std::optional<PoseRansacResult> FindConsensus(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& ideal, const PinholeK& k,
    const PoseOptions& options, int min_support) {
  if (options.solver == PnpSolver::kGrunert) {
    return Ransac(GrunertEstimator(points, ideal, k), options.ransac,
                  min_support);
  }
  if (options.solver == PnpSolver::kPosit) {
    return Ransac(PositEstimator(points, ideal, k), options.ransac,
                  min_support);
  }
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> image_points;
  for (size_t i = 0; i < points.size(); ++i) {
    object_points.emplace_back(points[i].x(), points[i].y(), points[i].z());
    image_points.emplace_back(ideal[i].x(), ideal[i].y());
  }
  return OpenCvRansac(object_points, image_points, k, options, min_support);
}

// The best-fitting plane of points that lie close to one (thickness below
// kMaxPlaneThickness of their extent), allowing a few points off it (at
// most kMaxOffPlane of them: RANSAC lets in a stray match or two, and one
// such match beside a small patch is what picks a wrong pose);
// nullopt otherwise. `keypoint_of` gives each point's frame keypoint: the
// points of one keypoint (matched to several model points) go together.
// Points are dropped one keypoint at a time, the one whose removal thins
// the set most (not simply the farthest from the current plane: one far
// point tilts the fit, and the farthest from the tilted plane can be on
// the true one), until the set is thin, and then on while a drop thins it
// by kStrayThinning or more: a small patch and one far match form a thin
// set too, on the wrong plane.
constexpr double kMaxPlaneThickness = 0.2;
constexpr double kMaxOffPlane = 0.15;
constexpr double kStrayThinning = 0.5;

struct Plane {
  Eigen::Vector3d centroid;
  // Columns: the two in-plane axes (major first), then the normal.
  Eigen::Matrix3d axes;
  Eigen::Vector3d normal() const { return axes.col(2); }
  std::vector<int> members;  // The points on it (indices of the input).
};

// For each pixel, the index of its first occurrence: correspondences with
// equal pixels are one frame keypoint's.
std::vector<int> KeypointIndices(const std::vector<Eigen::Vector2d>& pixels) {
  std::map<std::pair<double, double>, int> first;
  std::vector<int> out;
  out.reserve(pixels.size());
  for (size_t i = 0; i < pixels.size(); ++i) {
    out.push_back(
        first.try_emplace({pixels[i].x(), pixels[i].y()}, static_cast<int>(i))
            .first->second);
  }
  return out;
}

// Running sums of a point set, for its centroid and scatter with or
// without a subset.
struct PointSums {
  double count = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();

  void Add(const Eigen::Vector3d& p, double sign) {
    count += sign;
    sum += sign * p;
    outer += sign * p * p.transpose();
  }
  Eigen::Vector3d Mean() const { return sum / count; }
  Eigen::Matrix3d Scatter() const {
    return outer - sum * sum.transpose() / count;
  }
};

// Smallest over largest scatter eigenvalue (0 for a plane, 1 for a ball).
double Thinness(const Eigen::Matrix3d& scatter) {
  const Eigen::Vector3d e = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(
                                scatter, Eigen::EigenvaluesOnly)
                                .eigenvalues()
                                .cwiseMax(0);
  return e[0] / std::max(e[2], 1e-300);
}

std::optional<Plane> FitPlaneIfNearlyPlanar(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<int>& keypoint_of) {
  const size_t n = points.size();
  if (n < 4) return std::nullopt;
  // Keypoint ids are indices of their first point (KeypointIndices).
  std::vector<PointSums> groups(n);
  PointSums kept;
  for (size_t i = 0; i < n; ++i) {
    groups[keypoint_of[i]].Add(points[i], 1);
    kept.Add(points[i], 1);
  }
  const double keep_at_least =
      std::max(4.0, std::ceil((1 - kMaxOffPlane) * static_cast<double>(n)));
  std::vector<bool> dropped(n, false);
  const double thin = kMaxPlaneThickness * kMaxPlaneThickness;
  // The keypoints worth trying to drop: the few farthest from the current
  // plane and from the centroid (a stray match is one or the other), so
  // that a drop costs a few eigen solves, not one per keypoint.
  constexpr size_t kTried = 4;
  std::vector<std::pair<double, int>> by_plane, by_centre;
  for (;;) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(kept.Scatter());
    const Eigen::Vector3d ev = eig.eigenvalues().cwiseMax(0);
    const double thinness = ev[0] / std::max(ev[2], 1e-300);
    const Eigen::Vector3d mean = kept.Mean();
    const Eigen::Vector3d normal = eig.eigenvectors().col(0);
    by_plane.clear();
    by_centre.clear();
    for (size_t i = 0; i < n; ++i) {
      const int g = keypoint_of[i];
      if (dropped[g] || kept.count - groups[g].count < keep_at_least) continue;
      by_plane.emplace_back(std::abs((points[i] - mean).dot(normal)), g);
      by_centre.emplace_back((points[i] - mean).squaredNorm(), g);
    }
    for (auto* list : {&by_plane, &by_centre}) {
      const size_t k = std::min(kTried, list->size());
      std::partial_sort(list->begin(), list->begin() + k, list->end(),
                        std::greater<>());
      list->resize(k);
    }
    // Of those, the keypoint whose removal thins the set most.
    int best = -1;
    double best_thinness = std::numeric_limits<double>::infinity();
    for (const auto* list : {&by_plane, &by_centre}) {
      for (const auto& [distance, g] : *list) {
        PointSums without = kept;
        without.outer -= groups[g].outer;
        without.sum -= groups[g].sum;
        without.count -= groups[g].count;
        const double t = Thinness(without.Scatter());
        if (t < best_thinness) {
          best_thinness = t;
          best = g;
        }
      }
    }
    const bool is_thin = thinness < thin;
    if (best < 0 ||
        (is_thin &&
         !(best_thinness < kStrayThinning * kStrayThinning * thinness))) {
      if (!is_thin) return std::nullopt;
      break;
    }
    dropped[best] = true;
    kept.outer -= groups[best].outer;
    kept.sum -= groups[best].sum;
    kept.count -= groups[best].count;
  }
  Plane plane;
  plane.centroid = kept.Mean();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(kept.Scatter());
  const Eigen::Vector3d normal = eig.eigenvectors().col(0);
  plane.axes.col(0) = eig.eigenvectors().col(2);
  plane.axes.col(1) = normal.cross(plane.axes.col(0)).normalized();
  plane.axes.col(2) = normal;
  for (size_t i = 0; i < n; ++i)
    if (!dropped[keypoint_of[i]]) plane.members.push_back(static_cast<int>(i));
  return plane;
}

// The candidate poses of a RANSAC consensus: its pose and, when the
// inliers lie near a plane, its mirror image and both exact planar
// solutions, with the on-plane inliers the candidates are compared on.
struct Candidates {
  std::vector<Rigid3d> poses;
  bool planar = false;
  std::vector<Eigen::Vector3d> plane_points;
  std::vector<Eigen::Vector2d> plane_pixels;
};

Candidates PoseCandidates(const PoseRansacResult& ransac,
                          const std::vector<Eigen::Vector3d>& points,
                          const std::vector<Eigen::Vector2d>& ideal,
                          const PinholeK& k, const PoseOptions& options) {
  Candidates out;
  out.poses = {ransac.model};
  std::vector<Eigen::Vector3d> in_points;
  std::vector<Eigen::Vector2d> in_pixels;
  for (int i : ransac.inliers) {
    in_points.push_back(points[i]);
    in_pixels.push_back(ideal[i]);
  }
  const std::optional<Plane> plane =
      options.resolve_planar_ambiguity
          ? FitPlaneIfNearlyPlanar(in_points, KeypointIndices(in_pixels))
          : std::nullopt;
  if (!plane) return out;
  out.planar = true;
  // The mirror pose: the plane's normal reflected about the viewing ray of
  // its centroid, turning about the centroid (exact under weak
  // perspective; the refinement does the rest).
  const Rigid3d& p1 = ransac.model;
  const Eigen::Vector3d c = p1 * plane->centroid;
  const Eigen::Vector3d v = c.normalized();
  const Eigen::Vector3d n = p1.rotation * plane->normal();
  const Eigen::Vector3d n2 = 2 * n.dot(v) * v - n;
  const Eigen::Quaterniond flip = Eigen::Quaterniond::FromTwoVectors(n, n2);
  out.poses.push_back(
      Rigid3d(flip * p1.rotation, c - flip * (p1.rotation * plane->centroid)));
  // Both planar solutions exactly (IPPE, Collins & Bartoli, IJCV 2014),
  // besides the reflection above: it is exact only under weak perspective,
  // and its refinement can miss the other basin. IPPE wants exactly
  // coplanar points (OpenCV returns no solution for reconstructed ones,
  // which are only nearly so), so it gets the members' coordinates in the
  // plane's frame, flattened: X_plane = axes^T (X - centroid), z = 0.
  std::vector<cv::Point3d> plane_obj;
  std::vector<cv::Point2d> plane_img;
  for (int m : plane->members) {
    const Eigen::Vector2d& x = ideal[ransac.inliers[m]];
    out.plane_points.push_back(in_points[m]);
    out.plane_pixels.push_back(x);
    const Eigen::Vector3d q =
        plane->axes.transpose() * (in_points[m] - plane->centroid);
    plane_obj.emplace_back(q.x(), q.y(), 0.0);
    plane_img.emplace_back(x.x(), x.y());
  }
  std::vector<cv::Mat> rvecs, tvecs;
  try {
    cv::solvePnPGeneric(plane_obj, plane_img, KMat(k), cv::noArray(), rvecs,
                        tvecs, false, cv::SOLVEPNP_IPPE);
  } catch (const cv::Exception&) {
    rvecs.clear();
  }
  // cam_from_plane (R_p, t_p) to cam_from_object: R = R_p axes^T,
  // t = t_p - R centroid.
  for (size_t i = 0; i < rvecs.size() && i < tvecs.size(); ++i) {
    const Rigid3d cam_from_plane = FromRvecTvec(rvecs[i], tvecs[i]);
    const Eigen::Matrix3d r =
        cam_from_plane.RotationMatrix() * plane->axes.transpose();
    out.poses.push_back(
        Rigid3d(r, cam_from_plane.translation - r * plane->centroid));
  }
  return out;
}

// Refines `pose` on (p3, p2) with the chosen refinement (LM: on the RANSAC
// inliers `lm_points`, `lm_pixels`); the Ceres iterations it took.
int RefineCandidate(const std::vector<Eigen::Vector3d>& p3,
                    const std::vector<Eigen::Vector2d>& p2,
                    const std::vector<cv::Point3d>& lm_points,
                    const std::vector<cv::Point2d>& lm_pixels,
                    const PinholeK& k, const PoseOptions& options,
                    Rigid3d* pose) {
  if (options.refinement == PoseRefinement::kCeres) {
    RefinementOptions refine_options;
    refine_options.loss_scale_px = options.robust_loss_px;
    return RefinePoseCeres(p3, p2, k, refine_options, pose).iterations;
  }
  if (options.refinement == PoseRefinement::kLm) {
    cv::Mat rvec, tvec;
    ToRvecTvec(*pose, &rvec, &tvec);
    try {
      cv::solvePnPRefineLM(lm_points, lm_pixels, KMat(k), cv::noArray(), rvec,
                           tvec);
      *pose = FromRvecTvec(rvec, tvec);
    } catch (const cv::Exception&) {
      // Keep the unrefined pose.
    }
  }
  return 0;
}

// Candidates closer than this (degrees) are one pose.
constexpr double kDistinctPoseDeg = 2.0;
// A keypoint with this share of the squared-error margin between the best
// planar candidate and another decides between them.
constexpr double kDecidingShare = 0.5;

// Every candidate refined and costed; the lowest-cost one, the first
// distinct alternative (more than kDistinctPoseDeg away) and their costs
// into `report`. Two planar candidates are refined and compared on the
// RANSAC inliers that lie on the plane alone: the other matches (outliers
// under both, or a stray one RANSAC let in) must neither pull a candidate
// into the other's basin nor decide between them; nor may the
// options.ambiguity_leave_out on-plane keypoints that favour the winner
// most (they are left out and the candidates compared again). The winner
// is then refined on every correspondence, as a single candidate is.
void ChooseCandidate(const Candidates& candidates,
                     const PoseRansacResult& ransac,
                     const std::vector<Eigen::Vector3d>& points,
                     const std::vector<Eigen::Vector2d>& ideal,
                     const PinholeK& k, const PoseOptions& options,
                     PoseReport* report) {
  std::vector<cv::Point3d> in_obj;
  std::vector<cv::Point2d> in_img;
  for (int i : ransac.inliers) {
    in_obj.emplace_back(points[i].x(), points[i].y(), points[i].z());
    in_img.emplace_back(ideal[i].x(), ideal[i].y());
  }
  const bool on_inliers = candidates.poses.size() > 1;
  std::vector<Eigen::Vector3d> compare_points =
      on_inliers ? candidates.plane_points : points;
  std::vector<Eigen::Vector2d> compare_pixels =
      on_inliers ? candidates.plane_pixels : ideal;
  // Candidates that start as one pose (the RANSAC pose and one of IPPE's,
  // typically) are refined once.
  std::vector<Rigid3d> starts;
  for (const Rigid3d& pose : candidates.poses) {
    bool seen = false;
    for (const Rigid3d& s : starts) {
      seen = seen ||
             (RotationAngleDeg(pose.rotation, s.rotation) < kDistinctPoseDeg &&
              (pose.translation - s.translation).norm() <
                  0.02 * s.translation.norm());
    }
    if (!seen) starts.push_back(pose);
  }
  auto refine_all = [&] {
    std::vector<std::pair<double, Rigid3d>> refined;  // (cost, pose)
    for (Rigid3d pose : starts) {
      report->refinement_iterations += RefineCandidate(
          compare_points, compare_pixels, in_obj, in_img, k, options, &pose);
      refined.emplace_back(
          RobustReprojectionCost(compare_points, compare_pixels, k, pose,
                                 options.robust_loss_px),
          pose);
    }
    std::sort(refined.begin(), refined.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    return refined;
  };
  std::vector<std::pair<double, Rigid3d>> refined = refine_all();
  // The planar decision must not rest on a few keypoints: leave out the
  // ones that favour the best candidate most over the others (refined or
  // not: a stray match can pull every candidate into one basin) and decide
  // again without them.
  for (int round = 0; on_inliers && round < options.ambiguity_leave_out;
       ++round) {
    const Rigid3d& best = refined[0].second;
    std::vector<Rigid3d> others;
    for (const auto& [cost, pose] : refined)
      if (RotationAngleDeg(pose.rotation, best.rotation) > kDistinctPoseDeg)
        others.push_back(pose);
    for (const Rigid3d& pose : candidates.poses)
      if (RotationAngleDeg(pose.rotation, best.rotation) > kDistinctPoseDeg)
        others.push_back(pose);
    if (others.empty()) break;
    std::map<std::pair<double, double>, std::vector<double>> gain;
    for (size_t i = 0; i < compare_points.size(); ++i) {
      const double e =
          ReprojErrorPx(compare_points[i], compare_pixels[i], k, best);
      auto& g = gain[{compare_pixels[i].x(), compare_pixels[i].y()}];
      g.resize(others.size(), 0.0);
      for (size_t o = 0; o < others.size(); ++o) {
        const double eo =
            ReprojErrorPx(compare_points[i], compare_pixels[i], k, others[o]);
        g[o] += std::min(eo * eo, 1e12) - std::min(e * e, 1e12);
      }
    }
    if (gain.size() <= 4) break;
    auto deciding = gain.end();
    double deciding_gain = 0;
    for (auto it = gain.begin(); it != gain.end(); ++it) {
      const double g = *std::max_element(it->second.begin(), it->second.end());
      if (g > deciding_gain) {
        deciding_gain = g;
        deciding = it;
      }
    }
    if (deciding == gain.end()) break;
    // Only when the decision rests on that keypoint: half or more of the
    // squared-error margin over some other candidate is its (so a large
    // planar face whose mirror pose is worse everywhere is decided once).
    bool rests_on_it = false;
    for (size_t o = 0; o < others.size(); ++o) {
      double total = 0;
      for (const auto& [pixel, g] : gain) total += g[o];
      if (total <= 0 || deciding->second[o] >= kDecidingShare * total)
        rests_on_it = true;
    }
    if (!rests_on_it) break;
    std::vector<Eigen::Vector3d> kept_points;
    std::vector<Eigen::Vector2d> kept_pixels;
    for (size_t i = 0; i < compare_points.size(); ++i) {
      if (std::make_pair(compare_pixels[i].x(), compare_pixels[i].y()) ==
          deciding->first)
        continue;
      kept_points.push_back(compare_points[i]);
      kept_pixels.push_back(compare_pixels[i]);
    }
    compare_points = std::move(kept_points);
    compare_pixels = std::move(kept_pixels);
    refined = refine_all();
  }
  report->cam_from_object = refined[0].second;
  report->cost = refined[0].first;
  for (size_t i = 1; i < refined.size(); ++i) {
    if (RotationAngleDeg(refined[i].second.rotation,
                         report->cam_from_object.rotation) > kDistinctPoseDeg) {
      report->alternative_cost = refined[i].first;
      report->alternative_pose = refined[i].second;
      break;
    }
  }
  if (on_inliers && options.refinement == PoseRefinement::kCeres) {
    report->refinement_iterations += RefineCandidate(
        points, ideal, in_obj, in_img, k, options, &report->cam_from_object);
  }
}

// The chosen pose's inliers (within options.inlier_reproj_error_px), their mean
// error and view angle, whether all are in front, the first-order
// uncertainty, and the alternative's RMS error ratio over them.
void MeasurePose(const std::vector<Eigen::Vector3d>& points,
                 const std::vector<Eigen::Vector2d>& ideal,
                 const std::vector<Eigen::Vector3d>& view_directions,
                 const PinholeK& k, const PoseOptions& options,
                 PoseReport* report) {
  const Rigid3d& pose = report->cam_from_object;
  const Eigen::Vector3d centre = pose.SourceCentreOfTarget();
  double err_sum = 0, view_sum = 0;
  std::vector<Eigen::Vector3d> ip;
  std::vector<Eigen::Vector2d> ix;
  for (size_t i = 0; i < points.size(); ++i) {
    const double e = ReprojErrorPx(points[i], ideal[i], k, pose);
    if (!(e <= options.inlier_reproj_error_px)) continue;
    if ((pose * points[i]).z() <= 0) report->inliers_in_front = false;
    report->inlier_mask[i] = true;
    ++report->num_inliers;
    err_sum += e;
    ip.push_back(points[i]);
    ix.push_back(ideal[i]);
    if (!view_directions.empty()) {
      view_sum +=
          AngleDeg(view_directions[i], (centre - points[i]).normalized());
    }
  }
  if (report->num_inliers == 0) return;
  report->mean_reproj_px = err_sum / report->num_inliers;
  report->mean_view_angle_deg = view_sum / report->num_inliers;
  const PoseUncertainty u = EstimatePoseUncertainty(ip, ix, k, pose);
  report->rotation_std_deg = u.valid ? u.rotation_deg : 180;
  report->translation_std_ratio = u.valid ? u.depth_ratio : 1;
  if (!report->alternative_pose) return;
  // Per frame keypoint (a keypoint matched to several views of a point
  // counts once), the squared errors under both poses.
  std::map<std::pair<double, double>, std::pair<double, double>> by_keypoint;
  for (size_t i = 0; i < ip.size(); ++i) {
    const double e1 = ReprojErrorPx(ip[i], ix[i], k, pose);
    const double e2 = ReprojErrorPx(ip[i], ix[i], k, *report->alternative_pose);
    auto& sq = by_keypoint[{ix[i].x(), ix[i].y()}];
    sq.first += e1 * e1;
    sq.second += std::isfinite(e2) ? e2 * e2 : 1e12;
  }
  // Leave out the keypoints that favour the chosen pose most: a decision
  // that rests on them alone is no decision (one stray match far from a
  // small planar patch can pick the wrong mirror pose).
  std::vector<std::pair<double, double>> sq;
  for (const auto& [pixel, errors] : by_keypoint) sq.push_back(errors);
  std::sort(sq.begin(), sq.end(), [](const auto& a, const auto& b) {
    return a.second - a.first > b.second - b.first;
  });
  const size_t skip = std::min<size_t>(
      static_cast<size_t>(options.ambiguity_leave_out), sq.size() / 2);
  double chosen_sq = 0, alternative_sq = 0;
  for (size_t i = skip; i < sq.size(); ++i) {
    chosen_sq += sq[i].first;
    alternative_sq += sq[i].second;
  }
  report->alternative_rms_ratio =
      chosen_sq > 0 ? std::sqrt(alternative_sq / chosen_sq) : 0;
}

}  // namespace

const char* ToString(PnpSolver solver) {
  switch (solver) {
    case PnpSolver::kAp3p:
      return "ap3p";
    case PnpSolver::kP3p:
      return "p3p";
    case PnpSolver::kEpnp:
      return "epnp";
    case PnpSolver::kPosit:
      return "posit";
    case PnpSolver::kGrunert:
      return "grunert";
  }
  return "?";
}

const char* ToString(PoseRefinement refinement) {
  switch (refinement) {
    case PoseRefinement::kCeres:
      return "ceres";
    case PoseRefinement::kLm:
      return "lm";
    case PoseRefinement::kNone:
      return "none";
  }
  return "?";
}

bool ParsePnpSolver(const std::string& name, PnpSolver* solver) {
  for (PnpSolver s : {PnpSolver::kAp3p, PnpSolver::kP3p, PnpSolver::kEpnp,
                      PnpSolver::kPosit, PnpSolver::kGrunert}) {
    if (name == ToString(s)) {
      *solver = s;
      return true;
    }
  }
  return false;
}

bool ParsePoseRefinement(const std::string& name, PoseRefinement* refinement) {
  for (PoseRefinement r :
       {PoseRefinement::kCeres, PoseRefinement::kLm, PoseRefinement::kNone}) {
    if (name == ToString(r)) {
      *refinement = r;
      return true;
    }
  }
  return false;
}

void PoseOptions::Check() const {
  const char* s = "pose";
  ransac.Check();
  RequireOption(inlier_reproj_error_px > 0, s, "inlier_reproj_error_px",
                inlier_reproj_error_px, "> 0");
  RequireOption(min_inliers >= 4, s, "min_inliers", min_inliers, ">= 4");
  RequireOption(min_inlier_ratio >= 0, s, "min_inlier_ratio", min_inlier_ratio,
                ">= 0");
  RequireOption(max_mean_reproj_error_px > 0, s, "max_mean_reproj_error_px",
                max_mean_reproj_error_px, "> 0");
  RequireOption(max_view_angle_deg > 0, s, "max_view_angle_deg",
                max_view_angle_deg, "> 0");
  RequireOption(robust_loss_px > 0, s, "robust_loss_px", robust_loss_px, "> 0");
  RequireOption(min_ambiguity_margin >= 0, s, "min_ambiguity_margin",
                min_ambiguity_margin, ">= 0");
  RequireOption(min_ambiguity_rms_ratio >= 1, s, "min_ambiguity_rms_ratio",
                min_ambiguity_rms_ratio, ">= 1");
  RequireOption(ambiguity_leave_out >= 0, s, "ambiguity_leave_out",
                ambiguity_leave_out, ">= 0");
  RequireOption(max_rotation_std_deg > 0, s, "max_rotation_std_deg",
                max_rotation_std_deg, "> 0");
}

PoseReport EstimatePose(const std::vector<Eigen::Vector3d>& points,
                        const std::vector<Eigen::Vector2d>& pixels,
                        const std::vector<Eigen::Vector3d>& view_directions,
                        const CameraIntrinsics& camera,
                        const PoseOptions& options, int min_support) {
  options.Check();
  if (points.size() != pixels.size() ||
      (!view_directions.empty() && view_directions.size() != points.size())) {
    throw std::invalid_argument("EstimatePose: inputs differ in size");
  }
  PoseReport report;
  report.num_correspondences = static_cast<int>(points.size());
  report.inlier_mask.assign(points.size(), false);
  if (report.num_correspondences < min_support) {
    report.reason = "too few correspondences";
    return report;
  }
  // Everything below works on ideal (undistorted) pixels.
  const PinholeK k{camera.fx, camera.fy, camera.cx, camera.cy};
  std::vector<Eigen::Vector2d> ideal(pixels);
  if (camera.HasDistortion()) {
    for (auto& p : ideal) p = camera.UndistortPixel(p);
  }
  const std::optional<PoseRansacResult> ransac =
      FindConsensus(points, ideal, k, options, min_support);
  if (ransac) report.num_ransac_inliers = ransac->stats.num_inliers;
  if (report.num_ransac_inliers < min_support) {
    report.reason = "RANSAC found no consensus";
    return report;
  }
  ChooseCandidate(PoseCandidates(*ransac, points, ideal, k, options), *ransac,
                  points, ideal, k, options, &report);
  MeasurePose(points, ideal, view_directions, k, options, &report);
  return report;
}

PoseReport VerifyPose(PoseReport report, const PoseOptions& options) {
  options.Check();
  report.success = false;
  report.score = 0;
  if (report.num_correspondences < options.min_inliers) {
    report.reason = "too few correspondences";
    return report;
  }
  if (report.num_ransac_inliers < options.min_inliers) {
    report.reason = "RANSAC found no consensus";
    return report;
  }
  if (report.num_inliers < options.min_inliers) {
    report.reason = "too few inliers after refinement";
    return report;
  }
  const double ratio =
      static_cast<double>(report.num_inliers) / report.num_correspondences;
  const bool ambiguous =
      options.reject_ambiguous &&
      ((report.alternative_cost > 0 &&
        report.alternative_cost - report.cost <
            options.min_ambiguity_margin * report.num_inliers) ||
       (report.alternative_pose &&
        report.alternative_rms_ratio <= options.min_ambiguity_rms_ratio));
  report.reason.clear();
  if (!report.inliers_in_front) {
    report.reason = "inliers behind the camera";
  } else if (ambiguous) {
    report.reason = "ambiguous: two poses explain the matches";
  } else if (report.rotation_std_deg > options.max_rotation_std_deg) {
    report.reason = "pose too uncertain";
  } else if (ratio < options.min_inlier_ratio) {
    report.reason = "inlier ratio too low";
  } else if (report.mean_reproj_px > options.max_mean_reproj_error_px) {
    report.reason = "reprojection error too high";
  } else if (report.mean_view_angle_deg > options.max_view_angle_deg) {
    // Without view directions the mean angle is 0.
    report.reason = "the camera is behind the matched surfaces";
  } else {
    report.success = true;
    // More inliers and a smaller error rank higher; 30 inliers at zero
    // error score 0.5.
    report.score =
        (report.num_inliers / (report.num_inliers + 30.0)) *
        (1.0 - report.mean_reproj_px / (2 * options.max_mean_reproj_error_px));
  }
  return report;
}

PoseReport EstimateVerifiedPose(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels,
    const std::vector<Eigen::Vector3d>& view_directions,
    const CameraIntrinsics& camera, const PoseOptions& options) {
  return VerifyPose(EstimatePose(points, pixels, view_directions, camera,
                                 options, options.min_inliers),
                    options);
}

}  // namespace scm
