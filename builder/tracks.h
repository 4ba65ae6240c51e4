#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "builder/colmap_model.h"
#include "common/features.h"

namespace scm {

struct TrackCollapseOptions {
  // Points seen in fewer images are dropped.
  int min_track_length = 3;
  // Points with a larger mean reprojection error (pixels) are dropped.
  double max_reproj_error_px = 2.0;
  // A track whose descriptors spread more than this around its medoid (RMS
  // Euclidean distance of unit-norm RootSIFT vectors) is split into several
  // representatives (k-medoids).
  double split_rms_distance = 0.35;
  // At most this many representatives per point.
  int max_representatives = 3;
  // Each representative needs at least this many observations.
  int min_cluster_size = 2;
  // Points farther from the robust centre than this multiple of the median
  // distance are dropped as off-object (0 disables the filter).
  double max_centre_distance_ratio = 3.0;
  // The representative descriptor of each cluster: its medoid (the paper's
  // choice, a real observation) or the mean of its descriptors rescaled to
  // the medoid's norm (for comparison). The view vector and camera are the
  // medoid observation's either way.
  enum class Representation { kMedoid, kMean };
  Representation representation = Representation::kMedoid;

  void Check() const;
};

struct Representative {
  std::array<uint8_t, 128> descriptor;
  int64_t image_id = 0;  // The observation's image (COLMAP id).
  // Unit vector from the point to that image's camera centre (world frame).
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  int cluster_size = 0;  // Observations this representative stands for.
};

struct CollapsedPoint {
  int64_t point3D_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::vector<Representative> representatives;
  uint32_t track_length = 0;
  float reproj_error_px = 0;
  std::array<uint8_t, 3> rgb = {0, 0, 0};
};

struct TrackCollapseReport {
  std::vector<CollapsedPoint> points;
  int dropped_short = 0;
  int dropped_error = 0;
  int dropped_off_object = 0;
  int split = 0;  // Points with more than one representative.
};

// Index of the medoid: the row with the smallest summed squared distance to
// all others (SIFT-Cloud-Model, eq. 1). Rows are 128-byte descriptors.
int DescriptorMedoid(const std::vector<const uint8_t*>& rows);

// k-medoids (k <= max_k) over descriptor rows: the smallest k whose clusters
// all have RMS distance to their medoid <= split threshold (or max_k).
// Returns the medoid index of each cluster and fills *assignment.
std::vector<int> DescriptorKMedoids(const std::vector<const uint8_t*>& rows,
                                    const TrackCollapseOptions& options,
                                    std::vector<int>* assignment);

// Collapses every 3D point's observation track into representative
// descriptors with view vectors. `descriptors_of(image_id)` returns an
// image's descriptor matrix, rows indexed like the image's 2D points.
TrackCollapseReport CollapseTracks(
    const SfmModel& model,
    const std::function<const DescriptorMatrix&(int64_t)>& descriptors_of,
    const TrackCollapseOptions& options);

}  // namespace scm
