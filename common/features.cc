#include "common/features.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>
#include <stdexcept>
#include <tuple>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "common/image_io.h"
#include "common/sift.h"

namespace scm {
namespace {

constexpr const char* kFieldNames[] = {
    "extractor",          "max_num_features", "num_octave_layers",
    "contrast_threshold", "edge_threshold",   "sigma",
    "first_octave",       "root_sift"};

template <typename T>
T GetField(const nlohmann::json& json, const char* name) {
  if (!json.contains(name)) {
    throw std::invalid_argument(std::string("feature options: missing '") +
                                name + "'");
  }
  const nlohmann::json& v = json.at(name);
  if constexpr (std::is_same_v<T, bool>) {
    if (!v.is_boolean()) {
      throw std::invalid_argument(std::string("feature options: '") + name +
                                  "' must be a boolean");
    }
  } else if constexpr (std::is_integral_v<T>) {
    if (!v.is_number_integer()) {
      throw std::invalid_argument(std::string("feature options: '") + name +
                                  "' must be an integer");
    }
  } else {
    if (!v.is_number()) {
      throw std::invalid_argument(std::string("feature options: '") + name +
                                  "' must be a number");
    }
  }
  return v.get<T>();
}

}  // namespace

void FeatureOptions::Check() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("feature options: " + what);
  };
  if (max_num_features < 0 || max_num_features > kMaxFeaturesPerImage)
    fail("max_num_features must be in [0, " +
         std::to_string(kMaxFeaturesPerImage) + "]");
  if (num_octave_layers < 1 || num_octave_layers > 10)
    fail("num_octave_layers must be in [1, 10]");
  if (!(contrast_threshold >= 0) || !std::isfinite(contrast_threshold))
    fail("contrast_threshold must be >= 0");
  if (!(edge_threshold > 0) || !std::isfinite(edge_threshold))
    fail("edge_threshold must be > 0");
  if (!(sigma > 0) || !std::isfinite(sigma)) fail("sigma must be > 0");
  if (first_octave < -1 || first_octave > 4)
    fail("first_octave must be in [-1, 4]");
}

bool FeatureOptions::operator==(const FeatureOptions& o) const {
  return extractor == o.extractor && max_num_features == o.max_num_features &&
         num_octave_layers == o.num_octave_layers &&
         contrast_threshold == o.contrast_threshold &&
         edge_threshold == o.edge_threshold && sigma == o.sigma &&
         first_octave == o.first_octave && root_sift == o.root_sift;
}

nlohmann::json FeatureOptionsToJson(const FeatureOptions& o) {
  return nlohmann::json{{"extractor", SiftImplementationName(o.extractor)},
                        {"max_num_features", o.max_num_features},
                        {"num_octave_layers", o.num_octave_layers},
                        {"contrast_threshold", o.contrast_threshold},
                        {"edge_threshold", o.edge_threshold},
                        {"sigma", o.sigma},
                        {"first_octave", o.first_octave},
                        {"root_sift", o.root_sift}};
}

FeatureOptions FeatureOptionsFromJson(const nlohmann::json& json) {
  if (!json.is_object()) {
    throw std::invalid_argument("feature options: expected a JSON object");
  }
  const std::set<std::string> known(std::begin(kFieldNames),
                                    std::end(kFieldNames));
  for (const auto& item : json.items()) {
    if (!known.count(item.key())) {
      throw std::invalid_argument("feature options: unknown field '" +
                                  item.key() + "'");
    }
  }
  FeatureOptions o;
  o.extractor = SiftImplementation::kOpenCv;
  if (json.contains("extractor")) {
    if (!json.at("extractor").is_string()) {
      throw std::invalid_argument(
          "feature options: 'extractor' must be a string");
    }
    o.extractor =
        ParseSiftImplementation(json.at("extractor").get<std::string>());
  }
  o.max_num_features = GetField<int>(json, "max_num_features");
  o.num_octave_layers = GetField<int>(json, "num_octave_layers");
  o.contrast_threshold = GetField<double>(json, "contrast_threshold");
  o.edge_threshold = GetField<double>(json, "edge_threshold");
  o.sigma = GetField<double>(json, "sigma");
  o.first_octave = GetField<int>(json, "first_octave");
  o.root_sift = GetField<bool>(json, "root_sift");
  o.Check();
  return o;
}

const char* SiftImplementationName(SiftImplementation implementation) {
  return implementation == SiftImplementation::kNative ? "native" : "opencv";
}

SiftImplementation ParseSiftImplementation(const std::string& name) {
  if (name == "native") return SiftImplementation::kNative;
  if (name == "opencv") return SiftImplementation::kOpenCv;
  throw std::invalid_argument("feature options: unknown extractor '" + name +
                              "' (expected native or opencv)");
}

void RootSiftQuantize(const float* sift, uint8_t* out) {
  double l1 = 0;
  for (int i = 0; i < 128; ++i) l1 += std::abs(sift[i]);
  if (l1 <= 0) {
    std::fill(out, out + 128, 0);
    return;
  }
  for (int i = 0; i < 128; ++i) {
    const double r = std::sqrt(std::abs(sift[i]) / l1);
    out[i] = static_cast<uint8_t>(std::min(255.0, std::round(512.0 * r)));
  }
}

namespace {

// The part of the image to search: the region's roi clipped to the image,
// or the whole image without one (empty when the roi lies outside).
cv::Rect ClippedRoi(const cv::Size& size, const ExtractionRegion& region) {
  const cv::Rect all(0, 0, size.width, size.height);
  return region.roi.area() > 0 ? (region.roi & all) : all;
}

void CheckMask(const cv::Mat& mask, const cv::Size& size) {
  if (!mask.empty() && (mask.size() != size || mask.type() != CV_8UC1)) {
    throw std::invalid_argument(
        "ExtractFeatures: mask must be 8-bit, one channel, image-sized");
  }
}

// The project's SIFT (common/sift.h) on the crop; keypoints moved back by
// the roi's offset. Descriptors are truncated to uint8 without RootSIFT.
FeatureSet NativeFeatures(const cv::Mat& crop, const cv::Mat& mask_crop,
                          const FeatureOptions& options, size_t keep,
                          const cv::Rect& roi) {
  const NativeSiftResult sift =
      ExtractNativeSift(crop, mask_crop, options, keep);
  FeatureSet result;
  result.keypoints = sift.keypoints;
  result.descriptors.resize(static_cast<Eigen::Index>(sift.keypoints.size()),
                            128);
  for (size_t n = 0; n < sift.keypoints.size(); ++n) {
    result.keypoints[n].x += static_cast<float>(roi.x);
    result.keypoints[n].y += static_cast<float>(roi.y);
    const float* d = sift.descriptors[n].data();
    uint8_t* q = result.descriptors.row(static_cast<Eigen::Index>(n)).data();
    if (options.root_sift) {
      RootSiftQuantize(d, q);
    } else {
      for (int i = 0; i < 128; ++i) {
        q[i] = static_cast<uint8_t>(std::min(255.0f, std::max(0.0f, d[i])));
      }
    }
  }
  return result;
}

// The image (and mask) OpenCV's SIFT runs on: for first_octave >= 0 shrunk
// by 2^(first_octave + 1), so that OpenCV's fixed octave -1 lands on octave
// first_octave of the input.
struct OpenCvInput {
  cv::Mat image;
  cv::Mat mask;
};

OpenCvInput ShrinkForFirstOctave(const cv::Mat& crop, const cv::Mat& mask_crop,
                                 int first_octave) {
  const double shrink =
      first_octave < 0 ? 1.0 : std::pow(2.0, first_octave + 1);
  OpenCvInput work{crop, mask_crop};
  if (shrink > 1.0) {
    const cv::Size size(std::max(1, cvRound(crop.cols / shrink)),
                        std::max(1, cvRound(crop.rows / shrink)));
    cv::resize(crop, work.image, size, 0, 0, cv::INTER_AREA);
    if (!mask_crop.empty()) {
      cv::resize(mask_crop, work.mask, size, 0, 0, cv::INTER_NEAREST);
    }
  }
  return work;
}

// The first `keep` keypoints in a total order: strongest response first,
// ties broken by position, size and angle.
std::vector<int> StrongestFirst(const std::vector<cv::KeyPoint>& kps,
                                size_t keep) {
  std::vector<int> order(kps.size());
  std::iota(order.begin(), order.end(), 0);
  auto key = [&](int i) {
    const cv::KeyPoint& k = kps[i];
    return std::make_tuple(-k.response, k.pt.y, k.pt.x, k.size, k.angle);
  };
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return key(a) < key(b); });
  if (order.size() > keep) order.resize(keep);
  return order;
}

// OpenCV's keypoints `order` (found in a work image of `work_size`) in the
// input image's pixels, with their descriptors rounded to uint8 or RootSIFT.
FeatureSet FromOpenCvKeypoints(const std::vector<cv::KeyPoint>& kps,
                               const cv::Mat& desc,
                               const std::vector<int>& order,
                               const cv::Size& work_size, const cv::Rect& roi,
                               bool root_sift) {
  const double sx = static_cast<double>(roi.width) / work_size.width;
  const double sy = static_cast<double>(roi.height) / work_size.height;
  FeatureSet result;
  result.keypoints.resize(order.size());
  result.descriptors.resize(static_cast<Eigen::Index>(order.size()), 128);
  for (size_t n = 0; n < order.size(); ++n) {
    const cv::KeyPoint& k = kps[order[n]];
    Keypoint& out = result.keypoints[n];
    // Pixel-centre convention when mapping back from the shrunk image.
    out.x = static_cast<float>((k.pt.x + 0.5) * sx - 0.5 + roi.x);
    out.y = static_cast<float>((k.pt.y + 0.5) * sy - 0.5 + roi.y);
    out.scale = static_cast<float>(0.5 * k.size * 0.5 * (sx + sy));
    out.orientation = static_cast<float>(k.angle * M_PI / 180.0);
    out.response = k.response;
    const float* d = desc.ptr<float>(order[n]);
    uint8_t* q = result.descriptors.row(static_cast<Eigen::Index>(n)).data();
    if (root_sift) {
      RootSiftQuantize(d, q);
    } else {
      for (int i = 0; i < 128; ++i) {
        q[i] = static_cast<uint8_t>(
            std::min(255.0f, std::max(0.0f, std::round(d[i]))));
      }
    }
  }
  return result;
}

// OpenCV's SIFT on the crop, keeping the `keep` strongest.
FeatureSet OpenCvFeatures(const cv::Mat& crop, const cv::Mat& mask_crop,
                          const FeatureOptions& options, size_t keep,
                          const cv::Rect& roi) {
  const OpenCvInput work =
      ShrinkForFirstOctave(crop, mask_crop, options.first_octave);
  if (work.image.cols < 8 || work.image.rows < 8) return {};
  // nfeatures = 0: OpenCV's own truncation breaks response ties in an
  // unspecified order; truncate here after a total ordering instead.
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create(
      /*nfeatures=*/0, options.num_octave_layers, options.contrast_threshold,
      options.edge_threshold, options.sigma);
  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  sift->detectAndCompute(work.image, work.mask, kps, desc);
  if (kps.empty()) return {};
  return FromOpenCvKeypoints(kps, desc, StrongestFirst(kps, keep),
                             work.image.size(), roi, options.root_sift);
}

}  // namespace

FeatureSet ExtractFeatures(const cv::Mat& image, const FeatureOptions& options,
                           const ExtractionRegion& region) {
  options.Check();
  const cv::Mat gray = ToGray8(image);
  const cv::Rect roi = ClippedRoi(gray.size(), region);
  if (roi.area() == 0) return {};
  CheckMask(region.mask, gray.size());
  const cv::Mat crop = gray(roi);
  const cv::Mat mask_crop = region.mask.empty() ? cv::Mat() : region.mask(roi);
  const size_t keep = options.max_num_features > 0
                          ? static_cast<size_t>(options.max_num_features)
                          : static_cast<size_t>(kMaxFeaturesPerImage);
  return options.extractor == SiftImplementation::kNative
             ? NativeFeatures(crop, mask_crop, options, keep, roi)
             : OpenCvFeatures(crop, mask_crop, options, keep, roi);
}

}  // namespace scm
