#include "tests/synth/render.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm::synth {
namespace {

const CameraIntrinsics kCamera = CameraIntrinsics::Pinhole(640, 480, 600);

// The ground-truth pose projects the box's corners onto its silhouette: the
// silhouette is the convex hull of the projected corners, within 1 pixel
// (no mask pixel more than 1 px outside, no pixel more than 1 px inside
// missing).
void ExpectSilhouetteMatchesCorners(const cv::Mat& mask,
                                    const std::vector<Eigen::Vector3d>& corners,
                                    const Rigid3d& cam_from_object) {
  std::vector<Eigen::Vector2d> projected;
  for (const auto& c : corners) {
    projected.push_back(kCamera.ProjectIdeal(cam_from_object * c));
  }
  const SilhouetteAgreement a = CompareMaskWithHull(mask, projected);
  EXPECT_GT(a.mask_pixels, 1000);
  EXPECT_LE(a.max_outside_px, 1.0);
  EXPECT_LE(a.max_missing_px, 1.0);
}

TEST(RenderMesh, BoxSilhouetteMatchesGroundTruthCorners) {
  const TexturedMesh box = MakeBox({120, 90, 160}, 3);
  const std::vector<Eigen::Vector3d> corners = BoundsCorners(box);
  std::uniform_real_distribution<double> az(0, 360), el(-60, 70), d(400, 800);
  for (int i = 0; i < 10; ++i) {
    const double a = az(test::TestRng()) * M_PI / 180;
    const double e = el(test::TestRng()) * M_PI / 180;
    const double dist = d(test::TestRng());
    const Eigen::Vector3d target(0, 0, 80);
    const Eigen::Vector3d eye =
        target + dist * Eigen::Vector3d(std::cos(e) * std::cos(a),
                                        std::cos(e) * std::sin(a), std::sin(e));
    const Rigid3d cam_from_object = LookAt(eye, target, {0, 0, 1});
    FrameBuffer buffer(640, 480);
    buffer.Clear(cv::Vec3f(0, 0, 0));
    RenderMesh(box, cam_from_object, kCamera, Lighting(), 1, &buffer);
    cv::Mat mask;
    cv::compare(buffer.ids(), 1, mask, cv::CMP_EQ);
    ExpectSilhouetteMatchesCorners(mask, corners, cam_from_object);
  }
}

// A texture whose red channel encodes u and green channel v.
std::shared_ptr<const Texture> GradientTexture() {
  cv::Mat img(256, 256, CV_8UC3);
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x) img.at<cv::Vec3b>(y, x) = cv::Vec3b(0, y, x);
  return std::make_shared<Texture>(Texture::FromImage(img));
}

TEST(RenderMesh, PerspectiveCorrectTexture) {
  // A single quad (no tessellation) seen at a steep angle: affine texture
  // interpolation would be off by many texels here.
  const TexturedMesh plane = MakePlane(400, 400, 1, GradientTexture());
  const Rigid3d cam_from_plane = LookAt({0, -520, 260}, {0, 0, 0}, {0, 0, 1});
  FrameBuffer buffer(640, 480);
  buffer.Clear(cv::Vec3f(0, 0, 0));
  Lighting flat;
  flat.ambient = 1.0;
  flat.diffuse = 0.0;
  RenderMesh(plane, cam_from_plane, kCamera, flat, 1, &buffer);
  const Rigid3d plane_from_cam = cam_from_plane.Inverse();
  int checked = 0;
  double worst = 0;
  for (int y = 0; y < 480; y += 7) {
    for (int x = 0; x < 640; x += 7) {
      if (buffer.ids().at<uint16_t>(y, x) != 1) continue;
      // Exact texture coordinate by ray-plane intersection.
      const Eigen::Vector3d ray =
          plane_from_cam.rotation * kCamera.Unproject({x, y});
      const Eigen::Vector3d origin = plane_from_cam.translation;
      const double s = -origin.z() / ray.z();
      const Eigen::Vector3d hit = origin + s * ray;
      const double u = (hit.x() + 200) / 400, v = 1.0 - (hit.y() + 200) / 400;
      if (u < 0.05 || u > 0.95 || v < 0.05 || v > 0.95) continue;
      const cv::Vec3f c = buffer.color().at<cv::Vec3f>(y, x);
      worst = std::max({worst, std::abs(c[2] - u), std::abs(c[1] - v)});
      ++checked;
    }
  }
  EXPECT_GT(checked, 500);
  EXPECT_LT(worst, 0.02);
}

TEST(RenderMesh, ZBufferAndShading) {
  const TexturedMesh near_box =
      MakeBox({100, 100, 100}, 1, TextureStyle::kPlain);
  const TexturedMesh far_box =
      MakeBox({300, 300, 300}, 2, TextureStyle::kPlain);
  FrameBuffer buffer(640, 480);
  buffer.Clear(cv::Vec3f(0, 0, 0));
  const Rigid3d cam_from_near(Eigen::Quaterniond::Identity(), {0, 0, 500});
  const Rigid3d cam_from_far(Eigen::Quaterniond::Identity(), {0, 0, 1200});
  // Drawing order must not matter.
  RenderMesh(near_box, cam_from_near, kCamera, Lighting(), 1, &buffer);
  RenderMesh(far_box, cam_from_far, kCamera, Lighting(), 2, &buffer);
  EXPECT_EQ(buffer.ids().at<uint16_t>(240, 320), 1);
  EXPECT_EQ(buffer.ids().at<uint16_t>(240, 320 + 68), 2);
  EXPECT_EQ(buffer.ids().at<uint16_t>(5, 5), 0);
  // The box's base faces the camera (normal -z), at depth 500.
  EXPECT_NEAR(buffer.depth().at<float>(240, 320), 500.0f, 1e-3f);

  // Lambert: a face turned towards the light is brighter.
  const TexturedMesh plane =
      MakePlane(200, 200, 1,
                std::make_shared<Texture>(Texture::FromImage(
                    cv::Mat(8, 8, CV_8UC3, cv::Scalar(200, 200, 200)))));
  Lighting light;
  light.ambient = 0.2;
  light.diffuse = 0.8;
  light.direction_to_light_in_cam = {0, 0, -1};  // Towards the camera.
  auto brightness = [&](double tilt_deg) {
    FrameBuffer b(640, 480);
    b.Clear(cv::Vec3f(0, 0, 0));
    const Rigid3d pose(AngleAxisDeg(180 + tilt_deg, {1, 0, 0}),
                       Eigen::Vector3d(0, 0, 600));
    RenderMesh(plane, pose, kCamera, light, 1, &b);
    return b.color().at<cv::Vec3f>(240, 320)[0];
  };
  const float facing = brightness(0), tilted = brightness(60);
  EXPECT_NEAR(facing, 200 / 255.0f * 1.0f, 0.01f);
  EXPECT_NEAR(tilted, 200 / 255.0f * (0.2f + 0.8f * 0.5f), 0.01f);
}

TEST(RenderMesh, ClipsGeometryBehindCamera) {
  const TexturedMesh plane = MakePlane(
      4000, 4000, 2,
      std::make_shared<Texture>(
          Texture::FromImage(MakeTexture(TextureStyle::kNoise, 64, 64, 1))));
  // Camera just above a huge floor, looking along it: the floor extends
  // behind the camera.
  const Rigid3d cam_from_floor = LookAt({0, 0, 50}, {0, 1000, 0}, {0, 0, 1});
  FrameBuffer buffer(640, 480);
  buffer.Clear(cv::Vec3f(0, 0, 0));
  RenderMesh(plane, cam_from_floor, kCamera, Lighting(), 1, &buffer);
  // Bottom rows see the floor, top rows the sky.
  EXPECT_EQ(buffer.ids().at<uint16_t>(470, 320), 1);
  EXPECT_EQ(buffer.ids().at<uint16_t>(10, 320), 0);
  EXPECT_GT(buffer.depth().at<float>(470, 320), 0.0f);
}

TEST(FinishImage, DeterministicNoise) {
  FrameBuffer buffer(64, 48);
  buffer.Clear(cv::Vec3f(0.5f, 0.5f, 0.5f));
  const cv::Mat a = FinishImage(buffer, 0.5, 3.0, 1.0, 42);
  const cv::Mat b = FinishImage(buffer, 0.5, 3.0, 1.0, 42);
  const cv::Mat c = FinishImage(buffer, 0.5, 3.0, 1.0, 43);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0);
  cv::Scalar mean, stddev;
  cv::meanStdDev(a, mean, stddev);
  EXPECT_NEAR(mean[0], 127.5, 1.0);
  EXPECT_NEAR(stddev[0], 3.0, 0.5);
}

}  // namespace
}  // namespace scm::synth
