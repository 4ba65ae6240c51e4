// scm-detect: find SIFT-Cloud-Models in frames; poses as JSON Lines.
//
// This file parses and checks the command line, opens the inputs and the
// sinks, and runs a DetectionStream (detector/detection_stream.h), which
// holds the frame loop.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>

#include <sys/stat.h>

#include <CLI/CLI.hpp>

#include "common/camera.h"
#include "common/catalog.h"
#include "common/cli.h"
#include "common/file_util.h"
#include "common/image_io.h"
#include "common/model.h"
#include "common/strings.h"
#include "detector/detection_stream.h"
#include "detector/detector.h"
#include "detector/frame_source.h"
#include "detector/sinks.h"

namespace {

// The command line: the detector's and the stream's options, and what the
// tool opens for them.
struct DetectArgs {
  std::vector<std::string> model_paths;
  std::string catalog_path;
  // The catalog's models (after --model's in model_paths): their names.
  std::vector<std::string> catalog_names;
  std::string camera_path, input;
  std::string stereo_path;  // --stereo: the rig; its left camera the frames'.
  std::string depth_rig_path;  // --depth-rig: colour and depth cameras.
  // --right given a video, an image or a camera (not a folder): read in
  // step with --input, the pairs side by side.
  std::string right_source;
  double fx = 0, fy = 0, cx = -1, cy = -1;
  std::string jsonl_path, bop_path, overlay_path;
  std::vector<std::string> obj_ids;
  int scene_id = -1;  // -1: from the input's folder name.
  double bop_mm_per_unit = 0;
  scm::DetectorOptions options;
  scm::DetectionStreamOptions stream;
  // Options stated the other way round, or whose default is the model's.
  bool no_gating = false, no_guided = false, no_coarse_first = false;
  bool coarse_first = false;
  bool show = false, realtime = false;
  int show_wait_ms = 0;
  int first_octave = -99;  // -99: the model's.
};

// The names of the enumerated options' values, in the order --help lists
// them.
const std::vector<std::pair<std::string, scm::DescriptorIndexOptions::Backend>>&
IndexBackendNames() {
  using Backend = scm::DescriptorIndexOptions::Backend;
  static const std::vector<std::pair<std::string, Backend>> names = {
      {"auto", Backend::kAuto},
      {"pca", Backend::kPca},
      {"kdtree", Backend::kKdTree},
      {"bruteforce", Backend::kBruteForce},
      {"ivf", Backend::kIvf}};
  return names;
}

template <typename Enum>
std::vector<std::pair<std::string, Enum>> NamesOf(
    std::initializer_list<Enum> values) {
  std::vector<std::pair<std::string, Enum>> names;
  for (const Enum v : values) names.emplace_back(scm::ToString(v), v);
  return names;
}

void AddInputOptions(CLI::App& app, DetectArgs* a) {
  app.add_option("--model", a->model_paths,
                 "Model file (.scm); repeat for several models");
  app.add_option("--catalog", a->catalog_path,
                 "A catalog: a folder of models (*.scm, each named by its "
                 "file name) or a manifest (JSON) naming models, their names "
                 "and object ids (docs/usage.md); with or without --model")
      ->check(CLI::ExistingPath);
  auto* cam_opt = app.add_option("--camera", a->camera_path,
                                 "OpenCV calibration file (YAML/XML)")
                      ->check(CLI::ExistingFile);
  app.add_option("--fx", a->fx, "Focal length x, pixels (instead of --camera)")
      ->check(scm::PositiveFinite())
      ->excludes(cam_opt);
  app.add_option("--fy", a->fy, "Focal length y, pixels (default: --fx)")
      ->check(scm::PositiveFinite())
      ->excludes(cam_opt);
  app.add_option("--cx", a->cx,
                 "Principal point x, pixels (default: image centre)")
      ->check(scm::NonNegativeFinite())
      ->excludes(cam_opt);
  app.add_option("--cy", a->cy,
                 "Principal point y, pixels (default: image centre)")
      ->check(scm::NonNegativeFinite())
      ->excludes(cam_opt);
  app.add_option("--input", a->input,
                 "An image, a folder of images, a video file or a camera "
                 "index (required)");
}

void AddOutputOptions(CLI::App& app, DetectArgs* a) {
  app.add_option("--jsonl", a->jsonl_path,
                 "Write JSON Lines here (default: standard output)");
  app.add_option("--bop", a->bop_path,
                 "Also write BOP19 results CSV here (t in millimetres, score "
                 "the confidence, im_id from the frame's file name)");
  app.add_option("--obj-id", a->obj_ids,
                 "With --bop: NAME=ID, a model's BOP object id (NAME its name "
                 "or file stem); repeat per model. Default: the number in the "
                 "model's name (obj_000005 -> 5)");
  app.add_option("--scene-id", a->scene_id,
                 "With --bop: the BOP scene id. Default: the input folder's "
                 "number (test/000048/rgb -> 48), else 0")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--bop-mm-per-unit", a->bop_mm_per_unit,
                 "With --bop: millimetres per model unit, for a model "
                 "without metric units")
      ->check(scm::PositiveFinite());
  app.add_option("--overlay", a->overlay_path,
                 "Draw detections (axes, 3D box) into PNGs in this folder, or "
                 "a video (.mp4/.avi)");
  app.add_flag("--show", a->show,
               "Show each frame's overlay in a window, with the detector's "
               "time and the frame rate. Keys: q/Esc quit, space pause, n "
               "step while paused, s save the frame shown "
               "(<frame>_shown.png in the current folder)");
  app.add_option("--show-wait", a->show_wait_ms,
                 "With --show: each frame stays at least this many ms (0: as "
                 "fast as frames come)")
      ->check(CLI::Range(0, 60000))
      ->capture_default_str();
  app.add_flag("--realtime", a->realtime,
               "Play a video file at its frame rate as if live: frames the "
               "detector has no time for are dropped, as from a camera "
               "(always so for a camera), and each line says how many "
               "(\"skipped\")");
}

void AddFrameOptions(CLI::App& app, scm::DetectionStreamOptions* stream) {
  app.add_option("--every", stream->every, "Process every N-th frame")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-frames", stream->max_frames,
                 "Stop after N processed frames (0 = all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

// RGB-D: registered depth frames.
void AddDepthOptions(CLI::App& app, DetectArgs* a) {
  scm::DetectionStreamOptions* stream = &a->stream;
  auto* depth =
      app.add_option("--depth", stream->depth_dir,
                     "Folder of depth frames registered to the colour frames "
                     "(16-bit PNG named as the frame, or its stem .png; value "
                     "x --depth-scale = mm, 0 = no measurement): each pose is "
                     "refined with its inliers' depths and rejected where the "
                     "sensor sees through the object")
          ->check(CLI::ExistingDirectory);
  app.add_option("--depth-scale", stream->depth_scale,
                 "With --depth: millimetres per depth unit (BOP's "
                 "depth_scale)")
      ->check(scm::PositiveFinite())
      ->needs(depth)
      ->capture_default_str();
  app.add_option("--depth-mm-per-unit", stream->depth_mm_per_unit,
                 "With --depth: millimetres per model unit, for a model "
                 "without metric units (default: the model's, which must be "
                 "mm)")
      ->check(scm::PositiveFinite())
      ->needs(depth);
  app.add_option("--depth-noise", stream->depth.noise_mm_at_1m,
                 "With --depth: the sensor's depth noise at 1 m, mm (it "
                 "grows with the square of the distance)")
      ->check(scm::NonNegativeFinite())
      ->needs(depth)
      ->capture_default_str();
  app.add_option("--depth-rig", a->depth_rig_path,
                 "With --depth, for depth frames not registered to the "
                 "colour frames: the two cameras' stereo calibration (as "
                 "--stereo reads it: M1 D1 the colour camera, whose "
                 "intrinsics --camera gives; M2 D2 the depth camera; R T "
                 "the depth camera's pose from the colour one, mm); each "
                 "depth frame is mapped onto the colour frame")
      ->check(CLI::ExistingFile)
      ->needs(depth);
  app.add_flag("!--depth-no-surface", stream->depth.use_surface,
               "With --depth: refine with the inliers' depths even where "
               "the model holds a fused surface (default: point-to-plane "
               "ICP against it)")
      ->needs(depth);
}

// Stereo: a calibrated rig and its right frames.
void AddStereoOptions(CLI::App& app, DetectArgs* a) {
  scm::DetectionStreamOptions* stream = &a->stream;
  auto* stereo =
      app.add_option("--stereo", a->stereo_path,
                     "A stereo rig's calibration (OpenCV FileStorage as "
                     "stereoCalibrate gives it: M1 D1 M2 D2 R T, image_width, "
                     "image_height; T in mm): the frames are its left "
                     "camera's (instead of --camera), and each pose is "
                     "refined with the right frame (--right or "
                     "--side-by-side) by triangulation")
          ->check(CLI::ExistingFile);
  auto* right =
      app.add_option("--right", stream->right_dir,
                     "With --stereo: the right camera's frames: a folder "
                     "(named as the left ones), or a video, an image or a "
                     "camera index read in step with --input")
          ->check(CLI::ExistingPath |
                  CLI::Validator(
                      [](std::string& s) {
                        return !s.empty() &&
                                       s.find_first_not_of("0123456789") ==
                                           std::string::npos
                                   ? std::string()
                                   : "not a camera index";
                      },
                      "INDEX"))
          ->needs(stereo);
  app.add_flag("--side-by-side", stream->side_by_side,
               "With --stereo: each frame holds the left and right images "
               "side by side (left half, right half)")
      ->needs(stereo)
      ->excludes(right);
  app.add_option("--stereo-mm-per-unit", stream->stereo_mm_per_unit,
                 "With --stereo: millimetres per model unit, for a model "
                 "without metric units (default: the model's, which must be "
                 "mm)")
      ->check(scm::PositiveFinite())
      ->needs(stereo);
}

void AddMatchingOptions(CLI::App& app, DetectArgs* a) {
  scm::DetectorOptions& o = a->options;
  app.add_option("--ratio", o.max_ratio, "Lowe's ratio test, in (0, 1]")
      ->check(scm::PositiveFinite() & CLI::Range(0.0, 1.0))
      ->capture_default_str();
  using RatioTest = scm::DetectorOptions::RatioTest;
  static const std::vector<std::pair<std::string, RatioTest>> ratio_tests = {
      {"per-object", RatioTest::kPerObject}, {"global", RatioTest::kGlobal}};
  scm::AddEnumOption(
      app, "--ratio-test", &o.ratio_test, ratio_tests,
      "With several models: per-object (the ratio test within each model; "
      "a match nearly as close to several models goes to each, and of "
      "detections on the same keypoints the one with more inliers is kept) "
      "or global (over all models at once)");
  app.add_option("--gate-angle", o.gating.max_angle_deg,
                 "View-vector gating angle, degrees, in (0, 180]")
      ->check(scm::PositiveFinite() & CLI::Range(0.0, 180.0))
      ->capture_default_str();
  app.add_flag("--no-gating", a->no_gating, "Disable view-vector gating");
  app.add_flag("--hess-check", o.hess_check.enabled,
               "After gating, also keep only the matches on one homography "
               "from the most-voted training view (the SIFT-Cloud-Model "
               "paper's 2D check, for comparison)");
  app.add_option("--hess-px", o.hess_check.max_error_px,
                 "Threshold of --hess-check, pixels")
      ->check(scm::PositiveFinite())
      ->capture_default_str();
}

// --min-inliers and --min-confidence: which poses are reported.
void AddAcceptanceOptions(CLI::App& app, scm::DetectorOptions* o) {
  app.add_option("--min-inliers", o->pose.min_inliers,
                 "Minimum PnP inliers to accept (4 or more)")
      ->check(CLI::Range(4, 1000000))
      ->capture_default_str();
  app.add_option("--min-confidence", o->min_confidence,
                 "Report only poses whose calibrated confidence (the "
                 "probability of being within 5 degrees / 5%, the JSON "
                 "line's `confidence`) is at least this: the default reports "
                 "a pose only when it is more likely right than wrong, higher "
                 "trades recall for precision, 0 reports every pose that "
                 "passes verification")
      ->check(scm::FiniteNumber() & CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--min-surface-support", o->support.min_fraction,
                 "Report a pose only when at least this fraction of the "
                 "frame's 32-pixel cells where it puts the object's surface "
                 "hold keypoints (the JSON line's `surface_support`): a pose "
                 "fitted to a look-alike (one face's texture on a can or a "
                 "poster) predicts the rest of the object where the frame is "
                 "blank; 0 turns the check off")
      ->check(scm::FiniteNumber() & CLI::Range(0.0, 1.0))
      ->capture_default_str();
}

void AddFeatureOptions(CLI::App& app, DetectArgs* a) {
  scm::AddEnumOption(app, "--index", &a->options.index.backend,
                     IndexBackendNames(),
                     "Descriptor index: pca (exact search in 32 principal "
                     "components, candidates ranked by the full distance), "
                     "kdtree (FLANN), bruteforce (exact), ivf (an inverted "
                     "file over the principal components, for catalogs), or "
                     "auto (pca up to 20,000 model descriptors; beyond, ivf "
                     "for several models, kdtree for one)");
  app.add_option("--ivf-probes", a->options.index.ivf_probes,
                 "ivf: lists scanned per query (more: slower, closer to "
                 "exact)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--index-checks", a->options.index.num_checks,
                 "kdtree: descriptors compared per query (more: slower, "
                 "closer to exact)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--index-trees", a->options.index.num_trees,
                 "kdtree: randomized trees")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--first-octave", a->first_octave,
                 "Extract frame features from this SIFT octave (-1 upsampled, "
                 "0 native: faster, fewer fine features). Default: the "
                 "model's, one octave later per doubling for frames at least "
                 "1.5x wider than its training photos")
      ->check(CLI::Range(-1, 4));
  auto* no_coarse =
      app.add_flag("--no-coarse-first", a->no_coarse_first,
                   "Search every frame from the finest octave at once, "
                   "instead of from the next octave first (about 3x faster) "
                   "and the finest only for the models that finds absent. "
                   "Default: coarse first with one model, the finest at "
                   "once with several (some model is nearly always absent)");
  app.add_flag("--coarse-first", a->coarse_first,
               "Search coarse first with several models too")
      ->excludes(no_coarse);
  app.add_option("--max-features", a->options.max_num_features,
                 "Keep at most N frame features, strongest first (0 = the "
                 "model's limit)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

void AddTrackingOptions(CLI::App& app, scm::DetectionStreamOptions* stream) {
  app.add_flag("--track", stream->track,
               "Tracking for video and sequences: the previous frame's "
               "inliers followed by optical flow and the pose verified "
               "again; every --track-refresh frames, or when that fails, "
               "SIFT near the previous poses; full detection when an object "
               "is lost, found weakly (under 24 inliers or a quarter of "
               "its local matches, or over 1 px mean error; by flow, under "
               "half the inliers of its last SIFT frame) or moved more than "
               "15 degrees or 15% of its distance from the previous frame");
  app.add_option("--track-refresh", stream->flow.refresh_every,
                 "With --track: SIFT near the previous poses at least every "
                 "N frames, optical flow in between (1 = SIFT every frame)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--track-skip", stream->flow.max_skipped_local_searches,
                 "With --track: after a failed search near the previous "
                 "poses, send the next 1, 2, 4, ... frames (for that many "
                 "failures in a row, at most N) straight to full detection "
                 "(0 = always search near the previous poses first)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--smooth", stream->smooth,
                 "With --track: exponential SE(3) smoothing of the reported "
                 "poses, the weight of each new pose in (0, 1] (1 = none)")
      ->check(scm::FiniteNumber() & CLI::Range(0.01, 1.0))
      ->capture_default_str();
}

void AddSearchOptions(CLI::App& app, DetectArgs* a) {
  app.add_flag("--no-guided", a->no_guided,
               "No guided matching (matching near the points projected by a "
               "loose seed pose when the distinctive matches give no pose)");
  app.add_option("--max-instances", a->options.max_instances,
                 "Instances of each model to look for per frame")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
}

// The minimal solver and the refinement of PnP-RANSAC.
void AddPoseOptions(CLI::App& app, scm::DetectorOptions* o) {
  using scm::PnpSolver;
  using scm::PoseRefinement;
  static const auto solvers =
      NamesOf({PnpSolver::kAp3p, PnpSolver::kP3p, PnpSolver::kEpnp,
               PnpSolver::kPosit, PnpSolver::kGrunert});
  static const auto refinements = NamesOf(
      {PoseRefinement::kCeres, PoseRefinement::kLm, PoseRefinement::kNone});
  scm::AddEnumOption(app, "--solver", &o->pose.solver, solvers,
                     "Minimal solver in PnP-RANSAC: ap3p, p3p, epnp (OpenCV's "
                     "loop), posit or grunert (the project's loop)");
  scm::AddEnumOption(app, "--refine", &o->pose.refinement, refinements,
                     "Pose refinement: ceres (all matches, robust loss), lm "
                     "(OpenCV, RANSAC inliers) or none");
}

// After parsing: the options whose command line is not the field itself.
void ApplyDerivedOptions(DetectArgs* a) {
  if (a->first_octave != -99) a->options.first_octave = a->first_octave;
  a->options.guided.enabled = !a->no_guided;
  using CoarseFirst = scm::DetectorOptions::CoarseFirst;
  a->options.coarse_first = a->no_coarse_first ? CoarseFirst::kOff
                            : a->coarse_first  ? CoarseFirst::kOn
                                               : CoarseFirst::kAuto;
  a->options.gating.enabled = !a->no_gating;
  // A right source that is not a folder is paired with the input frame by
  // frame, side by side.
  std::error_code error;
  if (!a->stream.right_dir.empty() &&
      !std::filesystem::is_directory(a->stream.right_dir, error)) {
    a->right_source = a->stream.right_dir;
    a->stream.right_dir.clear();
    a->stream.side_by_side = true;
  }
}

// The usage errors CLI11 does not see; an exit code when there is one.
std::optional<int> CheckUsage(const DetectArgs& a) {
  if (a.model_paths.empty() && a.catalog_path.empty()) {
    std::cerr << "scm-detect: error: give --model MODEL.scm (repeatable) or "
                 "--catalog"
              << (a.input.empty() ? ", and --input" : "") << "\n";
    return 2;
  }
  if (a.input.empty()) {
    std::cerr << "scm-detect: error: --input is required\n";
    return 2;
  }
  // One rule for every option: a value out of range is a usage error.
  try {
    a.options.Check();
    a.stream.flow.Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << "scm-detect: error: " << e.what() << "\n";
    return 2;
  }
  if (!a.stereo_path.empty()) {
    if (!a.camera_path.empty() || a.fx > 0) {
      std::cerr << "scm-detect: error: --stereo holds the frames' camera: "
                   "give it without --camera or --fx\n";
      return 2;
    }
    if (a.stream.right_dir.empty() && !a.stream.side_by_side) {
      std::cerr << "scm-detect: error: --stereo needs the right frames: "
                   "--right DIR or --side-by-side\n";
      return 2;
    }
  } else if (a.camera_path.empty() && !(a.fx > 0)) {
    std::cerr << "scm-detect: error: give --camera CALIB.yaml or --fx (and "
                 "optionally --fy "
                 "--cx --cy)\n";
    return 2;
  }
  return std::nullopt;
}

// --catalog's models into model_paths, their names into catalog_names and
// their ids into obj_ids (where --obj-id does not name them).
std::optional<int> AddCatalog(DetectArgs* a) {
  if (a->catalog_path.empty()) return std::nullopt;
  try {
    const scm::Catalog catalog = scm::ReadCatalog(a->catalog_path);
    for (const scm::CatalogEntry& e : catalog.objects) {
      a->model_paths.push_back(e.model);
      a->catalog_names.push_back(e.name);
      const bool named = std::any_of(
          a->obj_ids.begin(), a->obj_ids.end(),
          [&](const std::string& s) { return s.rfind(e.name + "=", 0) == 0; });
      if (e.id > 0 && !named)
        a->obj_ids.push_back(e.name + "=" + std::to_string(e.id));
    }
  } catch (const std::exception& e) {
    std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  return std::nullopt;
}

// An output must never overwrite an input, whatever it is called: the
// models, the calibration, the input (file or folder) and its frames.
std::optional<int> RefuseOutputsThatAreInputs(const DetectArgs& a) {
  std::vector<std::string> inputs = a.model_paths;
  if (!a.camera_path.empty()) inputs.push_back(a.camera_path);
  if (!a.stereo_path.empty()) inputs.push_back(a.stereo_path);
  if (!a.depth_rig_path.empty()) inputs.push_back(a.depth_rig_path);
  if (!a.stream.depth_dir.empty()) inputs.push_back(a.stream.depth_dir);
  if (!a.stream.right_dir.empty()) inputs.push_back(a.stream.right_dir);
  if (!a.right_source.empty()) inputs.push_back(a.right_source);
  inputs.push_back(a.input);
  struct stat st;
  if (::stat(a.input.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    try {
      for (const std::string& f : scm::ListImageFiles(a.input, nullptr))
        inputs.push_back(f);
    } catch (const std::exception&) {
      // An unreadable folder is reported when it is opened.
    }
  }
  for (const auto& [flag, path] :
       {std::pair<const char*, const std::string&>{"--jsonl", a.jsonl_path},
        {"--bop", a.bop_path},
        {"--overlay", a.overlay_path}}) {
    if (path.empty()) continue;
    const std::string same = scm::InputNamedByOutput(path, inputs);
    if (same.empty()) continue;
    std::cerr << "scm-detect: error: " << flag << " " << scm::Printable(path)
              << " is the input " << scm::Printable(same)
              << " (the same file or folder): writing it would destroy the "
                 "input; "
                 "choose another output\n";
    return 2;
  }
  return std::nullopt;
}

// The models, the calibration and the frame source.
struct Inputs {
  std::unique_ptr<scm::Detector> detector;
  std::unique_ptr<scm::FrameSource> source;
};

std::optional<int> OpenInputs(DetectArgs* a, Inputs* in) {
  try {
    const auto start = std::chrono::steady_clock::now();
    std::vector<scm::ObjectModel> models;
    const size_t first_of_catalog =
        a->model_paths.size() - a->catalog_names.size();
    for (size_t k = 0; k < a->model_paths.size(); ++k) {
      models.push_back(scm::ReadModel(a->model_paths[k]));
      // A catalog's names are its detections' names (unique in it).
      if (k >= first_of_catalog)
        models.back().name = a->catalog_names[k - first_of_catalog];
    }
    int64_t descriptors = 0;
    for (const scm::ObjectModel& m : models)
      descriptors += m.descriptors.rows();
    in->detector =
        std::make_unique<scm::Detector>(std::move(models), a->options);
    std::cerr << scm::Format(
        "scm-detect: %zu model(s), %lld descriptors, loaded and indexed in "
        "%.2f s; resident memory %.0f MiB\n",
        a->model_paths.size(), static_cast<long long>(descriptors),
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count(),
        scm::ResidentMegabytes());
    scm::FrameCameraOptions& camera = a->stream.camera;
    if (!a->camera_path.empty()) {
      camera.calibration = scm::ReadCalibration(a->camera_path);
      camera.calibration_path = a->camera_path;
    }
    if (!a->depth_rig_path.empty()) {
      a->stream.depth_rig = scm::ReadStereoCalibration(a->depth_rig_path);
      a->stream.depth_rig_path = a->depth_rig_path;
    }
    if (!a->stereo_path.empty()) {
      a->stream.stereo = scm::ReadStereoCalibration(a->stereo_path);
      a->stream.stereo_path = a->stereo_path;
      camera.calibration = a->stream.stereo->left;
      camera.calibration_path = a->stereo_path;
    }
    camera.fx = a->fx;
    camera.fy = a->fy;
    camera.cx = a->cx;
    camera.cy = a->cy;
    in->source = scm::OpenFrameSource(a->input);
    if (!a->right_source.empty()) {
      // Two cameras: each read as it delivers, the newest of each paired.
      std::unique_ptr<scm::FrameSource> right =
          scm::OpenFrameSource(a->right_source);
      if (right->IsLive()) right = scm::LatestOnly(std::move(right));
      if (in->source->IsLive())
        in->source = scm::LatestOnly(std::move(in->source));
      in->source = scm::SideBySide(std::move(in->source), std::move(right));
    }
    if (a->realtime && !in->source->IsLive()) {
      const double fps = in->source->FramesPerSecond();
      if (fps <= 0) {
        std::cerr << "scm-detect: error: --realtime needs a video file with "
                     "a frame rate, or a camera; "
                  << scm::Printable(in->source->Describe()) << " has none\n";
        return 2;
      }
      in->source = scm::AtFrameRate(std::move(in->source), fps);
    }
    // Files and folders are decoded a frame ahead while the detector works;
    // a live source is read on its own thread as it delivers, the detector
    // given the newest frame (the frames it had no time for dropped and
    // counted in the next line's "skipped").
    if (in->source->IsLive())
      in->source = scm::LatestOnly(std::move(in->source));
    else
      in->source = scm::ReadAhead(std::move(in->source), 2);
  } catch (const std::exception& e) {
    std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  return std::nullopt;
}

// The output files, opened before the first frame.
struct Outputs {
  std::ofstream jsonl_file;
  std::unique_ptr<scm::BopCsvSink> bop;
  std::unique_ptr<scm::OverlaySink> overlay;
  std::unique_ptr<scm::LiveWindow> window;
};

// BOP's conventions need an object id and millimetres for every model:
// without them the rows would be wrong, so it is a usage error.
std::optional<int> OpenBop(DetectArgs* a, const scm::Detector& detector,
                           Outputs* out) {
  std::vector<scm::BopObject> objects;
  try {
    objects = scm::ResolveBopObjects(detector.models(), a->model_paths,
                                     a->obj_ids, a->bop_mm_per_unit);
  } catch (const std::invalid_argument& e) {
    std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
    return 2;
  }
  if (a->scene_id < 0) {
    const std::optional<int> from_folder = scm::BopSceneId(a->input);
    a->scene_id = from_folder.value_or(0);
    std::cerr << "scm-detect: BOP scene_id " << a->scene_id
              << (from_folder ? " (from the input's folder name)"
                              : " (the input's folder has no number; "
                                "--scene-id sets it)")
              << "\n";
  }
  try {
    out->bop =
        std::make_unique<scm::BopCsvSink>(a->bop_path, std::move(objects));
  } catch (const std::exception& e) {
    std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  return std::nullopt;
}

std::optional<int> OpenOutputs(DetectArgs* a, const scm::Detector& detector,
                               Outputs* out) {
  if (!a->jsonl_path.empty()) {
    out->jsonl_file.open(a->jsonl_path);
    if (!out->jsonl_file) {
      std::cerr << "scm-detect: error: " << scm::Printable(a->jsonl_path)
                << ": cannot open for writing\n";
      return 1;
    }
  }
  if (!a->bop_path.empty()) {
    if (const std::optional<int> rc = OpenBop(a, detector, out)) return rc;
  }
  const int rc = scm::ExitCodeOf("scm-detect", [&] {
    if (!a->overlay_path.empty()) {
      out->overlay = std::make_unique<scm::OverlaySink>(a->overlay_path,
                                                        &detector.models());
    }
    if (a->show) {
      out->window = std::make_unique<scm::LiveWindow>(&detector.models(),
                                                      a->show_wait_ms);
    }
    return 0;
  });
  if (rc != 0) return rc;
  return std::nullopt;
}

void PrintSummary(const scm::DetectionStream& stream,
                  const scm::Detector& detector, double seconds) {
  const scm::DetectionStreamSummary s = stream.summary();
  std::cerr << "scm-detect: " << s.processed << " frames (" << s.errors
            << " unreadable or failed) in " << seconds << " s, "
            << (seconds > 0 ? s.processed / seconds : 0) << " fps;";
  if (s.skipped > 0) {
    std::cerr << " " << s.skipped
              << " frames of the live source skipped (the detector was "
                 "slower than it);";
  }
  for (size_t k = 0; k < s.found.size(); ++k) {
    std::cerr << " " << scm::Printable(detector.models()[k].name) << ": "
              << s.found[k] << " detections;";
  }
  if (stream.tracking()) {
    std::cerr << " tracking: " << s.flow_frames << " frames by optical flow, "
              << s.detector_frames << " by SIFT;";
  }
  std::cerr << "\n";
}

}  // namespace

int RunDetect(int argc, char** argv) {
  CLI::App app{
      "scm-detect: find objects (SIFT-Cloud-Models) and their 6-DoF poses in "
      "frames"};
  DetectArgs args;
  // The order of these is the order of --help.
  AddInputOptions(app, &args);
  AddOutputOptions(app, &args);
  AddFrameOptions(app, &args.stream);
  AddDepthOptions(app, &args);
  AddStereoOptions(app, &args);
  AddMatchingOptions(app, &args);
  AddAcceptanceOptions(app, &args.options);
  AddFeatureOptions(app, &args);
  AddTrackingOptions(app, &args.stream);
  AddSearchOptions(app, &args);
  AddPoseOptions(app, &args.options);
  app.add_flag("--log-memory", args.stream.log_memory,
               "Add the process's resident memory (rss_mb) to every line");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  ApplyDerivedOptions(&args);
  if (const std::optional<int> rc = CheckUsage(args)) return *rc;
  if (const std::optional<int> rc = AddCatalog(&args)) return *rc;
  if (const std::optional<int> rc = RefuseOutputsThatAreInputs(args))
    return *rc;
  Inputs in;
  if (const std::optional<int> rc = OpenInputs(&args, &in)) return *rc;
  // Depth and stereo measure millimetres: a model without units cannot be
  // compared with them.
  for (const auto& [flag, used] :
       {std::pair<const char*, bool>{
            "--depth",
            !args.stream.depth_dir.empty() && !args.stream.depth_mm_per_unit},
        {"--stereo", args.stream.stereo && !args.stream.stereo_mm_per_unit}}) {
    if (!used) continue;
    for (const scm::ObjectModel& m : in.detector->models()) {
      if (m.units != "mm") {
        std::cerr << "scm-detect: error: " << flag << ": model "
                  << scm::Printable(m.name)
                  << " has no metric units; build it in millimetres "
                     "(--board, --object-size, --known-distance) or give "
                  << flag << "-mm-per-unit\n";
        return 1;
      }
    }
  }
  Outputs out;
  if (const std::optional<int> rc = OpenOutputs(&args, *in.detector, &out))
    return *rc;
  std::cerr << "scm-detect: input " << in.source->Describe() << "\n";

  const auto start = std::chrono::steady_clock::now();
  scm::DetectionStreamSinks sinks;
  sinks.jsonl = args.jsonl_path.empty() ? &std::cout : &out.jsonl_file;
  sinks.jsonl_path = args.jsonl_path;
  sinks.bop = out.bop.get();
  sinks.bop_scene_id = args.scene_id;
  sinks.overlay = out.overlay.get();
  sinks.window = out.window.get();
  sinks.log = &std::cerr;
  scm::DetectionStream stream(*in.detector, args.stream, sinks);
  if (!stream.Run(in.source.get())) return 1;
  if (!in.source->EndNote().empty()) {
    std::cerr << "scm-detect: warning: " << in.source->EndNote() << "\n";
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  if (out.window) {
    for (const std::string& path : out.window->saved())
      std::cerr << "scm-detect: saved " << scm::Printable(path) << "\n";
    if (stream.quit()) std::cerr << "scm-detect: stopped from the window\n";
  }
  PrintSummary(stream, *in.detector, seconds);
  return 0;
}

int main(int argc, char** argv) {
  return scm::RunTool("scm-detect", RunDetect, argc, argv);
}
