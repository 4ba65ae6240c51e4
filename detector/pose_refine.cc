#include "detector/pose_refine.h"

#include <algorithm>
#include <cmath>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

namespace scm {
namespace {

// Residual of one correspondence: projected minus observed pixel.
struct ReprojectionResidual {
  ReprojectionResidual(const Eigen::Vector3d& point,
                       const Eigen::Vector2d& pixel, const PinholeK& k)
      : point(point), pixel(pixel), k(k) {}

  template <typename T>
  bool operator()(const T* const pose, T* residual) const {
    const T x[3] = {T(point.x()), T(point.y()), T(point.z())};
    T p[3];
    ceres::AngleAxisRotatePoint(pose, x, p);
    p[0] += pose[3];
    p[1] += pose[4];
    p[2] += pose[5];
    // Points at or behind the camera: a large constant residual keeps the
    // cost finite and the derivative zero rather than flipping sign.
    if (!(p[2] > T(1e-9))) {
      residual[0] = T(1e3);
      residual[1] = T(1e3);
      return true;
    }
    residual[0] = T(k.fx) * p[0] / p[2] + T(k.cx) - T(pixel.x());
    residual[1] = T(k.fy) * p[1] / p[2] + T(k.cy) - T(pixel.y());
    return true;
  }

  Eigen::Vector3d point;
  Eigen::Vector2d pixel;
  PinholeK k;
};

// Residual of one depth measurement: the point's camera-frame z minus the
// measured one, in standard deviations.
struct DepthResidual {
  DepthResidual(const Eigen::Vector3d& point, double z, double sigma)
      : point(point), z(z), sigma(sigma) {}

  template <typename T>
  bool operator()(const T* const pose, T* residual) const {
    const T x[3] = {T(point.x()), T(point.y()), T(point.z())};
    T p[3];
    ceres::AngleAxisRotatePoint(pose, x, p);
    residual[0] = (p[2] + pose[5] - T(z)) / T(sigma);
    return true;
  }

  Eigen::Vector3d point;
  double z, sigma;
};

// Residual of one point-to-plane pair: (R n) . (R X + t - target) / sigma.
struct PlaneResidual {
  explicit PlaneResidual(const PlaneObservation& o) : o(o) {}

  template <typename T>
  bool operator()(const T* const pose, T* residual) const {
    const T x[3] = {T(o.point.x()), T(o.point.y()), T(o.point.z())};
    const T n[3] = {T(o.normal.x()), T(o.normal.y()), T(o.normal.z())};
    T p[3], m[3];
    ceres::AngleAxisRotatePoint(pose, x, p);
    ceres::AngleAxisRotatePoint(pose, n, m);
    T d = T(0);
    for (int i = 0; i < 3; ++i)
      d += m[i] * (p[i] + pose[3 + i] - T(o.target[i]));
    residual[0] = d / T(o.sigma);
    return true;
  }

  PlaneObservation o;
};

// Residual of one correspondence seen by a second camera of a rig:
// x_second = second_from_first * (pose * X), projected minus observed.
struct SecondViewResidual {
  SecondViewResidual(const Eigen::Vector3d& point, const Eigen::Vector2d& pixel,
                     const PinholeK& k, const Rigid3d& second_from_first,
                     double sigma)
      : point(point),
        pixel(pixel),
        k(k),
        r(second_from_first.RotationMatrix()),
        t(second_from_first.translation),
        weight(1 / sigma) {}

  template <typename T>
  bool operator()(const T* const pose, T* residual) const {
    const T x[3] = {T(point.x()), T(point.y()), T(point.z())};
    T p[3];
    ceres::AngleAxisRotatePoint(pose, x, p);
    for (int i = 0; i < 3; ++i) p[i] += pose[3 + i];
    T q[3];
    for (int i = 0; i < 3; ++i)
      q[i] =
          T(r(i, 0)) * p[0] + T(r(i, 1)) * p[1] + T(r(i, 2)) * p[2] + T(t[i]);
    if (!(q[2] > T(1e-9))) {
      residual[0] = T(1e3);
      residual[1] = T(1e3);
      return true;
    }
    residual[0] = T(weight) * (T(k.fx) * q[0] / q[2] + T(k.cx) - T(pixel.x()));
    residual[1] = T(weight) * (T(k.fy) * q[1] / q[2] + T(k.cy) - T(pixel.y()));
    return true;
  }

  Eigen::Vector3d point;
  Eigen::Vector2d pixel;
  PinholeK k;
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  double weight;
};

void ToParameters(const Rigid3d& pose, double* parameters) {
  const Eigen::AngleAxisd aa(pose.rotation.normalized());
  const Eigen::Vector3d v = aa.angle() * aa.axis();
  for (int i = 0; i < 3; ++i) {
    parameters[i] = v[i];
    parameters[3 + i] = pose.translation[i];
  }
}

Rigid3d FromParameters(const double* parameters) {
  const Eigen::Vector3d v(parameters[0], parameters[1], parameters[2]);
  const double angle = v.norm();
  const Eigen::Quaterniond q =
      angle < 1e-15 ? Eigen::Quaterniond::Identity()
                    : Eigen::Quaterniond(Eigen::AngleAxisd(angle, v / angle));
  return Rigid3d(q,
                 Eigen::Vector3d(parameters[3], parameters[4], parameters[5]));
}

}  // namespace

double RobustReprojectionCost(const std::vector<Eigen::Vector3d>& points,
                              const std::vector<Eigen::Vector2d>& pixels,
                              const PinholeK& k, const Rigid3d& cam_from_object,
                              double loss_scale_px) {
  const double b = loss_scale_px * loss_scale_px;
  double cost = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = cam_from_object * points[i];
    double s;
    if (!(p.z() > 1e-9)) {
      s = 2e6;
    } else {
      const double dx = k.fx * p.x() / p.z() + k.cx - pixels[i].x();
      const double dy = k.fy * p.y() / p.z() + k.cy - pixels[i].y();
      s = dx * dx + dy * dy;
    }
    cost += 0.5 * b * std::log1p(s / b);  // Ceres' CauchyLoss.
  }
  return cost;
}

namespace {

// Every refinement: the reprojection residuals, the depth ones and a
// second camera's when given.
RefinementSummary SolvePose(const std::vector<Eigen::Vector3d>& points,
                            const std::vector<Eigen::Vector2d>& pixels,
                            const PinholeK& k,
                            const std::vector<DepthObservation>& depths,
                            const SecondViewObservations* second,
                            const RefinementOptions& options,
                            Rigid3d* cam_from_object,
                            const std::vector<PlaneObservation>& planes = {}) {
  RefinementSummary summary;
  if (points.empty() || points.size() != pixels.size()) return summary;
  double parameters[6];
  ToParameters(*cam_from_object, parameters);
  // The losses shared by every residual block of their kind, owned here.
  ceres::CauchyLoss loss(options.loss_scale_px);
  ceres::CauchyLoss depth_loss(1.0);
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  for (size_t i = 0; i < points.size(); ++i) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 6>(
            new ReprojectionResidual(points[i], pixels[i], k)),
        &loss, parameters);
  }
  for (const DepthObservation& d : depths) {
    if (d.index < 0 || d.index >= static_cast<int>(points.size()) ||
        !(d.sigma > 0))
      continue;
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<DepthResidual, 1, 6>(
            new DepthResidual(points[d.index], d.z, d.sigma)),
        &depth_loss, parameters);
  }
  for (const PlaneObservation& o : planes) {
    if (!(o.sigma > 0)) continue;
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<PlaneResidual, 1, 6>(
            new PlaneResidual(o)),
        &depth_loss, parameters);
  }
  if (second) {
    for (size_t i = 0; i < second->points.size() && i < second->pixels.size();
         ++i) {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<SecondViewResidual, 2, 6>(
              new SecondViewResidual(
                  second->points[i], second->pixels[i], second->k,
                  second->second_from_first,
                  i < second->sigma_px.size() && second->sigma_px[i] > 0
                      ? second->sigma_px[i]
                      : 1.0)),
          &loss, parameters);
    }
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary ceres_summary;
  ceres::Solve(solver_options, &problem, &ceres_summary);
  summary.initial_cost = ceres_summary.initial_cost;
  summary.final_cost = ceres_summary.final_cost;
  summary.iterations = static_cast<int>(ceres_summary.iterations.size());
  summary.usable = ceres_summary.IsSolutionUsable();
  if (summary.usable) *cam_from_object = FromParameters(parameters);
  return summary;
}

}  // namespace

RefinementSummary RefinePoseCeres(const std::vector<Eigen::Vector3d>& points,
                                  const std::vector<Eigen::Vector2d>& pixels,
                                  const PinholeK& k,
                                  const RefinementOptions& options,
                                  Rigid3d* cam_from_object) {
  return SolvePose(points, pixels, k, {}, nullptr, options, cam_from_object);
}

RefinementSummary RefinePoseWithDepthCeres(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k,
    const std::vector<DepthObservation>& depths,
    const RefinementOptions& options, Rigid3d* cam_from_object) {
  return SolvePose(points, pixels, k, depths, nullptr, options,
                   cam_from_object);
}

RefinementSummary RefinePoseWithPlanesCeres(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k,
    const std::vector<PlaneObservation>& planes,
    const RefinementOptions& options, Rigid3d* cam_from_object) {
  return SolvePose(points, pixels, k, {}, nullptr, options, cam_from_object,
                   planes);
}

RefinementSummary RefinePoseStereoCeres(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k,
    const SecondViewObservations& second, const RefinementOptions& options,
    Rigid3d* cam_from_object) {
  return SolvePose(points, pixels, k, {}, &second, options, cam_from_object);
}

PoseUncertainty EstimatePoseUncertainty(
    const std::vector<Eigen::Vector3d>& points,
    const std::vector<Eigen::Vector2d>& pixels, const PinholeK& k,
    const Rigid3d& cam_from_object) {
  PoseUncertainty u;
  const size_t n = points.size();
  if (n < 4 || pixels.size() != n) return u;
  // Analytic Jacobian of the projection of x_c = R X + t under
  // x_c -> exp([w]x) x_c + dt: d x_c / d w = -[x_c]x, d x_c / d t = I.
  Eigen::Matrix<double, 6, 6> jtj = Eigen::Matrix<double, 6, 6>::Zero();
  double sq_sum = 0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d x = cam_from_object * points[i];
    if (!(x.z() > 1e-9)) return u;
    const double iz = 1 / x.z();
    Eigen::Matrix<double, 2, 3> dproj;
    dproj << k.fx * iz, 0, -k.fx * x.x() * iz * iz, 0, k.fy * iz,
        -k.fy * x.y() * iz * iz;
    Eigen::Matrix3d skew;
    skew << 0, -x.z(), x.y(), x.z(), 0, -x.x(), -x.y(), x.x(), 0;
    Eigen::Matrix<double, 2, 6> j;
    j.leftCols<3>() = -dproj * skew;
    j.rightCols<3>() = dproj;
    jtj += j.transpose() * j;
    const Eigen::Vector2d r(k.fx * x.x() * iz + k.cx - pixels[i].x(),
                            k.fy * x.y() * iz + k.cy - pixels[i].y());
    sq_sum += r.squaredNorm();
  }
  const double sigma2 =
      std::max(0.25, sq_sum / std::max<double>(1.0, 2.0 * n - 6));
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(jtj);
  if (!(eig.eigenvalues()[0] > 1e-12 * eig.eigenvalues()[5])) return u;
  const Eigen::Matrix<double, 6, 6> cov = sigma2 * jtj.inverse();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> rot(
      cov.topLeftCorner<3, 3>());
  // The translation moves with the rotation perturbation too:
  // t' = exp([w]x) t + dt ~ t - [t]x w + dt, so its covariance is A C A^T
  // with A = [-[t]x, I] (not the dt block alone, which overstates it when
  // rotation and translation trade off, as they do for a distant object).
  const Eigen::Vector3d& t0 = cam_from_object.translation;
  Eigen::Matrix<double, 3, 6> a;
  a.leftCols<3>() << 0, t0.z(), -t0.y(), -t0.z(), 0, t0.x(), t0.y(), -t0.x(), 0;
  a.rightCols<3>().setIdentity();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> trans(a * cov *
                                                             a.transpose());
  u.rotation_deg =
      std::sqrt(std::max(0.0, rot.eigenvalues()[2])) * 180.0 / M_PI;
  u.translation = std::sqrt(std::max(0.0, trans.eigenvalues()[2]));
  u.depth_ratio = u.translation / cam_from_object.translation.norm();
  u.valid = std::isfinite(u.rotation_deg) && std::isfinite(u.translation);
  return u;
}

}  // namespace scm
