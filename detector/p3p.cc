#include "detector/p3p.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Geometry>
#include <Eigen/LU>

namespace scm {
namespace {

// Polynomials as ascending coefficients, degree <= 4.
using Poly = std::array<double, 5>;

Poly Multiply(const Poly& a, int da, const Poly& b, int db) {
  Poly out{};
  for (int i = 0; i <= da; ++i) {
    for (int j = 0; j <= db; ++j) out[i + j] += a[i] * b[j];
  }
  return out;
}

double Evaluate(const Poly& p, int degree, double x) {
  double v = p[degree];
  for (int i = degree - 1; i >= 0; --i) v = v * x + p[i];
  return v;
}

// The real roots of p (degree <= 4, p[degree] != 0), ascending: the
// derivative's roots split the line into intervals where p is monotone,
// and each interval with a sign change holds one root, found by Newton
// steps kept inside the bracket (bisection when a step leaves it).
int RealRoots(const Poly& p, int degree, double* roots) {
  if (degree == 1) {
    roots[0] = -p[0] / p[1];
    return 1;
  }
  Poly d{};
  for (int i = 1; i <= degree; ++i) d[i - 1] = i * p[i];
  double critical[4];
  const int nc = RealRoots(d, degree - 1, critical);
  // Every root lies within Cauchy's bound.
  double bound = 0;
  for (int i = 0; i < degree; ++i) {
    bound = std::max(bound, std::abs(p[i] / p[degree]));
  }
  bound += 1;
  double edges[6];
  int ne = 0;
  edges[ne++] = -bound;
  for (int i = 0; i < nc; ++i) {
    if (critical[i] > -bound && critical[i] < bound) edges[ne++] = critical[i];
  }
  edges[ne++] = bound;
  int count = 0;
  for (int i = 0; i + 1 < ne; ++i) {
    double lo = edges[i], hi = edges[i + 1];
    double flo = Evaluate(p, degree, lo), fhi = Evaluate(p, degree, hi);
    if (flo == 0) {
      if (count == 0 || roots[count - 1] != lo) roots[count++] = lo;
      continue;
    }
    if ((flo > 0) == (fhi > 0)) continue;
    double x = 0.5 * (lo + hi);
    for (int it = 0; it < 100; ++it) {
      const double fx = Evaluate(p, degree, x);
      if (fx == 0) break;
      if ((fx > 0) == (flo > 0)) {
        lo = x;
      } else {
        hi = x;
      }
      const double dfx = Evaluate(d, degree - 1, x);
      double next = dfx != 0 ? x - fx / dfx : 0.5 * (lo + hi);
      if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
      const double step = std::abs(next - x);
      x = next;
      if (step <= 1e-15 * (1 + std::abs(x))) break;
    }
    roots[count++] = x;
  }
  return count;
}

// The rotation taking the triangle (x0, x1, x2) onto (y0, y1, y2), from
// orthonormal frames built on each; false when one is degenerate.
bool AlignTriangles(const Eigen::Vector3d x[3], const Eigen::Vector3d y[3],
                    Eigen::Matrix3d* r) {
  auto frame = [](const Eigen::Vector3d p[3], Eigen::Matrix3d* b) {
    const Eigen::Vector3d e1 = p[1] - p[0];
    const Eigen::Vector3d n = e1.cross(p[2] - p[0]);
    const double l1 = e1.norm(), ln = n.norm();
    if (!(l1 > 0) || !(ln > 1e-12 * l1 * l1)) return false;
    b->col(0) = e1 / l1;
    b->col(2) = n / ln;
    b->col(1) = b->col(2).cross(b->col(0));
    return true;
  };
  Eigen::Matrix3d bx, by;
  if (!frame(x, &bx) || !frame(y, &by)) return false;
  *r = by * bx.transpose();
  return true;
}

}  // namespace

// One function of ~80 lines on purpose: it is Grunert's derivation read
// top to bottom (the quartic's coefficients, its roots, each root's
// distances and pose), and its intermediate values are shared by all four.
std::vector<Rigid3d> SolveP3P(const Eigen::Vector3d points[3],
                              const Eigen::Vector3d bearings[3]) {
  std::vector<Rigid3d> poses;
  const double a2 = (points[1] - points[2]).squaredNorm();
  const double b2 = (points[0] - points[2]).squaredNorm();
  const double c2 = (points[0] - points[1]).squaredNorm();
  if (!(a2 > 0 && b2 > 0 && c2 > 0)) return poses;
  const double ca = bearings[1].dot(bearings[2]);
  const double cb = bearings[0].dot(bearings[2]);
  const double cg = bearings[0].dot(bearings[1]);
  // Depths s1, s2 = u s1, s3 = v s1; the law of cosines in the three
  // triangles camera-Pi-Pj, with s1 eliminated by the (P1, P3) one:
  //   E1: u^2 - 2 u cg + 1 - (c2/b2) Q = 0,
  //   E2: u^2 - 2 u v ca + v^2 - (a2/b2) Q = 0,   Q = 1 + v^2 - 2 v cb.
  // E1 - E2 is linear in u: u = N(v) / D(v), and E1 times D^2 is a
  // quartic in v.
  const double k = (c2 - a2) / b2;
  const Poly n{k - 1, -2 * k * cb, 1 + k, 0, 0};
  const Poly d{-2 * cg, 2 * ca, 0, 0, 0};
  const Poly m{1 - c2 / b2, 2 * c2 * cb / b2, -c2 / b2, 0, 0};
  const Poly nn = Multiply(n, 2, n, 2);
  const Poly nd = Multiply(n, 2, d, 1);
  const Poly dd = Multiply(d, 1, d, 1);
  const Poly mdd = Multiply(m, 2, dd, 2);
  Poly quartic{};
  for (int i = 0; i <= 4; ++i) quartic[i] = nn[i] - 2 * cg * nd[i] + mdd[i];
  double scale = 0;
  for (double q : quartic) scale = std::max(scale, std::abs(q));
  if (!(scale > 0)) return poses;
  int degree = 4;
  while (degree > 0 && std::abs(quartic[degree]) <= 1e-12 * scale) --degree;
  if (degree == 0) return poses;
  double roots[4];
  const int nr = RealRoots(quartic, degree, roots);
  Eigen::Vector3d depths[4];
  int num_depths = 0;
  for (int i = 0; i < nr; ++i) {
    const double v = roots[i];
    const double dv = Evaluate(d, 1, v);
    if (!(std::abs(dv) > 1e-12)) continue;
    const double u = Evaluate(n, 2, v) / dv;
    const double q = 1 + v * v - 2 * v * cb;
    if (!(q > 0) || !(u > 0) || !(v > 0)) continue;
    // Near D(v) = 0 the quartic has roots where u is ill-conditioned: the
    // depths are polished by Gauss-Newton on the three laws of cosines and
    // kept only when those then hold.
    Eigen::Vector3d s(std::sqrt(b2 / q), 0, 0);
    s[1] = u * s[0];
    s[2] = v * s[0];
    auto residual = [&](const Eigen::Vector3d& x) {
      return Eigen::Vector3d(
          x[1] * x[1] + x[2] * x[2] - 2 * x[1] * x[2] * ca - a2,
          x[0] * x[0] + x[2] * x[2] - 2 * x[0] * x[2] * cb - b2,
          x[0] * x[0] + x[1] * x[1] - 2 * x[0] * x[1] * cg - c2);
    };
    for (int it = 0; it < 5; ++it) {
      Eigen::Matrix3d j;
      j << 0, 2 * (s[1] - s[2] * ca), 2 * (s[2] - s[1] * ca),
          2 * (s[0] - s[2] * cb), 0, 2 * (s[2] - s[0] * cb),
          2 * (s[0] - s[1] * cg), 2 * (s[1] - s[0] * cg), 0;
      const Eigen::Vector3d r = residual(s);
      if (r.cwiseAbs().maxCoeff() <= 1e-15 * std::max({a2, b2, c2})) break;
      const Eigen::FullPivLU<Eigen::Matrix3d> lu(j);
      if (!lu.isInvertible()) break;
      s -= lu.solve(r);
    }
    if (!(residual(s).cwiseAbs().maxCoeff() <= 1e-9 * std::max({a2, b2, c2})) ||
        !(s.minCoeff() > 0)) {
      continue;
    }
    // Two roots may polish to one solution.
    bool seen = false;
    for (int t = 0; t < num_depths; ++t) {
      seen = seen || (depths[t] - s).norm() <= 1e-9 * s.norm();
    }
    if (seen) continue;
    depths[num_depths++] = s;
    const Eigen::Vector3d in_cam[3] = {s[0] * bearings[0], s[1] * bearings[1],
                                       s[2] * bearings[2]};
    Eigen::Matrix3d r;
    if (!AlignTriangles(points, in_cam, &r)) continue;
    poses.emplace_back(r, in_cam[0] - r * points[0]);
  }
  return poses;
}

}  // namespace scm
