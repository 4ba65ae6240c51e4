#pragma once

// Test support for the detector's unit tests: a flat textured card, its
// model made without structure from motion (each training feature
// back-projected onto the card's plane), and frames of it at any pose,
// rendered by a homography. Exact ground truth, in milliseconds.

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "common/camera.h"
#include "common/features.h"
#include "common/model.h"
#include "common/rigid3.h"
#include "common/surface_cloud.h"
#include "tests/synth/texture.h"

namespace scm::test {

// The card: a square texture of kTexels texels, kCardSize model units wide,
// on the plane z = 0 of the object frame, centred on the origin.
inline constexpr int kTexels = 512;
inline constexpr double kCardSize = 200;

inline CameraIntrinsics CardCamera() {
  CameraIntrinsics c;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 600;
  c.cx = 319.5;
  c.cy = 239.5;
  return c;
}

// cam_from_object looking at the card's centre from `distance`, turned by
// `tilt_deg` about the card's y axis and `roll_deg` about the optical axis,
// the card's centre shifted by (dx, dy) in the camera frame.
inline Rigid3d CardPose(double tilt_deg, double roll_deg = 0,
                        double distance = 420, double dx = 0, double dy = 0) {
  const Eigen::Quaterniond r =
      Eigen::Quaterniond(
          Eigen::AngleAxisd(roll_deg * M_PI / 180, Eigen::Vector3d::UnitZ())) *
      Eigen::Quaterniond(
          Eigen::AngleAxisd(tilt_deg * M_PI / 180, Eigen::Vector3d::UnitY()));
  return Rigid3d(r, Eigen::Vector3d(dx, dy, distance));
}

// Texel (u, v) -> card point (x, y, 0).
inline Eigen::Vector3d TexelToCard(double u, double v) {
  const double s = kCardSize / kTexels;
  return Eigen::Vector3d((u - (kTexels - 1) / 2.0) * s,
                         (v - (kTexels - 1) / 2.0) * s, 0);
}

// The homography from texels to frame pixels under `pose`.
inline cv::Matx33d CardHomography(const Rigid3d& pose,
                                  const CameraIntrinsics& camera) {
  const Eigen::Matrix3d r = pose.RotationMatrix();
  const double s = kCardSize / kTexels, o = (kTexels - 1) / 2.0;
  Eigen::Matrix3d texel_to_plane;
  texel_to_plane << s, 0, -o * s, 0, s, -o * s, 0, 0, 1;
  Eigen::Matrix3d rt;
  rt.col(0) = r.col(0);
  rt.col(1) = r.col(1);
  rt.col(2) = pose.translation;
  Eigen::Matrix3d k;
  k << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1;
  const Eigen::Matrix3d h = k * rt * texel_to_plane;
  cv::Matx33d out;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) out(a, b) = h(a, b);
  return out;
}

inline cv::Mat CardTexture(uint32_t seed = 11) {
  return synth::MakeTexture(synth::TextureStyle::kMixed, kTexels, kTexels,
                            seed);
}

// A frame of the card at `pose` over `background` (a flat grey when empty).
inline cv::Mat RenderCard(const cv::Mat& texture, const Rigid3d& pose,
                          const CameraIntrinsics& camera,
                          const cv::Mat& background = cv::Mat()) {
  cv::Mat frame = background.empty()
                      ? cv::Mat(camera.height, camera.width, texture.type(),
                                cv::Scalar::all(110))
                      : background.clone();
  cv::warpPerspective(texture, frame, CardHomography(pose, camera),
                      frame.size(), cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
  return frame;
}

// The card's model from frames at `poses` (one training camera each): every
// feature on the card, back-projected onto its plane, is a point with one
// view (its direction to that camera).
inline ObjectModel CardModel(const cv::Mat& texture,
                             const std::vector<Rigid3d>& poses) {
  const CameraIntrinsics camera = CardCamera();
  ObjectModel model;
  model.name = "card";
  model.feature_options = FeatureOptions();
  std::vector<FeatureSet> sets;
  std::vector<std::pair<int, int>> rows;  // (camera, keypoint)
  for (size_t c = 0; c < poses.size(); ++c) {
    model.cameras.push_back({"train" + std::to_string(c), poses[c], camera});
    sets.push_back(ExtractFeatures(RenderCard(texture, poses[c], camera),
                                   model.feature_options));
    const cv::Matx33d to_texel = CardHomography(poses[c], camera).inv();
    const Eigen::Vector3d centre = poses[c].SourceCentreOfTarget();
    for (size_t i = 0; i < sets[c].size(); ++i) {
      const Keypoint& kp = sets[c].keypoints[i];
      const cv::Vec3d t = to_texel * cv::Vec3d(kp.x, kp.y, 1);
      const double u = t[0] / t[2], v = t[1] / t[2];
      if (u < 4 || v < 4 || u > kTexels - 5 || v > kTexels - 5) continue;
      const Eigen::Vector3d p = TexelToCard(u, v);
      ModelView view;
      view.point_index = static_cast<uint32_t>(model.points.size());
      view.direction = (centre - p).normalized().cast<float>();
      view.camera_index = static_cast<uint32_t>(c);
      model.points.push_back(p.cast<float>());
      model.stats.push_back({2, 0.3f, {128, 128, 128}});
      model.views.push_back(view);
      rows.emplace_back(static_cast<int>(c), static_cast<int>(i));
    }
  }
  model.descriptors.resize(static_cast<Eigen::Index>(rows.size()), 128);
  for (size_t r = 0; r < rows.size(); ++r) {
    model.descriptors.row(static_cast<Eigen::Index>(r)) =
        sets[rows[r].first].descriptors.row(rows[r].second);
  }
  const double half = kCardSize / 2;
  model.bbox_min = Eigen::Vector3f(-half, -half, -1);
  model.bbox_max = Eigen::Vector3f(half, half, 1);
  model.Check();
  return model;
}

// The depth frame of the card at `pose`: each pixel's ray met with the
// card's plane (camera z, mm), Gaussian noise of `noise_mm`; the wall
// behind it at `wall_mm` (0: no return).
inline cv::Mat CardDepth(const Rigid3d& pose, const CameraIntrinsics& camera,
                         double noise_mm, double wall_mm, std::mt19937& rng) {
  std::normal_distribution<double> normal(0, 1);
  const Eigen::Matrix3d r = pose.RotationMatrix();
  const Eigen::Vector3d n = r.col(2);  // The plane's normal, camera frame.
  const double d = n.dot(pose.translation);
  const double half = kCardSize / 2;
  cv::Mat depth(camera.height, camera.width, CV_32F, cv::Scalar(wall_mm));
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector3d ray((x - camera.cx) / camera.fx,
                                (y - camera.cy) / camera.fy, 1);
      const double s = d / n.dot(ray);
      if (!(s > 0)) continue;
      const Eigen::Vector3d on_card = pose.Inverse() * (s * ray);
      if (std::abs(on_card.x()) > half || std::abs(on_card.y()) > half)
        continue;
      depth.at<float>(y, x) = static_cast<float>(s + noise_mm * normal(rng));
    }
  }
  return depth;
}

// The card's surface sampled every `spacing` model units, its normal
// towards the side the cameras see (-z: CardPose looks at the card from
// below its plane).
inline SurfaceCloud CardSurface(double spacing) {
  SurfaceCloud s;
  s.spacing = static_cast<float>(spacing);
  const double half = kCardSize / 2 - spacing / 2;
  for (double y = -half; y <= half; y += spacing)
    for (double x = -half; x <= half; x += spacing) {
      s.points.emplace_back(static_cast<float>(x), static_cast<float>(y), 0.f);
      s.normals.emplace_back(0.f, 0.f, -1.f);
    }
  return s;
}

// The card's texture and its model from two training views (15 degrees to
// either side), made once per test program.
struct Card {
  cv::Mat texture;
  ObjectModel model;
};

inline const Card& SharedCard() {
  static const Card card = [] {
    Card c;
    c.texture = CardTexture();
    c.model =
        CardModel(c.texture, {CardPose(-15), CardPose(15, 0, 400, 10, -5)});
    return c;
  }();
  return card;
}

}  // namespace scm::test
