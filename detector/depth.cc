#include "detector/depth.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "common/options_check.h"
#include "detector/guided_matching.h"
#include "detector/pose_refine.h"

namespace scm {

void DepthOptions::Check() const {
  const char* s = "DepthOptions";
  RequireOption(mm_per_unit > 0 && std::isfinite(mm_per_unit), s, "mm_per_unit",
                mm_per_unit, "> 0");
  RequireOption(noise_mm_at_1m >= 0, s, "noise_mm_at_1m", noise_mm_at_1m,
                ">= 0");
  RequireOption(min_sigma_mm > 0, s, "min_sigma_mm", min_sigma_mm, "> 0");
  RequireOption(gate_sigma > 0, s, "gate_sigma", gate_sigma, "> 0");
  RequireOption(min_points >= 3, s, "min_points", min_points, ">= 3");
  RequireOption(free_space_mm >= 0, s, "free_space_mm", free_space_mm, ">= 0");
  RequireOption(min_checked >= 1, s, "min_checked", min_checked, ">= 1");
  RequireOption(max_free_space_fraction >= 0 && max_free_space_fraction <= 1, s,
                "max_free_space_fraction", max_free_space_fraction,
                "in [0, 1]");
  RequireOption(max_iterations >= 1, s, "max_iterations", max_iterations,
                ">= 1");
  RequireOption(max_scale_change > 0, s, "max_scale_change", max_scale_change,
                "> 0");
  RequireOption(icp_iterations >= 1, s, "icp_iterations", icp_iterations,
                ">= 1");
  RequireOption(max_surface_points >= 10, s, "max_surface_points",
                max_surface_points, ">= 10");
}

cv::Mat RegisterDepthToColour(const cv::Mat& depth_mm,
                              const StereoCalibration& rig) {
  if (depth_mm.type() != CV_32FC1)
    throw std::invalid_argument(
        "RegisterDepthToColour: depth must be CV_32FC1 mm");
  const CameraIntrinsics& colour = rig.left;
  const CameraIntrinsics& sensor = rig.right;
  const Rigid3d colour_from_depth = rig.right_from_left.Inverse();
  cv::Mat out(colour.height, colour.width, CV_32F, cv::Scalar(0));
  // Each depth pixel covers the colour pixels within half its footprint
  // there (a little more, so that neighbours overlap).
  const double half = std::max(
      0.75, 0.55 * std::max(colour.fx / sensor.fx, colour.fy / sensor.fy));
  for (int y = 0; y < depth_mm.rows; ++y) {
    const float* row = depth_mm.ptr<float>(y);
    for (int x = 0; x < depth_mm.cols; ++x) {
      const double d = row[x];
      if (!(d > 0) || !std::isfinite(d)) continue;
      const Eigen::Vector3d p =
          colour_from_depth * (sensor.Unproject(Eigen::Vector2d(x, y)) * d);
      if (!(p.z() > 0)) continue;
      const Eigen::Vector2d q = colour.Project(p);
      if (!q.allFinite()) continue;
      const int u0 = static_cast<int>(std::ceil(q.x() - half));
      const int u1 = static_cast<int>(std::floor(q.x() + half));
      const int v0 = static_cast<int>(std::ceil(q.y() - half));
      const int v1 = static_cast<int>(std::floor(q.y() + half));
      const float z = static_cast<float>(p.z());
      for (int v = v0; v <= v1; ++v) {
        if (v < 0 || v >= out.rows) continue;
        float* o = out.ptr<float>(v);
        for (int u = u0; u <= u1; ++u) {
          if (u < 0 || u >= out.cols) continue;
          if (o[u] == 0 || z < o[u]) o[u] = z;
        }
      }
    }
  }
  return out;
}

double DepthSigmaMm(double z_mm, const DepthOptions& options) {
  const double z_m = z_mm / 1000;
  return std::max(options.min_sigma_mm, options.noise_mm_at_1m * z_m * z_m);
}

namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

PinholeK KOf(const CameraIntrinsics& camera) {
  return {camera.fx, camera.fy, camera.cx, camera.cy};
}

// The detection's inliers as model points, ideal (undistorted) pixels for
// the reprojection error and the detected (distorted) ones, where the
// registered depth frame is read.
void InliersOf(const ObjectModel& model, const Detection& detection,
               const CameraIntrinsics& camera,
               std::vector<Eigen::Vector3d>* points,
               std::vector<Eigen::Vector2d>* pixels,
               std::vector<Eigen::Vector2d>* raw_pixels) {
  const size_t n =
      std::min(detection.inlier_pixels.size(), detection.inlier_views.size());
  for (size_t i = 0; i < n; ++i) {
    const int v = detection.inlier_views[i];
    if (v < 0 || v >= static_cast<int>(model.views.size())) continue;
    points->push_back(model.points[model.views[v].point_index].cast<double>());
    const Eigen::Vector2d px = detection.inlier_pixels[i].cast<double>();
    pixels->push_back(camera.HasDistortion() ? camera.UndistortPixel(px) : px);
    raw_pixels->push_back(px);
  }
}

// The depth observations of the inliers whose measured depth agrees with
// the pose once the median offset between the two is removed (in model
// units), and that offset's ratio to the predicted depths (the start of
// the refinement: the monocular pose is weakest along the viewing axis).
struct InlierDepths {
  std::vector<DepthObservation> observations;
  double scale = 1;  // Median measured / predicted depth.
};

InlierDepths MeasureInlierDepths(const std::vector<Eigen::Vector3d>& points,
                                 const std::vector<Eigen::Vector2d>& raw_pixels,
                                 const Rigid3d& pose, const cv::Mat& depth_mm,
                                 const DepthOptions& options) {
  InlierDepths out;
  std::vector<int> index;
  std::vector<double> measured, predicted, ratio;
  for (size_t i = 0; i < points.size(); ++i) {
    const double z = (pose * points[i]).z() * options.mm_per_unit;
    const double d =
        DepthAtPixel(depth_mm, raw_pixels[i].x(), raw_pixels[i].y());
    if (!(z > 0) || !(d > 0)) continue;
    index.push_back(static_cast<int>(i));
    measured.push_back(d);
    predicted.push_back(z);
    ratio.push_back(d / z);
  }
  if (index.empty()) return out;
  out.scale = Median(ratio);
  for (size_t j = 0; j < index.size(); ++j) {
    const double sigma = DepthSigmaMm(measured[j], options);
    if (std::abs(measured[j] - out.scale * predicted[j]) >
        options.gate_sigma * sigma + options.free_space_mm)
      continue;
    out.observations.push_back({index[j], measured[j] / options.mm_per_unit,
                                sigma / options.mm_per_unit});
  }
  return out;
}

// The RMS reprojection error of the points in front of the camera.
double ReprojectionRms(const std::vector<Eigen::Vector3d>& points,
                       const std::vector<Eigen::Vector2d>& pixels,
                       const PinholeK& k, const Rigid3d& pose) {
  double sq = 0;
  int n = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d x = pose * points[i];
    if (!(x.z() > 0)) continue;
    const Eigen::Vector2d r(k.fx * x.x() / x.z() + k.cx - pixels[i].x(),
                            k.fy * x.y() / x.z() + k.cy - pixels[i].y());
    sq += r.squaredNorm();
    ++n;
  }
  return n ? std::sqrt(sq / n) : 0;
}

// Point-to-plane pairs: the model's surface points the pose puts facing
// the camera, inside the frame, with a measured depth there that agrees
// with the pose (after `offset`, the median measured / predicted ratio)
// within the gate (occluders in front, holes and the background behind
// are left out). Model units.
std::vector<PlaneObservation> PairWithSurface(const SurfaceCloud& surface,
                                              const Rigid3d& pose,
                                              const cv::Mat& depth_mm,
                                              const CameraIntrinsics& camera,
                                              const DepthOptions& options,
                                              double slack_mm) {
  std::vector<PlaneObservation> planes;
  const double mm = options.mm_per_unit;
  const size_t step =
      std::max<size_t>(1, surface.points.size() / options.max_surface_points);
  const Eigen::Matrix3d r = pose.RotationMatrix();
  for (size_t i = 0; i < surface.points.size(); i += step) {
    const Eigen::Vector3d p = surface.points[i].cast<double>();
    const Eigen::Vector3d n = surface.normals[i].cast<double>();
    const Eigen::Vector3d x = pose * p;
    if (!(x.z() > 0) || (r * n).dot(x) >= 0) continue;  // Faces away.
    const Eigen::Vector2d px = camera.Project(x);
    if (!(px.x() >= 0 && px.y() >= 0 && px.x() <= camera.width - 1 &&
          px.y() <= camera.height - 1))
      continue;
    const double d = DepthAtPixel(depth_mm, px.x(), px.y());
    if (!(d > 0)) continue;
    const double sigma = DepthSigmaMm(d, options);
    if (std::abs(d - x.z() * mm) > options.gate_sigma * sigma + slack_mm)
      continue;
    const Eigen::Vector3d target = camera.Unproject(px) * (d / mm);
    planes.push_back({p, n, target, sigma / mm});
  }
  return planes;
}

// Free space: the model points the pose predicts facing the camera whose
// measured depth lies beyond the predicted surface.
void CheckFreeSpace(const ObjectModel& model, const Rigid3d& pose,
                    const cv::Mat& depth_mm, const CameraIntrinsics& camera,
                    const GuidedMatchingOptions& predict,
                    const DepthOptions& options, DepthReport* report) {
  std::vector<char> seen(model.points.size(), 0);
  for (const PredictedView& p : PredictViews(model, pose, camera, predict)) {
    const uint32_t point = model.views[p.view].point_index;
    if (seen[point]) continue;
    seen[point] = 1;
    const double z =
        (pose * model.points[point].cast<double>()).z() * options.mm_per_unit;
    // The predicted pixel is where the (distorted) frame shows the point,
    // and so where the registered depth frame measures it.
    const double d = DepthAtPixel(depth_mm, p.pixel.x(), p.pixel.y());
    if (!(d > 0) || !(z > 0)) continue;
    ++report->num_checked;
    if (d > z + options.free_space_mm +
                options.gate_sigma * DepthSigmaMm(z, options))
      ++report->num_free_space;
  }
}

}  // namespace

DepthReport RefineWithDepth(const ObjectModel& model,
                            const Detection& detection, const cv::Mat& depth_mm,
                            const CameraIntrinsics& camera,
                            const GuidedMatchingOptions& predict,
                            const DepthOptions& options) {
  options.Check();
  if (depth_mm.type() != CV_32FC1)
    throw std::invalid_argument("RefineWithDepth: depth must be CV_32FC1 mm");
  DepthReport report;
  report.cam_from_object = detection.cam_from_object;
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels, raw_pixels;
  InliersOf(model, detection, camera, &points, &pixels, &raw_pixels);
  const PinholeK k = KOf(camera);

  InlierDepths depths = MeasureInlierDepths(
      points, raw_pixels, detection.cam_from_object, depth_mm, options);
  report.scale_ratio = depths.scale;
  // Depth that disagrees with the model's scale this much is not the
  // object's (a wrong depth scale, model units or registration): the pose
  // is left as it is, and free space decides.
  const bool consistent =
      std::abs(depths.scale - 1) <= options.max_scale_change;
  if (consistent &&
      static_cast<int>(depths.observations.size()) >= options.min_points) {
    // Start where the measured depths put the object along the viewing
    // ray (the projections hardly change), then refine both errors.
    Rigid3d pose = detection.cam_from_object;
    pose.translation *= depths.scale;
    depths = MeasureInlierDepths(points, raw_pixels, pose, depth_mm, options);
    if (options.use_surface && !model.surface.empty()) {
      RefinementOptions refine;
      refine.max_iterations = options.max_iterations;
      std::vector<PlaneObservation> planes;
      bool usable = false;
      for (int it = 0; it < options.icp_iterations; ++it) {
        // The first pairing allows for the start's error along the ray.
        planes = PairWithSurface(model.surface, pose, depth_mm, camera, options,
                                 it == 0 ? options.free_space_mm : 0);
        if (static_cast<int>(planes.size()) < options.min_points) break;
        Rigid3d next = pose;
        if (!RefinePoseWithPlanesCeres(points, pixels, k, planes, refine, &next)
                 .usable)
          break;
        pose = next;
        usable = true;
      }
      if (usable) {
        report.refined = report.surface = true;
        report.cam_from_object = pose;
        planes =
            PairWithSurface(model.surface, pose, depth_mm, camera, options, 0);
        report.num_points = static_cast<int>(planes.size());
        double sq = 0;
        for (const PlaneObservation& o : planes) {
          const double d =
              (pose.rotation * o.normal).dot(pose * o.point - o.target) *
              options.mm_per_unit;
          sq += d * d;
        }
        report.depth_rms_mm =
            planes.empty() ? 0 : std::sqrt(sq / planes.size());
      }
    } else if (static_cast<int>(depths.observations.size()) >=
               options.min_points) {
      RefinementOptions refine;
      refine.max_iterations = options.max_iterations;
      const RefinementSummary s = RefinePoseWithDepthCeres(
          points, pixels, k, depths.observations, refine, &pose);
      if (s.usable) {
        report.refined = true;
        report.cam_from_object = pose;
        report.num_points = static_cast<int>(depths.observations.size());
        double sq = 0;
        for (const DepthObservation& o : depths.observations) {
          const double r =
              ((pose * points[o.index]).z() - o.z) * options.mm_per_unit;
          sq += r * r;
        }
        report.depth_rms_mm = std::sqrt(sq / depths.observations.size());
      }
    }
  }
  report.reproj_rms_px =
      ReprojectionRms(points, pixels, k, report.cam_from_object);

  CheckFreeSpace(model, report.cam_from_object, depth_mm, camera, predict,
                 options, &report);
  report.rejected =
      report.num_checked >= options.min_checked &&
      report.FreeSpaceFraction() > options.max_free_space_fraction;
  return report;
}

}  // namespace scm
