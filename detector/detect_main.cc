// scm-detect: find SIFT-Cloud-Models in frames; poses as JSON Lines.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>

#include <sys/stat.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/camera.h"
#include "common/cli.h"
#include "common/file_util.h"
#include "common/image_io.h"
#include "common/model.h"
#include "detector/confidence.h"
#include "detector/detector.h"
#include "detector/flow_tracker.h"
#include "detector/frame_source.h"
#include "detector/sinks.h"
#include "detector/smoothing.h"

namespace {

nlohmann::json DetectionJson(const scm::Detection& d, const std::string& units,
                             double noise_px) {
  const scm::ConfidenceFeatures features =
      scm::ConfidenceFeaturesOf(d, noise_px);
  const Eigen::Matrix3d r = d.cam_from_object.RotationMatrix();
  const Eigen::Vector3d& t = d.cam_from_object.translation;
  const Eigen::Quaterniond& q = d.cam_from_object.rotation;
  // R = Rz(yaw) Ry(pitch) Rx(roll), degrees (rigid3.h).
  const Eigen::Vector3d rpy = scm::RollPitchYawDeg(r);
  return {{"model", scm::EscapeInvalidUtf8(d.model_name)},
          {"score", d.score},
          {"confidence", d.confidence},
          {"confidence_features",
           std::vector<double>(features.begin(), features.end())},
          {"R",
           {r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0),
            r(2, 1), r(2, 2)}},
          {"t", {t.x(), t.y(), t.z()}},
          {"units", units},
          {"quaternion_wxyz", {q.w(), q.x(), q.y(), q.z()}},
          {"roll_pitch_yaw_deg", {rpy.x(), rpy.y(), rpy.z()}},
          {"inliers", d.num_inliers},
          {"matches", d.num_matches},
          {"gated", d.num_gated},
          {"reproj_px", d.mean_reproj_px},
          {"view_angle_deg", d.mean_view_angle_deg},
          {"alternative_rms_ratio", d.alternative_rms_ratio},
          {"guided", d.guided},
          {"tracked", d.tracked},
          {"flow", d.flow},
          {"std_rotation_deg", d.rotation_std_deg},
          {"std_translation_ratio", d.translation_std_ratio}};
}

// The process's resident memory (VmRSS), in MiB; -1 where /proc is absent.
double ResidentMegabytes() {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key) {
    if (key == "VmRSS:") {
      double kb = 0;
      status >> kb;
      return kb / 1024.0;
    }
    status.ignore(1 << 16, '\n');
  }
  return -1;
}

// The bytes of text as lower-case hexadecimal, two digits each.
std::string HexBytes(const std::string& text) {
  static const char kDigits[] = "0123456789abcdef";
  std::string out;
  for (const char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    out += kDigits[c >> 4];
    out += kDigits[c & 15];
  }
  return out;
}

// Writes one JSON line and flushes it; false (with a message) when the
// output cannot take it (a full disk, a closed pipe), so that no result is
// lost silently.
bool Emit(std::ostream& out, const nlohmann::json& line,
          const std::string& path) {
  // Text is made valid UTF-8 where it is put in; the replacing handler is
  // the last guard, so that no byte sequence can stop the run.
  out << line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)
      << "\n"
      << std::flush;
  if (out) return true;
  std::cerr << "scm-detect: error: "
            << (path.empty() ? std::string("standard output") : path)
            << ": write failed (disk full or output closed); stopping\n";
  return false;
}

}  // namespace

int RunDetect(int argc, char** argv) {
  CLI::App app{
      "scm-detect: find objects (SIFT-Cloud-Models) and their 6-DoF poses in "
      "frames"};
  std::vector<std::string> model_paths;
  std::string camera_path, input, jsonl_path, bop_path, overlay_path;
  double fx = 0, fy = 0, cx = -1, cy = -1;
  int every = 1, max_frames = 0;
  scm::DetectorOptions options;
  app.add_option("--model", model_paths,
                 "Model file (.scm); repeat for several models")
      ->required();
  auto* cam_opt = app.add_option("--camera", camera_path,
                                 "OpenCV calibration file (YAML/XML)")
                      ->check(CLI::ExistingFile);
  app.add_option("--fx", fx, "Focal length x, pixels (instead of --camera)")
      ->check(scm::PositiveFinite())
      ->excludes(cam_opt);
  app.add_option("--fy", fy, "Focal length y, pixels (default: --fx)")
      ->check(scm::PositiveFinite())
      ->excludes(cam_opt);
  app.add_option("--cx", cx,
                 "Principal point x, pixels (default: image centre)")
      ->check(scm::NonNegativeFinite())
      ->excludes(cam_opt);
  app.add_option("--cy", cy,
                 "Principal point y, pixels (default: image centre)")
      ->check(scm::NonNegativeFinite())
      ->excludes(cam_opt);
  app.add_option("--input", input,
                 "An image, a folder of images, a video file or a camera index")
      ->required();
  app.add_option("--jsonl", jsonl_path,
                 "Write JSON Lines here (default: standard output)");
  app.add_option("--bop", bop_path,
                 "Also write BOP19 results CSV here (t in millimetres, score "
                 "the confidence, im_id from the frame's file name)");
  std::vector<std::string> obj_ids;
  app.add_option("--obj-id", obj_ids,
                 "With --bop: NAME=ID, a model's BOP object id (NAME its name "
                 "or file stem); repeat per model. Default: the number in the "
                 "model's name (obj_000005 -> 5)");
  int scene_id = -1;
  app.add_option("--scene-id", scene_id,
                 "With --bop: the BOP scene id. Default: the input folder's "
                 "number (test/000048/rgb -> 48), else 0")
      ->check(CLI::NonNegativeNumber);
  double bop_mm_per_unit = 0;
  app.add_option("--bop-mm-per-unit", bop_mm_per_unit,
                 "With --bop: millimetres per model unit, for a model "
                 "without metric units")
      ->check(scm::PositiveFinite());
  app.add_option("--overlay", overlay_path,
                 "Draw detections (axes, 3D box) into PNGs in this folder, or "
                 "a video (.mp4/.avi)");
  app.add_option("--every", every, "Process every N-th frame")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-frames", max_frames,
                 "Stop after N processed frames (0 = all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--ratio", options.max_ratio, "Lowe's ratio test, in (0, 1]")
      ->check(scm::PositiveFinite() & CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--gate-angle", options.gating.max_angle_deg,
                 "View-vector gating angle, degrees, in (0, 180]")
      ->check(scm::PositiveFinite() & CLI::Range(0.0, 180.0))
      ->capture_default_str();
  bool no_gating = false;
  app.add_flag("--no-gating", no_gating, "Disable view-vector gating");
  app.add_flag("--hess-check", options.hess_check.enabled,
               "After gating, also keep only the matches on one homography "
               "from the most-voted training view (the SIFT-Cloud-Model "
               "paper's 2D check, for comparison)");
  app.add_option("--hess-px", options.hess_check.max_error_px,
                 "Threshold of --hess-check, pixels")
      ->check(scm::PositiveFinite())
      ->capture_default_str();
  app.add_option("--min-inliers", options.pose.min_inliers,
                 "Minimum PnP inliers to accept (4 or more)")
      ->check(CLI::Range(4, 1000000))
      ->capture_default_str();
  app.add_option("--min-confidence", options.min_confidence,
                 "Report only poses whose calibrated confidence (the "
                 "probability of being within 5 degrees / 5%, the JSON "
                 "line's `confidence`) is at least this; higher trades "
                 "recall for precision")
      ->check(scm::FiniteNumber() & CLI::Range(0.0, 1.0))
      ->capture_default_str();
  std::string backend = "auto";
  app.add_option("--index", backend,
                 "Descriptor index: pca (exact search in 32 principal "
                 "components, candidates ranked by the full distance), kdtree "
                 "(FLANN), bruteforce (exact), or auto (pca up to 20,000 model "
                 "descriptors, kdtree beyond)")
      ->check(CLI::IsMember({"auto", "pca", "kdtree", "bruteforce"}))
      ->capture_default_str();
  int first_octave = -99;
  app.add_option("--first-octave", first_octave,
                 "Extract frame features from this SIFT octave (-1 upsampled, "
                 "0 native: faster, fewer fine features). Default: the "
                 "model's, one octave later per doubling for frames at least "
                 "1.5x wider than its training photos")
      ->check(CLI::Range(-1, 4));
  app.add_option("--max-features", options.max_num_features,
                 "Keep at most N frame features, strongest first (0 = the "
                 "model's limit)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  bool track = false;
  app.add_flag("--track", track,
               "Tracking for video and sequences: the previous frame's "
               "inliers followed by optical flow and the pose verified "
               "again; every --track-refresh frames, or when that fails, "
               "SIFT near the previous poses; full detection when an object "
               "is lost, found weakly (under 24 inliers or over 1 px mean "
               "error) or moved more than 15 degrees or 15% of its distance "
               "from the previous frame");
  scm::FlowTrackingOptions flow_options;
  app.add_option("--track-refresh", flow_options.refresh_every,
                 "With --track: SIFT near the previous poses at least every "
                 "N frames, optical flow in between (1 = SIFT every frame)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  double smooth = 1.0;
  app.add_option("--smooth", smooth,
                 "With --track: exponential SE(3) smoothing of the reported "
                 "poses, the weight of each new pose in (0, 1] (1 = none)")
      ->check(scm::FiniteNumber() & CLI::Range(0.01, 1.0))
      ->capture_default_str();
  bool no_guided = false;
  app.add_flag("--no-guided", no_guided,
               "No guided matching (matching near the points projected by a "
               "loose seed pose when the distinctive matches give no pose)");
  app.add_option("--max-instances", options.max_instances,
                 "Instances of each model to look for per frame")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  std::string solver = "ap3p", refinement = "ceres";
  app.add_option("--solver", solver,
                 "Minimal solver in PnP-RANSAC: ap3p, p3p, epnp (OpenCV's "
                 "loop), posit or grunert (the project's loop)")
      ->check(CLI::IsMember({"ap3p", "p3p", "epnp", "posit", "grunert"}))
      ->capture_default_str();
  app.add_option("--refine", refinement,
                 "Pose refinement: ceres (all matches, robust loss), lm "
                 "(OpenCV, RANSAC inliers) or none")
      ->check(CLI::IsMember({"ceres", "lm", "none"}))
      ->capture_default_str();
  bool log_memory = false;
  app.add_flag("--log-memory", log_memory,
               "Add the process's resident memory (rss_mb) to every line");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (first_octave != -99) options.first_octave = first_octave;
  options.guided.enabled = !no_guided;
  scm::ParsePnpSolver(solver, &options.pose.solver);
  scm::ParsePoseRefinement(refinement, &options.pose.refinement);
  options.gating.enabled = !no_gating;
  // One rule for every option: a value out of range is a usage error.
  try {
    options.Check();
    flow_options.Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << "scm-detect: error: " << e.what() << "\n";
    return 2;
  }
  if (camera_path.empty() && !(fx > 0)) {
    std::cerr << "scm-detect: error: give --camera CALIB.yaml or --fx (and "
                 "optionally --fy "
                 "--cx --cy)\n";
    return 2;
  }
  // An output must never overwrite an input, whatever it is called: the
  // models, the calibration, the input (file or folder) and its frames.
  {
    std::vector<std::string> inputs = model_paths;
    if (!camera_path.empty()) inputs.push_back(camera_path);
    inputs.push_back(input);
    struct stat st;
    if (::stat(input.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
      try {
        for (const std::string& f : scm::ListImageFiles(input, nullptr))
          inputs.push_back(f);
      } catch (const std::exception&) {
        // An unreadable folder is reported when it is opened.
      }
    }
    for (const auto& [flag, path] :
         {std::pair<const char*, const std::string&>{"--jsonl", jsonl_path},
          {"--bop", bop_path},
          {"--overlay", overlay_path}}) {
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
  }
  using Backend = scm::DescriptorIndexOptions::Backend;
  options.index.backend = backend == "bruteforce" ? Backend::kBruteForce
                          : backend == "kdtree"   ? Backend::kKdTree
                          : backend == "pca"      ? Backend::kPca
                                                  : Backend::kAuto;
  std::unique_ptr<scm::Detector> detector;
  std::unique_ptr<scm::FrameSource> source;
  scm::CameraIntrinsics calibration;
  std::vector<std::string> units;
  std::vector<double> noise_px;  // Per model, for the confidence's figures.
  try {
    std::vector<scm::ObjectModel> models;
    for (const std::string& p : model_paths) {
      models.push_back(scm::ReadModel(p));
      units.push_back(models.back().units);
      noise_px.push_back(scm::ModelNoisePx(models.back()));
    }
    detector = std::make_unique<scm::Detector>(std::move(models), options);
    if (!camera_path.empty()) calibration = scm::ReadCalibration(camera_path);
    source = scm::OpenFrameSource(input);
  } catch (const std::invalid_argument& e) {
    std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  std::ofstream file;
  if (!jsonl_path.empty()) {
    file.open(jsonl_path);
    if (!file) {
      std::cerr << "scm-detect: error: " << scm::Printable(jsonl_path)
                << ": cannot open for writing\n";
      return 1;
    }
  }
  std::ostream& out = jsonl_path.empty() ? std::cout : file;
  std::unique_ptr<scm::BopCsvSink> bop;
  std::unique_ptr<scm::OverlaySink> overlay;
  if (!bop_path.empty()) {
    // BOP's conventions need an object id and millimetres for every model:
    // without them the rows would be wrong, so it is a usage error.
    std::vector<scm::BopObject> objects;
    try {
      objects = scm::ResolveBopObjects(detector->models(), model_paths, obj_ids,
                                       bop_mm_per_unit);
    } catch (const std::invalid_argument& e) {
      std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
      return 2;
    }
    if (scene_id < 0) {
      const std::optional<int> from_folder = scm::BopSceneId(input);
      scene_id = from_folder.value_or(0);
      std::cerr << "scm-detect: BOP scene_id " << scene_id
                << (from_folder ? " (from the input's folder name)"
                                : " (the input's folder has no number; "
                                  "--scene-id sets it)")
                << "\n";
    }
    try {
      bop = std::make_unique<scm::BopCsvSink>(bop_path, std::move(objects));
    } catch (const std::exception& e) {
      std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
      return 1;
    }
  }
  try {
    if (!overlay_path.empty()) {
      overlay =
          std::make_unique<scm::OverlaySink>(overlay_path, &detector->models());
    }
  } catch (const std::invalid_argument& e) {
    std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  std::cerr << "scm-detect: " << model_paths.size() << " model(s), input "
            << source->Describe() << "\n";

  const auto start = std::chrono::steady_clock::now();
  int processed = 0, errors = 0;
  std::vector<int> found(model_paths.size(), 0);
  bool warned_size = false, warned_aspect = false, warned_image_id = false;
  std::unique_ptr<scm::SequenceTracker> tracker;  // --track.
  if (track)
    tracker = std::make_unique<scm::SequenceTracker>(*detector, flow_options);
  std::unique_ptr<scm::PoseSmoother> smoother;
  if (track && smooth < 1.0)
    smoother = std::make_unique<scm::PoseSmoother>(smooth);
  scm::Frame frame;
  for (int n = 0; source->Next(&frame); ++n) {
    if (n % every != 0) continue;
    if (max_frames > 0 && processed >= max_frames) break;
    ++processed;
    // A name that is not valid UTF-8 (a file name is bytes) is written with
    // those bytes as \xNN, and losslessly as frame_hex.
    nlohmann::json line = {{"frame", scm::EscapeInvalidUtf8(frame.name)},
                           {"detections", nlohmann::json::array()}};
    if (!scm::IsValidUtf8(frame.name)) line["frame_hex"] = HexBytes(frame.name);
    if (!frame.error.empty() || frame.image.empty()) {
      line["error"] = frame.error.empty() ? "empty frame"
                                          : scm::EscapeInvalidUtf8(frame.error);
      ++errors;
      if (tracker) tracker->Reset();
      if (log_memory) line["rss_mb"] = ResidentMegabytes();
      if (!Emit(out, line, jsonl_path)) return 1;
      continue;
    }
    scm::CameraIntrinsics camera;
    if (!camera_path.empty()) {
      // Another size is rescaled (warned once); another aspect ratio is an
      // error of this frame (a folder may mix sizes).
      std::string note;
      try {
        camera = scm::CalibrationForImage(calibration, frame.image.cols,
                                          frame.image.rows, camera_path, &note);
      } catch (const std::exception& e) {
        line["error"] = scm::EscapeInvalidUtf8(e.what());
        ++errors;
        if (!warned_aspect) {
          std::cerr << "scm-detect: error: " << scm::Printable(e.what())
                    << "\n";
          warned_aspect = true;
        }
        if (tracker) tracker->Reset();
        if (log_memory) line["rss_mb"] = ResidentMegabytes();
        if (!Emit(out, line, jsonl_path)) return 1;
        continue;
      }
      if (!note.empty() && !warned_size) {
        std::cerr << "scm-detect: warning: " << scm::Printable(note) << "\n";
        warned_size = true;
      }
    } else {
      camera = scm::CameraIntrinsics::Pinhole(frame.image.cols,
                                              frame.image.rows, fx);
      camera.fy = fy > 0 ? fy : fx;
      if (cx >= 0) camera.cx = cx;
      if (cy >= 0) camera.cy = cy;
    }
    const auto t0 = std::chrono::steady_clock::now();
    scm::DetectionReport report;
    try {
      report = tracker ? tracker->Next(frame.image, camera)
                       : detector->Detect(frame.image, camera);
    } catch (const std::exception& e) {
      // Never a crash on a frame: the frame is reported, the run goes on.
      line["error"] =
          scm::EscapeInvalidUtf8(std::string("detection failed: ") + e.what());
      ++errors;
      if (tracker) tracker->Reset();
      if (log_memory) line["rss_mb"] = ResidentMegabytes();
      if (!Emit(out, line, jsonl_path)) return 1;
      continue;
    }
    std::vector<scm::Detection> shown = report.detections;
    if (smoother) {
      std::vector<bool> seen(model_paths.size(), false);
      for (scm::Detection& d : shown) {
        if (seen[d.model_index]) continue;  // First instance only.
        seen[d.model_index] = true;
        d.cam_from_object = smoother->Update(d.model_index, d.cam_from_object);
      }
      for (size_t k = 0; k < seen.size(); ++k)
        if (!seen[k]) smoother->Reset(static_cast<int>(k));
    }
    const double total_ms = std::chrono::duration<double, std::milli>(
                                std::chrono::steady_clock::now() - t0)
                                .count();
    for (const scm::Detection& d : shown) {
      line["detections"].push_back(
          DetectionJson(d, scm::EscapeInvalidUtf8(units[d.model_index]),
                        noise_px[d.model_index]));
      ++found[d.model_index];
    }
    nlohmann::json timing = report.timing_ms;
    timing["total"] = total_ms;
    line["timing_ms"] = timing;
    line["num_features"] = report.num_features;
    if (log_memory) line["rss_mb"] = ResidentMegabytes();
    if (!Emit(out, line, jsonl_path)) return 1;
    if (overlay || bop) {
      try {
        if (bop) {
          const std::optional<int> image_id = scm::BopImageId(frame.name);
          if (!image_id && !warned_image_id) {
            std::cerr << "scm-detect: warning: --bop: "
                      << scm::Printable(frame.name)
                      << " has no number in its name; frames without one "
                         "get their position in the input as im_id\n";
            warned_image_id = true;
          }
          bop->Write(scene_id, image_id.value_or(frame.index), shown,
                     total_ms / 1000.0);
        }
        if (overlay) overlay->Write(frame.name, frame.image, camera, shown);
      } catch (const std::exception& e) {
        std::cerr << "scm-detect: error: " << scm::Printable(e.what()) << "\n";
        return 1;
      }
    }
  }
  if (!source->EndNote().empty()) {
    std::cerr << "scm-detect: warning: " << source->EndNote() << "\n";
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  std::cerr << "scm-detect: " << processed << " frames (" << errors
            << " unreadable or failed) in " << seconds << " s, "
            << (seconds > 0 ? processed / seconds : 0) << " fps;";
  for (size_t k = 0; k < model_paths.size(); ++k) {
    std::cerr << " " << scm::Printable(detector->models()[k].name) << ": "
              << found[k] << " detections;";
  }
  if (tracker) {
    std::cerr << " tracking: " << tracker->flow_frames()
              << " frames by optical flow, " << tracker->detector_frames()
              << " by SIFT;";
  }
  std::cerr << "\n";
  return 0;
}

int main(int argc, char** argv) {
  return scm::RunTool("scm-detect", RunDetect, argc, argv);
}
