#pragma once

#include <memory>
#include <string>

#include <opencv2/core.hpp>

namespace scm {

// One input frame. When decoding failed, image is empty and error says why;
// the caller reports it and goes on with the next frame.
struct Frame {
  std::string name;  // File name for images, frame index for video/camera.
  int index = 0;     // 0-based position in the stream.
  cv::Mat image;     // 8-bit, 1 or 3 channels, as decoded.
  std::string error;
  // From a live source (LatestOnly): the frames dropped just before this
  // one, those with the indices index - skipped .. index - 1, because the
  // caller was still busy when they came.
  int skipped = 0;
};

// A stream of frames from an image, a folder of images (sorted by name), a
// video file or a camera.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Fills *frame with the next frame; false at the end of the stream (a
  // video that ends or a camera that disconnects ends it cleanly; a camera
  // that drops frames is given a few retries, about a second, first).
  virtual bool Next(Frame* frame) = 0;
  // What the source is, for messages ("folder x/ (36 images)").
  virtual std::string Describe() const = 0;
  // After the end: why the stream ended early, when it did (a video file
  // cut before the frame count its header gives, a camera that stopped
  // delivering); empty otherwise.
  virtual std::string EndNote() const { return ""; }
  // A live camera (frames come at its pace, and waiting loses them).
  virtual bool IsLive() const { return false; }
  // A video's frame rate from its header; 0 when unknown or not a video.
  virtual double FramesPerSecond() const { return 0; }
};

// Opens `input`: an image file, a folder, a video file, or a camera index
// (a non-negative integer). Throws std::runtime_error naming the input when
// it does not exist, holds no images, or cannot be opened.
std::unique_ptr<FrameSource> OpenFrameSource(const std::string& input);

// `source` decoded ahead on a reader thread, up to `depth` frames (>= 1),
// in order, so that decoding overlaps the caller's work on the previous
// frame; the reader waits while `depth` frames wait for the caller, so
// memory stays bounded. Describe, EndNote and IsLive are the source's.
// Destroying it stops the reader (after the frame it is decoding).
std::unique_ptr<FrameSource> ReadAhead(std::unique_ptr<FrameSource> source,
                                       int depth);

// A live source read on its own thread as fast as it delivers, the caller
// given the newest frame each time: a frame that a newer one replaces
// before the caller asks is dropped (counted in the next frame's
// `skipped`), so nothing queues up behind a slow caller and what it gets is
// never stale by more than a frame. The last frame before the end is
// always delivered. IsLive: true.
std::unique_ptr<FrameSource> LatestOnly(std::unique_ptr<FrameSource> source);

// A stereo pair's two sources (two videos, two cameras, two folders) read
// in step: each frame is the left frame with the right one beside it (the
// side-by-side layout scm-detect --side-by-side splits), named and
// numbered as the left. A right frame that cannot be read, or of another
// size, makes the pair a frame with an error; the stream ends with the
// shorter source (EndNote says when the right one ended first).
std::unique_ptr<FrameSource> SideBySide(std::unique_ptr<FrameSource> left,
                                        std::unique_ptr<FrameSource> right);

// A recorded source played as if live, at `fps` frames per second of wall
// time from the first Next (a video at its own rate: scm-detect
// --realtime). Throws std::invalid_argument for fps <= 0 or not finite.
std::unique_ptr<FrameSource> AtFrameRate(std::unique_ptr<FrameSource> source,
                                         double fps);

}  // namespace scm
