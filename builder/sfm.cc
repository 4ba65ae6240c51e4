#include "builder/sfm.h"

#include <algorithm>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "builder/colmap_database.h"
#include "builder/colmap_runner.h"
#include "builder/sfm_stages.h"
#include "builder/stage_manifest.h"
#include "common/image_io.h"
#include "common/timing.h"

namespace scm {
namespace {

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

// The median number of features over the sampled photos.
int MedianFeatureCount(const std::vector<cv::Mat>& grays,
                       const std::vector<ExtractionRegion>& regions,
                       const FeatureOptions& features) {
  std::vector<int> counts;
  for (size_t s = 0; s < grays.size(); ++s)
    counts.push_back(static_cast<int>(
        ExtractFeatures(grays[s], features, regions[s]).size()));
  const size_t mid = counts.size() / 2;
  std::nth_element(counts.begin(), counts.begin() + mid, counts.end());
  return counts[mid];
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
  choice.initial_median = choice.median =
      MedianFeatureCount(grays, regions, trial);
  while (choice.median < min_features && trial.contrast_threshold > floor) {
    trial.contrast_threshold = std::max(floor, trial.contrast_threshold / 2);
    choice.threshold = trial.contrast_threshold;
    choice.median = MedianFeatureCount(grays, regions, trial);
  }
  return choice;
}

namespace {

// How the run chooses its pairs.
struct PairPlan {
  bool sequential = false;  // A window (else exhaustive).
  bool retrieval = false;   // Retrieval pairs may be added to the window.
};

PairPlan PlanPairs(int num_images, const SfmOptions& options) {
  PairPlan plan;
  plan.sequential = IsSequential(num_images, options);
  plan.retrieval = plan.sequential && options.retrieval_neighbours > 0 &&
                   options.retrieval_mode != RetrievalMode::kNever;
  return plan;
}

// Whether the first attempt matches with the retrieval pairs: with kAlways,
// or when the workspace's finished run needed them (so that its matching
// and mapping can be reused).
bool StartWithRetrieval(const PairPlan& plan, const SfmOptions& options,
                        bool features_reused, const StageManifest& manifest) {
  if (!plan.retrieval) return false;
  if (options.retrieval_mode == RetrievalMode::kAlways) return true;
  if (!features_reused) return false;
  const nlohmann::json* previous = manifest.Results("matching");
  return previous && previous->is_object() &&
         previous->value("retrieval", false);
}

// "pairs: 216 in a sequential window of 6 + 40 from image retrieval (...)".
std::string DescribeSequentialPairs(int num_images, int num_pairs,
                                    const SfmOptions& options,
                                    const PairPlan& plan,
                                    const SimilarImages* similar,
                                    timing::Clock::time_point start) {
  const int window =
      static_cast<int>(SelectPairs(num_images, options, nullptr).size());
  std::string line = "pairs: " + std::to_string(window) +
                     " in a sequential window of " +
                     std::to_string(options.sequential_overlap);
  if (similar) {
    return line + " + " + std::to_string(num_pairs - window) +
           " from image retrieval (" +
           (similar->num_words > 0
                ? std::to_string(similar->num_words) + " words, "
                : std::string("sampled matching, ")) +
           std::to_string(timing::Ms(start) / 1000) + " s)";
  }
  return line + (plan.retrieval ? " (image-retrieval pairs follow "
                                  "if it leaves images unregistered)"
                                : " (no retrieval)");
}

// The mapping's summary lines, and the images it left out with the reasons
// (the first dozen).
void SayMappingSummary(const ImageSet& images, const SfmReport& report,
                       const SfmStageContext& context) {
  context.Say("mapping: " + std::to_string(report.num_registered_images) +
              " of " + std::to_string(report.num_input_images) +
              " images registered, " +
              std::to_string(report.model.points.size()) + " points (" +
              std::to_string(report.map_s) + " s)");
  constexpr size_t kMaxListed = 12;
  for (size_t i = 0; i < report.unregistered.size() && i < kMaxListed; ++i) {
    context.Say("mapping: not registered: " + report.unregistered[i].name +
                ": " + report.unregistered[i].reason);
  }
  if (report.unregistered.size() > kMaxListed) {
    std::set<std::string> listed;
    for (const auto& [id, image] : report.model.images)
      listed.insert(image.name);
    for (size_t i = 0; i < kMaxListed; ++i)
      listed.insert(report.unregistered[i].name);
    context.Say("mapping: not registered either: " +
                UnregisteredList(images, listed, 12));
  }
}

void CheckRegistered(const SfmReport& report, const SfmOptions& options) {
  if (report.num_registered_images >= options.min_registered_images) return;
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

// Matching, then mapping, on the window's pairs or with the retrieval
// pairs; with RetrievalMode::kAuto a window that leaves images unregistered
// is followed by a second attempt with the retrieval pairs.
void MatchAndMap(const ImageSet& images, const SfmOptions& options,
                 const SfmStageOptions& stages, bool features_reused,
                 const SfmStageContext& context, SfmReport* report) {
  auto start = timing::Clock::now();
  const int n = report->num_input_images;
  const PairPlan plan = PlanPairs(n, options);
  // The images' descriptors, as the database holds them (after static
  // suppression), for retrieval and the project's matcher.
  std::vector<DescriptorMatrix> descriptors;
  if (plan.retrieval ||
      stages.matching.matcher == SfmOptions::Matcher::kProject)
    descriptors = ReadImageDescriptors(context.workspace.database, images);
  std::optional<SimilarImages> similar;
  bool use_retrieval =
      StartWithRetrieval(plan, options, features_reused, *context.manifest);
  bool reuse = features_reused;
  for (int attempt = 0;; ++attempt) {
    if (use_retrieval && !similar)
      similar = RankSimilarImages(descriptors, options.retrieval);
    MatchingStageInput matching;
    matching.images = &images;
    matching.pairs =
        SelectPairs(n, options, use_retrieval ? &*similar : nullptr);
    matching.descriptors = &descriptors;
    matching.used_retrieval = use_retrieval;
    matching.may_reuse = reuse;
    matching.start = start;
    report->num_pairs = static_cast<int>(matching.pairs.size());
    report->used_retrieval = use_retrieval;
    if (plan.sequential) {
      context.Say(DescribeSequentialPairs(n, report->num_pairs, options, plan,
                                          use_retrieval ? &*similar : nullptr,
                                          start));
    }
    const MatchingStageResult matched =
        RunMatchingStage(matching, stages.matching, context);
    reuse = matched.reused;
    report->num_verified_pairs = matched.num_verified_pairs;
    report->match_s = matched.seconds;

    // The second mapper pass only on the last attempt: when image-retrieval
    // pairs may follow, they join the photos left out with their full
    // matches and a global bundle adjustment, far more accurately (a
    // two-ring turntable: 0.13% median camera error against 1.19% through
    // the second pass; docs/experiments.md, 2026-12-22, session 18).
    const bool retrieval_may_follow =
        !use_retrieval && plan.retrieval && attempt == 0;
    MappingStageOptions mapping = stages.mapping;
    mapping.retry_unregistered =
        mapping.retry_unregistered && !retrieval_may_follow;
    const MappingStageResult mapped =
        RunMappingStage(images, mapping, reuse, context);
    report->map_s = mapped.seconds;
    report->model = ReadLargestModel(context.workspace.sparse);
    report->num_registered_images =
        static_cast<int>(report->model.images.size());
    report->retried_registered = mapped.retried_registered;
    report->unregistered =
        ExplainUnregistered(images, report->model, context.workspace.database);
    SayMappingSummary(images, *report, context);
    if (use_retrieval || !plan.retrieval || attempt > 0 ||
        report->num_registered_images >= n)
      break;
    context.Say(
        "mapping: the sequential window registered " +
        std::to_string(report->num_registered_images) + " of " +
        std::to_string(n) +
        " images; matching again with image-retrieval pairs (loop closure)");
    use_retrieval = true;
    reuse = false;
    start = timing::Clock::now();
  }
}

}  // namespace

std::vector<UnregisteredPhoto> ExplainUnregistered(
    const ImageSet& images, const SfmModel& model,
    const std::string& database) {
  std::set<std::string> registered;
  for (const auto& [id, image] : model.images) registered.insert(image.name);
  std::vector<UnregisteredPhoto> out;
  if (registered.size() >= images.images.size()) return out;
  const ColmapDatabase db(database);
  std::map<int64_t, std::string> name_of;
  std::map<int64_t, size_t> features;
  std::vector<size_t> counts;
  for (const ColmapImageRow& row : db.ReadImages()) {
    name_of[row.image_id] = row.name;
    features[row.image_id] = db.ReadKeypoints(row.image_id).size();
    counts.push_back(features[row.image_id]);
  }
  std::sort(counts.begin(), counts.end());
  const size_t median = counts.empty() ? 0 : counts[counts.size() / 2];
  // COLMAP's least for a verified pair to count (Mapper.min_num_matches).
  constexpr size_t kMinVerified = 15;
  const std::map<int64_t, FeatureMatches> verified = db.ReadTwoViewGeometries();
  for (const ImageEntry& entry : images.images) {
    if (registered.count(entry.name)) continue;
    int64_t id = -1;
    for (const auto& [i, name] : name_of)
      if (name == entry.name) id = i;
    UnregisteredPhoto photo{entry.name, ""};
    if (id < 0) {
      photo.reason = "not in the database (unreadable)";
      out.push_back(photo);
      continue;
    }
    // Its best verified pairs with registered and with other photos.
    size_t best_registered = 0, best_other = 0;
    std::string with_registered, with_other;
    for (const auto& [pair, matches] : verified) {
      if (matches.size() < kMinVerified) continue;
      const auto [a, b] = ColmapPairFromId(pair);
      if (a != id && b != id) continue;
      const std::string& other = name_of[a == id ? b : a];
      const bool in_model = registered.count(other) > 0;
      size_t& best = in_model ? best_registered : best_other;
      if (matches.size() > best) {
        best = matches.size();
        (in_model ? with_registered : with_other) = other;
      }
    }
    const size_t n = features[id];
    if (n < 100 || 4 * n < median) {
      photo.reason = "too few features (" + std::to_string(n) +
                     "; the median photo has " + std::to_string(median) +
                     "): blurred, dark or without texture";
    } else if (best_registered == 0 && best_other == 0) {
      photo.reason =
          "no overlap: no other photo shares enough verified matches with "
          "it (at least " +
          std::to_string(kMinVerified) + ")";
    } else if (best_registered == 0) {
      photo.reason =
          "a separate group: it matches only photos that are not "
          "registered either (best: " +
          with_other + ", " + std::to_string(best_other) + " verified matches)";
    } else {
      photo.reason =
          "too weak a link: its best verified pair with a registered photo "
          "has " +
          std::to_string(best_registered) + " matches (" + with_registered +
          "), too few of them on reconstructed points";
    }
    out.push_back(photo);
  }
  return out;
}

SfmReport RunStructureFromMotion(
    const ImageSet& images, const SfmOptions& options,
    const std::function<void(const std::string&)>& progress) {
  options.Check();
  SfmReport report;
  report.num_input_images = static_cast<int>(images.images.size());
  if (report.num_input_images < 2) {
    throw std::runtime_error(
        "structure from motion needs at least 2 readable images, got " +
        std::to_string(report.num_input_images));
  }
  const ColmapRunner colmap(options.colmap_binary);
  report.colmap_version = colmap.version();
  SfmStageContext context;
  context.workspace = PrepareSfmWorkspace(options.workspace);
  report.log_path = context.workspace.log;
  StageManifest manifest(context.workspace.manifest);
  if (options.rerun_all)
    manifest.Invalidate({"features", "matching", "mapping"});
  context.manifest = &manifest;
  context.colmap = &colmap;
  context.num_threads = options.num_threads;
  context.say = progress;
  const SfmStageOptions stages = SplitByStage(options);

  // 1. Features, static-background suppression, then the database.
  const FeatureStageResult features =
      RunFeatureStage(images, stages.features, context);
  report.num_features = features.num_features;
  report.num_static_dropped = features.num_static_dropped;
  report.static_background_detected = features.static_background_detected;
  report.extract_s = features.seconds;
  // 2. Matching and geometric verification by COLMAP, on the chosen pairs,
  // then 3. mapping.
  MatchAndMap(images, options, stages, features.reused, context, &report);
  CheckRegistered(report, options);
  return report;
}

}  // namespace scm
