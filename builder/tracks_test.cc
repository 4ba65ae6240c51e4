#include "builder/tracks.h"

#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

// A random unit RootSIFT-like descriptor quantized x512.
std::array<uint8_t, 128> RandomDescriptor(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  std::array<double, 128> d;
  double norm = 0;
  for (double& v : d) {
    v = u(rng) * u(rng);
    norm += v * v;
  }
  std::array<uint8_t, 128> q;
  for (int i = 0; i < 128; ++i)
    q[i] = static_cast<uint8_t>(std::lround(512 * d[i] / std::sqrt(norm)));
  return q;
}

std::array<uint8_t, 128> Perturb(const std::array<uint8_t, 128>& d, int amount,
                                 std::mt19937& rng) {
  std::uniform_int_distribution<int> u(-amount, amount);
  std::array<uint8_t, 128> out;
  for (int i = 0; i < 128; ++i)
    out[i] = static_cast<uint8_t>(std::clamp(d[i] + u(rng), 0, 255));
  return out;
}

TEST(DescriptorMedoid, PicksTheCentralObservation) {
  auto& rng = test::TestRng();
  const auto base = RandomDescriptor(rng);
  std::vector<std::array<uint8_t, 128>> obs = {Perturb(base, 20, rng),
                                               Perturb(base, 20, rng), base,
                                               Perturb(base, 20, rng)};
  // An outlier observation does not move the medoid off the cluster.
  obs.push_back(RandomDescriptor(rng));
  std::vector<const uint8_t*> rows;
  for (const auto& o : obs) rows.push_back(o.data());
  EXPECT_EQ(DescriptorMedoid(rows), 2);
}

TEST(DescriptorKMedoids, SplitsOnSpread) {
  auto& rng = test::TestRng();
  const auto a = RandomDescriptor(rng), b = RandomDescriptor(rng);
  std::vector<std::array<uint8_t, 128>> obs;
  for (int i = 0; i < 4; ++i) obs.push_back(Perturb(a, 6, rng));
  for (int i = 0; i < 4; ++i) obs.push_back(Perturb(b, 6, rng));
  std::vector<const uint8_t*> rows;
  for (const auto& o : obs) rows.push_back(o.data());
  TrackCollapseOptions options;
  std::vector<int> assignment;
  const std::vector<int> medoids =
      DescriptorKMedoids(rows, options, &assignment);
  ASSERT_EQ(medoids.size(), 2u);
  for (int i = 1; i < 4; ++i) EXPECT_EQ(assignment[i], assignment[0]);
  for (int i = 5; i < 8; ++i) EXPECT_EQ(assignment[i], assignment[4]);
  EXPECT_NE(assignment[0], assignment[4]);
  // A tight track stays whole.
  std::vector<const uint8_t*> tight(rows.begin(), rows.begin() + 4);
  EXPECT_EQ(DescriptorKMedoids(tight, options, &assignment).size(), 1u);
  // max_representatives = 1 never splits.
  options.max_representatives = 1;
  EXPECT_EQ(DescriptorKMedoids(rows, options, &assignment).size(), 1u);
}

TEST(CollapseTracks, FiltersAndViewVectors) {
  auto& rng = test::TestRng();
  SfmModel model;
  model.cameras[1] = SfmCamera{1, 1, 640, 480, {500, 500, 320, 240}};
  // Four cameras on the +x side of the origin, 5 units away.
  for (int i = 1; i <= 4; ++i) {
    SfmImage im;
    im.image_id = i;
    im.name = "img" + std::to_string(i);
    im.camera_id = 1;
    const Eigen::Vector3d eye(5, 0.2 * i, 0);
    im.cam_from_world =
        LookAt(eye, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
    im.points2D.resize(10);
    im.point3D_ids.assign(10, -1);
    model.images[i] = im;
  }
  std::map<int64_t, DescriptorMatrix> descriptors;
  const auto base = RandomDescriptor(rng);
  for (int i = 1; i <= 4; ++i) {
    descriptors[i] = DescriptorMatrix(10, 128);
    for (int r = 0; r < 10; ++r) {
      const auto d = Perturb(base, 4, rng);
      std::copy(d.begin(), d.end(), descriptors[i].row(r).data());
    }
  }
  auto add_point = [&](int64_t id, const Eigen::Vector3d& xyz, int track,
                       double error) {
    SfmPoint p;
    p.point3D_id = id;
    p.xyz = xyz;
    p.error = error;
    for (int i = 1; i <= track; ++i)
      p.track.push_back({i, static_cast<uint32_t>(id)});
    model.points[id] = p;
  };
  add_point(0, {0.1, 0, 0}, 4, 0.5);   // kept
  add_point(1, {0, 0.1, 0}, 2, 0.5);   // too short
  add_point(2, {0, 0, 0.1}, 4, 5.0);   // reprojection error too high
  add_point(3, {50, 0, 0}, 4, 0.5);    // far off the object
  add_point(4, {-0.1, 0, 0}, 3, 0.5);  // kept
  add_point(5, {0, -0.1, 0}, 3, 0.5);  // kept
  TrackCollapseOptions options;
  const TrackCollapseReport r = CollapseTracks(
      model,
      [&](int64_t id) -> const DescriptorMatrix& { return descriptors.at(id); },
      options);
  ASSERT_EQ(r.points.size(), 3u);
  EXPECT_EQ(r.dropped_short, 1);
  EXPECT_EQ(r.dropped_error, 1);
  EXPECT_EQ(r.dropped_off_object, 1);
  const CollapsedPoint& p = r.points[0];
  EXPECT_EQ(p.point3D_id, 0);
  ASSERT_EQ(p.representatives.size(), 1u);
  const Representative& rep = p.representatives[0];
  // The view vector points from the point to the medoid's camera.
  const Eigen::Vector3d centre =
      model.images.at(rep.image_id).cam_from_world.SourceCentreOfTarget();
  EXPECT_LT((rep.direction - (centre - p.xyz).normalized()).norm(), 1e-12);
  EXPECT_NEAR(rep.direction.norm(), 1.0, 1e-12);
  EXPECT_GT(rep.direction.x(), 0.9);
  // The representative is one of the observations, byte for byte.
  const auto& d = descriptors.at(rep.image_id);
  EXPECT_TRUE(std::equal(rep.descriptor.begin(), rep.descriptor.end(),
                         d.row(0).data()));

  // The mean representation: the observations' mean at the medoid's norm,
  // with the medoid's view vector and camera.
  options.representation = TrackCollapseOptions::Representation::kMean;
  const TrackCollapseReport m = CollapseTracks(
      model,
      [&](int64_t id) -> const DescriptorMatrix& { return descriptors.at(id); },
      options);
  ASSERT_EQ(m.points.size(), 3u);
  const Representative& mean_rep = m.points[0].representatives[0];
  EXPECT_EQ(mean_rep.image_id, rep.image_id);
  EXPECT_EQ(mean_rep.direction, rep.direction);
  Eigen::VectorXd expected = Eigen::VectorXd::Zero(128), medoid(128);
  for (int i = 1; i <= 4; ++i)
    for (int k = 0; k < 128; ++k) expected(k) += descriptors.at(i)(0, k);
  for (int k = 0; k < 128; ++k) medoid(k) = rep.descriptor[k];
  expected *= medoid.norm() / expected.norm();
  for (int k = 0; k < 128; ++k) {
    EXPECT_NEAR(mean_rep.descriptor[k], expected(k), 0.5001) << k;
  }
}

}  // namespace
}  // namespace scm
