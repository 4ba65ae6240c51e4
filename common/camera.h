#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

#include "common/rigid3.h"

namespace scm {

// A pinhole camera with OpenCV's five-coefficient distortion model
// (k1 k2 p1 p2 k3), in OpenCV's pixel convention: the centre of the top-left
// pixel is (0, 0). This is also the convention of the datasets' cams.txt.
struct CameraIntrinsics {
  int width = 0;   // Image width in pixels.
  int height = 0;  // Image height in pixels.
  double fx = 0;   // Focal length along x, in pixels.
  double fy = 0;   // Focal length along y, in pixels.
  double cx = 0;   // Principal point x, in pixels.
  double cy = 0;   // Principal point y, in pixels.
  // Distortion coefficients k1 k2 p1 p2 k3 (dimensionless), as OpenCV orders
  // them.
  std::array<double, 5> distortion = {0, 0, 0, 0, 0};

  // Throws std::invalid_argument when a size or focal length is not positive
  // or a value is not finite.
  void Check() const;

  bool HasDistortion() const;

  // The 3x3 calibration matrix K.
  Eigen::Matrix3d K() const;

  // Applies the distortion model to an ideal normalized image point (x/z,
  // y/z) and returns the distorted normalized point.
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalized) const;

  // Inverts Distort() by fixed-point iteration (converges for the distortion
  // of real lenses inside the image); the result is accurate to ~1e-12.
  Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted) const;

  // Projects a point in camera coordinates (z forward, metres or any unit) to
  // pixels, with distortion. The point must have z > 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& point_in_cam) const;

  // Projects without distortion (ideal pinhole).
  Eigen::Vector2d ProjectIdeal(const Eigen::Vector3d& point_in_cam) const;

  // The viewing ray of a pixel, distortion removed, as a point with z = 1.
  Eigen::Vector3d Unproject(const Eigen::Vector2d& pixel) const;

  // The ideal (undistorted) pixel position of a distorted pixel, under the
  // same K.
  Eigen::Vector2d UndistortPixel(const Eigen::Vector2d& pixel) const;

  // The same camera for images resized to new_width x new_height (the lens
  // and distortion are unchanged; focal lengths and principal point scale,
  // respecting the pixel-centre convention).
  CameraIntrinsics Rescaled(int new_width, int new_height) const;

  // A simple camera with square pixels, centred principal point and no
  // distortion.
  static CameraIntrinsics Pinhole(int width, int height, double focal_px);
};

// Reads an OpenCV FileStorage calibration file (YAML, XML or JSON) as
// OpenCV's calibration tools write it: camera_matrix (3x3),
// distortion_coefficients (4, 5, 8, 12 or 14 values; beyond the fifth they
// must be zero), image_width, image_height. Throws std::runtime_error naming
// the file and the problem.
CameraIntrinsics ReadCalibration(const std::string& path);
// The same for a file's contents (for tests and fuzzing); `path` is used in
// error messages. Files over 1 MiB are rejected, and every matrix's size and
// type is checked before OpenCV reads it.
CameraIntrinsics ParseCalibration(const std::string& contents,
                                  const std::string& path);

// A calibrated stereo pair, as OpenCV's stereoCalibrate gives it: both
// cameras' intrinsics and the right camera's pose from the left's,
// x_right = R * x_left + T, with T in the calibration's units (those of the
// board's square size; millimetres for the detector unless told).
struct StereoCalibration {
  CameraIntrinsics left, right;
  Rigid3d right_from_left;
};

// Reads a stereo calibration from an OpenCV FileStorage file (YAML, XML or
// JSON) with the names OpenCV's stereo sample writes (M1, D1, M2, D2, R, T;
// K1/K2 and cameraMatrix1/2, distCoeffs1/2 are accepted too) and
// image_width, image_height (both cameras'). R must be a rotation, T not
// zero. Throws std::runtime_error naming the file and the problem.
StereoCalibration ReadStereoCalibration(const std::string& path);
StereoCalibration ParseStereoCalibration(const std::string& contents,
                                         const std::string& path);
// Writes M1, D1, M2, D2, R, T, image_width, image_height (YAML), atomically.
void WriteStereoCalibration(const std::string& path,
                            const StereoCalibration& stereo);

// A calibration applied to images of width x height. The same size: the
// calibration itself. The same aspect ratio (within 1%) at another size (a
// calibration made at full resolution, frames resized): the calibration
// rescaled, and *note (when given) says so with both sizes and the focal
// lengths, for a warning. Another aspect ratio (a cropped image, a
// calibration of another camera): std::runtime_error naming both sizes, since
// no rescaling gives the right intrinsics. `source` names the calibration in
// the messages.
CameraIntrinsics CalibrationForImage(const CameraIntrinsics& calibration,
                                     int width, int height,
                                     const std::string& source,
                                     std::string* note = nullptr);

// One line describing a camera: size, focal lengths, principal point and
// distortion ("800x600, fx 1441.6 fy 1441.6, cx 399.5 cy 299.5, no
// distortion").
std::string DescribeIntrinsics(const CameraIntrinsics& camera);

// Writes a calibration file in the same format, atomically. The format
// follows the extension (.yaml/.yml, .xml, .json). Throws std::runtime_error.
void WriteCalibration(const std::string& path, const CameraIntrinsics& camera);

}  // namespace scm
