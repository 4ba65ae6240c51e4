#include "detector/sinks.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/box.h"
#include "common/file_util.h"
#include "common/image_io.h"
#include "common/strings.h"

namespace scm {

namespace {

// The value of the last run of decimal digits in text; none without digits
// or when it does not fit an int.
std::optional<int> LastNumber(const std::string& text) {
  size_t end = text.size();
  while (end > 0 && !std::isdigit(static_cast<unsigned char>(text[end - 1])))
    --end;
  size_t begin = end;
  while (begin > 0 && std::isdigit(static_cast<unsigned char>(text[begin - 1])))
    --begin;
  if (begin == end) return std::nullopt;
  long long value = 0;
  for (size_t i = begin; i < end; ++i) {
    value = value * 10 + (text[i] - '0');
    if (value > std::numeric_limits<int>::max()) return std::nullopt;
  }
  return static_cast<int>(value);
}

// The whole text as a number (BOP's folder names: "000048").
std::optional<int> WholeNumber(const std::string& text) {
  if (text.empty() || text.size() > 9) return std::nullopt;
  for (const char c : text)
    if (!std::isdigit(static_cast<unsigned char>(c))) return std::nullopt;
  return std::stoi(text);
}

}  // namespace

std::optional<int> BopImageId(const std::string& frame_name) {
  return LastNumber(std::filesystem::path(frame_name).stem().string());
}

std::optional<int> BopSceneId(const std::string& input) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::path p = fs::weakly_canonical(fs::path(input), ec);
  if (ec) p = fs::path(input);
  if (!fs::is_directory(p, ec)) p = p.parent_path();
  if (p.filename().empty()) p = p.parent_path();  // A trailing slash.
  if (const auto id = WholeNumber(p.filename().string())) return id;
  const std::string leaf = p.filename().string();
  if (leaf == "rgb" || leaf == "gray" || leaf == "depth")
    return WholeNumber(p.parent_path().filename().string());
  return std::nullopt;
}

std::optional<double> MillimetresPerUnit(const std::string& units) {
  if (units == "mm") return 1.0;
  if (units == "cm") return 10.0;
  if (units == "m") return 1000.0;
  return std::nullopt;
}

std::vector<BopObject> ResolveBopObjects(
    const std::vector<ObjectModel>& models,
    const std::vector<std::string>& model_paths,
    const std::vector<std::string>& obj_ids, double mm_per_unit) {
  std::map<std::string, int> given;
  for (const std::string& item : obj_ids) {
    const size_t eq = item.rfind('=');
    const std::optional<int> id = eq == std::string::npos
                                      ? std::nullopt
                                      : WholeNumber(item.substr(eq + 1));
    if (!id || *id < 1 || eq == 0)
      throw std::invalid_argument(
          "--obj-id: expected NAME=ID with ID a "
          "positive whole number, got '" +
          item + "'");
    given[item.substr(0, eq)] = *id;
  }
  // A NAME that is no model's is a typo, not something to ignore.
  for (const auto& [name, id] : given) {
    bool known = false;
    for (size_t k = 0; k < models.size(); ++k) {
      known = known || models[k].name == name ||
              (k < model_paths.size() &&
               std::filesystem::path(model_paths[k]).stem().string() == name);
    }
    if (!known) {
      throw std::invalid_argument("--obj-id " + name + "=" +
                                  std::to_string(id) + ": no model is named '" +
                                  name + "' (by its name or file stem)");
    }
  }
  std::vector<BopObject> out;
  std::map<int, std::string> used;
  for (size_t k = 0; k < models.size(); ++k) {
    const std::string& name = models[k].name;
    const std::string stem =
        k < model_paths.size()
            ? std::filesystem::path(model_paths[k]).stem().string()
            : name;
    BopObject o;
    std::optional<int> id;
    if (given.count(name)) {
      id = given[name];
    } else if (given.count(stem)) {
      id = given[stem];
    } else {
      id = LastNumber(name);
    }
    if (!id || *id < 1) {
      throw std::invalid_argument(
          "--bop: model '" + name +
          "' has no BOP object id (no number in its name): give --obj-id " +
          stem + "=ID");
    }
    if (used.count(*id)) {
      throw std::invalid_argument("--bop: models '" + used[*id] + "' and '" +
                                  name + "' both have object id " +
                                  std::to_string(*id) + ": give --obj-id");
    }
    used[*id] = name;
    o.obj_id = *id;
    const std::optional<double> mm = MillimetresPerUnit(models[k].units);
    if (mm) {
      o.mm_per_unit = *mm;
    } else if (mm_per_unit > 0) {
      o.mm_per_unit = mm_per_unit;
    } else {
      throw std::invalid_argument(
          "--bop: model '" + name + "' has no metric units (units '" +
          models[k].units +
          "'; BOP's t is in millimetres): build it with a scale (--board, "
          "--known-distance, --object-size) or give --bop-mm-per-unit");
    }
    out.push_back(o);
  }
  return out;
}

BopCsvSink::BopCsvSink(const std::string& path, std::vector<BopObject> objects)
    : path_(path), objects_(std::move(objects)), out_(path) {
  if (!out_) throw std::runtime_error(path + ": cannot open for writing");
  out_ << "scene_id,im_id,obj_id,score,R,t,time\n";
}

void BopCsvSink::Write(int scene_id, int image_id,
                       const std::vector<Detection>& detections,
                       double seconds) {
  for (const Detection& d : detections) {
    const BopObject& o = objects_.at(d.model_index);
    const Eigen::Matrix3d r = d.cam_from_object.RotationMatrix();
    const Eigen::Vector3d t = d.cam_from_object.translation * o.mm_per_unit;
    out_ << Format(
        "%d,%d,%d,%.6f,%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f "
        "%.9f,%.6f %.6f %.6f,%.6f\n",
        scene_id, image_id, o.obj_id, d.confidence, r(0, 0), r(0, 1), r(0, 2),
        r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2), t.x(), t.y(),
        t.z(), seconds);
  }
  out_.flush();
  if (!out_) {
    throw std::runtime_error(path_ +
                             ": write failed (disk full or output closed)");
  }
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> RobustExtent(
    const ObjectModel& model, double fraction) {
  if (model.points.size() < 20) {
    return {model.bbox_min.cast<double>(), model.bbox_max.cast<double>()};
  }
  Eigen::Vector3d lo, hi;
  std::vector<float> v(model.points.size());
  for (int a = 0; a < 3; ++a) {
    for (size_t i = 0; i < v.size(); ++i) v[i] = model.points[i][a];
    const size_t k = static_cast<size_t>(fraction * (v.size() - 1));
    std::nth_element(v.begin(), v.begin() + k, v.end());
    lo[a] = v[k];
    std::nth_element(v.begin(), v.end() - 1 - k, v.end());
    hi[a] = v[v.size() - 1 - k];
  }
  return {lo, hi};
}

namespace {

// Text with a dark backing box, kept inside the image: legible on any
// background. `anchor` is the wanted top-left corner.
void DrawLabel(cv::Mat* image, const std::string& text, cv::Point anchor,
               double scale, const cv::Scalar& colour) {
  const int thickness = std::max(1, static_cast<int>(std::lround(scale * 2)));
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale,
                                        thickness, &baseline);
  const int pad = std::max(2, static_cast<int>(std::lround(4 * scale)));
  const int w = size.width + 2 * pad, h = size.height + baseline + 2 * pad;
  const int x = std::clamp(anchor.x, 0, std::max(0, image->cols - w));
  const int y = std::clamp(anchor.y, 0, std::max(0, image->rows - h));
  const cv::Rect box =
      cv::Rect(x, y, w, h) & cv::Rect(0, 0, image->cols, image->rows);
  cv::Mat region = (*image)(box);
  region.convertTo(region, -1, 0.35);  // Darken what is behind the text.
  cv::putText(*image, text, cv::Point(x + pad, y + pad + size.height),
              cv::FONT_HERSHEY_SIMPLEX, scale, colour, thickness, cv::LINE_AA);
}

}  // namespace

cv::Mat DrawDetections(const cv::Mat& image, const CameraIntrinsics& camera,
                       const std::vector<Detection>& detections,
                       const std::vector<ObjectModel>& models) {
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> extents;
  for (const ObjectModel& m : models) extents.push_back(RobustExtent(m));
  return DrawDetections(image, camera, detections, extents);
}

cv::Mat DrawDetections(
    const cv::Mat& image, const CameraIntrinsics& camera,
    const std::vector<Detection>& detections,
    const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& extents) {
  cv::Mat out = ToBgr8(image).clone();
  // Sizes follow the image: legible at 640x480 and at 4K alike.
  const double scale = std::max(0.6, std::min(out.cols, out.rows) / 800.0);
  const int line = std::max(1, static_cast<int>(std::lround(2 * scale)));
  auto project = [&](const Rigid3d& pose, const Eigen::Vector3d& p,
                     cv::Point2f* px) {
    const Eigen::Vector3d c = pose * p;
    if (c.z() <= 1e-6) return false;
    const Eigen::Vector2d q = camera.Project(c);
    *px = cv::Point2f(static_cast<float>(q.x()), static_cast<float>(q.y()));
    return true;
  };
  if (detections.empty()) {
    DrawLabel(&out, "not found", cv::Point(0, 0), scale,
              cv::Scalar(80, 80, 255));
    return out;
  }
  int label_row = 0;
  for (const Detection& d : detections) {
    const auto& [lo, hi] = extents.at(d.model_index);
    // The inliers: the evidence the pose rests on.
    for (const Eigen::Vector2f& p : d.inlier_pixels) {
      cv::circle(out, cv::Point2f(p.x(), p.y()), std::max(2, line + 1),
                 cv::Scalar(0, 200, 0), -1, cv::LINE_AA);
    }
    std::vector<cv::Point2f> corners(8);
    bool ok = true;
    const std::array<Eigen::Vector3d, 8> box = BoxCorners(lo, hi);
    for (int i = 0; i < 8; ++i)
      ok = project(d.cam_from_object, box[i], &corners[i]) && ok;
    if (ok) {
      static const int kEdges[12][2] = {{0, 1}, {1, 3}, {3, 2}, {2, 0},
                                        {4, 5}, {5, 7}, {7, 6}, {6, 4},
                                        {0, 4}, {1, 5}, {2, 6}, {3, 7}};
      for (const auto& e : kEdges) {
        cv::line(out, corners[e[0]], corners[e[1]], cv::Scalar(0, 255, 255),
                 line, cv::LINE_AA);
      }
    }
    const double axis = 0.4 * (hi - lo).maxCoeff();
    cv::Point2f o, x, y, z;
    if (project(d.cam_from_object, {0, 0, 0}, &o) &&
        project(d.cam_from_object, {axis, 0, 0}, &x) &&
        project(d.cam_from_object, {0, axis, 0}, &y) &&
        project(d.cam_from_object, {0, 0, axis}, &z)) {
      cv::arrowedLine(out, o, x, cv::Scalar(0, 0, 255), line, cv::LINE_AA);
      cv::arrowedLine(out, o, y, cv::Scalar(0, 255, 0), line, cv::LINE_AA);
      cv::arrowedLine(out, o, z, cv::Scalar(255, 0, 0), line, cv::LINE_AA);
    }
    const std::string text =
        Format("%s: %d inliers, confidence %.2f%s",
               Printable(d.model_name).c_str(), d.num_inliers, d.confidence,
               d.flow      ? " (flow)"
               : d.tracked ? " (tracked)"
                           : "");
    // Above the box's top when it is in view, else in the corner; either
    // way inside the image.
    cv::Point anchor(0, label_row);
    if (ok) {
      float top = corners[0].y, left = corners[0].x;
      for (const cv::Point2f& c : corners) {
        top = std::min(top, c.y);
        left = std::min(left, c.x);
      }
      // Clamped before the cast: a corner just in front of the camera
      // projects far outside the image.
      const double limit = 4.0 * std::max(out.cols, out.rows);
      anchor =
          cv::Point(static_cast<int>(std::clamp<double>(left, -limit, limit)),
                    static_cast<int>(
                        std::clamp<double>(top - 30 * scale, -limit, limit)));
    }
    DrawLabel(&out, text, anchor, scale, cv::Scalar(0, 255, 255));
    label_row += static_cast<int>(36 * scale);
  }
  return out;
}

OverlaySink::OverlaySink(const std::string& path,
                         const std::vector<ObjectModel>* models)
    : path_(path), models_(models) {
  for (const ObjectModel& m : *models_) extents_.push_back(RobustExtent(m));
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(c));
  std::error_code folder_ec;
  const bool folder = std::filesystem::is_directory(path, folder_ec);
  video_ = !folder && (ext == ".mp4" || ext == ".avi");
  avi_ = ext == ".avi";
  // A name that says image or video, but one this sink cannot write (x.gif,
  // x.png, x.mkv), is refused rather than made a folder; other dotted names
  // (runs/2024.05) and existing folders are folders.
  static const char* kMediaExtensions[] = {
      ".gif",  ".png",  ".jpg", ".jpeg", ".bmp",  ".tif",
      ".tiff", ".webp", ".mkv", ".mov",  ".webm", ".mpg",
      ".mpeg", ".wmv",  ".flv", ".m4v",  ".ogv",  ".3gp"};
  if (!folder && !video_) {
    for (const char* media : kMediaExtensions) {
      if (ext == media) {
        throw std::invalid_argument(
            "--overlay " + path + ": '" + ext +
            "' is not an overlay format: give a folder (PNGs) or a .mp4 or "
            ".avi video");
      }
    }
  }
  if (!video_) {
    std::error_code ec;
    std::filesystem::create_directories(path, ec);
    if (ec)
      throw std::runtime_error(
          path + ": cannot create overlay folder: " + ec.message());
  }
}

void OverlaySink::Write(const std::string& frame_name, const cv::Mat& image,
                        const CameraIntrinsics& camera,
                        const std::vector<Detection>& detections) {
  const cv::Mat drawn = DrawDetections(image, camera, detections, extents_);
  if (video_) {
    if (!writer_.isOpened()) {
      const int fourcc = avi_ ? cv::VideoWriter::fourcc('M', 'J', 'P', 'G')
                              : cv::VideoWriter::fourcc('m', 'p', '4', 'v');
      if (!writer_.open(path_, fourcc, 15, drawn.size())) {
        throw std::runtime_error(path_ +
                                 ": cannot open the overlay video for writing");
      }
    }
    cv::Mat frame = drawn;
    if (frame.size() !=
            cv::Size(
                static_cast<int>(writer_.get(cv::CAP_PROP_FRAME_WIDTH)),
                static_cast<int>(writer_.get(cv::CAP_PROP_FRAME_HEIGHT))) &&
        writer_.get(cv::CAP_PROP_FRAME_WIDTH) > 0) {
      cv::resize(
          drawn, frame,
          cv::Size(static_cast<int>(writer_.get(cv::CAP_PROP_FRAME_WIDTH)),
                   static_cast<int>(writer_.get(cv::CAP_PROP_FRAME_HEIGHT))));
    }
    writer_.write(frame);
    return;
  }
  std::string name = std::filesystem::path(frame_name).stem().string();
  if (name.empty()) name = frame_name;
  std::vector<uchar> png;
  cv::imencode(".png", drawn, png);
  WriteFileAtomic(
      (std::filesystem::path(path_) / (name + ".png")).string(),
      std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

}  // namespace scm
