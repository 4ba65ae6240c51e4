#pragma once

#include <cstdint>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "common/camera.h"
#include "common/rigid3.h"
#include "tests/synth/mesh.h"

namespace scm::synth {

// Directional light for Lambert shading: colour = albedo * (ambient +
// diffuse * max(0, n . l)), with l the unit direction towards the light.
struct Lighting {
  Eigen::Vector3d direction_to_light_in_cam = Eigen::Vector3d(0.3, -0.6, -1.0);
  double ambient = 0.35;
  double diffuse = 0.75;
};

// Colour, depth and object-id buffers of one frame. Pixel (i, j) is sampled
// at its centre, continuous coordinate (i, j), OpenCV's convention.
class FrameBuffer {
 public:
  FrameBuffer(int width, int height);

  // Fills the colour buffer with a constant (BGR in [0, 1]) or with an 8-bit
  // BGR image of the buffer's size; depth becomes infinite and ids 0.
  void Clear(const cv::Vec3f& color);
  void Clear(const cv::Mat& background_bgr8);

  int width() const { return color_.cols; }
  int height() const { return color_.rows; }
  cv::Mat& color() { return color_; }  // CV_32FC3 in [0, 1].
  cv::Mat& depth() { return depth_; }  // CV_32F, camera z; +inf = nothing.
  cv::Mat& ids() { return ids_; }      // CV_16U, 0 = background.
  const cv::Mat& color() const { return color_; }
  const cv::Mat& depth() const { return depth_; }
  const cv::Mat& ids() const { return ids_; }

 private:
  cv::Mat color_, depth_, ids_;
};

// Rasterizes a mesh seen by an ideal pinhole camera (distortion ignored):
// near-plane clipping, perspective-correct texture coordinates, mip-mapped
// trilinear texture filtering, z-buffer, per-face Lambert shading. Pixels the
// mesh wins in the z-buffer get `id`.
void RenderMesh(const TexturedMesh& mesh, const Rigid3d& cam_from_mesh,
                const CameraIntrinsics& camera, const Lighting& lighting,
                uint16_t id, FrameBuffer* buffer);

// Sensor model applied to a finished colour buffer: optional Gaussian blur
// (sigma in pixels, 0 = none), gain, additive Gaussian noise (sigma in 8-bit
// grey levels), quantization to 8-bit BGR. Deterministic for a seed.
cv::Mat FinishImage(const FrameBuffer& buffer, double blur_sigma_px,
                    double noise_sigma, double gain, uint64_t seed);

}  // namespace scm::synth
