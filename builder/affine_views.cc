#include "builder/affine_views.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <unordered_map>
#include <utility>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "common/timing.h"

namespace scm {

void AffineViewOptions::Check() const {
  if (tilts.empty()) throw std::invalid_argument("affine views: no tilt");
  for (double t : tilts) {
    if (!(t > 1) || !(t <= 16))
      throw std::invalid_argument("affine views: a tilt outside (1, 16]");
  }
  if (!(rotation_step_deg > 0) || rotation_step_deg > 180)
    throw std::invalid_argument("affine views: rotation step outside (0, 180]");
  if (!(max_position_error_px > 0) || !(position_scale_fraction >= 0))
    throw std::invalid_argument("affine views: bad position tolerance");
  if (!(max_scale_ratio >= 1))
    throw std::invalid_argument("affine views: scale ratio < 1");
  if (max_per_point < 1 || min_cluster_size < 1)
    throw std::invalid_argument("affine views: max_per_point or cluster < 1");
  if (crop_margin_px < 0)
    throw std::invalid_argument("affine views: crop margin < 0");
}

namespace {

// The affine map `m` applied to a point.
cv::Point2d Apply(const cv::Matx23d& m, double x, double y) {
  return {m(0, 0) * x + m(0, 1) * y + m(0, 2),
          m(1, 0) * x + m(1, 1) * y + m(1, 2)};
}

// The valid pixels of a simulated view, shrunk by a few pixels so that the
// canvas' edge makes no keypoints.
cv::Mat ValidMask(const cv::Size& input, const SimulatedView& view) {
  cv::Mat ones(input, CV_8UC1, cv::Scalar(255)), mask;
  cv::warpAffine(ones, mask, view.warped_from_input, view.image.size(),
                 cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::erode(mask, mask, cv::Mat(), cv::Point(-1, -1), /*iterations=*/4);
  return mask;
}

// Squared distance of two 128-byte descriptors.
int64_t SquaredDistance(const uint8_t* a, const uint8_t* b) {
  int64_t sum = 0;
  for (int i = 0; i < 128; ++i) {
    const int d = static_cast<int>(a[i]) - static_cast<int>(b[i]);
    sum += d * d;
  }
  return sum;
}

// One photo's observations of kept points: where they are and which point.
struct Observation {
  cv::Point2d xy;    // Input pixels.
  double sigma = 0;  // The keypoint's scale, input pixels.
  int point = 0;     // Index into tracks->points.
};

// An oblique descriptor tied to a point.
struct ObliqueDescriptor {
  int point = 0;
  int64_t image_id = 0;
  std::array<uint8_t, 128> descriptor;
};

// The observations projected into a simulated view, bucketed on a grid for
// the nearest-observation search.
class ObservationGrid {
 public:
  ObservationGrid(const std::vector<Observation>& obs, const cv::Matx23d& m)
      : obs_(obs) {
    warped_.reserve(obs.size());
    for (size_t i = 0; i < obs.size(); ++i) {
      warped_.push_back(Apply(m, obs[i].xy.x, obs[i].xy.y));
      cells_[Key(Cell(warped_.back().x), Cell(warped_.back().y))].push_back(
          static_cast<int>(i));
    }
  }

  // The observation nearest to (x, y) within `radius` (pixels of the
  // view) whose scale admits `sigma`, or -1.
  int Nearest(double x, double y, double radius, double sigma, double tilt,
              double ratio) const {
    int best = -1;
    double best_d2 = radius * radius;
    const int r = static_cast<int>(std::ceil(radius / kCell));
    for (int cy = Cell(y) - r; cy <= Cell(y) + r; ++cy) {
      for (int cx = Cell(x) - r; cx <= Cell(x) + r; ++cx) {
        auto it = cells_.find(Key(cx, cy));
        if (it == cells_.end()) continue;
        for (int i : it->second) {
          const double dx = warped_[i].x - x, dy = warped_[i].y - y;
          const double d2 = dx * dx + dy * dy;
          const double s = obs_[i].sigma;
          if (d2 <= best_d2 && sigma >= s / (tilt * ratio) &&
              sigma <= s * ratio) {
            best_d2 = d2;
            best = i;
          }
        }
      }
    }
    return best;
  }

 private:
  static constexpr double kCell = 8;
  static int Cell(double v) { return static_cast<int>(std::floor(v / kCell)); }
  static uint64_t Key(int cx, int cy) {
    // Unsigned: a negative cell (a keypoint left of the crop) must not be
    // shifted as a signed value.
    return (static_cast<uint64_t>(static_cast<uint32_t>(cx)) << 32) |
           static_cast<uint32_t>(cy);
  }
  const std::vector<Observation>& obs_;
  std::vector<cv::Point2d> warped_;
  std::unordered_map<uint64_t, std::vector<int>> cells_;
};

// The photo's observations of kept points and the rectangle around them
// (plus the margin, inside the image).
std::vector<Observation> ObservationsOf(
    const SfmImage& image, const std::vector<Keypoint>& keypoints,
    const std::unordered_map<int64_t, int>& point_index) {
  std::vector<Observation> out;
  for (size_t j = 0; j < image.point3D_ids.size(); ++j) {
    auto it = point_index.find(image.point3D_ids[j]);
    if (it == point_index.end() || j >= keypoints.size()) continue;
    out.push_back({{keypoints[j].x, keypoints[j].y},
                   static_cast<double>(keypoints[j].scale),
                   it->second});
  }
  return out;
}

cv::Rect CropAround(const std::vector<Observation>& obs, const cv::Size& size,
                    int margin) {
  double x0 = size.width, y0 = size.height, x1 = 0, y1 = 0;
  for (const Observation& o : obs) {
    x0 = std::min(x0, o.xy.x);
    y0 = std::min(y0, o.xy.y);
    x1 = std::max(x1, o.xy.x);
    y1 = std::max(y1, o.xy.y);
  }
  const cv::Rect r(cv::Point(static_cast<int>(std::floor(x0)) - margin,
                             static_cast<int>(std::floor(y0)) - margin),
                   cv::Point(static_cast<int>(std::ceil(x1)) + margin + 1,
                             static_cast<int>(std::ceil(y1)) + margin + 1));
  return r & cv::Rect(0, 0, size.width, size.height);
}

// The oblique descriptors of one photo's simulated view.
std::vector<ObliqueDescriptor> DescriptorsOfView(
    const cv::Mat& crop, const cv::Point& offset, double tilt,
    double rotation_deg, const std::vector<Observation>& obs, int64_t image_id,
    const FeatureOptions& features, const AffineViewOptions& options) {
  const SimulatedView view = SimulateTilt(crop, tilt, rotation_deg);
  ExtractionRegion region;
  region.mask = ValidMask(crop.size(), view);
  const FeatureSet f = ExtractFeatures(view.image, features, region);
  // Input pixels -> crop pixels -> view pixels.
  cv::Matx23d m = view.warped_from_input;
  m(0, 2) -= m(0, 0) * offset.x + m(0, 1) * offset.y;
  m(1, 2) -= m(1, 0) * offset.x + m(1, 1) * offset.y;
  const ObservationGrid grid(obs, m);
  std::vector<ObliqueDescriptor> out;
  for (size_t k = 0; k < f.keypoints.size(); ++k) {
    const Keypoint& kp = f.keypoints[k];
    const double radius = options.max_position_error_px +
                          options.position_scale_fraction * kp.scale;
    const int i = grid.Nearest(kp.x, kp.y, radius, kp.scale, tilt,
                               options.max_scale_ratio);
    if (i < 0) continue;
    ObliqueDescriptor d;
    d.point = obs[i].point;
    d.image_id = image_id;
    std::copy(f.descriptors.row(k).data(), f.descriptors.row(k).data() + 128,
              d.descriptor.begin());
    out.push_back(d);
  }
  return out;
}

// A point's new representatives from its oblique descriptors: those not
// already near an existing representative, clustered (k-medoids), each
// cluster of min_cluster_size or more giving its medoid.
std::vector<Representative> ObliqueRepresentatives(
    const CollapsedPoint& point, const std::vector<ObliqueDescriptor>& all,
    const std::vector<int>& mine,
    const std::map<int64_t, Eigen::Vector3d>& centres,
    const AffineViewOptions& options, const TrackCollapseOptions& collapse) {
  const double limit2 =
      collapse.split_rms_distance * collapse.split_rms_distance * 512.0 * 512.0;
  std::vector<const uint8_t*> rows;
  std::vector<int64_t> images;
  for (int k : mine) {
    const uint8_t* row = all[k].descriptor.data();
    bool known = false;
    for (const Representative& r : point.representatives)
      known = known || SquaredDistance(row, r.descriptor.data()) <= limit2;
    if (known) continue;
    rows.push_back(row);
    images.push_back(all[k].image_id);
  }
  std::vector<Representative> out;
  if (static_cast<int>(rows.size()) < options.min_cluster_size) return out;
  TrackCollapseOptions split = collapse;
  split.max_representatives = options.max_per_point;
  std::vector<int> assignment;
  const std::vector<int> medoids = DescriptorKMedoids(rows, split, &assignment);
  for (size_t c = 0; c < medoids.size(); ++c) {
    const int size = static_cast<int>(
        std::count(assignment.begin(), assignment.end(), static_cast<int>(c)));
    if (size < options.min_cluster_size) continue;
    Representative r;
    std::copy(rows[medoids[c]], rows[medoids[c]] + 128, r.descriptor.begin());
    r.image_id = images[medoids[c]];
    r.direction = (centres.at(r.image_id) - point.xyz).normalized();
    r.cluster_size = size;
    out.push_back(r);
  }
  return out;
}

}  // namespace

SimulatedView SimulateTilt(const cv::Mat& gray, double tilt,
                           double rotation_deg) {
  if (!(tilt >= 1)) throw std::invalid_argument("SimulateTilt: tilt < 1");
  if (gray.empty() || gray.type() != CV_8UC1)
    throw std::invalid_argument("SimulateTilt: not an 8-bit gray image");
  SimulatedView view;
  view.tilt = tilt;
  view.rotation_deg = rotation_deg;
  // The rotation about the image centre, moved so that the rotated image
  // starts at (0, 0) of a canvas that holds all of it.
  const double a = rotation_deg * M_PI / 180, c = std::cos(a), s = std::sin(a);
  cv::Matx23d rot(c, -s, 0, s, c, 0);
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const cv::Point2d corner :
       {cv::Point2d(0, 0), cv::Point2d(gray.cols - 1, 0),
        cv::Point2d(0, gray.rows - 1),
        cv::Point2d(gray.cols - 1, gray.rows - 1)}) {
    const cv::Point2d p = Apply(rot, corner.x, corner.y);
    x0 = std::min(x0, p.x);
    y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x);
    y1 = std::max(y1, p.y);
  }
  rot(0, 2) = -x0;
  rot(1, 2) = -y0;
  const cv::Size canvas(static_cast<int>(std::ceil(x1 - x0)) + 1,
                        static_cast<int>(std::ceil(y1 - y0)) + 1);
  cv::Mat rotated;
  if (rotation_deg == 0) {
    rotated = gray;
  } else {
    cv::warpAffine(gray, rotated, rot, canvas, cv::INTER_LINEAR,
                   cv::BORDER_CONSTANT, cv::Scalar(0));
  }
  if (tilt == 1) {
    view.image = rotated.clone();
    view.warped_from_input = rot;
    return view;
  }
  // Anti-aliasing along x before the compression (ASIFT's 0.8 sqrt(t^2-1)).
  const double sigma = 0.8 * std::sqrt(tilt * tilt - 1);
  const int half = static_cast<int>(std::ceil(3 * sigma));
  cv::Mat blurred;
  cv::GaussianBlur(rotated, blurred, cv::Size(2 * half + 1, 1), sigma,
                   /*sigmaY=*/0.01);
  const int width =
      std::max(1, static_cast<int>(std::lround(rotated.cols / tilt)));
  cv::resize(blurred, view.image, cv::Size(width, rotated.rows), 0, 0,
             cv::INTER_LINEAR);
  // OpenCV's resize maps pixel centres: x' = (x + 0.5) * fx - 0.5.
  const double fx = static_cast<double>(width) / rotated.cols;
  view.warped_from_input =
      cv::Matx23d(fx * rot(0, 0), fx * rot(0, 1), fx * (rot(0, 2) + 0.5) - 0.5,
                  rot(1, 0), rot(1, 1), rot(1, 2));
  return view;
}

std::vector<std::pair<double, double>> SimulatedTilts(
    const AffineViewOptions& options) {
  std::vector<std::pair<double, double>> out;
  for (double t : options.tilts) {
    const double step = options.rotation_step_deg / t;
    for (double phi = 0; phi < 180 - 1e-9; phi += step) out.push_back({t, phi});
  }
  return out;
}

AffineViewReport AddAffineViews(
    const SfmModel& sfm, const std::function<cv::Mat(int64_t)>& photo_of,
    const std::function<const std::vector<Keypoint>&(int64_t)>& keypoints_of,
    const FeatureOptions& features, const AffineViewOptions& options,
    const TrackCollapseOptions& collapse, TrackCollapseReport* tracks) {
  options.Check();
  const auto start = timing::Clock::now();
  AffineViewReport report;
  std::unordered_map<int64_t, int> point_index;
  for (size_t i = 0; i < tracks->points.size(); ++i)
    point_index[tracks->points[i].point3D_id] = static_cast<int>(i);
  const std::vector<std::pair<double, double>> tilts = SimulatedTilts(options);

  std::vector<ObliqueDescriptor> all;
  for (const auto& [id, image] : sfm.images) {
    const std::vector<Observation> obs =
        ObservationsOf(image, keypoints_of(id), point_index);
    if (obs.empty()) continue;
    const cv::Mat gray = photo_of(id);
    // (A margin grown with the largest tilt, 2.83 x 24 px, was tried: one
    // wrong pose on dtu_scan37 in scripts/bench_features.sh, none with 24.)
    const cv::Rect crop_rect =
        CropAround(obs, gray.size(), options.crop_margin_px);
    if (crop_rect.width < 8 || crop_rect.height < 8) continue;
    const cv::Mat crop = gray(crop_rect);
    ++report.num_photos;
    // The views are independent: extracted in parallel, merged in order.
    const int64_t image_id = id;  // (A structured binding: not capturable.)
    std::vector<std::vector<ObliqueDescriptor>> per_view(tilts.size());
    cv::parallel_for_(cv::Range(0, static_cast<int>(tilts.size())),
                      [&](const cv::Range& range) {
                        for (int v = range.start; v < range.end; ++v) {
                          per_view[v] = DescriptorsOfView(
                              crop, crop_rect.tl(), tilts[v].first,
                              tilts[v].second, obs, image_id, features,
                              options);
                        }
                      });
    for (const auto& v : per_view) all.insert(all.end(), v.begin(), v.end());
    report.num_simulated_views += static_cast<int>(tilts.size());
  }
  report.num_descriptors = static_cast<int64_t>(all.size());

  std::vector<std::vector<int>> by_point(tracks->points.size());
  for (size_t k = 0; k < all.size(); ++k) by_point[all[k].point].push_back(k);
  std::map<int64_t, Eigen::Vector3d> centres;
  for (const auto& [id, im] : sfm.images)
    centres[id] = im.cam_from_world.SourceCentreOfTarget();
  for (size_t i = 0; i < tracks->points.size(); ++i) {
    CollapsedPoint& p = tracks->points[i];
    const std::vector<Representative> added =
        ObliqueRepresentatives(p, all, by_point[i], centres, options, collapse);
    if (added.empty()) continue;
    ++report.num_points_gained;
    report.num_representatives += static_cast<int>(added.size());
    p.representatives.insert(p.representatives.end(), added.begin(),
                             added.end());
  }
  report.seconds = timing::Ms(start) / 1000;
  return report;
}

}  // namespace scm
