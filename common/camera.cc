#include "common/camera.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>

#include <opencv2/core.hpp>

#include "common/file_util.h"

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

CameraIntrinsics ReadCalibration(const std::string& path) {
  if (!FileExists(path)) {
    throw std::runtime_error(path + ": calibration file not found");
  }
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) {
      throw std::runtime_error(path +
                               ": not an OpenCV FileStorage file (YAML, XML "
                               "or JSON) that OpenCV can parse");
    }
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path +
                             ": cannot parse calibration file: " + e.msg);
  }
  CameraIntrinsics c;
  cv::Mat k, dist;
  try {
    if (fs["camera_matrix"].empty()) {
      throw std::runtime_error(path + ": missing 'camera_matrix'");
    }
    if (fs["image_width"].empty() || fs["image_height"].empty()) {
      throw std::runtime_error(path +
                               ": missing 'image_width' or 'image_height'");
    }
    fs["camera_matrix"] >> k;
    if (!fs["distortion_coefficients"].empty()) {
      fs["distortion_coefficients"] >> dist;
    }
    fs["image_width"] >> c.width;
    fs["image_height"] >> c.height;
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path + ": malformed calibration entry: " + e.msg);
  }
  if (k.rows != 3 || k.cols != 3) {
    throw std::runtime_error(path + ": 'camera_matrix' must be 3x3");
  }
  k.convertTo(k, CV_64F);
  c.fx = k.at<double>(0, 0);
  c.fy = k.at<double>(1, 1);
  c.cx = k.at<double>(0, 2);
  c.cy = k.at<double>(1, 2);
  if (k.at<double>(0, 1) != 0.0) {
    throw std::runtime_error(path +
                             ": 'camera_matrix' has a non-zero skew, which "
                             "is not supported");
  }
  if (!dist.empty()) {
    const int n = static_cast<int>(dist.total());
    if ((dist.rows != 1 && dist.cols != 1) ||
        (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)) {
      throw std::runtime_error(
          path +
          ": 'distortion_coefficients' must be a vector of 4, 5, 8, "
          "12 or 14 values");
    }
    dist.convertTo(dist, CV_64F);
    const double* d = dist.ptr<double>();
    for (int i = 0; i < n; ++i) {
      if (i < 5) {
        c.distortion[i] = d[i];
      } else if (d[i] != 0.0) {
        throw std::runtime_error(
            path + ": distortion coefficient " + std::to_string(i + 1) +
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
