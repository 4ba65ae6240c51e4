// scm-calibration: writes the OpenCV calibration file that scm-build
// --camera and scm-detect --camera read, from what a user has: a COLMAP
// text model's cameras.txt, a model's own (COLMAP-estimated) cameras, or
// the numbers; and shows one.
//
//   scm-calibration --from-colmap sparse/cameras.txt --out calib.yaml
//   scm-calibration --from-model mug.scm --out calib.yaml
//   scm-calibration --width 800 --height 600 --fx 1441.6 --out calib.yaml
//   scm-calibration --show calib.yaml
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "builder/colmap_model.h"
#include "common/camera.h"
#include "common/cli.h"
#include "common/file_util.h"
#include "common/model.h"

namespace {

// The calibration from the numbers given on the command line.
scm::CameraIntrinsics FromNumbers(int width, int height, double fx, double fy,
                                  double cx, double cy,
                                  const std::vector<double>& distortion) {
  scm::CameraIntrinsics c = scm::CameraIntrinsics::Pinhole(width, height, fx);
  if (fy > 0) c.fy = fy;
  if (cx >= 0) c.cx = cx;
  if (cy >= 0) c.cy = cy;
  for (size_t k = 0; k < distortion.size(); ++k)
    c.distortion[k] = distortion[k];
  return c;
}

struct CalibrationArgs {
  std::string out, colmap_path, model_path, show_path;
  int64_t camera_id = -1;
  std::string camera_name;
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = -1, cy = -1;
  std::vector<double> distortion;
  bool force = false;
};

// --show, and --out (which excludes it).
void AddOutputOptions(CLI::App& app, CalibrationArgs* a) {
  auto* show = app.add_option("--show", a->show_path,
                              "Print a calibration file's camera and exit")
                   ->check(CLI::ExistingFile);
  app.add_option("--out", a->out,
                 "Calibration file to write (.yaml, .yml, .xml or .json)")
      ->excludes(show);
}

// The options of the two file sources, which the numbers exclude.
struct FileSourceOptions {
  CLI::Option* colmap = nullptr;
  CLI::Option* model = nullptr;
};

FileSourceOptions AddFileSourceOptions(CLI::App& app, CalibrationArgs* a) {
  FileSourceOptions o;
  o.colmap = app.add_option("--from-colmap", a->colmap_path,
                            "A COLMAP text model's cameras.txt "
                            "(colmap model_converter --output_type TXT)")
                 ->check(CLI::ExistingFile);
  app.add_option("--camera-id", a->camera_id,
                 "With --from-colmap: the camera to take (default: the only "
                 "one)")
      ->needs(o.colmap);
  o.model = app.add_option("--from-model", a->model_path,
                           "A model (.scm): the camera of its training "
                           "photos as the builder fixed or estimated it")
                ->check(CLI::ExistingFile)
                ->excludes(o.colmap);
  app.add_option("--camera", a->camera_name,
                 "With --from-model: the training photo whose camera to take "
                 "(default: the first)")
      ->needs(o.model);
  return o;
}

// --width, --height and --fx (each needing the others), and the optional
// numbers that need them.
void AddNumberOptions(CLI::App& app, const FileSourceOptions& sources,
                      CalibrationArgs* a) {
  auto* w = app.add_option("--width", a->width, "Image width, pixels")
                ->check(CLI::PositiveNumber)
                ->excludes(sources.colmap)
                ->excludes(sources.model);
  auto* h = app.add_option("--height", a->height, "Image height, pixels")
                ->check(CLI::PositiveNumber)
                ->needs(w);
  auto* f = app.add_option("--fx", a->fx, "Focal length x, pixels")
                ->check(scm::PositiveFinite())
                ->needs(h);
  w->needs(f);
  app.add_option("--fy", a->fy, "Focal length y, pixels (default: --fx)")
      ->check(scm::PositiveFinite())
      ->needs(f);
  app.add_option("--cx", a->cx, "Principal point x (default: the image centre)")
      ->check(scm::NonNegativeFinite())
      ->needs(f);
  app.add_option("--cy", a->cy, "Principal point y (default: the image centre)")
      ->check(scm::NonNegativeFinite())
      ->needs(f);
  app.add_option("--distortion", a->distortion,
                 "OpenCV's k1,k2,p1,p2[,k3] (default: none)")
      ->delimiter(',')
      ->expected(4, 5)
      ->check(scm::FiniteNumber())
      ->needs(f);
}

// The usage errors CLI11 does not see, and an --out that is there already;
// an exit code when there is one.
std::optional<int> CheckWriteUsage(const CalibrationArgs& a) {
  namespace fs = std::filesystem;
  const int sources = (a.colmap_path.empty() ? 0 : 1) +
                      (a.model_path.empty() ? 0 : 1) + (a.fx > 0 ? 1 : 0);
  if (sources != 1 || a.out.empty()) {
    std::cerr << "scm-calibration: error: give --out FILE and one of "
                 "--from-colmap, --from-model, or --width --height --fx "
                 "(or --show FILE)\n";
    return 2;
  }
  const std::string ext = fs::path(a.out).extension().string();
  if (ext != ".yaml" && ext != ".yml" && ext != ".xml" && ext != ".json") {
    std::cerr << "scm-calibration: error: --out " << scm::Printable(a.out)
              << ": the extension must be .yaml, .yml, .xml or .json\n";
    return 2;
  }
  if (fs::exists(a.out) && !a.force) {
    std::cerr << "scm-calibration: error: " << scm::Printable(a.out)
              << ": already exists; pass --force to overwrite\n";
    return 1;
  }
  return std::nullopt;
}

// A camera taken from a source, or the exit code of the error printed.
struct SourceCamera {
  scm::CameraIntrinsics camera;
  std::string from;  // What it came from, for the message.
  int error_exit = 0;
};

SourceCamera CameraFromColmap(const CalibrationArgs& a) {
  const std::vector<scm::SfmCamera> cams = scm::ParseColmapCamerasText(
      scm::ReadFileBytes(a.colmap_path), a.colmap_path);
  const scm::SfmCamera* chosen = nullptr;
  for (const scm::SfmCamera& cam : cams)
    if (a.camera_id < 0 ? cams.size() == 1 : cam.camera_id == a.camera_id)
      chosen = &cam;
  SourceCamera s;
  if (!chosen) {
    std::cerr << "scm-calibration: error: " << scm::Printable(a.colmap_path)
              << ": "
              << (a.camera_id < 0 ? std::to_string(cams.size()) +
                                        " cameras; choose one with --camera-id"
                                  : "no camera " + std::to_string(a.camera_id))
              << "\n";
    s.error_exit = a.camera_id < 0 ? 2 : 1;
    return s;
  }
  s.camera = scm::ToIntrinsics(*chosen);
  s.from = a.colmap_path + " camera " + std::to_string(chosen->camera_id);
  return s;
}

SourceCamera CameraFromModel(const CalibrationArgs& a) {
  const scm::ObjectModel m = scm::ReadModel(a.model_path);
  const scm::ModelCamera* chosen = nullptr;
  for (const scm::ModelCamera& cam : m.cameras)
    if (!chosen && (a.camera_name.empty() || cam.name == a.camera_name))
      chosen = &cam;
  SourceCamera s;
  if (!chosen) {
    std::cerr << "scm-calibration: error: " << scm::Printable(a.model_path)
              << ": "
              << (a.camera_name.empty() ? std::string("no cameras")
                                        : "no training photo named " +
                                              scm::Printable(a.camera_name))
              << "\n";
    s.error_exit = 1;
    return s;
  }
  s.camera = chosen->intrinsics;
  s.from = a.model_path + " photo " + chosen->name;
  return s;
}

SourceCamera ChosenCamera(const CalibrationArgs& a) {
  if (!a.colmap_path.empty()) return CameraFromColmap(a);
  if (!a.model_path.empty()) return CameraFromModel(a);
  SourceCamera s;
  s.camera =
      FromNumbers(a.width, a.height, a.fx, a.fy, a.cx, a.cy, a.distortion);
  s.from = "the numbers given";
  return s;
}

}  // namespace

int RunCalibration(int argc, char** argv) {
  CLI::App app{
      "scm-calibration: write the calibration file (OpenCV's YAML, XML or "
      "JSON) that scm-build --camera and scm-detect --camera read, from a "
      "COLMAP cameras.txt, a model's cameras or the numbers; or show one"};
  CalibrationArgs args;
  AddOutputOptions(app, &args);
  const FileSourceOptions sources = AddFileSourceOptions(app, &args);
  AddNumberOptions(app, sources, &args);
  app.add_flag("--force", args.force, "Overwrite an existing file");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (!args.show_path.empty()) {
    const scm::CameraIntrinsics c = scm::ReadCalibration(args.show_path);
    std::cout << scm::Printable(args.show_path) << ": "
              << scm::DescribeIntrinsics(c) << "\n";
    return 0;
  }
  if (const std::optional<int> rc = CheckWriteUsage(args)) return *rc;
  const SourceCamera source = ChosenCamera(args);
  if (source.error_exit != 0) return source.error_exit;
  scm::WriteCalibration(args.out, source.camera);
  std::cerr << "scm-calibration: " << scm::Printable(args.out) << ": "
            << scm::DescribeIntrinsics(source.camera) << " (from "
            << scm::Printable(source.from) << ")\n";
  return 0;
}

int main(int argc, char** argv) {
  return scm::RunTool("scm-calibration", RunCalibration, argc, argv);
}
