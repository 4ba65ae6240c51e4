#pragma once

#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/features.h"

namespace scm {

// Fixed-camera turntables see the room in every photo at the same pixels.
// Those features match across all images and make structure-from-motion
// reconstruct the room (with every camera at the same place) instead of the
// object. A feature is static when, in many other images of the same size,
// a keypoint sits at the same pixel with the same scale and orientation and
// a matching descriptor. Object features on a turntable move, or at least
// turn (their orientation follows the table), so they are not flagged.
struct StaticSuppressionOptions {
  bool enabled = true;
  double radius_px = 2.0;               // Same position within this radius.
  double max_scale_ratio = 1.3;         // Same scale within this factor.
  double max_orientation_diff_deg = 6;  // Same orientation within this.
  // Unit-norm RootSIFT Euclidean distance for "the same descriptor".
  double max_descriptor_distance = 0.3;
  // Static when found in at least this fraction of the other images (and in
  // at least min_images of them).
  double min_image_fraction = 0.3;
  int min_images = 3;
  // Suppression is applied only when at least this fraction of all features
  // is static (the capture is a fixed-camera one).
  double min_static_fraction = 0.02;

  void Check() const;
  // Every field, in declaration order: the features stage's record of these
  // options (stage_manifest.h), so a change to any of them reruns it.
  nlohmann::json Fingerprint() const;
};

struct StaticSuppressionReport {
  bool applied = false;  // Detected a fixed camera and dropped features.
  int64_t num_static = 0;
  int64_t num_features = 0;
  std::vector<std::vector<bool>> is_static;  // Per image, per keypoint.
};

// Flags static features. `sizes[i]` is image i's size; only images of equal
// size are compared.
StaticSuppressionReport FindStaticFeatures(
    const std::vector<FeatureSet>& features, const std::vector<cv::Size>& sizes,
    const StaticSuppressionOptions& options);

// Removes the flagged keypoints and descriptor rows.
FeatureSet RemoveFlagged(const FeatureSet& features,
                         const std::vector<bool>& flagged);

}  // namespace scm
