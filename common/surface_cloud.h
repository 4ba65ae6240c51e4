#pragma once

// A dense sample of an object's surface (issue 24): RGB-D training photos'
// depth frames fused in the object frame (builder/surface_fusion.h), for
// point-to-plane refinement against a depth frame (detector/depth.h). An
// optional model section: a model without it is the same model, and
// readers that do not know the section skip it.

#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

namespace scm {

struct SurfaceCloud {
  std::vector<Eigen::Vector3f> points;   // Object frame, model units.
  std::vector<Eigen::Vector3f> normals;  // Unit, outwards (towards the
                                         // cameras that saw the surface).
  float spacing = 0;  // The sampling grid's cell, model units.

  bool empty() const { return points.empty(); }
  // Throws std::invalid_argument when sizes differ, a value is not finite,
  // a normal is not unit or the spacing is not positive (with points).
  void Check() const;
};

// The SURF section's payload (docs/model_format.md): the count, the
// spacing, the quantization box, then 9 bytes a point (int16 x, y, z over
// the box, int8 x, y, z of the normal). Points are quantized to the box's
// 1/65535 (well under the spacing for any object).
std::string EncodeSurfaceCloud(const SurfaceCloud& cloud);
// Throws std::runtime_error naming the problem (sizes, counts, values).
SurfaceCloud DecodeSurfaceCloud(std::string_view payload);

// The most points a section may hold (a 2 m object sampled every 2 mm).
inline constexpr size_t kMaxSurfacePoints = 4u << 20;

}  // namespace scm
