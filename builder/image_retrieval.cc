#include "builder/image_retrieval.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>
#include <random>
#include <stdexcept>

#include <Eigen/Dense>
#include <opencv2/core.hpp>

#include "common/nearest_neighbors.h"

namespace scm {
namespace {

// Up to `count` rows of an image, evenly spaced.
std::vector<int> EvenRows(int rows, int count) {
  std::vector<int> out;
  if (rows <= 0 || count <= 0) return out;
  if (rows <= count) {
    out.resize(rows);
    std::iota(out.begin(), out.end(), 0);
    return out;
  }
  for (int i = 0; i < count; ++i)
    out.push_back(static_cast<int>(static_cast<int64_t>(i) * rows / count));
  return out;
}

// Nearest centre of each row of x (squared distances through one product).
std::vector<int> Assign(const Eigen::MatrixXf& x,
                        const Eigen::MatrixXf& centres,
                        const Eigen::VectorXf& centre_norms) {
  std::vector<int> word(x.rows());
  const int block = 2048;
  for (Eigen::Index start = 0; start < x.rows(); start += block) {
    const Eigen::Index n = std::min<Eigen::Index>(block, x.rows() - start);
    // |x - c|^2 = |x|^2 - 2 x.c + |c|^2; |x|^2 does not change the argmin.
    const Eigen::MatrixXf d =
        (-2.0f * (x.middleRows(start, n) * centres.transpose())).rowwise() +
        centre_norms.transpose();
    for (Eigen::Index i = 0; i < n; ++i) {
      Eigen::Index best;
      d.row(i).minCoeff(&best);
      word[start + i] = static_cast<int>(best);
    }
  }
  return word;
}

// Ranks each image's others by decreasing s(i, j), ties by index.
void RankBy(const Eigen::MatrixXf& s, SimilarImages* out) {
  const int n = static_cast<int>(s.rows());
  for (int i = 0; i < n; ++i) {
    std::vector<int> others;
    for (int j = 0; j < n; ++j)
      if (j != i) others.push_back(j);
    std::stable_sort(others.begin(), others.end(),
                     [&](int a, int b) { return s(i, a) > s(i, b); });
    out->ranked[i] = others;
    for (int j : others) out->similarity[i].push_back(s(i, j));
  }
}

// Similarity = matches passing the 0.8 ratio test from i's sample into j's
// plus from j's into i's.
void RankByMatching(const std::vector<DescriptorMatrix>& images,
                    const RetrievalOptions& options, SimilarImages* out) {
  const int n = static_cast<int>(images.size());
  std::vector<DescriptorMatrix> samples(n);
  std::vector<std::unique_ptr<NearestNeighborIndex>> indices(n);
  for (int i = 0; i < n; ++i) {
    const std::vector<int> rows = EvenRows(static_cast<int>(images[i].rows()),
                                           options.matching_descriptors);
    samples[i].resize(static_cast<Eigen::Index>(rows.size()), 128);
    for (size_t r = 0; r < rows.size(); ++r)
      samples[i].row(static_cast<Eigen::Index>(r)) = images[i].row(rows[r]);
    if (rows.size() >= 2) {
      indices[i] = std::make_unique<NearestNeighborIndex>(
          samples[i], NearestNeighborIndex::Method::kExact);
    }
  }
  Eigen::MatrixXf count = Eigen::MatrixXf::Zero(n, n);
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      if (samples[i].rows() == 0) continue;
      for (int j = 0; j < n; ++j) {
        if (j == i || !indices[j]) continue;
        int passed = 0;
        for (const NearestTwo& t : indices[j]->Search(samples[i]))
          passed += t.first_d2 < 0.64f * t.second_d2;
        count(i, j) = static_cast<float>(passed);
      }
    }
  });
  const Eigen::MatrixXf s = count + count.transpose();
  RankBy(s, out);
}

// Each image's sampled descriptors, as floats.
std::vector<Eigen::MatrixXf> SampleDescriptors(
    const std::vector<DescriptorMatrix>& images,
    const RetrievalOptions& options) {
  std::vector<Eigen::MatrixXf> sampled(images.size());
  for (size_t i = 0; i < images.size(); ++i) {
    const std::vector<int> rows = EvenRows(static_cast<int>(images[i].rows()),
                                           options.descriptors_per_image);
    sampled[i].resize(static_cast<Eigen::Index>(rows.size()), 128);
    for (size_t r = 0; r < rows.size(); ++r)
      sampled[i].row(r) = images[i].row(rows[r]).cast<float>();
  }
  return sampled;
}

// A seeded, shuffled sample of at most train_descriptors of the sampled
// rows, to train the vocabulary on.
Eigen::MatrixXf TrainingRows(const std::vector<Eigen::MatrixXf>& sampled,
                             const RetrievalOptions& options,
                             std::mt19937* rng) {
  Eigen::Index total = 0;
  for (const Eigen::MatrixXf& m : sampled) total += m.rows();
  std::vector<std::pair<int, int>> all;
  all.reserve(total);
  for (size_t i = 0; i < sampled.size(); ++i)
    for (Eigen::Index r = 0; r < sampled[i].rows(); ++r)
      all.emplace_back(static_cast<int>(i), static_cast<int>(r));
  std::shuffle(all.begin(), all.end(), *rng);
  all.resize(std::min<size_t>(all.size(), options.train_descriptors));
  Eigen::MatrixXf train(static_cast<Eigen::Index>(all.size()), 128);
  for (size_t k = 0; k < all.size(); ++k)
    train.row(k) = sampled[all[k].first].row(all[k].second);
  return train;
}

// The vocabulary: `words` centres by k-means (Lloyd, `iterations` rounds)
// over the training rows, starting from their first rows (distinct, as the
// sample is shuffled); an empty word takes a random training row.
Eigen::MatrixXf KMeansVocabulary(const Eigen::MatrixXf& train, int words,
                                 int iterations, std::mt19937* rng) {
  Eigen::MatrixXf centres = train.topRows(words);
  std::vector<int> assignment;
  for (int it = 0; it < iterations; ++it) {
    const Eigen::VectorXf norms = centres.rowwise().squaredNorm();
    assignment = Assign(train, centres, norms);
    Eigen::MatrixXf sum = Eigen::MatrixXf::Zero(words, 128);
    std::vector<int> count(words, 0);
    for (Eigen::Index r = 0; r < train.rows(); ++r) {
      sum.row(assignment[r]) += train.row(r);
      ++count[assignment[r]];
    }
    for (int w = 0; w < words; ++w) {
      if (count[w] > 0) {
        centres.row(w) = sum.row(w) / static_cast<float>(count[w]);
      } else {
        centres.row(w) = train.row(std::uniform_int_distribution<Eigen::Index>(
            0, train.rows() - 1)(*rng));
      }
    }
  }
  return centres;
}

// Each image's tf-idf histogram over the vocabulary, L2-normalized (a row
// per image; zero for an image without descriptors).
Eigen::MatrixXf WordVectors(const std::vector<Eigen::MatrixXf>& sampled,
                            const Eigen::MatrixXf& centres) {
  const int n = static_cast<int>(sampled.size());
  const int words = static_cast<int>(centres.rows());
  const Eigen::VectorXf norms = centres.rowwise().squaredNorm();
  Eigen::MatrixXf tf = Eigen::MatrixXf::Zero(n, words);
  for (int i = 0; i < n; ++i) {
    if (sampled[i].rows() == 0) continue;
    for (int w : Assign(sampled[i], centres, norms)) tf(i, w) += 1;
    tf.row(i) /= static_cast<float>(sampled[i].rows());
  }
  Eigen::VectorXf idf(words);
  for (int w = 0; w < words; ++w) {
    const int containing = static_cast<int>((tf.col(w).array() > 0).count());
    idf[w] = containing > 0 ? std::log(static_cast<float>(n) / containing) : 0;
  }
  Eigen::MatrixXf v = tf * idf.asDiagonal();
  for (int i = 0; i < n; ++i) {
    const float norm = v.row(i).norm();
    if (norm > 0) v.row(i) /= norm;
  }
  return v;
}

}  // namespace

void RetrievalOptions::Check() const {
  if (num_words < 2 || num_words > 100000)
    throw std::invalid_argument("retrieval: num_words must be in [2, 100000]");
  if (train_descriptors < num_words)
    throw std::invalid_argument(
        "retrieval: train_descriptors must be >= num_words");
  if (max_matching_images < 0 || matching_descriptors < 2)
    throw std::invalid_argument(
        "retrieval: max_matching_images >= 0 and matching_descriptors >= 2");
  if (descriptors_per_image < 1)
    throw std::invalid_argument("retrieval: descriptors_per_image < 1");
  if (iterations < 1 || iterations > 100)
    throw std::invalid_argument("retrieval: iterations must be in [1, 100]");
}

SimilarImages RankSimilarImages(const std::vector<DescriptorMatrix>& images,
                                const RetrievalOptions& options) {
  options.Check();
  const int n = static_cast<int>(images.size());
  SimilarImages out;
  out.ranked.resize(n);
  out.similarity.resize(n);
  if (n <= options.max_matching_images) {
    RankByMatching(images, options, &out);
    return out;
  }

  const std::vector<Eigen::MatrixXf> sampled =
      SampleDescriptors(images, options);
  // One generator for the sample and the k-means, in that order.
  std::mt19937 rng(options.random_seed);
  const Eigen::MatrixXf train = TrainingRows(sampled, options, &rng);
  const int words =
      std::min<int>(options.num_words, static_cast<int>(train.rows()));
  out.num_words = words;
  if (words < 2) {
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) {
        if (j == i) continue;
        out.ranked[i].push_back(j);
        out.similarity[i].push_back(0);
      }
    }
    return out;
  }
  const Eigen::MatrixXf centres =
      KMeansVocabulary(train, words, options.iterations, &rng);
  // Similarity = the dot product of the word vectors.
  const Eigen::MatrixXf v = WordVectors(sampled, centres);
  RankBy(v * v.transpose(), &out);
  return out;
}

}  // namespace scm
