#pragma once

#include <array>
#include <cstddef>
#include <limits>
#include <vector>

#include <opencv2/core.hpp>

#include "common/features.h"

namespace scm {

// The project's own SIFT (Lowe, "Distinctive image features from
// scale-invariant keypoints", IJCV 2004), written for the detector's frame
// rate on a few cores: every stage (Gaussian pyramid, difference of
// Gaussians, extrema, gradient maps, orientations, descriptors) runs on all
// of OpenCV's worker threads, and descriptors are computed only for the
// keypoints that are kept. Parameters mean what they mean for OpenCV's SIFT
// (FeatureOptions), and the descriptor layout is the same (4x4 cells of 8
// orientation bins, row-major cells, values scaled by 512 and clipped to
// [0, 255]); positions and scales follow the pixel-centre convention exactly
// (OpenCV's upsampled octave is off by a quarter pixel), orientation
// histograms and descriptor windows are centred on the sub-pixel position,
// and gradient angles come from a polynomial arctangent (error < 1e-4 rad).
//
// The output does not depend on the number of threads.

struct NativeSiftResult {
  // Sorted by decreasing response, ties broken by position, scale and
  // orientation; at most max_keep.
  std::vector<Keypoint> keypoints;
  // One per keypoint: SIFT values in [0, 255] (not yet RootSIFT).
  std::vector<std::array<float, 128>> descriptors;
};

// gray: 8-bit, one channel. mask: empty or 8-bit of gray's size (keypoints
// kept where non-zero). Keypoints are in gray's pixel coordinates.
// last_octave (Lowe's numbering): the octaves after it are neither built
// nor searched; with last_octave == options.first_octave, one octave alone
// (the upsampled one, say, whose extrema a search from the next octave
// lacks). Below options.first_octave: no keypoints.
NativeSiftResult ExtractNativeSift(
    const cv::Mat& gray, const cv::Mat& mask, const FeatureOptions& options,
    size_t max_keep, int last_octave = std::numeric_limits<int>::max());

// Exposed for tests.
namespace sift_internal {
// atan2(y, x) in [0, 2 pi), from a polynomial (max error < 1e-4 rad).
float FastAtan2(float y, float x);
// A Gaussian blur of a CV_32F image computed in row stripes on the worker
// threads; equal to one cv::GaussianBlur call with the same kernel.
void ParallelGaussianBlur(const cv::Mat& src, cv::Mat& dst, double sigma);
}  // namespace sift_internal

}  // namespace scm
