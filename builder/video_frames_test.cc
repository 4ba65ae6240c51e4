#include "builder/video_frames.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

// A walk-around "phone video" with motion-blurred frames: the sampler keeps
// overlapping, sharp frames across the whole walk.
TEST(SampleVideoFrames, WalkaroundWithBlurredFrames) {
  test::TempDir dir;
  synth::WalkaroundOptions render;
  render.num_views = 150;
  render.elevations_deg = {30};
  render.render.noise_sigma = 1.0;
  std::vector<cv::Mat> images;
  synth::RenderWalkaround(render, &images);
  const std::string video = dir.File("walk.avi");
  std::vector<bool> blurred(images.size(), false);
  {
    cv::VideoWriter writer(video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                           30, images[0].size());
    ASSERT_TRUE(writer.isOpened());
    for (size_t i = 0; i < images.size(); ++i) {
      cv::Mat f = images[i];
      if (i % 3 == 1) {  // Every third frame shaken.
        cv::GaussianBlur(f, f, cv::Size(0, 0), 3.0);
        blurred[i] = true;
      }
      writer.write(f);
    }
  }
  const VideoSamplingReport r =
      SampleVideoFrames(video, dir.File("frames"), VideoSamplingOptions());
  EXPECT_EQ(r.num_frames_read, 150);
  EXPECT_GE(r.num_blurred, 40);
  ASSERT_EQ(r.files.size(), r.kept_indices.size());
  EXPECT_GE(r.kept_indices.size(), 12u);
  EXPECT_LE(r.kept_indices.size(), 75u);
  for (int i : r.kept_indices)
    EXPECT_FALSE(blurred[i]) << "kept blurred frame " << i;
  EXPECT_LE(r.kept_indices.front(), 3);
  EXPECT_GE(r.kept_indices.back(), 140);
  // No stretch without a kept frame longer than 1/6 of the walk.
  for (size_t k = 1; k < r.kept_indices.size(); ++k) {
    EXPECT_LE(r.kept_indices[k] - r.kept_indices[k - 1], 25);
  }
}

TEST(SampleVideoFrames, Errors) {
  test::TempDir dir;
  EXPECT_THROW(SampleVideoFrames(dir.File("none.mp4"), dir.File("f"),
                                 VideoSamplingOptions()),
               std::runtime_error);
  VideoSamplingOptions bad;
  bad.max_motion = bad.min_motion / 2;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace scm
