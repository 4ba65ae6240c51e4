#include "tests/synth/scene.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/file_util.h"

namespace scm::synth {
namespace {

using Rng = std::mt19937;

double Uniform(Rng& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// One generator per image, derived from the scene seed, so an image's content
// does not depend on how many random numbers the previous ones drew.
Rng ImageRng(uint32_t seed, int index, uint32_t stream) {
  std::seed_seq seq{seed, static_cast<uint32_t>(index), stream};
  return Rng(seq);
}

Eigen::Vector3d Jitter(const Eigen::Vector3d& direction, double max_deg,
                       Rng& rng) {
  if (max_deg <= 0) return direction.normalized();
  std::normal_distribution<double> n(0, 1);
  Eigen::Vector3d axis(n(rng), n(rng), n(rng));
  axis = axis.cross(direction);
  if (axis.norm() < 1e-9) return direction.normalized();
  return (AngleAxisDeg(Uniform(rng, 0, max_deg), axis) * direction)
      .normalized();
}

Lighting MakeLighting(const Eigen::Vector3d& direction_in_cam,
                      const RenderOptions& render, Rng& rng) {
  Lighting l;
  l.direction_to_light_in_cam =
      Jitter(direction_in_cam, render.light_jitter_deg, rng);
  const double j = render.shading_jitter;
  l.ambient = 0.38 + Uniform(rng, -j, j + 1e-12);
  l.diffuse = 0.7 + Uniform(rng, -j, j + 1e-12);
  return l;
}

cv::Mat Finish(const FrameBuffer& buffer, const RenderOptions& render,
               Rng& rng) {
  const double gain =
      1.0 + Uniform(rng, -render.gain_jitter, render.gain_jitter + 1e-12);
  return FinishImage(buffer, render.blur_sigma_px, render.noise_sigma, gain,
                     rng());
}

cv::Mat IdMask(const FrameBuffer& buffer, uint16_t id) {
  cv::Mat mask;
  cv::compare(buffer.ids(), cv::Scalar(id), mask, cv::CMP_EQ);
  return mask;
}

void CheckRender(const RenderOptions& r) {
  if (r.width < 16 || r.height < 16 || r.width > 10000 || r.height > 10000)
    throw std::invalid_argument("render: image size must be in [16, 10000]");
  if (!(r.focal_px > 0))
    throw std::invalid_argument("render: focal_px must be > 0");
  if (r.noise_sigma < 0 || r.blur_sigma_px < 0 || r.light_jitter_deg < 0 ||
      r.gain_jitter < 0 || r.gain_jitter >= 1 || r.shading_jitter < 0 ||
      r.shading_jitter > 0.3)
    throw std::invalid_argument("render: noise, blur, jitter must be >= 0");
}

void CheckElevations(const std::vector<double>& e) {
  if (e.empty())
    throw std::invalid_argument("at least one elevation is needed");
  for (double v : e)
    if (!(v > -89 && v < 89))
      throw std::invalid_argument("elevations must be in (-89, 89) degrees");
}

// Projects the corners; returns false if any is behind the camera.
bool ProjectedBounds(const std::vector<Eigen::Vector3d>& corners,
                     const Rigid3d& cam_from_object,
                     const CameraIntrinsics& camera, cv::Rect2d* box) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& c : corners) {
    const Eigen::Vector3d p = cam_from_object * c;
    if (p.z() < 1.0) return false;
    const Eigen::Vector2d px = camera.ProjectIdeal(p);
    x0 = std::min(x0, px.x());
    y0 = std::min(y0, px.y());
    x1 = std::max(x1, px.x());
    y1 = std::max(y1, px.y());
  }
  *box = cv::Rect2d(x0, y0, x1 - x0, y1 - y0);
  return true;
}

Scene NewScene(const std::string& layout, uint32_t seed,
               const RenderOptions& render, const ObjectSpec& object,
               const TexturedMesh& mesh) {
  Scene scene;
  scene.layout = layout;
  scene.seed = seed;
  scene.camera = render.Camera();
  scene.object = object;
  scene.object_diameter = mesh.Diameter();
  scene.object_corners = BoundsCorners(mesh);
  return scene;
}

// Covers `fraction` of the object's visible pixels (id 1) with a textured
// board sliding in from a random direction: the board is the band of pixels
// whose coordinate along the direction is below the fraction's quantile,
// bounded across by the silhouette's extent plus a margin.
// An occluder: a strip of card over the object's silhouette, in image
// space, covering the pixels of the silhouette below `threshold` along the
// direction (dx, dy).
struct OccluderStrip {
  double dx = 1, dy = 0;
  double threshold = 0, s_start = 0, t_min = 0, t_max = 0, margin = 0;
  double shade = 1, scale = 1;
};

// The strip that hides `fraction` of the object's pixels (id 1) in the
// buffer; none when nothing is to be hidden.
std::optional<OccluderStrip> PlanOccluder(double fraction, Rng& rng,
                                          const Texture& texture,
                                          const FrameBuffer& buffer) {
  const cv::Mat& ids = buffer.ids();
  OccluderStrip o;
  const double angle = Uniform(rng, 0, 2 * M_PI);
  o.dx = std::cos(angle);
  o.dy = std::sin(angle);
  std::vector<double> along;
  o.t_min = 1e300;
  o.t_max = -1e300;
  for (int y = 0; y < ids.rows; ++y) {
    const uint16_t* row = ids.ptr<uint16_t>(y);
    for (int x = 0; x < ids.cols; ++x) {
      if (row[x] != 1) continue;
      along.push_back(x * o.dx + y * o.dy);
      const double t = -x * o.dy + y * o.dx;
      o.t_min = std::min(o.t_min, t);
      o.t_max = std::max(o.t_max, t);
    }
  }
  if (along.empty() || fraction <= 0) return std::nullopt;
  std::sort(along.begin(), along.end());
  const size_t n = along.size();
  const size_t k = std::min(n, static_cast<size_t>(std::lround(fraction * n)));
  o.threshold = k >= n ? along.back() + 1.0 : along[k];
  o.margin = Uniform(rng, 10, 40);
  o.s_start = along.front() - o.margin;
  o.shade = Uniform(rng, 0.6, 1.0);
  o.scale = Uniform(rng, 1.0, 2.0) / texture.width();
  return o;
}

// Draws the strip, moved by shift_x pixels (a second camera's view of it).
void PaintOccluder(const OccluderStrip& o, const Texture& texture,
                   double shift_x, FrameBuffer* buffer) {
  const cv::Mat& ids = buffer->ids();
  for (int y = 0; y < ids.rows; ++y) {
    cv::Vec3f* color = buffer->color().ptr<cv::Vec3f>(y);
    uint16_t* id = buffer->ids().ptr<uint16_t>(y);
    float* depth = buffer->depth().ptr<float>(y);
    for (int x = 0; x < ids.cols; ++x) {
      const double xs = x - shift_x;
      const double s = xs * o.dx + y * o.dy;
      const double t = -xs * o.dy + y * o.dx;
      if (s >= o.threshold || s < o.s_start || t < o.t_min - o.margin ||
          t > o.t_max + o.margin)
        continue;
      color[x] =
          texture.Sample(static_cast<float>((s - o.s_start) * o.scale),
                         static_cast<float>((t - o.t_min) * o.scale), 0) *
          static_cast<float>(o.shade);
      id[x] = 2;
      depth[x] = 0;
    }
  }
}

std::optional<OccluderStrip> AddOccluder(double fraction, Rng& rng,
                                         const Texture& texture,
                                         FrameBuffer* buffer) {
  std::optional<OccluderStrip> strip =
      PlanOccluder(fraction, rng, texture, *buffer);
  if (strip) PaintOccluder(*strip, texture, 0, buffer);
  return strip;
}

void FillTruthFromBuffer(const FrameBuffer& buffer, int silhouette_pixels,
                         ImageTruth* truth) {
  truth->object_mask = IdMask(buffer, 1);
  truth->visible_pixels = cv::countNonZero(truth->object_mask);
  truth->silhouette_pixels = silhouette_pixels;
  if (silhouette_pixels > 0) {
    truth->visible_fraction =
        static_cast<double>(truth->visible_pixels) / silhouette_pixels;
    truth->occluded_fraction = 1.0 - truth->visible_fraction;
  }
}

nlohmann::json PoseJson(const Rigid3d& pose) {
  const Eigen::Matrix3d r = pose.RotationMatrix();
  nlohmann::json j;
  j["R"] = {r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1),
            r(1, 2), r(2, 0), r(2, 1), r(2, 2)};
  j["t"] = {pose.translation.x(), pose.translation.y(), pose.translation.z()};
  j["q_wxyz"] = {pose.rotation.w(), pose.rotation.x(), pose.rotation.y(),
                 pose.rotation.z()};
  return j;
}

// The board's printed page as a plane in the object frame. MakePlane maps
// texture columns to +x and rows to -y, and the board frame's x runs along
// the page's columns and y down its rows: the board frame is the plane's
// turned half a turn about x, with its origin at the page's board corner.
TexturedMesh MakeBoardMesh(const BoardPlacement& board) {
  const cv::Mat page = DrawBoard(board.spec, board.texture_px_per_mm);
  cv::Mat bgr;
  cv::cvtColor(page, bgr, cv::COLOR_GRAY2BGR);
  auto texture = std::make_shared<Texture>(Texture::FromImage(bgr));
  const double w = board.spec.WidthMm() + 2 * board.spec.margin_mm;
  const double h = board.spec.HeightMm() + 2 * board.spec.margin_mm;
  TexturedMesh mesh = MakePlane(w, h, 8, texture, 1.0);
  mesh.Transform(
      Rigid3d(AngleAxisDeg(board.yaw_deg, {0, 0, 1}),
              Eigen::Vector3d(board.offset_mm.x(), board.offset_mm.y(), 0)));
  return mesh;
}

// Distractor objects, built once (building textures costs more than
// rendering) and reused in random poses; their texture seeds avoid those of
// the scene's own objects.
std::vector<TexturedMesh> MakeDistractorPool(
    int max_distractors, uint32_t seed,
    const std::vector<uint32_t>& object_texture_seeds) {
  std::vector<TexturedMesh> pool;
  if (max_distractors <= 0) return pool;
  Rng pool_rng = ImageRng(seed, -1, 4);
  for (int k = 0; k < 8; ++k) {
    ObjectSpec spec;
    spec.shape = k % 2 ? "box" : "cylinder";
    spec.dimensions = {Uniform(pool_rng, 50, 150), Uniform(pool_rng, 50, 150),
                       Uniform(pool_rng, 50, 180)};
    if (spec.shape == "cylinder") spec.dimensions.y() = spec.dimensions.x();
    // Seeds from a range object specs do not use by default.
    spec.texture_seed = 1000000u + seed * 100u + k;
    while (std::find(object_texture_seeds.begin(), object_texture_seeds.end(),
                     spec.texture_seed) != object_texture_seeds.end())
      spec.texture_seed += 50;
    spec.texture = k % 3 ? TextureStyle::kMixed : TextureStyle::kChecker;
    pool.push_back(MakeObject(spec));
  }
  return pool;
}

// Draws 0..max_count distractors from the pool at random poses and depths in
// [min_depth, max_depth], none overlapping a keep-out box grown by 10
// pixels; buffer ids 3, 4, ... Returns how many were drawn.
// A distractor drawn into a frame: which of the pool, where, its id.
struct PlacedMesh {
  size_t pool_index = 0;
  Rigid3d cam_from_mesh;
  uint16_t id = 0;
};

int AddDistractors(const std::vector<TexturedMesh>& pool, int max_count,
                   double min_depth, double max_depth,
                   const std::vector<cv::Rect2d>& keep_out,
                   const CameraIntrinsics& camera, const Lighting& light,
                   Rng& rng, FrameBuffer* buffer,
                   std::vector<PlacedMesh>* placed = nullptr) {
  if (pool.empty()) return 0;
  std::vector<cv::Rect2d> grown;
  for (cv::Rect2d b : keep_out) {
    b.x -= 10;
    b.y -= 10;
    b.width += 20;
    b.height += 20;
    grown.push_back(b);
  }
  const int count = std::uniform_int_distribution<int>(0, max_count)(rng);
  int drawn = 0;
  for (int k = 0; k < count; ++k) {
    const size_t pick =
        std::uniform_int_distribution<size_t>(0, pool.size() - 1)(rng);
    const TexturedMesh& mesh = pool[pick];
    const std::vector<Eigen::Vector3d> corners = BoundsCorners(mesh);
    for (int attempt = 0; attempt < 30; ++attempt) {
      const double depth = Uniform(rng, min_depth, max_depth);
      const Eigen::Vector2d px(Uniform(rng, 0, camera.width),
                               Uniform(rng, 0, camera.height));
      std::normal_distribution<double> n(0, 1);
      const Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
      const Rigid3d pose(q.normalized(), camera.Unproject(px) * depth);
      cv::Rect2d box;
      if (!ProjectedBounds(corners, pose, camera, &box)) continue;
      if (std::any_of(grown.begin(), grown.end(), [&](const cv::Rect2d& g) {
            return (box & g).area() > 0;
          }))
        continue;
      RenderMesh(mesh, pose, camera, light, static_cast<uint16_t>(3 + k),
                 buffer);
      if (placed) placed->push_back({pick, pose, static_cast<uint16_t>(3 + k)});
      ++drawn;
      break;
    }
  }
  return drawn;
}

nlohmann::json ObjectJson(const ObjectSpec& o) {
  nlohmann::json j = {
      {"id", o.id},
      {"name", o.name},
      {"shape", o.shape},
      {"dimensions", {o.dimensions.x(), o.dimensions.y(), o.dimensions.z()}},
      {"texture_seed", o.texture_seed},
      {"texture", TextureStyleName(o.texture)}};
  if (o.shape == "obj") j["obj_path"] = o.obj_path;
  return j;
}

// Paper thickness: what the board lies on is lowered by this much.
constexpr double kBoardThickness = 0.5;  // mm.

}  // namespace

void BoardPlacement::Check() const {
  spec.Check();
  if (!(texture_px_per_mm > 0.5 && texture_px_per_mm <= 20))
    throw std::invalid_argument(
        "board: texture resolution must be in (0.5, 20]");
  if (!offset_mm.allFinite() || !std::isfinite(yaw_deg))
    throw std::invalid_argument("board: offset and yaw must be finite");
}

Rigid3d BoardPlacement::ObjectFromBoard() const {
  const Rigid3d plane_from_board(
      AngleAxisDeg(180, {1, 0, 0}),
      Eigen::Vector3d(-spec.WidthMm() / 2, spec.HeightMm() / 2, 0));
  const Rigid3d object_from_plane(
      AngleAxisDeg(yaw_deg, {0, 0, 1}),
      Eigen::Vector3d(offset_mm.x(), offset_mm.y(), 0));
  return object_from_plane * plane_from_board;
}

void ObjectSpec::Check() const {
  if (shape != "box" && shape != "cylinder" && shape != "obj")
    throw std::invalid_argument(
        "object shape must be box, cylinder or obj, got '" + shape + "'");
  if (!(dimensions.minCoeff() > 0))
    throw std::invalid_argument("object dimensions must be positive");
  if (shape == "obj" && obj_path.empty())
    throw std::invalid_argument("object shape 'obj' needs a file path");
}

TexturedMesh MakeObject(const ObjectSpec& spec) {
  spec.Check();
  if (spec.shape == "box") {
    return MakeBox(spec.dimensions, spec.texture_seed, spec.texture);
  }
  if (spec.shape == "cylinder") {
    return MakeCylinder(spec.dimensions.x() / 2, spec.dimensions.z(),
                        /*segments=*/48, spec.texture_seed, spec.texture);
  }
  TexturedMesh mesh = LoadObj(spec.obj_path, spec.texture_seed, spec.texture);
  NormalizeToBase(&mesh, spec.dimensions.maxCoeff());
  return mesh;
}

CatalogObjects MakeCatalogObjects(int num_objects, int alike_pairs,
                                  uint32_t seed) {
  if (num_objects < 1)
    throw std::invalid_argument("catalog: at least one object");
  if (alike_pairs < 0 || 2 * alike_pairs > num_objects)
    throw std::invalid_argument(
        "catalog: alike pairs must be between 0 and half the objects");
  Rng rng(seed * 7919u + 17);
  CatalogObjects c;
  const int first_pair = num_objects - 2 * alike_pairs;
  for (int k = 0; k < num_objects; ++k) {
    ObjectSpec o;
    o.id = k + 1;
    char name[16];
    std::snprintf(name, sizeof(name), "obj_%03d", k + 1);
    o.name = name;
    // Texture seeds far from the single-object layouts' small ones.
    o.texture_seed = 1000 + seed * 1000 + static_cast<uint32_t>(k);
    o.shape = k % 5 == 4 && k < first_pair ? "cylinder" : "box";
    o.dimensions = Eigen::Vector3d(Uniform(rng, 70, 180), Uniform(rng, 60, 150),
                                   Uniform(rng, 70, 180));
    if (o.shape == "cylinder") o.dimensions.y() = o.dimensions.x();
    c.alike_of.push_back(-1);
    c.alike_kind.emplace_back();
    if (k >= first_pair && (k - first_pair) % 2 == 1) {
      const ObjectSpec& twin = c.objects[k - 1];
      const bool label = ((k - first_pair) / 2) % 2 == 0;
      o.dimensions = twin.dimensions;
      if (label) {
        // The front and back faces (x by z) keep their size and seed,
        // so their textures are the twin's; the depth differs by a
        // third or more.
        o.texture_seed = twin.texture_seed;
        o.dimensions.y() = twin.dimensions.y() < 100
                               ? twin.dimensions.y() * 1.6
                               : twin.dimensions.y() * 0.6;
      }
      c.alike_of[k] = k - 1;
      c.alike_of[k - 1] = k;
      c.alike_kind[k] = c.alike_kind[k - 1] = label ? "label" : "shape";
    }
    c.objects.push_back(o);
  }
  return c;
}

std::vector<Eigen::Vector3d> BoundsCorners(const TexturedMesh& mesh) {
  const Eigen::Vector3d lo = mesh.Min(), hi = mesh.Max();
  std::vector<Eigen::Vector3d> corners;
  for (int i = 0; i < 8; ++i) {
    corners.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(),
                         i & 4 ? hi.z() : lo.z());
  }
  return corners;
}

SilhouetteAgreement CompareMaskWithHull(
    const cv::Mat& mask, const std::vector<Eigen::Vector2d>& points) {
  std::vector<cv::Point2f> projected;
  for (const auto& p : points) {
    projected.emplace_back(static_cast<float>(p.x()),
                           static_cast<float>(p.y()));
  }
  std::vector<cv::Point2f> hull;
  cv::convexHull(projected, hull);
  SilhouetteAgreement result;
  for (int y = 0; y < mask.rows; ++y) {
    const uchar* row = mask.ptr<uchar>(y);
    for (int x = 0; x < mask.cols; ++x) {
      const double d = cv::pointPolygonTest(hull, cv::Point2f(x, y), true);
      if (row[x]) {
        ++result.mask_pixels;
        result.max_outside_px = std::max(result.max_outside_px, -d);
      } else if (d > 0) {
        result.max_missing_px = std::max(result.max_missing_px, d);
      }
    }
  }
  return result;
}

void RenderOptions::Check() const { CheckRender(*this); }

CameraIntrinsics RenderOptions::Camera() const {
  return CameraIntrinsics::Pinhole(width, height, focal_px);
}

void TurntableOptions::Check() const {
  object.Check();
  render.Check();
  CheckElevations(elevations_deg);
  if (num_views < 1 || num_views > 3600)
    throw std::invalid_argument("turntable: views must be in [1, 3600]");
  if (!(distance > 0) || !(turntable_radius > 0))
    throw std::invalid_argument("turntable: distance and radius must be > 0");
  if (board) board->Check();
}

void WalkaroundOptions::Check() const {
  object.Check();
  render.Check();
  CheckElevations(elevations_deg);
  if (num_views < 1 || num_views > 3600)
    throw std::invalid_argument("walk-around: views must be in [1, 3600]");
  if (!(distance > 0))
    throw std::invalid_argument("walk-around: distance must be > 0");
  if (board) board->Check();
}

Rigid3d TestFramesOptions::RightFromLeft() const {
  // The right camera stands stereo_baseline_mm along the left's x axis,
  // turned about its y axis towards the left's line of sight.
  const Eigen::Quaterniond r =
      AngleAxisDeg(stereo_convergence_deg, Eigen::Vector3d(0, 1, 0));
  return Rigid3d(r, -(r * Eigen::Vector3d(stereo_baseline_mm, 0, 0)));
}

void TestFramesOptions::Check() const {
  object.Check();
  render.Check();
  if (num_frames < 0 || num_negatives < 0 ||
      num_frames + num_negatives > 100000)
    throw std::invalid_argument("frames: counts must be in [0, 100000]");
  if (occlusions.empty())
    throw std::invalid_argument("frames: no occlusion levels");
  for (double o : occlusions)
    if (!(o >= 0 && o <= 1))
      throw std::invalid_argument(
          "frames: occlusion fractions must be in [0, 1]");
  if (!(min_distance > 0) || max_distance < min_distance)
    throw std::invalid_argument("frames: bad distance range");
  if (max_elevation_deg < min_elevation_deg || min_elevation_deg <= -89 ||
      max_elevation_deg >= 89)
    throw std::invalid_argument("frames: bad elevation range");
  if (max_distractors < 0 || max_distractors > 20)
    throw std::invalid_argument("frames: distractors must be in [0, 20]");
  if (!(stereo_baseline_mm >= 0 && stereo_baseline_mm <= 2000) ||
      !(std::abs(stereo_convergence_deg) <= 20))
    throw std::invalid_argument(
        "frames: stereo baseline must be in [0, 2000] mm, convergence in "
        "[-20, 20] degrees");
}

namespace {

// The turntable's disc (moves with the object), checkered or plain, its top
// at z = 0; with a board on it, lowered by the paper's thickness so that
// the board's surface stays at z = 0.
TexturedMesh MakeTurntable(const TurntableOptions& options,
                           double disk_height) {
  TexturedMesh turntable = MakeCylinder(
      options.turntable_radius, disk_height, 64, options.seed * 7919u + 11u,
      options.textured_turntable ? TextureStyle::kChecker
                                 : TextureStyle::kPlain,
      512);
  const double top = options.board ? -kBoardThickness : 0.0;
  turntable.Transform(Rigid3d(Eigen::Quaterniond::Identity(),
                              Eigen::Vector3d(0, 0, top - disk_height)));
  if (options.board) turntable.Append(MakeBoardMesh(*options.board));
  return turntable;
}

// The room (does not move): a clutter-textured wall behind the turntable
// and a noise-textured floor level with the disc's bottom.
TexturedMesh MakeRoom(uint32_t seed, double disk_height) {
  TexturedMesh room;
  room.closed = false;
  auto wall_texture = std::make_shared<Texture>(Texture::FromImage(
      MakeTexture(TextureStyle::kClutter, 1024, 1024, seed * 31u + 5u)));
  auto floor_texture = std::make_shared<Texture>(Texture::FromImage(
      MakeTexture(TextureStyle::kNoise, 1024, 1024, seed * 31u + 6u)));
  TexturedMesh wall = MakePlane(4000, 3000, 12, wall_texture, 3.0);
  // Stand the wall up behind the turntable, facing the camera (-y).
  wall.Transform(
      Rigid3d(AngleAxisDeg(90, {1, 0, 0}), Eigen::Vector3d(0, 900, 1000)));
  TexturedMesh floor = MakePlane(4000, 4000, 16, floor_texture, 4.0);
  floor.Transform(Rigid3d(Eigen::Quaterniond::Identity(),
                          Eigen::Vector3d(0, 0, -disk_height)));
  room.Append(wall);
  room.Append(floor);
  return room;
}

}  // namespace

Scene RenderTurntable(const TurntableOptions& options,
                      std::vector<cv::Mat>* images,
                      std::vector<cv::Mat>* depths) {
  options.Check();
  const TexturedMesh object = MakeObject(options.object);
  Scene scene = NewScene("turntable", options.seed, options.render,
                         options.object, object);
  const CameraIntrinsics& camera = scene.camera;
  const double height = object.Max().z();
  const Eigen::Vector3d target(0, 0, height / 2);
  const double disk_height = 20;
  const TexturedMesh turntable = MakeTurntable(options, disk_height);
  scene.board = options.board;
  const TexturedMesh room = options.textured_background
                                ? MakeRoom(options.seed, disk_height)
                                : TexturedMesh();
  const cv::Vec3f plain_color(0.08f, 0.08f, 0.09f);
  const Eigen::Vector3d light_in_world(-0.4, -0.8, 1.0);

  FrameBuffer buffer(camera.width, camera.height);
  int index = 0;
  for (double elevation : options.elevations_deg) {
    const double e = elevation * M_PI / 180;
    const Eigen::Vector3d eye =
        target +
        options.distance * Eigen::Vector3d(0, -std::cos(e), std::sin(e));
    const Rigid3d cam_from_world = LookAt(eye, target, {0, 0, 1});
    for (int k = 0; k < options.num_views; ++k, ++index) {
      Rng rng = ImageRng(options.seed, index, 1);
      const double angle = 360.0 * k / options.num_views;
      const Rigid3d world_from_object(AngleAxisDeg(angle, {0, 0, 1}),
                                      Eigen::Vector3d::Zero());
      const Rigid3d cam_from_object = cam_from_world * world_from_object;
      const Lighting light = MakeLighting(
          cam_from_world.rotation * light_in_world, options.render, rng);
      buffer.Clear(plain_color);
      if (options.textured_background) {
        RenderMesh(room, cam_from_world, camera, light, 0, &buffer);
      }
      RenderMesh(turntable, cam_from_object, camera, light, 0, &buffer);
      RenderMesh(object, cam_from_object, camera, light, 1, &buffer);

      ImageTruth truth;
      char name[32];
      std::snprintf(name, sizeof(name), "img_%04d.png", index);
      truth.file = name;
      truth.cam_from_object = cam_from_object;
      truth.elevation_deg = elevation;
      // The camera's azimuth in the object frame is minus the table angle.
      truth.azimuth_deg = std::fmod(360.0 - angle, 360.0);
      truth.distance = options.distance;
      const int silhouette = cv::countNonZero(IdMask(buffer, 1));
      FillTruthFromBuffer(buffer, silhouette, &truth);
      scene.images.push_back(truth);
      images->push_back(Finish(buffer, options.render, rng));
      if (depths) depths->push_back(buffer.depth().clone());
    }
  }
  return scene;
}

Scene RenderWalkaround(const WalkaroundOptions& options,
                       std::vector<cv::Mat>* images) {
  options.Check();
  const TexturedMesh object = MakeObject(options.object);
  Scene scene = NewScene("walkaround", options.seed, options.render,
                         options.object, object);
  const CameraIntrinsics& camera = scene.camera;
  const Eigen::Vector3d target(0, 0, object.Max().z() / 2);
  auto table_texture = std::make_shared<Texture>(Texture::FromImage(
      MakeTexture(TextureStyle::kMixed, 1024, 1024, options.seed * 31u + 7u)));
  TexturedMesh table = MakePlane(5000, 5000, 40, table_texture, 10.0);
  if (options.board) {
    table.Transform(Rigid3d(Eigen::Quaterniond::Identity(),
                            Eigen::Vector3d(0, 0, -kBoardThickness)));
    table.Append(MakeBoardMesh(*options.board));
    scene.board = options.board;
  }
  const Eigen::Vector3d light_in_world(-0.3, -0.5, 1.0);
  FrameBuffer buffer(camera.width, camera.height);
  int index = 0;
  for (double elevation : options.elevations_deg) {
    const double e = elevation * M_PI / 180;
    for (int k = 0; k < options.num_views; ++k, ++index) {
      Rng rng = ImageRng(options.seed, index, 2);
      const double azimuth = 360.0 * k / options.num_views;
      const double a = azimuth * M_PI / 180;
      const Eigen::Vector3d eye =
          target + options.distance * Eigen::Vector3d(std::cos(e) * std::cos(a),
                                                      std::cos(e) * std::sin(a),
                                                      std::sin(e));
      const Rigid3d cam_from_object = LookAt(eye, target, {0, 0, 1});
      const Lighting light = MakeLighting(
          cam_from_object.rotation * light_in_world, options.render, rng);
      buffer.Clear(cv::Vec3f(0.85f, 0.75f, 0.65f));
      RenderMesh(table, cam_from_object, camera, light, 0, &buffer);
      RenderMesh(object, cam_from_object, camera, light, 1, &buffer);
      ImageTruth truth;
      char name[32];
      std::snprintf(name, sizeof(name), "img_%04d.png", index);
      truth.file = name;
      truth.cam_from_object = cam_from_object;
      truth.elevation_deg = elevation;
      truth.azimuth_deg = azimuth;
      truth.distance = options.distance;
      FillTruthFromBuffer(buffer, cv::countNonZero(IdMask(buffer, 1)), &truth);
      scene.images.push_back(truth);
      images->push_back(Finish(buffer, options.render, rng));
    }
  }
  return scene;
}

namespace {

// Clears the buffer to a clutter texture of `texture_seed`, or to plain
// grey without clutter.
void ClearBackground(bool clutter, uint32_t texture_seed,
                     const CameraIntrinsics& camera, FrameBuffer* buffer) {
  if (clutter) {
    buffer->Clear(MakeTexture(TextureStyle::kClutter, camera.width,
                              camera.height, texture_seed));
  } else {
    buffer->Clear(cv::Vec3f(0.5f, 0.5f, 0.5f));
  }
}

// A test frame's viewpoint and the object's projected box in it.
struct FrameView {
  Rigid3d cam_from_object;
  cv::Rect2d object_box;
  double azimuth_deg = 0;
  double elevation_deg = 0;
  double distance = 0;
  double roll_deg = 0;
};

// A random viewpoint (of up to 200 tries) that keeps the whole object,
// `margin` pixels in, inside the frame; nullopt when none does.
std::optional<FrameView> RandomView(const TestFramesOptions& options,
                                    const Scene& scene,
                                    const Eigen::Vector3d& centre,
                                    double margin, Rng& rng) {
  const CameraIntrinsics& camera = scene.camera;
  for (int attempt = 0; attempt < 200; ++attempt) {
    const double azimuth = Uniform(rng, 0, 360);
    const double elevation =
        Uniform(rng, options.min_elevation_deg, options.max_elevation_deg);
    const double distance =
        Uniform(rng, options.min_distance, options.max_distance);
    const double roll =
        Uniform(rng, -options.max_roll_deg, options.max_roll_deg);
    const double a = azimuth * M_PI / 180, e = elevation * M_PI / 180;
    const Eigen::Vector3d eye =
        centre + distance * Eigen::Vector3d(std::cos(e) * std::cos(a),
                                            std::cos(e) * std::sin(a),
                                            std::sin(e));
    // Aim near, not at, the centre so the object is not always centred.
    const double spread = 0.25 * distance * camera.width / (2 * camera.fx);
    const Eigen::Vector3d look =
        centre + Eigen::Vector3d(Uniform(rng, -spread, spread),
                                 Uniform(rng, -spread, spread),
                                 Uniform(rng, -spread, spread) * 0.5);
    const Rigid3d cam =
        Rigid3d(AngleAxisDeg(roll, {0, 0, 1}), Eigen::Vector3d::Zero()) *
        LookAt(eye, look, {0, 0, 1});
    cv::Rect2d box;
    if (!ProjectedBounds(scene.object_corners, cam, camera, &box)) continue;
    if (box.x < margin || box.y < margin ||
        box.br().x > camera.width - 1 - margin ||
        box.br().y > camera.height - 1 - margin)
      continue;
    return FrameView{cam, box, azimuth, elevation, distance, roll};
  }
  return std::nullopt;
}

}  // namespace

Scene RenderTestFrames(const TestFramesOptions& options,
                       std::vector<cv::Mat>* images,
                       std::vector<cv::Mat>* depths,
                       std::vector<cv::Mat>* right_images) {
  options.Check();
  const TexturedMesh object = MakeObject(options.object);
  Scene scene =
      NewScene("frames", options.seed, options.render, options.object, object);
  const CameraIntrinsics& camera = scene.camera;
  const Eigen::Vector3d centre(0, 0, object.Max().z() / 2);
  const double margin = 8;  // Pixels between the object and the frame edge.
  const Texture occluder_texture = Texture::FromImage(MakeTexture(
      options.plain_occluders ? TextureStyle::kPlain : TextureStyle::kLabel,
      512, 512, options.seed * 31u + 9u));
  const std::vector<TexturedMesh> distractor_pool = MakeDistractorPool(
      options.max_distractors, options.seed, {options.object.texture_seed});
  FrameBuffer buffer(camera.width, camera.height);
  FrameBuffer right_buffer(camera.width, camera.height);
  const bool stereo = right_images && options.stereo_baseline_mm > 0;
  if (stereo) scene.right_from_left = options.RightFromLeft();
  const int total = options.num_frames + options.num_negatives;
  for (int i = 0; i < total; ++i) {
    Rng rng = ImageRng(options.seed, i, 3);
    const bool present = i < options.num_frames;
    ImageTruth truth;
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%04d.png", i);
    truth.file = name;
    truth.object_present = present;
    ClearBackground(options.clutter_background, options.seed * 100003u + i,
                    camera, &buffer);

    const std::optional<FrameView> view =
        RandomView(options, scene, centre, margin, rng);
    if (!view && present) {
      throw std::runtime_error(
          "frames: cannot fit the object inside the frame; reduce the object "
          "size or increase the distance range");
    }
    if (view) {
      truth.azimuth_deg = view->azimuth_deg;
      truth.elevation_deg = view->elevation_deg;
      truth.distance = view->distance;
      truth.roll_deg = view->roll_deg;
    }
    const FrameView placed = view.value_or(FrameView{});
    truth.cam_from_object = placed.cam_from_object;
    const Lighting light = MakeLighting({0.2, -0.7, -1.0}, options.render, rng);

    // Distractors: other textured objects that never overlap the object's
    // projected box (so the measured occlusion is the occluder's alone).
    std::vector<cv::Rect2d> keep_out;
    if (present) keep_out.push_back(placed.object_box);
    std::vector<PlacedMesh> distractors;
    truth.num_distractors =
        AddDistractors(distractor_pool, options.max_distractors,
                       options.min_distance * 0.8, options.max_distance * 1.2,
                       keep_out, camera, light, rng, &buffer, &distractors);

    std::optional<OccluderStrip> strip;
    if (present) {
      RenderMesh(object, placed.cam_from_object, camera, light, 1, &buffer);
      const int silhouette = cv::countNonZero(IdMask(buffer, 1));
      truth.requested_occlusion =
          options.occlusions[i % options.occlusions.size()];
      strip = AddOccluder(truth.requested_occlusion, rng, occluder_texture,
                          &buffer);
      FillTruthFromBuffer(buffer, silhouette, &truth);
    } else {
      truth.object_mask = cv::Mat::zeros(camera.height, camera.width, CV_8UC1);
    }
    scene.images.push_back(truth);
    images->push_back(Finish(buffer, options.render, rng));
    if (depths) depths->push_back(buffer.depth().clone());
    if (stereo) {
      // The right camera's view of the same scene: its own generator, so
      // the left frames are those of a monocular run. The background is
      // far (the same picture); the occluder card stands at 0.7 of the
      // object's distance.
      Rng right_rng = ImageRng(options.seed, i, 7);
      const Rigid3d& rig = *scene.right_from_left;
      ClearBackground(options.clutter_background, options.seed * 100003u + i,
                      camera, &right_buffer);
      for (const PlacedMesh& m : distractors)
        RenderMesh(distractor_pool[m.pool_index], rig * m.cam_from_mesh, camera,
                   light, m.id, &right_buffer);
      if (present) {
        RenderMesh(object, rig * placed.cam_from_object, camera, light, 1,
                   &right_buffer);
        if (strip) {
          const Eigen::Vector3d c = placed.cam_from_object * centre * 0.7;
          const double shift =
              camera.ProjectIdeal(rig * c).x() - camera.ProjectIdeal(c).x();
          PaintOccluder(*strip, occluder_texture, shift, &right_buffer);
        }
      }
      right_images->push_back(Finish(right_buffer, options.render, right_rng));
    }
  }
  return scene;
}

void MultiFramesOptions::Check() const {
  render.Check();
  if (objects.empty())
    throw std::invalid_argument("multi: at least one object is needed");
  for (size_t i = 0; i < objects.size(); ++i) {
    objects[i].Check();
    for (size_t j = 0; j < i; ++j)
      if (objects[j].id == objects[i].id)
        throw std::invalid_argument("multi: object ids must differ (" +
                                    std::to_string(objects[i].id) + ")");
  }
  if (num_frames < 0 || num_frames > 100000)
    throw std::invalid_argument("multi: frame count must be in [0, 100000]");
  if (max_instances < 1 || max_instances > 4)
    throw std::invalid_argument("multi: max instances must be in [1, 4]");
  if (objects_per_frame < 0 || objects_per_frame > 30 ||
      objects_per_frame > static_cast<int>(objects.size()))
    throw std::invalid_argument(
        "multi: objects per frame must be in [0, 30] and at most the "
        "objects given");
  if (objects_per_frame == 0 && objects.size() * max_instances > 12)
    throw std::invalid_argument(
        "multi: at most 12 copies per frame (objects x max instances); "
        "with more objects, show some of them per frame (objects per "
        "frame)");
  if (!(min_distance > 0) || max_distance < min_distance)
    throw std::invalid_argument("multi: bad distance range");
  if (max_elevation_deg < min_elevation_deg || min_elevation_deg <= 0 ||
      max_elevation_deg >= 89)
    throw std::invalid_argument(
        "multi: elevations must be in (0, 89) degrees, min <= max");
  if (!(table_radius > 0) || min_gap < 0 || max_roll_deg < 0)
    throw std::invalid_argument(
        "multi: table radius must be > 0, gap and roll >= 0");
  if (max_distractors < 0 || max_distractors > 20)
    throw std::invalid_argument("multi: distractors must be in [0, 20]");
}

namespace {

// The object index of each copy in multi frame i: the digits, base
// max_instances + 1, of the frame's number among all combinations of copy
// counts.
std::vector<int> CopiesOfFrame(int i, int num_objects, int max_instances,
                               int objects_per_frame) {
  if (objects_per_frame > 0) {
    // Objects in turn: frame i shows objects i * m, ..., i * m + m - 1
    // (modulo their number), each once.
    std::vector<int> copies;
    for (int j = 0; j < objects_per_frame; ++j)
      copies.push_back(static_cast<int>(
          (static_cast<int64_t>(i) * objects_per_frame + j) % num_objects));
    return copies;
  }
  int combinations = 1;
  for (int k = 0; k < num_objects; ++k) combinations *= max_instances + 1;
  std::vector<int> copies;
  for (int k = 0, c = i % combinations; k < num_objects;
       ++k, c /= max_instances + 1)
    for (int m = 0; m < c % (max_instances + 1); ++m) copies.push_back(k);
  return copies;
}

// One try at footprints on the table (world z = 0) for the copies, apart
// by the gap (up to 200 tries per copy): world_from_copy, or nullopt when a
// copy finds no room.
std::optional<std::vector<Rigid3d>> PlaceFootprints(
    const MultiFramesOptions& options, const std::vector<int>& copies,
    Rng& rng) {
  std::vector<Rigid3d> world_from_copy(copies.size());
  std::vector<Eigen::Vector3d> centres;  // x, y, footprint radius.
  for (size_t c = 0; c < copies.size(); ++c) {
    const Eigen::Vector3d& d = options.objects[copies[c]].dimensions;
    const double radius = 0.5 * std::hypot(d.x(), d.y());
    bool fits = false;
    for (int attempt = 0; attempt < 200 && !fits; ++attempt) {
      const double r = options.table_radius * std::sqrt(Uniform(rng, 0, 1));
      const double a = Uniform(rng, 0, 2 * M_PI);
      const Eigen::Vector3d p(r * std::cos(a), r * std::sin(a), radius);
      fits = std::all_of(centres.begin(), centres.end(), [&](auto& q) {
        return std::hypot(p.x() - q.x(), p.y() - q.y()) >=
               p.z() + q.z() + options.min_gap;
      });
      if (fits) centres.push_back(p);
    }
    if (!fits) return std::nullopt;
    world_from_copy[c] =
        Rigid3d(AngleAxisDeg(Uniform(rng, 0, 360), {0, 0, 1}),
                Eigen::Vector3d(centres.back().x(), centres.back().y(), 0));
  }
  return world_from_copy;
}

// The copies' poses in the camera and their projected boxes.
struct CopyViews {
  std::vector<Rigid3d> cam_from_copy;
  std::vector<cv::Rect2d> boxes;
};

// A viewpoint (of up to 100 tries) aimed at the middle of the copies that
// keeps every copy `margin` pixels inside the frame; nullopt when none does.
std::optional<CopyViews> ViewOfCopies(
    const MultiFramesOptions& options, const Scene& scene,
    const std::vector<int>& copies, const std::vector<Rigid3d>& world_from_copy,
    double margin, Rng& rng) {
  const CameraIntrinsics& camera = scene.camera;
  Eigen::Vector3d group = Eigen::Vector3d::Zero();
  double height = 0;
  for (size_t c = 0; c < copies.size(); ++c) {
    group += world_from_copy[c].translation;
    height = std::max(height, options.objects[copies[c]].dimensions.z());
  }
  group = group / copies.size() + Eigen::Vector3d(0, 0, height / 2);
  CopyViews views{std::vector<Rigid3d>(copies.size()),
                  std::vector<cv::Rect2d>(copies.size())};
  for (int attempt = 0; attempt < 100; ++attempt) {
    const double a = Uniform(rng, 0, 2 * M_PI);
    const double e =
        Uniform(rng, options.min_elevation_deg, options.max_elevation_deg) *
        M_PI / 180;
    const double distance =
        Uniform(rng, options.min_distance, options.max_distance);
    const Eigen::Vector3d eye =
        group + distance * Eigen::Vector3d(std::cos(e) * std::cos(a),
                                           std::cos(e) * std::sin(a),
                                           std::sin(e));
    const Rigid3d cam_from_world =
        Rigid3d(AngleAxisDeg(
                    Uniform(rng, -options.max_roll_deg, options.max_roll_deg),
                    {0, 0, 1}),
                Eigen::Vector3d::Zero()) *
        LookAt(eye, group, {0, 0, 1});
    bool placed = true;
    for (size_t c = 0; c < copies.size() && placed; ++c) {
      views.cam_from_copy[c] = cam_from_world * world_from_copy[c];
      const cv::Rect2d& b = views.boxes[c];
      placed =
          ProjectedBounds(scene.objects[copies[c]].corners,
                          views.cam_from_copy[c], camera, &views.boxes[c]) &&
          b.x >= margin && b.y >= margin &&
          b.br().x <= camera.width - 1 - margin &&
          b.br().y <= camera.height - 1 - margin;
    }
    if (placed) return views;
  }
  return std::nullopt;
}

// Footprints and a viewpoint for the copies (up to 50 footprint layouts);
// throws when they do not fit.
CopyViews PlaceCopies(const MultiFramesOptions& options, const Scene& scene,
                      const std::vector<int>& copies, double margin, Rng& rng) {
  if (copies.empty()) return {};
  for (int layout = 0; layout < 50; ++layout) {
    const std::optional<std::vector<Rigid3d>> world_from_copy =
        PlaceFootprints(options, copies, rng);
    if (!world_from_copy) continue;
    std::optional<CopyViews> views =
        ViewOfCopies(options, scene, copies, *world_from_copy, margin, rng);
    if (views) return *std::move(views);
  }
  throw std::runtime_error(
      "multi: cannot fit " + std::to_string(copies.size()) +
      " copies inside the frame; increase the distance range or reduce "
      "the table radius");
}

// Draws copy c with buffer id 100 + c into `buffer`, and alone into
// `alone` for its silhouette; returns its truth but for visibility.
InstanceTruth RenderCopy(const MultiFramesOptions& options,
                         const TexturedMesh& mesh, int object_index, size_t c,
                         const Rigid3d& cam_from_copy,
                         const CameraIntrinsics& camera, const Lighting& light,
                         FrameBuffer* buffer, FrameBuffer* alone) {
  const uint16_t id = static_cast<uint16_t>(100 + c);
  RenderMesh(mesh, cam_from_copy, camera, light, id, buffer);
  alone->Clear(cv::Vec3f(0, 0, 0));
  RenderMesh(mesh, cam_from_copy, camera, light, id, alone);
  const ObjectSpec& spec = options.objects[object_index];
  InstanceTruth copy;
  copy.object_id = spec.id;
  copy.object_name = spec.name;
  copy.cam_from_object = cam_from_copy;
  copy.silhouette_pixels = cv::countNonZero(IdMask(*alone, id));
  const Eigen::Vector3d v = cam_from_copy.SourceCentreOfTarget() -
                            Eigen::Vector3d(0, 0, spec.dimensions.z() / 2);
  copy.distance = v.norm();
  copy.elevation_deg = std::asin(v.z() / v.norm()) * 180 / M_PI;
  copy.azimuth_deg = std::atan2(v.y(), v.x()) * 180 / M_PI;
  return copy;
}

// Visible pixels once every copy is drawn (later copies may hide earlier
// ones, and the other way round): the frame's object mask (copy c + 1) and
// each copy's visible pixels and occluded fraction.
void FillVisibility(const FrameBuffer& buffer, const CameraIntrinsics& camera,
                    ImageTruth* truth) {
  truth->object_mask = cv::Mat::zeros(camera.height, camera.width, CV_8UC1);
  for (size_t c = 0; c < truth->instances.size(); ++c) {
    InstanceTruth& copy = truth->instances[c];
    const cv::Mat visible = IdMask(buffer, static_cast<uint16_t>(100 + c));
    truth->object_mask.setTo(cv::Scalar(static_cast<double>(c + 1)), visible);
    copy.visible_pixels = cv::countNonZero(visible);
    copy.occluded_fraction =
        copy.silhouette_pixels > 0
            ? 1.0 - static_cast<double>(copy.visible_pixels) /
                        copy.silhouette_pixels
            : 1.0;
  }
}

}  // namespace

Scene RenderMultiFrames(const MultiFramesOptions& options,
                        std::vector<cv::Mat>* images) {
  options.Check();
  Scene scene;
  scene.layout = "multi";
  scene.seed = options.seed;
  scene.camera = options.render.Camera();
  const CameraIntrinsics& camera = scene.camera;
  std::vector<TexturedMesh> meshes;
  std::vector<uint32_t> texture_seeds;
  for (const ObjectSpec& spec : options.objects) {
    meshes.push_back(MakeObject(spec));
    scene.objects.push_back(
        {spec, meshes.back().Diameter(), BoundsCorners(meshes.back())});
    texture_seeds.push_back(spec.texture_seed);
  }
  const std::vector<TexturedMesh> distractor_pool =
      MakeDistractorPool(options.max_distractors, options.seed, texture_seeds);
  const int n = static_cast<int>(meshes.size());
  const double margin = 8;  // Pixels between any copy and the frame edge.
  FrameBuffer buffer(camera.width, camera.height);
  FrameBuffer alone(camera.width, camera.height);
  for (int i = 0; i < options.num_frames; ++i) {
    Rng rng = ImageRng(options.seed, i, 5);
    ImageTruth truth;
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%04d.png", i);
    truth.file = name;
    const std::vector<int> copies =
        CopiesOfFrame(i, n, options.max_instances, options.objects_per_frame);
    truth.object_present = !copies.empty();
    const CopyViews views = PlaceCopies(options, scene, copies, margin, rng);
    const Lighting light = MakeLighting({0.2, -0.7, -1.0}, options.render, rng);
    ClearBackground(options.clutter_background, options.seed * 100019u + i,
                    camera, &buffer);
    truth.num_distractors = AddDistractors(
        distractor_pool, options.max_distractors, options.min_distance * 0.8,
        options.max_distance * 1.2, views.boxes, camera, light, rng, &buffer);
    for (size_t c = 0; c < copies.size(); ++c) {
      truth.instances.push_back(RenderCopy(options, meshes[copies[c]],
                                           copies[c], c, views.cam_from_copy[c],
                                           camera, light, &buffer, &alone));
    }
    FillVisibility(buffer, camera, &truth);
    scene.images.push_back(truth);
    images->push_back(Finish(buffer, options.render, rng));
  }
  return scene;
}

ObjectSpec ReadSceneObject(const std::string& scene_json_path) {
  std::ifstream in(scene_json_path);
  if (!in) throw std::runtime_error(scene_json_path + ": cannot open");
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    const nlohmann::json& o = j.at("object");
    ObjectSpec spec;
    spec.id = o.at("id").get<int>();
    spec.name = o.at("name").get<std::string>();
    spec.shape = o.at("shape").get<std::string>();
    const auto d = o.at("dimensions").get<std::vector<double>>();
    if (d.size() != 3) throw std::runtime_error("dimensions need 3 values");
    spec.dimensions = Eigen::Vector3d(d[0], d[1], d[2]);
    spec.texture_seed = o.at("texture_seed").get<uint32_t>();
    spec.texture = ParseTextureStyle(o.at("texture").get<std::string>());
    if (spec.shape == "obj")
      spec.obj_path = o.at("obj_path").get<std::string>();
    spec.Check();
    return spec;
  } catch (const std::exception& e) {
    throw std::runtime_error(scene_json_path +
                             ": no object description: " + e.what());
  }
}

namespace {

nlohmann::json CameraJson(const CameraIntrinsics& camera) {
  return {{"width", camera.width},
          {"height", camera.height},
          {"fx", camera.fx},
          {"fy", camera.fy},
          {"cx", camera.cx},
          {"cy", camera.cy},
          {"distortion", camera.distortion}};
}

// An object's description with its diameter and bounding-box corners.
nlohmann::json SceneObjectJson(const ObjectSpec& spec, double diameter,
                               const std::vector<Eigen::Vector3d>& corners) {
  nlohmann::json corner_list = nlohmann::json::array();
  for (const auto& c : corners) corner_list.push_back({c.x(), c.y(), c.z()});
  nlohmann::json j = ObjectJson(spec);
  j["diameter"] = diameter;
  j["bounds_corners"] = corner_list;
  return j;
}

nlohmann::json BoardJson(const BoardPlacement& board) {
  const BoardSpec& b = board.spec;
  return {{"type", "charuco"},
          {"squares_x", b.squares_x},
          {"squares_y", b.squares_y},
          {"square_mm", b.square_mm},
          {"marker_mm", b.marker_mm},
          {"dictionary", b.dictionary},
          {"margin_mm", b.margin_mm},
          {"offset_mm", {board.offset_mm.x(), board.offset_mm.y()}},
          {"yaw_deg", board.yaw_deg},
          {"object_from_board", PoseJson(board.ObjectFromBoard())}};
}

nlohmann::json InstancesJson(const std::vector<InstanceTruth>& instances) {
  nlohmann::json copies = nlohmann::json::array();
  for (const InstanceTruth& c : instances) {
    copies.push_back({{"object_id", c.object_id},
                      {"object_name", c.object_name},
                      {"cam_from_object", PoseJson(c.cam_from_object)},
                      {"occluded_fraction", c.occluded_fraction},
                      {"silhouette_pixels", c.silhouette_pixels},
                      {"visible_pixels", c.visible_pixels},
                      {"elevation_deg", c.elevation_deg},
                      {"azimuth_deg", c.azimuth_deg},
                      {"distance", c.distance}});
  }
  return copies;
}

// One image's truth: the one object's pose and visibility (`object_id`),
// or for the multi layout every copy's.
nlohmann::json ImageJson(const ImageTruth& t, bool multi, int object_id) {
  nlohmann::json e;
  e["file"] = t.file;
  e["object_present"] = t.object_present;
  if (t.object_present && !multi) {
    e["object_id"] = object_id;
    e["cam_from_object"] = PoseJson(t.cam_from_object);
    e["requested_occlusion"] = t.requested_occlusion;
    e["occluded_fraction"] = t.occluded_fraction;
    e["visible_fraction"] = t.visible_fraction;
    e["silhouette_pixels"] = t.silhouette_pixels;
    e["visible_pixels"] = t.visible_pixels;
    e["azimuth_deg"] = t.azimuth_deg;
    e["elevation_deg"] = t.elevation_deg;
    e["distance"] = t.distance;
    e["roll_deg"] = t.roll_deg;
  }
  if (multi) e["instances"] = InstancesJson(t.instances);
  e["num_distractors"] = t.num_distractors;
  return e;
}

}  // namespace

nlohmann::json Scene::ToJson() const {
  const bool multi = layout == "multi";
  nlohmann::json j;
  j["format"] = "siftcloud-synthetic-scene";
  j["version"] = 1;
  j["layout"] = layout;
  j["seed"] = seed;
  j["units"] = "mm";
  j["pose_convention"] = "x_cam = R * X_object + t; R row-major";
  j["pixel_convention"] = "centre of the top-left pixel is (0, 0)";
  j["camera"] = CameraJson(camera);
  if (multi) {
    nlohmann::json objs = nlohmann::json::array();
    for (const SceneObject& o : objects)
      objs.push_back(SceneObjectJson(o.spec, o.diameter, o.corners));
    j["objects"] = objs;
  } else {
    j["object"] = SceneObjectJson(object, object_diameter, object_corners);
  }
  if (board) j["board"] = BoardJson(*board);
  nlohmann::json list = nlohmann::json::array();
  for (const ImageTruth& t : images)
    list.push_back(ImageJson(t, multi, object.id));
  j["images"] = list;
  return j;
}

void WriteScene(const std::string& folder, const Scene& scene,
                const std::vector<cv::Mat>& images, bool write_masks) {
  namespace fs = std::filesystem;
  if (images.size() != scene.images.size()) {
    throw std::invalid_argument("WriteScene: images and truth differ in count");
  }
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec)
    throw std::runtime_error(folder +
                             ": cannot create folder: " + ec.message());
  if (write_masks) {
    fs::create_directories(fs::path(folder) / "masks", ec);
    if (ec)
      throw std::runtime_error(folder +
                               "/masks: cannot create folder: " + ec.message());
  }
  for (size_t i = 0; i < images.size(); ++i) {
    std::vector<uchar> png;
    if (!cv::imencode(".png", images[i], png)) {
      throw std::runtime_error(scene.images[i].file + ": PNG encoding failed");
    }
    WriteFileAtomic((fs::path(folder) / scene.images[i].file).string(),
                    std::string_view(reinterpret_cast<const char*>(png.data()),
                                     png.size()));
    if (write_masks && !scene.images[i].object_mask.empty()) {
      std::vector<uchar> mask_png;
      cv::imencode(".png", scene.images[i].object_mask, mask_png);
      WriteFileAtomic(
          (fs::path(folder) / "masks" / (scene.images[i].file + ".png"))
              .string(),
          std::string_view(reinterpret_cast<const char*>(mask_png.data()),
                           mask_png.size()));
    }
  }
  WriteCalibration((fs::path(folder) / "camera.yaml").string(), scene.camera);
  WriteFileAtomic((fs::path(folder) / "scene.json").string(),
                  scene.ToJson().dump(1) + "\n");
}

}  // namespace scm::synth
