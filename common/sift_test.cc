#include "common/sift.h"

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "common/crc32.h"
#include "common/image_io.h"
#include "tests/synth/texture.h"

namespace scm {
namespace {

cv::Mat TexturedImage(int seed = 7) {
  return synth::MakeTexture(synth::TextureStyle::kMixed, 640, 480, seed);
}

cv::Mat Gray(const cv::Mat& image) { return ToGray8(image); }

// Restores OpenCV's thread count on scope exit.
struct ThreadCount {
  explicit ThreadCount(int n) : saved(cv::getNumThreads()) {
    cv::setNumThreads(n);
  }
  ~ThreadCount() { cv::setNumThreads(saved); }
  int saved;
};

float DescriptorDistance(const std::array<float, 128>& a,
                         const std::array<float, 128>& b) {
  float sum = 0;
  for (int i = 0; i < 128; ++i) sum += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(sum);
}

TEST(NativeSift, FastAtan2IsAccurateOverTheCircle) {
  double worst = 0;
  for (int i = 0; i < 3600; ++i) {
    for (double r : {1e-3, 0.5, 300.0}) {
      const double a = i * 2 * M_PI / 3600;
      const float x = static_cast<float>(r * std::cos(a));
      const float y = static_cast<float>(r * std::sin(a));
      const float got = sift_internal::FastAtan2(y, x);
      ASSERT_GE(got, 0.0f);
      ASSERT_LT(got, static_cast<float>(2 * M_PI));
      double want = std::atan2(y, x);
      if (want < 0) want += 2 * M_PI;
      double err = std::abs(got - want);
      err = std::min(err, 2 * M_PI - err);
      worst = std::max(worst, err);
    }
  }
  EXPECT_LT(worst, 1e-4);
  EXPECT_EQ(sift_internal::FastAtan2(0, 0), 0.0f);
}

TEST(NativeSift, StripedBlurEqualsOneCall) {
  cv::Mat image;
  Gray(TexturedImage()).convertTo(image, CV_32F, 1.0 / 255);
  for (double sigma : {0.8, 1.6, 3.1}) {
    const int ksize = cvRound(sigma * 3 * 2 + 1) | 1;
    const cv::Mat kernel = cv::getGaussianKernel(ksize, sigma, CV_32F);
    cv::Mat want;
    cv::sepFilter2D(image, want, CV_32F, kernel, kernel, cv::Point(-1, -1), 0,
                    cv::BORDER_REFLECT_101);
    for (int threads : {1, 2, 3}) {
      ThreadCount scope(threads);
      cv::Mat got;
      sift_internal::ParallelGaussianBlur(image, got, sigma);
      EXPECT_LT(cv::norm(got, want, cv::NORM_INF), 1e-6)
          << "sigma " << sigma << ", " << threads << " threads";
    }
  }
}

TEST(NativeSift, SameResultOnAnyNumberOfThreads) {
  const cv::Mat gray = Gray(TexturedImage());
  FeatureOptions options;
  NativeSiftResult one;
  {
    ThreadCount scope(1);
    one = ExtractNativeSift(gray, cv::Mat(), options, 3000);
  }
  ASSERT_GT(one.keypoints.size(), 1000u);
  for (int threads : {2, 4}) {
    ThreadCount scope(threads);
    const NativeSiftResult many =
        ExtractNativeSift(gray, cv::Mat(), options, 3000);
    ASSERT_EQ(many.keypoints.size(), one.keypoints.size());
    for (size_t i = 0; i < one.keypoints.size(); ++i) {
      ASSERT_EQ(many.keypoints[i].x, one.keypoints[i].x);
      ASSERT_EQ(many.keypoints[i].y, one.keypoints[i].y);
      ASSERT_EQ(many.keypoints[i].orientation, one.keypoints[i].orientation);
      ASSERT_EQ(many.descriptors[i], one.descriptors[i]);
    }
  }
  // Sorted by decreasing response, at most max_keep.
  for (size_t i = 1; i < one.keypoints.size(); ++i) {
    EXPECT_GE(one.keypoints[i - 1].response, one.keypoints[i].response);
  }
  EXPECT_EQ(one.keypoints.size(), 3000u);
}

// A Gaussian blob of sigma s at a sub-pixel position: one keypoint there,
// at scale ~s, in input pixels with the pixel-centre convention, for the
// upsampled first octave and for the input resolution alike.
TEST(NativeSift, BlobPositionAndScale) {
  const double cx = 100.3, cy = 80.7, s = 4.0;
  cv::Mat image(160, 200, CV_8U);
  for (int r = 0; r < image.rows; ++r) {
    for (int c = 0; c < image.cols; ++c) {
      const double d2 = (c - cx) * (c - cx) + (r - cy) * (r - cy);
      image.at<uint8_t>(r, c) =
          cv::saturate_cast<uint8_t>(40 + 180 * std::exp(-d2 / (2 * s * s)));
    }
  }
  for (int first_octave : {-1, 0}) {
    FeatureOptions options;
    options.first_octave = first_octave;
    const NativeSiftResult got =
        ExtractNativeSift(image, cv::Mat(), options, 10);
    ASSERT_FALSE(got.keypoints.empty()) << "first octave " << first_octave;
    const Keypoint& k = got.keypoints[0];
    EXPECT_NEAR(k.x, cx, 0.15) << "first octave " << first_octave;
    EXPECT_NEAR(k.y, cy, 0.15) << "first octave " << first_octave;
    EXPECT_NEAR(k.scale, s, 0.2 * s) << "first octave " << first_octave;
  }
}

// Rotating the image by 90 degrees rotates the keypoints and their
// orientations and leaves the descriptors nearly unchanged.
TEST(NativeSift, RotationInvariance) {
  const cv::Mat gray = Gray(TexturedImage());
  cv::Mat turned;
  cv::rotate(gray, turned, cv::ROTATE_90_CLOCKWISE);
  FeatureOptions options;
  const NativeSiftResult a = ExtractNativeSift(gray, cv::Mat(), options, 300);
  const NativeSiftResult b = ExtractNativeSift(turned, cv::Mat(), options, 600);
  int found = 0, similar = 0;
  for (size_t i = 0; i < a.keypoints.size(); ++i) {
    const Keypoint& k = a.keypoints[i];
    // Clockwise: (x, y) -> (rows - 1 - y, x); angles grow by 90 degrees in
    // image coordinates (y down).
    const float x = gray.rows - 1 - k.y, y = k.x;
    const float angle = std::fmod(k.orientation + static_cast<float>(M_PI / 2),
                                  static_cast<float>(2 * M_PI));
    for (size_t j = 0; j < b.keypoints.size(); ++j) {
      const Keypoint& q = b.keypoints[j];
      float da = std::abs(q.orientation - angle);
      da = std::min(da, static_cast<float>(2 * M_PI) - da);
      if (std::hypot(q.x - x, q.y - y) < 0.5f &&
          std::abs(q.scale / k.scale - 1) < 0.1f && da < 0.1f) {
        ++found;
        // Unit descriptors scaled by 512: a distance of 0.25 is small
        // (unrelated descriptors lie around 0.9-1.2).
        if (DescriptorDistance(a.descriptors[i], b.descriptors[j]) <
            0.25f * 512) {
          ++similar;
        }
        break;
      }
    }
  }
  EXPECT_GE(found, 0.8 * a.keypoints.size());
  EXPECT_GE(similar, 0.95 * found);
}

// Halving the image halves positions and scales; descriptors still match
// their counterparts better than any other keypoint.
TEST(NativeSift, ScaleInvariance) {
  const cv::Mat gray = Gray(TexturedImage(3));
  cv::Mat half;
  cv::resize(gray, half, cv::Size(gray.cols / 2, gray.rows / 2), 0, 0,
             cv::INTER_AREA);
  FeatureOptions options;
  const NativeSiftResult a = ExtractNativeSift(gray, cv::Mat(), options, 4000);
  const NativeSiftResult b = ExtractNativeSift(half, cv::Mat(), options, 300);
  int tested = 0, right = 0;
  for (size_t j = 0; j < b.keypoints.size(); ++j) {
    const Keypoint& q = b.keypoints[j];
    if (q.scale < 1.5f) continue;  // below the full image's finest scale
    ++tested;
    // Nearest descriptor among the full image's keypoints.
    float best = 1e30f;
    size_t arg = 0;
    for (size_t i = 0; i < a.keypoints.size(); ++i) {
      const float d = DescriptorDistance(a.descriptors[i], b.descriptors[j]);
      if (d < best) best = d, arg = i;
    }
    const Keypoint& k = a.keypoints[arg];
    const float x = (q.x + 0.5f) * 2 - 0.5f, y = (q.y + 0.5f) * 2 - 0.5f;
    if (std::hypot(k.x - x, k.y - y) < 2.0f &&
        std::abs(k.scale / (2 * q.scale) - 1) < 0.2f) {
      ++right;
    }
  }
  ASSERT_GT(tested, 100);
  EXPECT_GE(right, 0.7 * tested);
}

// The first octave alone (last_octave) is exactly the full extraction's
// keypoints of that octave: the same base, blurs and descriptors, and
// nothing of the octaves after it.
TEST(NativeSift, LastOctaveKeepsExactlyTheFirstOctaves) {
  const cv::Mat gray = Gray(TexturedImage(5));
  FeatureOptions options;  // first_octave -1
  const NativeSiftResult full =
      ExtractNativeSift(gray, cv::Mat(), options, 100000);
  const NativeSiftResult alone =
      ExtractNativeSift(gray, cv::Mat(), options, 100000, -1);
  // Octave -1 spans scales sigma / 2 * 2^([0.5, 3.5] / 3) input pixels.
  const float top =
      static_cast<float>(0.5 * options.sigma * std::pow(2.0, 3.5 / 3));
  auto same = [](const Keypoint& a, const Keypoint& b) {
    return a.x == b.x && a.y == b.y && a.scale == b.scale &&
           a.orientation == b.orientation && a.response == b.response;
  };
  size_t fine_in_full = 0, found = 0;
  for (size_t i = 0; i < full.keypoints.size(); ++i) {
    if (full.keypoints[i].scale >= top * 0.999f) continue;
    ++fine_in_full;
    for (size_t j = 0; j < alone.keypoints.size(); ++j) {
      if (!same(full.keypoints[i], alone.keypoints[j])) continue;
      EXPECT_EQ(full.descriptors[i], alone.descriptors[j]);
      ++found;
      break;
    }
  }
  ASSERT_GT(fine_in_full, 300u);
  EXPECT_EQ(found, fine_in_full);
  for (const Keypoint& k : alone.keypoints) {
    EXPECT_LT(k.scale, top * 1.001f);
    bool in_full = false;
    for (const Keypoint& f : full.keypoints) in_full = in_full || same(k, f);
    EXPECT_TRUE(in_full) << k.x << " " << k.y << " " << k.scale;
  }
  // Two octaves from -1 hold more; a last octave before the first, none.
  EXPECT_GT(
      ExtractNativeSift(gray, cv::Mat(), options, 100000, 0).keypoints.size(),
      alone.keypoints.size());
  EXPECT_TRUE(ExtractNativeSift(gray, cv::Mat(), options, 100000, -2)
                  .keypoints.empty());
}

TEST(NativeSift, MaskAndTinyImages) {
  const cv::Mat gray = Gray(TexturedImage());
  cv::Mat mask = cv::Mat::zeros(gray.size(), CV_8U);
  mask(cv::Rect(100, 100, 200, 150)).setTo(255);
  FeatureOptions options;
  const NativeSiftResult got = ExtractNativeSift(gray, mask, options, 4000);
  ASSERT_GT(got.keypoints.size(), 50u);
  for (const Keypoint& k : got.keypoints) {
    EXPECT_GT(mask.at<uint8_t>(cvRound(k.y), cvRound(k.x)), 0);
  }
  for (int side : {1, 5, 8, 12}) {
    const cv::Mat tiny = gray(cv::Rect(0, 0, side, side)).clone();
    EXPECT_NO_THROW(ExtractNativeSift(tiny, cv::Mat(), options, 100));
  }
  EXPECT_TRUE(ExtractNativeSift(cv::Mat(64, 64, CV_8U, cv::Scalar(128)),
                                cv::Mat(), options, 100)
                  .keypoints.empty());
}

// CRC-32 of every keypoint's fields and descriptor values, in order.
uint32_t Fingerprint(const NativeSiftResult& r) {
  uint32_t crc = 0;
  for (size_t i = 0; i < r.keypoints.size(); ++i) {
    const Keypoint& k = r.keypoints[i];
    const float fields[5] = {k.x, k.y, k.scale, k.orientation, k.response};
    crc = Crc32(fields, sizeof(fields), crc);
    crc = Crc32(r.descriptors[i].data(), sizeof(r.descriptors[i]), crc);
  }
  return crc;
}

// What the fingerprints below depend on besides the code: the compiler
// (floating-point contraction), the instruction sets it may use, OpenCV's
// version and the instruction sets its blur and resize dispatch to.
std::string FloatingPointConfiguration() {
  std::string c;
#if defined(__clang__)
  c += "clang" + std::to_string(__clang_major__);
#elif defined(__GNUC__)
  c += "gcc" + std::to_string(__GNUC__);
#endif
#if defined(__x86_64__)
  c += " x86_64";
#endif
#if defined(__AVX__)
  c += " avx";
#endif
#if defined(__FMA__)
  c += " fma";
#endif
  c += " opencv" CV_VERSION;
  if (cv::checkHardwareSupport(CV_CPU_AVX2)) c += " cv-avx2";
  if (cv::checkHardwareSupport(CV_CPU_AVX512_SKX)) c += " cv-avx512";
  return c;
}

// The extractor's whole output on fixed images, against fingerprints
// recorded from it (2026-12-17, before ExtractNativeSift was split into
// stages): a change of any keypoint or descriptor bit fails here. The
// arithmetic is only reproducible bit for bit with the same compiler, flags
// and OpenCV, so on another configuration the test prints its fingerprints
// (to record them) and is skipped.
TEST(NativeSift, OutputMatchesRecordedFingerprint) {
  const std::string kRecordedOn = "gcc12 x86_64 opencv4.6.0 cv-avx2 cv-avx512";
  struct Case {
    const char* what;
    uint32_t crc;
  };
  const cv::Mat gray = Gray(TexturedImage());
  const cv::Mat odd =
      Gray(TexturedImage(/*seed=*/11))(cv::Rect(13, 7, 333, 251)).clone();
  cv::Mat mask = cv::Mat::zeros(gray.size(), CV_8U);
  mask(cv::Rect(100, 100, 200, 150)).setTo(255);
  FeatureOptions down;
  down.first_octave = 1;
  down.num_octave_layers = 4;
  FeatureOptions full;
  full.first_octave = 0;
  full.contrast_threshold = 0.02;
  full.edge_threshold = 6;
  const std::vector<std::pair<Case, NativeSiftResult>> got = {
      {{"upsampled, 3000 kept", 0xD3086CAF},
       ExtractNativeSift(gray, cv::Mat(), FeatureOptions(), 3000)},
      {{"masked", 0xBBBA4A66},
       ExtractNativeSift(gray, mask, FeatureOptions(), 100000)},
      {{"input resolution, low thresholds", 0x70030497},
       ExtractNativeSift(gray, cv::Mat(), full, 100000)},
      {{"odd size, downsampled, 4 layers", 0x3461E1EE},
       ExtractNativeSift(odd, cv::Mat(), down, 100000)},
  };
  const std::string config = FloatingPointConfiguration();
  std::string printed;
  for (const auto& [c, r] : got) {
    EXPECT_GT(r.keypoints.size(), 20u) << c.what;
    char line[128];
    std::snprintf(line, sizeof(line), "  %s: %zu keypoints, 0x%08X\n", c.what,
                  r.keypoints.size(), Fingerprint(r));
    printed += line;
  }
  if (config != kRecordedOn) {
    GTEST_SKIP() << "fingerprints recorded on '" << kRecordedOn
                 << "', this is '" << config << "':\n"
                 << printed;
  }
  for (const auto& [c, r] : got) EXPECT_EQ(Fingerprint(r), c.crc) << c.what;
}

}  // namespace
}  // namespace scm
