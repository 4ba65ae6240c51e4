// scm-soak-frames: the detector soak's input (scripts/soak_detect.sh).
//
//   scm-soak-frames --from FRAMES_DIR --out DIR --count N [--huge K]
//
// Writes DIR/frames/ with N frame files in name order: mostly hard links to
// the rendered frames in FRAMES_DIR (cycled), and at fixed intervals the
// bad kinds a real folder holds: random bytes, a truncated PNG, an empty
// file, a PNG whose header says 0 pixels wide, a 16-bit PNG, a PNG with
// alpha, a gray JPEG, a text file named .jpg, and K huge (8000x6000) JPEGs.
// Also DIR/cut.avi: an MJPG video of 60 frames cut off at 55% of its bytes.
// DIR/manifest.txt lists every frame with its kind ("good" or the bad kind).
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/file_util.h"
#include "common/image_io.h"

namespace fs = std::filesystem;

namespace {

std::string ArgValue(int argc, char** argv, const std::string& name,
                     const std::string& fallback) {
  for (int i = 1; i + 1 < argc; ++i)
    if (argv[i] == name) return argv[i + 1];
  return fallback;
}

void Write(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

std::string Encode(const cv::Mat& image, const std::string& ext) {
  std::vector<uchar> buf;
  if (!cv::imencode(ext, image, buf))
    throw std::runtime_error("cannot encode " + ext);
  return std::string(buf.begin(), buf.end());
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string from = ArgValue(argc, argv, "--from", "");
    const std::string out = ArgValue(argc, argv, "--out", "");
    const int count = std::stoi(ArgValue(argc, argv, "--count", "2000"));
    const int huge = std::stoi(ArgValue(argc, argv, "--huge", "2"));
    if (from.empty() || out.empty() || count < 20) {
      std::cerr << "usage: scm-soak-frames --from FRAMES_DIR --out DIR "
                   "--count N (>= 20) [--huge K]\n";
      return 2;
    }
    std::vector<std::string> skipped;
    const std::vector<std::string> good = scm::ListImageFiles(from, &skipped);
    if (good.empty()) throw std::runtime_error(from + ": no frames");
    const fs::path dir = fs::path(out) / "frames";
    fs::create_directories(dir);
    std::ofstream manifest(fs::path(out) / "manifest.txt");
    const cv::Mat sample = cv::imread(good[0], cv::IMREAD_COLOR);
    std::mt19937 rng(7);

    // Bad frames every `stride` frames, kinds in turn; the huge ones spread
    // over the run (not before frame 100, where memory growth is measured
    // from).
    const std::vector<std::string> kinds = {
        "random_bytes", "truncated_png", "empty_file", "zero_width_png",
        "png_16bit",    "png_alpha",     "jpeg_gray",  "text_as_jpeg"};
    const int stride = 25;
    std::vector<int> huge_at;
    for (int k = 0; k < huge; ++k)
      huge_at.push_back(100 + (count - 100) * (k + 1) / (huge + 1));
    int next_good = 0, next_kind = 0;
    for (int i = 0; i < count; ++i) {
      char name[32];
      std::string kind = "good";
      if (std::find(huge_at.begin(), huge_at.end(), i) != huge_at.end()) {
        kind = "huge_8000x6000";
      } else if (i % stride == stride - 1) {
        kind = kinds[next_kind++ % kinds.size()];
      }
      const char* ext =
          kind.find("jpeg") != std::string::npos || kind == "huge_8000x6000"
              ? "jpg"
              : "png";
      std::snprintf(name, sizeof(name), "frame_%05d.%s", i, ext);
      const fs::path path = dir / name;
      fs::remove(path);
      if (kind == "good") {
        fs::create_hard_link(good[next_good++ % good.size()], path);
      } else if (kind == "random_bytes") {
        std::string bytes(4096, '\0');
        for (char& c : bytes) c = static_cast<char>(rng());
        Write(path, bytes);
      } else if (kind == "truncated_png") {
        const std::string png = scm::ReadFileBytes(good[i % good.size()]);
        Write(path, png.substr(0, png.size() / 2));
      } else if (kind == "empty_file") {
        Write(path, "");
      } else if (kind == "zero_width_png") {
        std::string png = Encode(cv::Mat(4, 4, CV_8UC1, cv::Scalar(9)), ".png");
        for (int b = 16; b < 20; ++b) png[b] = 0;  // IHDR width
        Write(path, png);
      } else if (kind == "png_16bit") {
        cv::Mat wide;
        sample.convertTo(wide, CV_16UC3, 257);
        Write(path, Encode(wide, ".png"));
      } else if (kind == "png_alpha") {
        cv::Mat rgba;
        cv::cvtColor(sample, rgba, cv::COLOR_BGR2BGRA);
        Write(path, Encode(rgba, ".png"));
      } else if (kind == "jpeg_gray") {
        cv::Mat gray;
        cv::cvtColor(sample, gray, cv::COLOR_BGR2GRAY);
        Write(path, Encode(gray, ".jpg"));
      } else if (kind == "text_as_jpeg") {
        Write(path, "this is not a picture\n");
      } else if (kind == "huge_8000x6000") {
        cv::Mat big;
        cv::resize(sample, big, cv::Size(8000, 6000), 0, 0, cv::INTER_LINEAR);
        Write(path, Encode(big, ".jpg"));
      }
      manifest << name << " " << kind << "\n";
    }

    // A video cut mid-file, as a camera stream that drops or a copy that
    // did not finish.
    const fs::path video = fs::path(out) / "full.avi";
    {
      cv::VideoWriter writer(video.string(),
                             cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10,
                             sample.size());
      if (!writer.isOpened())
        throw std::runtime_error("cannot open a video writer (MJPG)");
      for (int i = 0; i < 60; ++i)
        writer << cv::imread(good[i % good.size()], cv::IMREAD_COLOR);
    }
    const std::string bytes = scm::ReadFileBytes(video.string());
    Write(fs::path(out) / "cut.avi", bytes.substr(0, bytes.size() * 55 / 100));
    fs::remove(video);
    std::cerr << "scm-soak-frames: " << count << " frames in " << dir.string()
              << ", cut video " << (fs::path(out) / "cut.avi").string() << "\n";
  } catch (const std::exception& e) {
    std::cerr << "scm-soak-frames: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
