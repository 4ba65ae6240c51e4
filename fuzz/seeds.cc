#include "fuzz/seeds.h"

#include <filesystem>
#include <fstream>

#include "builder/colmap_database.h"
#include "builder/colmap_runner.h"
#include "common/camera.h"
#include "common/file_util.h"
#include "common/model.h"
#include "fuzz/fuzz_inputs.h"
#include "tests/legacy_model.h"

namespace scm::fuzz {
namespace {

namespace fs = std::filesystem;

ObjectModel SeedModel(int num_points) {
  ObjectModel m;
  m.name = "seed";
  m.units = num_points > 0 ? "mm" : "unknown";
  m.source = {{"images", 2}};
  ModelCamera cam;
  cam.name = "a.png";
  cam.intrinsics = CameraIntrinsics::Pinhole(640, 480, 600);
  cam.cam_from_object.translation = Eigen::Vector3d(0, 0, 5);
  m.cameras.push_back(cam);
  cam.name = "b.png";
  cam.intrinsics.distortion = {-0.1, 0.01, 0, 0, 0};
  cam.cam_from_object.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()));
  m.cameras.push_back(cam);
  m.descriptors.resize(2 * num_points, 128);
  for (int i = 0; i < num_points; ++i) {
    m.points.emplace_back(0.1f * i, -0.05f * i, 0.02f * i);
    PointStats s;
    s.track_length = 2 + i % 3;
    s.reproj_error_px = 0.5f;
    s.rgb = {static_cast<uint8_t>(i), 20, 30};
    m.stats.push_back(s);
    for (int r = 0; r < 2; ++r) {
      ModelView v;
      v.point_index = static_cast<uint32_t>(i);
      v.camera_index = static_cast<uint32_t>(r);
      v.direction = (m.cameras[r].cam_from_object.SourceCentreOfTarget() -
                     m.points.back().cast<double>())
                        .normalized()
                        .cast<float>();
      m.views.push_back(v);
      for (int k = 0; k < 128; ++k)
        m.descriptors(2 * i + r, k) = static_cast<uint8_t>((i * 7 + k) % 200);
    }
  }
  m.bbox_min = Eigen::Vector3f(-1, -1, -1);
  m.bbox_max = Eigen::Vector3f(1, 1, 1);
  return m;
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
  if (!out) throw std::runtime_error(path + ": cannot write seed");
}

// Models of 0, 1 and 5 points in the current format, and of 5 points in
// the older formats the reader still accepts (the library no longer writes
// them; the test fixture does). Returns the number of files.
int WriteModelSeeds(const std::string& dir) {
  int count = 0;
  for (int n : {0, 1, 5}) {
    WriteBytes(dir + "/model/points_" + std::to_string(n) + ".scm",
               SerializeModel(SeedModel(n)));
    ++count;
  }
  for (uint32_t version : {1u, 2u, 3u}) {
    WriteBytes(dir + "/model/points_5_v" + std::to_string(version) + ".scm",
               test::SerializeLegacyModel(SeedModel(5), version));
    ++count;
  }
  return count;
}

// Product-quantized descriptors (codebook and code sections), without and
// with the rotation (its own section). Returns the number of files.
int WriteQuantizedModelSeeds(const std::string& dir) {
  ObjectModel m = SeedModel(5);
  ProductQuantizerOptions options;
  options.subspaces = 16;
  options.centroids = 4;
  QuantizeDescriptors(&m, options);
  WriteBytes(dir + "/model/points_5_pq16.scm", SerializeModel(m));
  m = SeedModel(5);
  options.rotate = true;
  options.subspaces = 4;
  QuantizeDescriptors(&m, options);
  WriteBytes(dir + "/model/points_5_opq4.scm", SerializeModel(m));
  return 2;
}

// Plain and distorted calibrations in YAML, XML and JSON, written by
// WriteCalibration through `scratch`. Returns the number of files.
int WriteCalibrationSeeds(const std::string& dir, const std::string& scratch) {
  int count = 0;
  CameraIntrinsics k = CameraIntrinsics::Pinhole(640, 480, 610);
  for (const char* ext : {"yaml", "xml", "json"}) {
    for (bool distorted : {false, true}) {
      k.distortion =
          distorted ? std::array<double, 5>{-0.2, 0.05, 0.001, -0.002, 0.01}
                    : std::array<double, 5>{};
      const std::string tmp = scratch + "/calib." + ext;
      WriteCalibration(tmp, k);
      WriteBytes(
          dir + "/calibration/" + (distorted ? "distorted." : "plain.") + ext,
          ReadFileBytes(tmp));
      ++count;
    }
  }
  // A stereo rig (M1 D1 M2 D2 R T), as scm-synth writes it.
  StereoCalibration rig;
  rig.left = rig.right = k;
  rig.right_from_left = Rigid3d(AngleAxisDeg(2, Eigen::Vector3d::UnitY()),
                                Eigen::Vector3d(-119.9, 0.4, -4.2));
  WriteStereoCalibration(scratch + "/stereo.yaml", rig);
  WriteBytes(dir + "/calibration/stereo.yaml",
             ReadFileBytes(scratch + "/stereo.yaml"));
  return count + 1;
}

// A three-camera, three-image, two-point COLMAP text model in `txt`.
void WriteColmapTextModel(const std::string& txt) {
  fs::create_directories(txt);
  std::ofstream(txt + "/cameras.txt")
      << "1 PINHOLE 640 480 600 601 320.5 240.5\n"
      << "2 SIMPLE_RADIAL 800 600 700 400 300 -0.05\n"
      << "3 OPENCV 640 480 500 500 320 240 0.1 -0.01 0.001 0.002\n";
  std::ofstream(txt + "/images.txt")
      << "1 1 0 0 0 0.1 0.2 3 1 a.png\n"
      << "10.5 20.5 7 30.5 40.5 -1\n"
      << "2 0.7071067811865476 0 0.7071067811865476 0 -1 0 4 2 b.png\n"
      << "50.5 60.5 7 70.5 80.5 8\n"
      << "3 1 0 0 0 0 0 2 3 c.png\n"
      << "15.5 25.5 8\n";
  std::ofstream(txt + "/points3D.txt")
      << "7 0.5 -0.25 2.0 10 20 30 0.75 1 0 2 0\n"
      << "8 -0.5 0.25 1.5 40 50 60 0.5 2 1 3 0\n";
}

// A text model converted by the pinned COLMAP into its binary format, and
// an empty binary model. Returns the number of files.
int WriteColmapModelSeeds(const std::string& dir, const std::string& scratch) {
  const std::string txt = scratch + "/txt", bin = scratch + "/bin";
  WriteColmapTextModel(txt);
  fs::create_directories(bin);
  const ColmapRunner colmap;
  colmap.Run(
      "model_converter",
      {"--input_path", txt, "--output_path", bin, "--output_type", "BIN"},
      scratch + "/colmap.log");
  WriteBytes(dir + "/colmap_model/three_images.bin",
             PackColmapModel(ReadFileBytes(bin + "/cameras.bin"),
                             ReadFileBytes(bin + "/images.bin"),
                             ReadFileBytes(bin + "/points3D.bin")));
  WriteBytes(dir + "/colmap_model/empty.bin",
             PackColmapModel(std::string(8, '\0'), std::string(8, '\0'),
                             std::string(8, '\0')));
  return 2;
}

// Writes image i (of three) of the seed database: 4 + i keypoints and
// their descriptors. Returns its id.
int64_t AddSeedImage(ColmapDatabase* db, int64_t camera_id, int i) {
  const int64_t id =
      db->AddImage("img" + std::to_string(i) + ".png", camera_id);
  std::vector<Keypoint> kps(4 + i);
  DescriptorMatrix desc(static_cast<Eigen::Index>(kps.size()), 128);
  for (size_t j = 0; j < kps.size(); ++j) {
    kps[j].x = 10.0f * j;
    kps[j].y = 5.0f * j + i;
    kps[j].scale = 2.0f;
    kps[j].orientation = 0.1f * j;
    for (int c = 0; c < 128; ++c)
      desc(static_cast<Eigen::Index>(j), c) =
          static_cast<uint8_t>((j * 31 + c + i) % 256);
  }
  db->WriteKeypoints(id, kps);
  db->WriteDescriptors(id, desc);
  return id;
}

// A database as the builder writes it: cameras, images, keypoints,
// descriptors and raw matches, built in `scratch`. Returns the number of
// files.
int WriteDatabaseSeeds(const std::string& dir, const std::string& scratch) {
  const std::string db_path = scratch + "/seed.db";
  {
    ColmapDatabase db(db_path);
    db.BeginTransaction();
    ColmapCameraRow cam;
    cam.params = {600, 600, 320.5, 240.5};
    cam.width = 640;
    cam.height = 480;
    const int64_t camera_id = db.AddCamera(cam);
    std::vector<int64_t> ids;
    for (int i = 0; i < 3; ++i) ids.push_back(AddSeedImage(&db, camera_id, i));
    db.WriteMatches(ids[0], ids[1], {{0, 1}, {2, 3}, {3, 0}});
    db.WriteMatches(ids[1], ids[2], {{1, 1}, {4, 2}});
    db.Commit();
  }
  WriteBytes(dir + "/colmap_database/builder.db", ReadFileBytes(db_path));
  return 1;
}

}  // namespace

int WriteSeedCorpus(const std::string& dir) {
  for (const char* t : kTargets) fs::create_directories(fs::path(dir) / t);
  const std::string scratch = (fs::path(dir) / "scratch").string();
  fs::create_directories(scratch);
  int count = WriteModelSeeds(dir);
  count += WriteQuantizedModelSeeds(dir);
  count += WriteCalibrationSeeds(dir, scratch);
  count += WriteColmapModelSeeds(dir, scratch);
  count += WriteDatabaseSeeds(dir, scratch);
  fs::remove_all(scratch);
  return count;
}

}  // namespace scm::fuzz
