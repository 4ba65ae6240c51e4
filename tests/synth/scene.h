#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/board.h"
#include "common/camera.h"
#include "common/rigid3.h"
#include "tests/synth/mesh.h"
#include "tests/synth/render.h"

namespace scm::synth {

// What object to render. Units are millimetres throughout the renderer.
struct ObjectSpec {
  std::string shape = "box";  // "box", "cylinder" or "obj".
  // Box: x, y, z extents; cylinder: diameter, diameter, height. For "obj"
  // the mesh is scaled so its largest extent is dimensions.maxCoeff().
  Eigen::Vector3d dimensions = Eigen::Vector3d(120, 90, 160);
  std::string obj_path;       // For shape == "obj".
  uint32_t texture_seed = 1;  // Same seed, same textures.
  TextureStyle texture = TextureStyle::kMixed;
  std::string name = "box";  // Recorded in scene.json.
  int id = 1;                // Object id recorded in scene.json.

  void Check() const;
};

// Builds the mesh of an object; its frame has the base centre at the origin
// and z up.
TexturedMesh MakeObject(const ObjectSpec& spec);

// A catalog of distinct objects: boxes (and every fifth a cylinder) of
// random sizes (60-180 mm) and texture seeds, named obj_001, obj_002, ...
// with ids 1, 2, .... The last 2 * alike_pairs objects are alike pairs,
// (obj_k, obj_k+1) each, alternately of two kinds: "label", the same
// front and back labels (texture seed, width, height) on boxes of other
// depths, and "shape", the same box with other labels. `alike_of[k]` is
// the index of object k's twin, or -1.
struct CatalogObjects {
  std::vector<ObjectSpec> objects;
  std::vector<int> alike_of;
  std::vector<std::string> alike_kind;  // "label", "shape" or "".
};
CatalogObjects MakeCatalogObjects(int num_objects, int alike_pairs,
                                  uint32_t seed);

// The eight corners of the object's axis-aligned bounds, in object frame.
std::vector<Eigen::Vector3d> BoundsCorners(const TexturedMesh& mesh);

// How well a rendered silhouette agrees with the projection of the ground
// truth: for a convex object wholly in view and unoccluded, the silhouette is
// the convex hull of its projected corners.
struct SilhouetteAgreement {
  double max_outside_px =
      0;  // Worst distance of a mask pixel outside the hull.
  double max_missing_px = 0;  // Worst depth inside the hull of a pixel missing
                              // from the mask.
  int mask_pixels = 0;
};
SilhouetteAgreement CompareMaskWithHull(
    const cv::Mat& mask, const std::vector<Eigen::Vector2d>& points);

// A printed ChArUco board lying flat under the object (on the turntable top
// or the table), its printed side up.
struct BoardPlacement {
  BoardSpec spec;
  // Where the board's centre lies in the object frame (z = 0 plane), mm,
  // and its rotation about the object's z axis, degrees.
  Eigen::Vector2d offset_mm = Eigen::Vector2d::Zero();
  double yaw_deg = 0;
  double texture_px_per_mm = 6;  // Resolution of the rendered page.

  void Check() const;
  // The board frame (BoardSpec corners) in the object frame.
  Rigid3d ObjectFromBoard() const;
};

// Sensor and lighting options shared by all layouts.
struct RenderOptions {
  int width = 640;               // Pixels.
  int height = 480;              // Pixels.
  double focal_px = 600;         // Focal length in pixels (square pixels).
  double noise_sigma = 2.0;      // Sensor noise, 8-bit grey levels.
  double blur_sigma_px = 0.5;    // Optical blur, pixels (0 = none).
  double light_jitter_deg = 25;  // Random light direction spread per image.
  double gain_jitter = 0.1;      // Random exposure gain spread (+/-).
  // Random spread of the ambient and diffuse light strengths (+/-).
  double shading_jitter = 0.08;

  void Check() const;
  CameraIntrinsics Camera() const;
};

// (a) Fixed camera, object rotating on a visible turntable.
struct TurntableOptions {
  ObjectSpec object;
  RenderOptions render;
  int num_views = 36;                         // Steps per elevation.
  std::vector<double> elevations_deg = {25};  // Camera elevations.
  double distance = 450;                      // Camera to object centre, mm.
  bool textured_background = true;            // Static textured wall and floor.
  bool textured_turntable = true;       // Turntable top carries a texture.
  double turntable_radius = 160;        // mm.
  std::optional<BoardPlacement> board;  // On the turntable top.
  uint32_t seed = 1;

  void Check() const;
};

// (b) Static object on a textured table, camera on a ring or hemisphere.
struct WalkaroundOptions {
  ObjectSpec object;
  RenderOptions render;
  int num_views = 36;  // Azimuth steps per elevation.
  std::vector<double> elevations_deg = {20, 40};
  double distance = 450;                // mm.
  std::optional<BoardPlacement> board;  // On the table under the object.
  uint32_t seed = 1;

  void Check() const;
};

// (c) Random test frames: cluttered backgrounds, distractors, occluders,
// negatives.
struct TestFramesOptions {
  ObjectSpec object;
  RenderOptions render;
  int num_frames = 50;    // Frames with the object.
  int num_negatives = 0;  // Frames without it.
  // Requested occluded fraction of the object's silhouette, cycled over the
  // frames (0 = no occluder).
  std::vector<double> occlusions = {0.0};
  double min_distance = 350, max_distance = 800;  // mm.
  double min_elevation_deg = 5, max_elevation_deg = 70;
  double max_roll_deg = 30;  // In-plane rotation spread (+/-).
  int max_distractors = 3;   // Other objects per frame (0..max).
  bool clutter_background = true;
  // Occluders of one flat colour instead of a label texture (a blank card
  // in front of the object).
  bool plain_occluders = false;
  // Stereo (with right images asked for): a second camera of the same
  // intrinsics, stereo_baseline_mm to the right, turned towards the first
  // by stereo_convergence_deg.
  double stereo_baseline_mm = 0;
  double stereo_convergence_deg = 0;
  uint32_t seed = 1;

  void Check() const;
  // x_right = R x_left + T of the stereo pair (millimetres).
  Rigid3d RightFromLeft() const;
};

// (d) Several modelled objects per frame, for precision and recall with
// several models: each object appears 0..max_instances times (the frames
// cycle through every combination of counts, the empty one included),
// standing upright side by side at random places and headings on a table,
// seen from a random viewpoint over a cluttered background with
// distractors. The objects may hide each other; each copy's hidden fraction
// is measured.
struct MultiFramesOptions {
  std::vector<ObjectSpec> objects;  // Distinct ids.
  RenderOptions render;
  int num_frames = 60;
  int max_instances = 2;  // Copies of one object.
  // 0: the frames cycle through the combinations of copies (above); N > 0:
  // frame i shows objects iN, ..., iN + N - 1 (modulo their number), one
  // copy each, so every object appears equally often (catalogs).
  int objects_per_frame = 0;
  double min_distance = 500, max_distance = 900;  // To the group's centre, mm.
  double min_elevation_deg = 15, max_elevation_deg = 60;
  double max_roll_deg = 15;   // In-plane rotation spread (+/-).
  double table_radius = 260;  // Objects stand within this disc, mm.
  double min_gap = 15;        // Between neighbouring footprints, mm.
  int max_distractors = 2;    // Other objects per frame (0..max).
  bool clutter_background = true;
  uint32_t seed = 1;

  void Check() const;
};

// One copy of an object in a multi-object frame.
struct InstanceTruth {
  int object_id = 0;
  std::string object_name;
  Rigid3d cam_from_object;
  double occluded_fraction = 0;  // Hidden / silhouette pixels.
  int silhouette_pixels = 0;     // The copy's pixels when drawn alone.
  int visible_pixels = 0;        // Its pixels in the final image.
  // The camera seen from the copy's centre: elevation above its x-y plane,
  // azimuth from its x axis (degrees), distance (mm).
  double elevation_deg = 0, azimuth_deg = 0, distance = 0;
};

// Ground truth of one rendered image.
struct ImageTruth {
  std::string file;
  bool object_present = true;
  Rigid3d cam_from_object;
  double requested_occlusion = 0;
  double occluded_fraction = 0;  // Measured: hidden / silhouette pixels.
  double visible_fraction = 0;   // Measured: visible / silhouette pixels
                                 // (1 - occluded_fraction).
  int silhouette_pixels = 0;     // Object pixels without occluders.
  int visible_pixels = 0;        // Object pixels in the final image.
  double elevation_deg = 0, azimuth_deg = 0, distance = 0, roll_deg = 0;
  int num_distractors = 0;
  std::vector<InstanceTruth> instances;  // Layout "multi" only.
  cv::Mat object_mask;  // Visible object pixels (255), not saved
                        // in scene.json; written as a mask file
                        // when requested. Layout "multi": copy k's
                        // visible pixels are k + 1.
};

// An object of a multi-object scene.
struct SceneObject {
  ObjectSpec spec;
  double diameter = 0;
  std::vector<Eigen::Vector3d> corners;  // Bounds, object frame.
};

struct Scene {
  std::string layout;
  uint32_t seed = 0;
  CameraIntrinsics camera;
  ObjectSpec object;
  double object_diameter = 0;
  std::vector<Eigen::Vector3d> object_corners;
  std::vector<ImageTruth> images;
  std::optional<BoardPlacement> board;
  // Layout "multi": its objects (`object` above is then unused).
  std::vector<SceneObject> objects;
  // Stereo test frames: the right camera's pose from the left's (mm); the
  // right camera has the same intrinsics.
  std::optional<Rigid3d> right_from_left;

  nlohmann::json ToJson() const;
};

// Renders a layout into memory: images[i] and scene.images[i] correspond.
// Progress callbacks are not needed: 640x480 frames take milliseconds.
// With `depths`, each photo's camera-frame depth too (as RenderTestFrames).
Scene RenderTurntable(const TurntableOptions& options,
                      std::vector<cv::Mat>* images,
                      std::vector<cv::Mat>* depths = nullptr);
Scene RenderWalkaround(const WalkaroundOptions& options,
                       std::vector<cv::Mat>* images);
// With `depths`, each frame's exact camera-frame depth too (CV_32F,
// millimetres, +inf where nothing was drawn; depth_sensor.h makes sensor
// frames of it).
// With `right_images` and options.stereo_baseline_mm > 0, the stereo pair's
// right frames too (the left ones are those of a monocular run).
Scene RenderTestFrames(const TestFramesOptions& options,
                       std::vector<cv::Mat>* images,
                       std::vector<cv::Mat>* depths = nullptr,
                       std::vector<cv::Mat>* right_images = nullptr);
Scene RenderMultiFrames(const MultiFramesOptions& options,
                        std::vector<cv::Mat>* images);

// The object a synthetic scene.json (a training set, say) shows, so that
// other scenes can render it again. Throws std::runtime_error naming the
// file.
ObjectSpec ReadSceneObject(const std::string& scene_json_path);

// Writes images (PNG), scene.json and camera.yaml (OpenCV calibration) into
// folder (created if needed), and with write_masks a masks/ folder with
// <image name>.png object masks (COLMAP's convention). Files are written
// atomically. Throws std::runtime_error naming the failing path.
void WriteScene(const std::string& folder, const Scene& scene,
                const std::vector<cv::Mat>& images, bool write_masks);

}  // namespace scm::synth
