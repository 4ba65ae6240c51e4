#include "detector/pose.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>

namespace scm {
namespace {

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

}  // namespace

void PoseOptions::Check() const {
  if (!(ransac_reproj_px > 0) || ransac_iterations < 1 ||
      !(ransac_confidence > 0) || !(ransac_confidence < 1) ||
      !(inlier_reproj_px > 0) || min_inliers < 4 || !(min_inlier_ratio >= 0) ||
      !(max_mean_reproj_px > 0) || !(max_view_angle_deg > 0)) {
    throw std::invalid_argument("pose: option out of range");
  }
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
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> image_points;
  for (size_t i = 0; i < points.size(); ++i) {
    object_points.emplace_back(points[i].x(), points[i].y(), points[i].z());
    image_points.emplace_back(pixels[i].x(), pixels[i].y());
  }
  const cv::Mat k = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0,
                     camera.fy, camera.cy, 0, 0, 1);
  cv::Mat dist(5, 1, CV_64F);
  for (int i = 0; i < 5; ++i) dist.at<double>(i) = camera.distortion[i];
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(
        object_points, image_points, k, dist, rvec, tvec, false,
        options.ransac_iterations, static_cast<float>(options.ransac_reproj_px),
        options.ransac_confidence, inliers, cv::SOLVEPNP_AP3P);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok || static_cast<int>(inliers.size()) < options.min_inliers) {
    report.reason = "RANSAC found no consensus";
    return report;
  }
  std::vector<cv::Point3d> in_obj;
  std::vector<cv::Point2d> in_img;
  for (int i : inliers) {
    in_obj.push_back(object_points[i]);
    in_img.push_back(image_points[i]);
  }
  try {
    cv::solvePnPRefineLM(in_obj, in_img, k, dist, rvec, tvec);
  } catch (const cv::Exception&) {
    // Keep the RANSAC pose.
  }
  cv::Mat r_mat;
  cv::Rodrigues(rvec, r_mat);
  Eigen::Matrix3d r;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r(a, b) = r_mat.at<double>(a, b);
  report.cam_from_object =
      Rigid3d(r, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1),
                                 tvec.at<double>(2)));
  const Eigen::Vector3d centre = report.cam_from_object.SourceCentreOfTarget();

  // Inliers and error under the refined pose.
  std::vector<cv::Point2d> projected;
  cv::projectPoints(object_points, rvec, tvec, k, dist, projected);
  double err_sum = 0, view_sum = 0;
  bool in_front = true;
  for (size_t i = 0; i < points.size(); ++i) {
    const double e = std::hypot(projected[i].x - image_points[i].x,
                                projected[i].y - image_points[i].y);
    if (e > options.inlier_reproj_px) continue;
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
  report.mean_reproj_px = err_sum / report.num_inliers;
  report.mean_view_angle_deg = view_sum / report.num_inliers;
  const double ratio = static_cast<double>(report.num_inliers) / points.size();
  if (!in_front) {
    report.reason = "inliers behind the camera";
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
