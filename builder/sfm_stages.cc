#include "builder/sfm_stages.h"

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <stdexcept>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "builder/colmap_database.h"
#include "builder/exif.h"
#include "common/crc32.h"
#include "common/file_util.h"
#include "common/image_io.h"

namespace scm {
namespace fs = std::filesystem;

namespace {

double Seconds(timing::Clock::time_point since) {
  return timing::Ms(since) / 1000;
}

nlohmann::json CameraJson(const std::optional<CameraIntrinsics>& c) {
  if (!c) return nullptr;
  // The binding lists every field: a field added to the struct stops this
  // compiling until it is written here too.
  const auto& [width, height, fx, fy, cx, cy, distortion] = *c;
  return {width, height, fx, fy, cx, cy, distortion};
}

// The features of every image (masks applied) and the images' sizes.
struct ExtractedFeatures {
  std::vector<FeatureSet> features;
  std::vector<cv::Size> sizes;
  int64_t num_features = 0;
};

ExtractedFeatures ExtractAll(const ImageSet& images,
                             const FeatureOptions& options) {
  ExtractedFeatures out;
  out.features.resize(images.images.size());
  out.sizes.resize(images.images.size());
  for (size_t i = 0; i < images.images.size(); ++i) {
    const ImageEntry& entry = images.images[i];
    const cv::Mat gray = ReadImageGray(entry.path);
    ExtractionRegion region;
    if (!entry.mask_path.empty()) {
      region.mask = ReadImageGray(entry.mask_path);
      cv::threshold(region.mask, region.mask, 0, 255, cv::THRESH_BINARY);
    }
    out.features[i] = ExtractFeatures(gray, options, region);
    out.sizes[i] = gray.size();
    out.num_features += static_cast<int64_t>(out.features[i].size());
  }
  return out;
}

// The camera row for an image size without a calibration: EXIF's focal
// length when the photo has one, else the usual guess of 1.2 x the longer
// side.
ColmapCameraRow EstimatedCameraRow(const ImageEntry& entry,
                                   const SfmStageContext& context) {
  ColmapCameraRow row;
  row.model = static_cast<int>(ColmapCameraModel::kSimpleRadial);
  row.width = entry.width;
  row.height = entry.height;
  const std::optional<double> exif =
      ReadExifFocalLengthPx(entry.path, entry.width, entry.height);
  const double focal = exif ? *exif : 1.2 * std::max(entry.width, entry.height);
  row.params = {focal, entry.width / 2.0, entry.height / 2.0, 0.0};
  row.prior_focal_length = exif.has_value();
  context.Say(std::string("camera ") + std::to_string(entry.width) + "x" +
              std::to_string(entry.height) + ": initial focal length " +
              std::to_string(focal) + " px " +
              (exif ? "(from EXIF)" : "(1.2 x the longer side; no EXIF)") +
              ", refined by COLMAP");
  return row;
}

void RemoveDatabase(const std::string& db_path) {
  fs::remove(db_path);
  fs::remove(db_path + "-wal");
  fs::remove(db_path + "-shm");
}

// One camera per image size and every image's features, into a new database.
void WriteFeatureDatabase(const ImageSet& images,
                          const std::vector<FeatureSet>& features,
                          const std::optional<CameraIntrinsics>& camera,
                          const SfmStageContext& context) {
  ColmapDatabase db(context.workspace.database);
  db.BeginTransaction();
  std::map<std::pair<int, int>, int64_t> camera_by_size;
  for (size_t i = 0; i < images.images.size(); ++i) {
    const ImageEntry& entry = images.images[i];
    const auto key = std::make_pair(entry.width, entry.height);
    auto it = camera_by_size.find(key);
    if (it == camera_by_size.end()) {
      const ColmapCameraRow row =
          camera ? CameraRow(CalibrationForImage(
                       *camera, entry.width, entry.height, "the calibration"))
                 : EstimatedCameraRow(entry, context);
      it = camera_by_size.emplace(key, db.AddCamera(row)).first;
    }
    const int64_t image_id = db.AddImage(entry.name, it->second);
    db.WriteKeypoints(image_id, features[i].keypoints);
    db.WriteDescriptors(image_id, features[i].descriptors);
  }
  db.Commit();
}

void SayFeatureSummary(const FeatureStageResult& result, int num_images,
                       const StaticSuppressionReport& suppression,
                       bool suppression_enabled,
                       const SfmStageContext& context) {
  context.Say("features: " + std::to_string(result.num_features) + " in " +
              std::to_string(num_images) + " images (" +
              std::to_string(result.seconds) + " s)");
  if (suppression.applied) {
    context.Say("static background: fixed camera detected, dropped " +
                std::to_string(result.num_static_dropped) +
                " static features (" +
                std::to_string(100.0 * result.num_static_dropped /
                               std::max<int64_t>(1, result.num_features)) +
                "%); --keep-static keeps them");
  } else if (suppression_enabled) {
    context.Say("static background: none detected (" +
                std::to_string(suppression.num_static) +
                " candidate features)");
  }
}

}  // namespace

SfmWorkspace PrepareSfmWorkspace(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    throw std::runtime_error(dir +
                             ": cannot create workspace: " + ec.message());
  }
  const fs::path root(dir);
  SfmWorkspace ws;
  ws.dir = dir;
  ws.database = (root / "database.db").string();
  ws.sparse = (root / "sparse").string();
  ws.log = (root / "colmap.log").string();
  ws.manifest = (root / "stages.json").string();
  ws.pair_list = (root / "pairs.txt").string();
  ws.raw_matches = (root / "raw_matches.txt").string();
  return ws;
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

// --- Features ---------------------------------------------------------------

nlohmann::json FeatureStageOptions::Fingerprint() const {
  // The binding lists every field: a field added to the struct stops this
  // compiling until it is written here too.
  const auto& [features, camera, static_background] = *this;
  return {{"features", FeatureOptionsToJson(features)},
          {"camera", CameraJson(camera)},
          {"static", static_background.Fingerprint()}};
}

nlohmann::json FeatureStageInputs(const ImageSet& images,
                                  const FeatureStageOptions& options) {
  nlohmann::json list = nlohmann::json::array();
  for (const ImageEntry& e : images.images) {
    std::error_code err;
    const auto bytes = fs::file_size(e.path, err);
    const auto mtime =
        fs::last_write_time(e.path, err).time_since_epoch().count();
    list.push_back(
        {e.name, e.path, e.width, e.height, bytes, mtime, e.mask_path});
  }
  nlohmann::json inputs = options.Fingerprint();
  inputs["images"] = list;
  return inputs;
}

FeatureStageResult RunFeatureStage(const ImageSet& images,
                                   const FeatureStageOptions& options,
                                   const SfmStageContext& context) {
  const auto start = timing::Clock::now();
  StageManifest& manifest = *context.manifest;
  const std::string& db_path = context.workspace.database;
  const nlohmann::json inputs = FeatureStageInputs(images, options);
  FeatureStageResult result;
  if (const nlohmann::json* done = manifest.Finished("features", inputs);
      done && FileExists(db_path)) {
    result.reused = true;
    result.num_features = done->at("num_features").get<int64_t>();
    result.num_static_dropped = done->at("num_static_dropped").get<int64_t>();
    result.static_background_detected = done->at("static_detected").get<bool>();
    result.seconds = done->at("seconds").get<double>();
    context.Say("features: reusing " + std::to_string(result.num_features) +
                " features from the workspace (" + db_path + ")");
    return result;
  }
  manifest.Invalidate({"features", "matching", "mapping"});
  RemoveDatabase(db_path);
  ExtractedFeatures extracted = ExtractAll(images, options.features);
  result.num_features = extracted.num_features;
  const StaticSuppressionReport suppression = FindStaticFeatures(
      extracted.features, extracted.sizes, options.static_background);
  result.static_background_detected = suppression.applied;
  if (suppression.applied) {
    result.num_static_dropped = suppression.num_static;
    for (size_t i = 0; i < extracted.features.size(); ++i) {
      extracted.features[i] =
          RemoveFlagged(extracted.features[i], suppression.is_static[i]);
    }
  }
  WriteFeatureDatabase(images, extracted.features, options.camera, context);
  result.seconds = Seconds(start);
  manifest.Record("features", inputs,
                  {{"num_features", result.num_features},
                   {"num_static_dropped", result.num_static_dropped},
                   {"static_detected", result.static_background_detected},
                   {"seconds", result.seconds}});
  SayFeatureSummary(result, static_cast<int>(images.images.size()), suppression,
                    options.static_background.enabled, context);
  return result;
}

std::vector<DescriptorMatrix> ReadImageDescriptors(const std::string& database,
                                                   const ImageSet& images) {
  ColmapDatabase db(database);
  std::map<std::string, int64_t> ids;
  for (const ColmapImageRow& r : db.ReadImages()) ids[r.name] = r.image_id;
  std::vector<DescriptorMatrix> descriptors;
  for (const ImageEntry& e : images.images)
    descriptors.push_back(db.ReadDescriptors(ids.at(e.name)));
  return descriptors;
}

// --- Matching ---------------------------------------------------------------

nlohmann::json MatchingStageOptions::Fingerprint() const {
  const auto& [matcher, pair_matching] = *this;
  return {{"matcher",
           matcher == SfmOptions::Matcher::kColmap ? "colmap" : "project"},
          {"options", pair_matching.Fingerprint()}};
}

std::string PairListText(const ImageSet& images,
                         const std::vector<std::pair<int, int>>& pairs) {
  std::string text;
  for (const auto& [i, j] : pairs) {
    text += images.images[i].name + " " + images.images[j].name + "\n";
  }
  return text;
}

nlohmann::json MatchingStageInputs(const std::string& pair_text,
                                   size_t num_pairs,
                                   const MatchingStageOptions& options) {
  nlohmann::json inputs = options.Fingerprint();
  inputs["pairs_crc"] = Crc32(pair_text.data(), pair_text.size());
  inputs["num_pairs"] = num_pairs;
  return inputs;
}

std::vector<FeatureMatches> MatchPairs(
    const std::vector<DescriptorMatrix>& descriptors,
    const std::vector<std::pair<int, int>>& pairs,
    const PairMatchingOptions& options, int num_threads) {
  std::vector<std::unique_ptr<ImageDescriptorIndex>> indices;
  for (const DescriptorMatrix& d : descriptors) {
    indices.push_back(std::make_unique<ImageDescriptorIndex>(d, options));
  }
  // Pairs are independent: match them on all cores, each into its own slot,
  // so the result does not depend on the thread count.
  std::vector<FeatureMatches> matches(pairs.size());
  const int threads =
      num_threads > 0
          ? num_threads
          : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::atomic<size_t> next{0};
  auto worker = [&]() {
    for (size_t k = next++; k < pairs.size(); k = next++) {
      const auto [i, j] = pairs[k];
      matches[k] = MatchImagePair(descriptors[i], *indices[i], descriptors[j],
                                  *indices[j], options);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  return matches;
}

RawMatchList RawMatchText(const ImageSet& images,
                          const std::vector<std::pair<int, int>>& pairs,
                          const std::vector<FeatureMatches>& matches) {
  RawMatchList list;
  for (size_t k = 0; k < pairs.size(); ++k) {
    if (matches[k].empty()) continue;
    ++list.num_pairs;
    const auto [i, j] = pairs[k];
    list.text += images.images[i].name + " " + images.images[j].name + "\n";
    for (const auto& [a, b] : matches[k]) {
      list.text += std::to_string(a) + " " + std::to_string(b) + "\n";
    }
    list.text += "\n";
    list.num_matches += static_cast<int64_t>(matches[k].size());
  }
  return list;
}

namespace {

// COLMAP's matches_importer on a list of `type` ("pairs" or "raw").
void ImportMatches(const std::string& list_path, const std::string& type,
                   int num_pairs, const SfmStageContext& context) {
  context.colmap->Run(
      "matches_importer",
      {"--database_path", context.workspace.database, "--match_list_path",
       list_path, "--match_type", type, "--SiftMatching.use_gpu", "0",
       "--SiftMatching.num_threads", std::to_string(context.num_threads)},
      context.workspace.log,
      ColmapLogProgress(ColmapLogProgress::Kind::kVerifiedPairs, num_pairs,
                        [&context](const std::string& s) { context.Say(s); }));
}

// The project's putative matches, as a raw match list COLMAP imports and
// then verifies geometrically.
void MatchAndImportRaw(const MatchingStageInput& input,
                       const PairMatchingOptions& options,
                       const SfmStageContext& context) {
  const RawMatchList raw =
      RawMatchText(*input.images, input.pairs,
                   MatchPairs(*input.descriptors, input.pairs, options,
                              context.num_threads));
  WriteFileAtomic(context.workspace.raw_matches, raw.text);
  context.Say("matching: " + std::to_string(raw.num_matches) +
              " putative matches over " + std::to_string(input.pairs.size()) +
              " pairs (" + std::to_string(Seconds(input.start)) +
              " s); COLMAP verifies them");
  ImportMatches(context.workspace.raw_matches, "raw", raw.num_pairs, context);
}

}  // namespace

MatchingStageResult RunMatchingStage(const MatchingStageInput& input,
                                     const MatchingStageOptions& options,
                                     const SfmStageContext& context) {
  StageManifest& manifest = *context.manifest;
  const std::string pair_text = PairListText(*input.images, input.pairs);
  const nlohmann::json inputs =
      MatchingStageInputs(pair_text, input.pairs.size(), options);
  MatchingStageResult result;
  if (const nlohmann::json* matched =
          input.may_reuse ? manifest.Finished("matching", inputs) : nullptr) {
    result.reused = true;
    result.num_verified_pairs = matched->at("verified_pairs").get<int>();
    result.seconds = matched->at("seconds").get<double>();
    context.Say("matching: reusing " +
                std::to_string(result.num_verified_pairs) + " verified pairs");
    return result;
  }
  manifest.Invalidate({"matching", "mapping"});
  // A matching run that was interrupted (COLMAP killed, the disk full)
  // leaves some pairs behind, and COLMAP refuses to import a pair twice.
  ColmapDatabase(context.workspace.database).ClearMatches();
  if (options.matcher == SfmOptions::Matcher::kColmap) {
    WriteFileAtomic(context.workspace.pair_list, pair_text);
    ImportMatches(context.workspace.pair_list, "pairs",
                  static_cast<int>(input.pairs.size()), context);
  } else {
    MatchAndImportRaw(input, options.pair_matching, context);
  }
  result.num_verified_pairs =
      static_cast<int>(ColmapDatabase(context.workspace.database)
                           .ReadTwoViewGeometries()
                           .size());
  result.seconds = Seconds(input.start);
  manifest.Record("matching", inputs,
                  {{"verified_pairs", result.num_verified_pairs},
                   {"retrieval", input.used_retrieval},
                   {"seconds", result.seconds}});
  context.Say("matching: " + std::to_string(result.num_verified_pairs) +
              " of " + std::to_string(input.pairs.size()) +
              " pairs verified (" + std::to_string(result.seconds) + " s)");
  return result;
}

// --- Mapping ----------------------------------------------------------------

std::vector<std::string> MappingStageOptions::MapperArgs() const {
  // clang-format off
  return {
      "--Mapper.ba_refine_focal_length",    camera_fixed ? "0" : "1",
      "--Mapper.ba_refine_principal_point", "0",
      "--Mapper.ba_refine_extra_params",    camera_fixed ? "0" : "1"};
  // clang-format on
}

std::vector<std::string> MappingStageOptions::RetryArgs() const {
  if (!retry_unregistered) return {};
  std::vector<std::string> args = MapperArgs();
  // clang-format off
  const std::vector<std::string> relaxed = {
      "--Mapper.fix_existing_images",        "1",
      "--Mapper.abs_pose_min_num_inliers",   "10",
      "--Mapper.abs_pose_min_inlier_ratio",  "0.1",
      "--Mapper.tri_ignore_two_view_tracks", "0"};
  // clang-format on
  args.insert(args.end(), relaxed.begin(), relaxed.end());
  return args;
}

nlohmann::json MappingStageOptions::Fingerprint() const {
  // Every field reaches the fingerprint through MapperArgs() and
  // RetryArgs(); the binding stops this compiling when a field is added,
  // until it is written too.
  [[maybe_unused]] const auto& [camera_fixed, retry_unregistered] = *this;
  // Without the second pass, the record workspaces held before it.
  nlohmann::json f = {{"args", MapperArgs()}};
  if (retry_unregistered) f["retry"] = RetryArgs();
  return f;
}

namespace {

// A photo the second pass registers is kept only when it observes this many
// reconstructed points (a wrong registration triangulates few: the fixed
// cameras do not confirm its points).
constexpr int kMinRetryPoints = 30;

// The sub-folder of sparse/ holding the reconstruction with the most
// images (empty when none has an image), and that reconstruction.
std::pair<fs::path, SfmModel> LargestModelFolder(const std::string& sparse) {
  std::pair<fs::path, SfmModel> best;
  for (const auto& entry : fs::directory_iterator(sparse)) {
    if (!entry.is_directory()) continue;
    SfmModel m = ReadColmapBinaryModel(entry.path().string());
    if (m.images.size() > best.second.images.size())
      best = {entry.path(), std::move(m)};
  }
  return best;
}

std::set<std::string> ImageNames(const SfmModel& model) {
  std::set<std::string> names;
  for (const auto& [id, image] : model.images) names.insert(image.name);
  return names;
}

// The second mapper pass (RetryArgs) from the largest reconstruction in
// sparse/; it replaces that reconstruction when it registers more photos,
// without those on fewer than kMinRetryPoints points. The photos it added.
std::vector<std::string> RetryUnregistered(const ImageSet& images,
                                           const MappingStageOptions& options,
                                           const SfmStageContext& context) {
  const std::string& sparse = context.workspace.sparse;
  auto [folder, model] = LargestModelFolder(sparse);
  const int n = static_cast<int>(images.images.size());
  const int before = static_cast<int>(model.images.size());
  if (folder.empty() || before < 2 || before >= n) return {};
  context.Say("mapping: " + std::to_string(n - before) +
              " photo(s) left out; trying them again against the " +
              std::to_string(before) +
              " registered ones (their cameras fixed, relaxed thresholds)");
  const fs::path retry = fs::path(sparse).parent_path() / "sparse_retry";
  fs::remove_all(retry);
  fs::create_directories(retry);
  std::vector<std::string> args = {
      "--database_path",
      context.workspace.database,
      "--image_path",
      fs::path(images.images[0].path).parent_path().string(),
      "--input_path",
      folder.string(),
      "--output_path",
      retry.string(),
      "--Mapper.num_threads",
      std::to_string(context.num_threads)};
  const std::vector<std::string> retry_args = options.RetryArgs();
  args.insert(args.end(), retry_args.begin(), retry_args.end());
  context.colmap->Run("mapper", args, context.workspace.log, {});
  SfmModel again = ReadColmapBinaryModel(retry.string());
  const std::set<std::string> registered = ImageNames(model);
  std::vector<std::string> weak;
  for (const auto& [id, image] : again.images) {
    if (registered.count(image.name)) continue;
    int observed = 0;
    for (const int64_t point : image.point3D_ids) observed += point >= 0;
    if (observed < kMinRetryPoints) weak.push_back(image.name);
  }
  if (!weak.empty()) {
    // COLMAP's image_deleter takes them out again (their points go too).
    const fs::path list = retry / "weak_images.txt";
    std::string text;
    for (const std::string& name : weak) text += name + "\n";
    WriteFileAtomic(list.string(), text);
    const fs::path kept = retry.string() + "_kept";
    fs::remove_all(kept);
    fs::create_directories(kept);
    context.colmap->Run("image_deleter",
                        {"--input_path", retry.string(), "--output_path",
                         kept.string(), "--image_names_path", list.string()},
                        context.workspace.log, {});
    fs::remove_all(retry);
    fs::rename(kept, retry);
    again = ReadColmapBinaryModel(retry.string());
  }
  std::vector<std::string> added;
  const std::set<std::string> now = ImageNames(again);
  for (const ImageEntry& image : images.images) {
    if (now.count(image.name) && !registered.count(image.name))
      added.push_back(image.name);
  }
  if (added.empty()) {
    fs::remove_all(retry);
    context.Say("mapping: the second pass registered none of them");
    return {};
  }
  fs::remove_all(folder);
  fs::rename(retry, folder);
  std::string list;
  for (const std::string& name : added)
    list += (list.empty() ? "" : ", ") + name;
  context.Say("mapping: the second pass registered " +
              std::to_string(added.size()) + " more: " + list);
  return added;
}

}  // namespace

MappingStageResult RunMappingStage(const ImageSet& images,
                                   const MappingStageOptions& options,
                                   bool may_reuse,
                                   const SfmStageContext& context) {
  const auto start = timing::Clock::now();
  StageManifest& manifest = *context.manifest;
  const std::string& sparse = context.workspace.sparse;
  const nlohmann::json inputs = options.Fingerprint();
  MappingStageResult result;
  const nlohmann::json* mapped =
      may_reuse ? manifest.Finished("mapping", inputs) : nullptr;
  if (mapped && fs::is_directory(sparse)) {
    result.reused = true;
    result.seconds = mapped->at("seconds").get<double>();
    context.Say("mapping: reusing the sparse model in " + sparse);
    return result;
  }
  manifest.Invalidate({"mapping"});
  fs::remove_all(sparse);
  fs::create_directories(sparse);
  std::vector<std::string> args = {
      "--database_path",
      context.workspace.database,
      "--image_path",
      fs::path(images.images[0].path).parent_path().string(),
      "--output_path",
      sparse,
      "--Mapper.num_threads",
      std::to_string(context.num_threads)};
  const std::vector<std::string> mapper_args = options.MapperArgs();
  args.insert(args.end(), mapper_args.begin(), mapper_args.end());
  context.colmap->Run(
      "mapper", args, context.workspace.log,
      ColmapLogProgress(ColmapLogProgress::Kind::kRegisteredImages,
                        static_cast<int>(images.images.size()),
                        [&context](const std::string& s) { context.Say(s); }));
  if (options.retry_unregistered) {
    try {
      result.retried_registered = RetryUnregistered(images, options, context);
    } catch (const std::runtime_error& e) {
      // The first pass's reconstruction stands.
      context.Say(std::string("mapping: the second pass failed (") + e.what() +
                  "); keeping the first");
    }
  }
  result.seconds = Seconds(start);
  manifest.Record("mapping", inputs, {{"seconds", result.seconds}});
  return result;
}

SfmModel ReadLargestModel(const std::string& sparse) {
  return LargestModelFolder(sparse).second;
}

// --- All stages -------------------------------------------------------------

SfmStageOptions SplitByStage(const SfmOptions& options) {
  // The binding lists every field of SfmOptions: a field added to it stops
  // this compiling until it is placed in a stage's options (and so in its
  // fingerprint) or said here to change no stage's result.
  const auto& [features, workspace, colmap_binary, num_threads, pairs, matcher,
               pair_matching, exhaustive_max_images, sequential_overlap,
               retrieval_neighbours, retrieval_mode, retrieval, camera,
               static_background, retry_unregistered, rerun_all,
               min_registered_images] = options;
  // Where the stages run, and how fast.
  (void)workspace, (void)colmap_binary, (void)num_threads;
  // Pair selection: the pair list it gives is the matching stage's input.
  (void)pairs, (void)exhaustive_max_images, (void)sequential_overlap,
      (void)retrieval_neighbours, (void)retrieval_mode, (void)retrieval;
  // Whether to reuse at all, and what counts as a success.
  (void)rerun_all, (void)min_registered_images;
  SfmStageOptions stages;
  stages.features.features = features;
  stages.features.camera = camera;
  stages.features.static_background = static_background;
  stages.matching.matcher = matcher;
  stages.matching.pair_matching = pair_matching;
  stages.mapping.camera_fixed = camera.has_value();
  stages.mapping.retry_unregistered = retry_unregistered;
  return stages;
}

}  // namespace scm
