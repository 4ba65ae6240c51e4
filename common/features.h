#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

namespace scm {

// Every parameter of the one SIFT extractor that the builder and the detector
// share. A model records these so the detector reproduces them exactly.
// The most keypoints kept from one image, whatever the options say
// (docs/RELIABILITY.md): beyond it, descriptors and matching time grow
// without helping a pose.
inline constexpr int kMaxFeaturesPerImage = 100000;

// Which SIFT implementation extracts the features.
enum class SiftImplementation {
  // The project's own (common/sift.h): the same parameters, 2-3x faster
  // on two cores. The default for new models.
  kNative,
  // OpenCV's cv::SIFT. Models written before the field existed use it.
  kOpenCv,
};

struct FeatureOptions {
  SiftImplementation extractor = SiftImplementation::kNative;
  // Keep at most this many keypoints, strongest (by DoG response) first;
  // 0 keeps all up to kMaxFeaturesPerImage.
  int max_num_features = 4000;
  // Scale-space layers per octave (Lowe's s).
  int num_octave_layers = 3;
  // DoG contrast threshold, as OpenCV defines it (divided by
  // num_octave_layers inside OpenCV).
  double contrast_threshold = 0.04;
  // Principal-curvature ratio threshold for rejecting edge responses.
  double edge_threshold = 10.0;
  // Gaussian sigma of the first octave's base image, in pixels.
  double sigma = 1.6;
  // The first octave, in Lowe's numbering: -1 (OpenCV's default) starts from
  // the image upsampled 2x; 0 starts at the input resolution (the image is
  // halved before OpenCV's upsampling); k > 0 downsamples by a further 2^k.
  // Higher values are faster and drop the finest-scale features.
  int first_octave = -1;
  // Convert descriptors to RootSIFT (see ExtractFeatures) before
  // quantization to uint8. When false, OpenCV's SIFT values are stored as
  // they are (already in [0, 255]).
  bool root_sift = true;

  // Throws std::invalid_argument when a field is out of range.
  void Check() const;

  bool operator==(const FeatureOptions& other) const;
  bool operator!=(const FeatureOptions& other) const {
    return !(*this == other);
  }
};

// JSON (de)serialization. FromJson requires every field, with the right
// type, and rejects unknown fields, so a model written by another version is
// never silently reinterpreted; the one exception is "extractor" ("native"
// or "opencv"), which models written before it existed lack: they were
// extracted by OpenCV. Throws std::invalid_argument.
nlohmann::json FeatureOptionsToJson(const FeatureOptions& options);
FeatureOptions FeatureOptionsFromJson(const nlohmann::json& json);

struct Keypoint {
  // Position in pixels of the input image, OpenCV convention (centre of the
  // top-left pixel is (0, 0)).
  float x = 0;
  float y = 0;
  // Detection scale: the Gaussian sigma of the keypoint in input-image
  // pixels (OpenCV's KeyPoint::size / 2).
  float scale = 0;
  // Dominant gradient orientation in radians, as OpenCV's KeyPoint::angle
  // (degrees, image coordinates with y down) converted to radians.
  float orientation = 0;
  // DoG response magnitude (used for ranking only).
  float response = 0;
};

using DescriptorMatrix =
    Eigen::Matrix<uint8_t, Eigen::Dynamic, 128, Eigen::RowMajor>;

struct FeatureSet {
  std::vector<Keypoint> keypoints;
  // One row per keypoint.
  DescriptorMatrix descriptors;

  size_t size() const { return keypoints.size(); }
};

// Where in an image to extract.
struct ExtractionRegion {
  // Optional 8-bit mask of the image's size; features are kept only where
  // it is non-zero.
  cv::Mat mask;
  // Optional region of interest; empty means the whole image. Keypoint
  // coordinates are always in the full image.
  cv::Rect roi;
};

// Extracts SIFT features from an image (any layout To8Bit accepts; colour is
// converted to gray). The result is deterministic: keypoints are sorted by
// decreasing response, ties broken by position, scale and orientation.
//
// RootSIFT (Arandjelovic & Zisserman, "Three things everyone should know to
// improve object retrieval", CVPR 2012) and quantization, exactly: let d be
// OpenCV's 128 float SIFT values (non-negative). Then
//   r_i = sqrt(d_i / sum_j d_j)        (L1-normalize, square root; ||r||_2 = 1)
//   q_i = min(255, round(512 * r_i))   (uint8)
// which is the normalization COLMAP uses for its own RootSIFT descriptors, so
// squared Euclidean distances between q vectors approximate 512^2 times the
// Hellinger kernel distance. A descriptor of all zeros stays zero.
FeatureSet ExtractFeatures(const cv::Mat& image, const FeatureOptions& options,
                           const ExtractionRegion& region = {});

// "native" / "opencv"; ParseSiftImplementation throws
// std::invalid_argument on anything else.
const char* SiftImplementationName(SiftImplementation implementation);
SiftImplementation ParseSiftImplementation(const std::string& name);

// The RootSIFT quantization above, applied to one float descriptor.
void RootSiftQuantize(const float* sift, uint8_t* out);

}  // namespace scm
