#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "common/camera.h"
#include "common/features.h"
#include "common/product_quantizer.h"
#include "common/rigid3.h"
#include "common/surface_cloud.h"

namespace scm {

// The version this code writes, the only one it writes; the reader accepts
// 1..kModelFormatVersion (docs/model_format.md, version history). Version 2
// stored the per-point statistics and the view records in fewer bytes than
// version 1 and could store the descriptors product-quantized. Version 3
// stores a view as its camera alone: views follow their points in order,
// and the view vector is the direction from the point to that camera's
// centre. Version 4 may also store the descriptors with a rotated product
// quantizer ("opq").
constexpr uint32_t kModelFormatVersion = 4;

// The largest model file written or read (docs/RELIABILITY.md): about 8
// million descriptor rows, far beyond any turntable object.
inline constexpr uint64_t kMaxModelBytes = uint64_t{1} << 30;

// How the model's descriptors were produced, so the detector can match them
// in their own normalization.
enum class DescriptorKind {
  kRootSiftU8,    // The project's extractor (common/features.h).
  kColmapSiftU8,  // COLMAP's SIFT (also L1-root, x512, uint8) from a
                  // workspace built elsewhere (--from-colmap).
};
std::string DescriptorKindName(DescriptorKind kind);

// A training camera: which photo, where it was, with which intrinsics.
struct ModelCamera {
  std::string name;
  Rigid3d cam_from_object;
  CameraIntrinsics intrinsics;
};

// One representative of a 3D point: a descriptor row with the direction it
// was seen from. A point has one or more representatives.
struct ModelView {
  uint32_t point_index = 0;
  // Unit vector from the point towards the camera centre of the
  // representative observation, in object coordinates.
  Eigen::Vector3f direction = Eigen::Vector3f::UnitZ();
  uint32_t camera_index = 0;  // Index into ObjectModel::cameras.
};

struct PointStats {
  uint32_t track_length = 0;
  float reproj_error_px = 0;
  std::array<uint8_t, 3> rgb = {0, 0, 0};
};

// A SIFT-Cloud-Model: the object's 3D points with representative
// descriptors and view vectors, in the object frame.
struct ObjectModel {
  std::string name;
  std::string units = "unknown";     // "mm" when metric, else "unknown".
  std::string scale_source = "sfm";  // How the scale was set.
  FeatureOptions feature_options;
  DescriptorKind descriptor_kind = DescriptorKind::kRootSiftU8;
  Eigen::Vector3f bbox_min = Eigen::Vector3f::Zero();
  Eigen::Vector3f bbox_max = Eigen::Vector3f::Zero();
  // Free-form provenance: images, COLMAP version, builder version, date.
  nlohmann::json source = nlohmann::json::object();

  std::vector<Eigen::Vector3f> points;
  std::vector<PointStats> stats;  // One per point.
  DescriptorMatrix descriptors;   // One row per view.
  std::vector<ModelView> views;   // One per descriptor row.
  // Empty: the file stores `descriptors` as they are (128 bytes a row).
  // Otherwise it stores the codebook and `descriptor_codes` (views x
  // subspaces bytes), and `descriptors` are the codes' decoding, which is
  // what the detector matches (QuantizeDescriptors sets all three).
  ProductQuantizer quantizer;
  std::vector<uint8_t> descriptor_codes;
  // The version of the file the model was read from (0: not read).
  uint32_t format_version = 0;
  std::vector<ModelCamera> cameras;
  // Optional: the surface fused from RGB-D training photos (empty: none).
  SurfaceCloud surface;

  // Throws std::invalid_argument when sizes or indices are inconsistent,
  // or (with check_decoding) when `descriptors` are not the decoding of
  // `descriptor_codes`.
  void Check(bool check_decoding = true) const;
};

// Trains a product quantizer on the model's descriptors, stores their codes
// and replaces the descriptors by the codes' decoding.
void QuantizeDescriptors(ObjectModel* model,
                         const ProductQuantizerOptions& options);

// "u8" for 128-byte descriptors, else "pq<subspaces>" (pq32: 32 bytes), or
// "opq<subspaces>" for a rotated quantizer.
std::string DescriptorCodeName(const ObjectModel& model);

// Serializes a model in format kModelFormatVersion (docs/model_format.md):
// reprojection errors are rounded to 0.001 px and track lengths saturate
// at 65535. The format stores a view as its camera index, so the views must
// be grouped by point in point order, at most 255 per point, each direction
// within 0.01 degrees of the direction to its camera (as the builder makes
// them), with at most 65535 cameras; throws std::invalid_argument otherwise
// or when the model is inconsistent (ObjectModel::Check), and
// std::runtime_error when the file would exceed kMaxModelBytes.
std::string SerializeModel(const ObjectModel& model);
// Writes atomically; throws std::runtime_error naming the file.
void WriteModel(const std::string& path, const ObjectModel& model);

// Parses and validates a model of any format version 1..kModelFormatVersion:
// magic, version, section table and its CRC, each section's bounds and CRC,
// every size against the header's counts, every index. Throws
// std::runtime_error starting with `name` for a bad file (truncated, wrong
// magic, newer version, bad checksum, inconsistent; the full list is in
// docs/model_format.md, "What a reader must reject").
ObjectModel ParseModel(const std::string& bytes, const std::string& name);
ObjectModel ReadModel(const std::string& path);

}  // namespace scm
