#include "common/features.h"

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "tests/synth/texture.h"
#include "tests/test_util.h"

namespace scm {
namespace {

cv::Mat TexturedImage() {
  return synth::MakeTexture(synth::TextureStyle::kMixed, 640, 480,
                            /*seed=*/7);
}

TEST(FeatureOptions, JsonRoundTrip) {
  FeatureOptions o;
  o.max_num_features = 1234;
  o.num_octave_layers = 4;
  o.contrast_threshold = 0.0123456789;
  o.edge_threshold = 12.5;
  o.sigma = 1.7;
  o.first_octave = 0;
  o.root_sift = false;
  const nlohmann::json j = FeatureOptionsToJson(o);
  EXPECT_EQ(FeatureOptionsFromJson(j), o);
  // Through text too (doubles survive exactly).
  EXPECT_EQ(FeatureOptionsFromJson(nlohmann::json::parse(j.dump())), o);
  EXPECT_EQ(FeatureOptionsFromJson(FeatureOptionsToJson(FeatureOptions())),
            FeatureOptions());
}

// Models written before the extractor field existed were extracted by
// OpenCV's SIFT; a new model names its extractor.
TEST(FeatureOptions, ExtractorField) {
  FeatureOptions o;
  EXPECT_EQ(o.extractor, SiftImplementation::kNative);
  nlohmann::json j = FeatureOptionsToJson(o);
  EXPECT_EQ(j.at("extractor"), "native");
  j.erase("extractor");
  EXPECT_EQ(FeatureOptionsFromJson(j).extractor, SiftImplementation::kOpenCv);
  j["extractor"] = "opencv";
  EXPECT_EQ(FeatureOptionsFromJson(j).extractor, SiftImplementation::kOpenCv);
  j["extractor"] = "surf";
  EXPECT_THROW(FeatureOptionsFromJson(j), std::invalid_argument);
  j["extractor"] = 1;
  EXPECT_THROW(FeatureOptionsFromJson(j), std::invalid_argument);
  FeatureOptions cv_options;
  cv_options.extractor = SiftImplementation::kOpenCv;
  EXPECT_NE(cv_options, o);
}

// Both extractors find features on the same image, in the same places
// (about the same count, and most strong keypoints of one within a pixel
// of a keypoint of the other at a similar scale).
TEST(ExtractFeatures, NativeAndOpenCvAgree) {
  const cv::Mat image = TexturedImage();
  FeatureOptions native, opencv;
  opencv.extractor = SiftImplementation::kOpenCv;
  native.max_num_features = opencv.max_num_features = 0;
  const FeatureSet a = ExtractFeatures(image, native);
  const FeatureSet b = ExtractFeatures(image, opencv);
  ASSERT_GT(b.size(), 500u);
  EXPECT_NEAR(static_cast<double>(a.size()) / b.size(), 1.0, 0.15);
  int near = 0;
  const size_t tested = std::min<size_t>(300, a.size());
  for (size_t i = 0; i < tested; ++i) {
    const Keypoint& k = a.keypoints[i];
    for (const Keypoint& q : b.keypoints) {
      if (std::hypot(q.x - k.x, q.y - k.y) < 1.0f &&
          std::abs(q.scale / k.scale - 1) < 0.2f) {
        ++near;
        break;
      }
    }
  }
  EXPECT_GE(near, 0.8 * tested);
}

TEST(FeatureOptions, JsonRejectsBadInput) {
  nlohmann::json j = FeatureOptionsToJson(FeatureOptions());
  nlohmann::json missing = j;
  missing.erase("sigma");
  EXPECT_THROW(FeatureOptionsFromJson(missing), std::invalid_argument);
  nlohmann::json unknown = j;
  unknown["upright"] = true;
  EXPECT_THROW(FeatureOptionsFromJson(unknown), std::invalid_argument);
  nlohmann::json wrong_type = j;
  wrong_type["max_num_features"] = "many";
  EXPECT_THROW(FeatureOptionsFromJson(wrong_type), std::invalid_argument);
  nlohmann::json out_of_range = j;
  out_of_range["num_octave_layers"] = 0;
  EXPECT_THROW(FeatureOptionsFromJson(out_of_range), std::invalid_argument);
  EXPECT_THROW(FeatureOptionsFromJson(nlohmann::json::array()),
               std::invalid_argument);
  // Resource limit: no more than kMaxFeaturesPerImage per image.
  FeatureOptions too_many;
  too_many.max_num_features = kMaxFeaturesPerImage + 1;
  EXPECT_THROW(too_many.Check(), std::invalid_argument);
  too_many.max_num_features = kMaxFeaturesPerImage;
  EXPECT_NO_THROW(too_many.Check());
}

TEST(ExtractFeatures, Nominal) {
  const cv::Mat image = TexturedImage();
  FeatureOptions options;
  options.max_num_features = 500;
  const FeatureSet f = ExtractFeatures(image, options);
  ASSERT_EQ(f.size(), 500u);
  EXPECT_EQ(f.descriptors.rows(), 500);
  for (size_t i = 0; i < f.size(); ++i) {
    const Keypoint& k = f.keypoints[i];
    EXPECT_GE(k.x, -0.5f);
    EXPECT_LT(k.x, 639.5f);
    EXPECT_GE(k.y, -0.5f);
    EXPECT_LT(k.y, 479.5f);
    EXPECT_GT(k.scale, 0.0f);
    if (i > 0) {
      EXPECT_GE(f.keypoints[i - 1].response, k.response);
    }
    // RootSIFT rows have unit L2 norm before the x512 quantization.
    const double norm = f.descriptors.row(i).cast<double>().norm() / 512.0;
    EXPECT_NEAR(norm, 1.0, 0.02);
  }
}

TEST(ExtractFeatures, Deterministic) {
  const cv::Mat image = TexturedImage();
  FeatureOptions options;
  const FeatureSet a = ExtractFeatures(image, options);
  const FeatureSet b = ExtractFeatures(image, options);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 100u);
  EXPECT_TRUE(a.descriptors == b.descriptors);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.keypoints[i].x, b.keypoints[i].x);
    EXPECT_EQ(a.keypoints[i].y, b.keypoints[i].y);
    EXPECT_EQ(a.keypoints[i].orientation, b.keypoints[i].orientation);
  }
}

TEST(ExtractFeatures, RootSiftQuantization) {
  float sift[128];
  for (int i = 0; i < 128; ++i) sift[i] = static_cast<float>(i % 7);
  uint8_t q[128];
  RootSiftQuantize(sift, q);
  double l1 = 0;
  for (float v : sift) l1 += v;
  for (int i = 0; i < 128; ++i) {
    EXPECT_EQ(q[i], static_cast<uint8_t>(
                        std::lround(512.0 * std::sqrt(sift[i] / l1))));
  }
  float zeros[128] = {};
  RootSiftQuantize(zeros, q);
  for (uint8_t v : q) EXPECT_EQ(v, 0);
}

TEST(ExtractFeatures, MaskAndRoi) {
  const cv::Mat image = TexturedImage();
  FeatureOptions options;
  options.max_num_features = 0;
  cv::Mat mask = cv::Mat::zeros(image.size(), CV_8UC1);
  mask(cv::Rect(100, 100, 200, 150)).setTo(255);
  const FeatureSet masked = ExtractFeatures(image, options, {mask, {}});
  ASSERT_GT(masked.size(), 10u);
  for (const Keypoint& k : masked.keypoints) {
    EXPECT_GE(k.x, 99.5f);
    EXPECT_LE(k.x, 299.5f);
    EXPECT_GE(k.y, 99.5f);
    EXPECT_LE(k.y, 249.5f);
  }
  const cv::Rect roi(320, 200, 200, 200);
  const FeatureSet in_roi = ExtractFeatures(image, options, {{}, roi});
  ASSERT_GT(in_roi.size(), 10u);
  for (const Keypoint& k : in_roi.keypoints) {
    EXPECT_GE(k.x, 319.5f);
    EXPECT_LE(k.x, 519.5f);
    EXPECT_GE(k.y, 199.5f);
    EXPECT_LE(k.y, 399.5f);
  }
  // ROI coordinates map to the full image: the same corner found both ways.
  const FeatureSet full = ExtractFeatures(image, options);
  int found = 0;
  for (const Keypoint& k : in_roi.keypoints) {
    if (k.x < 340 || k.x > 500 || k.y < 220 || k.y > 380) continue;
    for (const Keypoint& f : full.keypoints) {
      if (std::abs(f.x - k.x) < 0.05f && std::abs(f.y - k.y) < 0.05f) {
        ++found;
        break;
      }
    }
  }
  EXPECT_GT(found, 10);
}

TEST(ExtractFeatures, FirstOctaveDownscaleMapsCoordinates) {
  const cv::Mat image = TexturedImage();
  FeatureOptions fine, coarse;
  fine.max_num_features = coarse.max_num_features = 0;
  coarse.first_octave = 0;
  const FeatureSet a = ExtractFeatures(image, fine);
  const FeatureSet b = ExtractFeatures(image, coarse);
  ASSERT_GT(b.size(), 50u);
  EXPECT_LT(b.size(), a.size());
  // Coarse keypoints reappear at the same position in the fine set.
  int matched = 0;
  for (const Keypoint& k : b.keypoints) {
    for (const Keypoint& f : a.keypoints) {
      if (std::hypot(f.x - k.x, f.y - k.y) < 1.0f &&
          std::abs(f.scale / k.scale - 1.0f) < 0.3f) {
        ++matched;
        break;
      }
    }
  }
  EXPECT_GT(matched, static_cast<int>(b.size()) / 2);
}

TEST(ExtractFeatures, EdgeCases) {
  FeatureOptions options;
  EXPECT_EQ(
      ExtractFeatures(cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)), options)
          .size(),
      0u);
  EXPECT_EQ(
      ExtractFeatures(cv::Mat(4, 4, CV_8UC1, cv::Scalar(0)), options).size(),
      0u);
  cv::Mat image16;
  TexturedImage().convertTo(image16, CV_16UC3, 257.0);
  EXPECT_GT(ExtractFeatures(image16, options).size(), 100u);
  EXPECT_THROW(ExtractFeatures(cv::Mat(), options), std::invalid_argument);
  options.sigma = -1;
  EXPECT_THROW(ExtractFeatures(TexturedImage(), options),
               std::invalid_argument);
}

}  // namespace
}  // namespace scm
