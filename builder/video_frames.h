#pragma once

#include <string>
#include <vector>

namespace scm {

// Picks training frames from a walk-around video: enough apparent motion
// between kept frames for parallax, not so much that views stop
// overlapping, and the sharpest frame of each stretch, so motion-blurred
// frames are left out.
struct VideoSamplingOptions {
  // Apparent image motion between kept frames, as a fraction of the image
  // width: at least min_motion, at most max_motion.
  double min_motion = 0.05;
  double max_motion = 0.15;
  // A frame is blurred when its sharpness (variance of the Laplacian) is
  // below this fraction of the median sharpness of its neighbours.
  double min_sharpness_ratio = 0.6;
  int max_frames = 400;      // Stop after keeping this many.
  int analysis_width = 320;  // Motion and sharpness are measured at this width.

  void Check() const;
};

struct VideoSamplingReport {
  int num_frames_read = 0;
  int num_blurred = 0;             // Frames judged blurred.
  std::vector<int> kept_indices;   // 0-based frame numbers kept.
  std::vector<std::string> files;  // The written PNGs, in order.
};

// Reads the video, selects frames, and writes them to out_dir as
// frame_<index>.png. Throws std::runtime_error naming the file when it
// cannot be opened or has fewer than two frames.
VideoSamplingReport SampleVideoFrames(const std::string& video_path,
                                      const std::string& out_dir,
                                      const VideoSamplingOptions& options);

}  // namespace scm
