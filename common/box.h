#pragma once

// Axis-aligned boxes: the project's one bounding-box helper (the tracking
// region, the next instance's search, the overlays' model boxes).

#include <algorithm>
#include <array>
#include <limits>

#include <Eigen/Core>

namespace scm {

// The eight corners of the box [lo, hi]: corner i takes hi on axis a when
// bit a of i is set (so corners 0..3 lie on z = lo.z()).
inline std::array<Eigen::Vector3d, 8> BoxCorners(const Eigen::Vector3d& lo,
                                                 const Eigen::Vector3d& hi) {
  std::array<Eigen::Vector3d, 8> corners;
  for (int i = 0; i < 8; ++i) {
    corners[i] =
        Eigen::Vector3d(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(),
                        i & 4 ? hi.z() : lo.z());
  }
  return corners;
}

// A 2D bounding box grown point by point; empty until the first point.
template <typename T>
struct Box2 {
  T x0 = std::numeric_limits<T>::infinity();
  T y0 = std::numeric_limits<T>::infinity();
  T x1 = -std::numeric_limits<T>::infinity();
  T y1 = -std::numeric_limits<T>::infinity();

  void Extend(T x, T y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  }
  bool empty() const { return !(x0 <= x1 && y0 <= y1); }
  T width() const { return x1 - x0; }
  T height() const { return y1 - y0; }
  // Grown on every side by `fraction` of its size plus `pad`.
  Box2 Grown(T fraction, T pad = 0) const {
    const T gx = fraction * width() + pad, gy = fraction * height() + pad;
    return Box2{x0 - gx, y0 - gy, x1 + gx, y1 + gy};
  }
  bool Contains(T x, T y) const {
    return x >= x0 && x <= x1 && y >= y0 && y <= y1;
  }
};

}  // namespace scm
