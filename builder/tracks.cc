#include "builder/tracks.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace scm {
namespace {

// Squared distance of unit RootSIFT vectors quantized by x512.
constexpr double kQuantScale2 = 512.0 * 512.0;

int64_t SquaredDistance(const uint8_t* a, const uint8_t* b) {
  int64_t sum = 0;
  for (int i = 0; i < 128; ++i) {
    const int d = static_cast<int>(a[i]) - static_cast<int>(b[i]);
    sum += d * d;
  }
  return sum;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

// Squared distances between every pair of rows, row-major n x n.
std::vector<int64_t> PairwiseSquaredDistances(
    const std::vector<const uint8_t*>& rows) {
  const int n = static_cast<int>(rows.size());
  std::vector<int64_t> dist(static_cast<size_t>(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = i; j < n; ++j)
      dist[i * n + j] = dist[j * n + i] =
          i == j ? 0 : SquaredDistance(rows[i], rows[j]);
  return dist;
}

// Whether every cluster's mean squared distance to its medoid is within
// limit2.
bool WithinSplitLimit(const std::vector<int64_t>& dist, int n,
                      const std::vector<int>& meds,
                      const std::vector<int>& assign, double limit2) {
  for (size_t c = 0; c < meds.size(); ++c) {
    double sum = 0;
    int count = 0;
    for (int i = 0; i < n; ++i) {
      if (assign[i] == static_cast<int>(c)) {
        sum += dist[i * n + meds[c]];
        ++count;
      }
    }
    if (count > 0 && sum / count > limit2) return false;
  }
  return true;
}

// The row farthest from its nearest medoid (the first such), to seed a new
// cluster.
int FarthestFromMedoids(const std::vector<int64_t>& dist, int n,
                        const std::vector<int>& meds) {
  int far = 0;
  int64_t far_d = -1;
  for (int i = 0; i < n; ++i) {
    int64_t d = std::numeric_limits<int64_t>::max();
    for (int m : meds) d = std::min(d, dist[i * n + m]);
    if (d > far_d) {
      far_d = d;
      far = i;
    }
  }
  return far;
}

// Alternates assignment to the nearest medoid and each cluster's medoid
// (at most 20 rounds, until no medoid changes); updates *meds and returns
// the assignment.
std::vector<int> RefineKMedoids(const std::vector<int64_t>& dist, int n,
                                std::vector<int>* meds) {
  const int k = static_cast<int>(meds->size());
  std::vector<int> assign(n, 0);
  for (int iter = 0; iter < 20; ++iter) {
    for (int i = 0; i < n; ++i) {
      int best = 0;
      for (int c = 1; c < k; ++c)
        if (dist[i * n + (*meds)[c]] < dist[i * n + (*meds)[best]]) best = c;
      assign[i] = best;
    }
    bool changed = false;
    for (int c = 0; c < k; ++c) {
      int best = (*meds)[c];
      int64_t best_sum = std::numeric_limits<int64_t>::max();
      for (int i = 0; i < n; ++i) {
        if (assign[i] != c) continue;
        int64_t sum = 0;
        for (int j = 0; j < n; ++j)
          if (assign[j] == c) sum += dist[i * n + j];
        if (sum < best_sum) {
          best_sum = sum;
          best = i;
        }
      }
      changed = changed || best != (*meds)[c];
      (*meds)[c] = best;
    }
    if (!changed) break;
  }
  return assign;
}

}  // namespace

void TrackCollapseOptions::Check() const {
  if (min_track_length < 2)
    throw std::invalid_argument("tracks: min_track_length < 2");
  if (!(max_reproj_error_px > 0))
    throw std::invalid_argument("tracks: max_reproj_error_px <= 0");
  if (!(split_rms_distance > 0))
    throw std::invalid_argument("tracks: split_rms_distance <= 0");
  if (max_representatives < 1)
    throw std::invalid_argument("tracks: max_representatives < 1");
  if (min_cluster_size < 1)
    throw std::invalid_argument("tracks: min_cluster_size < 1");
  if (max_centre_distance_ratio < 0)
    throw std::invalid_argument("tracks: ratio < 0");
}

int DescriptorMedoid(const std::vector<const uint8_t*>& rows) {
  if (rows.empty()) throw std::invalid_argument("DescriptorMedoid: no rows");
  int best = 0;
  int64_t best_sum = std::numeric_limits<int64_t>::max();
  for (size_t i = 0; i < rows.size(); ++i) {
    int64_t sum = 0;
    for (size_t j = 0; j < rows.size(); ++j) {
      if (i != j) sum += SquaredDistance(rows[i], rows[j]);
    }
    if (sum < best_sum) {
      best_sum = sum;
      best = static_cast<int>(i);
    }
  }
  return best;
}

std::vector<int> DescriptorKMedoids(const std::vector<const uint8_t*>& rows,
                                    const TrackCollapseOptions& options,
                                    std::vector<int>* assignment) {
  const int n = static_cast<int>(rows.size());
  const double limit2 =
      options.split_rms_distance * options.split_rms_distance * kQuantScale2;
  const std::vector<int64_t> dist = PairwiseSquaredDistances(rows);

  std::vector<int> medoids = {DescriptorMedoid(rows)};
  assignment->assign(n, 0);
  if (WithinSplitLimit(dist, n, medoids, *assignment, limit2)) return medoids;
  const int max_k = std::min(options.max_representatives,
                             n / std::max(1, options.min_cluster_size));
  for (int k = 2; k <= max_k; ++k) {
    std::vector<int> meds = medoids;
    meds.push_back(FarthestFromMedoids(dist, n, meds));
    const std::vector<int> assign = RefineKMedoids(dist, n, &meds);
    // Clusters too small to trust stop the split.
    std::vector<int> sizes(k, 0);
    for (int a : assign) ++sizes[a];
    if (*std::min_element(sizes.begin(), sizes.end()) <
        options.min_cluster_size)
      break;
    medoids = meds;
    *assignment = assign;
    if (WithinSplitLimit(dist, n, meds, assign, limit2)) break;
  }
  return medoids;
}

namespace {

// The points within max_centre_distance_ratio of the median distance from
// the robust centre (coordinate-wise median); everything when the ratio is
// 0 or there are no points.
struct ObjectRegion {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double max_distance = std::numeric_limits<double>::infinity();
};

ObjectRegion RobustObjectRegion(const SfmModel& model,
                                const TrackCollapseOptions& options) {
  ObjectRegion region;
  if (options.max_centre_distance_ratio > 0 && !model.points.empty()) {
    std::vector<double> coords[3];
    for (const auto& [id, p] : model.points)
      for (int k = 0; k < 3; ++k) coords[k].push_back(p.xyz[k]);
    for (int k = 0; k < 3; ++k) region.centre[k] = Median(coords[k]);
    std::vector<double> d;
    for (const auto& [id, p] : model.points)
      d.push_back((p.xyz - region.centre).norm());
    region.max_distance = options.max_centre_distance_ratio * Median(d);
  }
  return region;
}

// A track's descriptor rows (pointing into descriptors_of's matrices) and
// their images, in track order.
struct TrackRows {
  std::vector<const uint8_t*> rows;
  std::vector<int64_t> images;
};

TrackRows RowsOfTrack(
    int64_t point3D_id, const SfmPoint& p,
    const std::function<const DescriptorMatrix&(int64_t)>& descriptors_of) {
  TrackRows t;
  for (const SfmTrackElement& e : p.track) {
    const DescriptorMatrix& d = descriptors_of(e.image_id);
    if (e.point2D_idx >= static_cast<uint32_t>(d.rows())) {
      throw std::runtime_error(
          "track of point " + std::to_string(point3D_id) +
          " refers to a feature missing from the database");
    }
    t.rows.push_back(d.row(e.point2D_idx).data());
    t.images.push_back(e.image_id);
  }
  return t;
}

// The mean of cluster c's rows, rescaled to the norm of its medoid, rounded
// to bytes.
std::array<uint8_t, 128> RescaledClusterMean(
    const std::vector<const uint8_t*>& rows, const std::vector<int>& assignment,
    int c, int medoid) {
  Eigen::Matrix<double, 128, 1> mean = Eigen::Matrix<double, 128, 1>::Zero();
  Eigen::Matrix<double, 128, 1> m;
  for (int k = 0; k < 128; ++k) m(k) = rows[medoid][k];
  for (size_t i = 0; i < rows.size(); ++i) {
    if (assignment[i] != c) continue;
    for (int k = 0; k < 128; ++k) mean(k) += rows[i][k];
  }
  if (mean.norm() > 0) mean *= m.norm() / mean.norm();
  std::array<uint8_t, 128> out;
  for (int k = 0; k < 128; ++k) {
    out[k] = static_cast<uint8_t>(std::clamp(std::lround(mean(k)), 0L, 255L));
  }
  return out;
}

// A point's representatives: one per k-medoids cluster of its track.
std::vector<Representative> Representatives(
    const Eigen::Vector3d& xyz, const TrackRows& track,
    const std::map<int64_t, Eigen::Vector3d>& camera_centres,
    const TrackCollapseOptions& options) {
  const std::vector<const uint8_t*>& rows = track.rows;
  std::vector<int> assignment;
  const std::vector<int> medoids =
      DescriptorKMedoids(rows, options, &assignment);
  std::vector<Representative> out;
  for (size_t c = 0; c < medoids.size(); ++c) {
    Representative r;
    std::copy(rows[medoids[c]], rows[medoids[c]] + 128, r.descriptor.begin());
    if (options.representation == TrackCollapseOptions::Representation::kMean) {
      r.descriptor = RescaledClusterMean(rows, assignment, static_cast<int>(c),
                                         medoids[c]);
    }
    r.image_id = track.images[medoids[c]];
    r.direction = (camera_centres.at(r.image_id) - xyz).normalized();
    r.cluster_size =
        static_cast<int>(std::count(assignment.begin(), assignment.end(), c));
    out.push_back(r);
  }
  return out;
}

}  // namespace

TrackCollapseReport CollapseTracks(
    const SfmModel& model,
    const std::function<const DescriptorMatrix&(int64_t)>& descriptors_of,
    const TrackCollapseOptions& options) {
  options.Check();
  TrackCollapseReport report;
  const ObjectRegion region = RobustObjectRegion(model, options);
  std::map<int64_t, Eigen::Vector3d> centres;
  for (const auto& [id, im] : model.images)
    centres[id] = im.cam_from_world.SourceCentreOfTarget();

  for (const auto& [id, p] : model.points) {
    if (static_cast<int>(p.track.size()) < options.min_track_length) {
      ++report.dropped_short;
      continue;
    }
    if (p.error > options.max_reproj_error_px) {
      ++report.dropped_error;
      continue;
    }
    if ((p.xyz - region.centre).norm() > region.max_distance) {
      ++report.dropped_off_object;
      continue;
    }
    const TrackRows track = RowsOfTrack(id, p, descriptors_of);
    CollapsedPoint out;
    out.point3D_id = id;
    out.xyz = p.xyz;
    out.track_length = static_cast<uint32_t>(p.track.size());
    out.reproj_error_px = static_cast<float>(p.error);
    out.rgb = p.rgb;
    out.representatives = Representatives(p.xyz, track, centres, options);
    if (out.representatives.size() > 1) ++report.split;
    report.points.push_back(std::move(out));
  }
  return report;
}

}  // namespace scm
