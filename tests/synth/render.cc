#include "tests/synth/render.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

namespace scm::synth {
namespace {

constexpr double kNearZ = 1e-3;

struct ClipVertex {
  Eigen::Vector3d p;  // Camera coordinates.
  Eigen::Vector2f uv;
};

// Sutherland-Hodgman against the plane z = near; at most 4 vertices out.
int ClipNear(const std::array<ClipVertex, 3>& in, double near,
             std::array<ClipVertex, 4>* out) {
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    const ClipVertex& a = in[i];
    const ClipVertex& b = in[(i + 1) % 3];
    const bool a_in = a.p.z() >= near, b_in = b.p.z() >= near;
    if (a_in) (*out)[n++] = a;
    if (a_in != b_in) {
      const double t = (near - a.p.z()) / (b.p.z() - a.p.z());
      ClipVertex c;
      c.p = a.p + t * (b.p - a.p);
      c.uv = a.uv + static_cast<float>(t) * (b.uv - a.uv);
      (*out)[n++] = c;
    }
  }
  return n;
}

struct ScreenVertex {
  double x, y;      // Pixels.
  double inv_z;     // 1 / camera z.
  double u_z, v_z;  // uv / z.
};

void RasterizeTriangle(const ScreenVertex& a, const ScreenVertex& b,
                       const ScreenVertex& c, const Texture& texture, float lod,
                       float shade, uint16_t id, FrameBuffer* buffer) {
  const double area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
  if (std::abs(area) < 1e-12) return;
  const int w = buffer->width(), h = buffer->height();
  const int x0 =
      std::max(0, static_cast<int>(std::ceil(std::min({a.x, b.x, c.x}))));
  const int x1 =
      std::min(w - 1, static_cast<int>(std::floor(std::max({a.x, b.x, c.x}))));
  const int y0 =
      std::max(0, static_cast<int>(std::ceil(std::min({a.y, b.y, c.y}))));
  const int y1 =
      std::min(h - 1, static_cast<int>(std::floor(std::max({a.y, b.y, c.y}))));
  if (x0 > x1 || y0 > y1) return;
  const double inv_area = 1.0 / area;
  // Edge functions, normalized to barycentric weights; stepping in x is
  // linear, so evaluate at the row start and add the x-increment.
  auto edge = [](const ScreenVertex& p, const ScreenVertex& q, double x,
                 double y) {
    return (q.x - p.x) * (y - p.y) - (q.y - p.y) * (x - p.x);
  };
  const double d0 = -(c.y - b.y) * inv_area;  // d(w0)/dx
  const double d1 = -(a.y - c.y) * inv_area;
  const double d2 = -(b.y - a.y) * inv_area;
  // Inclusive edges with a tiny tolerance: shared edges may be drawn twice,
  // which the z-buffer resolves; no cracks.
  constexpr double kEps = -1e-9;
  for (int y = y0; y <= y1; ++y) {
    double w0 = edge(b, c, x0, y) * inv_area;
    double w1 = edge(c, a, x0, y) * inv_area;
    double w2 = edge(a, b, x0, y) * inv_area;
    float* depth = buffer->depth().ptr<float>(y);
    uint16_t* ids = buffer->ids().ptr<uint16_t>(y);
    cv::Vec3f* color = buffer->color().ptr<cv::Vec3f>(y);
    for (int x = x0; x <= x1; ++x, w0 += d0, w1 += d1, w2 += d2) {
      if (w0 < kEps || w1 < kEps || w2 < kEps) continue;
      const double inv_z = w0 * a.inv_z + w1 * b.inv_z + w2 * c.inv_z;
      if (inv_z <= 0) continue;
      const float z = static_cast<float>(1.0 / inv_z);
      if (z >= depth[x]) continue;
      const double u = (w0 * a.u_z + w1 * b.u_z + w2 * c.u_z) / inv_z;
      const double v = (w0 * a.v_z + w1 * b.v_z + w2 * c.v_z) / inv_z;
      depth[x] = z;
      ids[x] = id;
      color[x] =
          texture.Sample(static_cast<float>(u), static_cast<float>(v), lod) *
          shade;
    }
  }
}

}  // namespace

FrameBuffer::FrameBuffer(int width, int height)
    : color_(height, width, CV_32FC3, cv::Scalar(0, 0, 0)),
      depth_(height, width, CV_32F,
             cv::Scalar(std::numeric_limits<float>::infinity())),
      ids_(height, width, CV_16U, cv::Scalar(0)) {}

void FrameBuffer::Clear(const cv::Vec3f& color) {
  color_.setTo(cv::Scalar(color[0], color[1], color[2]));
  depth_.setTo(std::numeric_limits<float>::infinity());
  ids_.setTo(0);
}

void FrameBuffer::Clear(const cv::Mat& background_bgr8) {
  CV_Assert(background_bgr8.size() == color_.size() &&
            background_bgr8.type() == CV_8UC3);
  background_bgr8.convertTo(color_, CV_32FC3, 1.0 / 255.0);
  depth_.setTo(std::numeric_limits<float>::infinity());
  ids_.setTo(0);
}

void RenderMesh(const TexturedMesh& mesh, const Rigid3d& cam_from_mesh,
                const CameraIntrinsics& camera, const Lighting& lighting,
                uint16_t id, FrameBuffer* buffer) {
  std::vector<Eigen::Vector3d> in_cam(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    in_cam[i] = cam_from_mesh * mesh.vertices[i];
  }
  const Eigen::Vector3d light = lighting.direction_to_light_in_cam.normalized();
  for (const Triangle& tri : mesh.triangles) {
    const Eigen::Vector3d& p0 = in_cam[tri.v[0]];
    const Eigen::Vector3d& p1 = in_cam[tri.v[1]];
    const Eigen::Vector3d& p2 = in_cam[tri.v[2]];
    if (p0.z() < kNearZ && p1.z() < kNearZ && p2.z() < kNearZ) continue;
    Eigen::Vector3d normal = (p1 - p0).cross(p2 - p0);
    const double nn = normal.norm();
    if (nn <= 0) continue;
    normal /= nn;
    // Facing the camera when the normal points against the ray to the face.
    const bool front = normal.dot(p0) < 0;
    if (!front) {
      if (mesh.closed) continue;
      normal = -normal;
    }
    const float shade = static_cast<float>(
        lighting.ambient + lighting.diffuse * std::max(0.0, normal.dot(light)));
    const Texture& texture = *mesh.materials[tri.material];

    std::array<ClipVertex, 3> corners = {ClipVertex{p0, tri.uv[0]},
                                         ClipVertex{p1, tri.uv[1]},
                                         ClipVertex{p2, tri.uv[2]}};
    std::array<ClipVertex, 4> clipped;
    const int n = ClipNear(corners, kNearZ, &clipped);
    if (n < 3) continue;
    std::array<ScreenVertex, 4> s;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d& p = clipped[i].p;
      const double inv_z = 1.0 / p.z();
      s[i] = {camera.fx * p.x() * inv_z + camera.cx,
              camera.fy * p.y() * inv_z + camera.cy, inv_z,
              clipped[i].uv.x() * inv_z, clipped[i].uv.y() * inv_z};
    }
    // Level of detail from the ratio of texel area to screen area.
    const Eigen::Vector2f duv1 = tri.uv[1] - tri.uv[0];
    const Eigen::Vector2f duv2 = tri.uv[2] - tri.uv[0];
    const double texel_area =
        std::abs(duv1.x() * duv2.y() - duv1.y() * duv2.x()) * texture.width() *
        texture.height();
    double screen_area = 0;
    for (int i = 1; i + 1 < n; ++i) {
      screen_area += std::abs((s[i].x - s[0].x) * (s[i + 1].y - s[0].y) -
                              (s[i].y - s[0].y) * (s[i + 1].x - s[0].x));
    }
    // For a clipped triangle the screen area is of the clipped part only;
    // the unclipped area is what matches texel_area, so use it when whole.
    float lod = 0;
    if (n == 3 && screen_area > 1e-9 && texel_area > 0) {
      lod = static_cast<float>(
          std::max(0.0, 0.5 * std::log2(texel_area / screen_area)));
    }
    for (int i = 1; i + 1 < n; ++i) {
      RasterizeTriangle(s[0], s[i], s[i + 1], texture, lod, shade, id, buffer);
    }
  }
}

cv::Mat FinishImage(const FrameBuffer& buffer, double blur_sigma_px,
                    double noise_sigma, double gain, uint64_t seed) {
  cv::Mat f = buffer.color() * (255.0 * gain);
  if (blur_sigma_px > 0) {
    cv::GaussianBlur(f, f, cv::Size(0, 0), blur_sigma_px);
  }
  if (noise_sigma > 0) {
    cv::Mat noise(f.size(), CV_32FC3);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, noise_sigma);
    f += noise;
  }
  cv::Mat out;
  f.convertTo(out, CV_8UC3);
  return out;
}

}  // namespace scm::synth
