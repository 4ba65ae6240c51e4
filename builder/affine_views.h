#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "builder/colmap_model.h"
#include "builder/tracks.h"
#include "common/features.h"

namespace scm {

// Affine view simulation at build time (ASIFT's simulated tilts: Morel &
// Yu, "ASIFT: A new framework for fully affine invariant image
// comparison", SIAM J. Imaging Sciences 2009). Each training photo is
// warped as a camera tilted away from it would see a plane facing it: a
// rotation by phi in the image, then a compression by the tilt t along x
// (latitude arccos(1/t)). SIFT runs on every warped photo, and a warped
// keypoint that lands on the warped position of one of the photo's
// observations of a 3D point (at a consistent scale) gives that point a
// descriptor of an oblique view. Those descriptors become extra
// representatives, so the model holds descriptors of views far from every
// training photo while the detector stays plain SIFT.
struct AffineViewOptions {
  // Tilts simulated (each > 1). ASIFT's first three: sqrt(2), 2, 2 sqrt(2)
  // (45, 60 and 69 degrees away from the photo).
  std::vector<double> tilts = {1.4142135623730951, 2.0, 2.8284271247461903};
  // In-image rotations sampled in [0, 180) every this / tilt degrees
  // (ASIFT's 72).
  double rotation_step_deg = 72;
  // A warped keypoint belongs to an observation when it lies within this
  // many pixels of the observation's warped position, plus
  // position_scale_fraction of its own scale (sigma, pixels).
  double max_position_error_px = 1.0;
  double position_scale_fraction = 0.15;
  // Its scale must lie within [sigma / (t * ratio), sigma * ratio] of the
  // observation's sigma.
  double max_scale_ratio = 1.3;
  // Oblique representatives added per point at most (k-medoids of its
  // oblique descriptors), each standing for at least min_cluster_size of
  // them; descriptors closer than the track collapse's split distance to
  // an existing representative add nothing and are skipped.
  int max_per_point = 4;
  int min_cluster_size = 3;
  // (Looser ties, 1.5 px + 0.3 sigma, a scale ratio of 1.6 and clusters of
  // 2, gave wrong poses plain SIFT does not: the rendered cylinder 4
  // against 2, dtu_scan37 1 against 0; scripts/bench_features.sh.)
  // The warped photo is cropped to the photo's observations plus this
  // margin (pixels) first.
  int crop_margin_px = 24;

  void Check() const;
};

// One simulated view of an image: the warped pixels and the affine map
// from the input image's pixels (OpenCV convention) to the warped image's.
struct SimulatedView {
  double tilt = 1;
  double rotation_deg = 0;
  cv::Mat image;
  cv::Matx23d warped_from_input;
};

// The view of `gray` rotated by rotation_deg (the whole image kept, on a
// larger canvas), low-passed along x (ASIFT's sigma 0.8 sqrt(t^2 - 1)) and
// compressed by `tilt` along x. Throws std::invalid_argument for tilt < 1.
SimulatedView SimulateTilt(const cv::Mat& gray, double tilt,
                           double rotation_deg);

// The (tilt, rotation) pairs options sample, in order.
std::vector<std::pair<double, double>> SimulatedTilts(
    const AffineViewOptions& options);

struct AffineViewReport {
  int num_photos = 0;           // Photos simulated.
  int num_simulated_views = 0;  // Warped images extracted.
  int64_t num_descriptors = 0;  // Oblique descriptors tied to a point.
  int num_representatives = 0;  // Added to the points.
  int num_points_gained = 0;    // Points that got at least one.
  double seconds = 0;
};

// Adds oblique representatives to `tracks` (built from `sfm`).
// `photo_of(image_id)` returns the registered photo's pixels (gray) and
// `keypoints_of(image_id)` its keypoints, indexed like the image's 2D
// points. `features` are the options the photos were extracted with.
AffineViewReport AddAffineViews(
    const SfmModel& sfm, const std::function<cv::Mat(int64_t)>& photo_of,
    const std::function<const std::vector<Keypoint>&(int64_t)>& keypoints_of,
    const FeatureOptions& features, const AffineViewOptions& options,
    const TrackCollapseOptions& collapse, TrackCollapseReport* tracks);

}  // namespace scm
