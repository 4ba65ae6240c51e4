#include "detector/pose.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <random>
#include <stdexcept>
#include <tuple>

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

struct RansacResult {
  Rigid3d pose;
  std::vector<int> inliers;
};

std::optional<RansacResult> OpenCvRansacUncached(
    const std::vector<cv::Point3d>& object_points,
    const std::vector<cv::Point2d>& image_points, const PinholeK& k,
    const PoseOptions& options, int flags, int iterations);

// Iterations that draw at least one all-inlier sample of `sample` points
// with probability `confidence` when `min_inliers` of `n` are inliers,
// at most `cap`.
int RequiredIterations(int n, int min_inliers, int sample, double confidence,
                       int cap) {
  if (n <= 0) return cap;
  const double w = std::min(1.0, static_cast<double>(min_inliers) / n);
  const double all_in = std::pow(w, sample);
  if (all_in >= 1.0) return 1;
  const double k = std::log(1.0 - confidence) / std::log(1.0 - all_in);
  if (!(k < cap)) return cap;
  return std::max(1, static_cast<int>(std::ceil(k)));
}

// OpenCV's PnP-RANSAC on ideal pixels.
std::optional<RansacResult> OpenCvRansac(
    const std::vector<cv::Point3d>& object_points,
    const std::vector<cv::Point2d>& image_points, const PinholeK& k,
    const PoseOptions& options) {
  int flags = cv::SOLVEPNP_AP3P;
  if (options.solver == PnpSolver::kP3p) flags = cv::SOLVEPNP_P3P;
  if (options.solver == PnpSolver::kEpnp) flags = cv::SOLVEPNP_EPNP;
  // OpenCV's RANSAC is deterministic (fixed seed), and the detector asks
  // twice for the same correspondences when the first pose fails its
  // verification (then a looser seed pose for guided matching): the last
  // call's answer is kept per thread and reused for identical inputs.
  using Key =
      std::tuple<int, int, double, double, double, double, double, double>;
  struct Last {
    Key key;
    std::vector<cv::Point3d> object_points;
    std::vector<cv::Point2d> image_points;
    std::optional<RansacResult> result;
    bool valid = false;
  };
  // A pose is accepted only with min_inliers inliers, so its inlier ratio
  // among these correspondences is at least min_inliers / n: that many
  // iterations draw an all-inlier sample of it with the asked confidence,
  // and more cannot find an acceptable pose that these would miss (with
  // few correspondences, as on frames without the object, 2,000 were
  // spent for nothing).
  const int sample = flags == cv::SOLVEPNP_EPNP ? 5 : 4;
  const int iterations = RequiredIterations(
      static_cast<int>(object_points.size()), options.min_inliers, sample,
      options.ransac_confidence, options.ransac_iterations);
  thread_local Last last;
  const Key key{flags,
                iterations,
                options.ransac_reproj_px,
                options.ransac_confidence,
                k.fx,
                k.fy,
                k.cx,
                k.cy};
  if (last.valid && last.key == key && last.object_points == object_points &&
      last.image_points == image_points) {
    return last.result;
  }
  last.valid = true;
  last.key = key;
  last.object_points = object_points;
  last.image_points = image_points;
  last.result = OpenCvRansacUncached(object_points, image_points, k, options,
                                     flags, iterations);
  return last.result;
}

std::optional<RansacResult> OpenCvRansacUncached(
    const std::vector<cv::Point3d>& object_points,
    const std::vector<cv::Point2d>& image_points, const PinholeK& k,
    const PoseOptions& options, int flags, int iterations) {
  cv::Mat rvec, tvec;
  RansacResult result;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(object_points, image_points, KMat(k), cv::noArray(),
                            rvec, tvec, false, iterations,
                            static_cast<float>(options.ransac_reproj_px),
                            options.ransac_confidence, result.inliers, flags);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok || rvec.empty() || tvec.empty()) return std::nullopt;
  rvec.convertTo(rvec, CV_64F);
  tvec.convertTo(tvec, CV_64F);
  result.pose = FromRvecTvec(rvec, tvec);
  return result;
}

// k distinct indices drawn by `pick` (k much smaller than its range).
void DrawDistinct(std::mt19937* rng, std::uniform_int_distribution<int>* pick,
                  int k, int* out) {
  for (int j = 0; j < k; ++j) {
    do {
      out[j] = (*pick)(*rng);
    } while (std::find(out, out + j, out[j]) != out + j);
  }
}

// RANSAC around Grunert's P3P on 3-point samples, seeded, every solution
// of a sample scored by its inliers among all correspondences, with the
// iteration count adapted to the best inlier ratio so far (and at most
// what an acceptable pose needs, as for OpenCV's loop).
std::optional<RansacResult> GrunertRansac(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k,
    const PoseOptions& options) {
  const int n = static_cast<int>(points.size());
  if (n < 3) return std::nullopt;
  std::vector<Eigen::Vector3d> bearings(n);
  for (int i = 0; i < n; ++i) {
    bearings[i] = Eigen::Vector3d((pixels[i].x() - k.cx) / k.fx,
                                  (pixels[i].y() - k.cy) / k.fy, 1.0)
                      .normalized();
  }
  const double max_err2 = options.ransac_reproj_px * options.ransac_reproj_px;
  auto count_inliers = [&](const Rigid3d& pose, std::vector<int>* inliers) {
    const Eigen::Matrix3d r = pose.RotationMatrix();
    int count = 0;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d c = r * points[i] + pose.translation;
      if (!(c.z() > 0)) continue;
      const double ex = k.fx * c.x() / c.z() + k.cx - pixels[i].x();
      const double ey = k.fy * c.y() / c.z() + k.cy - pixels[i].y();
      if (ex * ex + ey * ey <= max_err2) {
        ++count;
        if (inliers) inliers->push_back(i);
      }
    }
    return count;
  };
  const int cap =
      RequiredIterations(n, options.min_inliers, 3, options.ransac_confidence,
                         options.ransac_iterations);
  std::mt19937 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  int best_count = 0;
  Rigid3d best_pose;
  double needed = cap;
  for (int iter = 0; iter < needed && iter < cap; ++iter) {
    int s[3];
    DrawDistinct(&rng, &pick, 3, s);
    const Eigen::Vector3d sp[3] = {points[s[0]], points[s[1]], points[s[2]]};
    const Eigen::Vector3d sb[3] = {bearings[s[0]], bearings[s[1]],
                                   bearings[s[2]]};
    for (const Rigid3d& pose : SolveP3P(sp, sb)) {
      const int count = count_inliers(pose, nullptr);
      if (count <= best_count) continue;
      best_count = count;
      best_pose = pose;
      const double w = static_cast<double>(count) / n;
      const double miss = 1 - w * w * w;
      needed = miss <= 0
                   ? 0
                   : std::log(1 - options.ransac_confidence) / std::log(miss);
    }
  }
  if (best_count < 3) return std::nullopt;
  RansacResult result;
  result.pose = best_pose;
  count_inliers(best_pose, &result.inliers);
  return result;
}

// RANSAC around POSIT on 4-point samples, seeded, with the iteration count
// adapted to the best inlier ratio so far; the final pose is POSIT on all
// of the best sample's inliers.
std::optional<RansacResult> PositRansac(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k,
    const PoseOptions& options) {
  const int n = static_cast<int>(points.size());
  std::vector<Eigen::Vector2d> normalized(n);
  for (int i = 0; i < n; ++i) {
    normalized[i] = {(pixels[i].x() - k.cx) / k.fx,
                     (pixels[i].y() - k.cy) / k.fy};
  }
  auto count_inliers = [&](const Rigid3d& pose) {
    std::vector<int> inliers;
    for (int i = 0; i < n; ++i) {
      if (ReprojErrorPx(points[i], pixels[i], k, pose) <=
          options.ransac_reproj_px)
        inliers.push_back(i);
    }
    return inliers;
  };
  std::mt19937 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::optional<RansacResult> best;
  double needed = options.ransac_iterations;
  for (int iter = 0; iter < needed && iter < options.ransac_iterations;
       ++iter) {
    int s[4];
    DrawDistinct(&rng, &pick, 4, s);
    std::vector<Eigen::Vector3d> sp;
    std::vector<Eigen::Vector2d> sn;
    for (int j : s) {
      sp.push_back(points[j]);
      sn.push_back(normalized[j]);
    }
    const std::optional<Rigid3d> pose = Posit(sp, sn);
    if (!pose) continue;
    std::vector<int> inliers = count_inliers(*pose);
    if (best && inliers.size() <= best->inliers.size()) continue;
    best = RansacResult{*pose, std::move(inliers)};
    const double w = static_cast<double>(best->inliers.size()) / n;
    const double miss = 1 - std::pow(w, 4);
    if (miss <= 0) break;
    needed = std::log(1 - options.ransac_confidence) / std::log(miss);
  }
  if (!best || best->inliers.size() < 4) return std::nullopt;
  std::vector<Eigen::Vector3d> ip;
  std::vector<Eigen::Vector2d> in;
  for (int i : best->inliers) {
    ip.push_back(points[i]);
    in.push_back(normalized[i]);
  }
  if (const std::optional<Rigid3d> all = Posit(ip, in)) {
    std::vector<int> inliers = count_inliers(*all);
    if (inliers.size() >= best->inliers.size())
      best = RansacResult{*all, std::move(inliers)};
  }
  return best;
}

// The best-fitting plane of points that lie close to one (thickness below
// kMaxPlaneThickness of their extent), allowing a few points off it (at
// most kMaxOffPlane of them: RANSAC lets in a stray match or two);
// nullopt otherwise.
constexpr double kMaxPlaneThickness = 0.2;
constexpr double kMaxOffPlane = 0.15;

struct Plane {
  Eigen::Vector3d centroid;
  Eigen::Vector3d normal;
  std::vector<int> members;  // The points on it (indices of the input).
};

std::optional<Plane> FitPlaneIfNearlyPlanar(
    const std::vector<Eigen::Vector3d>& all_points) {
  if (all_points.size() < 4) return std::nullopt;
  std::vector<Eigen::Vector3d> points = all_points;
  std::vector<int> members(all_points.size());
  std::iota(members.begin(), members.end(), 0);
  const size_t keep_at_least = static_cast<size_t>(
      std::ceil((1 - kMaxOffPlane) * static_cast<double>(all_points.size())));
  for (;;) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : points) mean += p;
    mean /= static_cast<double>(points.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& p : points) cov += (p - mean) * (p - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    const Eigen::Vector3d ev = eig.eigenvalues().cwiseMax(0);  // Ascending.
    const Eigen::Vector3d normal = eig.eigenvectors().col(0);
    if (std::sqrt(ev[0]) < kMaxPlaneThickness * std::sqrt(ev[2]))
      return Plane{mean, normal, members};
    // Drop the point farthest from the plane, while few enough are gone.
    if (points.size() <= std::max<size_t>(4, keep_at_least))
      return std::nullopt;
    size_t worst = 0;
    double worst_d = -1;
    for (size_t i = 0; i < points.size(); ++i) {
      const double d = std::abs((points[i] - mean).dot(normal));
      if (d > worst_d) {
        worst_d = d;
        worst = i;
      }
    }
    points.erase(points.begin() + static_cast<std::ptrdiff_t>(worst));
    members.erase(members.begin() + static_cast<std::ptrdiff_t>(worst));
  }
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
  RequireOption(ransac_reproj_px > 0, s, "ransac_reproj_px", ransac_reproj_px,
                "> 0");
  RequireOption(ransac_iterations >= 1, s, "ransac_iterations",
                ransac_iterations, ">= 1");
  RequireOption(ransac_confidence > 0 && ransac_confidence < 1, s,
                "ransac_confidence", ransac_confidence, "in (0, 1)");
  RequireOption(inlier_reproj_px > 0, s, "inlier_reproj_px", inlier_reproj_px,
                "> 0");
  RequireOption(min_inliers >= 4, s, "min_inliers", min_inliers, ">= 4");
  RequireOption(min_inlier_ratio >= 0, s, "min_inlier_ratio", min_inlier_ratio,
                ">= 0");
  RequireOption(max_mean_reproj_px > 0, s, "max_mean_reproj_px",
                max_mean_reproj_px, "> 0");
  RequireOption(max_view_angle_deg > 0, s, "max_view_angle_deg",
                max_view_angle_deg, "> 0");
  RequireOption(robust_loss_px > 0, s, "robust_loss_px", robust_loss_px, "> 0");
  RequireOption(min_ambiguity_margin >= 0, s, "min_ambiguity_margin",
                min_ambiguity_margin, ">= 0");
  RequireOption(min_ambiguity_rms_ratio >= 1, s, "min_ambiguity_rms_ratio",
                min_ambiguity_rms_ratio, ">= 1");
  RequireOption(max_rotation_std_deg > 0, s, "max_rotation_std_deg",
                max_rotation_std_deg, "> 0");
}

PoseReport EstimateVerifiedPose(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels,
    const std::vector<Eigen::Vector3d>& view_directions,
    const CameraIntrinsics& camera, const PoseOptions& options) {
  options.Check();
  if (points.size() != pixels.size() ||
      (!view_directions.empty() && view_directions.size() != points.size())) {
    throw std::invalid_argument("EstimateVerifiedPose: inputs differ in size");
  }
  PoseReport report;
  report.inlier_mask.assign(points.size(), false);
  if (static_cast<int>(points.size()) < options.min_inliers) {
    report.reason = "too few correspondences";
    return report;
  }
  // Everything below works on ideal (undistorted) pixels.
  const PinholeK k{camera.fx, camera.fy, camera.cx, camera.cy};
  std::vector<Eigen::Vector2d> ideal(pixels);
  if (camera.HasDistortion()) {
    for (auto& p : ideal) p = camera.UndistortPixel(p);
  }
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> image_points;
  for (size_t i = 0; i < points.size(); ++i) {
    object_points.emplace_back(points[i].x(), points[i].y(), points[i].z());
    image_points.emplace_back(ideal[i].x(), ideal[i].y());
  }
  const std::optional<RansacResult> ransac =
      options.solver == PnpSolver::kPosit
          ? PositRansac(points, ideal, k, options)
      : options.solver == PnpSolver::kGrunert
          ? GrunertRansac(points, ideal, k, options)
          : OpenCvRansac(object_points, image_points, k, options);
  if (!ransac ||
      static_cast<int>(ransac->inliers.size()) < options.min_inliers) {
    report.reason = "RANSAC found no consensus";
    return report;
  }
  std::vector<cv::Point3d> in_obj;
  std::vector<cv::Point2d> in_img;
  std::vector<Eigen::Vector3d> in_points;
  for (int i : ransac->inliers) {
    in_obj.push_back(object_points[i]);
    in_img.push_back(image_points[i]);
    in_points.push_back(points[i]);
  }

  // Candidate poses: RANSAC's and, when the inliers lie near a plane, its
  // mirror image.
  std::vector<Rigid3d> candidates = {ransac->pose};
  const std::optional<Plane> plane = options.resolve_planar_ambiguity
                                         ? FitPlaneIfNearlyPlanar(in_points)
                                         : std::nullopt;
  if (plane) {
    // The mirror pose: the plane's normal reflected about the viewing ray
    // of its centroid, turning about the centroid (exact under weak
    // perspective; the refinement does the rest).
    const Rigid3d& p1 = ransac->pose;
    const Eigen::Vector3d c = p1 * plane->centroid;
    const Eigen::Vector3d v = c.normalized();
    const Eigen::Vector3d n = p1.rotation * plane->normal;
    const Eigen::Vector3d n2 = 2 * n.dot(v) * v - n;
    const Eigen::Quaterniond flip = Eigen::Quaterniond::FromTwoVectors(n, n2);
    candidates.push_back(Rigid3d(flip * p1.rotation,
                                 c - flip * (p1.rotation * plane->centroid)));
  }
  RefinementOptions refine_options;
  refine_options.loss_scale_px = options.robust_loss_px;
  // Two planar candidates are refined and compared on the RANSAC inliers
  // that lie on the plane alone: the other matches (outliers under both, or
  // a stray one RANSAC let in) must neither pull a candidate into the
  // other's basin nor decide between them. The winner is then refined on
  // every correspondence, as a single candidate is.
  const bool on_inliers = candidates.size() > 1;
  std::vector<Eigen::Vector3d> plane_points;
  std::vector<Eigen::Vector2d> plane_pixels;
  if (plane) {
    std::vector<cv::Point3d> plane_obj;
    std::vector<cv::Point2d> plane_img;
    for (int m : plane->members) {
      plane_points.push_back(in_points[m]);
      plane_pixels.push_back(ideal[ransac->inliers[m]]);
      plane_obj.push_back(in_obj[m]);
      plane_img.push_back(in_img[m]);
    }
    // Both planar solutions exactly (IPPE, Collins & Bartoli, IJCV 2014),
    // besides the reflection above: it is exact only under weak
    // perspective, and its refinement can miss the other basin.
    std::vector<cv::Mat> rvecs, tvecs;
    try {
      cv::solvePnPGeneric(plane_obj, plane_img, KMat(k), cv::noArray(), rvecs,
                          tvecs, false, cv::SOLVEPNP_IPPE);
    } catch (const cv::Exception&) {
      rvecs.clear();
    }
    for (size_t i = 0; i < rvecs.size() && i < tvecs.size(); ++i)
      candidates.push_back(FromRvecTvec(rvecs[i], tvecs[i]));
  }
  const std::vector<Eigen::Vector3d>& compare_points =
      on_inliers ? plane_points : points;
  const std::vector<Eigen::Vector2d>& compare_pixels =
      on_inliers ? plane_pixels : ideal;
  auto refine = [&](const std::vector<Eigen::Vector3d>& p3,
                    const std::vector<Eigen::Vector2d>& p2, Rigid3d* pose) {
    if (options.refinement == PoseRefinement::kCeres) {
      report.refinement_iterations +=
          RefinePoseCeres(p3, p2, k, refine_options, pose).iterations;
    } else if (options.refinement == PoseRefinement::kLm) {
      cv::Mat rvec, tvec;
      ToRvecTvec(*pose, &rvec, &tvec);
      try {
        cv::solvePnPRefineLM(in_obj, in_img, KMat(k), cv::noArray(), rvec,
                             tvec);
        *pose = FromRvecTvec(rvec, tvec);
      } catch (const cv::Exception&) {
        // Keep the unrefined pose.
      }
    }
  };
  std::vector<std::pair<double, Rigid3d>> refined;  // (cost, pose)
  for (Rigid3d pose : candidates) {
    refine(compare_points, compare_pixels, &pose);
    refined.emplace_back(
        RobustReprojectionCost(compare_points, compare_pixels, k, pose,
                               options.robust_loss_px),
        pose);
  }
  std::sort(refined.begin(), refined.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  report.cam_from_object = refined[0].second;
  report.cost = refined[0].first;
  for (size_t i = 1; i < refined.size(); ++i) {
    if (RotationAngleDeg(refined[i].second.rotation,
                         report.cam_from_object.rotation) > 2.0) {
      report.alternative_cost = refined[i].first;
      report.alternative_pose = refined[i].second;
      break;
    }
  }
  if (on_inliers && options.refinement == PoseRefinement::kCeres)
    refine(points, ideal, &report.cam_from_object);
  const Eigen::Vector3d centre = report.cam_from_object.SourceCentreOfTarget();

  // Inliers and error under the chosen pose.
  double err_sum = 0, view_sum = 0;
  bool in_front = true;
  for (size_t i = 0; i < points.size(); ++i) {
    const double e =
        ReprojErrorPx(points[i], ideal[i], k, report.cam_from_object);
    if (!(e <= options.inlier_reproj_px)) continue;
    if ((report.cam_from_object * points[i]).z() <= 0) in_front = false;
    report.inlier_mask[i] = true;
    ++report.num_inliers;
    err_sum += e;
    if (!view_directions.empty()) {
      view_sum +=
          AngleDeg(view_directions[i], (centre - points[i]).normalized());
    }
  }
  if (report.num_inliers < options.min_inliers) {
    report.reason = "too few inliers after refinement";
    return report;
  }
  {
    std::vector<Eigen::Vector3d> ip;
    std::vector<Eigen::Vector2d> ix;
    for (size_t i = 0; i < points.size(); ++i) {
      if (!report.inlier_mask[i]) continue;
      ip.push_back(points[i]);
      ix.push_back(ideal[i]);
    }
    const PoseUncertainty u =
        EstimatePoseUncertainty(ip, ix, k, report.cam_from_object);
    report.rotation_std_deg = u.valid ? u.rotation_deg : 180;
    report.translation_std_ratio = u.valid ? u.depth_ratio : 1;
  }
  // The alternative on the chosen pose's inliers.
  bool ambiguous_on_inliers = false;
  if (report.alternative_pose) {
    double chosen_sq = 0, alternative_sq = 0;
    for (size_t i = 0; i < points.size(); ++i) {
      if (!report.inlier_mask[i]) continue;
      const double e1 =
          ReprojErrorPx(points[i], ideal[i], k, report.cam_from_object);
      const double e2 =
          ReprojErrorPx(points[i], ideal[i], k, *report.alternative_pose);
      chosen_sq += e1 * e1;
      alternative_sq += std::isfinite(e2) ? e2 * e2 : 1e12;
    }
    ambiguous_on_inliers =
        alternative_sq <= options.min_ambiguity_rms_ratio *
                              options.min_ambiguity_rms_ratio * chosen_sq;
    report.alternative_rms_ratio =
        chosen_sq > 0 ? std::sqrt(alternative_sq / chosen_sq) : 0;
  }
  report.mean_reproj_px = err_sum / report.num_inliers;
  report.mean_view_angle_deg = view_sum / report.num_inliers;
  const double ratio = static_cast<double>(report.num_inliers) / points.size();
  if (!in_front) {
    report.reason = "inliers behind the camera";
  } else if ((report.alternative_cost > 0 &&
              report.alternative_cost - report.cost <
                  options.min_ambiguity_margin * report.num_inliers) ||
             ambiguous_on_inliers) {
    report.reason = "ambiguous: two poses explain the matches";
  } else if (report.rotation_std_deg > options.max_rotation_std_deg) {
    report.reason = "pose too uncertain";
  } else if (ratio < options.min_inlier_ratio) {
    report.reason = "inlier ratio too low";
  } else if (report.mean_reproj_px > options.max_mean_reproj_px) {
    report.reason = "reprojection error too high";
  } else if (!view_directions.empty() &&
             report.mean_view_angle_deg > options.max_view_angle_deg) {
    report.reason = "the camera is behind the matched surfaces";
  } else {
    report.success = true;
    // More inliers and a smaller error rank higher; 30 inliers at zero
    // error score 0.5.
    report.score =
        (report.num_inliers / (report.num_inliers + 30.0)) *
        (1.0 - report.mean_reproj_px / (2 * options.max_mean_reproj_px));
  }
  return report;
}

}  // namespace scm
