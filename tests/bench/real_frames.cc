// scm-real-frames: real photos prepared for the detector benchmark
// (scripts/bench_detect.sh).
//
//   scm-real-frames resize --input DIR --out DIR --size WxH
//                          [--cams cams.txt] [--every N --offset K]
//     The photos (every N-th from the K-th, by name) resampled to WxH
//     (copied when already that size), under their own names; with --cams,
//     camera.yaml of the first camera scaled to that size.
//   scm-real-frames opencv-sift --input DIR
//     OpenCV's SIFT (default parameters: upsampled first octave, all
//     keypoints) on every photo: "frames p50_ms p95_ms" of the extraction
//     alone (decoding excluded), the floor of a pipeline built on it.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/camera.h"
#include "common/ground_truth.h"
#include "common/image_io.h"

namespace {

namespace fs = std::filesystem;

struct ResizeArgs {
  std::string input, out, size, cams;
  int every = 1, offset = 0;
};

cv::Size ParseSize(const std::string& text) {
  int w = 0, h = 0;
  char x = 0;
  if (std::sscanf(text.c_str(), "%d%c%d", &w, &x, &h) != 3 || x != 'x' ||
      w < 16 || h < 16) {
    throw std::invalid_argument("--size: expected WxH (at least 16x16), got '" +
                                text + "'");
  }
  return {w, h};
}

// Pixel-centre convention: input pixel u maps to (u + 0.5) * s - 0.5.
scm::CameraIntrinsics ScaledCamera(const scm::GroundTruthCamera& c,
                                   const cv::Size& from, const cv::Size& to) {
  const double sx = static_cast<double>(to.width) / from.width;
  const double sy = static_cast<double>(to.height) / from.height;
  scm::CameraIntrinsics k;
  k.width = to.width;
  k.height = to.height;
  k.fx = c.fx * sx;
  k.fy = c.fy * sy;
  k.cx = (c.cx + 0.5) * sx - 0.5;
  k.cy = (c.cy + 0.5) * sy - 0.5;
  return k;
}

int RunResize(const ResizeArgs& a) {
  const cv::Size size = ParseSize(a.size);
  const std::vector<std::string> files = scm::ListImageFiles(a.input, nullptr);
  if (files.empty()) throw std::runtime_error(a.input + ": no photos");
  fs::create_directories(a.out);
  cv::Size native;
  int written = 0;
  for (size_t i = static_cast<size_t>(a.offset); i < files.size();
       i += static_cast<size_t>(a.every)) {
    const fs::path target = fs::path(a.out) / fs::path(files[i]).filename();
    if (fs::exists(target) && fs::equivalent(target, files[i])) {
      throw std::invalid_argument(target.string() + ": is the input itself");
    }
    const cv::Mat image = scm::ReadImageColor(files[i]);
    native = image.size();
    ++written;
    if (image.size() == size) {  // The photo itself, not re-encoded.
      fs::copy_file(files[i], target, fs::copy_options::overwrite_existing);
      continue;
    }
    cv::Mat resized;
    cv::resize(
        image, resized, size, 0, 0,
        size.area() < image.size().area() ? cv::INTER_AREA : cv::INTER_LINEAR);
    if (!cv::imwrite(target.string(), resized,
                     {cv::IMWRITE_JPEG_QUALITY, 95})) {
      throw std::runtime_error(target.string() + ": cannot write");
    }
  }
  if (!a.cams.empty()) {
    const scm::GroundTruthCameras cams = scm::ReadCamsTxt(a.cams);
    if (cams.cameras.empty()) throw std::runtime_error(a.cams + ": no camera");
    scm::WriteCalibration((fs::path(a.out) / "camera.yaml").string(),
                          ScaledCamera(cams.cameras[0], native, size));
  }
  std::cerr << "scm-real-frames: " << written << " photos at " << a.size
            << " in " << a.out << "\n";
  return 0;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(p * static_cast<double>(v.size() - 1))];
}

int RunOpenCvSift(const std::string& input) {
  const std::vector<std::string> files = scm::ListImageFiles(input, nullptr);
  if (files.empty()) throw std::runtime_error(input + ": no photos");
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create();
  std::vector<double> ms;
  for (const std::string& file : files) {
    const cv::Mat gray = scm::ReadImageGray(file);
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<cv::KeyPoint> keypoints;
    cv::Mat descriptors;
    sift->detectAndCompute(gray, cv::noArray(), keypoints, descriptors);
    ms.push_back(std::chrono::duration<double, std::milli>(
                     std::chrono::steady_clock::now() - t0)
                     .count());
  }
  std::printf("%zu %.1f %.1f\n", ms.size(), Percentile(ms, 0.5),
              Percentile(ms, 0.95));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"scm-real-frames: real photos prepared for the benchmarks"};
  app.require_subcommand(1);
  ResizeArgs resize;
  CLI::App* r = app.add_subcommand("resize", "Photos resampled to one size");
  r->add_option("--input", resize.input, "Folder of photos")
      ->required()
      ->check(CLI::ExistingDirectory);
  r->add_option("--out", resize.out, "Output folder (created)")->required();
  r->add_option("--size", resize.size, "WxH")->required();
  r->add_option("--cams", resize.cams,
                "The dataset's cams.txt: write camera.yaml for the size")
      ->check(CLI::ExistingFile);
  r->add_option("--every", resize.every, "Every N-th photo by name")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  r->add_option("--offset", resize.offset, "From the K-th photo (0-based)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  std::string sift_input;
  CLI::App* s = app.add_subcommand(
      "opencv-sift", "Time OpenCV's SIFT extraction alone per photo");
  s->add_option("--input", sift_input, "Folder of photos")
      ->required()
      ->check(CLI::ExistingDirectory);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    return r->parsed() ? RunResize(resize) : RunOpenCvSift(sift_input);
  } catch (const std::invalid_argument& e) {
    std::cerr << "scm-real-frames: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "scm-real-frames: error: " << e.what() << "\n";
    return 1;
  }
}
