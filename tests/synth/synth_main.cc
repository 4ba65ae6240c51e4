// scm-synth: renders synthetic photo sets with exact ground truth.
//
//   scm-synth turntable --out DIR [--views 36] [--elevations 25,40] ...
//   scm-synth walkaround --out DIR [--views 36] [--elevations 20,40] ...
//   scm-synth frames --out DIR [--count 50] [--negatives 10]
//                    [--occlusions 0,0.2,0.4] ...
//   scm-synth multi --out DIR --objects-from A/scene.json,B/scene.json
//                   [--count 60] [--max-instances 2] ...
//   scm-synth catalog --out DIR [--objects 10] [--alike-pairs 1] ...
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <set>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/catalog.h"
#include "common/file_util.h"
#include "tests/synth/depth_sensor.h"
#include "tests/synth/scene.h"

namespace {

using scm::synth::ObjectSpec;
using scm::synth::RenderOptions;

struct BoardArgs {
  std::string path;
  std::vector<double> offset = {0, 0};
  double yaw_deg = 0;
};

void AddBoard(CLI::App* app, BoardArgs* b, const std::string& where) {
  app->add_option("--board", b->path,
                  "Put this ChArUco board (scm-board's YAML) " + where)
      ->check(CLI::ExistingFile);
  app->add_option("--board-offset", b->offset,
                  "Board centre in the object frame, mm: x,y")
      ->delimiter(',')
      ->expected(2)
      ->capture_default_str();
  app->add_option("--board-yaw", b->yaw_deg,
                  "Board rotation about the object's z axis, degrees")
      ->capture_default_str();
}

std::optional<scm::synth::BoardPlacement> MakeBoard(const BoardArgs& b) {
  if (b.path.empty()) return std::nullopt;
  scm::synth::BoardPlacement placement;
  placement.spec = scm::ReadBoard(b.path);
  placement.offset_mm = Eigen::Vector2d(b.offset[0], b.offset[1]);
  placement.yaw_deg = b.yaw_deg;
  return placement;
}

struct CommonArgs {
  std::string out;
  std::string shape = "box";
  std::string obj_path;
  std::vector<double> size = {120, 90, 160};
  uint32_t texture_seed = 1;
  std::string texture = "mixed";
  uint32_t seed = 1;
  bool masks = false;
  RenderOptions render;
};

// The image size and focal length options every layout has.
void AddFrameSize(CLI::App* app, RenderOptions* render) {
  app->add_option("--width", render->width, "Image width, pixels")
      ->capture_default_str();
  app->add_option("--height", render->height, "Image height, pixels")
      ->capture_default_str();
  app->add_option("--focal", render->focal_px, "Focal length, pixels")
      ->capture_default_str();
}

void AddCommon(CLI::App* app, CommonArgs* a) {
  app->add_option("--out", a->out, "Output folder (created if needed)")
      ->required();
  app->add_option("--object", a->shape, "Object shape: box, cylinder or obj")
      ->check(CLI::IsMember({"box", "cylinder", "obj"}))
      ->capture_default_str();
  app->add_option("--obj", a->obj_path, "OBJ file for --object obj")
      ->check(CLI::ExistingFile);
  app->add_option("--size", a->size,
                  "Object size in mm: x,y,z (box); diameter,diameter,height "
                  "(cylinder); largest extent = max (obj)")
      ->delimiter(',')
      ->expected(3)
      ->capture_default_str();
  app->add_option("--texture-seed", a->texture_seed,
                  "Seed of the object's textures (same seed, same object)")
      ->capture_default_str();
  app->add_option(
         "--texture", a->texture,
         "Object texture: mixed, checker, label, clutter, plain, noise")
      ->check(CLI::IsMember(
          {"mixed", "checker", "label", "clutter", "plain", "noise"}))
      ->capture_default_str();
  app->add_option("--seed", a->seed, "Scene seed (poses, light, noise)")
      ->capture_default_str();
  AddFrameSize(app, &a->render);
  app->add_option("--noise", a->render.noise_sigma,
                  "Sensor noise sigma, grey levels")
      ->capture_default_str();
  app->add_option("--blur", a->render.blur_sigma_px,
                  "Optical blur sigma, pixels (0 = none)")
      ->capture_default_str();
  app->add_option("--light-jitter", a->render.light_jitter_deg,
                  "Random light direction spread per image, degrees")
      ->capture_default_str();
  app->add_flag("--masks", a->masks,
                "Also write object masks as masks/<image name>.png");
}

ObjectSpec MakeSpec(const CommonArgs& a) {
  ObjectSpec spec;
  spec.shape = a.shape;
  spec.obj_path = a.obj_path;
  spec.dimensions = Eigen::Vector3d(a.size[0], a.size[1], a.size[2]);
  spec.texture_seed = a.texture_seed;
  spec.texture = scm::synth::ParseTextureStyle(a.texture);
  spec.name = a.shape;
  return spec;
}

// Where a subcommand's images go and whether their masks go too.
struct Output {
  std::string folder;
  bool masks = false;
};

// --depth and the sensor model's options (turntable and frames).
struct DepthArgs {
  bool depth = false;
  scm::synth::DepthSensorOptions sensor;
};

void AddDepthArgs(CLI::App* app, DepthArgs* d) {
  app->add_flag(
      "--depth", d->depth,
      "Also write registered depth frames (depth/<image>.png, 16-bit, "
      "value x --depth-scale = mm, 0 = none) with a Kinect-like noise "
      "model, and depth/depth.json with the sensor's parameters");
  app->add_option(
         "--depth-scale", d->sensor.depth_scale_mm,
         "With --depth: millimetres per stored unit (BOP's depth_scale)")
      ->capture_default_str();
  app->add_option("--depth-noise", d->sensor.noise_mm_at_1m,
                  "With --depth: noise sigma at 1 m, mm (grows with z^2)")
      ->capture_default_str();
}

struct TurntableCommand {
  CLI::App* app = nullptr;
  CommonArgs common;
  scm::synth::TurntableOptions options;
  bool plain_background = false;
  bool plain_turntable = false;
  BoardArgs board;
  DepthArgs depth;
};

void AddTurntable(CLI::App* parent, TurntableCommand* c) {
  CLI::App* app = c->app = parent->add_subcommand(
      "turntable", "Fixed camera, object rotating on a visible turntable");
  scm::synth::TurntableOptions& tt = c->options;
  AddCommon(app, &c->common);
  app->add_option("--views", tt.num_views, "Views per elevation")
      ->capture_default_str();
  app->add_option("--elevations", tt.elevations_deg,
                  "Camera elevations, degrees")
      ->delimiter(',')
      ->capture_default_str();
  app->add_option("--distance", tt.distance, "Camera distance, mm")
      ->capture_default_str();
  app->add_flag("--plain-background", c->plain_background,
                "Dark plain background instead of a textured room");
  app->add_flag("--plain-turntable", c->plain_turntable,
                "Untextured turntable top");
  AddDepthArgs(app, &c->depth);
  AddBoard(app, &c->board, "on the turntable under the object");
}

scm::synth::Scene RunTurntable(const TurntableCommand& c,
                               std::vector<cv::Mat>* images,
                               std::vector<cv::Mat>* depths) {
  scm::synth::TurntableOptions tt = c.options;
  tt.object = MakeSpec(c.common);
  tt.render = c.common.render;
  tt.seed = c.common.seed;
  tt.textured_background = !c.plain_background;
  tt.textured_turntable = !c.plain_turntable;
  tt.board = MakeBoard(c.board);
  return scm::synth::RenderTurntable(tt, images,
                                     c.depth.depth ? depths : nullptr);
}

struct WalkaroundCommand {
  CLI::App* app = nullptr;
  CommonArgs common;
  scm::synth::WalkaroundOptions options;
  BoardArgs board;
};

void AddWalkaround(CLI::App* parent, WalkaroundCommand* c) {
  CLI::App* app = c->app = parent->add_subcommand(
      "walkaround", "Static object on a textured table, camera on a ring");
  scm::synth::WalkaroundOptions& wa = c->options;
  AddCommon(app, &c->common);
  app->add_option("--views", wa.num_views, "Views per elevation")
      ->capture_default_str();
  app->add_option("--elevations", wa.elevations_deg,
                  "Camera elevations, degrees")
      ->delimiter(',')
      ->capture_default_str();
  app->add_option("--distance", wa.distance, "Camera distance, mm")
      ->capture_default_str();
  AddBoard(app, &c->board, "on the table under the object");
}

scm::synth::Scene RunWalkaround(const WalkaroundCommand& c,
                                std::vector<cv::Mat>* images) {
  scm::synth::WalkaroundOptions wa = c.options;
  wa.object = MakeSpec(c.common);
  wa.render = c.common.render;
  wa.seed = c.common.seed;
  wa.board = MakeBoard(c.board);
  return scm::synth::RenderWalkaround(wa, images);
}

struct FramesCommand {
  CLI::App* app = nullptr;
  CommonArgs common;
  scm::synth::TestFramesOptions options;
  bool no_clutter = false;
  DepthArgs depth;
};

void AddFrames(CLI::App* parent, FramesCommand* c) {
  CLI::App* app = c->app = parent->add_subcommand(
      "frames", "Random test frames with clutter, distractors, occluders");
  scm::synth::TestFramesOptions& fr = c->options;
  AddCommon(app, &c->common);
  app->add_option("--count", fr.num_frames, "Frames with the object")
      ->capture_default_str();
  app->add_option("--negatives", fr.num_negatives, "Frames without the object")
      ->capture_default_str();
  app->add_option("--occlusions", fr.occlusions,
                  "Occluded fractions of the silhouette, cycled over frames")
      ->delimiter(',')
      ->capture_default_str();
  app->add_option("--min-distance", fr.min_distance, "mm")
      ->capture_default_str();
  app->add_option("--max-distance", fr.max_distance, "mm")
      ->capture_default_str();
  app->add_option("--min-elevation", fr.min_elevation_deg, "degrees")
      ->capture_default_str();
  app->add_option("--max-elevation", fr.max_elevation_deg, "degrees")
      ->capture_default_str();
  app->add_option("--max-roll", fr.max_roll_deg,
                  "In-plane roll spread, degrees")
      ->capture_default_str();
  app->add_option("--max-distractors", fr.max_distractors,
                  "Distractor objects per frame")
      ->capture_default_str();
  app->add_flag("--no-clutter", c->no_clutter, "Plain grey background");
  AddDepthArgs(app, &c->depth);
  app->add_flag("--plain-occluders", c->options.plain_occluders,
                "Occluders of one flat colour (a blank card) instead of "
                "textured ones");
  app->add_option("--stereo-baseline", c->options.stereo_baseline_mm,
                  "Also render a stereo pair's right frames (right/<frame>, "
                  "the same intrinsics) with the right camera this many mm "
                  "to the right, and stereo.yaml (M1 D1 M2 D2 R T, mm)")
      ->check(CLI::Range(0.0, 2000.0));
  app->add_option("--stereo-convergence", c->options.stereo_convergence_deg,
                  "With --stereo-baseline: the right camera turned towards "
                  "the left's line of sight by this many degrees")
      ->capture_default_str()
      ->check(CLI::Range(-20.0, 20.0));
}

scm::synth::Scene RunFrames(const FramesCommand& c,
                            std::vector<cv::Mat>* images,
                            std::vector<cv::Mat>* depths,
                            std::vector<cv::Mat>* right_images) {
  scm::synth::TestFramesOptions fr = c.options;
  fr.object = MakeSpec(c.common);
  fr.render = c.common.render;
  fr.seed = c.common.seed;
  fr.clutter_background = !c.no_clutter;
  return scm::synth::RenderTestFrames(
      fr, images, c.depth.depth ? depths : nullptr, right_images);
}

struct MultiCommand {
  CLI::App* app = nullptr;
  scm::synth::MultiFramesOptions options;
  std::string out;
  std::vector<std::string> object_scenes;
  std::string catalog;
  std::vector<std::string> only;
};

void AddMulti(CLI::App* parent, MultiCommand* c) {
  CLI::App* app = c->app = parent->add_subcommand(
      "multi",
      "Frames with several modelled objects (and copies of each) side by "
      "side, for precision and recall with several models");
  scm::synth::MultiFramesOptions& mu = c->options;
  app->add_option("--out", c->out, "Output folder (created if needed)")
      ->required();
  auto* from = app->add_option("--objects-from", c->object_scenes,
                               "The objects to show: the scene.json of each "
                               "one's training set (scm-synth turntable or "
                               "walkaround); ids 1, 2, ... in this order")
                   ->delimiter(',')
                   ->check(CLI::ExistingFile);
  auto* catalog =
      app->add_option("--catalog", c->catalog,
                      "The objects to show: a catalog manifest's (scm-synth "
                      "catalog), each from its training set's scene.json, "
                      "with the catalog's names and ids")
          ->check(CLI::ExistingFile)
          ->excludes(from);
  app->add_option("--only", c->only,
                  "With --catalog: show only these objects (names, "
                  "comma-separated)")
      ->delimiter(',')
      ->needs(catalog);
  app->add_option("--objects-per-frame", mu.objects_per_frame,
                  "0: the frames cycle through every combination of copies "
                  "(--max-instances); N: each frame shows N of the objects, "
                  "one copy each, taken in turn so that each appears "
                  "equally often")
      ->capture_default_str();
  app->add_option("--count", mu.num_frames, "Frames")->capture_default_str();
  app->add_option("--max-instances", mu.max_instances,
                  "Copies of one object per frame: the frames cycle through "
                  "every count from 0 to this for every object")
      ->capture_default_str();
  app->add_option("--min-distance", mu.min_distance, "mm")
      ->capture_default_str();
  app->add_option("--max-distance", mu.max_distance, "mm")
      ->capture_default_str();
  app->add_option("--min-elevation", mu.min_elevation_deg, "degrees")
      ->capture_default_str();
  app->add_option("--max-elevation", mu.max_elevation_deg, "degrees")
      ->capture_default_str();
  app->add_option("--table-radius", mu.table_radius,
                  "The objects stand within this disc, mm")
      ->capture_default_str();
  app->add_option("--max-distractors", mu.max_distractors,
                  "Distractor objects per frame")
      ->capture_default_str();
  app->add_option("--seed", mu.seed, "Scene seed (poses, light, noise)")
      ->capture_default_str();
  AddFrameSize(app, &mu.render);
}

scm::synth::Scene RunMulti(const MultiCommand& c,
                           std::vector<cv::Mat>* images) {
  scm::synth::MultiFramesOptions mu = c.options;
  if (!c.catalog.empty()) {
    const scm::Catalog catalog = scm::ReadCatalog(c.catalog);
    const std::set<std::string> wanted(c.only.begin(), c.only.end());
    std::set<std::string> missing = wanted;
    for (const scm::CatalogEntry& e : catalog.objects) {
      if (!wanted.empty() && !wanted.count(e.name)) continue;
      missing.erase(e.name);
      if (e.images.empty())
        throw std::runtime_error(c.catalog + ": object '" + e.name +
                                 "' has no \"images\" (its training set)");
      ObjectSpec spec = scm::synth::ReadSceneObject(e.images + "/scene.json");
      spec.name = e.name;
      spec.id = e.id > 0 ? e.id : static_cast<int>(mu.objects.size()) + 1;
      mu.objects.push_back(spec);
    }
    if (!missing.empty())
      throw std::invalid_argument("--only: '" + *missing.begin() +
                                  "' is not in " + c.catalog);
    return scm::synth::RenderMultiFrames(mu, images);
  }
  if (c.object_scenes.empty())
    throw std::invalid_argument("multi: --objects-from or --catalog is needed");
  for (size_t k = 0; k < c.object_scenes.size(); ++k) {
    ObjectSpec spec = scm::synth::ReadSceneObject(c.object_scenes[k]);
    spec.id = static_cast<int>(k) + 1;
    // Names stay apart (two boxes of different textures, say).
    for (const ObjectSpec& o : mu.objects)
      if (o.name == spec.name) spec.name += "_" + std::to_string(spec.id);
    mu.objects.push_back(spec);
  }
  return scm::synth::RenderMultiFrames(mu, images);
}

struct CatalogCommand {
  CLI::App* app = nullptr;
  std::string out;
  int num_objects = 10;
  int alike_pairs = 1;
  uint32_t seed = 1;
  scm::synth::TurntableOptions options;
};

void AddCatalog(CLI::App* parent, CatalogCommand* c) {
  CLI::App* app = c->app = parent->add_subcommand(
      "catalog",
      "A catalog of distinct objects (alike pairs among them): each one's "
      "turntable training set with masks in OUT/<name>/, and OUT/catalog.json "
      "naming them, their ids and their models (OUT/models/<name>.scm, for "
      "scm-build --catalog)");
  scm::synth::TurntableOptions& tt = c->options;
  tt.num_views = 12;
  tt.elevations_deg = {25, 55};
  app->add_option("--out", c->out, "Output folder (created if needed)")
      ->required();
  app->add_option("--objects", c->num_objects, "Objects")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  app->add_option("--alike-pairs", c->alike_pairs,
                  "Alike pairs among them (the last objects): alternately "
                  "the same labels on boxes of other depths, and the same "
                  "box with other labels")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app->add_option("--seed", c->seed,
                  "Catalog seed (sizes, textures, poses, light, noise)")
      ->capture_default_str();
  app->add_option("--views", tt.num_views, "Views per elevation")
      ->capture_default_str();
  app->add_option("--elevations", tt.elevations_deg,
                  "Camera elevations, degrees")
      ->delimiter(',')
      ->capture_default_str();
  app->add_option("--distance", tt.distance, "Camera distance, mm")
      ->capture_default_str();
  AddFrameSize(app, &tt.render);
}

// Renders and writes every object's training set, then the manifest.
void RunCatalog(const CatalogCommand& c) {
  const scm::synth::CatalogObjects objects =
      scm::synth::MakeCatalogObjects(c.num_objects, c.alike_pairs, c.seed);
  scm::Catalog catalog;
  const std::string out = std::filesystem::path(c.out).lexically_normal();
  for (size_t k = 0; k < objects.objects.size(); ++k) {
    scm::synth::TurntableOptions tt = c.options;
    tt.object = objects.objects[k];
    tt.seed = c.seed * 1000 + static_cast<uint32_t>(k);
    std::vector<cv::Mat> images;
    const scm::synth::Scene scene = scm::synth::RenderTurntable(tt, &images);
    const std::string folder = out + "/" + tt.object.name;
    scm::synth::WriteScene(folder, scene, images, /*write_masks=*/true);
    catalog.objects.push_back({tt.object.name, tt.object.id,
                               out + "/models/" + tt.object.name + ".scm",
                               folder, folder + "/masks",
                               folder + "/camera.yaml"});
    std::cerr << "scm-synth: catalog: " << tt.object.name << " ("
              << tt.object.shape << " " << tt.object.dimensions.x() << " x "
              << tt.object.dimensions.y() << " x " << tt.object.dimensions.z()
              << " mm, texture seed " << tt.object.texture_seed << ")";
    if (objects.alike_of[k] >= 0)
      std::cerr << ", alike (" << objects.alike_kind[k] << ") to "
                << objects.objects[objects.alike_of[k]].name;
    std::cerr << ": " << images.size() << " images\n";
  }
  scm::WriteFileAtomic(out + "/catalog.json", scm::CatalogJson(catalog, out));
  std::cerr << "scm-synth: catalog of " << catalog.objects.size()
            << " objects written to " << out << "/catalog.json\n";
}

// The frames' requested against measured occlusion, per level.
void PrintOcclusionLevels(const scm::synth::Scene& scene) {
  std::map<double, std::pair<int, double>> levels;
  int negatives = 0;
  for (const auto& t : scene.images) {
    if (!t.object_present) {
      ++negatives;
      continue;
    }
    auto& level = levels[t.requested_occlusion];
    ++level.first;
    level.second += t.occluded_fraction;
  }
  std::fprintf(stderr, "  requested occlusion | frames | mean measured\n");
  for (const auto& [requested, level] : levels) {
    std::fprintf(stderr, "  %19.2f | %6d | %13.3f\n", requested, level.first,
                 level.second / level.first);
  }
  std::fprintf(stderr, "  object-free frames: %d\n", negatives);
}

// The multi frames' copies per object and their mean hidden fraction.
void PrintCopies(const scm::synth::Scene& scene) {
  // Ids need not be 1..n (a catalog's subset).
  std::map<int, int> copies;
  int empty = 0;
  double hidden = 0;
  int total = 0;
  for (const auto& t : scene.images) {
    empty += t.instances.empty();
    for (const auto& c : t.instances) {
      ++copies[c.object_id];
      hidden += c.occluded_fraction;
      ++total;
    }
  }
  for (size_t k = 0; k < scene.objects.size(); ++k)
    std::fprintf(stderr, "  %s (id %d): %d copies\n",
                 scene.objects[k].spec.name.c_str(), scene.objects[k].spec.id,
                 copies[scene.objects[k].spec.id]);
  std::fprintf(stderr, "  frames without any: %d; mean hidden fraction %.3f\n",
               empty, total ? hidden / total : 0.0);
}

}  // namespace

// The frames' depth as a sensor would give it: depth/<frame>.png and
// depth/depth.json (the sensor model's parameters).
void WriteDepthFrames(const std::string& folder, const scm::synth::Scene& scene,
                      const std::vector<cv::Mat>& images,
                      const std::vector<cv::Mat>& depths, const DepthArgs& args,
                      uint32_t seed) {
  const std::filesystem::path dir = std::filesystem::path(folder) / "depth";
  std::filesystem::create_directories(dir);
  for (size_t i = 0; i < depths.size() && i < scene.images.size(); ++i) {
    scm::synth::DepthSensorOptions sensor = args.sensor;
    sensor.seed = seed * 100003u + static_cast<uint32_t>(i);
    cv::Mat gray;
    cv::cvtColor(images[i], gray, cv::COLOR_BGR2GRAY);
    const cv::Mat measured =
        scm::synth::SimulateDepthSensor(depths[i], gray, sensor);
    std::vector<uchar> png;
    if (!cv::imencode(".png", measured, png))
      throw std::runtime_error((dir / scene.images[i].file).string() +
                               ": cannot encode the depth frame");
    scm::WriteFileAtomic((dir / scene.images[i].file).string(),
                         std::string(png.begin(), png.end()));
  }
  const scm::synth::DepthSensorOptions& o = args.sensor;
  char json[512];
  std::snprintf(json, sizeof(json),
                "{\"depth_scale\": %.17g, \"noise_mm_at_1m\": %.17g, "
                "\"quantization_mm_at_1m\": %.17g, \"edge_jump_mm\": %.17g, "
                "\"dark_grey\": %.17g, \"dropout\": %.17g, "
                "\"background_mm\": %.17g}\n",
                o.depth_scale_mm, o.noise_mm_at_1m, o.quantization_mm_at_1m,
                o.edge_jump_mm, o.dark_grey, o.dropout, o.background_mm);
  scm::WriteFileAtomic((dir / "depth.json").string(), json);
}

// A stereo pair's right frames (right/<frame>) and the pair's calibration
// (stereo.yaml, as OpenCV's stereo sample names it; millimetres).
void WriteStereoFrames(const std::string& folder,
                       const scm::synth::Scene& scene,
                       const std::vector<cv::Mat>& right_images) {
  const std::filesystem::path dir = std::filesystem::path(folder) / "right";
  std::filesystem::create_directories(dir);
  for (size_t i = 0; i < right_images.size() && i < scene.images.size(); ++i) {
    std::vector<uchar> png;
    if (!cv::imencode(".png", right_images[i], png))
      throw std::runtime_error((dir / scene.images[i].file).string() +
                               ": cannot encode the right frame");
    scm::WriteFileAtomic((dir / scene.images[i].file).string(),
                         std::string(png.begin(), png.end()));
  }
  scm::StereoCalibration stereo;
  stereo.left = stereo.right = scene.camera;
  stereo.right_from_left = *scene.right_from_left;
  scm::WriteStereoCalibration(
      (std::filesystem::path(folder) / "stereo.yaml").string(), stereo);
}

int RunSynth(int argc, char** argv) {
  CLI::App app{
      "scm-synth: render synthetic photo sets with exact ground truth "
      "(images, scene.json, camera.yaml)"};
  app.require_subcommand(1);
  TurntableCommand turntable;
  WalkaroundCommand walkaround;
  FramesCommand frames;
  MultiCommand multi;
  CatalogCommand catalog;
  AddTurntable(&app, &turntable);
  AddWalkaround(&app, &walkaround);
  AddFrames(&app, &frames);
  AddMulti(&app, &multi);
  AddCatalog(&app, &catalog);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }

  try {
    if (catalog.app->parsed()) {
      RunCatalog(catalog);
      return 0;
    }
    const auto start = std::chrono::steady_clock::now();
    std::vector<cv::Mat> images, depths, right_images;
    scm::synth::Scene scene;
    Output out;
    if (multi.app->parsed()) {
      out = {multi.out, false};
      scene = RunMulti(multi, &images);
    } else if (turntable.app->parsed()) {
      out = {turntable.common.out, turntable.common.masks};
      scene = RunTurntable(turntable, &images, &depths);
    } else if (walkaround.app->parsed()) {
      out = {walkaround.common.out, walkaround.common.masks};
      scene = RunWalkaround(walkaround, &images);
    } else {
      out = {frames.common.out, frames.common.masks};
      scene = RunFrames(frames, &images, &depths, &right_images);
    }
    const double render_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count();
    scm::synth::WriteScene(out.folder, scene, images, out.masks);
    if (!depths.empty()) {
      const bool tt = turntable.app->parsed();
      WriteDepthFrames(out.folder, scene, images, depths,
                       tt ? turntable.depth : frames.depth,
                       tt ? turntable.common.seed : frames.common.seed);
    }
    if (scene.right_from_left)
      WriteStereoFrames(out.folder, scene, right_images);
    std::cerr << "scm-synth: " << scene.layout << ": " << images.size()
              << " images rendered in " << render_s << " s ("
              << (images.empty() ? 0.0 : 1000.0 * render_s / images.size())
              << " ms each), written to " << out.folder << "\n";
    if (scene.layout == "frames") PrintOcclusionLevels(scene);
    if (scene.layout == "multi") PrintCopies(scene);
  } catch (const std::invalid_argument& e) {
    std::cerr << "scm-synth: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "scm-synth: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) { return RunSynth(argc, argv); }
