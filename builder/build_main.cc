// scm-build: photos -> COLMAP structure-from-motion -> SIFT-Cloud-Model file.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include "builder/build.h"
#include "builder/catalog_build.h"
#include "common/catalog.h"
#include "common/cli.h"
#include "common/file_util.h"

namespace {

// A length in millimetres that must be positive.
const CLI::Validator kPositiveMm =
    scm::NumberCheck([](double mm) { return mm > 0; },
                     "a positive number of millimetres", "MM > 0");

// The options parsed as text (or into locals) before they become
// BuildOptions fields: ApplyChoices converts them.
struct Choices {
  std::string catalog;  // --catalog: the manifest.
  scm::CatalogBuildOptions catalog_build;
  std::vector<std::string> known_distance;  // IMAGE_A IMAGE_B MM.
  std::vector<std::string> object_rect;     // IMAGE X Y WIDTH HEIGHT.
  double object_size = 0, ring_radius = 0;
  CLI::Option* contrast = nullptr;  // Given: no --min-features adaptation.
  std::string extractor = "native";
  std::string pairs = "auto";
  std::string matcher = "project";
  std::string retrieval = "auto";
  bool keep_static = false;
  bool no_retry = false;
  bool keep_plane = false;
  std::string representative = "medoid";
  std::string descriptor_code = "opq16";
};

// The helps below are listed in this order by --help; keep it.

// Where the photos come from, where the model goes.
void AddInputOptions(CLI::App& app, scm::BuildOptions* o) {
  auto* images =
      app.add_option("--images", o->images_dir, "Folder of training photos")
          ->check(CLI::ExistingDirectory);
  auto* from_colmap =
      app.add_option("--from-colmap", o->from_colmap,
                     "Build from an existing COLMAP workspace (database.db + "
                     "sparse/N) instead "
                     "of photos; its descriptors are recorded as COLMAP SIFT")
          ->check(CLI::ExistingDirectory)
          ->excludes(images);
  app.add_option("--video", o->video_path,
                 "Build from a walk-around video instead of photos: frames are "
                 "sampled by "
                 "motion and sharpness (blurred frames dropped)")
      ->check(CLI::ExistingFile)
      ->excludes(images)
      ->excludes(from_colmap);
  app.add_option("--out", o->out,
                 "Model file to write (.scm); required but with --catalog");
  app.add_option(
         "--masks", o->masks_dir,
         "Masks folder: <image name>.png, 0 = ignore (COLMAP's convention)")
      ->check(CLI::ExistingDirectory);
  app.add_option(
         "--camera", o->camera_path,
         "OpenCV calibration file (YAML/XML); without it COLMAP estimates one "
         "shared camera")
      ->check(CLI::ExistingFile);
  app.add_option("--workspace", o->workspace,
                 "Folder for COLMAP's database, sparse model and log "
                 "(default: next to the model, its name without the extension "
                 "and _workspace: mug.scm -> mug_workspace/)");
  app.add_option("--name", o->name,
                 "Object name (default: the name of the images folder, video "
                 "or workspace)");
  app.add_flag("--force", o->force,
               "Overwrite an existing model file (the workspace's finished "
               "stages are still reused when their inputs are unchanged)");
  app.add_flag("--redo", o->sfm.rerun_all,
               "Redo every stage instead of reusing the workspace's");
  app.add_option("--ply", o->ply_path,
                 "Also export the points as PLY (colours, view vectors)");
}

// The object frame: scale, board.
void AddFrameOptions(CLI::App& app, scm::BuildOptions* o, Choices* c) {
  app.add_option(
         "--known-distance", c->known_distance,
         "IMAGE_A IMAGE_B MM: distance between two training cameras' centres, "
         "for a model in millimetres")
      ->expected(3);
  auto* depth =
      app.add_option("--depth", o->depth_dir,
                     "Folder of depth frames registered to the photos (16-bit "
                     "PNG named as the photo, or its stem .png; value x "
                     "--depth-scale = mm, 0 = none): the model's metric scale "
                     "is measured from them (no board needed), and the "
                     "object's surface fused from them (inside the model's "
                     "box and the masks) is stored in the model for the "
                     "detector's --depth refinement")
          ->check(CLI::ExistingDirectory);
  app.add_option("--depth-scale", o->depth_scale,
                 "With --depth: millimetres per depth unit (BOP's depth_scale)")
      ->check(kPositiveMm)
      ->needs(depth)
      ->capture_default_str();
  app.add_option("--surface-spacing", o->surface.spacing_mm,
                 "With --depth: the fused surface's grid cell, mm")
      ->check(kPositiveMm)
      ->needs(depth)
      ->capture_default_str();
  app.add_flag("!--no-surface", o->fuse_surface,
               "With --depth: the scale only, no fused surface in the model")
      ->needs(depth);
  app.add_option(
         "--object-rect", c->object_rect,
         "IMAGE X Y WIDTH HEIGHT: a rectangle (pixels, top-left corner and "
         "size) drawn on one training photo around the object: only the "
         "points inside it, at the depths the object can occupy there, are "
         "kept (for an object among clutter every photo sees alike)")
      ->expected(5);
  app.add_flag("--keep-plane", c->keep_plane,
               "Keep the points of the plane the object stands on (by "
               "default, without --masks or --object-rect, a table seen "
               "from above that reaches beyond the object is dropped)");
  app.add_option("--object-size", c->object_size,
                 "MM: the object's size along its longest axis (the largest "
                 "of its height and its footprint's length and width), for a "
                 "model in millimetres")
      ->check(kPositiveMm);
  app.add_option("--ring-radius", c->ring_radius,
                 "MM: for a fixed camera over a turntable, the camera's "
                 "distance from the turntable axis, for a model in "
                 "millimetres")
      ->check(kPositiveMm);
  app.add_option("--board", o->board_path,
                 "ChArUco board under the object (scm-board's YAML): model in "
                 "millimetres, origin on the board under the object, z up "
                 "out of the board, x along the board's x axis; the board's "
                 "own points are left out of the model")
      ->check(CLI::ExistingFile);
  app.add_option("--board-clearance", o->board.clearance_mm,
                 "With --board: points lower than this above the board are "
                 "not the object's, mm")
      ->check(scm::NonNegativeFinite())
      ->capture_default_str();
  app.add_option("--board-min-views", o->board.min_views,
                 "With --board: photos that must show the board")
      ->capture_default_str();
}

// The image limit and SIFT extraction.
void AddFeatureOptions(CLI::App& app, scm::BuildOptions* o, Choices* c) {
  app.add_option("--max-images", o->max_images,
                 "Refuse folders with more images")
      ->capture_default_str();
  app.add_option("--max-features", o->sfm.features.max_num_features,
                 "SIFT features per image (0 = all)")
      ->capture_default_str();
  c->contrast = app.add_option(
      "--contrast-threshold", o->sfm.features.contrast_threshold,
      "SIFT DoG contrast threshold (OpenCV's convention), recorded in the "
      "model for the detector; given, it is used as it is (no "
      "--min-features adaptation)");
  c->contrast->check(scm::PositiveFinite())->capture_default_str();
  app.add_option("--min-features", o->min_features_per_photo,
                 "Weak texture: while the median photo (8 sampled) has fewer "
                 "features, the contrast threshold is halved (down to 0.005); "
                 "0 disables")
      ->capture_default_str();
  app.add_option("--first-octave", o->sfm.features.first_octave,
                 "SIFT first octave (-1 upsampled, 0 native, 1 half, ...)")
      ->capture_default_str();
  app.add_option("--extractor", c->extractor,
                 "SIFT implementation: native (the project's, 2-3x faster "
                 "detection) or opencv (OpenCV's cv::SIFT); recorded in the "
                 "model for the detector")
      ->check(CLI::IsMember({"native", "opencv"}))
      ->capture_default_str();
}

// Pair selection, matching and static-background suppression.
void AddSfmOptions(CLI::App& app, scm::BuildOptions* o, Choices* c) {
  app.add_option(
         "--pairs", c->pairs,
         "Pairs to match: auto (exhaustive up to 40 images, else "
         "sequential), exhaustive, sequential (a window of --overlap "
         "neighbours in name order, plus --retrieval-pairs per image from "
         "image retrieval)")
      ->check(CLI::IsMember({"auto", "exhaustive", "sequential"}))
      ->capture_default_str();
  app.add_option(
         "--matcher", c->matcher,
         "Putative matching: project (kd-trees, imported as raw matches) or "
         "colmap "
         "(COLMAP's SIFT matcher); COLMAP verifies the geometry either way")
      ->check(CLI::IsMember({"project", "colmap"}))
      ->capture_default_str();
  app.add_option("--overlap", o->sfm.sequential_overlap,
                 "Sequential matching: each image with the next N (ring wraps)")
      ->capture_default_str();
  app.add_option("--retrieval-pairs", o->sfm.retrieval_neighbours,
                 "Sequential matching's loop closure: each image also with "
                 "its N most similar images outside the window (0 = none)")
      ->check(CLI::Range(0, 100))
      ->capture_default_str();
  app.add_option("--retrieval-match-max", o->sfm.retrieval.max_matching_images,
                 "Similar images found by matching samples of "
                 "--retrieval-descriptors descriptors of every pair up to N "
                 "photos; above, by a visual vocabulary (0 = always the "
                 "vocabulary)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--retrieval-descriptors",
                 o->sfm.retrieval.matching_descriptors,
                 "Descriptors sampled per photo for retrieval by matching")
      ->check(CLI::Range(2, 100000))
      ->capture_default_str();
  app.add_option("--retrieval", c->retrieval,
                 "When sequential matching adds the retrieval pairs: auto "
                 "(only when the window alone leaves photos unregistered; "
                 "matching and mapping then run again), always (from the "
                 "start: more loop closures, but repetitive texture can "
                 "link the wrong photos), never")
      ->check(CLI::IsMember({"auto", "always", "never"}))
      ->capture_default_str();
  app.add_flag("--no-retry", c->no_retry,
               "Do not try the photos the mapper leaves out again (by "
               "default a second pass from its reconstruction, the "
               "registered cameras fixed and relaxed thresholds, adds those "
               "that then observe enough reconstructed points)");
  app.add_flag("--keep-static", c->keep_static,
               "Keep features that stay at the same pixel in many photos (by "
               "default they "
               "are dropped when a fixed-camera turntable is detected)");
}

// Which points and descriptors the model keeps, and how they are stored.
void AddModelOptions(CLI::App& app, scm::BuildOptions* o, Choices* c) {
  app.add_option("--min-track-length", o->tracks.min_track_length,
                 "Drop 3D points seen in fewer images")
      ->capture_default_str();
  app.add_option("--max-reproj-error", o->tracks.max_reproj_error_px,
                 "Drop 3D points with a larger mean reprojection error, pixels")
      ->check(scm::PositiveFinite())
      ->capture_default_str();
  app.add_option("--min-photos-found", o->self_detection.min_photos,
                 "Drop 3D points that the detector's matching finds in fewer "
                 "of the training photos (ratio test, within 4 px of the "
                 "point's projection); 0 keeps them all")
      ->capture_default_str();
  auto* affine =
      app.add_flag("--affine-views", o->affine_views,
                   "Also store descriptors of simulated oblique views (ASIFT's "
                   "tilts of each photo, tied to the points they show): "
                   "detection from views far from every photo, a larger model "
                   "and a longer build; the detector stays plain SIFT");
  app.add_option("--affine-tilts", o->affine.tilts,
                 "With --affine-views: the tilts simulated (each in (1, 16]; "
                 "a tilt t is a view arccos(1/t) away)")
      ->needs(affine)
      ->capture_default_str();
  app.add_option("--representative", c->representative,
                 "Each track's descriptor: medoid (an observation, the "
                 "SIFT-Cloud-Model choice) or mean (for comparison)")
      ->check(CLI::IsMember({"medoid", "mean"}))
      ->capture_default_str();
  app.add_option("--descriptor-code", c->descriptor_code,
                 "How descriptors are stored: opqN, rotated onto principal "
                 "components and product-quantized to N bytes (8, 16, 24, "
                 "32); pqN, product-quantized without the rotation (8, 16, "
                 "32, 64); or u8, 128 bytes as extracted. opq16 keeps a model "
                 "under 2% of the raw features on the benchmark sets; pq32 "
                 "(about 40% larger) detected 1.2% more frames correctly "
                 "(docs/RESULTS.md compares them)")
      ->check(CLI::IsMember({"u8", "pq8", "pq16", "pq32", "pq64", "opq8",
                             "opq16", "opq24", "opq32"}))
      ->capture_default_str();
}

// The colmap program and its threads.
void AddColmapOptions(CLI::App& app, scm::BuildOptions* o) {
  app.add_option("--colmap", o->sfm.colmap_binary, "The colmap program")
      ->capture_default_str();
  app.add_option("--threads", o->sfm.num_threads,
                 "Threads for COLMAP (-1 = all cores)")
      ->capture_default_str();
}

// Many objects in one command.
void AddCatalogOptions(CLI::App& app, Choices* c) {
  auto* catalog =
      app.add_option(
             "--catalog", c->catalog,
             "Build every object of a catalog manifest (JSON: each object's "
             "name, id, photos, masks, camera and model file; docs/usage.md); "
             "the other options apply to every object. An object whose "
             "model exists is kept (--force builds it again); one that fails "
             "leaves no model and the others go on")
          ->check(CLI::ExistingFile)
          ->excludes("--images")
          ->excludes("--from-colmap")
          ->excludes("--video")
          ->excludes("--out")
          ->excludes("--name")
          ->excludes("--workspace")
          ->excludes("--ply");
  app.add_option("--jobs", c->catalog_build.jobs,
                 "With --catalog: objects built at a time (each COLMAP run "
                 "then gets the cores divided by this, unless --threads)")
      ->check(CLI::Range(1, 256))
      ->needs(catalog)
      ->capture_default_str();
  app.add_option("--only", c->catalog_build.only,
                 "With --catalog: build only these objects (names, "
                 "comma-separated): one task of a job array")
      ->delimiter(',')
      ->needs(catalog);
}

// The parsed choices into `o`. Returns false, with the message said, for a
// bad --known-distance or --object-rect.
bool ApplyChoices(const Choices& c, scm::BuildOptions* o) {
  o->sfm.static_background.enabled = !c.keep_static;
  o->sfm.retry_unregistered = !c.no_retry;
  o->remove_support_plane = !c.keep_plane;
  if (c.contrast->count() > 0) o->min_features_per_photo = 0;
  o->quantize = c.descriptor_code != "u8";
  if (o->quantize) {
    o->quantizer.rotate = c.descriptor_code.rfind("opq", 0) == 0;
    o->quantizer.subspaces =
        std::stoi(c.descriptor_code.substr(o->quantizer.rotate ? 3 : 2));
  }
  o->tracks.representation =
      c.representative == "mean"
          ? scm::TrackCollapseOptions::Representation::kMean
          : scm::TrackCollapseOptions::Representation::kMedoid;
  o->sfm.matcher = c.matcher == "colmap" ? scm::SfmOptions::Matcher::kColmap
                                         : scm::SfmOptions::Matcher::kProject;
  o->sfm.features.extractor = scm::ParseSiftImplementation(c.extractor);
  o->sfm.retrieval_mode = c.retrieval == "always"  ? scm::RetrievalMode::kAlways
                          : c.retrieval == "never" ? scm::RetrievalMode::kNever
                                                   : scm::RetrievalMode::kAuto;
  o->sfm.pairs = c.pairs == "exhaustive"   ? scm::PairSelection::kExhaustive
                 : c.pairs == "sequential" ? scm::PairSelection::kSequential
                                           : scm::PairSelection::kAuto;
  if (c.object_size > 0) o->frame.object_size = c.object_size;
  if (c.ring_radius > 0) o->frame.ring_radius = c.ring_radius;
  if (!c.known_distance.empty()) {
    scm::KnownDistance kd;
    kd.image_a = c.known_distance[0];
    kd.image_b = c.known_distance[1];
    std::string mm = c.known_distance[2];
    const std::string bad = kPositiveMm(mm);
    if (!bad.empty()) {
      std::cerr << "scm-build: error: --known-distance: " << scm::Printable(bad)
                << "\n";
      return false;
    }
    kd.distance = std::stod(c.known_distance[2]);
    o->frame.known_distance = kd;
  }
  if (!c.object_rect.empty()) {
    scm::ObjectRect r;
    r.image = c.object_rect[0];
    double* fields[4] = {&r.x, &r.y, &r.width, &r.height};
    for (int k = 0; k < 4; ++k) {
      std::string value = c.object_rect[k + 1];
      const bool size = k >= 2;
      const std::string bad =
          size ? scm::PositiveFinite()(value) : CLI::Number(value);
      if (!bad.empty()) {
        std::cerr << "scm-build: error: --object-rect: "
                  << scm::Printable(c.object_rect[k + 1]) << ": "
                  << scm::Printable(bad) << "\n";
        return false;
      }
      *fields[k] = std::stod(c.object_rect[k + 1]);
    }
    o->object_rect = r;
  }
  return true;
}

// Runs the build; the exit code (0 done, 1 failed, 2 a bad option value
// the stages found).
int Build(const scm::BuildOptions& o) {
  return scm::ExitCodeOf("scm-build", [&] {
    const scm::BuildReport r = scm::RunBuild(o, [](const std::string& line) {
      std::cerr << "scm-build: " << scm::Printable(line) << "\n";
    });
    std::cerr << "scm-build: done: " << r.num_registered << "/" << r.num_images
              << " images registered, " << r.num_points
              << " points, mean track " << r.mean_track_length
              << ", mean reprojection error " << r.mean_reproj_error_px
              << " px, model " << r.model_bytes << " bytes ("
              << (r.raw_feature_bytes > 0
                      ? 100.0 * r.model_bytes / r.raw_feature_bytes
                      : 0)
              << "% of the raw features); units " << r.units
              << (r.scale_source.empty() ? "" : " from " + r.scale_source)
              << "\n";
    return 0;
  });
}

// scm-build --catalog: every object, then the summary table on standard
// output. Exit code 1 when an object failed.
int BuildCatalog(scm::BuildOptions o, const Choices& c) {
  return scm::ExitCodeOf("scm-build", [&] {
    const scm::Catalog catalog = scm::ReadCatalog(c.catalog);
    const int jobs = std::max(1, c.catalog_build.jobs);
    if (o.sfm.num_threads == -1 && jobs > 1) {
      o.sfm.num_threads = std::max(
          1, static_cast<int>(std::thread::hardware_concurrency()) / jobs);
    }
    // Every object's options checked before any work (the images, an
    // out-of-range value): one rule with the single build.
    for (const scm::CatalogEntry& e : catalog.objects) {
      if (!c.catalog_build.only.empty() &&
          std::find(c.catalog_build.only.begin(), c.catalog_build.only.end(),
                    e.name) == c.catalog_build.only.end())
        continue;
      scm::CatalogEntryBuildOptions(o, e, c.catalog).Check();
    }
    std::cerr << "scm-build: catalog " << scm::Printable(c.catalog) << ": "
              << catalog.objects.size() << " objects, " << jobs
              << " at a time\n";
    const std::vector<scm::CatalogBuildRow> rows = scm::BuildCatalog(
        o, catalog, c.catalog_build, [](const std::string& line) {
          std::cerr << "scm-build: " << scm::Printable(line) << "\n";
        });
    std::cout << scm::CatalogBuildTable(rows) << std::flush;
    for (const scm::CatalogBuildRow& r : rows)
      if (r.status == "failed") return 1;
    return 0;
  });
}

}  // namespace

int RunBuildTool(int argc, char** argv) {
  CLI::App app{
      "scm-build: build a SIFT-Cloud-Model (.scm) of an object from photos, "
      "using "
      "COLMAP 3.8 structure-from-motion"};
  scm::BuildOptions o;
  Choices choices;
  AddInputOptions(app, &o);
  AddFrameOptions(app, &o, &choices);
  AddFeatureOptions(app, &o, &choices);
  AddSfmOptions(app, &o, &choices);
  AddModelOptions(app, &o, &choices);
  AddColmapOptions(app, &o);
  AddCatalogOptions(app, &choices);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (choices.catalog.empty() && o.out.empty()) {
    std::cerr << "scm-build: error: --out is required (or --catalog)\n";
    return 2;
  }
  if (!ApplyChoices(choices, &o)) return 2;
  if (!choices.catalog.empty()) return BuildCatalog(o, choices);
  // One rule for every option: a value out of range is a usage error,
  // found before any work; what goes wrong later is a failure (exit 1).
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << "scm-build: error: " << scm::Printable(e.what()) << "\n";
    return 2;
  }
  return Build(o);
}

int main(int argc, char** argv) {
  return scm::RunTool("scm-build", RunBuildTool, argc, argv);
}
