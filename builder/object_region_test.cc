#include "builder/object_region.h"

#include <cmath>
#include <iterator>
#include <random>

#include <gtest/gtest.h>

namespace scm {
namespace {

// One 640x480 camera at the origin looking along +z (f = 500): 50 points of
// a unit cube 10 units away in front of it, 30 of a wall 20 away behind
// the cube, 20 of the cube's neighbours 4 units aside, one behind the
// camera. The photo observes all but the last.
// (The wall spans 12 units: a few of its points lie behind the cube.)
SfmModel Scene() {
  SfmModel model;
  SfmCamera camera;
  camera.camera_id = 1;
  camera.model = 1;  // PINHOLE, COLMAP's principal point (+0.5).
  camera.width = 640;
  camera.height = 480;
  camera.params = {500, 500, 320.5, 240.5};
  model.cameras[1] = camera;
  SfmImage image;
  image.image_id = 1;
  image.name = "photo.png";
  image.camera_id = 1;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  int64_t id = 0;
  auto add = [&](const Eigen::Vector3d& xyz) {
    SfmPoint p;
    p.point3D_id = ++id;
    p.xyz = xyz;
    model.points[id] = p;
    image.point3D_ids.push_back(id);
  };
  for (int i = 0; i < 50; ++i) add({u(rng), u(rng), 10 + u(rng)});
  for (int i = 0; i < 30; ++i) add({12 * u(rng), 12 * u(rng), 20});
  for (int i = 0; i < 20; ++i) add({4 + u(rng), u(rng), 10 + u(rng)});
  SfmPoint behind;
  behind.point3D_id = ++id;
  behind.xyz = {0, 0, -5};
  model.points[id] = behind;
  model.images[1] = image;
  return model;
}

// Adds a point with this id and position, observed by image 1.
void AddObservedPoint(int64_t id, const Eigen::Vector3d& xyz, SfmModel* model) {
  SfmPoint p;
  p.point3D_id = id;
  p.xyz = xyz;
  model->points[id] = p;
  model->images.at(1).point3D_ids.push_back(id);
}

TEST(KeepInsideRect, KeepsTheOutlinedObjectAlone) {
  SfmModel model = Scene();
  // The cube projects within 26 px of the centre (319.5, 239.5).
  const ObjectRect rect{"photo.png", 280, 200, 80, 80};
  const ObjectRegionReport r = KeepInsideRect(rect, &model);
  EXPECT_EQ(r.total, 101);
  // The cube, and the part of the wall behind it that the rectangle covers.
  EXPECT_GT(r.in_rect, 50);
  EXPECT_EQ(r.kept, 50);
  for (const auto& [id, p] : model.points) EXPECT_LE(id, 50);
  // Median depth ~10, the rectangle's half diagonal 56.6 px = 1.13 there.
  EXPECT_NEAR(r.near, 10 - 1.13, 0.2);
  EXPECT_NEAR(r.far, 10 + 1.5 * 1.13, 0.3);
  // The dropped points' observations are gone too.
  int observed = 0;
  for (const int64_t p : model.images.at(1).point3D_ids) observed += p >= 0;
  EXPECT_EQ(observed, 50);
}

// A table just under the cube (its underside is y = 0.5; y points down in
// the camera; the plane's band is 1% of the depth, 0.1): the table's points
// inside the rectangle and the depth slab go with the supporting plane.
TEST(KeepInsideRect, DropsTheSupportingPlane) {
  SfmModel model = Scene();
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> x(-4, 4), z(6, 16);
  for (int i = 0; i < 100; ++i) {
    const double xi = x(rng);
    AddObservedPoint(1000 + i, {xi, 0.65, z(rng)}, &model);
  }
  const ObjectRegionReport r =
      KeepInsideRect({"photo.png", 280, 200, 80, 80}, &model);
  EXPECT_TRUE(r.plane_found);
  EXPECT_GT(r.on_plane, 3);
  EXPECT_EQ(r.kept, 50);
  for (const auto& [id, p] : model.points) EXPECT_LE(id, 50);
}

// A flat object (a poster: 60 points on z = 10, inside the rectangle) holds
// most points, but not beyond the rectangle: it is the object, not a
// support.
TEST(KeepInsideRect, AnObjectsOwnFaceIsNotTheSupport) {
  SfmModel model = Scene();
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (auto it = model.points.begin(); it != model.points.end();)
    it = it->first <= 50 ? model.points.erase(it) : std::next(it);
  for (int i = 0; i < 60; ++i) {
    const double xi = u(rng);
    AddObservedPoint(2000 + i, {xi, u(rng), 10}, &model);
  }
  const ObjectRegionReport r =
      KeepInsideRect({"photo.png", 280, 200, 80, 80}, &model);
  EXPECT_FALSE(r.plane_found);
  EXPECT_EQ(r.kept, 60);
}

// A 60 cm table (300 points, z = 0) under a 10 cm box (100 points),
// cameras on a ring 40 cm out; `camera_height` their height (negative:
// below the table).
SfmModel TableScene(double camera_height, double table_half_width) {
  SfmModel model;
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> t(-table_half_width, table_half_width),
      b(-50, 50), h(0, 100);
  int64_t id = 0;
  for (int i = 0; i < 300; ++i) {
    SfmPoint p;
    p.point3D_id = ++id;
    p.xyz = {t(rng), t(rng), 0};
    model.points[id] = p;
  }
  for (int i = 0; i < 100; ++i) {
    SfmPoint p;
    p.point3D_id = ++id;
    p.xyz = {b(rng), b(rng), 5 + h(rng)};
    model.points[id] = p;
  }
  for (int k = 0; k < 12; ++k) {
    SfmImage image;
    image.image_id = k + 1;
    const double a = k * M_PI / 6;
    const Eigen::Vector3d centre(
        400 * std::cos(a), 400 * std::sin(a),
        (k % 2 ? camera_height : std::abs(camera_height)));
    image.cam_from_world.translation = -centre;  // Identity rotation.
    model.images[k + 1] = image;
  }
  return model;
}

TEST(RemoveSupportingPlane, DropsTheTableAlone) {
  SfmModel model = TableScene(300, 300);
  const SupportPlaneReport r = RemoveSupportingPlane(&model);
  EXPECT_TRUE(r.found);
  EXPECT_EQ(r.removed, 300);
  EXPECT_EQ(model.points.size(), 100u);
  for (const auto& [id, p] : model.points) EXPECT_GT(id, 300);
}

TEST(RemoveSupportingPlane, KeepsPlanesThatAreNotASupport) {
  // Cameras above and below it: not a support seen from above.
  SfmModel both_sides = TableScene(-300, 300);
  SupportPlaneReport r = RemoveSupportingPlane(&both_sides);
  EXPECT_FALSE(r.found);
  EXPECT_NEAR(r.camera_side_fraction, 0.5, 1e-9);
  EXPECT_EQ(both_sides.points.size(), 400u);
  // A plane no wider than the rest (a face of the object).
  SfmModel small = TableScene(300, 50);
  r = RemoveSupportingPlane(&small);
  EXPECT_FALSE(r.found);
  EXPECT_LT(r.spread_ratio, 1.25);
  EXPECT_EQ(small.points.size(), 400u);
}

TEST(KeepInsideRect, ClearErrors) {
  SfmModel model = Scene();
  EXPECT_THROW(KeepInsideRect({"other.png", 280, 200, 80, 80}, &model),
               std::runtime_error);
  EXPECT_THROW(KeepInsideRect({"photo.png", 700, 200, 80, 80}, &model),
               std::runtime_error);
  // Inside the frame but on nothing the photo observes.
  EXPECT_THROW(KeepInsideRect({"photo.png", 0, 0, 30, 30}, &model),
               std::runtime_error);
  EXPECT_THROW(KeepInsideRect({"photo.png", 280, 200, 0, 80}, &model),
               std::invalid_argument);
  EXPECT_THROW(KeepInsideRect({"", 280, 200, 80, 80}, &model),
               std::invalid_argument);
  // Nothing removed by a failed call.
  EXPECT_EQ(model.points.size(), 101u);
}

}  // namespace
}  // namespace scm
