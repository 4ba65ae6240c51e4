#include "builder/sfm.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <stdexcept>

#include <opencv2/imgproc.hpp>
#include "builder/colmap_database.h"
#include "builder/colmap_runner.h"

#include "common/image_io.h"

namespace scm {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since)
      .count();
}

ColmapCameraRow CameraRow(const CameraIntrinsics& c) {
  ColmapCameraRow row;
  row.width = c.width;
  row.height = c.height;
  row.prior_focal_length = true;
  // COLMAP's principal point is 0.5 larger (pixel-centre convention).
  if (c.HasDistortion()) {
    row.model = static_cast<int>(ColmapCameraModel::kFullOpenCV);
    row.params = {c.fx,
                  c.fy,
                  c.cx + 0.5,
                  c.cy + 0.5,
                  c.distortion[0],
                  c.distortion[1],
                  c.distortion[2],
                  c.distortion[3],
                  c.distortion[4],
                  0,
                  0,
                  0};
  } else {
    row.model = static_cast<int>(ColmapCameraModel::kPinhole);
    row.params = {c.fx, c.fy, c.cx + 0.5, c.cy + 0.5};
  }
  return row;
}

}  // namespace

void SfmOptions::Check() const {
  features.Check();
  if (workspace.empty()) throw std::invalid_argument("sfm: workspace is empty");
  if (exhaustive_max_images < 2)
    throw std::invalid_argument("sfm: exhaustive_max_images < 2");
  if (sequential_overlap < 1)
    throw std::invalid_argument("sfm: sequential_overlap < 1");
  if (min_registered_images < 2)
    throw std::invalid_argument("sfm: min_registered_images < 2");
  if (camera) camera->Check();
  static_background.Check();
}

std::vector<std::pair<int, int>> SelectPairs(int n, const SfmOptions& options) {
  std::vector<std::pair<int, int>> pairs;
  const bool exhaustive = options.pairs == PairSelection::kExhaustive ||
                          (options.pairs == PairSelection::kAuto &&
                           n <= options.exhaustive_max_images);
  if (exhaustive) {
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) pairs.emplace_back(i, j);
    return pairs;
  }
  std::set<std::pair<int, int>> unique;
  for (int i = 0; i < n; ++i) {
    for (int k = 1; k <= options.sequential_overlap; ++k) {
      const int j = (i + k) % n;  // Wrap around: turntable rings close.
      if (j == i) continue;
      unique.insert({std::min(i, j), std::max(i, j)});
    }
  }
  return {unique.begin(), unique.end()};
}

SfmReport RunStructureFromMotion(
    const ImageSet& images, const SfmOptions& options,
    const std::function<void(const std::string&)>& progress) {
  options.Check();
  namespace fs = std::filesystem;
  auto say = [&](const std::string& s) {
    if (progress) progress(s);
  };
  SfmReport report;
  report.num_input_images = static_cast<int>(images.images.size());
  if (report.num_input_images < 2) {
    throw std::runtime_error(
        "structure from motion needs at least 2 readable images, got " +
        std::to_string(report.num_input_images));
  }
  const ColmapRunner colmap(options.colmap_binary);
  report.colmap_version = colmap.version();
  fs::create_directories(options.workspace);
  const std::string db_path =
      (fs::path(options.workspace) / "database.db").string();
  const std::string sparse = (fs::path(options.workspace) / "sparse").string();
  report.log_path = (fs::path(options.workspace) / "colmap.log").string();
  fs::remove(db_path);
  fs::remove(db_path + "-wal");
  fs::remove(db_path + "-shm");
  fs::remove_all(sparse);
  fs::create_directories(sparse);

  // 1. Features, static-background suppression, then the database.
  auto start = std::chrono::steady_clock::now();
  std::vector<FeatureSet> features(images.images.size());
  std::vector<cv::Size> sizes(images.images.size());
  for (size_t i = 0; i < images.images.size(); ++i) {
    const ImageEntry& entry = images.images[i];
    const cv::Mat gray = ReadImageGray(entry.path);
    ExtractionRegion region;
    if (!entry.mask_path.empty()) {
      region.mask = ReadImageGray(entry.mask_path);
      cv::threshold(region.mask, region.mask, 0, 255, cv::THRESH_BINARY);
    }
    features[i] = ExtractFeatures(gray, options.features, region);
    sizes[i] = gray.size();
    report.num_features += static_cast<int64_t>(features[i].size());
  }
  const StaticSuppressionReport suppression =
      FindStaticFeatures(features, sizes, options.static_background);
  report.static_background_detected = suppression.applied;
  if (suppression.applied) {
    report.num_static_dropped = suppression.num_static;
    for (size_t i = 0; i < features.size(); ++i) {
      features[i] = RemoveFlagged(features[i], suppression.is_static[i]);
    }
  }
  std::vector<int64_t> image_ids;
  {
    ColmapDatabase db(db_path);
    db.BeginTransaction();
    std::map<std::pair<int, int>, int64_t> camera_by_size;
    for (size_t i = 0; i < images.images.size(); ++i) {
      const ImageEntry& entry = images.images[i];
      int64_t camera_id = 0;
      auto key = std::make_pair(entry.width, entry.height);
      auto it = camera_by_size.find(key);
      if (it != camera_by_size.end()) {
        camera_id = it->second;
      } else if (options.camera) {
        const CameraIntrinsics c =
            options.camera->width == entry.width &&
                    options.camera->height == entry.height
                ? *options.camera
                : options.camera->Rescaled(entry.width, entry.height);
        camera_id = camera_by_size[key] = db.AddCamera(CameraRow(c));
      } else {
        ColmapCameraRow row;
        row.model = static_cast<int>(ColmapCameraModel::kSimpleRadial);
        row.width = entry.width;
        row.height = entry.height;
        row.params = {1.2 * std::max(entry.width, entry.height),
                      entry.width / 2.0, entry.height / 2.0, 0.0};
        row.prior_focal_length = false;
        camera_id = camera_by_size[key] = db.AddCamera(row);
      }
      const int64_t image_id = db.AddImage(entry.name, camera_id);
      image_ids.push_back(image_id);
      db.WriteKeypoints(image_id, features[i].keypoints);
      db.WriteDescriptors(image_id, features[i].descriptors);
    }
    db.Commit();
  }
  report.extract_s = Seconds(start);
  say("features: " + std::to_string(report.num_features) + " in " +
      std::to_string(report.num_input_images) + " images (" +
      std::to_string(report.extract_s) + " s)");
  if (suppression.applied) {
    say("static background: fixed camera detected, dropped " +
        std::to_string(report.num_static_dropped) + " static features (" +
        std::to_string(100.0 * report.num_static_dropped /
                       std::max<int64_t>(1, report.num_features)) +
        "%); --keep-static keeps them");
  } else if (options.static_background.enabled) {
    say("static background: none detected (" +
        std::to_string(suppression.num_static) + " candidate features)");
  }

  // 2. Matching and geometric verification by COLMAP, on the chosen pairs.
  start = std::chrono::steady_clock::now();
  const std::vector<std::pair<int, int>> pairs =
      SelectPairs(report.num_input_images, options);
  report.num_pairs = static_cast<int>(pairs.size());
  const std::string pair_list =
      (fs::path(options.workspace) / "pairs.txt").string();
  {
    std::ofstream out(pair_list);
    for (const auto& [i, j] : pairs) {
      out << images.images[i].name << " " << images.images[j].name << "\n";
    }
    if (!out) throw std::runtime_error(pair_list + ": cannot write");
  }
  const std::string threads = std::to_string(options.num_threads);
  colmap.Run("matches_importer",
             {"--database_path", db_path, "--match_list_path", pair_list,
              "--match_type", "pairs", "--SiftMatching.use_gpu", "0",
              "--SiftMatching.num_threads", threads},
             report.log_path);
  {
    ColmapDatabase db(db_path);
    report.num_verified_pairs =
        static_cast<int>(db.ReadTwoViewGeometries().size());
  }
  report.match_s = Seconds(start);
  say("matching: " + std::to_string(report.num_verified_pairs) + " of " +
      std::to_string(report.num_pairs) + " pairs verified (" +
      std::to_string(report.match_s) + " s)");

  // 3. Mapping.
  start = std::chrono::steady_clock::now();
  std::vector<std::string> mapper_args = {
      "--database_path",
      db_path,
      "--image_path",
      fs::path(images.images[0].path).parent_path().string(),
      "--output_path",
      sparse,
      "--Mapper.num_threads",
      threads};
  if (options.camera) {
    mapper_args.insert(mapper_args.end(),
                       {"--Mapper.ba_refine_focal_length", "0",
                        "--Mapper.ba_refine_principal_point", "0",
                        "--Mapper.ba_refine_extra_params", "0"});
  }
  colmap.Run("mapper", mapper_args, report.log_path);
  report.map_s = Seconds(start);

  // The largest of the models the mapper wrote (sparse/0, sparse/1, ...).
  size_t best = 0;
  for (const auto& entry : fs::directory_iterator(sparse)) {
    if (!entry.is_directory()) continue;
    SfmModel m = ReadColmapBinaryModel(entry.path().string());
    if (m.images.size() > best) {
      best = m.images.size();
      report.model = std::move(m);
    }
  }
  report.num_registered_images = static_cast<int>(best);
  say("mapping: " + std::to_string(best) + " of " +
      std::to_string(report.num_input_images) + " images registered, " +
      std::to_string(report.model.points.size()) + " points (" +
      std::to_string(report.map_s) + " s)");
  if (report.num_registered_images < options.min_registered_images) {
    throw std::runtime_error("structure from motion registered only " +
                             std::to_string(best) + " of " +
                             std::to_string(report.num_input_images) +
                             " images. Likely causes: too little texture on "
                             "the object, a static textured "
                             "background dominating the matches (use masks), "
                             "or too few overlapping views. "
                             "COLMAP's log: " +
                             report.log_path);
  }
  return report;
}

}  // namespace scm
