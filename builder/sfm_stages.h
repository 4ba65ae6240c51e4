#pragma once

// The stages of RunStructureFromMotion (sfm.h), each a function of its own
// options and inputs, run in order by it as COLMAP's automatic
// reconstruction controller runs extraction, matching and mapping:
//   RunFeatureStage   images -> features -> static suppression -> database
//   RunMatchingStage  pairs -> putative matches -> COLMAP's verification
//   RunMappingStage   COLMAP's mapper -> sparse/N
// Each stage records what it ran with in the workspace's StageManifest and
// is reused when it would run with exactly that again (and every earlier
// stage was reused). What it runs with is its options struct's
// Fingerprint(), which writes every field of it.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "builder/colmap_model.h"
#include "builder/colmap_runner.h"
#include "builder/feature_matching.h"
#include "builder/image_retrieval.h"
#include "builder/image_set.h"
#include "builder/sfm.h"
#include "builder/stage_manifest.h"
#include "builder/static_background.h"
#include "common/camera.h"
#include "common/features.h"
#include "common/timing.h"

namespace scm {

// The files of a structure-from-motion workspace.
struct SfmWorkspace {
  std::string dir;
  std::string database;     // database.db
  std::string sparse;       // sparse/ (the mapper's sparse/0, sparse/1, ...)
  std::string log;          // colmap.log
  std::string manifest;     // stages.json
  std::string pair_list;    // pairs.txt (COLMAP's matcher)
  std::string raw_matches;  // raw_matches.txt (the project's matcher)
};

// The workspace's paths under `dir`, which is created if needed. Throws
// std::runtime_error naming `dir` when it cannot be.
SfmWorkspace PrepareSfmWorkspace(const std::string& dir);

// What every stage of one run shares.
struct SfmStageContext {
  SfmWorkspace workspace;
  StageManifest* manifest = nullptr;
  const ColmapRunner* colmap = nullptr;  // Not used by the features stage.
  int num_threads = -1;                  // For COLMAP (-1 = all cores).
  std::function<void(const std::string&)> say;  // Progress lines; may be null.
  void Say(const std::string& line) const {
    if (say) say(line);
  }
};

// --- Features ---------------------------------------------------------------

// Every option that changes the database the features stage writes.
struct FeatureStageOptions {
  FeatureOptions features;
  // All images share this calibration (COLMAP keeps it fixed); without it
  // each image size gets a SIMPLE_RADIAL camera from EXIF or 1.2 x the
  // longer side.
  std::optional<CameraIntrinsics> camera;
  StaticSuppressionOptions static_background;

  // Every field (FeatureOptionsToJson, the camera's numbers or null, the
  // static options' Fingerprint()).
  nlohmann::json Fingerprint() const;
};

struct FeatureStageResult {
  int64_t num_features = 0;        // Extracted over all images.
  int64_t num_static_dropped = 0;  // Static background features removed.
  bool static_background_detected = false;
  double seconds = 0;   // Wall time (of the run that extracted them).
  bool reused = false;  // Read from the manifest, nothing extracted.
};

// What the features stage's record compares: the options' fingerprint and
// each image's name, path, size, file size, modification time and mask.
nlohmann::json FeatureStageInputs(const ImageSet& images,
                                  const FeatureStageOptions& options);

// Extracts the images' features (masks applied), drops the static
// background's and writes them with one camera per image size into a new
// database; or reuses the workspace's when its record matches.
FeatureStageResult RunFeatureStage(const ImageSet& images,
                                   const FeatureStageOptions& options,
                                   const SfmStageContext& context);

// The COLMAP camera row of a calibration (COLMAP's pixel convention).
ColmapCameraRow CameraRow(const CameraIntrinsics& camera);

// Every image's descriptors as the database holds them (after static
// suppression), in the order of `images`.
std::vector<DescriptorMatrix> ReadImageDescriptors(const std::string& database,
                                                   const ImageSet& images);

// --- Matching ---------------------------------------------------------------

// Every option that changes the matching stage's verified pairs, besides the
// pairs themselves.
struct MatchingStageOptions {
  SfmOptions::Matcher matcher = SfmOptions::Matcher::kProject;
  PairMatchingOptions pair_matching;

  nlohmann::json Fingerprint() const;
};

struct MatchingStageInput {
  const ImageSet* images = nullptr;
  std::vector<std::pair<int, int>> pairs;  // Indices into images.
  // Every image's descriptors (the project's matcher only).
  const std::vector<DescriptorMatrix>* descriptors = nullptr;
  bool used_retrieval = false;  // Recorded, for a later run's first attempt.
  bool may_reuse = false;       // Every earlier stage was reused.
  // When matching began (descriptors read, retrieval ranked): its time
  // counts from there.
  timing::Clock::time_point start = timing::Clock::now();
};

struct MatchingStageResult {
  int num_verified_pairs = 0;
  double seconds = 0;
  bool reused = false;
};

// "a.png b.png\n" per pair: COLMAP's pair list.
std::string PairListText(const ImageSet& images,
                         const std::vector<std::pair<int, int>>& pairs);

// What the matching stage's record compares: the pair list's checksum and
// size, and the options' fingerprint.
nlohmann::json MatchingStageInputs(const std::string& pair_text,
                                   size_t num_pairs,
                                   const MatchingStageOptions& options);

// The project's putative matches of each pair, on `num_threads` threads (-1
// = all cores); the result does not depend on the thread count.
std::vector<FeatureMatches> MatchPairs(
    const std::vector<DescriptorMatrix>& descriptors,
    const std::vector<std::pair<int, int>>& pairs,
    const PairMatchingOptions& options, int num_threads);

// COLMAP's raw match list: for each pair with matches, its names, one line
// per match and a blank line.
struct RawMatchList {
  std::string text;
  int64_t num_matches = 0;
  int num_pairs = 0;  // With at least one match.
};
RawMatchList RawMatchText(const ImageSet& images,
                          const std::vector<std::pair<int, int>>& pairs,
                          const std::vector<FeatureMatches>& matches);

// Putative matches (the project's or COLMAP's) and COLMAP's geometric
// verification into the database, or the workspace's when its record
// matches and input.may_reuse.
MatchingStageResult RunMatchingStage(const MatchingStageInput& input,
                                     const MatchingStageOptions& options,
                                     const SfmStageContext& context);

// --- Mapping ----------------------------------------------------------------

// Every option that changes the mapper's model.
struct MappingStageOptions {
  // A calibration was given: the mapper keeps focal length and distortion.
  bool camera_fixed = false;
  // SfmOptions::retry_unregistered.
  bool retry_unregistered = true;

  // The mapper's options that follow from these (besides paths and threads).
  std::vector<std::string> MapperArgs() const;
  // The second pass's (empty without retry_unregistered): MapperArgs() and
  // the registered cameras fixed, registration on 10 inliers and a tenth of
  // the matches (COLMAP: 30 and a quarter), two-view tracks triangulated.
  std::vector<std::string> RetryArgs() const;
  // {"args": MapperArgs(), "retry": RetryArgs()}, without "retry" when
  // retry_unregistered is off.
  nlohmann::json Fingerprint() const;
};

struct MappingStageResult {
  double seconds = 0;
  bool reused = false;
  // The photos the second pass registered (and kept), in input order.
  std::vector<std::string> retried_registered;
};

// COLMAP's mapper into the workspace's sparse/ (replaced), then, when its
// largest reconstruction leaves photos out and retry_unregistered, the
// second pass from it, which replaces it when it keeps more photos; or the
// workspace's model when its record matches and may_reuse.
MappingStageResult RunMappingStage(const ImageSet& images,
                                   const MappingStageOptions& options,
                                   bool may_reuse,
                                   const SfmStageContext& context);

// The largest of the models in `sparse` (sparse/0, sparse/1, ...); empty
// when there is none.
SfmModel ReadLargestModel(const std::string& sparse);

// --- All stages -------------------------------------------------------------

// SfmOptions split by stage. Options that change no stage's result directly
// are not in any of them: the workspace and COLMAP's binary and threads,
// rerun_all, min_registered_images, and pair selection (its effect, the
// pair list, is among the matching stage's inputs).
struct SfmStageOptions {
  FeatureStageOptions features;
  MatchingStageOptions matching;
  MappingStageOptions mapping;
};
SfmStageOptions SplitByStage(const SfmOptions& options);

}  // namespace scm
