#include "builder/affine_views.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "tests/test_util.h"

namespace scm {
namespace {

// A photo of a textured plane: random rectangles and discs of random grey,
// slightly blurred.
cv::Mat TexturedPhoto(std::mt19937& rng, cv::Size size = {480, 360}) {
  cv::Mat img(size, CV_8UC1, cv::Scalar(128));
  std::uniform_int_distribution<int> x(0, size.width), y(0, size.height),
      r(3, 22), g(0, 255);
  for (int i = 0; i < 500; ++i) {
    const cv::Point p(x(rng), y(rng));
    if (i % 2) {
      cv::circle(img, p, r(rng), cv::Scalar(g(rng)), cv::FILLED);
    } else {
      cv::rectangle(img, p, p + cv::Point(r(rng), r(rng)), cv::Scalar(g(rng)),
                    cv::FILLED);
    }
  }
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
  return img;
}

cv::Point2d Apply(const cv::Matx23d& m, const cv::Point2d& p) {
  return {m(0, 0) * p.x + m(0, 1) * p.y + m(0, 2),
          m(1, 0) * p.x + m(1, 1) * p.y + m(1, 2)};
}

// The brightest pixel's position, refined by a parabola in x and y.
cv::Point2d PeakOf(const cv::Mat& img) {
  cv::Point at;
  cv::minMaxLoc(img, nullptr, nullptr, nullptr, &at);
  auto refine = [&](double a, double b, double c) {
    const double den = a - 2 * b + c;
    return den == 0 ? 0.0 : 0.5 * (a - c) / den;
  };
  const auto v = [&](int yy, int xx) {
    return static_cast<double>(img.at<uint8_t>(yy, xx));
  };
  return {at.x + refine(v(at.y, at.x - 1), v(at.y, at.x), v(at.y, at.x + 1)),
          at.y + refine(v(at.y - 1, at.x), v(at.y, at.x), v(at.y + 1, at.x))};
}

TEST(SimulateTilt, MapsPixelsAsItsAffineSays) {
  // A bright blob moves where warped_from_input sends its centre.
  const cv::Point2d blob(173.0, 91.0);
  cv::Mat img(240, 320, CV_8UC1, cv::Scalar(0));
  cv::circle(img, cv::Point(173, 91), 6, cv::Scalar(255), cv::FILLED);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 4.0);
  for (double tilt : {1.0, 1.4142135623730951, 2.0, 4.0}) {
    for (double phi : {0.0, 36.0, 100.0, 170.0}) {
      const SimulatedView v = SimulateTilt(img, tilt, phi);
      const cv::Point2d expected = Apply(v.warped_from_input, blob);
      const cv::Point2d peak = PeakOf(v.image);
      EXPECT_NEAR(peak.x, expected.x, 0.6) << "tilt " << tilt << " phi " << phi;
      EXPECT_NEAR(peak.y, expected.y, 0.6) << "tilt " << tilt << " phi " << phi;
      // The compression: the affine's determinant is 1 / tilt.
      const double det = v.warped_from_input(0, 0) * v.warped_from_input(1, 1) -
                         v.warped_from_input(0, 1) * v.warped_from_input(1, 0);
      EXPECT_NEAR(det, 1 / tilt, 0.01 / tilt);
      // The whole image stays on the canvas.
      for (const cv::Point2d c : {cv::Point2d(0, 0), cv::Point2d(319, 0),
                                  cv::Point2d(0, 239), cv::Point2d(319, 239)}) {
        const cv::Point2d w = Apply(v.warped_from_input, c);
        EXPECT_GE(w.x, -0.6);
        EXPECT_GE(w.y, -0.6);
        EXPECT_LE(w.x, v.image.cols - 0.4);
        EXPECT_LE(w.y, v.image.rows - 0.4);
      }
    }
  }
  EXPECT_THROW(SimulateTilt(img, 0.5, 0), std::invalid_argument);
}

TEST(SimulatedTilts, SamplesAsiftsRotations) {
  AffineViewOptions options;
  const auto tilts = SimulatedTilts(options);
  // 180 / (72 / t) rotations per tilt, rounded up: 4, 5 and 8 (2 sqrt 2:
  // a step of 25.5 degrees).
  int n[3] = {0, 0, 0};
  for (const auto& [t, phi] : tilts) {
    EXPECT_GE(phi, 0);
    EXPECT_LT(phi, 180);
    for (int k = 0; k < 3; ++k) n[k] += std::abs(t - options.tilts[k]) < 1e-12;
  }
  EXPECT_EQ(n[0], 4);
  EXPECT_EQ(n[1], 5);
  EXPECT_EQ(n[2], 8);
  options.tilts = {0.9};
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

// A one-photo "reconstruction" of a textured plane: every keypoint of the
// photo a 3D point with its own descriptor as its one representative.
struct PlaneScene {
  cv::Mat photo;
  FeatureSet features;
  SfmModel sfm;
  TrackCollapseReport tracks;
};

PlaneScene MakePlaneScene(std::mt19937& rng, const FeatureOptions& options) {
  PlaneScene s;
  s.photo = TexturedPhoto(rng);
  s.features = ExtractFeatures(s.photo, options);
  SfmImage image;
  image.image_id = 1;
  image.name = "plane.png";
  for (size_t k = 0; k < s.features.size(); ++k) {
    const Keypoint& kp = s.features.keypoints[k];
    image.points2D.push_back({kp.x, kp.y});
    image.point3D_ids.push_back(static_cast<int64_t>(k) + 100);
    CollapsedPoint p;
    p.point3D_id = static_cast<int64_t>(k) + 100;
    p.xyz = Eigen::Vector3d(kp.x, kp.y, 500);
    Representative r;
    std::copy(s.features.descriptors.row(k).data(),
              s.features.descriptors.row(k).data() + 128, r.descriptor.begin());
    r.image_id = 1;
    r.direction = -p.xyz.normalized();
    r.cluster_size = 1;
    p.representatives.push_back(r);
    s.tracks.points.push_back(p);
  }
  s.sfm.images[1] = image;
  return s;
}

// Correct nearest-neighbour matches (ratio 0.8) of `frame` against the
// points' representatives: the match's point, mapped by frame_from_photo,
// within 3 pixels of the frame's keypoint.
int CorrectMatches(const PlaneScene& s, const FeatureSet& frame,
                   const cv::Matx23d& frame_from_photo) {
  std::vector<const uint8_t*> rows;
  std::vector<int> point_of_row;
  for (size_t i = 0; i < s.tracks.points.size(); ++i) {
    for (const Representative& r : s.tracks.points[i].representatives) {
      rows.push_back(r.descriptor.data());
      point_of_row.push_back(static_cast<int>(i));
    }
  }
  int correct = 0;
  for (size_t k = 0; k < frame.size(); ++k) {
    const uint8_t* q = frame.descriptors.row(k).data();
    int64_t best = INT64_MAX, second = INT64_MAX;
    int best_point = -1;
    // The second nearest of another point (a point's own rows are alike).
    for (size_t j = 0; j < rows.size(); ++j) {
      int64_t d = 0;
      for (int c = 0; c < 128; ++c) {
        const int e = static_cast<int>(q[c]) - rows[j][c];
        d += e * e;
      }
      if (d < best) {
        if (point_of_row[j] != best_point) second = best;
        best = d;
        best_point = point_of_row[j];
      } else if (d < second && point_of_row[j] != best_point) {
        second = d;
      }
    }
    if (best_point < 0 || best > 0.64 * second) continue;
    const Keypoint& kp = s.features.keypoints[best_point];
    const cv::Point2d w = Apply(frame_from_photo, {kp.x, kp.y});
    const Keypoint& f = frame.keypoints[k];
    correct += std::hypot(w.x - f.x, w.y - f.y) < 3;
  }
  return correct;
}

TEST(AddAffineViews, ObliqueRepresentativesMatchAnObliqueView) {
  auto& rng = test::TestRng();
  FeatureOptions features;
  features.max_num_features = 1500;
  PlaneScene scene = MakePlaneScene(rng, features);
  ASSERT_GT(scene.features.size(), 300u);

  // The plane seen 66 degrees away (a tilt of 2.5) along a direction the
  // simulation does not sample exactly, a little smaller: an affine map of
  // the photo.
  const double tilt = 2.5, phi = 20 * M_PI / 180, scale = 0.9;
  const cv::Matx22d rot(std::cos(phi), -std::sin(phi), std::sin(phi),
                        std::cos(phi));
  const cv::Matx22d lin = cv::Matx22d(scale / tilt, 0, 0, scale) * rot;
  const cv::Matx23d frame_from_photo(lin(0, 0), lin(0, 1), 160, lin(1, 0),
                                     lin(1, 1), 20);
  cv::Mat smooth, frame_img;
  cv::GaussianBlur(scene.photo, smooth, cv::Size(0, 0), 0.8 * tilt);
  cv::warpAffine(smooth, frame_img, frame_from_photo, cv::Size(480, 400),
                 cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(128));
  const FeatureSet frame = ExtractFeatures(frame_img, features);
  const int plain = CorrectMatches(scene, frame, frame_from_photo);

  const AffineViewOptions options;
  const AffineViewReport report = AddAffineViews(
      scene.sfm, [&](int64_t) { return scene.photo; },
      [&](int64_t) -> const std::vector<Keypoint>& {
        return scene.features.keypoints;
      },
      features, options, TrackCollapseOptions(), &scene.tracks);
  EXPECT_EQ(report.num_photos, 1);
  EXPECT_EQ(report.num_simulated_views, 17);
  EXPECT_GT(report.num_descriptors, 1000);
  EXPECT_GT(report.num_points_gained, 100);
  for (const CollapsedPoint& p : scene.tracks.points) {
    EXPECT_LE(p.representatives.size(), 1u + options.max_per_point);
    for (const Representative& r : p.representatives) {
      EXPECT_EQ(r.image_id, 1);
      EXPECT_NEAR(r.direction.norm(), 1, 1e-9);
    }
  }
  // Measured: 2 correct matches plain, 14 with the oblique
  // representatives (seeded texture; one photo, so each needs three
  // simulated views that agree).
  const int with_affine = CorrectMatches(scene, frame, frame_from_photo);
  EXPECT_GE(with_affine, 3 * plain)
      << "plain " << plain << ", with affine views " << with_affine;
  EXPECT_GE(with_affine, 10);
}

}  // namespace
}  // namespace scm
