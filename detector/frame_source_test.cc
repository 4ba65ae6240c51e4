#include "detector/frame_source.h"

#include <atomic>
#include <chrono>
#include <fstream>
#include <memory>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "tests/test_util.h"

namespace scm {
namespace {

TEST(FrameSource, FolderInOrderWithBadFrame) {
  test::TempDir dir;
  cv::imwrite(dir.File("f2.png"), cv::Mat(32, 48, CV_16UC1, cv::Scalar(4000)));
  cv::imwrite(dir.File("f1.png"),
              cv::Mat(32, 48, CV_8UC4, cv::Scalar(1, 2, 3, 4)));
  std::ofstream(dir.File("f3.png")) << "corrupt";
  std::ofstream(dir.File("list.txt")) << "not an image";
  auto source = OpenFrameSource(dir.path().string());
  Frame frame;
  ASSERT_TRUE(source->Next(&frame));
  EXPECT_EQ(frame.name, "f1.png");
  EXPECT_EQ(frame.image.type(), CV_8UC3);
  EXPECT_TRUE(frame.error.empty());
  ASSERT_TRUE(source->Next(&frame));
  EXPECT_EQ(frame.name, "f2.png");
  EXPECT_EQ(frame.image.type(), CV_8UC3);
  ASSERT_TRUE(source->Next(&frame));
  EXPECT_EQ(frame.name, "f3.png");
  EXPECT_EQ(frame.index, 2);
  EXPECT_TRUE(frame.image.empty());
  EXPECT_NE(frame.error.find("f3.png"), std::string::npos);
  EXPECT_FALSE(source->Next(&frame));
  EXPECT_FALSE(source->Next(&frame));
}

TEST(FrameSource, SingleImageAndVideo) {
  test::TempDir dir;
  cv::imwrite(dir.File("one.jpg"),
              cv::Mat(32, 48, CV_8UC3, cv::Scalar(9, 9, 9)));
  auto image = OpenFrameSource(dir.File("one.jpg"));
  Frame frame;
  ASSERT_TRUE(image->Next(&frame));
  EXPECT_EQ(frame.name, "one.jpg");
  EXPECT_FALSE(image->Next(&frame));

  const std::string video = dir.File("clip.avi");
  {
    cv::VideoWriter writer(video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                           10, cv::Size(64, 48));
    ASSERT_TRUE(writer.isOpened());
    for (int i = 0; i < 5; ++i) {
      writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(i * 40, 0, 0)));
    }
  }
  auto clip = OpenFrameSource(video);
  int n = 0;
  while (clip->Next(&frame)) {
    EXPECT_EQ(frame.index, n);
    EXPECT_EQ(frame.name, std::to_string(n));
    EXPECT_EQ(frame.image.size(), cv::Size(64, 48));
    ++n;
  }
  EXPECT_EQ(n, 5);
  EXPECT_EQ(clip->EndNote(), "");
}

// A video cut mid-file (a copy that did not finish): the frames before the
// cut, then a clean end that says what happened.
TEST(FrameSource, VideoCutMidFile) {
  test::TempDir dir;
  const std::string video = dir.File("clip.avi");
  {
    cv::VideoWriter writer(video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                           10, cv::Size(160, 120));
    ASSERT_TRUE(writer.isOpened());
    cv::Mat noise(120, 160, CV_8UC3);
    for (int i = 0; i < 30; ++i) {
      cv::randu(noise, 0, 255);
      writer.write(noise);
    }
  }
  std::ifstream in(video, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::ofstream(dir.File("cut.avi"), std::ios::binary)
      << bytes.substr(0, bytes.size() / 2);
  auto clip = OpenFrameSource(dir.File("cut.avi"));
  Frame frame;
  int n = 0;
  while (clip->Next(&frame)) ++n;
  EXPECT_GT(n, 5);
  EXPECT_LT(n, 30);
  EXPECT_NE(clip->EndNote().find("file cut or corrupt"), std::string::npos)
      << clip->EndNote();
  EXPECT_FALSE(clip->Next(&frame));
}

// Reading ahead changes nothing the caller sees: the same frames in the
// same order, the bad one reported, the same end note, and at most `depth`
// frames decoded before the caller asks.
class CountingSource : public FrameSource {
 public:
  explicit CountingSource(int n) : n_(n) {}
  bool Next(Frame* frame) override {
    if (read_ == n_) return false;
    frame->index = read_;
    frame->name = std::to_string(read_);
    frame->image = cv::Mat(4, 4, CV_8UC3, cv::Scalar::all(read_));
    frame->error = read_ == 2 ? "bad" : "";
    ++read_;
    return true;
  }
  std::string Describe() const override { return "counting"; }
  std::string EndNote() const override { return read_ == n_ ? "ended" : ""; }
  std::atomic<int> read_{0};

 private:
  const int n_;
};

TEST(FrameSource, ReadAheadKeepsOrderAndBoundsMemory) {
  auto owned = std::make_unique<CountingSource>(7);
  CountingSource* counting = owned.get();
  auto source = ReadAhead(std::move(owned), 2);
  EXPECT_EQ(source->Describe(), "counting");
  EXPECT_FALSE(source->IsLive());
  // The reader fills its two places, then waits.
  for (int i = 0; i < 200 && counting->read_ < 2; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(counting->read_, 2);
  Frame frame;
  for (int i = 0; i < 7; ++i) {
    ASSERT_TRUE(source->Next(&frame)) << i;
    EXPECT_EQ(frame.index, i);
    EXPECT_EQ(frame.name, std::to_string(i));
    EXPECT_EQ(frame.image.at<cv::Vec3b>(0, 0)[0], i);
    EXPECT_EQ(frame.error, i == 2 ? "bad" : "");
    EXPECT_LE(counting->read_, i + 3);
  }
  EXPECT_FALSE(source->Next(&frame));
  EXPECT_FALSE(source->Next(&frame));
  EXPECT_EQ(source->EndNote(), "ended");
  EXPECT_THROW(ReadAhead(nullptr, 2), std::invalid_argument);
  EXPECT_THROW(ReadAhead(std::make_unique<CountingSource>(1), 0),
               std::invalid_argument);
  // Destroyed before the end: the reader stops.
  auto unfinished = ReadAhead(std::make_unique<CountingSource>(100), 3);
  ASSERT_TRUE(unfinished->Next(&frame));
  unfinished.reset();
}

// A live source with a slow caller: the caller always gets the newest
// frame, every frame is either delivered or counted as skipped just before
// the next one delivered (the index gap), the last is delivered, and
// nothing queues up.
TEST(FrameSource, LatestOnlyDropsWhatASlowCallerHasNoTimeFor) {
  constexpr int kFrames = 60;
  // 60 frames at 200 per second (5 ms apart), the caller 15 ms a frame.
  auto source =
      LatestOnly(AtFrameRate(std::make_unique<CountingSource>(kFrames), 200));
  EXPECT_TRUE(source->IsLive());
  Frame frame;
  int delivered = 0, skipped = 0, previous = -1;
  while (source->Next(&frame)) {
    ++delivered;
    skipped += frame.skipped;
    EXPECT_EQ(frame.index - previous - 1, frame.skipped) << frame.index;
    EXPECT_EQ(frame.image.at<cv::Vec3b>(0, 0)[0], frame.index);
    previous = frame.index;
    std::this_thread::sleep_for(std::chrono::milliseconds(15));
  }
  EXPECT_EQ(previous, kFrames - 1);  // The last frame is delivered.
  EXPECT_EQ(delivered + skipped, kFrames);
  EXPECT_GT(skipped, kFrames / 3);  // About two of every three.
  EXPECT_EQ(source->EndNote(), "ended");
  // A caller faster than the source gets (nearly) every frame.
  auto fast = LatestOnly(AtFrameRate(std::make_unique<CountingSource>(20), 50));
  delivered = skipped = 0;
  while (fast->Next(&frame)) ++delivered, skipped += frame.skipped;
  EXPECT_EQ(delivered + skipped, 20);
  EXPECT_LE(skipped, 3);
  EXPECT_THROW(LatestOnly(nullptr), std::invalid_argument);
  EXPECT_THROW(AtFrameRate(std::make_unique<CountingSource>(1), 0),
               std::invalid_argument);
  // Destroyed before the end: the reader stops.
  auto unfinished =
      LatestOnly(AtFrameRate(std::make_unique<CountingSource>(1000), 100));
  ASSERT_TRUE(unfinished->Next(&frame));
  unfinished.reset();
}

// Played at its frame rate: the frames come no faster than it.
TEST(FrameSource, AtFrameRatePaces) {
  auto source = AtFrameRate(std::make_unique<CountingSource>(11), 100);
  EXPECT_DOUBLE_EQ(source->FramesPerSecond(), 100);
  const auto start = std::chrono::steady_clock::now();
  Frame frame;
  int n = 0;
  while (source->Next(&frame)) ++n;
  const double s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  EXPECT_EQ(n, 11);
  EXPECT_GE(s, 0.099);  // Ten periods after the first.
}

TEST(FrameSource, SideBySidePairsTwoSourcesInStep) {
  // Left: three frames; right: two, the second of another size.
  test::TempDir left, right;
  for (int i = 0; i < 3; ++i)
    cv::imwrite(left.File("l" + std::to_string(i) + ".png"),
                cv::Mat(20, 30, CV_8UC3, cv::Scalar(10 * i, 0, 0)));
  cv::imwrite(right.File("r0.png"),
              cv::Mat(20, 30, CV_8UC3, cv::Scalar(0, 99, 0)));
  cv::imwrite(right.File("r1.png"), cv::Mat(20, 32, CV_8UC3, cv::Scalar(0)));
  auto pair = SideBySide(OpenFrameSource(left.path().string()),
                         OpenFrameSource(right.path().string()));
  Frame frame;
  ASSERT_TRUE(pair->Next(&frame));
  EXPECT_EQ(frame.name, "l0.png");
  EXPECT_TRUE(frame.error.empty()) << frame.error;
  ASSERT_EQ(frame.image.size(), cv::Size(60, 20));
  EXPECT_EQ(frame.image.at<cv::Vec3b>(5, 40)[1], 99);  // The right half.
  ASSERT_TRUE(pair->Next(&frame));
  EXPECT_EQ(frame.name, "l1.png");
  EXPECT_TRUE(frame.image.empty());
  EXPECT_NE(frame.error.find("r1.png is 32x20"), std::string::npos)
      << frame.error;
  EXPECT_FALSE(pair->Next(&frame));  // The right frames ended.
  EXPECT_NE(pair->EndNote().find("ended before"), std::string::npos);
  EXPECT_NE(pair->Describe().find("right frames"), std::string::npos);
  EXPECT_THROW(SideBySide(nullptr, OpenFrameSource(right.path().string())),
               std::invalid_argument);
}

TEST(FrameSource, Errors) {
  test::TempDir dir;
  EXPECT_THROW(OpenFrameSource(dir.File("none.png")), std::runtime_error);
  EXPECT_THROW(OpenFrameSource(dir.path().string()), std::runtime_error);
  std::ofstream(dir.File("data.bin")) << "garbage bytes";
  try {
    OpenFrameSource(dir.File("data.bin"));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("data.bin"), std::string::npos);
  }
}

}  // namespace
}  // namespace scm
