#include "detector/detector.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include <opencv2/calib3d.hpp>

#include "common/image_io.h"

namespace scm {
namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point since) {
  return std::chrono::duration<double, std::milli>(Clock::now() - since)
      .count();
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

struct Match {
  int keypoint = 0;
  int view = 0;  // Row within the model's views.
};

}  // namespace

void PoseOptions::Check() const {
  if (!(ransac_reproj_px > 0) || ransac_iterations < 1 ||
      !(ransac_confidence > 0) || !(ransac_confidence < 1) ||
      !(inlier_reproj_px > 0) || min_inliers < 4 || !(min_inlier_ratio >= 0) ||
      !(max_mean_reproj_px > 0) || !(max_view_angle_deg > 0)) {
    throw std::invalid_argument("pose: option out of range");
  }
}

void DetectorOptions::Check() const {
  index.Check();
  gating.Check();
  pose.Check();
  if (!(max_ratio > 0 && max_ratio <= 1))
    throw std::invalid_argument("detector: bad max_ratio");
}

Detector::Detector(std::vector<ObjectModel> models,
                   const DetectorOptions& options)
    : models_(std::move(models)), options_(options) {
  options_.Check();
  if (models_.empty()) throw std::invalid_argument("detector: no models");
  feature_options_ = models_[0].feature_options;
  Eigen::Index rows = 0;
  for (const ObjectModel& m : models_) {
    if (m.feature_options != feature_options_) {
      throw std::invalid_argument(
          "models '" + models_[0].name + "' and '" + m.name +
          "' were built with different feature options; load models "
          "built with the same options together");
    }
    rows += m.descriptors.rows();
  }
  all_descriptors_.resize(rows, 128);
  Eigen::Index at = 0;
  for (size_t k = 0; k < models_.size(); ++k) {
    const ObjectModel& m = models_[k];
    all_descriptors_.middleRows(at, m.descriptors.rows()) = m.descriptors;
    at += m.descriptors.rows();
    for (int v = 0; v < static_cast<int>(m.views.size()); ++v) {
      row_owner_.emplace_back(static_cast<int>(k), v);
    }
  }
  index_ = MakeDescriptorIndex(all_descriptors_, options_.index);
}

DetectionReport Detector::Detect(const cv::Mat& image,
                                 const CameraIntrinsics& camera) const {
  DetectionReport report;
  auto t0 = Clock::now();
  if (image.empty()) return report;
  FeatureSet features;
  try {
    features = ExtractFeatures(image, feature_options_);
  } catch (const std::invalid_argument&) {
    return report;  // An unusable layout is an empty frame.
  }
  report.num_features = static_cast<int>(features.size());
  report.timing_ms["features"] = Ms(t0);
  if (features.size() < 4) return report;

  t0 = Clock::now();
  const std::vector<NearestTwo> nn = index_->Search(features.descriptors);
  const float ratio2 =
      static_cast<float>(options_.max_ratio * options_.max_ratio);
  std::vector<std::vector<Match>> per_model(models_.size());
  for (size_t q = 0; q < nn.size(); ++q) {
    const NearestTwo& r = nn[q];
    if (r.first < 0) continue;
    const auto [model, view] = row_owner_[r.first];
    // Two representatives of the same point are no ambiguity.
    bool same_point = false;
    if (r.second >= 0) {
      const auto [m2, v2] = row_owner_[r.second];
      same_point = m2 == model && models_[model].views[v2].point_index ==
                                      models_[model].views[view].point_index;
    }
    if (!same_point && r.first_d2 >= ratio2 * r.second_d2) continue;
    per_model[model].push_back({static_cast<int>(q), view});
  }
  report.timing_ms["match"] = Ms(t0);

  double gate_ms = 0, pose_ms = 0;
  for (size_t k = 0; k < models_.size(); ++k) {
    const ObjectModel& model = models_[k];
    std::vector<Match>& matches = per_model[k];
    if (static_cast<int>(matches.size()) < options_.pose.min_inliers) continue;
    // A 3D point matched by several keypoints: keep the first (best-ranked
    // keypoint), so RANSAC sees each point once.
    {
      std::vector<bool> seen(model.points.size(), false);
      std::vector<Match> unique;
      for (const Match& m : matches) {
        const uint32_t p = model.views[m.view].point_index;
        if (seen[p]) continue;
        seen[p] = true;
        unique.push_back(m);
      }
      matches.swap(unique);
    }
    Detection det;
    det.model_index = static_cast<int>(k);
    det.model_name = model.name;
    det.num_matches = static_cast<int>(matches.size());

    // View-vector gating around the most-voted training camera.
    auto tg = Clock::now();
    std::vector<GatingInput> gating_input;
    for (const Match& m : matches) {
      gating_input.push_back(
          {model.views[m.view].direction, model.views[m.view].camera_index});
    }
    std::vector<Match> gated;
    for (int i :
         GateByViewVectors(gating_input, static_cast<int>(model.cameras.size()),
                           options_.gating)) {
      gated.push_back(matches[i]);
    }
    det.num_gated = static_cast<int>(gated.size());
    gate_ms += Ms(tg);
    if (det.num_gated < options_.pose.min_inliers) continue;

    // PnP-RANSAC (AP3P minimal samples; OpenCV seeds its RANSAC with a
    // fixed state, so results are reproducible), then Levenberg-Marquardt
    // refinement on the inliers.
    auto tp = Clock::now();
    std::vector<cv::Point3f> object_points;
    std::vector<cv::Point2f> image_points;
    for (const Match& m : gated) {
      const Eigen::Vector3f& p = model.points[model.views[m.view].point_index];
      object_points.emplace_back(p.x(), p.y(), p.z());
      const Keypoint& kp = features.keypoints[m.keypoint];
      image_points.emplace_back(kp.x, kp.y);
    }
    const cv::Mat k_mat = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0,
                           camera.fy, camera.cy, 0, 0, 1);
    cv::Mat dist(5, 1, CV_64F);
    for (int i = 0; i < 5; ++i) dist.at<double>(i) = camera.distortion[i];
    cv::Mat rvec, tvec;
    std::vector<int> inliers;
    bool ok = false;
    try {
      ok = cv::solvePnPRansac(
          object_points, image_points, k_mat, dist, rvec, tvec, false,
          options_.pose.ransac_iterations,
          static_cast<float>(options_.pose.ransac_reproj_px),
          options_.pose.ransac_confidence, inliers, cv::SOLVEPNP_AP3P);
    } catch (const cv::Exception&) {
      ok = false;
    }
    if (!ok || static_cast<int>(inliers.size()) < options_.pose.min_inliers) {
      pose_ms += Ms(tp);
      continue;
    }
    std::vector<cv::Point3f> in_obj;
    std::vector<cv::Point2f> in_img;
    for (int i : inliers) {
      in_obj.push_back(object_points[i]);
      in_img.push_back(image_points[i]);
    }
    try {
      cv::solvePnPRefineLM(in_obj, in_img, k_mat, dist, rvec, tvec);
    } catch (const cv::Exception&) {
    }
    // Inliers and error under the refined pose.
    std::vector<cv::Point2f> projected;
    cv::projectPoints(object_points, rvec, tvec, k_mat, dist, projected);
    cv::Mat r_mat;
    cv::Rodrigues(rvec, r_mat);
    Eigen::Matrix3d r;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) r(a, b) = r_mat.at<double>(a, b);
    const Eigen::Vector3d t(tvec.at<double>(0), tvec.at<double>(1),
                            tvec.at<double>(2));
    const Rigid3d cam_from_object(r, t);
    const Eigen::Vector3d centre = cam_from_object.SourceCentreOfTarget();
    int n_in = 0;
    double err_sum = 0, view_angle_sum = 0;
    bool in_front = true;
    for (size_t i = 0; i < gated.size(); ++i) {
      const double e = std::hypot(projected[i].x - image_points[i].x,
                                  projected[i].y - image_points[i].y);
      if (e > options_.pose.inlier_reproj_px) continue;
      const Eigen::Vector3d p = object_points[i].x * Eigen::Vector3d::UnitX() +
                                object_points[i].y * Eigen::Vector3d::UnitY() +
                                object_points[i].z * Eigen::Vector3d::UnitZ();
      if ((cam_from_object * p).z() <= 0) in_front = false;
      ++n_in;
      err_sum += e;
      view_angle_sum +=
          AngleDeg(model.views[gated[i].view].direction.cast<double>(),
                   (centre - p).normalized());
    }
    pose_ms += Ms(tp);
    if (n_in < options_.pose.min_inliers || !in_front) continue;
    det.num_inliers = n_in;
    det.mean_reproj_px = err_sum / n_in;
    const double ratio = static_cast<double>(n_in) / det.num_gated;
    const double view_angle = view_angle_sum / n_in;
    if (ratio < options_.pose.min_inlier_ratio ||
        det.mean_reproj_px > options_.pose.max_mean_reproj_px ||
        view_angle > options_.pose.max_view_angle_deg) {
      continue;
    }
    det.cam_from_object = cam_from_object;
    // More inliers and a smaller error rank higher; 30 inliers at zero
    // error score 0.5.
    det.score =
        (static_cast<double>(n_in) / (n_in + 30.0)) *
        (1.0 - det.mean_reproj_px / (2 * options_.pose.max_mean_reproj_px));
    report.detections.push_back(det);
  }
  report.timing_ms["gate"] = gate_ms;
  report.timing_ms["pose"] = pose_ms;
  std::sort(
      report.detections.begin(), report.detections.end(),
      [](const Detection& a, const Detection& b) { return a.score > b.score; });
  return report;
}

}  // namespace scm
