#include "common/camera.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <initializer_list>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>

#include <opencv2/core.hpp>

#include "common/file_util.h"
#include "common/strings.h"
#include "common/text_tree.h"

namespace scm {
namespace {

bool AllFinite(const CameraIntrinsics& c) {
  bool ok = std::isfinite(c.fx) && std::isfinite(c.fy) && std::isfinite(c.cx) &&
            std::isfinite(c.cy);
  for (double d : c.distortion) ok = ok && std::isfinite(d);
  return ok;
}

}  // namespace

void CameraIntrinsics::Check() const {
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("camera: image size must be positive, got " +
                                std::to_string(width) + "x" +
                                std::to_string(height));
  }
  if (!AllFinite(*this)) {
    throw std::invalid_argument("camera: intrinsics must be finite");
  }
  if (fx <= 0 || fy <= 0) {
    throw std::invalid_argument("camera: focal lengths must be positive");
  }
}

bool CameraIntrinsics::HasDistortion() const {
  for (double d : distortion) {
    if (d != 0.0) return true;
  }
  return false;
}

Eigen::Matrix3d CameraIntrinsics::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

Eigen::Vector2d CameraIntrinsics::Distort(
    const Eigen::Vector2d& normalized) const {
  const double k1 = distortion[0], k2 = distortion[1], p1 = distortion[2],
               p2 = distortion[3], k3 = distortion[4];
  const double x = normalized.x(), y = normalized.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
          y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y};
}

Eigen::Vector2d CameraIntrinsics::Undistort(
    const Eigen::Vector2d& distorted) const {
  if (!HasDistortion()) return distorted;
  // Fixed-point iteration u <- u + (d - Distort(u)), the scheme OpenCV uses,
  // run to convergence instead of OpenCV's default five steps.
  Eigen::Vector2d u = distorted;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d step = distorted - Distort(u);
    u += step;
    if (step.squaredNorm() < 1e-26) break;
  }
  return u;
}

Eigen::Vector2d CameraIntrinsics::ProjectIdeal(
    const Eigen::Vector3d& point_in_cam) const {
  const double x = point_in_cam.x() / point_in_cam.z();
  const double y = point_in_cam.y() / point_in_cam.z();
  return {fx * x + cx, fy * y + cy};
}

Eigen::Vector2d CameraIntrinsics::Project(
    const Eigen::Vector3d& point_in_cam) const {
  const Eigen::Vector2d d = Distort(point_in_cam.hnormalized());
  return {fx * d.x() + cx, fy * d.y() + cy};
}

Eigen::Vector3d CameraIntrinsics::Unproject(
    const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d d((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  return Undistort(d).homogeneous();
}

Eigen::Vector2d CameraIntrinsics::UndistortPixel(
    const Eigen::Vector2d& pixel) const {
  return ProjectIdeal(Unproject(pixel));
}

CameraIntrinsics CameraIntrinsics::Rescaled(int new_width,
                                            int new_height) const {
  if (new_width <= 0 || new_height <= 0) {
    throw std::invalid_argument("camera: rescale target must be positive");
  }
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  CameraIntrinsics out = *this;
  out.width = new_width;
  out.height = new_height;
  out.fx = fx * sx;
  out.fy = fy * sy;
  // Pixel centres: continuous coordinate u covers [u - 0.5, u + 0.5].
  out.cx = (cx + 0.5) * sx - 0.5;
  out.cy = (cy + 0.5) * sy - 0.5;
  return out;
}

CameraIntrinsics CalibrationForImage(const CameraIntrinsics& calibration,
                                     int width, int height,
                                     const std::string& source,
                                     std::string* note) {
  if (note) note->clear();
  if (calibration.width == width && calibration.height == height)
    return calibration;
  const auto size = [](int w, int h) {
    return std::to_string(w) + "x" + std::to_string(h);
  };
  const double aspect = static_cast<double>(width) / height;
  const double calibrated =
      static_cast<double>(calibration.width) / calibration.height;
  if (std::abs(aspect / calibrated - 1) > 0.01) {
    const std::string ratios =
        Format(" (aspect %.3f against %.3f)", aspect, calibrated);
    throw std::runtime_error(
        source + ": the calibration is for " +
        size(calibration.width, calibration.height) + " images but these are " +
        size(width, height) + ratios +
        "; an image of another aspect ratio (cropped, or from another "
        "camera) cannot use it: calibrate at this size");
  }
  const CameraIntrinsics out = calibration.Rescaled(width, height);
  if (note) {
    const std::string buf = Format(
        "; intrinsics rescaled by %.4g (fx %.1f -> %.1f, fy %.1f "
        "-> %.1f)",
        static_cast<double>(width) / calibration.width, calibration.fx, out.fx,
        calibration.fy, out.fy);
    *note = "images are " + size(width, height) + " but " + source +
            " is a calibration for " +
            size(calibration.width, calibration.height) + buf;
  }
  return out;
}

std::string DescribeIntrinsics(const CameraIntrinsics& c) {
  std::string out = Format("%dx%d, fx %.1f fy %.1f, cx %.1f cy %.1f", c.width,
                           c.height, c.fx, c.fy, c.cx, c.cy);
  bool distorted = false;
  for (const double k : c.distortion) distorted = distorted || k != 0;
  if (!distorted) return out + ", no distortion";
  out += ", distortion";
  for (const double k : c.distortion) {
    out += Format(" %.4g", k);
  }
  return out;
}

CameraIntrinsics CameraIntrinsics::Pinhole(int width, int height,
                                           double focal_px) {
  CameraIntrinsics c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = focal_px;
  c.cx = (width - 1) / 2.0;
  c.cy = (height - 1) / 2.0;
  return c;
}

namespace {

// Calibration files are a few hundred bytes; anything this large is not one.
constexpr size_t kMaxCalibrationBytes = 1 << 20;

int ParseInt(const TextNode* node, const std::string& key,
             const std::string& name) {
  double v = 0;
  if (!node || node->kind != TextNode::Kind::kScalar ||
      !ParseTextNumber(node->scalar, &v) || v != std::floor(v) ||
      std::abs(v) > 1e9) {
    throw std::runtime_error(name + ": '" + key + "' must be an integer");
  }
  return static_cast<int>(v);
}

// An "opencv-matrix" entry (rows, cols, dt, data; dt optional, as in the
// ROS camera_info files that share the layout), checked against
// `max_elements` before anything is stored. Row-major values.
std::vector<double> ReadMatrix(const TextNode& node, int max_elements,
                               const std::string& key, const std::string& name,
                               int* rows, int* cols) {
  auto fail = [&](const std::string& what) {
    throw std::runtime_error(name + ": '" + key + "' " + what);
  };
  if (node.kind != TextNode::Kind::kMap)
    fail("must be an opencv-matrix (rows, cols, dt, data)");
  *rows = ParseInt(node.Find("rows"), key + "' rows", name);
  *cols = ParseInt(node.Find("cols"), key + "' cols", name);
  if (*rows < 1 || *cols < 1 || *rows > max_elements || *cols > max_elements ||
      *rows * *cols > max_elements) {
    fail("has an implausible size " + std::to_string(*rows) + "x" +
         std::to_string(*cols));
  }
  if (const TextNode* dt = node.Find("dt")) {
    if (dt->kind != TextNode::Kind::kScalar ||
        (dt->scalar != "d" && dt->scalar != "f" && dt->scalar != "i")) {
      fail("has an element type other than d, f or i");
    }
  }
  const TextNode* data = node.Find("data");
  if (!data) fail("has no data");
  std::vector<std::string> items;
  if (data->kind == TextNode::Kind::kSeq) {
    for (const TextNode& v : data->seq) {
      if (v.kind != TextNode::Kind::kScalar) fail("has a non-numeric value");
      items.push_back(v.scalar);
    }
  } else if (data->kind == TextNode::Kind::kScalar) {
    // XML: whitespace-separated values in one text.
    std::istringstream in(data->scalar);
    std::string item;
    while (in >> item && static_cast<int>(items.size()) <= max_elements)
      items.push_back(item);
  } else {
    fail("data must be a list of numbers");
  }
  if (static_cast<int>(items.size()) != *rows * *cols) {
    fail("has " + std::to_string(items.size()) + " data values for " +
         std::to_string(*rows) + "x" + std::to_string(*cols));
  }
  std::vector<double> values(items.size());
  for (size_t i = 0; i < items.size(); ++i) {
    if (!ParseTextNumber(items[i], &values[i])) {
      fail("has a value that is not a number: '" + items[i].substr(0, 40) +
           "'");
    }
  }
  return values;
}

}  // namespace

CameraIntrinsics ReadCalibration(const std::string& path) {
  if (!FileExists(path)) {
    throw std::runtime_error(path + ": calibration file not found");
  }
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(path, ec);
  if (!ec && bytes > kMaxCalibrationBytes) {
    throw std::runtime_error(path + ": " + std::to_string(bytes) +
                             " bytes is too large for a calibration file");
  }
  return ParseCalibration(ReadFileBytes(path), path);
}

namespace {

// The root of a calibration file's contents, checked for size and binary
// data.
TextNode ParseCalibrationTree(const std::string& contents,
                              const std::string& path) {
  if (contents.size() > kMaxCalibrationBytes) {
    throw std::runtime_error(path + ": too large for a calibration file");
  }
  if (contents.find('\0') != std::string::npos) {
    throw std::runtime_error(path + ": binary data in a calibration file");
  }
  try {
    return ParseTextTree(contents);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(path +
                             ": cannot parse calibration file: " + e.what());
  }
}

// The first of `keys` the root holds, with its name; null when none.
const TextNode* FindAny(const TextNode& root,
                        std::initializer_list<const char*> keys,
                        std::string* found) {
  for (const char* key : keys) {
    if (const TextNode* node = root.Find(key)) {
      *found = key;
      return node;
    }
  }
  return nullptr;
}

// One camera's intrinsics: the 3x3 matrix under the first of `k_keys`, the
// distortion under the first of `d_keys` (optional), image_width and
// image_height.
CameraIntrinsics ReadIntrinsics(const TextNode& root,
                                std::initializer_list<const char*> k_keys,
                                std::initializer_list<const char*> d_keys,
                                const std::string& path) {
  CameraIntrinsics c;
  std::string k_key, d_key;
  const TextNode* k_node = FindAny(root, k_keys, &k_key);
  if (!k_node)
    throw std::runtime_error(path + ": missing '" + *k_keys.begin() + "'");
  if (!root.Find("image_width") || !root.Find("image_height")) {
    throw std::runtime_error(path +
                             ": missing 'image_width' or 'image_height'");
  }
  int rows = 0, cols = 0;
  const std::vector<double> k =
      ReadMatrix(*k_node, 9, k_key, path, &rows, &cols);
  if (rows != 3 || cols != 3) {
    throw std::runtime_error(path + ": '" + k_key + "' must be 3x3");
  }
  c.width = ParseInt(root.Find("image_width"), "image_width", path);
  c.height = ParseInt(root.Find("image_height"), "image_height", path);
  c.fx = k[0];
  c.fy = k[4];
  c.cx = k[2];
  c.cy = k[5];
  if (k[1] != 0.0) {
    throw std::runtime_error(path + ": '" + k_key +
                             "' has a non-zero skew, which is not supported");
  }
  if (const TextNode* d_node = FindAny(root, d_keys, &d_key)) {
    const std::vector<double> d =
        ReadMatrix(*d_node, 14, d_key, path, &rows, &cols);
    const int n = static_cast<int>(d.size());
    if ((rows != 1 && cols != 1) ||
        (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)) {
      throw std::runtime_error(path + ": '" + d_key +
                               "' must be a vector of 4, 5, 8, 12 or 14 "
                               "values");
    }
    for (int i = 0; i < n; ++i) {
      if (i < 5) {
        c.distortion[i] = d[i];
      } else if (d[i] != 0.0) {
        throw std::runtime_error(
            path + ": '" + d_key + "' coefficient " + std::to_string(i + 1) +
            " is non-zero; only the five-coefficient model (k1 k2 p1 p2 k3) "
            "is supported");
      }
    }
  }
  try {
    c.Check();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  return c;
}

}  // namespace

CameraIntrinsics ParseCalibration(const std::string& contents,
                                  const std::string& path) {
  const TextNode root = ParseCalibrationTree(contents, path);
  return ReadIntrinsics(root, {"camera_matrix"}, {"distortion_coefficients"},
                        path);
}

StereoCalibration ReadStereoCalibration(const std::string& path) {
  if (!FileExists(path)) {
    throw std::runtime_error(path + ": stereo calibration file not found");
  }
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(path, ec);
  if (!ec && bytes > kMaxCalibrationBytes) {
    throw std::runtime_error(path + ": " + std::to_string(bytes) +
                             " bytes is too large for a calibration file");
  }
  return ParseStereoCalibration(ReadFileBytes(path), path);
}

StereoCalibration ParseStereoCalibration(const std::string& contents,
                                         const std::string& path) {
  const TextNode root = ParseCalibrationTree(contents, path);
  StereoCalibration s;
  s.left = ReadIntrinsics(root, {"M1", "K1", "cameraMatrix1"},
                          {"D1", "distCoeffs1"}, path);
  s.right = ReadIntrinsics(root, {"M2", "K2", "cameraMatrix2"},
                           {"D2", "distCoeffs2"}, path);
  const TextNode* r_node = root.Find("R");
  const TextNode* t_node = root.Find("T");
  if (!r_node || !t_node)
    throw std::runtime_error(path +
                             ": missing 'R' or 'T' (the right camera's "
                             "rotation and translation from the left's, as "
                             "stereoCalibrate returns them)");
  int rows = 0, cols = 0;
  const std::vector<double> r = ReadMatrix(*r_node, 9, "R", path, &rows, &cols);
  if (rows != 3 || cols != 3)
    throw std::runtime_error(path + ": 'R' must be a 3x3 rotation matrix");
  const std::vector<double> t = ReadMatrix(*t_node, 3, "T", path, &rows, &cols);
  if (t.size() != 3 || (rows != 1 && cols != 1))
    throw std::runtime_error(path + ": 'T' must be a vector of 3 values");
  Eigen::Matrix3d rm;
  rm << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
  const Eigen::Vector3d tv(t[0], t[1], t[2]);
  if (!rm.allFinite() || !tv.allFinite() ||
      (rm.transpose() * rm - Eigen::Matrix3d::Identity()).norm() > 1e-3 ||
      rm.determinant() < 0)
    throw std::runtime_error(path + ": 'R' is not a rotation matrix");
  if (!(tv.norm() > 0))
    throw std::runtime_error(path +
                             ": 'T' is zero: the two cameras must be apart");
  s.right_from_left = Rigid3d(rm, tv);
  return s;
}

void WriteStereoCalibration(const std::string& path,
                            const StereoCalibration& stereo) {
  stereo.left.Check();
  stereo.right.Check();
  if (stereo.left.width != stereo.right.width ||
      stereo.left.height != stereo.right.height)
    throw std::runtime_error(path +
                             ": the two cameras' image sizes must be equal");
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                  cv::FileStorage::FORMAT_YAML);
  fs << "image_width" << stereo.left.width;
  fs << "image_height" << stereo.left.height;
  const CameraIntrinsics* cams[2] = {&stereo.left, &stereo.right};
  const char* k_keys[2] = {"M1", "M2"};
  const char* d_keys[2] = {"D1", "D2"};
  for (int i = 0; i < 2; ++i) {
    const CameraIntrinsics& c = *cams[i];
    fs << k_keys[i]
       << (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
    cv::Mat dist(5, 1, CV_64F);
    for (int j = 0; j < 5; ++j) dist.at<double>(j) = c.distortion[j];
    fs << d_keys[i] << dist;
  }
  const Eigen::Matrix3d r = stereo.right_from_left.RotationMatrix();
  cv::Mat rm(3, 3, CV_64F), tm(3, 1, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rm.at<double>(i, j) = r(i, j);
    tm.at<double>(i) = stereo.right_from_left.translation[i];
  }
  fs << "R" << rm << "T" << tm;
  WriteFileAtomic(path, fs.releaseAndGetString());
}

void WriteCalibration(const std::string& path, const CameraIntrinsics& camera) {
  camera.Check();
  std::string ext = path.substr(path.find_last_of('.') + 1);
  int format = cv::FileStorage::FORMAT_YAML;
  if (ext == "xml") {
    format = cv::FileStorage::FORMAT_XML;
  } else if (ext == "json") {
    format = cv::FileStorage::FORMAT_JSON;
  }
  cv::FileStorage fs(".yaml",
                     cv::FileStorage::WRITE | cv::FileStorage::MEMORY | format);
  fs << "image_width" << camera.width;
  fs << "image_height" << camera.height;
  cv::Mat k = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy,
               camera.cy, 0, 0, 1);
  fs << "camera_matrix" << k;
  cv::Mat dist(5, 1, CV_64F);
  for (int i = 0; i < 5; ++i) dist.at<double>(i) = camera.distortion[i];
  fs << "distortion_coefficients" << dist;
  WriteFileAtomic(path, fs.releaseAndGetString());
}

}  // namespace scm
