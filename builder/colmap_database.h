#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "common/features.h"

struct sqlite3;

namespace scm {

// COLMAP's camera model ids (colmap/src/base/camera_models.h, 3.8).
enum class ColmapCameraModel : int {
  kSimplePinhole = 0,  // f, cx, cy
  kPinhole = 1,        // fx, fy, cx, cy
  kSimpleRadial = 2,   // f, cx, cy, k
  kRadial = 3,         // f, cx, cy, k1, k2
  kOpenCV = 4,         // fx, fy, cx, cy, k1, k2, p1, p2
  kFullOpenCV = 6,     // fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
};

// The number of parameters of a COLMAP camera model, or -1 if the project
// does not know the model.
int ColmapCameraModelNumParams(int model_id);

struct ColmapCameraRow {
  int64_t camera_id = 0;
  int model = static_cast<int>(ColmapCameraModel::kPinhole);
  int width = 0;
  int height = 0;
  // In COLMAP's pixel convention: the centre of the top-left pixel is
  // (0.5, 0.5), so cx, cy are 0.5 larger than in OpenCV's convention.
  std::vector<double> params;
  bool prior_focal_length = false;  // True when the focal length is trusted.
};

struct ColmapImageRow {
  int64_t image_id = 0;
  std::string name;
  int64_t camera_id = 0;
};

using FeatureMatches = std::vector<std::pair<uint32_t, uint32_t>>;

// COLMAP's pair id for two image ids (order-independent).
int64_t ColmapPairId(int64_t image_id1, int64_t image_id2);
std::pair<int64_t, int64_t> ColmapPairFromId(int64_t pair_id);

// The project's only access to SQLite and to COLMAP 3.8's database layout
// (cameras, images, keypoints, descriptors, matches, two_view_geometries).
// Keypoint coordinates are converted between the project's pixel convention
// (top-left pixel centre at 0, 0) and COLMAP's (0.5, 0.5) here and nowhere
// else. Errors throw std::runtime_error naming the database file.
class ColmapDatabase {
 public:
  // Opens (creating if needed) a database and its tables.
  explicit ColmapDatabase(const std::string& path);
  ~ColmapDatabase();
  ColmapDatabase(const ColmapDatabase&) = delete;
  ColmapDatabase& operator=(const ColmapDatabase&) = delete;

  const std::string& path() const { return path_; }

  // Groups many writes into one transaction (much faster).
  void BeginTransaction();
  void Commit();

  // Returns the new camera_id / image_id.
  int64_t AddCamera(const ColmapCameraRow& camera);
  int64_t AddImage(const std::string& name, int64_t camera_id);

  // Keypoints are stored as COLMAP's 4-column rows (x, y, scale,
  // orientation), x and y shifted by +0.5 into COLMAP's convention.
  void WriteKeypoints(int64_t image_id, const std::vector<Keypoint>& keypoints);
  void WriteDescriptors(int64_t image_id, const DescriptorMatrix& descriptors);
  // Raw (putative) matches between two images, as keypoint index pairs in
  // the order (image_id1, image_id2) given.
  void WriteMatches(int64_t image_id1, int64_t image_id2,
                    const FeatureMatches& matches);
  // Verified inlier matches of a pair, as COLMAP's geometric verification
  // leaves them (a calibrated two-view geometry; its matrices left empty):
  // databases made without COLMAP, for the builder's tests.
  void WriteTwoViewGeometry(int64_t image_id1, int64_t image_id2,
                            const FeatureMatches& inliers);

  // Empties the matches and two_view_geometries tables (before matching
  // again).
  void ClearMatches();

  std::vector<ColmapCameraRow> ReadCameras() const;
  std::vector<ColmapImageRow> ReadImages() const;
  // Keypoints back in the project's convention. Accepts COLMAP's 2-, 4- and
  // 6-column layouts (6 = affine shape, from COLMAP's own extractor).
  std::vector<Keypoint> ReadKeypoints(int64_t image_id) const;
  DescriptorMatrix ReadDescriptors(int64_t image_id) const;
  FeatureMatches ReadMatches(int64_t image_id1, int64_t image_id2) const;
  // Geometrically verified inlier matches written by COLMAP, keyed by pair
  // id, oriented as (smaller image id, larger image id).
  std::map<int64_t, FeatureMatches> ReadTwoViewGeometries() const;

  int64_t NumRows(const std::string& table) const;

 private:
  void Exec(const std::string& sql) const;
  // One row of matches or two_view_geometries: `sql` binds the pair id,
  // the row count and the blob of (smaller id, larger id) index pairs.
  void WritePairRows(const char* sql, int64_t image_id1, int64_t image_id2,
                     const FeatureMatches& matches);
  [[noreturn]] void Fail(const std::string& what) const;

  std::string path_;
  sqlite3* db_ = nullptr;
};

}  // namespace scm
