// scm-orb-baseline: the comparison pipeline of the detector benchmark, of
// the kind OpenCV's real-time pose tutorial uses: ORB features, brute-force
// Hamming matching with a ratio test, solvePnPRansac (EPnP). Its model is
// built from the same training photos: ORB matches between neighbouring
// photos are joined into tracks and triangulated once each with the camera
// poses of a SIFT-Cloud-Model built from them (so both pipelines share one
// frame and scm-eval scores both).
//
//   scm-orb-baseline build --model M.scm --images DIR --out orb.yml.gz
//   scm-orb-baseline detect --orb orb.yml.gz --camera CALIB.yaml
//                    --input DIR --jsonl OUT.jsonl
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "common/camera.h"
#include "common/image_io.h"
#include "common/model.h"

namespace {

using Clock = std::chrono::steady_clock;

// Tutorial-like parameters.
constexpr int kNumFeatures = 2000;
constexpr float kRatio = 0.8f;
constexpr int kRansacIterations = 500;
constexpr float kRansacReprojPx = 6.0f;
constexpr double kRansacConfidence = 0.99;
constexpr int kMinInliers = 12;  // The same acceptance as scm-detect's.

cv::Mat KMat(const scm::CameraIntrinsics& c) {
  return (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
}

cv::Mat ProjectionMatrix(const scm::ModelCamera& cam) {
  const Eigen::Matrix<double, 3, 4> rt = cam.cam_from_object.ToMatrix();
  cv::Mat m(3, 4, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m.at<double>(r, c) = rt(r, c);
  return KMat(cam.intrinsics) * m;
}

std::vector<cv::DMatch> RatioMatches(const cv::Mat& query,
                                     const cv::Mat& train) {
  std::vector<std::vector<cv::DMatch>> knn;
  cv::BFMatcher(cv::NORM_HAMMING).knnMatch(query, train, knn, 2);
  std::vector<cv::DMatch> out;
  for (const auto& k : knn) {
    if (k.size() == 2 && k[0].distance < kRatio * k[1].distance)
      out.push_back(k[0]);
  }
  return out;
}

int RunBuild(const std::string& model_path, const std::string& images_dir,
             const std::string& masks_dir, const std::string& out_path) {
  const scm::ObjectModel model = scm::ReadModel(model_path);
  auto orb = cv::ORB::create(kNumFeatures);
  struct View {
    const scm::ModelCamera* cam;
    std::vector<cv::KeyPoint> keypoints;
    cv::Mat descriptors;
  };
  std::vector<View> views;
  for (const scm::ModelCamera& cam : model.cameras) {
    const std::string path =
        (std::filesystem::path(images_dir) / cam.name).string();
    const cv::Mat image = scm::ReadImageGray(path);
    cv::Mat mask;  // COLMAP's convention: <image name>.png, 0 = ignore.
    if (!masks_dir.empty()) {
      mask = scm::ReadImageGray(
          (std::filesystem::path(masks_dir) / (cam.name + ".png")).string());
      mask = mask > 0;
    }
    View v{&cam, {}, {}};
    orb->detectAndCompute(image, mask, v.keypoints, v.descriptors);
    views.push_back(std::move(v));
  }
  // Tracks: ORB matches between each photo and its two nearest photos
  // (camera centres), joined by union-find over (photo, keypoint).
  std::vector<int> first_node(views.size() + 1, 0);
  for (size_t i = 0; i < views.size(); ++i)
    first_node[i + 1] =
        first_node[i] + static_cast<int>(views[i].keypoints.size());
  std::vector<int> parent(first_node.back());
  for (size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int>(i);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (size_t i = 0; i < views.size(); ++i) {
    std::vector<std::pair<double, size_t>> by_distance;
    const Eigen::Vector3d ci =
        views[i].cam->cam_from_object.SourceCentreOfTarget();
    for (size_t j = 0; j < views.size(); ++j) {
      if (j == i) continue;
      by_distance.emplace_back(
          (views[j].cam->cam_from_object.SourceCentreOfTarget() - ci).norm(),
          j);
    }
    std::sort(by_distance.begin(), by_distance.end());
    for (size_t n = 0; n < std::min<size_t>(2, by_distance.size()); ++n) {
      const size_t j = by_distance[n].second;
      if (views[i].descriptors.empty() || views[j].descriptors.empty())
        continue;
      for (const cv::DMatch& d :
           RatioMatches(views[i].descriptors, views[j].descriptors)) {
        parent[find(first_node[i] + d.queryIdx)] =
            find(first_node[j] + d.trainIdx);
      }
    }
  }
  std::map<int, std::vector<std::pair<size_t, int>>> tracks;  // (view, kp)
  for (size_t i = 0; i < views.size(); ++i) {
    for (int k = 0; k < static_cast<int>(views[i].keypoints.size()); ++k) {
      const int root = find(first_node[i] + k);
      tracks[root].emplace_back(i, k);
    }
  }
  // One point per track: triangulated from its two most distant
  // observations, kept when every observation reprojects within 2 px.
  cv::Mat points(0, 3, CV_32F), descriptors(0, 32, CV_8U);
  for (const auto& [root, obs] : tracks) {
    if (obs.size() < 2) continue;
    size_t a = 0, b = 1;
    double best = -1;
    for (size_t x = 0; x < obs.size(); ++x) {
      for (size_t y = x + 1; y < obs.size(); ++y) {
        const double d =
            (views[obs[x].first].cam->cam_from_object.SourceCentreOfTarget() -
             views[obs[y].first].cam->cam_from_object.SourceCentreOfTarget())
                .norm();
        if (obs[x].first != obs[y].first && d > best) {
          best = d;
          a = x;
          b = y;
        }
      }
    }
    if (best <= 0) continue;
    const View& va = views[obs[a].first];
    const View& vb = views[obs[b].first];
    std::vector<cv::Point2f> pa = {va.keypoints[obs[a].second].pt};
    std::vector<cv::Point2f> pb = {vb.keypoints[obs[b].second].pt};
    cv::Mat x4;
    cv::triangulatePoints(ProjectionMatrix(*va.cam), ProjectionMatrix(*vb.cam),
                          pa, pb, x4);
    x4.convertTo(x4, CV_64F);
    const double w = x4.at<double>(3, 0);
    if (std::abs(w) < 1e-12) continue;
    const Eigen::Vector3d x(x4.at<double>(0, 0) / w, x4.at<double>(1, 0) / w,
                            x4.at<double>(2, 0) / w);
    bool ok = true;
    for (const auto& [v, k] : obs) {
      const Eigen::Vector3d xc = views[v].cam->cam_from_object * x;
      const cv::Point2f& px = views[v].keypoints[k].pt;
      if (!(xc.z() > 0) ||
          (views[v].cam->intrinsics.Project(xc) - Eigen::Vector2d(px.x, px.y))
                  .norm() > 2.0) {
        ok = false;
        break;
      }
    }
    if (!ok) continue;
    cv::Mat row = (cv::Mat_<float>(1, 3) << static_cast<float>(x.x()),
                   static_cast<float>(x.y()), static_cast<float>(x.z()));
    points.push_back(row);
    descriptors.push_back(va.descriptors.row(obs[a].second));
  }
  cv::FileStorage fs(out_path, cv::FileStorage::WRITE);
  if (!fs.isOpened()) throw std::runtime_error(out_path + ": cannot write");
  fs << "model" << model.name << "points" << points << "descriptors"
     << descriptors;
  std::cerr << "scm-orb-baseline: " << points.rows << " ORB points from "
            << views.size() << " photos -> " << out_path << "\n";
  return 0;
}

int RunDetect(const std::string& orb_path, const std::string& camera_path,
              const std::string& input, const std::string& jsonl_path) {
  cv::FileStorage fs(orb_path, cv::FileStorage::READ);
  if (!fs.isOpened()) throw std::runtime_error(orb_path + ": cannot read");
  std::string name;
  cv::Mat points, descriptors;
  fs["model"] >> name;
  fs["points"] >> points;
  fs["descriptors"] >> descriptors;
  if (points.rows < 4 || points.rows != descriptors.rows)
    throw std::runtime_error(orb_path + ": not an ORB baseline model");
  const scm::CameraIntrinsics calibration = scm::ReadCalibration(camera_path);
  std::ofstream out(jsonl_path);
  if (!out) throw std::runtime_error(jsonl_path + ": cannot write");
  auto orb = cv::ORB::create(kNumFeatures);
  int frames = 0, detections = 0;
  double total_s = 0;
  for (const std::string& path : scm::ListImageFiles(input, nullptr)) {
    const cv::Mat image = scm::ReadImageGray(path);
    const scm::CameraIntrinsics cam =
        calibration.Rescaled(image.cols, image.rows);
    const auto t0 = Clock::now();
    std::vector<cv::KeyPoint> kp;
    cv::Mat d;
    orb->detectAndCompute(image, cv::noArray(), kp, d);
    const double features_ms =
        std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    nlohmann::json dets = nlohmann::json::array();
    if (!d.empty()) {
      const std::vector<cv::DMatch> m = RatioMatches(d, descriptors);
      std::vector<cv::Point3f> obj;
      std::vector<cv::Point2f> img;
      for (const cv::DMatch& x : m) {
        obj.emplace_back(points.at<float>(x.trainIdx, 0),
                         points.at<float>(x.trainIdx, 1),
                         points.at<float>(x.trainIdx, 2));
        img.push_back(kp[x.queryIdx].pt);
      }
      cv::Mat rvec, tvec;
      std::vector<int> inliers;
      cv::Mat dist(5, 1, CV_64F);
      for (int i = 0; i < 5; ++i) dist.at<double>(i) = cam.distortion[i];
      if (obj.size() >= 6 &&
          cv::solvePnPRansac(obj, img, KMat(cam), dist, rvec, tvec, false,
                             kRansacIterations, kRansacReprojPx,
                             kRansacConfidence, inliers, cv::SOLVEPNP_EPNP) &&
          static_cast<int>(inliers.size()) >= kMinInliers) {
        cv::Mat r;
        cv::Rodrigues(rvec, r);
        std::vector<double> rr(r.begin<double>(), r.end<double>());
        dets.push_back(
            {{"model", name},
             {"R", rr},
             {"t",
              {tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)}},
             {"inliers", inliers.size()},
             {"score", inliers.size() / (inliers.size() + 30.0)}});
        ++detections;
      }
    }
    const double total_ms =
        std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    total_s += total_ms / 1000;
    ++frames;
    out << nlohmann::json{{"frame",
                           std::filesystem::path(path).filename().string()},
                          {"detections", dets},
                          {"timing_ms",
                           {{"features", features_ms}, {"total", total_ms}}}}
               .dump()
        << "\n";
  }
  std::cerr << "scm-orb-baseline: " << frames << " frames in " << total_s
            << " s, " << (total_s > 0 ? frames / total_s : 0) << " fps; "
            << detections << " detections\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "scm-orb-baseline: ORB + brute-force Hamming + solvePnPRansac, "
      "the detector benchmark's comparison pipeline"};
  app.require_subcommand(1);
  std::string model, images, masks, out, orb_path, camera, input, jsonl;
  auto* build =
      app.add_subcommand("build", "ORB model from the training photos");
  build
      ->add_option("--model", model,
                   "SIFT-Cloud-Model built from the photos "
                   "(its camera poses are used)")
      ->required()
      ->check(CLI::ExistingFile);
  build->add_option("--images", images, "The training photos")
      ->required()
      ->check(CLI::ExistingDirectory);
  build
      ->add_option(
          "--masks", masks,
          "Masks folder (<image name>.png, 0 = ignore), as scm-build's")
      ->check(CLI::ExistingDirectory);
  build->add_option("--out", out, "ORB model to write (.yml.gz)")->required();
  auto* detect =
      app.add_subcommand("detect", "Detect in frames, JSON Lines out");
  detect->add_option("--orb", orb_path, "ORB model")
      ->required()
      ->check(CLI::ExistingFile);
  detect->add_option("--camera", camera, "OpenCV calibration")
      ->required()
      ->check(CLI::ExistingFile);
  detect->add_option("--input", input, "Folder of frames")
      ->required()
      ->check(CLI::ExistingDirectory);
  detect->add_option("--jsonl", jsonl, "JSON Lines to write")->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    if (build->parsed()) return RunBuild(model, images, masks, out);
    return RunDetect(orb_path, camera, input, jsonl);
  } catch (const std::exception& e) {
    std::cerr << "scm-orb-baseline: error: " << e.what() << "\n";
    return 1;
  }
}
