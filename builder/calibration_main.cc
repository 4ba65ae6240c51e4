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

}  // namespace

int RunCalibration(int argc, char** argv) {
  namespace fs = std::filesystem;
  CLI::App app{
      "scm-calibration: write the calibration file (OpenCV's YAML, XML or "
      "JSON) that scm-build --camera and scm-detect --camera read, from a "
      "COLMAP cameras.txt, a model's cameras or the numbers; or show one"};
  std::string out, colmap_path, model_path, show_path;
  int64_t camera_id = -1;
  std::string camera_name;
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = -1, cy = -1;
  std::vector<double> distortion;
  bool force = false;
  auto* show = app.add_option("--show", show_path,
                              "Print a calibration file's camera and exit")
                   ->check(CLI::ExistingFile);
  app.add_option("--out", out,
                 "Calibration file to write (.yaml, .yml, .xml or .json)")
      ->excludes(show);
  auto* colmap = app.add_option("--from-colmap", colmap_path,
                                "A COLMAP text model's cameras.txt "
                                "(colmap model_converter --output_type TXT)")
                     ->check(CLI::ExistingFile);
  app.add_option("--camera-id", camera_id,
                 "With --from-colmap: the camera to take (default: the only "
                 "one)")
      ->needs(colmap);
  auto* model = app.add_option("--from-model", model_path,
                               "A model (.scm): the camera of its training "
                               "photos as the builder fixed or estimated it")
                    ->check(CLI::ExistingFile)
                    ->excludes(colmap);
  app.add_option("--camera", camera_name,
                 "With --from-model: the training photo whose camera to take "
                 "(default: the first)")
      ->needs(model);
  auto* w = app.add_option("--width", width, "Image width, pixels")
                ->check(CLI::PositiveNumber)
                ->excludes(colmap)
                ->excludes(model);
  auto* h = app.add_option("--height", height, "Image height, pixels")
                ->check(CLI::PositiveNumber)
                ->needs(w);
  auto* f = app.add_option("--fx", fx, "Focal length x, pixels")
                ->check(scm::PositiveFinite())
                ->needs(h);
  w->needs(f);
  app.add_option("--fy", fy, "Focal length y, pixels (default: --fx)")
      ->check(scm::PositiveFinite())
      ->needs(f);
  app.add_option("--cx", cx, "Principal point x (default: the image centre)")
      ->check(scm::NonNegativeFinite())
      ->needs(f);
  app.add_option("--cy", cy, "Principal point y (default: the image centre)")
      ->check(scm::NonNegativeFinite())
      ->needs(f);
  app.add_option("--distortion", distortion,
                 "OpenCV's k1,k2,p1,p2[,k3] (default: none)")
      ->delimiter(',')
      ->expected(4, 5)
      ->check(scm::FiniteNumber())
      ->needs(f);
  app.add_flag("--force", force, "Overwrite an existing file");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (!show_path.empty()) {
    const scm::CameraIntrinsics c = scm::ReadCalibration(show_path);
    std::cout << scm::Printable(show_path) << ": " << scm::DescribeIntrinsics(c)
              << "\n";
    return 0;
  }
  const int sources = (colmap_path.empty() ? 0 : 1) +
                      (model_path.empty() ? 0 : 1) + (fx > 0 ? 1 : 0);
  if (sources != 1 || out.empty()) {
    std::cerr << "scm-calibration: error: give --out FILE and one of "
                 "--from-colmap, --from-model, or --width --height --fx "
                 "(or --show FILE)\n";
    return 2;
  }
  const std::string ext = fs::path(out).extension().string();
  if (ext != ".yaml" && ext != ".yml" && ext != ".xml" && ext != ".json") {
    std::cerr << "scm-calibration: error: --out " << scm::Printable(out)
              << ": the extension must be .yaml, .yml, .xml or .json\n";
    return 2;
  }
  if (fs::exists(out) && !force) {
    std::cerr << "scm-calibration: error: " << scm::Printable(out)
              << ": already exists; pass --force to overwrite\n";
    return 1;
  }
  scm::CameraIntrinsics c;
  std::string from;
  if (!colmap_path.empty()) {
    const std::vector<scm::SfmCamera> cams = scm::ParseColmapCamerasText(
        scm::ReadFileBytes(colmap_path), colmap_path);
    const scm::SfmCamera* chosen = nullptr;
    for (const scm::SfmCamera& cam : cams)
      if (camera_id < 0 ? cams.size() == 1 : cam.camera_id == camera_id)
        chosen = &cam;
    if (!chosen) {
      std::cerr << "scm-calibration: error: " << scm::Printable(colmap_path)
                << ": "
                << (camera_id < 0 ? std::to_string(cams.size()) +
                                        " cameras; choose one with --camera-id"
                                  : "no camera " + std::to_string(camera_id))
                << "\n";
      return camera_id < 0 ? 2 : 1;
    }
    c = scm::ToIntrinsics(*chosen);
    from = colmap_path + " camera " + std::to_string(chosen->camera_id);
  } else if (!model_path.empty()) {
    const scm::ObjectModel m = scm::ReadModel(model_path);
    const scm::ModelCamera* chosen = nullptr;
    for (const scm::ModelCamera& cam : m.cameras)
      if (!chosen && (camera_name.empty() || cam.name == camera_name))
        chosen = &cam;
    if (!chosen) {
      std::cerr << "scm-calibration: error: " << scm::Printable(model_path)
                << ": "
                << (camera_name.empty() ? std::string("no cameras")
                                        : "no training photo named " +
                                              scm::Printable(camera_name))
                << "\n";
      return 1;
    }
    c = chosen->intrinsics;
    from = model_path + " photo " + chosen->name;
  } else {
    c = FromNumbers(width, height, fx, fy, cx, cy, distortion);
    from = "the numbers given";
  }
  scm::WriteCalibration(out, c);
  std::cerr << "scm-calibration: " << scm::Printable(out) << ": "
            << scm::DescribeIntrinsics(c) << " (from " << scm::Printable(from)
            << ")\n";
  return 0;
}

int main(int argc, char** argv) {
  return scm::RunTool("scm-calibration", RunCalibration, argc, argv);
}
