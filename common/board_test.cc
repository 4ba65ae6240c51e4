#include "common/board.h"

#include <cmath>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/file_util.h"
#include "tests/test_util.h"

namespace scm {
namespace {

// Where DrawBoard puts a board point on the page.
Eigen::Vector2d PagePixel(const BoardSpec& spec, const Eigen::Vector3d& p,
                          double ppm) {
  return Eigen::Vector2d((p.x() + spec.margin_mm) * ppm - 0.5,
                         (p.y() + spec.margin_mm) * ppm - 0.5);
}

TEST(Board, DetectsEveryCornerOfTheFlatPageWhereTheFrameSaysItIs) {
  const BoardSpec spec;
  const double ppm = 4.0;
  const cv::Mat page = DrawBoard(spec, ppm);
  EXPECT_EQ(page.cols,
            std::lround((spec.WidthMm() + 2 * spec.margin_mm) * ppm));
  EXPECT_EQ(page.rows,
            std::lround((spec.HeightMm() + 2 * spec.margin_mm) * ppm));
  const BoardDetection d = DetectBoard(page, spec);
  EXPECT_EQ(d.num_markers, spec.squares_x * spec.squares_y / 2);
  ASSERT_EQ(d.num_chessboard_corners, spec.NumCorners());
  ASSERT_EQ(static_cast<int>(d.corners.size()),
            spec.NumCorners() + d.num_markers);
  for (const BoardCorner& c : d.corners) {
    if (c.id < spec.NumCorners()) {
      EXPECT_LT((c.board - spec.Corner(c.id)).norm(), 1e-4);
    }
    const Eigen::Vector2d expected = PagePixel(spec, c.board, ppm);
    EXPECT_LT((c.pixel - expected).norm(), 0.1)
        << "corner " << c.id << " at " << c.pixel.transpose() << ", expected "
        << expected.transpose();
  }
}

TEST(Board, CornersOfBlurredLowResolutionPagesAreUnbiased) {
  // Pages rendered at 8x and averaged down (a camera's area sampling), then
  // blurred: the mean offset measures the detector's pixel convention.
  const BoardSpec spec;
  for (double ppm : {2.0, 3.0}) {
    cv::Mat big = DrawBoard(spec, ppm * 8), page;
    cv::resize(big, page, cv::Size(), 1.0 / 8, 1.0 / 8, cv::INTER_AREA);
    for (double sigma : {0.7, 1.5}) {
      cv::Mat image;
      cv::GaussianBlur(page, image, cv::Size(), sigma);
      const BoardDetection d = DetectBoard(image, spec);
      ASSERT_EQ(d.num_chessboard_corners, spec.NumCorners());
      Eigen::Vector2d mean = Eigen::Vector2d::Zero();
      for (const BoardCorner& c : d.corners)
        mean += c.pixel - PagePixel(spec, c.board, ppm);
      mean /= d.corners.size();
      EXPECT_LT(mean.norm(), 0.05) << "ppm " << ppm << " sigma " << sigma;
    }
  }
}

TEST(Board, FindsNothingWithoutABoardAndAcceptsAnyPixelFormat) {
  cv::Mat noise(480, 640, CV_8UC3);
  cv::randu(noise, 0, 255);
  EXPECT_TRUE(DetectBoard(noise, BoardSpec()).corners.empty());
  EXPECT_TRUE(DetectBoard(cv::Mat(), BoardSpec()).corners.empty());
  const BoardSpec spec;
  const cv::Mat page = DrawBoard(spec, 3.0);
  cv::Mat page16, bgra;
  page.convertTo(page16, CV_16U, 257);
  cv::cvtColor(page, bgra, cv::COLOR_GRAY2BGRA);
  EXPECT_EQ(DetectBoard(page16, spec).num_chessboard_corners,
            spec.NumCorners());
  EXPECT_EQ(DetectBoard(bgra, spec).num_chessboard_corners, spec.NumCorners());
  // Another board's markers are not this board's corners.
  BoardSpec other = spec;
  other.dictionary = "DICT_6X6_100";
  EXPECT_TRUE(DetectBoard(page, other).corners.empty());
}

TEST(Board, YamlRoundTripsAndBadFilesAreRejectedByName) {
  test::TempDir dir;
  BoardSpec spec;
  spec.squares_x = 10;
  spec.squares_y = 7;
  spec.square_mm = 24.5;
  spec.marker_mm = 18.25;
  spec.dictionary = "DICT_4X4_50";
  spec.margin_mm = 5;
  spec.dpi = 600;
  WriteBoard(dir.File("board.yaml"), spec);
  const BoardSpec back = ReadBoard(dir.File("board.yaml"));
  EXPECT_EQ(back.squares_x, 10);
  EXPECT_EQ(back.squares_y, 7);
  EXPECT_DOUBLE_EQ(back.square_mm, 24.5);
  EXPECT_DOUBLE_EQ(back.marker_mm, 18.25);
  EXPECT_EQ(back.dictionary, "DICT_4X4_50");
  EXPECT_DOUBLE_EQ(back.margin_mm, 5);
  EXPECT_EQ(back.dpi, 600);

  const std::string good = ReadFileBytes(dir.File("board.yaml"));
  auto rejects = [&](const std::string& contents, const std::string& what) {
    try {
      ParseBoard(contents, "b.yaml");
      ADD_FAILURE() << "accepted: " << contents;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("b.yaml"), std::string::npos);
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos)
          << e.what() << " for: " << contents;
    }
  };
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  rejects(replace("type: charuco", "type: chessboard"), "not a board file");
  rejects(replace("squares_x: 10", "squares_z: 10"), "squares_x");
  rejects(replace("square_mm: 24.5", "square_mm: wide"), "square_mm");
  rejects(replace("marker_mm: 18.25", "marker_mm: 30"), "marker_mm");
  rejects(replace("DICT_4X4_50", "DICT_9X9_1"), "unknown dictionary");
  rejects(replace("squares_x: 10", "squares_x: 15"), "do not fit");
  rejects(replace("squares_y: 7", "squares_y: 7.5"), "integer");
  rejects(good.substr(0, good.find("\nsquare_mm")), "missing 'square_mm'");
  rejects(std::string("type: charuco\0", 14), "binary");
  rejects("type: [charuco, 2", "cannot parse");
  EXPECT_THROW(ReadBoard(dir.File("absent.yaml")), std::runtime_error);
}

TEST(Board, PngPrintsAtItsTrueSize) {
  BoardSpec spec;
  spec.dpi = 150;
  const std::string png = EncodeBoardPng(spec);
  const cv::Mat page = cv::imdecode(std::vector<uchar>(png.begin(), png.end()),
                                    cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(page.empty());
  const double ppm = 150 / 25.4;
  EXPECT_EQ(page.cols,
            std::lround((spec.WidthMm() + 2 * spec.margin_mm) * ppm));
  // The pHYs chunk follows IHDR and records 5906 pixels per metre.
  ASSERT_GT(png.size(), 54u);
  EXPECT_EQ(png.substr(37, 4), "pHYs");
  const auto u32 = [&](size_t at) {
    uint32_t v = 0;
    for (int k = 0; k < 4; ++k)
      v = (v << 8) | static_cast<uint8_t>(png[at + k]);
    return v;
  };
  EXPECT_EQ(u32(41), 5906u);
  EXPECT_EQ(u32(45), 5906u);
  EXPECT_EQ(png[49], 1);
  EXPECT_EQ(DetectBoard(page, spec).num_chessboard_corners, spec.NumCorners());
}

}  // namespace
}  // namespace scm
