#include "tests/synth/mesh.h"

#include <fstream>

#include <gtest/gtest.h>

#include "tests/synth/render.h"
#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm::synth {
namespace {

// A closed mesh's outward normals: the signed volume is positive.
double SignedVolume(const TexturedMesh& m) {
  double v = 0;
  for (const Triangle& t : m.triangles) {
    v += m.vertices[t.v[0]].dot(m.vertices[t.v[1]].cross(m.vertices[t.v[2]])) /
         6;
  }
  return v;
}

TEST(Meshes, BoxAndCylinderGeometry) {
  const TexturedMesh box = MakeBox({120, 90, 160}, 1);
  EXPECT_EQ(box.triangles.size(), 12u);
  EXPECT_NEAR(SignedVolume(box), 120.0 * 90 * 160, 1e-6);
  EXPECT_LT((box.Min() - Eigen::Vector3d(-60, -45, 0)).norm(), 1e-12);
  EXPECT_NEAR(box.Diameter(), std::sqrt(120.0 * 120 + 90 * 90 + 160 * 160),
              1e-9);
  const TexturedMesh cyl = MakeCylinder(50, 100, 64, 1);
  const double polygon_area = 0.5 * 64 * 50 * 50 * std::sin(2 * M_PI / 64);
  EXPECT_NEAR(SignedVolume(cyl), polygon_area * 100, 1e-6);
}

TEST(LoadObj, HouseFile) {
  const TexturedMesh house = LoadObj("tests/synth/data/house.obj", 1);
  EXPECT_EQ(house.vertices.size(), 10u);
  EXPECT_EQ(house.triangles.size(), 2u * 7 + 2);
  EXPECT_GT(SignedVolume(house), 0);  // Consistently outward.
  ObjectSpec spec;
  spec.shape = "obj";
  spec.obj_path = "tests/synth/data/house.obj";
  spec.dimensions = {150, 150, 150};
  const TexturedMesh scaled = MakeObject(spec);
  EXPECT_NEAR((scaled.Max() - scaled.Min()).maxCoeff(), 150, 1e-9);
  EXPECT_NEAR(scaled.Min().z(), 0, 1e-12);
  // It renders.
  FrameBuffer buffer(640, 480);
  buffer.Clear(cv::Vec3f(0, 0, 0));
  RenderMesh(scaled, LookAt({300, -400, 300}, {0, 0, 70}, {0, 0, 1}),
             CameraIntrinsics::Pinhole(640, 480, 600), Lighting(), 1, &buffer);
  EXPECT_GT(cv::countNonZero(buffer.ids() == 1), 5000);
}

TEST(LoadObj, Errors) {
  test::TempDir dir;
  EXPECT_THROW(LoadObj(dir.File("none.obj"), 1), std::runtime_error);
  std::ofstream(dir.File("bad.obj")) << "v 0 0 0\nv 1 0 0\nf 1 2 7\n";
  try {
    LoadObj(dir.File("bad.obj"), 1);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.obj:3"), std::string::npos)
        << e.what();
  }
  std::ofstream(dir.File("empty.obj")) << "# nothing\n";
  EXPECT_THROW(LoadObj(dir.File("empty.obj"), 1), std::runtime_error);
}

}  // namespace
}  // namespace scm::synth
