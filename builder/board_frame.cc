#include "builder/board_frame.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <stdexcept>
#include <utility>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "common/strings.h"

namespace scm {
namespace {

struct Observation {
  int view = 0;
  Eigen::Vector2d normalized;  // Undistorted, z = 1 plane.
};

// Linear triangulation (DLT) of normalized observations.
bool Triangulate(const std::vector<Observation>& obs,
                 const std::vector<BoardView>& views, Eigen::Vector3d* point) {
  Eigen::MatrixXd a(2 * obs.size(), 4);
  for (size_t i = 0; i < obs.size(); ++i) {
    const Eigen::Matrix<double, 3, 4> p =
        views[obs[i].view].cam_from_world.ToMatrix();
    a.row(2 * i) = obs[i].normalized.x() * p.row(2) - p.row(0);
    a.row(2 * i + 1) = obs[i].normalized.y() * p.row(2) - p.row(1);
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::Vector4d x = svd.matrixV().col(3);
  if (std::abs(x(3)) < 1e-12) return false;
  *point = x.head<3>() / x(3);
  return point->allFinite();
}

// Reprojection error of an observation in pixels (normalized error times the
// mean focal length); infinite behind the camera.
double ReprojPx(const Observation& o, const std::vector<BoardView>& views,
                const Eigen::Vector3d& point) {
  const BoardView& v = views[o.view];
  const Eigen::Vector3d c = v.cam_from_world * point;
  if (c.z() <= 0) return std::numeric_limits<double>::infinity();
  const double f = 0.5 * (v.camera.fx + v.camera.fy);
  return f * (c.head<2>() / c.z() - o.normalized).norm();
}

double MaxRayAngleDeg(const std::vector<Observation>& obs,
                      const std::vector<BoardView>& views,
                      const Eigen::Vector3d& point) {
  double best = 0;
  for (size_t i = 0; i < obs.size(); ++i) {
    const Eigen::Vector3d a =
        (views[obs[i].view].cam_from_world.SourceCentreOfTarget() - point)
            .normalized();
    for (size_t j = i + 1; j < obs.size(); ++j) {
      const Eigen::Vector3d b =
          (views[obs[j].view].cam_from_world.SourceCentreOfTarget() - point)
              .normalized();
      best = std::max(best, std::acos(std::clamp(a.dot(b), -1.0, 1.0)));
    }
  }
  return best * 180 / M_PI;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

double Percentile(std::vector<double> v, double q) {
  const size_t k = std::min(
      v.size() - 1, static_cast<size_t>(std::lround(q * (v.size() - 1))));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

std::string BoardName(const BoardSpec& spec) {
  return Format("%dx%d squares of %.2f mm, %s", spec.squares_x, spec.squares_y,
                spec.square_mm, spec.dictionary.c_str());
}

// The board's corners in the registered images with enough of them.
struct BoardObservations {
  std::map<int, std::vector<Observation>> by_point;  // Corner id -> rays.
  std::map<int, Eigen::Vector3d> board_point;        // Corner id -> board mm.
  std::vector<int> board_views;  // Indices of the views that count.
};

BoardObservations GatherBoardObservations(const std::vector<BoardView>& views,
                                          const BoardFrameOptions& options) {
  BoardObservations o;
  for (size_t v = 0; v < views.size(); ++v) {
    const BoardDetection& d = views[v].detection;
    if (static_cast<int>(d.corners.size()) < options.min_points_per_view)
      continue;
    o.board_views.push_back(static_cast<int>(v));
    for (const BoardCorner& c : d.corners) {
      const Eigen::Vector3d ray = views[v].camera.Unproject(c.pixel);
      o.by_point[c.id].push_back({static_cast<int>(v), ray.head<2>()});
      o.board_point[c.id] = c.board;
    }
  }
  return o;
}

// Board points with their triangulation in the reconstruction.
struct BoardCorrespondences {
  std::vector<Eigen::Vector3d> src;  // On the board, mm.
  std::vector<Eigen::Vector3d> dst;  // Triangulated, SfM units.
  std::vector<int> obs_count;        // Observations kept for each.
};

// Triangulates every board point seen in two or more views, dropping the
// worst observation while any is beyond max_reproj_error_px; keeps those whose
// rays are at least min_triangulation_deg apart.
BoardCorrespondences TriangulateBoardPoints(
    std::map<int, std::vector<Observation>> by_point,
    const std::map<int, Eigen::Vector3d>& board_point,
    const std::vector<BoardView>& views, const BoardFrameOptions& options) {
  BoardCorrespondences c;
  for (auto& [id, obs] : by_point) {
    Eigen::Vector3d x;
    bool ok = false;
    while (obs.size() >= 2) {
      if (!Triangulate(obs, views, &x)) break;
      size_t worst = 0;
      double worst_px = -1;
      for (size_t i = 0; i < obs.size(); ++i) {
        const double e = ReprojPx(obs[i], views, x);
        if (e > worst_px) {
          worst_px = e;
          worst = i;
        }
      }
      if (worst_px <= options.max_reproj_error_px) {
        ok = true;
        break;
      }
      obs.erase(obs.begin() + static_cast<std::ptrdiff_t>(worst));
    }
    if (!ok || MaxRayAngleDeg(obs, views, x) < options.min_triangulation_deg)
      continue;
    c.src.push_back(board_point.at(id));
    c.dst.push_back(x);
    c.obs_count.push_back(static_cast<int>(obs.size()));
  }
  return c;
}

struct RobustSimilarity {
  std::optional<Sim3d> dst_from_src;  // nullopt: too few points, or none.
  std::vector<bool> inlier;           // Per correspondence.
};

// The similarity board -> reconstruction, refitted without the points
// beyond 3 robust standard deviations (points next to the object's edge,
// where corners are found on the object's outline, are the usual ones).
RobustSimilarity FitBoardSimilarity(const BoardCorrespondences& c,
                                    const BoardFrameOptions& options) {
  const std::vector<Eigen::Vector3d>& src = c.src;
  const std::vector<Eigen::Vector3d>& dst = c.dst;
  RobustSimilarity fit;
  std::vector<bool>& inlier = fit.inlier;
  std::optional<Sim3d>& sim = fit.dst_from_src;
  inlier.assign(src.size(), true);
  for (int round = 0; round < 4; ++round) {
    std::vector<Eigen::Vector3d> s, d;
    for (size_t i = 0; i < src.size(); ++i) {
      if (!inlier[i]) continue;
      s.push_back(src[i]);
      d.push_back(dst[i]);
    }
    if (static_cast<int>(s.size()) < options.min_board_points) {
      sim.reset();
      break;
    }
    sim = EstimateSim3dUmeyama(s, d, true);
    if (!sim) break;
    std::vector<double> residuals;
    for (size_t i = 0; i < src.size(); ++i)
      residuals.push_back((*sim * src[i] - dst[i]).norm());
    const double sigma = 1.4826 * Median(residuals);
    const double threshold = std::max(3 * sigma, 1e-9 * sim->scale);
    bool changed = false;
    for (size_t i = 0; i < src.size(); ++i) {
      const bool keep = residuals[i] <= threshold;
      changed |= keep != inlier[i];
      inlier[i] = keep;
    }
    if (!changed) break;
  }
  return fit;
}

struct RotationAgreement {
  double median_deg = 0, max_deg = 0;
  std::vector<std::string> disagreeing_views;
};

// Each board view's rotation from the board alone against the
// reconstruction's.
RotationAgreement CompareBoardRotations(const std::vector<BoardView>& views,
                                        const std::vector<int>& board_views,
                                        const Sim3d& world_from_board,
                                        const BoardFrameOptions& options) {
  RotationAgreement r;
  std::vector<double> disagreement;
  for (int v : board_views) {
    const std::optional<Rigid3d> pose = EstimateBoardPose(
        views[v].detection, views[v].camera, options.min_points_per_view);
    if (!pose) continue;
    const Eigen::Quaterniond sfm =
        views[v].cam_from_world.rotation * world_from_board.rotation;
    const double deg = RotationAngleDeg(pose->rotation, sfm);
    disagreement.push_back(deg);
    if (deg > options.max_rotation_disagreement_deg)
      r.disagreeing_views.push_back(views[v].name);
  }
  if (!disagreement.empty()) {
    r.median_deg = Median(disagreement);
    r.max_deg = *std::max_element(disagreement.begin(), disagreement.end());
  }
  return r;
}

}  // namespace

void BoardFrameOptions::Check() const {
  if (min_points_per_view < 4 || min_views < 2 || min_board_points < 4) {
    throw std::invalid_argument(
        "board: needs at least 4 points per view, 2 views and 4 points");
  }
  if (!(max_reproj_error_px > 0) || !(min_triangulation_deg >= 0) ||
      !(clearance_mm >= 0) || !(max_rotation_disagreement_deg > 0) ||
      !(region_margin >= 0) || !(footprint_height_mm >= clearance_mm) ||
      !(footprint_margin >= 0) || !(max_residual_squares > 0) ||
      !(max_median_disagreement_deg > 0)) {
    throw std::invalid_argument("board: thresholds must be positive");
  }
}

BoardFit FitBoard(const std::vector<BoardView>& views, const BoardSpec& spec,
                  const BoardFrameOptions& options) {
  options.Check();
  BoardFit fit;
  const BoardObservations observations =
      GatherBoardObservations(views, options);
  fit.num_views = static_cast<int>(observations.board_views.size());
  if (fit.num_views < options.min_views) {
    throw std::runtime_error(
        "--board: the board (" + BoardName(spec) + ") was found in " +
        std::to_string(fit.num_views) + " of " + std::to_string(views.size()) +
        " registered images, fewer than the " +
        std::to_string(options.min_views) +
        " needed; check that it lies in view under the object, that the "
        "photos show it sharply, and that the board file describes the "
        "printed board (squares, dictionary)");
  }

  const BoardCorrespondences c = TriangulateBoardPoints(
      observations.by_point, observations.board_point, views, options);
  const RobustSimilarity similarity = FitBoardSimilarity(c, options);
  if (!similarity.dst_from_src) {
    throw std::runtime_error(
        "--board: only " + std::to_string(c.src.size()) +
        " of the board's points could be triangulated consistently in " +
        std::to_string(fit.num_views) + " views (" +
        std::to_string(options.min_board_points) +
        " needed, not all on one line); more of the board must be visible "
        "in several photos");
  }
  const Sim3d& sim = *similarity.dst_from_src;
  fit.world_from_board = sim;
  double sum2 = 0;
  for (size_t i = 0; i < c.src.size(); ++i) {
    if (!similarity.inlier[i]) continue;
    ++fit.num_points;
    fit.num_observations += c.obs_count[i];
    sum2 += (sim * c.src[i] - c.dst[i]).squaredNorm();
  }
  fit.rms_residual_mm = std::sqrt(sum2 / fit.num_points) / sim.scale;

  RotationAgreement rotations = CompareBoardRotations(
      views, observations.board_views, fit.world_from_board, options);
  fit.rotation_median_deg = rotations.median_deg;
  fit.rotation_max_deg = rotations.max_deg;
  fit.disagreeing_views = std::move(rotations.disagreeing_views);
  if (fit.rms_residual_mm > options.max_residual_squares * spec.square_mm ||
      fit.rotation_median_deg > options.max_median_disagreement_deg) {
    throw std::runtime_error(Format(
        "--board: the reconstruction disagrees with the board: its points "
        "fit with %.1f mm RMS residual (squares of %.1f mm), and the photos' "
        "rotations from the board alone differ from the reconstruction's by "
        "%.1f degrees (median); the structure from motion went wrong "
        "(repetitive texture, or photos too far apart); check the photos, "
        "or match every pair (--pairs exhaustive)",
        fit.rms_residual_mm, spec.square_mm, fit.rotation_median_deg));
  }
  return fit;
}

ObjectFrame ObjectFrameFromBoard(const BoardFit& fit,
                                 const std::vector<Eigen::Vector3d>& points,
                                 const std::vector<BoardView>& views,
                                 const BoardSpec& spec,
                                 const BoardFrameOptions& options,
                                 std::vector<bool>* keep) {
  options.Check();
  const Sim3d board_from_world = fit.world_from_board.Inverse();
  // The printed side faces the cameras: "up" is the board normal on their
  // side.
  double side = 0;
  for (const BoardView& v : views)
    side += (board_from_world * v.cam_from_world.SourceCentreOfTarget()).z();
  const double s = side >= 0 ? 1.0 : -1.0;
  // The board's region: its page grown by region_margin of its larger side.
  const double page_w = spec.WidthMm() + 2 * spec.margin_mm;
  const double page_h = spec.HeightMm() + 2 * spec.margin_mm;
  const double grow = options.region_margin * std::max(page_w, page_h);
  const Eigen::Vector3d centre = spec.Centre();
  auto in_region = [&](const Eigen::Vector3d& p) {
    return std::abs(p.x() - centre.x()) <= page_w / 2 + grow &&
           std::abs(p.y() - centre.y()) <= page_h / 2 + grow;
  };
  std::vector<Eigen::Vector3d> in_board(points.size());
  std::vector<double> xs, ys;
  for (size_t i = 0; i < points.size(); ++i) {
    in_board[i] = board_from_world * points[i];
    const Eigen::Vector3d& p = in_board[i];
    if (s * p.z() >= options.footprint_height_mm && in_region(p)) {
      xs.push_back(p.x());
      ys.push_back(p.y());
    }
  }
  if (xs.empty()) {
    throw std::runtime_error(
        "--board: no model point stands " +
        std::to_string(options.footprint_height_mm) +
        " mm or more above the board near it; is the object standing on "
        "the board?");
  }
  const double x0 = Percentile(xs, 0.02), x1 = Percentile(xs, 0.98);
  const double y0 = Percentile(ys, 0.02), y1 = Percentile(ys, 0.98);
  const double gx = options.footprint_margin * (x1 - x0) + options.clearance_mm;
  const double gy = options.footprint_margin * (y1 - y0) + options.clearance_mm;
  keep->assign(points.size(), false);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d& p = in_board[i];
    const double h = s * p.z();
    if (h <= options.clearance_mm || !in_region(p)) continue;
    const bool in_footprint = p.x() >= x0 - gx && p.x() <= x1 + gx &&
                              p.y() >= y0 - gy && p.y() <= y1 + gy;
    (*keep)[i] = h >= options.footprint_height_mm || in_footprint;
  }
  const Eigen::Vector3d origin(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0);
  Eigen::Matrix3d object_from_board;
  object_from_board << 1, 0, 0, 0, s, 0, 0, 0, s;
  ObjectFrame frame;
  frame.object_from_world.scale = board_from_world.scale;
  frame.object_from_world.rotation =
      Eigen::Quaterniond(object_from_board *
                         board_from_world.rotation.toRotationMatrix())
          .normalized();
  frame.object_from_world.translation =
      object_from_board * (board_from_world.translation - origin);
  frame.up_source = "board";
  frame.units = "mm";
  frame.scale_source =
      Format("charuco board (%s; %d views, %d points, residual %.3f mm)",
             BoardName(spec).c_str(), fit.num_views, fit.num_points,
             fit.rms_residual_mm);
  return frame;
}

}  // namespace scm
