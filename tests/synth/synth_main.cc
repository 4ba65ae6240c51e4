// scm-synth: renders synthetic photo sets with exact ground truth.
//
//   scm-synth turntable --out DIR [--views 36] [--elevations 25,40] ...
//   scm-synth walkaround --out DIR [--views 36] [--elevations 20,40] ...
//   scm-synth frames --out DIR [--count 50] [--negatives 10]
//                    [--occlusions 0,0.2,0.4] ...
//   scm-synth multi --out DIR --objects-from A/scene.json,B/scene.json
//                   [--count 60] [--max-instances 2] ...
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <optional>

#include <CLI/CLI.hpp>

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
  app->add_option("--width", a->render.width, "Image width, pixels")
      ->capture_default_str();
  app->add_option("--height", a->render.height, "Image height, pixels")
      ->capture_default_str();
  app->add_option("--focal", a->render.focal_px, "Focal length, pixels")
      ->capture_default_str();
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

}  // namespace

int RunSynth(int argc, char** argv) {
  CLI::App app{
      "scm-synth: render synthetic photo sets with exact ground truth "
      "(images, scene.json, camera.yaml)"};
  app.require_subcommand(1);

  CommonArgs tt_args, wa_args, fr_args;
  scm::synth::TurntableOptions tt;
  scm::synth::WalkaroundOptions wa;
  scm::synth::TestFramesOptions fr;

  CLI::App* turntable = app.add_subcommand(
      "turntable", "Fixed camera, object rotating on a visible turntable");
  AddCommon(turntable, &tt_args);
  turntable->add_option("--views", tt.num_views, "Views per elevation")
      ->capture_default_str();
  turntable
      ->add_option("--elevations", tt.elevations_deg,
                   "Camera elevations, degrees")
      ->delimiter(',')
      ->capture_default_str();
  turntable->add_option("--distance", tt.distance, "Camera distance, mm")
      ->capture_default_str();
  bool plain_background = false, plain_turntable = false;
  turntable->add_flag("--plain-background", plain_background,
                      "Dark plain background instead of a textured room");
  turntable->add_flag("--plain-turntable", plain_turntable,
                      "Untextured turntable top");
  BoardArgs tt_board, wa_board;
  AddBoard(turntable, &tt_board, "on the turntable under the object");

  CLI::App* walkaround = app.add_subcommand(
      "walkaround", "Static object on a textured table, camera on a ring");
  AddCommon(walkaround, &wa_args);
  walkaround->add_option("--views", wa.num_views, "Views per elevation")
      ->capture_default_str();
  walkaround
      ->add_option("--elevations", wa.elevations_deg,
                   "Camera elevations, degrees")
      ->delimiter(',')
      ->capture_default_str();
  walkaround->add_option("--distance", wa.distance, "Camera distance, mm")
      ->capture_default_str();
  AddBoard(walkaround, &wa_board, "on the table under the object");

  CLI::App* frames = app.add_subcommand(
      "frames", "Random test frames with clutter, distractors, occluders");
  AddCommon(frames, &fr_args);
  frames->add_option("--count", fr.num_frames, "Frames with the object")
      ->capture_default_str();
  frames
      ->add_option("--negatives", fr.num_negatives, "Frames without the object")
      ->capture_default_str();
  frames
      ->add_option("--occlusions", fr.occlusions,
                   "Occluded fractions of the silhouette, cycled over frames")
      ->delimiter(',')
      ->capture_default_str();
  frames->add_option("--min-distance", fr.min_distance, "mm")
      ->capture_default_str();
  frames->add_option("--max-distance", fr.max_distance, "mm")
      ->capture_default_str();
  frames->add_option("--min-elevation", fr.min_elevation_deg, "degrees")
      ->capture_default_str();
  frames->add_option("--max-elevation", fr.max_elevation_deg, "degrees")
      ->capture_default_str();
  frames
      ->add_option("--max-roll", fr.max_roll_deg,
                   "In-plane roll spread, degrees")
      ->capture_default_str();
  frames
      ->add_option("--max-distractors", fr.max_distractors,
                   "Distractor objects per frame")
      ->capture_default_str();
  bool no_clutter = false;
  frames->add_flag("--no-clutter", no_clutter, "Plain grey background");

  CLI::App* multi = app.add_subcommand(
      "multi",
      "Frames with several modelled objects (and copies of each) side by "
      "side, for precision and recall with several models");
  scm::synth::MultiFramesOptions mu;
  std::string mu_out;
  std::vector<std::string> object_scenes;
  multi->add_option("--out", mu_out, "Output folder (created if needed)")
      ->required();
  multi
      ->add_option("--objects-from", object_scenes,
                   "The objects to show: the scene.json of each one's "
                   "training set (scm-synth turntable or walkaround); ids "
                   "1, 2, ... in this order")
      ->delimiter(',')
      ->required()
      ->check(CLI::ExistingFile);
  multi->add_option("--count", mu.num_frames, "Frames")->capture_default_str();
  multi
      ->add_option("--max-instances", mu.max_instances,
                   "Copies of one object per frame: the frames cycle through "
                   "every count from 0 to this for every object")
      ->capture_default_str();
  multi->add_option("--min-distance", mu.min_distance, "mm")
      ->capture_default_str();
  multi->add_option("--max-distance", mu.max_distance, "mm")
      ->capture_default_str();
  multi->add_option("--min-elevation", mu.min_elevation_deg, "degrees")
      ->capture_default_str();
  multi->add_option("--max-elevation", mu.max_elevation_deg, "degrees")
      ->capture_default_str();
  multi
      ->add_option("--table-radius", mu.table_radius,
                   "The objects stand within this disc, mm")
      ->capture_default_str();
  multi
      ->add_option("--max-distractors", mu.max_distractors,
                   "Distractor objects per frame")
      ->capture_default_str();
  multi->add_option("--seed", mu.seed, "Scene seed (poses, light, noise)")
      ->capture_default_str();
  multi->add_option("--width", mu.render.width, "Image width, pixels")
      ->capture_default_str();
  multi->add_option("--height", mu.render.height, "Image height, pixels")
      ->capture_default_str();
  multi->add_option("--focal", mu.render.focal_px, "Focal length, pixels")
      ->capture_default_str();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }

  try {
    const auto start = std::chrono::steady_clock::now();
    std::vector<cv::Mat> images;
    scm::synth::Scene scene;
    const CommonArgs* args = nullptr;
    std::string out;
    if (multi->parsed()) {
      for (size_t k = 0; k < object_scenes.size(); ++k) {
        ObjectSpec spec = scm::synth::ReadSceneObject(object_scenes[k]);
        spec.id = static_cast<int>(k) + 1;
        // Names stay apart (two boxes of different textures, say).
        for (const ObjectSpec& o : mu.objects)
          if (o.name == spec.name) spec.name += "_" + std::to_string(spec.id);
        mu.objects.push_back(spec);
      }
      out = mu_out;
      scene = scm::synth::RenderMultiFrames(mu, &images);
    } else if (turntable->parsed()) {
      args = &tt_args;
      tt.object = MakeSpec(tt_args);
      tt.render = tt_args.render;
      tt.seed = tt_args.seed;
      tt.textured_background = !plain_background;
      tt.textured_turntable = !plain_turntable;
      tt.board = MakeBoard(tt_board);
      scene = scm::synth::RenderTurntable(tt, &images);
    } else if (walkaround->parsed()) {
      args = &wa_args;
      wa.object = MakeSpec(wa_args);
      wa.render = wa_args.render;
      wa.seed = wa_args.seed;
      wa.board = MakeBoard(wa_board);
      scene = scm::synth::RenderWalkaround(wa, &images);
    } else {
      args = &fr_args;
      fr.object = MakeSpec(fr_args);
      fr.render = fr_args.render;
      fr.seed = fr_args.seed;
      fr.clutter_background = !no_clutter;
      scene = scm::synth::RenderTestFrames(fr, &images);
    }
    const double render_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count();
    if (args) out = args->out;
    scm::synth::WriteScene(out, scene, images, args && args->masks);
    std::cerr << "scm-synth: " << scene.layout << ": " << images.size()
              << " images rendered in " << render_s << " s ("
              << (images.empty() ? 0.0 : 1000.0 * render_s / images.size())
              << " ms each), written to " << out << "\n";
    if (scene.layout == "frames") {
      // Requested against measured occlusion, per level.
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
        std::fprintf(stderr, "  %19.2f | %6d | %13.3f\n", requested,
                     level.first, level.second / level.first);
      }
      std::fprintf(stderr, "  object-free frames: %d\n", negatives);
    }
    if (scene.layout == "multi") {
      std::vector<int> copies(scene.objects.size(), 0);
      int empty = 0;
      double hidden = 0;
      int total = 0;
      for (const auto& t : scene.images) {
        empty += t.instances.empty();
        for (const auto& c : t.instances) {
          ++copies[c.object_id - 1];
          hidden += c.occluded_fraction;
          ++total;
        }
      }
      for (size_t k = 0; k < scene.objects.size(); ++k)
        std::fprintf(stderr, "  %s (id %d): %d copies\n",
                     scene.objects[k].spec.name.c_str(),
                     scene.objects[k].spec.id, copies[k]);
      std::fprintf(stderr,
                   "  frames without any: %d; mean hidden fraction %.3f\n",
                   empty, total ? hidden / total : 0.0);
    }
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
