#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/camera.h"
#include "common/rigid3.h"

namespace scm {

// A sparse reconstruction as COLMAP's mapper writes it (cameras.bin,
// images.bin, points3D.bin). 2D points are converted to the project's pixel
// convention (top-left pixel centre at 0, 0); camera parameters stay as
// COLMAP stores them (principal point in COLMAP's convention).
struct SfmCamera {
  int64_t camera_id = 0;
  int model = 0;
  int width = 0, height = 0;
  std::vector<double> params;
};

struct SfmImage {
  int64_t image_id = 0;
  std::string name;
  int64_t camera_id = 0;
  Rigid3d cam_from_world;
  std::vector<Eigen::Vector2d> points2D;
  std::vector<int64_t> point3D_ids;  // -1 where the 2D point has no 3D point.
};

struct SfmTrackElement {
  int64_t image_id = 0;
  uint32_t point2D_idx = 0;
};

struct SfmPoint {
  int64_t point3D_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::array<uint8_t, 3> rgb = {0, 0, 0};
  double error = 0;  // Mean reprojection error, pixels.
  std::vector<SfmTrackElement> track;
};

struct SfmModel {
  std::map<int64_t, SfmCamera> cameras;
  std::map<int64_t, SfmImage> images;
  std::map<int64_t, SfmPoint> points;

  double MeanTrackLength() const;
  double MeanReprojectionError() const;
};

// The camera in the project's model (pixel convention converted; COLMAP's
// SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV and FULL_OPENCV
// with k4..k6 = 0). Throws std::runtime_error for other models.
CameraIntrinsics ToIntrinsics(const SfmCamera& camera);

// Parses a COLMAP text model's cameras.txt ("CAMERA_ID MODEL WIDTH HEIGHT
// PARAMS...", '#' comments; MODEL by name: SIMPLE_PINHOLE, PINHOLE,
// SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV). Throws std::runtime_error
// naming `path` and the line for anything else.
std::vector<SfmCamera> ParseColmapCamerasText(const std::string& contents,
                                              const std::string& path);

// Reads a COLMAP binary model folder. Every count and size is checked
// against the bytes left in the file before anything is allocated; a
// truncated or inconsistent file throws std::runtime_error naming the file.
SfmModel ReadColmapBinaryModel(const std::string& folder);

// Parses the three files' contents (for tests and fuzzing); `names` are used
// in error messages.
SfmModel ParseColmapBinaryModel(const std::string& cameras_bin,
                                const std::string& images_bin,
                                const std::string& points_bin,
                                const std::string& folder_name);

}  // namespace scm
