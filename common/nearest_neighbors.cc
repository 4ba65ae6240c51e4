#include "common/nearest_neighbors.h"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <opencv2/core.hpp>
#include <opencv2/flann.hpp>

namespace scm {
namespace {

cv::Mat ToFloat(const DescriptorMatrix& d) {
  cv::Mat u8(static_cast<int>(d.rows()), 128, CV_8U,
             const_cast<uint8_t*>(d.data()));
  cv::Mat f;
  u8.convertTo(f, CV_32F);
  return f;
}

// An empty two-best record, then row j at squared distance d offered to it.
NearestTwo NoneYet() {
  NearestTwo t;
  t.first_d2 = t.second_d2 = std::numeric_limits<float>::max();
  return t;
}

void Offer(NearestTwo* t, float d, int j) {
  if (d < t->first_d2) {
    t->second_d2 = t->first_d2;
    t->second = t->first;
    t->first_d2 = d;
    t->first = j;
  } else if (d < t->second_d2) {
    t->second_d2 = d;
    t->second = j;
  }
}

// Squared Euclidean distance of two uint8 descriptors, exactly (the sum
// fits a float's 24-bit mantissa).
float SquaredDistance(const uint8_t* a, const uint8_t* b) {
#if defined(__SSE2__)
  const __m128i zero = _mm_setzero_si128();
  __m128i acc = _mm_setzero_si128();
  for (int i = 0; i < 128; i += 16) {
    const __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + i));
    const __m128i y = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + i));
    const __m128i lo =
        _mm_sub_epi16(_mm_unpacklo_epi8(x, zero), _mm_unpacklo_epi8(y, zero));
    const __m128i hi =
        _mm_sub_epi16(_mm_unpackhi_epi8(x, zero), _mm_unpackhi_epi8(y, zero));
    acc = _mm_add_epi32(acc, _mm_madd_epi16(lo, lo));
    acc = _mm_add_epi32(acc, _mm_madd_epi16(hi, hi));
  }
  alignas(16) int32_t parts[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(parts), acc);
  return static_cast<float>(parts[0] + parts[1] + parts[2] + parts[3]);
#else
  int32_t sum = 0;
  for (int i = 0; i < 128; ++i) {
    const int32_t d = int32_t(a[i]) - int32_t(b[i]);
    sum += d * d;
  }
  return static_cast<float>(sum);
#endif
}

// Inserts (d, j) into the k best (ascending) unless d is no better than
// the k-th; returns the k-th best after it (the bar the next row must pass).
inline float Insert(std::pair<float, int>* cand, int k, float d, int j) {
  if (d >= cand[k - 1].first) return cand[k - 1].first;
  int a = k - 1;
  while (a > 0 && cand[a - 1].first > d) {
    cand[a] = cand[a - 1];
    --a;
  }
  cand[a] = {d, j};
  return cand[k - 1].first;
}

void FillNone(std::pair<float, int>* cand, int k) {
  std::fill(cand, cand + k,
            std::make_pair(std::numeric_limits<float>::max(), -1));
}

// The k nearest rows in the principal subspace for one query, without
// AVX2, by |q - x|^2 minus |q|^2 (the same for every row). row: the query's
// products with the rows' components; norms: the rows' squared norms.
// cand: k entries, filled.
void PcaCandidates(const float* row, const float* norms, int rows, int k,
                   std::pair<float, int>* cand) {
  FillNone(cand, k);
  float worst = std::numeric_limits<float>::max();  // The k-th best so far.
  int col = 0;
#if defined(__SSE2__)
  // Four at a time; only those below the current k-th best go on to
  // Insert(), which repeats the test exactly.
  const __m128 twos = _mm_set1_ps(2.0f);
  for (; col + 4 <= rows; col += 4) {
    const __m128 d = _mm_sub_ps(_mm_loadu_ps(norms + col),
                                _mm_mul_ps(twos, _mm_loadu_ps(row + col)));
    int bits = _mm_movemask_ps(_mm_cmplt_ps(d, _mm_set1_ps(worst)));
    while (bits != 0) {
      const int j = col + __builtin_ctz(static_cast<unsigned>(bits));
      worst = Insert(cand, k, norms[j] - 2 * row[j], j);
      bits &= bits - 1;
    }
  }
#endif
  for (; col < rows; ++col) {
    worst = Insert(cand, k, norms[col] - 2 * row[col], col);
  }
}

// The two nearest of k candidates (j < 0: none) by their exact distance
// to the query.
NearestTwo RerankCandidates(const uint8_t* query,
                            const std::pair<float, int>* cand, int k,
                            const DescriptorMatrix& rows) {
  NearestTwo two = NoneYet();
  for (int c = 0; c < k; ++c) {
    const int j = cand[c].second;
    if (j < 0) continue;
    Offer(&two, SquaredDistance(query, rows.row(j).data()), j);
  }
  return two;
}

// Each indexed row's nearest query over the exact method's blocks (-1 for
// none), merged in block order so that ties do not depend on the threads.
void MergeNearestQueries(
    const std::vector<std::vector<std::pair<float, int>>>& block_best, int rows,
    std::vector<int>* nearest_query) {
  std::vector<float> best_d(rows, std::numeric_limits<float>::max());
  for (const auto& block : block_best) {
    for (int j = 0; j < rows; ++j) {
      if (block[j].first < best_d[j]) {
        best_d[j] = block[j].first;
        (*nearest_query)[j] = block[j].second;
      }
    }
  }
}

// Offers the rows of the 8-row blocks [b0, b1) (each dims x 8 floats,
// component-major; norms: the rows' squared norms, +inf for padding) to the
// k candidates of each of n queries, by |q - x|^2 minus |q|^2 (the same
// for every row); a candidate's index is its slot, block * 8 + lane. The
// candidates are kept across calls (filled before the first).
void OfferBlocks(const float* const* q, std::pair<float, int>* const* cand,
                 int n, int dims, const float* blocked, const float* norms,
                 int b0, int b1, int k) {
  for (int t = 0; t < n; ++t) {
    std::pair<float, int>* c = cand[t];
    for (int b = b0; b < b1; ++b) {
      const float* blk = blocked + static_cast<size_t>(b) * dims * 8;
      float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
      for (int d = 0; d < dims; ++d)
        for (int lane = 0; lane < 8; ++lane)
          acc[lane] += q[t][d] * blk[d * 8 + lane];
      for (int lane = 0; lane < 8; ++lane) {
        const float dv = norms[b * 8 + lane] - 2.0f * acc[lane];
        if (dv < c[k - 1].first) Insert(c, k, dv, b * 8 + lane);
      }
    }
  }
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define SCM_PCA_AVX2 1
// OfferBlocks with 8-wide fused multiply-adds, four queries at a time
// (chosen at run time where the processor has them; k <= 64).
__attribute__((target("avx2,fma"))) void OfferBlocksAvx2(
    const float* const* queries, std::pair<float, int>* const* cand, int n,
    int dims, const float* blocked, const float* norms, int b0, int b1, int k) {
  std::pair<float, int> scratch[4][64];
  for (int i0 = 0; i0 < n; i0 += 4) {
    const float* q[4];
    std::pair<float, int>* c[4];
    for (int t = 0; t < 4; ++t) {
      q[t] = queries[std::min(i0 + t, n - 1)];
      if (i0 + t < n) {
        c[t] = cand[i0 + t];
      } else {
        c[t] = scratch[t];
        FillNone(c[t], k);
      }
    }
    const __m256 two = _mm256_set1_ps(2.0f);
    for (int b = b0; b < b1; ++b) {
      const float* blk = blocked + static_cast<size_t>(b) * dims * 8;
      __m256 a0 = _mm256_setzero_ps(), a1 = a0, a2 = a0, a3 = a0;
      for (int d = 0; d < dims; ++d) {
        const __m256 v = _mm256_loadu_ps(blk + d * 8);
        a0 = _mm256_fmadd_ps(_mm256_set1_ps(q[0][d]), v, a0);
        a1 = _mm256_fmadd_ps(_mm256_set1_ps(q[1][d]), v, a1);
        a2 = _mm256_fmadd_ps(_mm256_set1_ps(q[2][d]), v, a2);
        a3 = _mm256_fmadd_ps(_mm256_set1_ps(q[3][d]), v, a3);
      }
      const __m256 nb = _mm256_loadu_ps(norms + b * 8);
      const __m256 acc[4] = {a0, a1, a2, a3};
      for (int t = 0; t < 4; ++t) {
        const __m256 dv = _mm256_sub_ps(nb, _mm256_mul_ps(two, acc[t]));
        int bits = _mm256_movemask_ps(
            _mm256_cmp_ps(dv, _mm256_set1_ps(c[t][k - 1].first), _CMP_LT_OQ));
        if (bits == 0) continue;
        alignas(32) float ds[8];
        _mm256_store_ps(ds, dv);
        while (bits != 0) {
          const int lane = __builtin_ctz(static_cast<unsigned>(bits));
          Insert(c[t], k, ds[lane], b * 8 + lane);
          bits &= bits - 1;
        }
      }
    }
  }
}

// The k nearest rows in the principal subspace for n queries (pq: n x
// dims, row-major; cand: n x k, filled) over all num_blocks blocks.
void PcaCandidatesAvx2(const float* pq, int n, int dims, const float* blocked,
                       const float* norms, int num_blocks, int k,
                       std::pair<float, int>* cand) {
  std::vector<const float*> q(static_cast<size_t>(n));
  std::vector<std::pair<float, int>*> c(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    q[i] = pq + static_cast<size_t>(i) * dims;
    c[i] = cand + static_cast<size_t>(i) * k;
    FillNone(c[i], k);
  }
  OfferBlocksAvx2(q.data(), c.data(), n, dims, blocked, norms, 0, num_blocks,
                  k);
}

bool HaveAvx2() {
  static const bool have =
      __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return have;
}
#endif

}  // namespace

struct NearestNeighborIndex::Kd {
  cv::Mat data;
  std::unique_ptr<cv::flann::Index> index;
};

// The inverted file: list l's rows lie in the 8-row blocks
// [block_begin[l], block_begin[l + 1]), their principal components
// component-major within a block (dims x 8 floats, as the PCA search's
// blocks), slot_rows naming each slot's row (-1: padding, whose norm is
// +inf, so that it is never a candidate).
struct NearestNeighborIndex::Ivf {
  using RowMatrix =
      Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  RowMatrix centres;  // lists x dims.
  Eigen::VectorXf centre_norms;
  std::vector<int> block_begin;
  std::vector<float> blocked;  // blocks x dims x 8.
  std::vector<float> norms;    // blocks x 8.
  std::vector<int> slot_rows;  // blocks x 8.
  int probes = 8;
};

namespace {

// Each row's nearest centre (squared distance by |c|^2 - 2 x.c), in
// blocks so that the products stay small.
std::vector<int> NearestCentres(const Eigen::MatrixXf& points,
                                const Eigen::MatrixXf& centres) {
  const Eigen::VectorXf cn = centres.rowwise().squaredNorm();
  std::vector<int> nearest(static_cast<size_t>(points.rows()));
  constexpr Eigen::Index kBlock = 2048;
  const int blocks = static_cast<int>((points.rows() + kBlock - 1) / kBlock);
  cv::parallel_for_(cv::Range(0, blocks), [&](const cv::Range& range) {
    for (int b = range.start; b < range.end; ++b) {
      const Eigen::Index start = b * kBlock;
      const Eigen::Index n = std::min(kBlock, points.rows() - start);
      const Eigen::MatrixXf d =
          (-2.0f * (centres * points.middleRows(start, n).transpose()))
              .colwise() +
          cn;  // centres x n.
      for (Eigen::Index i = 0; i < n; ++i) {
        Eigen::Index best = 0;
        d.col(i).minCoeff(&best);
        nearest[static_cast<size_t>(start + i)] = static_cast<int>(best);
      }
    }
  });
  return nearest;
}

// k-means (Lloyd, six rounds) of a seeded sample of the rows (16 per
// centre);
// an emptied centre restarts at a random sample row.
Eigen::MatrixXf KMeansCentres(const Eigen::MatrixXf& points, int k,
                              unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<int> order(static_cast<size_t>(points.rows()));
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  const int sample_size =
      static_cast<int>(std::min<Eigen::Index>(points.rows(), 16LL * k));
  Eigen::MatrixXf sample(sample_size, points.cols());
  for (int i = 0; i < sample_size; ++i) sample.row(i) = points.row(order[i]);
  Eigen::MatrixXf centres = sample.topRows(k);
  std::uniform_int_distribution<int> any(0, sample_size - 1);
  for (int round = 0; round < 6; ++round) {
    const std::vector<int> nearest = NearestCentres(sample, centres);
    Eigen::MatrixXf sum = Eigen::MatrixXf::Zero(k, points.cols());
    std::vector<int> count(static_cast<size_t>(k), 0);
    for (int i = 0; i < sample_size; ++i) {
      sum.row(nearest[i]) += sample.row(i);
      ++count[nearest[i]];
    }
    for (int c = 0; c < k; ++c)
      centres.row(c) = count[c] > 0 ? Eigen::RowVectorXf(sum.row(c) / count[c])
                                    : Eigen::RowVectorXf(sample.row(any(rng)));
  }
  return centres;
}

}  // namespace

NearestNeighborIndex::NearestNeighborIndex(const DescriptorMatrix& descriptors,
                                           Method method, int num_trees,
                                           int num_checks, unsigned seed,
                                           int pca_dims, int pca_candidates,
                                           int ivf_lists, int ivf_probes)
    : rows_(static_cast<int>(descriptors.rows())),
      method_(method),
      num_checks_(num_checks),
      pca_candidates_(pca_candidates) {
  if (num_trees < 1 || num_checks < 1) {
    throw std::invalid_argument(
        "nearest neighbours: num_trees and num_checks must be >= 1");
  }
  if ((method == Method::kPca || method == Method::kIvf) &&
      (pca_dims < 1 || pca_dims > 128 || pca_candidates < 2)) {
    throw std::invalid_argument(
        "nearest neighbours: PCA dimensions must be in [1, 128] and "
        "candidates >= 2");
  }
  if (rows_ < 2) return;
  if (method == Method::kExact) {
    data_ = descriptors.cast<float>();
    norms_ = data_.rowwise().squaredNorm();
    return;
  }
  if (method == Method::kIvf && (ivf_lists < 0 || ivf_probes < 1)) {
    throw std::invalid_argument(
        "nearest neighbours: inverted file lists must be >= 0 and probes "
        ">= 1");
  }
  if (method == Method::kIvf) {
    const Eigen::MatrixXf projected = FitPca(descriptors, pca_dims);
    BuildInvertedFile(
        projected,
        ivf_lists > 0 ? ivf_lists : static_cast<int>(std::sqrt(rows_)),
        ivf_probes, seed);
    return;
  }
  if (method == Method::kPca) {
    pca_data_ = FitPca(descriptors, pca_dims);
    BuildPcaBlocks();
    return;
  }
  kd_ = std::make_unique<Kd>();
  kd_->data = ToFloat(descriptors);
  std::srand(seed);  // FLANN draws split dimensions with std::rand.
  kd_->index = std::make_unique<cv::flann::Index>(
      kd_->data, cv::flann::KDTreeIndexParams(num_trees),
      cvflann::FLANN_DIST_L2);
}

Eigen::MatrixXf NearestNeighborIndex::FitPca(
    const DescriptorMatrix& descriptors, int pca_dims) {
  pca_rows_ = descriptors;
  const Eigen::MatrixXf data = descriptors.cast<float>();
  pca_mean_ = data.colwise().mean();
  const Eigen::MatrixXf centred = data.rowwise() - pca_mean_;
  const Eigen::MatrixXf cov =
      (centred.transpose() * centred) / static_cast<float>(rows_);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXf> eig(cov);
  // Eigenvalues ascend: the last columns are the principal components.
  pca_basis_ = eig.eigenvectors().rightCols(pca_dims);
  pca_candidates_ = std::min(pca_candidates_, rows_);
  return centred * pca_basis_;
}

void NearestNeighborIndex::BuildPcaBlocks() {
  const int dims = static_cast<int>(pca_data_.cols());
  pca_norms_ = pca_data_.rowwise().squaredNorm();
  const int blocks = (rows_ + 7) / 8;
  pca_blocked_.assign(static_cast<size_t>(blocks) * dims * 8, 0.0f);
  pca_blocked_norms_.assign(static_cast<size_t>(blocks) * 8,
                            std::numeric_limits<float>::infinity());
  for (int j = 0; j < rows_; ++j) {
    for (int d = 0; d < dims; ++d) {
      pca_blocked_[(static_cast<size_t>(j / 8) * dims + d) * 8 + j % 8] =
          pca_data_(j, d);
    }
    pca_blocked_norms_[j] = pca_norms_[j];
  }
}

void NearestNeighborIndex::BuildInvertedFile(const Eigen::MatrixXf& projected,
                                             int lists, int probes,
                                             unsigned seed) {
  lists = std::clamp(lists, 1, rows_);
  ivf_ = std::make_unique<Ivf>();
  ivf_->probes = std::min(probes, lists);
  ivf_->centres = KMeansCentres(projected, lists, seed);
  ivf_->centre_norms = ivf_->centres.rowwise().squaredNorm();
  const std::vector<int> list_of = NearestCentres(projected, ivf_->centres);
  std::vector<int> count(static_cast<size_t>(lists), 0);
  for (const int l : list_of) ++count[l];
  Ivf& ivf = *ivf_;
  ivf.block_begin.assign(static_cast<size_t>(lists) + 1, 0);
  for (int l = 0; l < lists; ++l)
    ivf.block_begin[l + 1] = ivf.block_begin[l] + (count[l] + 7) / 8;
  const int dims = static_cast<int>(projected.cols());
  const size_t slots = static_cast<size_t>(ivf.block_begin[lists]) * 8;
  ivf.blocked.assign(slots * dims, 0.0f);
  ivf.norms.assign(slots, std::numeric_limits<float>::infinity());
  ivf.slot_rows.assign(slots, -1);
  std::vector<size_t> at(static_cast<size_t>(lists));
  for (int l = 0; l < lists; ++l)
    at[l] = static_cast<size_t>(ivf.block_begin[l]) * 8;
  for (int j = 0; j < rows_; ++j) {
    const size_t slot = at[list_of[j]]++;
    const size_t block = slot / 8, lane = slot % 8;
    for (int d = 0; d < dims; ++d)
      ivf.blocked[(block * dims + d) * 8 + lane] = projected(j, d);
    ivf.norms[slot] = projected.row(j).squaredNorm();
    ivf.slot_rows[slot] = j;
  }
}

NearestNeighborIndex::~NearestNeighborIndex() = default;

Eigen::Index NearestNeighborIndex::QueryBlock() const {
  return method_ == Method::kIvf ? 512 : 256;
}

std::vector<NearestTwo> NearestNeighborIndex::Search(
    const DescriptorMatrix& queries, std::vector<int>* nearest_query) const {
  std::vector<NearestTwo> out(static_cast<size_t>(queries.rows()));
  if (nearest_query) nearest_query->assign(rows_, -1);
  if (rows_ < 2 || queries.rows() == 0) return out;
  if (method_ != Method::kExact && nearest_query) {
    throw std::invalid_argument(
        "nearest neighbours: nearest_query needs the exact method");
  }
  // Blocks of queries run in parallel (OpenCV's thread pool); each writes
  // its own rows, and the exact method's per-row bests are merged in block
  // order afterwards, so results do not depend on the thread count.
  const Eigen::Index kBlock = QueryBlock();
  const int num_blocks =
      static_cast<int>((queries.rows() + kBlock - 1) / kBlock);
  std::vector<std::vector<std::pair<float, int>>> block_best(
      nearest_query ? num_blocks : 0);
  cv::parallel_for_(cv::Range(0, num_blocks), [&](const cv::Range& range) {
    for (int b = range.start; b < range.end; ++b) {
      const Eigen::Index start = b * kBlock;
      const Eigen::Index n = std::min(kBlock, queries.rows() - start);
      NearestTwo* block_out = out.data() + start;
      switch (method_) {
        case Method::kPca:
          SearchPcaBlock(queries, start, n, block_out);
          break;
        case Method::kKdTree:
          SearchKdTreeBlock(queries, start, n, block_out);
          break;
        case Method::kIvf: {
          std::vector<std::pair<float, int>> two(static_cast<size_t>(n) * 2);
          SearchIvfBlock(queries, start, n, 2, two.data());
          for (Eigen::Index i = 0; i < n; ++i) {
            const auto* t = two.data() + 2 * i;
            block_out[i] = NoneYet();
            for (int c = 0; c < 2; ++c)
              if (t[c].second >= 0)
                Offer(&block_out[i], t[c].first, t[c].second);
            if (block_out[i].second < 0) block_out[i] = NearestTwo();
          }
          break;
        }
        case Method::kExact:
          SearchExactBlock(queries, start, n, block_out,
                           nearest_query ? &block_best[b] : nullptr);
          break;
      }
    }
  });
  if (nearest_query) MergeNearestQueries(block_best, rows_, nearest_query);
  return out;
}

void NearestNeighborIndex::SearchPcaBlock(const DescriptorMatrix& queries,
                                          Eigen::Index start, Eigen::Index n,
                                          NearestTwo* out) const {
  // Candidates: the pca_candidates nearest in the principal subspace (one
  // dense product per block), then exact distances among them.
  const Eigen::MatrixXf q = queries.middleRows(start, n).cast<float>();
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>
      pq = (q.rowwise() - pca_mean_) * pca_basis_;
  const int k = pca_candidates_;
#if defined(SCM_PCA_AVX2)
  if (HaveAvx2() && k <= 64) {
    std::vector<std::pair<float, int>> cands(static_cast<size_t>(n) * k);
    PcaCandidatesAvx2(pq.data(), static_cast<int>(n),
                      static_cast<int>(pq.cols()), pca_blocked_.data(),
                      pca_blocked_norms_.data(), (rows_ + 7) / 8, k,
                      cands.data());
    for (Eigen::Index i = 0; i < n; ++i) {
      out[i] = RerankCandidates(queries.row(start + i).data(),
                                cands.data() + static_cast<size_t>(i) * k, k,
                                pca_rows_);
    }
    return;
  }
#endif
  // n x rows_, row-major: each query's products are contiguous.
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>
      dot = pq * pca_data_.transpose();
  std::vector<std::pair<float, int>> cand(static_cast<size_t>(k));
  for (Eigen::Index i = 0; i < n; ++i) {
    PcaCandidates(dot.row(i).data(), pca_norms_.data(), rows_, k, cand.data());
    out[i] = RerankCandidates(queries.row(start + i).data(), cand.data(), k,
                              pca_rows_);
  }
}

void NearestNeighborIndex::SearchKdTreeBlock(const DescriptorMatrix& queries,
                                             Eigen::Index start, Eigen::Index n,
                                             NearestTwo* out) const {
  cv::Mat q;
  const DescriptorMatrix block = queries.middleRows(start, n);
  cv::Mat(static_cast<int>(n), 128, CV_8U, const_cast<uint8_t*>(block.data()))
      .convertTo(q, CV_32F);
  cv::Mat idx(static_cast<int>(n), 2, CV_32S);
  cv::Mat dist(static_cast<int>(n), 2, CV_32F);
  kd_->index->knnSearch(q, idx, dist, 2, cv::flann::SearchParams(num_checks_));
  for (int i = 0; i < idx.rows; ++i) {
    out[i] = {idx.at<int>(i, 0), idx.at<int>(i, 1), dist.at<float>(i, 0),
              dist.at<float>(i, 1)};
  }
}

void NearestNeighborIndex::SearchExactBlock(
    const DescriptorMatrix& queries, Eigen::Index start, Eigen::Index n,
    NearestTwo* out, std::vector<std::pair<float, int>>* best) const {
  // d^2 = |q|^2 + |x|^2 - 2 q.x, one dense product per block.
  if (best) best->assign(rows_, {std::numeric_limits<float>::max(), -1});
  const Eigen::MatrixXf q = queries.middleRows(start, n).cast<float>();
  const Eigen::VectorXf qn = q.rowwise().squaredNorm();
  const Eigen::MatrixXf dot = data_ * q.transpose();  // rows_ x n.
  for (Eigen::Index i = 0; i < n; ++i) {
    NearestTwo& two = out[i];
    two = NoneYet();
    const float* col = dot.col(i).data();
    for (int j = 0; j < rows_; ++j) {
      const float d = std::max(0.0f, qn[i] + norms_[j] - 2 * col[j]);
      Offer(&two, d, j);
      if (best && d < (*best)[j].first) {
        (*best)[j] = {d, static_cast<int>(start + i)};
      }
    }
  }
}

std::vector<std::pair<float, int>> NearestNeighborIndex::SearchKnn(
    const DescriptorMatrix& queries, int k) const {
  if (k < 1) throw std::invalid_argument("nearest neighbours: k < 1");
  std::vector<std::pair<float, int>> out(
      static_cast<size_t>(queries.rows()) * k,
      {std::numeric_limits<float>::max(), -1});
  if (rows_ < 2 || queries.rows() == 0) return out;  // As Search.
  const Eigen::Index kBlock = QueryBlock();
  const int num_blocks =
      static_cast<int>((queries.rows() + kBlock - 1) / kBlock);
  cv::parallel_for_(cv::Range(0, num_blocks), [&](const cv::Range& range) {
    for (int b = range.start; b < range.end; ++b) {
      const Eigen::Index start = b * kBlock;
      const Eigen::Index n = std::min(kBlock, queries.rows() - start);
      SearchKnnBlock(queries, start, n, k,
                     out.data() + static_cast<size_t>(start) * k);
    }
  });
  return out;
}

void NearestNeighborIndex::SearchKnnKdTreeBlock(
    const DescriptorMatrix& queries, Eigen::Index start, Eigen::Index n, int k,
    std::pair<float, int>* out) const {
  cv::Mat q;
  const DescriptorMatrix block = queries.middleRows(start, n);
  cv::Mat(static_cast<int>(n), 128, CV_8U, const_cast<uint8_t*>(block.data()))
      .convertTo(q, CV_32F);
  const int kk = std::min(k, rows_);
  cv::Mat idx(static_cast<int>(n), kk, CV_32S);
  cv::Mat dist(static_cast<int>(n), kk, CV_32F);
  kd_->index->knnSearch(q, idx, dist, kk, cv::flann::SearchParams(num_checks_));
  for (int i = 0; i < idx.rows; ++i) {
    std::pair<float, int>* best = out + static_cast<size_t>(i) * k;
    FillNone(best, k);
    for (int c = 0; c < kk; ++c)
      if (idx.at<int>(i, c) >= 0)
        Insert(best, k, dist.at<float>(i, c), idx.at<int>(i, c));
  }
}

void NearestNeighborIndex::SearchKnnBlock(const DescriptorMatrix& queries,
                                          Eigen::Index start, Eigen::Index n,
                                          int k,
                                          std::pair<float, int>* out) const {
  // Each query's k best of a candidate list, by exact distance.
  auto rerank = [&](Eigen::Index i, const std::pair<float, int>* cand,
                    int num_cand) {
    std::pair<float, int>* best = out + static_cast<size_t>(i) * k;
    FillNone(best, k);
    const uint8_t* query = queries.row(start + i).data();
    for (int c = 0; c < num_cand; ++c) {
      if (cand[c].second < 0) continue;
      Insert(best, k,
             SquaredDistance(query, pca_rows_.row(cand[c].second).data()),
             cand[c].second);
    }
  };
  switch (method_) {
    case Method::kIvf:
      SearchIvfBlock(queries, start, n, k, out);
      return;
    case Method::kPca: {
      const Eigen::MatrixXf q = queries.middleRows(start, n).cast<float>();
      const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic,
                          Eigen::RowMajor>
          pq = (q.rowwise() - pca_mean_) * pca_basis_;
      const int c = std::min(std::max(k, pca_candidates_), rows_);
      std::vector<std::pair<float, int>> cands(static_cast<size_t>(n) * c);
#if defined(SCM_PCA_AVX2)
      if (HaveAvx2() && c <= 64) {
        PcaCandidatesAvx2(pq.data(), static_cast<int>(n),
                          static_cast<int>(pq.cols()), pca_blocked_.data(),
                          pca_blocked_norms_.data(), (rows_ + 7) / 8, c,
                          cands.data());
        for (Eigen::Index i = 0; i < n; ++i)
          rerank(i, cands.data() + static_cast<size_t>(i) * c, c);
        return;
      }
#endif
      const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic,
                          Eigen::RowMajor>
          dot = pq * pca_data_.transpose();
      for (Eigen::Index i = 0; i < n; ++i) {
        std::pair<float, int>* cand = cands.data() + static_cast<size_t>(i) * c;
        PcaCandidates(dot.row(i).data(), pca_norms_.data(), rows_, c, cand);
        rerank(i, cand, c);
      }
      return;
    }
    case Method::kKdTree:
      SearchKnnKdTreeBlock(queries, start, n, k, out);
      return;
    case Method::kExact: {
      const Eigen::MatrixXf q = queries.middleRows(start, n).cast<float>();
      const Eigen::VectorXf qn = q.rowwise().squaredNorm();
      const Eigen::MatrixXf dot = data_ * q.transpose();  // rows_ x n.
      for (Eigen::Index i = 0; i < n; ++i) {
        std::pair<float, int>* best = out + static_cast<size_t>(i) * k;
        FillNone(best, k);
        const float* col = dot.col(i).data();
        for (int j = 0; j < rows_; ++j)
          Insert(best, k, std::max(0.0f, qn[i] + norms_[j] - 2 * col[j]), j);
      }
      return;
    }
  }
}

void NearestNeighborIndex::SearchIvfBlock(const DescriptorMatrix& queries,
                                          Eigen::Index start, Eigen::Index n,
                                          int k,
                                          std::pair<float, int>* out) const {
  const Ivf& ivf = *ivf_;
  const Eigen::MatrixXf q = queries.middleRows(start, n).cast<float>();
  const Ivf::RowMatrix pq = (q.rowwise() - pca_mean_) * pca_basis_;
  const int dims = static_cast<int>(pq.cols());
  // Distances to the list centres, less |pq|^2: lists x n.
  const Eigen::MatrixXf to_centres =
      (-2.0f * (ivf.centres * pq.transpose())).colwise() + ivf.centre_norms;
  const int lists = static_cast<int>(ivf.centres.rows());
  const int num_cand = std::min(std::max(k, pca_candidates_), rows_);
  // Each query's probed lists, then the queries of each list (ascending),
  // so that a list's rows are read once for all the queries that probe it.
  std::vector<int> probed(static_cast<size_t>(n) * ivf.probes);
  std::vector<std::pair<float, int>> order(static_cast<size_t>(lists));
  for (Eigen::Index i = 0; i < n; ++i) {
    for (int l = 0; l < lists; ++l) order[l] = {to_centres(l, i), l};
    std::partial_sort(order.begin(), order.begin() + ivf.probes, order.end());
    for (int p = 0; p < ivf.probes; ++p)
      probed[static_cast<size_t>(i) * ivf.probes + p] = order[p].second;
  }
  std::vector<int> first(static_cast<size_t>(lists) + 1, 0);
  for (const int l : probed) ++first[l + 1];
  for (int l = 0; l < lists; ++l) first[l + 1] += first[l];
  std::vector<int> of_list(probed.size());
  {
    std::vector<int> at(first.begin(), first.end() - 1);
    for (size_t j = 0; j < probed.size(); ++j)
      of_list[at[probed[j]]++] = static_cast<int>(j / ivf.probes);
  }
  std::vector<std::pair<float, int>> cand(static_cast<size_t>(n) * num_cand);
  for (Eigen::Index i = 0; i < n; ++i)
    FillNone(cand.data() + static_cast<size_t>(i) * num_cand, num_cand);
  std::vector<const float*> list_queries;
  std::vector<std::pair<float, int>*> list_cand;
  for (int l = 0; l < lists; ++l) {
    if (first[l] == first[l + 1]) continue;
    list_queries.clear();
    list_cand.clear();
    for (int j = first[l]; j < first[l + 1]; ++j) {
      list_queries.push_back(pq.row(of_list[j]).data());
      list_cand.push_back(cand.data() +
                          static_cast<size_t>(of_list[j]) * num_cand);
    }
    const int m = static_cast<int>(list_queries.size());
#if defined(SCM_PCA_AVX2)
    if (HaveAvx2() && num_cand <= 64) {
      OfferBlocksAvx2(list_queries.data(), list_cand.data(), m, dims,
                      ivf.blocked.data(), ivf.norms.data(), ivf.block_begin[l],
                      ivf.block_begin[l + 1], num_cand);
      continue;
    }
#endif
    OfferBlocks(list_queries.data(), list_cand.data(), m, dims,
                ivf.blocked.data(), ivf.norms.data(), ivf.block_begin[l],
                ivf.block_begin[l + 1], num_cand);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    std::pair<float, int>* best = out + static_cast<size_t>(i) * k;
    FillNone(best, k);
    const uint8_t* row = queries.row(start + i).data();
    for (int c = 0; c < num_cand; ++c) {
      const int slot = cand[static_cast<size_t>(i) * num_cand + c].second;
      if (slot < 0) continue;
      const int j = ivf.slot_rows[slot];
      Insert(best, k, SquaredDistance(row, pca_rows_.row(j).data()), j);
    }
  }
}

NearestNeighborIndex::Method AutoSearchMethod(long rows, long pca_max_rows) {
  return rows <= pca_max_rows ? NearestNeighborIndex::Method::kPca
                              : NearestNeighborIndex::Method::kKdTree;
}

std::vector<DescriptorMatch> DistinctiveMatches(
    const std::vector<NearestTwo>& nearest,
    const std::vector<int64_t>& point_of_row, double max_ratio) {
  const float ratio2 = static_cast<float>(max_ratio * max_ratio);
  std::vector<DescriptorMatch> matches;
  for (size_t q = 0; q < nearest.size(); ++q) {
    const NearestTwo& r = nearest[q];
    if (r.first < 0) continue;
    const bool same_point =
        r.second >= 0 && point_of_row.at(static_cast<size_t>(r.second)) ==
                             point_of_row.at(static_cast<size_t>(r.first));
    if (!same_point && !(r.first_d2 < ratio2 * r.second_d2)) continue;
    matches.push_back({static_cast<int>(q), r.first});
  }
  return matches;
}

std::vector<DescriptorMatch> DistinctiveMatchesPerGroup(
    const std::vector<std::pair<float, int>>& knn, int k,
    const std::vector<int64_t>& point_of_row,
    const std::vector<int>& group_of_row, double max_ratio,
    double share_ratio) {
  if (k < 2 || knn.size() % k != 0)
    throw std::invalid_argument("distinctive matches: bad k-nearest list");
  const float ratio2 = static_cast<float>(max_ratio * max_ratio);
  const float share2 = static_cast<float>(share_ratio * share_ratio);
  std::vector<DescriptorMatch> matches;
  std::vector<int> groups_seen;
  for (size_t q = 0; q * k < knn.size(); ++q) {
    const std::pair<float, int>* nn = knn.data() + q * k;
    if (nn[0].second < 0) continue;
    // Fewer than k valid: the index holds no more rows.
    int valid = 0;
    while (valid < k && nn[valid].second >= 0) ++valid;
    const float best = nn[0].first;
    groups_seen.clear();
    for (int i = 0; i < valid; ++i) {
      const int row = nn[i].second;
      const int group = group_of_row.at(static_cast<size_t>(row));
      if (std::find(groups_seen.begin(), groups_seen.end(), group) !=
          groups_seen.end())
        continue;
      groups_seen.push_back(group);
      if (i > 0 && !(nn[i].first * share2 <= best)) continue;
      // The object's nearest row of another point.
      float second = -1;
      for (int j = i + 1; j < valid && second < 0; ++j) {
        const size_t r = static_cast<size_t>(nn[j].second);
        if (group_of_row.at(r) == group &&
            point_of_row.at(r) != point_of_row.at(static_cast<size_t>(row)))
          second = nn[j].first;
      }
      if (second < 0 && valid == k) second = nn[k - 1].first;
      if (second >= 0 && !(nn[i].first < ratio2 * second)) continue;
      matches.push_back({static_cast<int>(q), row});
    }
  }
  return matches;
}

std::vector<NearestTwo> NearestTwoOfKnn(
    const std::vector<std::pair<float, int>>& knn, int k) {
  if (k < 2 || knn.size() % k != 0)
    throw std::invalid_argument("nearest two: bad k-nearest list");
  std::vector<NearestTwo> out(knn.size() / k);
  for (size_t q = 0; q < out.size(); ++q) {
    const std::pair<float, int>* nn = knn.data() + q * k;
    if (nn[0].second < 0 || nn[1].second < 0) continue;
    out[q] = {nn[0].second, nn[1].second, nn[0].first, nn[1].first};
  }
  return out;
}

}  // namespace scm
