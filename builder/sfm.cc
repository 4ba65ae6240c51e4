#include "builder/sfm.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <thread>

#include <opencv2/imgproc.hpp>
#include "builder/colmap_database.h"
#include "builder/colmap_runner.h"
#include "builder/exif.h"
#include "builder/stage_manifest.h"

#include "common/crc32.h"
#include "common/file_util.h"
#include "common/image_io.h"

namespace scm {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since)
      .count();
}

// The names of the images not in `registered`, the first `max_names` of
// them and then how many more.
std::string UnregisteredList(const ImageSet& images,
                             const std::set<std::string>& registered,
                             int max_names) {
  std::string out;
  int listed = 0, more = 0;
  for (const ImageEntry& e : images.images) {
    if (registered.count(e.name)) continue;
    if (listed < max_names) {
      out += (listed ? ", " : "") + e.name;
      ++listed;
    } else {
      ++more;
    }
  }
  if (more > 0) out += " and " + std::to_string(more) + " more";
  return out;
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
  if (retrieval_neighbours < 0)
    throw std::invalid_argument("sfm: retrieval_neighbours < 0");
  retrieval.Check();
  if (min_registered_images < 2)
    throw std::invalid_argument("sfm: min_registered_images < 2");
  if (camera) camera->Check();
  static_background.Check();
  pair_matching.Check();
}

bool IsSequential(int n, const SfmOptions& options) {
  return options.pairs == PairSelection::kSequential ||
         (options.pairs == PairSelection::kAuto &&
          n > options.exhaustive_max_images);
}

std::vector<std::pair<int, int>> SelectPairs(int n, const SfmOptions& options,
                                             const SimilarImages* similar) {
  std::vector<std::pair<int, int>> pairs;
  if (!IsSequential(n, options)) {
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
  if (similar && static_cast<int>(similar->ranked.size()) == n) {
    for (int i = 0; i < n; ++i) {
      int added = 0;
      for (int j : similar->ranked[i]) {
        if (added == options.retrieval_neighbours) break;
        if (unique.insert({std::min(i, j), std::max(i, j)}).second) ++added;
      }
    }
  }
  return {unique.begin(), unique.end()};
}

namespace {

nlohmann::json CameraJson(const std::optional<CameraIntrinsics>& c) {
  if (!c) return nullptr;
  return {c->width, c->height, c->fx, c->fy, c->cx, c->cy, c->distortion};
}

}  // namespace

ContrastChoice ChooseContrastThreshold(const ImageSet& images,
                                       const FeatureOptions& features,
                                       int min_features, double floor,
                                       int sample_size) {
  ContrastChoice choice;
  choice.threshold = features.contrast_threshold;
  const int n = static_cast<int>(images.images.size());
  if (n == 0 || min_features <= 0) return choice;
  const int k = std::min(n, std::max(1, sample_size));
  std::vector<cv::Mat> grays;
  std::vector<ExtractionRegion> regions(k);
  for (int s = 0; s < k; ++s) {
    const ImageEntry& entry = images.images[static_cast<size_t>(s) * n / k];
    grays.push_back(ReadImageGray(entry.path));
    if (!entry.mask_path.empty()) {
      regions[s].mask = ReadImageGray(entry.mask_path);
      cv::threshold(regions[s].mask, regions[s].mask, 0, 255,
                    cv::THRESH_BINARY);
    }
  }
  choice.sample_size = k;
  FeatureOptions trial = features;
  auto median_count = [&]() {
    std::vector<int> counts;
    for (int s = 0; s < k; ++s)
      counts.push_back(static_cast<int>(
          ExtractFeatures(grays[s], trial, regions[s]).size()));
    std::nth_element(counts.begin(), counts.begin() + k / 2, counts.end());
    return counts[k / 2];
  };
  choice.initial_median = choice.median = median_count();
  while (choice.median < min_features && trial.contrast_threshold > floor) {
    trial.contrast_threshold = std::max(floor, trial.contrast_threshold / 2);
    choice.threshold = trial.contrast_threshold;
    choice.median = median_count();
  }
  return choice;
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
  std::error_code ec;
  fs::create_directories(options.workspace, ec);
  if (ec) {
    throw std::runtime_error(options.workspace +
                             ": cannot create workspace: " + ec.message());
  }
  const std::string db_path =
      (fs::path(options.workspace) / "database.db").string();
  const std::string sparse = (fs::path(options.workspace) / "sparse").string();
  report.log_path = (fs::path(options.workspace) / "colmap.log").string();
  StageManifest manifest(
      (fs::path(options.workspace) / "stages.json").string());
  if (options.rerun_all)
    manifest.Invalidate({"features", "matching", "mapping"});

  // 1. Features, static-background suppression, then the database.
  nlohmann::json feature_inputs;
  {
    nlohmann::json list = nlohmann::json::array();
    for (const ImageEntry& e : images.images) {
      std::error_code err;
      const auto bytes = fs::file_size(e.path, err);
      const auto mtime =
          fs::last_write_time(e.path, err).time_since_epoch().count();
      list.push_back(
          {e.name, e.path, e.width, e.height, bytes, mtime, e.mask_path});
    }
    const StaticSuppressionOptions& st = options.static_background;
    feature_inputs = {
        {"images", list},
        {"features", FeatureOptionsToJson(options.features)},
        {"camera", CameraJson(options.camera)},
        {"static",
         {st.enabled, st.radius_px, st.max_scale_ratio,
          st.max_orientation_diff_deg, st.max_descriptor_distance,
          st.min_image_fraction, st.min_images, st.min_static_fraction}}};
  }
  auto start = std::chrono::steady_clock::now();
  bool reuse = false;
  if (const nlohmann::json* done =
          manifest.Finished("features", feature_inputs);
      done && FileExists(db_path)) {
    reuse = true;
    report.num_features = done->at("num_features").get<int64_t>();
    report.num_static_dropped = done->at("num_static_dropped").get<int64_t>();
    report.static_background_detected = done->at("static_detected").get<bool>();
    report.extract_s = done->at("seconds").get<double>();
    say("features: reusing " + std::to_string(report.num_features) +
        " features from the workspace (" + db_path + ")");
  } else {
    manifest.Invalidate({"features", "matching", "mapping"});
    fs::remove(db_path);
    fs::remove(db_path + "-wal");
    fs::remove(db_path + "-shm");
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
        const CameraIntrinsics c = CalibrationForImage(
            *options.camera, entry.width, entry.height, "the calibration");
        camera_id = camera_by_size[key] = db.AddCamera(CameraRow(c));
      } else {
        ColmapCameraRow row;
        row.model = static_cast<int>(ColmapCameraModel::kSimpleRadial);
        row.width = entry.width;
        row.height = entry.height;
        // EXIF's focal length when the photo has one, else the usual
        // guess of 1.2 x the longer side.
        const std::optional<double> exif =
            ReadExifFocalLengthPx(entry.path, entry.width, entry.height);
        const double focal =
            exif ? *exif : 1.2 * std::max(entry.width, entry.height);
        row.params = {focal, entry.width / 2.0, entry.height / 2.0, 0.0};
        row.prior_focal_length = exif.has_value();
        say(std::string("camera ") + std::to_string(entry.width) + "x" +
            std::to_string(entry.height) + ": initial focal length " +
            std::to_string(focal) + " px " +
            (exif ? "(from EXIF)" : "(1.2 x the longer side; no EXIF)") +
            ", refined by COLMAP");
        camera_id = camera_by_size[key] = db.AddCamera(row);
      }
      const int64_t image_id = db.AddImage(entry.name, camera_id);
      db.WriteKeypoints(image_id, features[i].keypoints);
      db.WriteDescriptors(image_id, features[i].descriptors);
    }
    db.Commit();
    report.extract_s = Seconds(start);
    manifest.Record("features", feature_inputs,
                    {{"num_features", report.num_features},
                     {"num_static_dropped", report.num_static_dropped},
                     {"static_detected", report.static_background_detected},
                     {"seconds", report.extract_s}});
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
  }

  // 2. Matching and geometric verification by COLMAP, on the chosen pairs,
  // then 3. mapping. Sequential matching adds the image-retrieval pairs
  // from the start (retrieval kAlways), or (kAuto) only when the window
  // alone leaves images unregistered: then matching and mapping run again.
  start = std::chrono::steady_clock::now();
  // The images' descriptors, as the database holds them (after static
  // suppression), for retrieval and the project's matcher.
  std::vector<DescriptorMatrix> descriptors;
  const bool sequential = IsSequential(report.num_input_images, options);
  const bool retrieval = sequential && options.retrieval_neighbours > 0 &&
                         options.retrieval_mode != RetrievalMode::kNever;
  if (retrieval || options.matcher == SfmOptions::Matcher::kProject) {
    ColmapDatabase db(db_path);
    std::map<std::string, int64_t> ids;
    for (const ColmapImageRow& r : db.ReadImages()) ids[r.name] = r.image_id;
    for (const ImageEntry& e : images.images)
      descriptors.push_back(db.ReadDescriptors(ids.at(e.name)));
  }
  std::optional<SimilarImages> similar;
  bool use_retrieval =
      retrieval && options.retrieval_mode == RetrievalMode::kAlways;
  if (retrieval && reuse && !use_retrieval) {
    // A finished run that needed the retrieval pairs: start with them, so
    // its matching and mapping can be reused.
    const nlohmann::json* previous = manifest.Results("matching");
    use_retrieval = previous && previous->is_object() &&
                    previous->value("retrieval", false);
  }
  for (int attempt = 0;; ++attempt) {
    if (use_retrieval && !similar) {
      similar = RankSimilarImages(descriptors, options.retrieval);
    }
    const std::vector<std::pair<int, int>> pairs = SelectPairs(
        report.num_input_images, options, use_retrieval ? &*similar : nullptr);
    report.num_pairs = static_cast<int>(pairs.size());
    report.used_retrieval = use_retrieval;
    if (sequential) {
      const int window = static_cast<int>(
          SelectPairs(report.num_input_images, options, nullptr).size());
      say("pairs: " + std::to_string(window) + " in a sequential window of " +
          std::to_string(options.sequential_overlap) +
          (use_retrieval
               ? " + " + std::to_string(report.num_pairs - window) +
                     " from image retrieval (" +
                     (similar->num_words > 0
                          ? std::to_string(similar->num_words) + " words, "
                          : std::string("sampled matching, ")) +
                     std::to_string(Seconds(start)) + " s)"
               : std::string(retrieval ? " (image-retrieval pairs follow "
                                         "if it leaves images unregistered)"
                                       : " (no retrieval)")));
    }
    const std::string pair_list =
        (fs::path(options.workspace) / "pairs.txt").string();
    std::string pair_text;
    for (const auto& [i, j] : pairs) {
      pair_text += images.images[i].name + " " + images.images[j].name + "\n";
    }
    const PairMatchingOptions& pm = options.pair_matching;
    const nlohmann::json match_inputs = {
        {"pairs_crc", Crc32(pair_text.data(), pair_text.size())},
        {"num_pairs", pairs.size()},
        {"matcher", options.matcher == SfmOptions::Matcher::kColmap
                        ? "colmap"
                        : "project"},
        {"options",
         {pm.max_ratio, pm.max_distance, pm.cross_check, pm.num_trees,
          pm.num_checks, pm.max_brute_force_products}}};
    const nlohmann::json* matched =
        reuse ? manifest.Finished("matching", match_inputs) : nullptr;
    reuse = matched != nullptr;
    if (reuse) {
      report.num_verified_pairs = matched->at("verified_pairs").get<int>();
      report.match_s = matched->at("seconds").get<double>();
      say("matching: reusing " + std::to_string(report.num_verified_pairs) +
          " verified pairs");
    } else {
      manifest.Invalidate({"matching", "mapping"});
      // A matching run that was interrupted (COLMAP killed, the disk full)
      // leaves some pairs behind, and COLMAP refuses to import a pair twice.
      ColmapDatabase(db_path).ClearMatches();
      const std::string threads = std::to_string(options.num_threads);
      if (options.matcher == SfmOptions::Matcher::kColmap) {
        WriteFileAtomic(pair_list, pair_text);
        colmap.Run("matches_importer",
                   {"--database_path", db_path, "--match_list_path", pair_list,
                    "--match_type", "pairs", "--SiftMatching.use_gpu", "0",
                    "--SiftMatching.num_threads", threads},
                   report.log_path,
                   ColmapLogProgress(ColmapLogProgress::Kind::kVerifiedPairs,
                                     static_cast<int>(pairs.size()), say));
      } else {
        // Putative matches here, as a raw match list COLMAP imports and then
        // verifies geometrically.
        std::vector<std::unique_ptr<ImageDescriptorIndex>> indices;
        for (const DescriptorMatrix& d : descriptors) {
          indices.push_back(
              std::make_unique<ImageDescriptorIndex>(d, options.pair_matching));
        }
        // Pairs are independent: match them on all cores, then concatenate
        // in pair order so the file does not depend on the thread count.
        std::vector<FeatureMatches> matches(pairs.size());
        const int num_threads =
            options.num_threads > 0
                ? options.num_threads
                : static_cast<int>(
                      std::max(1u, std::thread::hardware_concurrency()));
        std::atomic<size_t> next{0};
        auto worker = [&]() {
          for (size_t k = next++; k < pairs.size(); k = next++) {
            const auto [i, j] = pairs[k];
            matches[k] =
                MatchImagePair(descriptors[i], *indices[i], descriptors[j],
                               *indices[j], options.pair_matching);
          }
        };
        std::vector<std::thread> pool;
        for (int t = 1; t < num_threads; ++t) pool.emplace_back(worker);
        worker();
        for (auto& t : pool) t.join();
        std::string raw;
        int64_t total = 0;
        int num_raw_pairs = 0;
        for (size_t k = 0; k < pairs.size(); ++k) {
          if (matches[k].empty()) continue;
          ++num_raw_pairs;
          const auto [i, j] = pairs[k];
          raw += images.images[i].name + " " + images.images[j].name + "\n";
          for (const auto& [a, b] : matches[k]) {
            raw += std::to_string(a) + " " + std::to_string(b) + "\n";
          }
          raw += "\n";
          total += static_cast<int64_t>(matches[k].size());
        }
        const std::string raw_path =
            (fs::path(options.workspace) / "raw_matches.txt").string();
        WriteFileAtomic(raw_path, raw);
        say("matching: " + std::to_string(total) + " putative matches over " +
            std::to_string(pairs.size()) + " pairs (" +
            std::to_string(Seconds(start)) + " s); COLMAP verifies them");
        colmap.Run("matches_importer",
                   {"--database_path", db_path, "--match_list_path", raw_path,
                    "--match_type", "raw", "--SiftMatching.use_gpu", "0",
                    "--SiftMatching.num_threads", threads},
                   report.log_path,
                   ColmapLogProgress(ColmapLogProgress::Kind::kVerifiedPairs,
                                     num_raw_pairs, say));
      }
      {
        ColmapDatabase db(db_path);
        report.num_verified_pairs =
            static_cast<int>(db.ReadTwoViewGeometries().size());
      }
      report.match_s = Seconds(start);
      manifest.Record("matching", match_inputs,
                      {{"verified_pairs", report.num_verified_pairs},
                       {"retrieval", use_retrieval},
                       {"seconds", report.match_s}});
      say("matching: " + std::to_string(report.num_verified_pairs) + " of " +
          std::to_string(report.num_pairs) + " pairs verified (" +
          std::to_string(report.match_s) + " s)");
    }

    // 3. Mapping.
    start = std::chrono::steady_clock::now();
    // clang-format off
    std::vector<std::string> mapper_args = {
        "--Mapper.ba_refine_focal_length",    options.camera ? "0" : "1",
        "--Mapper.ba_refine_principal_point", "0",
        "--Mapper.ba_refine_extra_params",    options.camera ? "0" : "1"};
    // clang-format on
    const nlohmann::json map_inputs = {{"args", mapper_args}};
    const nlohmann::json* mapped =
        reuse ? manifest.Finished("mapping", map_inputs) : nullptr;
    if (mapped && fs::is_directory(sparse)) {
      report.map_s = mapped->at("seconds").get<double>();
      say("mapping: reusing the sparse model in " + sparse);
    } else {
      manifest.Invalidate({"mapping"});
      fs::remove_all(sparse);
      fs::create_directories(sparse);
      std::vector<std::string> args = {
          "--database_path",
          db_path,
          "--image_path",
          fs::path(images.images[0].path).parent_path().string(),
          "--output_path",
          sparse,
          "--Mapper.num_threads",
          std::to_string(options.num_threads)};
      args.insert(args.end(), mapper_args.begin(), mapper_args.end());
      colmap.Run("mapper", args, report.log_path,
                 ColmapLogProgress(ColmapLogProgress::Kind::kRegisteredImages,
                                   report.num_input_images, say));
      report.map_s = Seconds(start);
      manifest.Record("mapping", map_inputs, {{"seconds", report.map_s}});
    }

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
    if (best < images.images.size()) {
      std::set<std::string> registered;
      for (const auto& [id, image] : report.model.images)
        registered.insert(image.name);
      say("mapping: not registered: " +
          UnregisteredList(images, registered, 12));
    }
    if (use_retrieval || !retrieval || attempt > 0 ||
        report.num_registered_images >= report.num_input_images)
      break;
    say("mapping: the sequential window registered " +
        std::to_string(report.num_registered_images) + " of " +
        std::to_string(report.num_input_images) +
        " images; matching again with image-retrieval pairs (loop closure)");
    use_retrieval = true;
    reuse = false;
    start = std::chrono::steady_clock::now();
  }

  if (report.num_registered_images < options.min_registered_images) {
    throw std::runtime_error("structure from motion registered only " +
                             std::to_string(report.num_registered_images) +
                             " of " + std::to_string(report.num_input_images) +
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
