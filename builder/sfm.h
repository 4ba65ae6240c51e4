#pragma once

#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "builder/colmap_model.h"
#include "builder/feature_matching.h"
#include "builder/image_retrieval.h"
#include "builder/image_set.h"
#include "builder/static_background.h"
#include "common/camera.h"
#include "common/features.h"

namespace scm {

// How image pairs are chosen for matching.
enum class PairSelection {
  kAuto,        // Exhaustive up to exhaustive_max_images, else sequential.
  kExhaustive,  // All pairs.
  kSequential,  // Each image with the next `sequential_overlap` ones (in name
                // order), wrapping around for closed turntable rings, plus
                // (retrieval_mode) each image with its `retrieval_neighbours`
                // most similar images outside that window (loop closure).
};

// When sequential matching adds image-retrieval pairs.
enum class RetrievalMode {
  kAuto,    // Only when the window alone leaves images unregistered (then
            // matching and mapping run again with them).
  kAlways,  // From the start: more loop closures, but on repetitive texture
            // (tiles, a chessboard seen from opposite sides) they can link
            // the wrong photos.
  kNever,
};

struct SfmOptions {
  FeatureOptions features;
  // Folder for database.db, sparse/ and colmap.log (created if needed).
  std::string workspace;
  std::string colmap_binary = "colmap";
  // Threads for COLMAP (-1 = all cores).
  int num_threads = -1;
  PairSelection pairs = PairSelection::kAuto;
  // Who computes putative matches: the project (kd-trees, imported into
  // COLMAP as raw matches) or COLMAP's own SIFT matcher. COLMAP verifies
  // the geometry either way.
  enum class Matcher { kProject, kColmap };
  Matcher matcher = Matcher::kProject;
  PairMatchingOptions pair_matching;
  int exhaustive_max_images = 40;
  int sequential_overlap = 6;
  // Sequential matching's loop closure: pairs from image retrieval (0 =
  // none).
  int retrieval_neighbours = 5;
  RetrievalMode retrieval_mode = RetrievalMode::kAuto;
  RetrievalOptions retrieval;
  // When set, all images share this calibration and COLMAP keeps it fixed;
  // otherwise COLMAP estimates one shared SIMPLE_RADIAL camera starting
  // from a focal length of 1.2 * max(width, height).
  std::optional<CameraIntrinsics> camera;
  // Static-background suppression for fixed-camera turntables.
  StaticSuppressionOptions static_background;
  // Photos the mapper's last attempt left out (after the image-retrieval
  // pairs, when they apply) are tried again against its reconstruction: a
  // second mapper pass from it with the registered cameras fixed and
  // relaxed registration thresholds (a new photo kept only on enough
  // reconstructed points).
  bool retry_unregistered = true;
  // Redo every stage even when the workspace holds finished ones.
  bool rerun_all = false;
  // Fewer registered images than this is a failure.
  int min_registered_images = 3;

  void Check() const;
};

// A photo structure from motion did not register, and why (from the
// database: its features and its verified pairs).
struct UnregisteredPhoto {
  std::string name;
  std::string reason;
};

struct SfmReport {
  SfmModel model;  // The largest reconstruction.
  // The photos not in it, in input order.
  std::vector<UnregisteredPhoto> unregistered;
  // Photos the second mapper pass registered (SfmOptions::
  // retry_unregistered), in input order.
  std::vector<std::string> retried_registered;
  int num_input_images = 0;
  int num_registered_images = 0;
  int64_t num_features = 0;        // Extracted over all images.
  int64_t num_static_dropped = 0;  // Static background features removed.
  bool static_background_detected = false;
  int num_pairs = 0;  // Pairs sent to matching.
  // Whether the final matching included image-retrieval pairs (and, with
  // RetrievalMode::kAuto, after a first mapping from the window alone).
  bool used_retrieval = false;
  int num_verified_pairs = 0;
  double extract_s = 0, match_s = 0, map_s = 0;  // Wall times.
  std::string colmap_version;
  std::string log_path;
};

// Why each photo of `images` that `model` lacks is not registered, from the
// COLMAP database at `database`: too few features (under a quarter of the
// median photo's, or under 100), no verified pair at all, verified pairs
// only with other unregistered photos (a separate group), or too weak a
// link (its best verified pair with a registered photo named).
std::vector<UnregisteredPhoto> ExplainUnregistered(const ImageSet& images,
                                                   const SfmModel& model,
                                                   const std::string& database);

// Whether n images are matched sequentially (with retrieval) rather than
// exhaustively.
bool IsSequential(int num_images, const SfmOptions& options);

// The image pairs to match for n images (indices into the image list),
// sorted. Sequential selection adds, when `similar` is given, each image's
// retrieval_neighbours best-ranked images not yet paired with it.
std::vector<std::pair<int, int>> SelectPairs(
    int num_images, const SfmOptions& options,
    const SimilarImages* similar = nullptr);

// Weakly textured objects (a glazed figurine, plaster) give SIFT at the
// default contrast threshold too few features for views 20 degrees apart to
// match. The threshold is halved, down to `floor`, until the median feature
// count over an even sample of the photos (masks applied) reaches
// `min_features`.
struct ContrastChoice {
  double threshold = 0;    // The one to use.
  int initial_median = 0;  // Median features per sampled photo at the
                           // options' threshold.
  int median = 0;          // At the chosen one.
  int sample_size = 0;
};
ContrastChoice ChooseContrastThreshold(const ImageSet& images,
                                       const FeatureOptions& features,
                                       int min_features, double floor = 0.005,
                                       int sample_size = 8);

// Features -> COLMAP database -> matching and geometric verification ->
// mapper -> the largest model. `progress` receives one line per stage. The
// workspace records finished stages (stages.json): a re-run with the same
// inputs reuses them, unless rerun_all.
// Throws std::runtime_error with a message naming likely causes when too few
// images register.
SfmReport RunStructureFromMotion(
    const ImageSet& images, const SfmOptions& options,
    const std::function<void(const std::string&)>& progress = nullptr);

}  // namespace scm
