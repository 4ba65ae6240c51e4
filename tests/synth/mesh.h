#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/rigid3.h"
#include "tests/synth/texture.h"

namespace scm::synth {

struct Triangle {
  int v[3];  // Vertex indices, counter-clockwise seen from outside.
  Eigen::Vector2f uv[3];  // Texture coordinates per corner.
  int material = 0;       // Index into TexturedMesh::materials.
};

// A triangle mesh with textured materials, in its own (object) frame.
struct TexturedMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Triangle> triangles;
  std::vector<std::shared_ptr<const Texture>> materials;
  // Closed meshes are back-face culled; open ones (planes) are two-sided.
  bool closed = true;

  // Axis-aligned bounds of the vertices.
  Eigen::Vector3d Min() const;
  Eigen::Vector3d Max() const;
  // Largest distance between two vertices (the object diameter used by ADD).
  double Diameter() const;
  // Appends another mesh (its materials are appended too).
  void Append(const TexturedMesh& other);
  // Applies x <- transform * x to every vertex.
  void Transform(const Rigid3d& transform);
};

// An axis-aligned box of size sx x sy x sz with its base centre at the
// origin (z from 0 to sz), one procedural texture per face.
TexturedMesh MakeBox(const Eigen::Vector3d& size, uint32_t texture_seed,
                     TextureStyle style = TextureStyle::kMixed,
                     int texture_px = 512);

// A cylinder of the given radius and height around the z axis, base at
// z = 0, with `segments` side facets, a wrapped side texture and capped ends.
TexturedMesh MakeCylinder(double radius, double height, int segments,
                          uint32_t texture_seed,
                          TextureStyle style = TextureStyle::kMixed,
                          int texture_px = 512);

// A flat rectangle in the z = 0 plane, centred at the origin, normal +z,
// tessellated into cells x cells quads; the texture repeats `repeats` times
// across it.
TexturedMesh MakePlane(double size_x, double size_y, int cells,
                       const std::shared_ptr<const Texture>& texture,
                       double repeats = 1.0);

// Loads a Wavefront OBJ (v, vt, f with any polygon size, triangulated as a
// fan; negative indices allowed; other statements ignored). Faces without vt
// get box-mapped texture coordinates. All faces use one procedural texture.
// Throws std::runtime_error naming the file and line for malformed input.
TexturedMesh LoadObj(const std::string& path, uint32_t texture_seed,
                     TextureStyle style = TextureStyle::kMixed,
                     int texture_px = 1024);

// Moves a mesh so its base centre (bounds centre in x, y; minimum z) is at
// the origin and scales it so its largest bounds extent equals `size`
// (skipped when size <= 0).
void NormalizeToBase(TexturedMesh* mesh, double size);

}  // namespace scm::synth
