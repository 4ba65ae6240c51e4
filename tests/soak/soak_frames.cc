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
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <random>
#include <stdexcept>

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

struct SoakArgs {
  std::string from;
  std::string out;
  int count = 2000;
  int huge = 2;
};

// The arguments, or nullopt when they are unusable (a usage error). Throws
// std::invalid_argument for a count that is not a number.
std::optional<SoakArgs> ParseArgs(int argc, char** argv) {
  SoakArgs args;
  args.from = ArgValue(argc, argv, "--from", "");
  args.out = ArgValue(argc, argv, "--out", "");
  args.count = std::stoi(ArgValue(argc, argv, "--count", "2000"));
  args.huge = std::stoi(ArgValue(argc, argv, "--huge", "2"));
  if (args.from.empty() || args.out.empty() || args.count < 20)
    return std::nullopt;
  return args;
}

// Each frame's kind: "good", or a bad kind every `stride` frames, kinds in
// turn; the huge ones spread over the run (not before frame 100, where
// memory growth is measured from).
std::vector<std::string> FrameKinds(int count, int huge) {
  const std::vector<std::string> kinds = {
      "random_bytes", "truncated_png", "empty_file", "zero_width_png",
      "png_16bit",    "png_alpha",     "jpeg_gray",  "text_as_jpeg"};
  const int stride = 25;
  std::vector<int> huge_at;
  for (int k = 0; k < huge; ++k)
    huge_at.push_back(100 + (count - 100) * (k + 1) / (huge + 1));
  std::vector<std::string> out(count, "good");
  int next_kind = 0;
  for (int i = 0; i < count; ++i) {
    if (std::find(huge_at.begin(), huge_at.end(), i) != huge_at.end()) {
      out[i] = "huge_8000x6000";
    } else if (i % stride == stride - 1) {
      out[i] = kinds[next_kind++ % kinds.size()];
    }
  }
  return out;
}

const char* Extension(const std::string& kind) {
  return kind.find("jpeg") != std::string::npos || kind == "huge_8000x6000"
             ? "jpg"
             : "png";
}

// The bytes of a bad frame of `kind`, made from `sample` (a good frame,
// decoded) or the file `good_path`; rng draws the random bytes.
std::string BadFrameBytes(const std::string& kind, const cv::Mat& sample,
                          const std::string& good_path, std::mt19937& rng) {
  if (kind == "random_bytes") {
    std::string bytes(4096, '\0');
    for (char& c : bytes) c = static_cast<char>(rng());
    return bytes;
  }
  if (kind == "truncated_png") {
    const std::string png = scm::ReadFileBytes(good_path);
    return png.substr(0, png.size() / 2);
  }
  if (kind == "empty_file") return "";
  if (kind == "zero_width_png") {
    std::string png = Encode(cv::Mat(4, 4, CV_8UC1, cv::Scalar(9)), ".png");
    for (int b = 16; b < 20; ++b) png[b] = 0;  // IHDR width
    return png;
  }
  if (kind == "png_16bit") {
    cv::Mat wide;
    sample.convertTo(wide, CV_16UC3, 257);
    return Encode(wide, ".png");
  }
  if (kind == "png_alpha") {
    cv::Mat rgba;
    cv::cvtColor(sample, rgba, cv::COLOR_BGR2BGRA);
    return Encode(rgba, ".png");
  }
  if (kind == "jpeg_gray") {
    cv::Mat gray;
    cv::cvtColor(sample, gray, cv::COLOR_BGR2GRAY);
    return Encode(gray, ".jpg");
  }
  if (kind == "text_as_jpeg") return "this is not a picture\n";
  if (kind == "huge_8000x6000") {
    cv::Mat big;
    cv::resize(sample, big, cv::Size(8000, 6000), 0, 0, cv::INTER_LINEAR);
    return Encode(big, ".jpg");
  }
  throw std::logic_error("unknown frame kind " + kind);
}

// Writes `dir`'s frames (hard links to the good frames, cycled, and the bad
// ones) and lists each with its kind in `manifest`.
void WriteFrames(const std::vector<std::string>& kinds,
                 const std::vector<std::string>& good, const cv::Mat& sample,
                 const fs::path& dir, std::ostream& manifest) {
  std::mt19937 rng(7);
  size_t next_good = 0;
  for (size_t i = 0; i < kinds.size(); ++i) {
    const std::string& kind = kinds[i];
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%05zu.%s", i, Extension(kind));
    const fs::path path = dir / name;
    fs::remove(path);
    if (kind == "good") {
      fs::create_hard_link(good[next_good++ % good.size()], path);
    } else {
      Write(path, BadFrameBytes(kind, sample, good[i % good.size()], rng));
    }
    manifest << name << " " << kind << "\n";
  }
}

// A video cut mid-file, as a camera stream that drops or a copy that did
// not finish: 60 MJPG frames cut at 55% of the bytes, written as
// out/cut.avi.
void WriteCutVideo(const std::vector<std::string>& good, const cv::Size& size,
                   const fs::path& out) {
  const fs::path video = out / "full.avi";
  {
    cv::VideoWriter writer(
        video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10, size);
    if (!writer.isOpened())
      throw std::runtime_error("cannot open a video writer (MJPG)");
    for (int i = 0; i < 60; ++i)
      writer << cv::imread(good[i % good.size()], cv::IMREAD_COLOR);
  }
  const std::string bytes = scm::ReadFileBytes(video.string());
  Write(out / "cut.avi", bytes.substr(0, bytes.size() * 55 / 100));
  fs::remove(video);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::optional<SoakArgs> args = ParseArgs(argc, argv);
    if (!args) {
      std::cerr << "usage: scm-soak-frames --from FRAMES_DIR --out DIR "
                   "--count N (>= 20) [--huge K]\n";
      return 2;
    }
    std::vector<std::string> skipped;
    const std::vector<std::string> good =
        scm::ListImageFiles(args->from, &skipped);
    if (good.empty()) throw std::runtime_error(args->from + ": no frames");
    const fs::path dir = fs::path(args->out) / "frames";
    fs::create_directories(dir);
    std::ofstream manifest(fs::path(args->out) / "manifest.txt");
    const cv::Mat sample = cv::imread(good[0], cv::IMREAD_COLOR);
    WriteFrames(FrameKinds(args->count, args->huge), good, sample, dir,
                manifest);
    WriteCutVideo(good, sample.size(), args->out);
    std::cerr << "scm-soak-frames: " << args->count << " frames in "
              << dir.string() << ", cut video "
              << (fs::path(args->out) / "cut.avi").string() << "\n";
  } catch (const std::exception& e) {
    std::cerr << "scm-soak-frames: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
