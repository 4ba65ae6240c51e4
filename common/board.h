#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "common/camera.h"
#include "common/rigid3.h"

namespace scm {

// A ChArUco calibration board (a chessboard with ArUco markers in its white
// squares), the one adapter around OpenCV's aruco module. The board frame is
// OpenCV's: corner coordinates in the board plane (z = 0), millimetres.
struct BoardSpec {
  int squares_x = 8;      // Chessboard squares along x.
  int squares_y = 6;      // Chessboard squares along y.
  double square_mm = 30;  // Side of a chessboard square, mm.
  double marker_mm = 22;  // Side of a marker, mm (< square_mm).
  std::string dictionary = "DICT_5X5_100";  // OpenCV's predefined names.
  double margin_mm = 10;                    // White paper around the board, mm.
  int dpi = 300;  // Resolution of the printable image.

  // Throws std::invalid_argument naming the bad field.
  void Check() const;
  int NumCorners() const { return (squares_x - 1) * (squares_y - 1); }
  // Board size without and with the margin, mm.
  double WidthMm() const { return squares_x * square_mm; }
  double HeightMm() const { return squares_y * square_mm; }
  // Position of inner corner `id` in the board frame, mm (z = 0).
  Eigen::Vector3d Corner(int id) const;
  // The board's centre in the board frame, mm.
  Eigen::Vector3d Centre() const;
};

// The dictionary names ReadBoard accepts.
std::vector<std::string> BoardDictionaryNames();

// Reads and writes the board's YAML description. ReadBoard throws
// std::runtime_error naming the file and the problem; WriteBoard writes
// atomically.
BoardSpec ReadBoard(const std::string& path);
BoardSpec ParseBoard(const std::string& contents, const std::string& path);
void WriteBoard(const std::string& path, const BoardSpec& spec);

// The printable board: a white page of (board + 2 margins) at
// `pixels_per_mm`, 8-bit grey. Pixel column u maps to board x = (u + 0.5) /
// pixels_per_mm - margin_mm, and likewise rows to board y, so a page drawn
// at any resolution shows the same board frame.
cv::Mat DrawBoard(const BoardSpec& spec, double pixels_per_mm);

// The page as a PNG whose pHYs chunk records spec.dpi, so it prints at its
// true size.
std::string EncodeBoardPng(const BoardSpec& spec);

// One detected board point: a chessboard inner corner (id below
// BoardSpec::NumCorners(), row-major) or a marker corner (id = NumCorners()
// + 4 * marker id + corner index), its position in the board frame (mm) and
// its subpixel position in the image (top-left pixel centre at 0, 0).
struct BoardCorner {
  int id = 0;
  Eigen::Vector3d board = Eigen::Vector3d::Zero();
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

struct BoardDetection {
  int num_markers = 0;
  int num_chessboard_corners = 0;  // Of `corners`, the chessboard's.
  std::vector<BoardCorner> corners;
};

// Finds the board's markers in an 8-bit, 16-bit, grey, BGR or BGRA image
// and returns their corners and the chessboard corners between them (a
// chessboard corner needs two of its neighbouring markers; an object
// standing on the board hides many, and marker corners keep a partly
// hidden board usable). Never throws for image content; an image without
// the board gives no corners.
BoardDetection DetectBoard(const cv::Mat& image, const BoardSpec& spec);

// The board's pose in one image from its detected points (RANSAC over
// four-point planar PnP samples with max_error_px, then Levenberg-Marquardt
// on the inliers), or nullopt with fewer than `min_points` inliers or when the
// points lie on one line.
std::optional<Rigid3d> EstimateBoardPose(const BoardDetection& detection,
                                         const CameraIntrinsics& camera,
                                         int min_points = 6,
                                         double max_error_px = 2.0);

}  // namespace scm
