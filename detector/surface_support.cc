#include "detector/surface_support.h"

#include <cmath>
#include <stdexcept>

#include "common/options_check.h"

namespace scm {

void SurfaceSupportOptions::Check() const {
  const char* s = "SurfaceSupportOptions";
  RequireOption(cell_px >= 1 && cell_px <= 4096, s, "cell_px", cell_px,
                "in [1, 4096]");
  RequireOption(min_fraction >= 0 && min_fraction <= 1, s, "min_fraction",
                min_fraction, "in [0, 1]");
  RequireOption(min_cells >= 1, s, "min_cells", min_cells, ">= 1");
}

double SurfaceSupport::Fraction() const {
  return cells > 0 ? static_cast<double>(textured_cells) / cells : 1.0;
}

SurfaceSupport MeasureSurfaceSupport(
    const std::vector<Eigen::Vector2d>& predicted,
    const std::vector<Keypoint>& keypoints, int width, int height,
    double cell_px) {
  SurfaceSupport support;
  if (width <= 0 || height <= 0 || !(cell_px >= 1)) return support;
  const int cols = static_cast<int>(std::ceil(width / cell_px));
  const int rows = static_cast<int>(std::ceil(height / cell_px));
  // Per cell: 1 predicted, 2 textured (bits).
  std::vector<unsigned char> cell(static_cast<size_t>(cols) * rows, 0);
  auto index = [&](double x, double y) -> long {
    if (!(x >= 0 && y >= 0 && x < width && y < height)) return -1;
    const int cx = std::min(cols - 1, static_cast<int>(x / cell_px));
    const int cy = std::min(rows - 1, static_cast<int>(y / cell_px));
    return static_cast<long>(cy) * cols + cx;
  };
  for (const Keypoint& k : keypoints) {
    const long i = index(k.x, k.y);
    if (i >= 0) cell[i] |= 2;
  }
  for (const Eigen::Vector2d& p : predicted) {
    const long i = index(p.x(), p.y());
    if (i >= 0) cell[i] |= 1;
  }
  for (unsigned char c : cell) {
    if (!(c & 1)) continue;
    ++support.cells;
    if (c & 2) ++support.textured_cells;
  }
  return support;
}

bool IsSupported(const SurfaceSupport& support,
                 const SurfaceSupportOptions& options) {
  if (!options.enabled || support.cells < options.min_cells) return true;
  return support.Fraction() >= options.min_fraction;
}

}  // namespace scm
