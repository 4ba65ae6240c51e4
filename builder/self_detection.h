#pragma once

#include <vector>

#include "common/features.h"
#include "common/model.h"

namespace scm {

// Which of a model's points the detector would find again. Each training
// photo's features are matched against the model's descriptors as the
// detector matches a frame (nearest descriptor, Lowe's ratio test, two
// representatives of one point no ambiguity), and a match counts for its
// point when the feature lies within max_pixel_error of the point's
// projection in that photo. A point found in few photos (its descriptor
// too close to another point's, or seen by few of them) is rarely found in
// a new frame, yet costs as many bytes as any other.
struct SelfDetectionOptions {
  // Points found in fewer photos are dropped; 0 keeps every point.
  int min_photos = 3;
  double max_ratio = 0.8;        // The detector's default.
  double max_pixel_error = 4.0;  // Keypoint to projection.

  void Check() const;
};

// For each point of `model`, in how many photos it is found. photos[c] are
// the features of the photo of model.cameras[c] (keypoints in OpenCV's
// pixel convention, descriptors in the model's normalization).
std::vector<int> CountSelfDetections(const ObjectModel& model,
                                     const std::vector<FeatureSet>& photos,
                                     const SelfDetectionOptions& options);

// Keeps the points with keep[i] true, their statistics, views and
// descriptor rows (in order, so views stay grouped by point), and shrinks
// the bounding box to them. A model with quantized descriptors is refused:
// select points before quantizing.
void KeepPoints(ObjectModel* model, const std::vector<bool>& keep);

}  // namespace scm
