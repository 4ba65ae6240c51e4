// The builder on real photographs from ../shared/data (skipped where the
// data is absent). Thresholds from the builder issue.
#include <algorithm>
#include <filesystem>

#include <map>

#include <gtest/gtest.h>

#include "builder/build.h"
#include "common/ground_truth.h"
#include "common/model.h"
#include "tests/test_util.h"

namespace scm {
namespace {

const std::string kData = "../shared/data/";

struct CameraAgreement {
  int matched = 0;
  double median_centre_error = 0;  // In ground-truth units.
  double median_rotation_deg = 0;
  double median_distance = 0;  // Camera to object centre, GT units.
  double scale = 0;            // Ground truth units per model unit.
  // Per photo: the centre error as a fraction of its distance, and the
  // rotation error (degrees).
  std::map<std::string, std::pair<double, double>> per_photo;
};

// Aligns the model's camera centres to the ground truth by a similarity.
CameraAgreement CompareCameras(const ObjectModel& model,
                               const GroundTruthCameras& truth) {
  std::vector<Eigen::Vector3d> model_centres, gt_centres;
  std::vector<const ModelCamera*> cams;
  std::vector<const GroundTruthCamera*> gts;
  for (const ModelCamera& c : model.cameras) {
    const GroundTruthCamera* gt = truth.Find(c.name);
    if (!gt) continue;
    model_centres.push_back(c.cam_from_object.SourceCentreOfTarget());
    gt_centres.push_back(gt->cam_from_world.SourceCentreOfTarget());
    cams.push_back(&c);
    gts.push_back(gt);
  }
  CameraAgreement a;
  a.matched = static_cast<int>(cams.size());
  const auto gt_from_model = EstimateSim3dUmeyama(model_centres, gt_centres);
  if (!gt_from_model) return a;
  a.scale = gt_from_model->scale;
  const Eigen::Vector3d object_centre =
      *gt_from_model * Eigen::Vector3d::Zero();
  std::vector<double> centre_err, rot_err, dist;
  for (size_t i = 0; i < cams.size(); ++i) {
    centre_err.push_back(
        (*gt_from_model * model_centres[i] - gt_centres[i]).norm());
    const Rigid3d aligned =
        gt_from_model->TransformCamFromSource(cams[i]->cam_from_object);
    rot_err.push_back(
        RotationAngleDeg(aligned.rotation, gts[i]->cam_from_world.rotation));
    dist.push_back((gt_centres[i] - object_centre).norm());
    a.per_photo[cams[i]->name] = {centre_err.back() / dist.back(),
                                  rot_err.back()};
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  a.median_centre_error = median(centre_err);
  a.median_rotation_deg = median(rot_err);
  a.median_distance = median(dist);
  return a;
}

TEST(RunBuildRealData, SquirrelTurntable) {
  const std::string dir = kData + "squirrel_turntable";
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << dir << " not present";
  test::TempDir tmp;
  BuildOptions options;
  options.images_dir = dir + "/images";
  options.out = tmp.File("squirrel.scm");
  const BuildReport report = RunBuild(options, nullptr);
  EXPECT_GE(report.num_registered, 34) << "of 36";
  EXPECT_EQ(report.up_source, "ring");
  const ObjectModel model = ReadModel(options.out);
  const CameraAgreement a =
      CompareCameras(model, ReadCamsTxt(dir + "/cams.txt"));
  EXPECT_GE(a.matched, 34);
  // The nominal turntable calibration is itself approximate: report the
  // figure, and check it is of the right order.
  std::cerr << "squirrel_turntable: median camera centre error "
            << 100 * a.median_centre_error / a.median_distance
            << "% of the camera-object distance; median rotation error "
            << a.median_rotation_deg << " deg\n";
  EXPECT_LT(a.median_centre_error, 0.05 * a.median_distance);
}

TEST(RunBuildRealData, DtuScan37) {
  const std::string dir = kData + "dtu_scan37";
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << dir << " not present";
  test::TempDir tmp;
  BuildOptions options;
  options.images_dir = dir + "/images";
  options.out = tmp.File("dtu.scm");
  // Metric scale from one known distance between two camera centres (here
  // taken from the benchmark's calibration, in millimetres; the two photos
  // farthest apart, as a user measuring by hand would choose): the model's
  // size must then match the ground truth within 1%.
  const GroundTruthCameras truth = ReadCamsTxt(dir + "/cams.txt");
  KnownDistance known;
  for (const GroundTruthCamera& c0 : truth.cameras) {
    for (const GroundTruthCamera& c1 : truth.cameras) {
      const double d = (c0.cam_from_world.SourceCentreOfTarget() -
                        c1.cam_from_world.SourceCentreOfTarget())
                           .norm();
      if (d > known.distance) known = {c0.name, c1.name, d, "mm"};
    }
  }
  options.frame.known_distance = known;
  const BuildReport report = RunBuild(options, nullptr);
  EXPECT_GE(report.num_registered, 45) << "of 49";
  const ObjectModel model = ReadModel(options.out);
  EXPECT_EQ(model.units, "mm");
  const CameraAgreement a = CompareCameras(model, truth);
  EXPECT_GE(a.matched, 45);
  std::cerr << "dtu_scan37 with --known-distance " << known.image_a << " "
            << known.image_b << " " << known.distance
            << " mm: model size / true size = " << 1 / a.scale << "\n";
  EXPECT_NEAR(a.scale, 1.0, 0.01);
  std::cerr << "dtu_scan37: median camera centre error "
            << a.median_centre_error
            << " mm = " << 100 * a.median_centre_error / a.median_distance
            << "% of the camera-object distance; median rotation error "
            << a.median_rotation_deg << " deg\n";
  EXPECT_LT(a.median_centre_error, 0.01 * a.median_distance);
}

// The temple (16 photos on a ring, low texture): the mapper leaves three
// out (measured 2026-12-22: templeSR0003, 0004 and 0014, a group linked to
// the rest by 15-57 verified matches); the second pass registers them, and
// without it each is named with its reason.
TEST(RunBuildRealData, TempleEveryPhotoRegisteredOrExplained) {
  const std::string dir = kData + "temple_sparse_ring";
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << dir << " not present";
  test::TempDir tmp;
  BuildOptions options;
  options.images_dir = dir + "/images";
  options.out = tmp.File("temple.scm");
  const BuildReport report = RunBuild(options, nullptr);
  EXPECT_EQ(report.num_registered, 16);
  EXPECT_TRUE(report.unregistered.empty());
  const ObjectModel model = ReadModel(options.out);
  const CameraAgreement a =
      CompareCameras(model, ReadCamsTxt(dir + "/cams.txt"));
  EXPECT_EQ(a.matched, 16);
  std::cerr << "temple_sparse_ring: median camera centre error "
            << 100 * a.median_centre_error / a.median_distance
            << "% of the camera-object distance; median rotation error "
            << a.median_rotation_deg << " deg\n";

  options.sfm.retry_unregistered = false;
  options.out = tmp.File("temple_first_pass.scm");
  const BuildReport first = RunBuild(options, nullptr);
  EXPECT_EQ(first.num_registered, 13);
  const CameraAgreement b =
      CompareCameras(ReadModel(options.out), ReadCamsTxt(dir + "/cams.txt"));
  std::cerr << "first pass alone: median camera centre error "
            << 100 * b.median_centre_error / b.median_distance
            << "%; median rotation error " << b.median_rotation_deg << " deg\n";
  ASSERT_EQ(first.unregistered.size(), 3u);
  // The photos the second pass adds (the first pass's cameras stay fixed):
  // rotations no worse than the worst of the first pass's, centres within
  // 2.5% of the distance. Measured 2026-12-22: 0.85-2.02% and 1.06-1.40
  // degrees against the first pass's median 0.94% / 1.33 degrees and worst
  // 1.76% / 1.95 degrees (with cams.txt's calibration, --camera: 0.57-1.07%
  // against a worst of 2.69%).
  double worst_centre = 0, worst_rotation = 0;
  for (const auto& [name, e] : b.per_photo) {
    worst_centre = std::max(worst_centre, e.first);
    worst_rotation = std::max(worst_rotation, e.second);
  }
  std::cerr << "first pass worst: centre error " << 100 * worst_centre
            << "%, rotation error " << worst_rotation << " deg\n";
  for (const UnregisteredPhoto& p : first.unregistered) {
    std::cerr << p.name << ": " << p.reason << "\n";
    EXPECT_NE(p.reason.find("too weak a link"), std::string::npos) << p.name;
    ASSERT_TRUE(a.per_photo.count(p.name)) << p.name;
    const auto [centre, rotation] = a.per_photo.at(p.name);
    std::cerr << "  registered by the second pass: centre error "
              << 100 * centre << "%, rotation error " << rotation << " deg\n";
    EXPECT_LT(centre, 0.025)
        << p.name << " (first pass worst: " << 100 * worst_centre << "%)";
    EXPECT_LE(rotation, worst_rotation) << p.name;
  }
}

}  // namespace
}  // namespace scm
