#include "tests/synth/mesh.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace scm::synth {
namespace {

std::shared_ptr<const Texture> MakeMaterial(TextureStyle style, int w, int h,
                                            uint32_t seed) {
  return std::make_shared<Texture>(
      Texture::FromImage(MakeTexture(style, w, h, seed)));
}

// Adds a quad a-b-c-d (counter-clockwise from outside) with uv (0,1) (1,1)
// (1,0) (0,0), i.e. texture upright when a is bottom-left.
void AddQuad(TexturedMesh* m, const Eigen::Vector3d& a,
             const Eigen::Vector3d& b, const Eigen::Vector3d& c,
             const Eigen::Vector3d& d, int material,
             const Eigen::Vector2f& uv_min = {0, 0},
             const Eigen::Vector2f& uv_max = {1, 1}) {
  const int base = static_cast<int>(m->vertices.size());
  m->vertices.insert(m->vertices.end(), {a, b, c, d});
  const Eigen::Vector2f ua(uv_min.x(), uv_max.y()), ub(uv_max.x(), uv_max.y()),
      uc(uv_max.x(), uv_min.y()), ud(uv_min.x(), uv_min.y());
  Triangle t1{{base, base + 1, base + 2}, {ua, ub, uc}, material};
  Triangle t2{{base, base + 2, base + 3}, {ua, uc, ud}, material};
  m->triangles.push_back(t1);
  m->triangles.push_back(t2);
}

}  // namespace

Eigen::Vector3d TexturedMesh::Min() const {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300);
  for (const auto& v : vertices) lo = lo.cwiseMin(v);
  return lo;
}

Eigen::Vector3d TexturedMesh::Max() const {
  Eigen::Vector3d hi = Eigen::Vector3d::Constant(-1e300);
  for (const auto& v : vertices) hi = hi.cwiseMax(v);
  return hi;
}

double TexturedMesh::Diameter() const {
  double best = 0;
  for (size_t i = 0; i < vertices.size(); ++i)
    for (size_t j = i + 1; j < vertices.size(); ++j)
      best = std::max(best, (vertices[i] - vertices[j]).squaredNorm());
  return std::sqrt(best);
}

void TexturedMesh::Append(const TexturedMesh& other) {
  const int v0 = static_cast<int>(vertices.size());
  const int m0 = static_cast<int>(materials.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  materials.insert(materials.end(), other.materials.begin(),
                   other.materials.end());
  for (Triangle t : other.triangles) {
    for (int& v : t.v) v += v0;
    t.material += m0;
    triangles.push_back(t);
  }
  closed = closed && other.closed;
}

void TexturedMesh::Transform(const Rigid3d& transform) {
  for (auto& v : vertices) v = transform * v;
}

TexturedMesh MakeBox(const Eigen::Vector3d& size, uint32_t texture_seed,
                     TextureStyle style, int texture_px) {
  TexturedMesh m;
  const double x = size.x() / 2, y = size.y() / 2, z = size.z();
  // Texture resolution follows each face's aspect ratio so texels stay
  // square.
  auto face_texture = [&](double w, double h, uint32_t k) {
    const double s = texture_px / std::max(w, h);
    return MakeMaterial(style, std::max(8, static_cast<int>(w * s)),
                        std::max(8, static_cast<int>(h * s)),
                        texture_seed * 16 + k);
  };
  using V = Eigen::Vector3d;
  // Sides, seen from outside, bottom-left corner first.
  m.materials.push_back(face_texture(size.x(), size.z(), 0));  // -y (front)
  AddQuad(&m, V(-x, -y, 0), V(x, -y, 0), V(x, -y, z), V(-x, -y, z), 0);
  m.materials.push_back(face_texture(size.y(), size.z(), 1));  // +x
  AddQuad(&m, V(x, -y, 0), V(x, y, 0), V(x, y, z), V(x, -y, z), 1);
  m.materials.push_back(face_texture(size.x(), size.z(), 2));  // +y
  AddQuad(&m, V(x, y, 0), V(-x, y, 0), V(-x, y, z), V(x, y, z), 2);
  m.materials.push_back(face_texture(size.y(), size.z(), 3));  // -x
  AddQuad(&m, V(-x, y, 0), V(-x, -y, 0), V(-x, -y, z), V(-x, y, z), 3);
  m.materials.push_back(face_texture(size.x(), size.y(), 4));  // top
  AddQuad(&m, V(-x, -y, z), V(x, -y, z), V(x, y, z), V(-x, y, z), 4);
  m.materials.push_back(face_texture(size.x(), size.y(), 5));  // bottom
  AddQuad(&m, V(-x, y, 0), V(x, y, 0), V(x, -y, 0), V(-x, -y, 0), 5);
  return m;
}

TexturedMesh MakeCylinder(double radius, double height, int segments,
                          uint32_t texture_seed, TextureStyle style,
                          int texture_px) {
  if (segments < 3) throw std::invalid_argument("cylinder: segments < 3");
  TexturedMesh m;
  const double circumference = 2 * M_PI * radius;
  const int side_w = texture_px;
  const int side_h =
      std::max(8, static_cast<int>(texture_px * height / circumference));
  m.materials.push_back(MakeMaterial(style, side_w, side_h, texture_seed * 16));
  m.materials.push_back(MakeMaterial(style, texture_px / 2, texture_px / 2,
                                     texture_seed * 16 + 1));
  for (int i = 0; i < segments; ++i) {
    const double a0 = 2 * M_PI * i / segments,
                 a1 = 2 * M_PI * (i + 1) / segments;
    const Eigen::Vector3d p0(radius * std::cos(a0), radius * std::sin(a0), 0);
    const Eigen::Vector3d p1(radius * std::cos(a1), radius * std::sin(a1), 0);
    const Eigen::Vector3d up(0, 0, height);
    AddQuad(&m, p0, p1, p1 + up, p0 + up, 0,
            {static_cast<float>(i) / segments, 0},
            {static_cast<float>(i + 1) / segments, 1});
  }
  // Caps as triangle fans; uv is the planar projection onto the cap.
  for (int cap = 0; cap < 2; ++cap) {
    const double z = cap ? height : 0;
    const int centre = static_cast<int>(m.vertices.size());
    m.vertices.emplace_back(0, 0, z);
    for (int i = 0; i < segments; ++i) {
      const double a0 = 2 * M_PI * i / segments,
                   a1 = 2 * M_PI * (i + 1) / segments;
      const int k = static_cast<int>(m.vertices.size());
      m.vertices.emplace_back(radius * std::cos(a0), radius * std::sin(a0), z);
      m.vertices.emplace_back(radius * std::cos(a1), radius * std::sin(a1), z);
      auto uv = [&](double a) {
        return Eigen::Vector2f(0.5f + 0.5f * std::cos(a),
                               0.5f - 0.5f * std::sin(a));
      };
      Triangle t;
      t.material = 1;
      if (cap) {
        t.v[0] = centre;
        t.v[1] = k;
        t.v[2] = k + 1;
        t.uv[0] = {0.5f, 0.5f};
        t.uv[1] = uv(a0);
        t.uv[2] = uv(a1);
      } else {
        t.v[0] = centre;
        t.v[1] = k + 1;
        t.v[2] = k;
        t.uv[0] = {0.5f, 0.5f};
        t.uv[1] = uv(a1);
        t.uv[2] = uv(a0);
      }
      m.triangles.push_back(t);
    }
  }
  return m;
}

TexturedMesh MakePlane(double size_x, double size_y, int cells,
                       const std::shared_ptr<const Texture>& texture,
                       double repeats) {
  TexturedMesh m;
  m.closed = false;
  m.materials.push_back(texture);
  const float r = static_cast<float>(repeats);
  for (int j = 0; j < cells; ++j) {
    for (int i = 0; i < cells; ++i) {
      const double x0 = -size_x / 2 + size_x * i / cells;
      const double x1 = -size_x / 2 + size_x * (i + 1) / cells;
      const double y0 = -size_y / 2 + size_y * j / cells;
      const double y1 = -size_y / 2 + size_y * (j + 1) / cells;
      const float u0 = r * i / cells, u1 = r * (i + 1) / cells;
      const float v0 = r * j / cells, v1 = r * (j + 1) / cells;
      // AddQuad puts uv_max.y at the first corner's edge (y0); flip so v
      // runs continuously, r at y = -size_y / 2 down to 0 at +size_y / 2.
      AddQuad(&m, {x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}, 0,
              {u0, r - v1}, {u1, r - v0});
    }
  }
  return m;
}

namespace {

// One face corner of an OBJ file: 0-based vertex and texture-coordinate
// indices (vt -1: none).
struct ObjCorner {
  int v = 0;
  int vt = 0;
};

// An OBJ file's vertices, texture coordinates (v pointing down, as the
// textures' rows do) and faces.
struct ObjFile {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector2f> uvs;
  std::vector<std::vector<ObjCorner>> faces;
};

[[noreturn]] void ObjError(const std::string& path, int line_no,
                           const std::string& what) {
  throw std::runtime_error(path + ":" + std::to_string(line_no) + ": " + what);
}

// A face corner "v", "v/vt", "v//vn" or "v/vt/vn" (1-based, negative from
// the end) among nv vertices and nt texture coordinates.
ObjCorner ParseObjCorner(const std::string& token, int nv, int nt,
                         const std::string& path, int line_no) {
  ObjCorner c{0, 0};
  const size_t s1 = token.find('/');
  try {
    c.v = std::stoi(token.substr(0, s1));
    if (s1 != std::string::npos) {
      const size_t s2 = token.find('/', s1 + 1);
      const std::string vt = token.substr(
          s1 + 1, s2 == std::string::npos ? std::string::npos : s2 - s1 - 1);
      if (!vt.empty()) c.vt = std::stoi(vt);
    }
  } catch (const std::exception&) {
    ObjError(path, line_no, "malformed face index '" + token + "'");
  }
  c.v = c.v < 0 ? nv + c.v : c.v - 1;
  if (c.vt != 0)
    c.vt = c.vt < 0 ? nt + c.vt : c.vt - 1;
  else
    c.vt = -1;
  if (c.v < 0 || c.v >= nv)
    ObjError(path, line_no, "vertex index out of range");
  if (c.vt >= nt || c.vt < -1)
    ObjError(path, line_no, "texture index out of range");
  return c;
}

// Reads the v, vt and f records (others are ignored); throws
// std::runtime_error naming the file and line of a malformed one.
ObjFile ReadObjFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open OBJ file");
  ObjFile obj;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    std::istringstream ss(line);
    std::string tag;
    if (!(ss >> tag) || tag[0] == '#') continue;
    if (tag == "v") {
      double x, y, z;
      if (!(ss >> x >> y >> z)) ObjError(path, line_no, "malformed vertex");
      obj.vertices.emplace_back(x, y, z);
    } else if (tag == "vt") {
      float u, v;
      if (!(ss >> u >> v))
        ObjError(path, line_no, "malformed texture coordinate");
      obj.uvs.emplace_back(u, 1.0f - v);  // OBJ's v points up.
    } else if (tag == "f") {
      std::vector<ObjCorner> face;
      std::string token;
      while (ss >> token) {
        face.push_back(
            ParseObjCorner(token, static_cast<int>(obj.vertices.size()),
                           static_cast<int>(obj.uvs.size()), path, line_no));
      }
      if (face.size() < 3)
        ObjError(path, line_no, "face with fewer than 3 corners");
      obj.faces.push_back(face);
    }
  }
  return obj;
}

// A face fanned into triangles, with the file's texture coordinates or,
// for corners without, a box mapping: the vertices (relative to the mesh's
// lower corner `lo`, over its largest extent) projected along the face's
// dominant normal axis.
void AddObjFace(const std::vector<ObjCorner>& face,
                const std::vector<Eigen::Vector2f>& uvs,
                const Eigen::Vector3d& lo, double extent, TexturedMesh* m) {
  const std::vector<Eigen::Vector3d>& vertices = m->vertices;
  const Eigen::Vector3d n =
      (vertices[face[1].v] - vertices[face[0].v])
          .cross(vertices[face[2].v] - vertices[face[0].v]);
  int axis = 0;
  n.cwiseAbs().maxCoeff(&axis);
  const int a = (axis + 1) % 3, b = (axis + 2) % 3;
  auto uv_of = [&](const ObjCorner& c) {
    if (c.vt >= 0) return uvs[c.vt];
    const Eigen::Vector3d p = (vertices[c.v] - lo) / extent;
    return Eigen::Vector2f(static_cast<float>(p[a]),
                           static_cast<float>(1.0 - p[b]));
  };
  for (size_t k = 1; k + 1 < face.size(); ++k) {
    Triangle t;
    t.v[0] = face[0].v;
    t.v[1] = face[k].v;
    t.v[2] = face[k + 1].v;
    t.uv[0] = uv_of(face[0]);
    t.uv[1] = uv_of(face[k]);
    t.uv[2] = uv_of(face[k + 1]);
    t.material = 0;
    m->triangles.push_back(t);
  }
}

}  // namespace

TexturedMesh LoadObj(const std::string& path, uint32_t texture_seed,
                     TextureStyle style, int texture_px) {
  const ObjFile obj = ReadObjFile(path);
  if (obj.faces.empty())
    throw std::runtime_error(path + ": OBJ file has no faces");
  TexturedMesh m;
  m.vertices = obj.vertices;
  const Eigen::Vector3d lo = m.Min(), hi = m.Max();
  const double extent = (hi - lo).maxCoeff();
  if (!(extent > 0))
    throw std::runtime_error(path + ": OBJ mesh is degenerate");
  m.materials.push_back(
      MakeMaterial(style, texture_px, texture_px, texture_seed * 16));
  for (const auto& face : obj.faces) AddObjFace(face, obj.uvs, lo, extent, &m);
  return m;
}

void NormalizeToBase(TexturedMesh* mesh, double size) {
  const Eigen::Vector3d lo = mesh->Min(), hi = mesh->Max();
  const Eigen::Vector3d base(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()),
                             lo.z());
  const double scale = size > 0 ? size / (hi - lo).maxCoeff() : 1.0;
  for (auto& v : mesh->vertices) v = (v - base) * scale;
}

}  // namespace scm::synth
