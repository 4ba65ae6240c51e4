#include "common/sift.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <tuple>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace scm {
namespace {

constexpr float kPi = 3.14159265358979f;
constexpr float kTwoPi = 6.28318530717959f;
// Pixels left out at each octave's edge when looking for extrema.
constexpr int kBorder = 5;
constexpr int kMaxRefineSteps = 5;
// Blur of the input image assumed by the scale space (Lowe: 0.5).
constexpr double kInputBlur = 0.5;
constexpr int kOrientationBins = 36;
constexpr float kOrientationSigma = 1.5f;   // x the keypoint's scale
constexpr float kOrientationRadius = 3.0f;  // x the orientation sigma
constexpr float kOrientationPeak = 0.8f;
constexpr int kCells = 4;           // descriptor cells per side
constexpr int kBins = 8;            // orientation bins per cell
constexpr float kCellWidth = 3.0f;  // x the keypoint's scale
constexpr float kDescriptorClip = 0.2f;
constexpr float kDescriptorScale = 512.0f;
// Gaussian kernels reach this many sigmas.
constexpr double kKernelRadius = 3.0;
// The smallest octave side searched.
constexpr int kMinOctaveSide = 2 * kBorder + 6;

// Runs body(r0, r1) over [0, rows) in `chunks` contiguous pieces on the
// worker threads.
template <typename Body>
void ForRows(int rows, int chunks, const Body& body) {
  chunks = std::max(1, std::min(chunks, rows));
  cv::parallel_for_(cv::Range(0, chunks), [&](const cv::Range& range) {
    for (int c = range.start; c < range.end; ++c) {
      body(static_cast<int>(static_cast<int64_t>(rows) * c / chunks),
           static_cast<int>(static_cast<int64_t>(rows) * (c + 1) / chunks));
    }
  });
}

int Threads() { return std::max(1, cv::getNumThreads()); }

// atan2(y, x) in [0, 2 pi).
inline float Atan2(float y, float x) {
  const float ax = std::abs(x), ay = std::abs(y);
  const float lo = std::min(ax, ay), hi = std::max(ax, ay);
  const float t = lo / (hi + 1e-30f);
  const float s = t * t;
  // atan(t) on [0, 1], minimax polynomial (|error| < 1e-5 rad).
  float r =
      ((((0.0208351f * s - 0.0851330f) * s + 0.1801410f) * s - 0.3302995f) * s +
       0.9998660f) *
      t;
  if (ay > ax) r = 0.5f * kPi - r;
  if (x < 0) r = kPi - r;
  if (y < 0) r = kTwoPi - r;
  return r >= kTwoPi ? r - kTwoPi : r;
}

#if defined(__SSE2__)
// Atan2 on four lanes, the same arithmetic.
inline __m128 Atan2x4(__m128 y, __m128 x) {
  const __m128 sign = _mm_set1_ps(-0.0f);
  const __m128 zero = _mm_setzero_ps();
  const __m128 ax = _mm_andnot_ps(sign, x), ay = _mm_andnot_ps(sign, y);
  const __m128 lo = _mm_min_ps(ax, ay), hi = _mm_max_ps(ax, ay);
  const __m128 t = _mm_div_ps(lo, _mm_add_ps(hi, _mm_set1_ps(1e-30f)));
  const __m128 s = _mm_mul_ps(t, t);
  __m128 r = _mm_set1_ps(0.0208351f);
  r = _mm_sub_ps(_mm_mul_ps(r, s), _mm_set1_ps(0.0851330f));
  r = _mm_add_ps(_mm_mul_ps(r, s), _mm_set1_ps(0.1801410f));
  r = _mm_sub_ps(_mm_mul_ps(r, s), _mm_set1_ps(0.3302995f));
  r = _mm_add_ps(_mm_mul_ps(r, s), _mm_set1_ps(0.9998660f));
  r = _mm_mul_ps(r, t);
  auto fix = [&](__m128 mask, float base) {
    const __m128 alt = _mm_sub_ps(_mm_set1_ps(base), r);
    r = _mm_or_ps(_mm_and_ps(mask, alt), _mm_andnot_ps(mask, r));
  };
  fix(_mm_cmpgt_ps(ay, ax), 0.5f * kPi);
  fix(_mm_cmplt_ps(x, zero), kPi);
  fix(_mm_cmplt_ps(y, zero), kTwoPi);
  const __m128 wrap = _mm_cmpge_ps(r, _mm_set1_ps(kTwoPi));
  return _mm_sub_ps(r, _mm_and_ps(wrap, _mm_set1_ps(kTwoPi)));
}
#endif

struct Octave {
  // Octave number relative to the pyramid's base image: pixel x here is
  // base pixel x * 2^level.
  int level = 0;
  // num_layers + 3 Gaussian images, CV_32F. Orientations and descriptors
  // take gradients from them where they need them: gradient maps of every
  // layer would cost more to compute and, being larger, more cache misses
  // to read.
  std::vector<cv::Mat> gauss;
  std::vector<cv::Mat> gauss_storage;  // Their buffers (Allocate).
};

// Buffers kept between calls on one thread, so that a video's frames do not
// allocate (and page-fault) a new pyramid each.
struct Workspace {
  // Full-size buffers that each octave's DoG images view.
  std::vector<cv::Mat> dog, dog_storage;
  std::vector<Octave> octaves;
  cv::Mat input, base;
};

// Makes *view a continuous rows x cols CV_32F workspace image in
// *storage, a buffer that is kept (and owns the memory *view uses): smaller
// images (a smaller frame, region or octave after a larger one) reuse it, a
// larger one replaces it. A new buffer is offered to the kernel for transparent
// huge pages before it is first touched (where the system has them in "madvise"
// mode): the first frame faults in ~100 MB, in 4 KiB pages 25,000 faults, and
// the descriptors' scattered reads miss the TLB less.
void Allocate(cv::Mat* storage, cv::Mat* view, int rows, int cols) {
  const int need = rows * cols;
  if (storage->empty() || storage->cols < need) {
    view->release();
    storage->release();
    storage->create(1, need, CV_32F);
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    const uintptr_t page = 4096;
    const uintptr_t start =
        (reinterpret_cast<uintptr_t>(storage->data) + page - 1) & ~(page - 1);
    const uintptr_t end = reinterpret_cast<uintptr_t>(storage->data) +
                          storage->total() * storage->elemSize();
    if (end > start + page) {
      madvise(reinterpret_cast<void*>(start), (end - start) & ~(page - 1),
              MADV_HUGEPAGE);
    }
#endif
  }
  // A header of exactly the image (not a region of the buffer): filters
  // that read around a region of interest stop at its border.
  *view = cv::Mat(rows, cols, CV_32F, storage->data);
}

// Bases up to this many pixels keep their workspace (800x600 upsampled
// is 1.92 M, about 110 MB of buffers); larger ones free it after the call.
constexpr int64_t kKeepWorkspacePixels = 2000000;

// A refined scale-space extremum.
struct Extremum {
  int octave = 0;
  int layer = 0;  // integer DoG layer after refinement, 1..num_layers
  int row = 0, col = 0;
  float dx = 0, dy = 0, ds = 0;  // sub-pixel / sub-layer offsets
  float response = 0;
};

// A keypoint before its descriptor, in octave coordinates.
struct Oriented {
  Extremum e;
  float angle = 0;  // radians
  Keypoint out;     // in input-image coordinates
};

// Gradient magnitude and angle (radians, [0, 2 pi), y down) of pixels
// c0..c1 of row r of a Gaussian image (1 <= r < rows - 1, 1 <= c0,
// c1 < cols - 1), from central differences.
void RowGradients(const cv::Mat& g, int r, int c0, int c1, float* mag,
                  float* ang) {
  const float* up = g.ptr<float>(r - 1);
  const float* mid = g.ptr<float>(r);
  const float* down = g.ptr<float>(r + 1);
  const int n = c1 - c0 + 1;
  int i = 0;
#if defined(__SSE2__)
  for (; i + 4 <= n; i += 4) {
    const int c = c0 + i;
    const __m128 x =
        _mm_sub_ps(_mm_loadu_ps(mid + c + 1), _mm_loadu_ps(mid + c - 1));
    const __m128 y = _mm_sub_ps(_mm_loadu_ps(down + c), _mm_loadu_ps(up + c));
    _mm_storeu_ps(mag + i,
                  _mm_sqrt_ps(_mm_add_ps(_mm_mul_ps(x, x), _mm_mul_ps(y, y))));
    _mm_storeu_ps(ang + i, Atan2x4(y, x));
  }
#endif
  for (; i < n; ++i) {
    const int c = c0 + i;
    const float x = mid[c + 1] - mid[c - 1], y = down[c] - up[c];
    mag[i] = std::sqrt(x * x + y * y);
    ang[i] = Atan2(y, x);
  }
}

bool IsExtremum(const std::vector<cv::Mat>& dog, int layer, int r, int c,
                float threshold) {
  const float v = dog[layer].at<float>(r, c);
  if (!(std::abs(v) > threshold)) return false;
  for (int l = layer - 1; l <= layer + 1; ++l) {
    const cv::Mat& d = dog[l];
    for (int rr = r - 1; rr <= r + 1; ++rr) {
      const float* p = d.ptr<float>(rr) + c - 1;
      if (v > 0) {
        if (p[0] > v || p[1] > v || p[2] > v) return false;
      } else {
        if (p[0] < v || p[1] < v || p[2] < v) return false;
      }
    }
  }
  return true;
}

// Newton steps on the DoG's quadratic model (Lowe section 4), then the
// contrast and edge tests. Returns false when the extremum is rejected.
bool Refine(const std::vector<cv::Mat>& dog, const FeatureOptions& options,
            Extremum* e) {
  const int layers = options.num_octave_layers;
  const int rows = dog[0].rows, cols = dog[0].cols;
  int layer = e->layer, r = e->row, c = e->col;
  float x[3] = {0, 0, 0};
  float g[3] = {0, 0, 0};
  float v = 0;
  int step = 0;
  for (; step < kMaxRefineSteps; ++step) {
    const cv::Mat& d = dog[layer];
    const cv::Mat& dp = dog[layer - 1];
    const cv::Mat& dn = dog[layer + 1];
    auto at = [](const cv::Mat& m, int rr, int cc) {
      return m.at<float>(rr, cc);
    };
    v = at(d, r, c);
    g[0] = 0.5f * (at(d, r, c + 1) - at(d, r, c - 1));
    g[1] = 0.5f * (at(d, r + 1, c) - at(d, r - 1, c));
    g[2] = 0.5f * (at(dn, r, c) - at(dp, r, c));
    const float dxx = at(d, r, c + 1) + at(d, r, c - 1) - 2 * v;
    const float dyy = at(d, r + 1, c) + at(d, r - 1, c) - 2 * v;
    const float dss = at(dn, r, c) + at(dp, r, c) - 2 * v;
    const float dxy = 0.25f * (at(d, r + 1, c + 1) - at(d, r + 1, c - 1) -
                               at(d, r - 1, c + 1) + at(d, r - 1, c - 1));
    const float dxs = 0.25f * (at(dn, r, c + 1) - at(dn, r, c - 1) -
                               at(dp, r, c + 1) + at(dp, r, c - 1));
    const float dys = 0.25f * (at(dn, r + 1, c) - at(dn, r - 1, c) -
                               at(dp, r + 1, c) + at(dp, r - 1, c));
    // Solve H x = -g by Cramer's rule (H symmetric).
    const double a = dxx, b = dxy, cc = dxs, dd = dyy, ee = dys, f = dss;
    const double det = a * (dd * f - ee * ee) - b * (b * f - ee * cc) +
                       cc * (b * ee - dd * cc);
    if (!(std::abs(det) > 1e-20)) return false;
    const double i00 = dd * f - ee * ee, i01 = cc * ee - b * f,
                 i02 = b * ee - cc * dd, i11 = a * f - cc * cc,
                 i12 = b * cc - a * ee, i22 = a * dd - b * b;
    x[0] = static_cast<float>(-(i00 * g[0] + i01 * g[1] + i02 * g[2]) / det);
    x[1] = static_cast<float>(-(i01 * g[0] + i11 * g[1] + i12 * g[2]) / det);
    x[2] = static_cast<float>(-(i02 * g[0] + i12 * g[1] + i22 * g[2]) / det);
    if (std::abs(x[0]) < 0.5f && std::abs(x[1]) < 0.5f &&
        std::abs(x[2]) < 0.5f) {
      // Contrast and edge tests at the converged sample.
      const float contrast =
          v + 0.5f * (g[0] * x[0] + g[1] * x[1] + g[2] * x[2]);
      if (std::abs(contrast) * layers < options.contrast_threshold) {
        return false;
      }
      const float trace = dxx + dyy;
      const float hdet = dxx * dyy - dxy * dxy;
      const float edge = static_cast<float>(options.edge_threshold);
      if (hdet <= 0 || trace * trace * edge >= (edge + 1) * (edge + 1) * hdet) {
        return false;
      }
      e->layer = layer;
      e->row = r;
      e->col = c;
      e->dx = x[0];
      e->dy = x[1];
      e->ds = x[2];
      e->response = std::abs(contrast);
      return true;
    }
    if (!(std::abs(x[0]) < 1e6f && std::abs(x[1]) < 1e6f &&
          std::abs(x[2]) < 1e6f)) {
      return false;
    }
    c += static_cast<int>(std::lround(x[0]));
    r += static_cast<int>(std::lround(x[1]));
    layer += static_cast<int>(std::lround(x[2]));
    if (layer < 1 || layer > layers || c < kBorder || c >= cols - kBorder ||
        r < kBorder || r >= rows - kBorder) {
      return false;
    }
  }
  return false;
}

// Gaussian weights exp(-(i - centre)^2 / (2 sigma^2)) for i = lo..hi.
void Weights(int lo, int hi, float centre, float sigma, std::vector<float>* w) {
  w->resize(hi - lo + 1);
  const float k = -0.5f / (sigma * sigma);
  for (int i = lo; i <= hi; ++i) {
    const float d = i - centre;
    (*w)[i - lo] = std::exp(k * d * d);
  }
}

// Buffers of Orientations, kept between the extrema of one worker.
struct OrientationScratch {
  std::vector<float> wx, wy, mag, ang;
};

// Orientation peaks of one extremum (Lowe section 5).
void Orientations(const Octave& oct, const Extremum& e, float scale,
                  OrientationScratch* scratch, std::vector<float>* angles) {
  angles->clear();
  const cv::Mat& g = oct.gauss[e.layer];
  const float sigma = kOrientationSigma * scale;
  const int radius = static_cast<int>(std::lround(kOrientationRadius * sigma));
  const float px = e.col + e.dx, py = e.row + e.dy;
  const int c0 = std::max(1, e.col - radius);
  const int c1 = std::min(g.cols - 2, e.col + radius);
  const int r0 = std::max(1, e.row - radius);
  const int r1 = std::min(g.rows - 2, e.row + radius);
  if (c0 > c1 || r0 > r1) return;
  std::vector<float>& wx = scratch->wx;
  std::vector<float>& wy = scratch->wy;
  Weights(c0, c1, px, sigma, &wx);
  Weights(r0, r1, py, sigma, &wy);
  float hist[kOrientationBins] = {};
  const float to_bin = kOrientationBins / kTwoPi;
  const float radius2 = static_cast<float>((radius + 0.5) * (radius + 0.5));
  std::vector<float>& mag = scratch->mag;
  std::vector<float>& ang = scratch->ang;
  mag.resize(c1 - c0 + 1);
  ang.resize(c1 - c0 + 1);
  for (int r = r0; r <= r1; ++r) {
    const float ry = r - py;
    RowGradients(g, r, c0, c1, mag.data(), ang.data());
    for (int c = c0; c <= c1; ++c) {
      const float rx = c - px;
      if (rx * rx + ry * ry > radius2) continue;
      int bin = static_cast<int>(ang[c - c0] * to_bin + 0.5f);
      if (bin >= kOrientationBins) bin -= kOrientationBins;
      hist[bin] += mag[c - c0] * wx[c - c0] * wy[r - r0];
    }
  }
  float smooth[kOrientationBins];
  float top = 0;
  for (int i = 0; i < kOrientationBins; ++i) {
    auto h = [&](int j) {
      return hist[(j + kOrientationBins) % kOrientationBins];
    };
    smooth[i] = (h(i - 2) + h(i + 2)) * (1.0f / 16) +
                (h(i - 1) + h(i + 1)) * (4.0f / 16) + h(i) * (6.0f / 16);
    top = std::max(top, smooth[i]);
  }
  if (!(top > 0)) return;
  for (int i = 0; i < kOrientationBins; ++i) {
    const float left = smooth[(i + kOrientationBins - 1) % kOrientationBins];
    const float right = smooth[(i + 1) % kOrientationBins];
    const float v = smooth[i];
    if (v > left && v > right && v >= kOrientationPeak * top) {
      float bin = i + 0.5f * (left - right) / (left - 2 * v + right);
      if (bin < 0) bin += kOrientationBins;
      if (bin >= kOrientationBins) bin -= kOrientationBins;
      angles->push_back(bin * (kTwoPi / kOrientationBins));
    }
  }
}

// Where the descriptor samples the gradients: a grid of kGrid x kGrid
// points, kGridStep cells apart, over the cells and the half cell around
// them that trilinear interpolation reaches, in the keypoint's frame.
constexpr int kGrid = 20;
constexpr float kGridStep = (kCells + 1.0f) / kGrid;

struct SampleGrid {
  // Per sample: offset from the keypoint in cells (x right, y down in the
  // keypoint's frame), and its four spatial bins (indices into the padded
  // (kCells + 2)^2 histogram) with their bilinear weights times the
  // Gaussian window.
  float x[kGrid * kGrid], y[kGrid * kGrid];
  int cell[kGrid * kGrid][4];
  float weight[kGrid * kGrid][4];
};

const SampleGrid& Grid() {
  static const SampleGrid grid = [] {
    SampleGrid g;
    constexpr int kSide = kCells + 2;
    const float centre = 0.5f * kCells - 0.5f;
    const float sigma = 0.5f * kCells;  // Lowe: half the descriptor width
    for (int i = 0; i < kGrid; ++i) {
      for (int j = 0; j < kGrid; ++j) {
        const int k = i * kGrid + j;
        // Bin coordinates in (-1, kCells).
        const float rb = -1.0f + (i + 0.5f) * kGridStep;
        const float cb = -1.0f + (j + 0.5f) * kGridStep;
        g.x[k] = cb - centre;
        g.y[k] = rb - centre;
        const float w = std::exp(-(g.x[k] * g.x[k] + g.y[k] * g.y[k]) /
                                 (2 * sigma * sigma));
        const int r0 = static_cast<int>(std::floor(rb));
        const int c0 = static_cast<int>(std::floor(cb));
        const float fr = rb - r0, fc = cb - c0;
        const int base = (r0 + 1) * kSide + (c0 + 1);
        g.cell[k][0] = base;
        g.cell[k][1] = base + 1;
        g.cell[k][2] = base + kSide;
        g.cell[k][3] = base + kSide + 1;
        g.weight[k][0] = w * (1 - fr) * (1 - fc);
        g.weight[k][1] = w * (1 - fr) * fc;
        g.weight[k][2] = w * fr * (1 - fc);
        g.weight[k][3] = w * fr * fc;
      }
    }
    return g;
  }();
  return grid;
}

// Descriptor samples: kGrid x kGrid points of the keypoint's window.
constexpr int kSamples = kGrid * kGrid;
// The padded histogram: (kCells + 2)^2 cells of kBins, the outer ring
// catching the trilinear spill-over.
constexpr int kPaddedSide = kCells + 2;
constexpr int kPaddedBins = kPaddedSide * kPaddedSide * kBins;

// The gradient at every sample of the grid rotated by `angle` and scaled
// to `cell` pixels a cell around (px, py) in Gaussian image g, read at the
// sample's nearest pixel: its magnitude (0 where the sample falls outside
// the image) and its orientation bin relative to `angle`, in [0, kBins).
void SampleGradients(const cv::Mat& g, float px, float py, float cell,
                     float angle, float* mags, float* bins) {
  const float cos_t = std::cos(angle) * cell, sin_t = std::sin(angle) * cell;
  const SampleGrid& grid = Grid();
  const float to_bin = kBins / kTwoPi;
  const int cols = g.cols, rows = g.rows;
  const float cos_a = std::cos(angle), sin_a = std::sin(angle);
  const float* data = g.ptr<float>(0);
  const ptrdiff_t stride = static_cast<ptrdiff_t>(g.step1());
  int k = 0;
#if defined(__SSE2__)
  {
    const __m128 vpx = _mm_set1_ps(px), vpy = _mm_set1_ps(py);
    const __m128 vc = _mm_set1_ps(cos_t), vs = _mm_set1_ps(sin_t);
    const __m128 ca = _mm_set1_ps(cos_a), sa = _mm_set1_ps(sin_a);
    const __m128 lo = _mm_set1_ps(0.5f), one = _mm_set1_ps(1.0f);
    const __m128 hx = _mm_set1_ps(cols - 1.5f), hy = _mm_set1_ps(rows - 1.5f);
    const __m128 vbin = _mm_set1_ps(to_bin);
    for (; k + 4 <= kSamples; k += 4) {
      const __m128 x = _mm_loadu_ps(grid.x + k), y = _mm_loadu_ps(grid.y + k);
      const __m128 ix =
          _mm_add_ps(vpx, _mm_sub_ps(_mm_mul_ps(vc, x), _mm_mul_ps(vs, y)));
      const __m128 iy =
          _mm_add_ps(vpy, _mm_add_ps(_mm_mul_ps(vs, x), _mm_mul_ps(vc, y)));
      const __m128 valid =
          _mm_and_ps(_mm_and_ps(_mm_cmpge_ps(ix, lo), _mm_cmpge_ps(iy, lo)),
                     _mm_and_ps(_mm_cmplt_ps(ix, hx), _mm_cmplt_ps(iy, hy)));
      // Outside samples read pixel (1, 1) and are masked out below.
      const __m128 sx =
          _mm_or_ps(_mm_and_ps(valid, ix), _mm_andnot_ps(valid, one));
      const __m128 sy =
          _mm_or_ps(_mm_and_ps(valid, iy), _mm_andnot_ps(valid, one));
      alignas(16) int cs[4], rs[4];
      _mm_store_si128(reinterpret_cast<__m128i*>(cs),
                      _mm_cvttps_epi32(_mm_add_ps(sx, lo)));
      _mm_store_si128(reinterpret_cast<__m128i*>(rs),
                      _mm_cvttps_epi32(_mm_add_ps(sy, lo)));
      alignas(16) float gxs[4], gys[4];
      for (int n = 0; n < 4; ++n) {
        const float* q = data + rs[n] * stride + cs[n];
        gxs[n] = q[1] - q[-1];
        gys[n] = q[stride] - q[-stride];
      }
      const __m128 gx = _mm_load_ps(gxs), gy = _mm_load_ps(gys);
      const __m128 m =
          _mm_sqrt_ps(_mm_add_ps(_mm_mul_ps(gx, gx), _mm_mul_ps(gy, gy)));
      // The gradient in the keypoint's frame: its angle there is the angle
      // relative to the keypoint's orientation.
      const __m128 rx = _mm_add_ps(_mm_mul_ps(ca, gx), _mm_mul_ps(sa, gy));
      const __m128 ry = _mm_sub_ps(_mm_mul_ps(ca, gy), _mm_mul_ps(sa, gx));
      _mm_store_ps(mags + k, _mm_and_ps(valid, m));
      _mm_store_ps(bins + k, _mm_mul_ps(Atan2x4(ry, rx), vbin));
    }
  }
#endif
  for (; k < kSamples; ++k) {
    // Keypoint frame to image: rotate by the orientation, scale by a cell.
    const float ix = px + cos_t * grid.x[k] - sin_t * grid.y[k];
    const float iy = py + sin_t * grid.x[k] + cos_t * grid.y[k];
    if (!(ix >= 0.5f && iy >= 0.5f && ix < cols - 1.5f && iy < rows - 1.5f)) {
      mags[k] = 0;
      bins[k] = 0;
      continue;
    }
    const float* q = data + static_cast<int>(iy + 0.5f) * stride +
                     static_cast<int>(ix + 0.5f);
    const float gx = q[1] - q[-1], gy = q[stride] - q[-stride];
    mags[k] = std::sqrt(gx * gx + gy * gy);
    bins[k] = Atan2(cos_a * gy - sin_a * gx, cos_a * gx + sin_a * gy) * to_bin;
  }
}

// Distributes each sample's magnitude over its four spatial cells and two
// orientation bins (trilinear interpolation) into the padded histogram.
void AccumulateHistogram(const float* mags, const float* bins, float* hist) {
  const SampleGrid& grid = Grid();
  for (int k = 0; k < kSamples; ++k) {
    const float m = mags[k];
    if (!(m > 0)) continue;
    const float ob = bins[k];
    int oi = static_cast<int>(ob);
    if (oi >= kBins) oi = kBins - 1;
    const float fo = ob - oi;
    const int o1 = oi + 1 == kBins ? 0 : oi + 1;
    const float w1 = m * fo, w0 = m - w1;
    for (int n = 0; n < 4; ++n) {
      float* h = hist + grid.cell[k][n] * kBins;
      const float w = grid.weight[k][n];
      h[oi] += w * w0;
      h[o1] += w * w1;
    }
  }
}

// The inner kCells x kCells cells of the padded histogram into `out`,
// clipped at kDescriptorClip of the norm, renormalized to
// kDescriptorScale, rounded and clamped to [0, 255].
void NormalizeDescriptor(const float* hist, float* out) {
  for (int i = 0; i < kCells; ++i) {
    for (int j = 0; j < kCells; ++j) {
      const float* h = hist + ((i + 1) * kPaddedSide + (j + 1)) * kBins;
      std::copy(h, h + kBins, out + (i * kCells + j) * kBins);
    }
  }
  double norm2 = 0;
  for (int i = 0; i < 128; ++i) norm2 += double(out[i]) * out[i];
  const float clip = kDescriptorClip * static_cast<float>(std::sqrt(norm2));
  norm2 = 0;
  for (int i = 0; i < 128; ++i) {
    out[i] = std::min(out[i], clip);
    norm2 += double(out[i]) * out[i];
  }
  const float scale512 =
      norm2 > 0 ? kDescriptorScale / static_cast<float>(std::sqrt(norm2)) : 0;
  for (int i = 0; i < 128; ++i) {
    out[i] = std::min(
        255.0f, static_cast<float>(static_cast<int>(out[i] * scale512 + 0.5f)));
  }
}

// The 4x4x8 descriptor (Lowe section 6): gradient magnitudes weighted by a
// Gaussian of half the descriptor width, distributed by trilinear
// interpolation over cells and orientation bins relative to the keypoint's
// orientation, clipped at 0.2 and renormalized. The gradients are read at
// a fixed grid of kGrid^2 points rotated and scaled with the keypoint (the
// nearest pixel of each) instead of at every pixel of the window: the same
// descriptor for a fraction of the work at every scale.
void Describe(const Octave& oct, const Extremum& e, float scale, float angle,
              float* out) {
  // First the gradient at every sample, then its trilinear distribution.
  alignas(16) float mags[kSamples];
  alignas(16) float bins[kSamples];
  SampleGradients(oct.gauss[e.layer], e.col + e.dx, e.row + e.dy,
                  kCellWidth * scale, angle, mags, bins);
  float hist[kPaddedBins] = {};
  AccumulateHistogram(mags, bins, hist);
  NormalizeDescriptor(hist, out);
}

// Asks for the cache lines of an extremum's descriptor window.
void Prefetch(const Octave& oct, const Extremum& e, int layers, double sigma) {
#if defined(__SSE2__)
  const cv::Mat& g = oct.gauss[e.layer];
  const float scale =
      static_cast<float>(sigma * std::pow(2.0, (e.layer + e.ds) / layers));
  const int radius =
      static_cast<int>(kCellWidth * scale * (kCells + 1) * 0.5f * 1.4143f + 1);
  const int c0 = std::max(0, e.col - radius);
  const int c1 = std::min(g.cols - 1, e.col + radius);
  const int r0 = std::max(0, e.row - radius);
  const int r1 = std::min(g.rows - 1, e.row + radius);
  for (int r = r0; r <= r1; ++r) {
    const char* row = reinterpret_cast<const char*>(g.ptr<float>(r));
    for (int c = c0; c <= c1 + 15; c += 16) {
      _mm_prefetch(row + 4 * std::min(c, c1), _MM_HINT_T0);
    }
  }
#else
  (void)oct, (void)e, (void)layers, (void)sigma;
#endif
}

}  // namespace

namespace sift_internal {

float FastAtan2(float y, float x) { return Atan2(y, x); }

void ParallelGaussianBlur(const cv::Mat& src, cv::Mat& dst, double sigma) {
  CV_Assert(src.type() == CV_32F && src.data != dst.data);
  dst.create(src.size(), CV_32F);
  // Truncated at 3 sigma (OpenCV's default for float images is 4: 0.27%
  // of the weight for a quarter of the time).
  const int ksize = cvRound(sigma * kKernelRadius * 2 + 1) | 1;
  const cv::Mat kernel = cv::getGaussianKernel(ksize, sigma, CV_32F);
  // A stripe of src is a region of interest: the filter reads the rows
  // around it from the whole image, so stripes agree with one call.
  ForRows(src.rows, Threads(), [&](int r0, int r1) {
    cv::Mat out = dst.rowRange(r0, r1);
    cv::sepFilter2D(src.rowRange(r0, r1), out, CV_32F, kernel, kernel,
                    cv::Point(-1, -1), 0, cv::BORDER_REFLECT_101);
  });
}

}  // namespace sift_internal

namespace {

// The pyramid's base image and how it maps to the input.
struct BaseGeometry {
  double fx = 1, fy = 1;  // Input pixels per base pixel, in x and in y.
  double first_blur = 0;  // The blur that takes the base to options.sigma.
};

// The first octave's size: twice the input for first_octave < 0, else the
// input divided by 2^first_octave.
cv::Size BaseSize(const cv::Mat& gray, const FeatureOptions& options) {
  const double f = std::pow(2.0, options.first_octave);
  return options.first_octave < 0
             ? cv::Size(2 * gray.cols, 2 * gray.rows)
             : cv::Size(std::max(1, cvRound(gray.cols / f)),
                        std::max(1, cvRound(gray.rows / f)));
}

// The input as float in [0, 1], resampled to the base size in ws->base:
// input pixel u maps to base pixel (u + 0.5) / f - 0.5.
BaseGeometry MakeBase(const cv::Mat& gray, const FeatureOptions& options,
                      const cv::Size& base_size, Workspace* ws) {
  const double f = std::pow(2.0, options.first_octave);
  // The input and the base are allocated by OpenCV at their size: a kept
  // buffer of the largest input seen (a huge photo whose base is small)
  // would be held for good.
  gray.convertTo(ws->input, CV_32F, 1.0 / 255.0);
  if (options.first_octave < 0) {
    cv::resize(ws->input, ws->base, base_size, 0, 0, cv::INTER_LINEAR);
  } else if (options.first_octave > 0) {
    cv::resize(ws->input, ws->base, base_size, 0, 0, cv::INTER_AREA);
  } else {
    ws->input.copyTo(ws->base);
  }
  BaseGeometry geometry;
  const double input_blur = kInputBlur / f;
  geometry.first_blur = std::sqrt(
      std::max(options.sigma * options.sigma - input_blur * input_blur, 0.01));
  geometry.fx = static_cast<double>(gray.cols) / ws->base.cols;
  geometry.fy = static_cast<double>(gray.rows) / ws->base.rows;
  return geometry;
}

// Incremental blurs from one Gaussian image of an octave to the next
// (entry 0 unused).
std::vector<double> BlurSteps(const FeatureOptions& options) {
  const int levels = options.num_octave_layers + 3;
  std::vector<double> step(levels, 0.0);
  const double k = std::pow(2.0, 1.0 / options.num_octave_layers);
  for (int i = 1; i < levels; ++i) {
    const double prev = options.sigma * std::pow(k, i - 1);
    step[i] = std::sqrt(prev * k * prev * k - prev * prev);
  }
  return step;
}

// Octaves of a base of this size: halved (rounding up) while the smaller
// side is at least kMinOctaveSide.
int CountOctaves(int rows, int cols) {
  int count = 0;
  for (; std::min(rows, cols) >= kMinOctaveSide;
       rows = (rows + 1) / 2, cols = (cols + 1) / 2) {
    ++count;
  }
  return count;
}

// Gaussian images 1.. of an octave from its image 0.
void BlurOctave(const std::vector<double>& steps, int rows, int cols,
                Octave* oct) {
  std::vector<cv::Mat>& g = oct->gauss;
  for (size_t i = 1; i < steps.size(); ++i) {
    Allocate(&oct->gauss_storage[i], &g[i], rows, cols);
    sift_internal::ParallelGaussianBlur(g[i - 1], g[i], steps[i]);
  }
}

// The octave's differences of Gaussians, as views of the workspace's
// full-size DoG buffers.
std::vector<cv::Mat> DifferenceOfGaussians(const Octave& oct, int rows,
                                           int cols, Workspace* ws) {
  const std::vector<cv::Mat>& g = oct.gauss;
  const int num_dog = static_cast<int>(g.size()) - 1;
  std::vector<cv::Mat> dog(num_dog);
  for (int i = 0; i < num_dog; ++i) {
    dog[i] = cv::Mat(rows, cols, CV_32F, ws->dog[i].data);
  }
  ForRows(rows, Threads() * 2, [&](int r0, int r1) {
    for (int i = 0; i < num_dog; ++i) {
      cv::Mat d = dog[i].rowRange(r0, r1);
      cv::subtract(g[i + 1].rowRange(r0, r1), g[i].rowRange(r0, r1), d);
    }
  });
  return dog;
}

// The refined extrema of one row of one DoG layer, appended to `found` in
// column order. Candidates are the samples above the threshold; with SSE2,
// four at a time, those also not below (above) their four nearest
// neighbours in the layer, which IsExtremum would reject anyway.
void ScanRow(const std::vector<cv::Mat>& dog, const FeatureOptions& options,
             int octave, int layer, int r, float threshold,
             std::vector<Extremum>* found) {
  const int cols = dog[layer].cols;
  const float* row = dog[layer].ptr<float>(r);
  auto consider = [&](int c) {
    if (!IsExtremum(dog, layer, r, c, threshold)) return;
    Extremum e;
    e.octave = octave;
    e.layer = layer;
    e.row = r;
    e.col = c;
    if (Refine(dog, options, &e)) found->push_back(e);
  };
  int c = kBorder;
  const int end = cols - kBorder;
#if defined(__SSE2__)
  const float* up = dog[layer].ptr<float>(r - 1);
  const float* down = dog[layer].ptr<float>(r + 1);
  const __m128 thr = _mm_set1_ps(threshold);
  const __m128 neg_thr = _mm_set1_ps(-threshold);
  for (; c + 4 <= end; c += 4) {
    const __m128 v = _mm_loadu_ps(row + c);
    const __m128 l = _mm_loadu_ps(row + c - 1);
    const __m128 rt = _mm_loadu_ps(row + c + 1);
    const __m128 u = _mm_loadu_ps(up + c);
    const __m128 d = _mm_loadu_ps(down + c);
    const __m128 hi = _mm_and_ps(
        _mm_and_ps(_mm_cmpgt_ps(v, thr), _mm_cmpge_ps(v, l)),
        _mm_and_ps(_mm_and_ps(_mm_cmpge_ps(v, rt), _mm_cmpge_ps(v, u)),
                   _mm_cmpge_ps(v, d)));
    const __m128 lo = _mm_and_ps(
        _mm_and_ps(_mm_cmplt_ps(v, neg_thr), _mm_cmple_ps(v, l)),
        _mm_and_ps(_mm_and_ps(_mm_cmple_ps(v, rt), _mm_cmple_ps(v, u)),
                   _mm_cmple_ps(v, d)));
    int bits = _mm_movemask_ps(_mm_or_ps(hi, lo));
    while (bits != 0) {
      const int lane = __builtin_ctz(static_cast<unsigned>(bits));
      consider(c + lane);
      bits &= bits - 1;
    }
  }
#endif
  for (; c < end; ++c) {
    if (std::abs(row[c]) > threshold) consider(c);
  }
}

// The refined extrema of one octave (Lowe section 4), found per row stripe
// on the worker threads and concatenated in stripe order, so that the
// order does not depend on the threads.
std::vector<Extremum> FindExtrema(const std::vector<cv::Mat>& dog,
                                  const FeatureOptions& options, int octave) {
  const int layers = options.num_octave_layers;
  const float threshold =
      static_cast<float>(0.5 * options.contrast_threshold / layers);
  const int inner = dog[0].rows - 2 * kBorder;
  const int chunks = std::min(inner, Threads() * 8);
  std::vector<std::vector<Extremum>> found(chunks);
  cv::parallel_for_(cv::Range(0, chunks), [&](const cv::Range& range) {
    for (int n = range.start; n < range.end; ++n) {
      const int r0 = kBorder + static_cast<int>(int64_t(inner) * n / chunks);
      const int r1 =
          kBorder + static_cast<int>(int64_t(inner) * (n + 1) / chunks);
      for (int layer = 1; layer <= layers; ++layer) {
        for (int r = r0; r < r1; ++r) {
          ScanRow(dog, options, octave, layer, r, threshold, &found[n]);
        }
      }
    }
  });
  std::vector<Extremum> extrema;
  for (auto& f_n : found) extrema.insert(extrema.end(), f_n.begin(), f_n.end());
  return extrema;
}

// The next octave's image 0: every second pixel of `src` (the image with
// twice the octave's base blur).
void Downsample(const cv::Mat& src, cv::Mat* storage, cv::Mat* next) {
  Allocate(storage, next, (src.rows + 1) / 2, (src.cols + 1) / 2);
  for (int r = 0; r < next->rows; ++r) {
    const float* s_row = src.ptr<float>(2 * r);
    float* d = next->ptr<float>(r);
    for (int c = 0; c < next->cols; ++c) d[c] = s_row[2 * c];
  }
}

// The pyramid's first `num_octaves` octaves (all when larger) in
// ws->octaves, from ws->base, and the refined extrema of each, in octave
// order.
std::vector<Extremum> BuildPyramidAndFindExtrema(const FeatureOptions& options,
                                                 double first_blur,
                                                 int num_octaves,
                                                 Workspace* ws) {
  const int layers = options.num_octave_layers;
  const int levels = layers + 3;
  const cv::Mat& base = ws->base;
  ws->dog.resize(levels - 1);
  ws->dog_storage.resize(levels - 1);
  for (int i = 0; i < levels - 1; ++i)
    Allocate(&ws->dog_storage[i], &ws->dog[i], base.rows, base.cols);
  const std::vector<double> steps = BlurSteps(options);
  const int total_octaves =
      std::min(num_octaves, CountOctaves(base.rows, base.cols));
  if (static_cast<int>(ws->octaves.size()) < total_octaves) {
    ws->octaves.resize(total_octaves);
  }
  Octave& first = ws->octaves[0];
  first.gauss.resize(levels);
  first.gauss_storage.resize(levels);
  Allocate(&first.gauss_storage[0], &first.gauss[0], base.rows, base.cols);
  sift_internal::ParallelGaussianBlur(base, first.gauss[0], first_blur);

  std::vector<Extremum> extrema;
  int octave = 0;
  for (int rows = base.rows, cols = base.cols; octave < total_octaves;
       rows = (rows + 1) / 2, cols = (cols + 1) / 2, ++octave) {
    Octave& oct = ws->octaves[octave];
    oct.level = octave;
    BlurOctave(steps, rows, cols, &oct);
    const std::vector<cv::Mat> dog = DifferenceOfGaussians(oct, rows, cols, ws);
    const std::vector<Extremum> found = FindExtrema(dog, options, octave);
    extrema.insert(extrema.end(), found.begin(), found.end());
    if (octave + 1 < total_octaves) {
      Octave& next = ws->octaves[octave + 1];
      next.gauss.resize(levels);
      next.gauss_storage.resize(levels);
      Downsample(oct.gauss[layers], &next.gauss_storage[0], &next.gauss[0]);
    }
  }
  return extrema;
}

// Sorts the extrema by octave, layer and position and drops duplicates:
// several samples can converge to one extremum.
void SortAndDeduplicate(std::vector<Extremum>* extrema) {
  auto same = [](const Extremum& a, const Extremum& b) {
    return std::tie(a.octave, a.layer, a.row, a.col) ==
           std::tie(b.octave, b.layer, b.row, b.col);
  };
  std::sort(extrema->begin(), extrema->end(),
            [](const Extremum& a, const Extremum& b) {
              return std::tie(a.octave, a.layer, a.row, a.col) <
                     std::tie(b.octave, b.layer, b.row, b.col);
            });
  extrema->erase(std::unique(extrema->begin(), extrema->end(), same),
                 extrema->end());
}

// The extremum's Gaussian sigma in its octave's pixels.
float OctaveScale(const Extremum& e, const FeatureOptions& options) {
  const int layers = options.num_octave_layers;
  return static_cast<float>(options.sigma *
                            std::pow(2.0, (e.layer + e.ds) / layers));
}

// The extremum in input-image coordinates (no orientation yet).
Keypoint ToInput(const Extremum& e, const FeatureOptions& options,
                 const BaseGeometry& geometry) {
  const int layers = options.num_octave_layers;
  const double fx = geometry.fx, fy = geometry.fy;
  const double step = std::pow(2.0, e.octave);
  Keypoint k;
  k.x = static_cast<float>(((e.col + e.dx) * step + 0.5) * fx - 0.5);
  k.y = static_cast<float>(((e.row + e.dy) * step + 0.5) * fy - 0.5);
  k.scale = static_cast<float>(options.sigma *
                               std::pow(2.0, (e.layer + e.ds) / layers) * step *
                               0.5 * (fx + fy));
  k.response = e.response;
  return k;
}

// Keeps the extrema whose nearest input pixel is inside the mask.
void ApplyMask(const cv::Mat& mask, const FeatureOptions& options,
               const BaseGeometry& geometry, std::vector<Extremum>* extrema) {
  std::vector<Extremum> kept;
  for (const Extremum& e : *extrema) {
    const Keypoint k = ToInput(e, options, geometry);
    const int x = static_cast<int>(std::lround(k.x));
    const int y = static_cast<int>(std::lround(k.y));
    if (x >= 0 && y >= 0 && x < mask.cols && y < mask.rows &&
        mask.at<uint8_t>(y, x) != 0) {
      kept.push_back(e);
    }
  }
  extrema->swap(kept);
}

// One keypoint per orientation peak of each extremum (Lowe section 5), in
// the extrema's order.
std::vector<Oriented> OrientAll(const std::vector<Extremum>& extrema,
                                const std::vector<Octave>& pyramid,
                                const FeatureOptions& options,
                                const BaseGeometry& geometry) {
  const int n = static_cast<int>(extrema.size());
  std::vector<std::vector<Oriented>> per(n);
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
    std::vector<float> angles;
    OrientationScratch scratch;
    for (int i = range.start; i < range.end; ++i) {
      const Extremum& e = extrema[i];
      Orientations(pyramid[e.octave], e, OctaveScale(e, options), &scratch,
                   &angles);
      for (float a : angles) {
        Oriented o;
        o.e = e;
        o.angle = a;
        o.out = ToInput(e, options, geometry);
        o.out.orientation = a;
        per[i].push_back(o);
      }
    }
  });
  std::vector<Oriented> all;
  for (auto& p : per) all.insert(all.end(), p.begin(), p.end());
  return all;
}

// Indices into `all` of at most max_keep keypoints, by decreasing response,
// ties broken by position, scale and orientation.
std::vector<int> StrongestFirst(const std::vector<Oriented>& all,
                                size_t max_keep) {
  std::vector<int> order(all.size());
  std::iota(order.begin(), order.end(), 0);
  auto key = [&](int i) {
    const Keypoint& k = all[i].out;
    return std::make_tuple(-k.response, k.y, k.x, k.scale, k.orientation);
  };
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return key(a) < key(b); });
  if (order.size() > max_keep) order.resize(max_keep);
  return order;
}

// The keypoints all[order[i]] and their descriptors, into result entry i.
void DescribeKept(const std::vector<Oriented>& all,
                  const std::vector<int>& order,
                  const std::vector<Octave>& pyramid,
                  const FeatureOptions& options, NativeSiftResult* result) {
  result->keypoints.resize(order.size());
  result->descriptors.resize(order.size());
  // Described in scale-space order, so that neighbours share the cache.
  std::vector<int> walk(order.size());
  std::iota(walk.begin(), walk.end(), 0);
  std::sort(walk.begin(), walk.end(), [&](int a, int b) {
    const Extremum& x = all[order[a]].e;
    const Extremum& y = all[order[b]].e;
    return std::tie(x.octave, x.layer, x.row, x.col, a) <
           std::tie(y.octave, y.layer, y.row, y.col, b);
  });
  const int layers = options.num_octave_layers;
  cv::parallel_for_(
      cv::Range(0, static_cast<int>(order.size())),
      [&](const cv::Range& range) {
        for (int w = range.start; w < range.end; ++w) {
          if (w + 1 < range.end) {
            const Oriented& ahead = all[order[walk[w + 1]]];
            Prefetch(pyramid[ahead.e.octave], ahead.e, layers, options.sigma);
          }
          const int i = walk[w];
          const Oriented& o = all[order[i]];
          result->keypoints[i] = o.out;
          Describe(pyramid[o.e.octave], o.e, OctaveScale(o.e, options), o.angle,
                   result->descriptors[i].data());
        }
      });
}

}  // namespace

NativeSiftResult ExtractNativeSift(const cv::Mat& gray, const cv::Mat& mask,
                                   const FeatureOptions& options,
                                   size_t max_keep, int last_octave) {
  CV_Assert(gray.type() == CV_8UC1);
  CV_Assert(mask.empty() ||
            (mask.type() == CV_8UC1 && mask.size() == gray.size()));
  NativeSiftResult result;
  const cv::Size base_size = BaseSize(gray, options);
  if (last_octave < options.first_octave ||
      std::min(base_size.width, base_size.height) < kMinOctaveSide) {
    return result;
  }
  thread_local Workspace kept;
  Workspace local;
  const bool keep = int64_t(base_size.area()) <= kKeepWorkspacePixels;
  Workspace& ws = keep ? kept : local;
  const BaseGeometry geometry = MakeBase(gray, options, base_size, &ws);

  const int num_octaves = last_octave == std::numeric_limits<int>::max()
                              ? last_octave
                              : last_octave - options.first_octave + 1;
  std::vector<Extremum> extrema = BuildPyramidAndFindExtrema(
      options, geometry.first_blur, num_octaves, &ws);
  SortAndDeduplicate(&extrema);
  if (!mask.empty()) ApplyMask(mask, options, geometry, &extrema);
  const std::vector<Oriented> all =
      OrientAll(extrema, ws.octaves, options, geometry);
  DescribeKept(all, StrongestFirst(all, max_keep), ws.octaves, options,
               &result);
  return result;
}

}  // namespace scm
