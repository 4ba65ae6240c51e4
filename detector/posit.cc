#include "detector/posit.h"

#include <cmath>

#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace scm {

std::optional<Rigid3d> Posit(const std::vector<Eigen::Vector3d>& points,
                             const std::vector<Eigen::Vector2d>& normalized,
                             int max_iterations) {
  const int n = static_cast<int>(points.size());
  if (n < 4 || normalized.size() != points.size()) return std::nullopt;
  // Object vectors from the reference point M0, and their pseudo-inverse.
  Eigen::MatrixXd a(n - 1, 3);
  for (int i = 1; i < n; ++i)
    a.row(i - 1) = (points[i] - points[0]).transpose();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(
      a, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::Vector3d sv = svd.singularValues();
  if (!(sv[2] > 1e-6 * sv[0])) return std::nullopt;  // Coplanar or fewer.
  const Eigen::MatrixXd b = svd.solve(Eigen::MatrixXd::Identity(n - 1, n - 1));

  Eigen::VectorXd eps = Eigen::VectorXd::Zero(n - 1);
  Eigen::Matrix3d r;
  double z0 = 0;
  for (int iter = 0; iter < max_iterations; ++iter) {
    Eigen::VectorXd xs(n - 1), ys(n - 1);
    for (int i = 1; i < n; ++i) {
      xs[i - 1] = normalized[i].x() * (1 + eps[i - 1]) - normalized[0].x();
      ys[i - 1] = normalized[i].y() * (1 + eps[i - 1]) - normalized[0].y();
    }
    const Eigen::Vector3d big_i = b * xs, big_j = b * ys;
    const double si = big_i.norm(), sj = big_j.norm();
    if (!(si > 0) || !(sj > 0)) return std::nullopt;
    const Eigen::Vector3d ri = big_i / si, rj = big_j / sj;
    Eigen::Vector3d rk = ri.cross(rj);
    if (!(rk.norm() > 1e-12)) return std::nullopt;
    rk.normalize();
    z0 = 2.0 / (si + sj);  // The focal length is 1 in normalized units.
    r.row(0) = ri;
    r.row(1) = rk.cross(ri);  // j made orthogonal to i.
    r.row(2) = rk;
    Eigen::VectorXd next(n - 1);
    for (int i = 1; i < n; ++i)
      next[i - 1] = (points[i] - points[0]).dot(rk) / z0;
    const double change = (next - eps).cwiseAbs().maxCoeff();
    eps = next;
    if (change < 1e-10) break;
  }
  if (!std::isfinite(z0) || !(z0 > 0)) return std::nullopt;
  // R * M0 + t is M0 in the camera: z0 * (x0, y0, 1).
  const Eigen::Vector3d m0_cam(z0 * normalized[0].x(), z0 * normalized[0].y(),
                               z0);
  if (!r.allFinite()) return std::nullopt;
  return Rigid3d(r, m0_cam - r * points[0]);
}

}  // namespace scm
