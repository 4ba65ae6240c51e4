#include "builder/build.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>

#include "builder/colmap_database.h"
#include "builder/ply_export.h"
#include "builder/self_detection.h"
#include "builder/surface_fusion.h"
#include "common/camera.h"
#include "common/file_util.h"
#include "common/image_io.h"
#include "common/strings.h"
#include "common/timing.h"

namespace scm {
namespace fs = std::filesystem;
namespace {

void Say(const ProgressFn& say, const std::string& line) {
  if (say) say(line);
}

double Seconds(timing::Clock::time_point since) {
  return timing::Ms(since) / 1000;
}

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// The board seen in every registered photo (and the time it took).
std::vector<BoardView> DetectBoardViews(const BoardSpec& spec,
                                        const std::string& images_dir,
                                        const SfmModel& sfm) {
  std::vector<BoardView> views;
  for (const auto& [id, im] : sfm.images) {
    BoardView v;
    v.name = im.name;
    v.cam_from_world = im.cam_from_world;
    v.camera = ToIntrinsics(sfm.cameras.at(im.camera_id));
    v.detection = DetectBoard(
        ReadImageGray((fs::path(images_dir) / im.name).string()), spec);
    views.push_back(std::move(v));
  }
  return views;
}

void SayBoardFit(const BoardFit& fit, size_t num_views, double detect_s,
                 const BoardFrameOptions& options, const ProgressFn& say) {
  const std::string line = Format(
      "board: found in %d of %zu registered images (%.1f s); %d "
      "board points (%d observations) fit with %.3f mm residual; "
      "scale %.4g mm per reconstruction unit; rotations from the "
      "board alone agree with the reconstruction's to %.3f deg "
      "(median), %.3f deg (worst)",
      fit.num_views, num_views, detect_s, fit.num_points, fit.num_observations,
      fit.rms_residual_mm, 1.0 / fit.world_from_board.scale,
      fit.rotation_median_deg, fit.rotation_max_deg);
  Say(say, line);
  if (!fit.disagreeing_views.empty()) {
    std::string names;
    for (size_t i = 0; i < fit.disagreeing_views.size() && i < 5; ++i)
      names += (i ? ", " : "") + fit.disagreeing_views[i];
    Say(say, "warning: " + std::to_string(fit.disagreeing_views.size()) +
                 " views disagree with the board by more than " +
                 std::to_string(options.max_rotation_disagreement_deg) +
                 " deg (" + names +
                 (fit.disagreeing_views.size() > 5 ? ", ..." : "") +
                 "); their reconstructed poses may be wrong");
  }
}

// Detects the board in every registered photo, fits it to the
// reconstruction and derives the object frame from it; drops the collapsed
// points on or below the board.
FrameStageResult BoardObjectFrame(const BoardFrameOptions& options,
                                  const BoardSpec& spec,
                                  const std::string& images_dir,
                                  const SfmModel& sfm,
                                  const std::vector<Eigen::Vector3d>& points,
                                  TrackCollapseReport* tracks,
                                  const ProgressFn& say) {
  const auto start = timing::Clock::now();
  const std::vector<BoardView> views = DetectBoardViews(spec, images_dir, sfm);
  const BoardFit fit = FitBoard(views, spec, options);
  SayBoardFit(fit, views.size(), Seconds(start), options, say);
  std::vector<bool> keep;
  FrameStageResult result;
  result.frame = ObjectFrameFromBoard(fit, points, views, spec, options, &keep);
  std::vector<CollapsedPoint> kept;
  for (size_t i = 0; i < keep.size(); ++i) {
    if (keep[i]) kept.push_back(std::move(tracks->points[i]));
  }
  result.num_dropped_below_board =
      static_cast<int>(tracks->points.size() - kept.size());
  tracks->points = std::move(kept);
  const std::string kept_line = Format(
      "board: %d points of the board, what it lies on or the "
      "surroundings (lower than %.1f mm above it, or away from the "
      "object) left out of the model, %zu kept",
      result.num_dropped_below_board, options.clearance_mm,
      tracks->points.size());
  Say(say, kept_line);
  result.board = fit;
  return result;
}

}  // namespace

void BuildOptions::Check() const {
  const int sources = (images_dir.empty() ? 0 : 1) +
                      (video_path.empty() ? 0 : 1) +
                      (from_colmap.empty() ? 0 : 1);
  if (sources != 1) {
    throw std::invalid_argument(
        "give exactly one of --images, --video and --from-colmap");
  }
  if (out.empty()) throw std::invalid_argument("--out is required");
  self_detection.Check();
  tracks.Check();
  if (object_rect) object_rect->Check();
  frame.Check();
  if (quantize) quantizer.Check();
  if (min_features_per_photo < 0)
    throw std::invalid_argument("--min-features must be >= 0");
  if (max_images > 65535) {
    throw std::invalid_argument(
        "--max-images above 65535: the model file indexes its cameras with "
        "16 bits");
  }
  if (affine_views) {
    affine.Check();
    if (!from_colmap.empty()) {
      throw std::invalid_argument(
          "--affine-views needs the photos (--images or --video), not "
          "--from-colmap");
    }
  }
  if (!depth_dir.empty()) {
    if (!(depth_scale > 0))
      throw std::invalid_argument("--depth-scale must be positive");
    if (!video_path.empty())
      throw std::invalid_argument(
          "--depth needs photos (--images or --from-colmap), not --video");
    if (!board_path.empty() || frame.known_distance || frame.object_size ||
        frame.ring_radius)
      throw std::invalid_argument(
          "--depth sets the scale: drop --board, --known-distance, "
          "--object-size and --ring-radius");
  }
  if (!board_path.empty()) {
    board.Check();
    if (!from_colmap.empty()) {
      throw std::invalid_argument(
          "--board needs the photos (--images or --video), not --from-colmap");
    }
    if (frame.known_distance || frame.object_size || frame.ring_radius) {
      throw std::invalid_argument(
          "--board sets the scale: drop --known-distance, --object-size and "
          "--ring-radius");
    }
  }
}

ObjectModel AssembleModel(const SfmModel& sfm,
                          const TrackCollapseReport& tracks,
                          const ObjectFrame& frame,
                          const FeatureOptions& features,
                          const std::string& name) {
  ObjectModel model;
  model.name = name;
  model.units = frame.units;
  model.scale_source = frame.scale_source;
  model.feature_options = features;
  const Sim3d& object_from_world = frame.object_from_world;
  std::map<int64_t, uint32_t> camera_index;
  // sfm.images is ordered by image id, which follows the sorted file names.
  for (const auto& [id, im] : sfm.images) {
    ModelCamera cam;
    cam.name = im.name;
    cam.cam_from_object =
        object_from_world.TransformCamFromSource(im.cam_from_world);
    cam.intrinsics = ToIntrinsics(sfm.cameras.at(im.camera_id));
    camera_index[id] = static_cast<uint32_t>(model.cameras.size());
    model.cameras.push_back(cam);
  }
  size_t num_views = 0;
  for (const CollapsedPoint& p : tracks.points)
    num_views += p.representatives.size();
  model.descriptors.resize(static_cast<Eigen::Index>(num_views), 128);
  model.bbox_min = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
  model.bbox_max =
      Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
  for (const CollapsedPoint& p : tracks.points) {
    const uint32_t index = static_cast<uint32_t>(model.points.size());
    const Eigen::Vector3f xyz = (object_from_world * p.xyz).cast<float>();
    model.points.push_back(xyz);
    model.bbox_min = model.bbox_min.cwiseMin(xyz);
    model.bbox_max = model.bbox_max.cwiseMax(xyz);
    PointStats s;
    s.track_length = p.track_length;
    s.reproj_error_px = p.reproj_error_px;
    s.rgb = p.rgb;
    model.stats.push_back(s);
    for (const Representative& r : p.representatives) {
      ModelView v;
      v.point_index = index;
      v.direction =
          (object_from_world.rotation * r.direction).normalized().cast<float>();
      v.camera_index = camera_index.at(r.image_id);
      std::copy(
          r.descriptor.begin(), r.descriptor.end(),
          model.descriptors.row(static_cast<Eigen::Index>(model.views.size()))
              .data());
      model.views.push_back(v);
    }
  }
  if (model.points.empty()) {
    model.bbox_min = model.bbox_max = Eigen::Vector3f::Zero();
  }
  return model;
}

SparseReconstruction ReadColmapWorkspace(const std::string& dir,
                                         const FeatureOptions& features,
                                         const ProgressFn& say) {
  const fs::path ws(dir);
  SparseReconstruction sparse;
  sparse.database = (ws / "database.db").string();
  if (!FileExists(sparse.database)) {
    throw std::runtime_error(dir + ": no database.db in this COLMAP workspace");
  }
  std::vector<fs::path> candidates = {ws, ws / "sparse"};
  if (fs::is_directory(ws / "sparse")) {
    for (const auto& e : fs::directory_iterator(ws / "sparse")) {
      if (e.is_directory()) candidates.push_back(e.path());
    }
  }
  std::sort(candidates.begin(), candidates.end());
  for (const fs::path& c : candidates) {
    if (!FileExists((c / "points3D.bin").string())) continue;
    SfmModel m = ReadColmapBinaryModel(c.string());
    if (m.images.size() > sparse.model.images.size())
      sparse.model = std::move(m);
  }
  if (sparse.model.images.empty()) {
    throw std::runtime_error(
        dir +
        ": no binary sparse model (sparse/N/points3D.bin); convert a "
        "text model with `colmap model_converter --output_type BIN`");
  }
  sparse.num_images =
      static_cast<int>(ColmapDatabase(sparse.database).ReadImages().size());
  sparse.num_registered = static_cast<int>(sparse.model.images.size());
  sparse.colmap_version = "external workspace";
  sparse.log_path = sparse.database;
  sparse.descriptor_kind = DescriptorKind::kColmapSiftU8;
  sparse.features = features;
  Say(say, "from COLMAP workspace " + dir + ": " +
               std::to_string(sparse.num_registered) + " of " +
               std::to_string(sparse.num_images) + " images registered, " +
               std::to_string(sparse.model.points.size()) + " points");
  return sparse;
}

ImageSet LoadTrainingImages(const std::string& images_dir,
                            const BuildOptions& options,
                            const ProgressFn& say) {
  ImageSetOptions set_options;
  set_options.images_dir = images_dir;
  set_options.masks_dir = options.masks_dir;
  set_options.max_images = options.max_images;
  ImageSet set = LoadImageSet(set_options);
  for (const std::string& s : set.skipped)
    Say(say, "warning: skipping non-image file " + s);
  for (const std::string& s : set.unreadable)
    Say(say, "warning: skipping unreadable image " + s);
  if (!options.masks_dir.empty() && !set.missing_masks.empty()) {
    Say(say, "warning: " + std::to_string(set.missing_masks.size()) +
                 " images have no mask (first: " + set.missing_masks.front() +
                 ")");
  }
  // Named by the folder read (a video's sampled frames).
  if (set.images.empty()) {
    throw std::runtime_error(images_dir + ": no readable images");
  }
  Say(say,
      "images: " + std::to_string(set.images.size()) + " in " + images_dir);
  return set;
}

FeatureOptions AdaptContrastThreshold(const ImageSet& images,
                                      const FeatureOptions& features,
                                      int min_features_per_photo,
                                      const ProgressFn& say) {
  if (min_features_per_photo <= 0) return features;
  const auto start = timing::Clock::now();
  const ContrastChoice c =
      ChooseContrastThreshold(images, features, min_features_per_photo);
  if (c.threshold == features.contrast_threshold) return features;
  std::ostringstream line;
  line << "features: weak texture: median " << c.initial_median
       << " features per photo at contrast threshold "
       << features.contrast_threshold << " (" << c.sample_size
       << " photos sampled); using " << c.threshold << " (median " << c.median
       << "; " << Seconds(start) << " s)";
  Say(say, line.str());
  FeatureOptions adapted = features;
  adapted.contrast_threshold = c.threshold;
  return adapted;
}

CameraIntrinsics ReadTrainingCalibration(const std::string& path,
                                         const ImageSet& images,
                                         const ProgressFn& say) {
  const CameraIntrinsics camera = ReadCalibration(path);
  Say(say, "camera: " + path + ": " + DescribeIntrinsics(camera) +
               ", fixed in mapping");
  std::set<std::pair<int, int>> sizes;
  for (const ImageEntry& e : images.images) {
    if (!sizes.insert({e.width, e.height}).second) continue;
    std::string note;
    CalibrationForImage(camera, e.width, e.height, path, &note);
    if (!note.empty()) Say(say, "warning: " + note);
  }
  return camera;
}

namespace {

// The video's frames, sampled by motion and sharpness into
// <workspace>/frames (replaced).
std::string SampleVideoIntoWorkspace(const BuildOptions& options,
                                     const std::string& workspace,
                                     const ProgressFn& say) {
  const std::string frames = (fs::path(workspace) / "frames").string();
  std::error_code ec;
  fs::remove_all(frames, ec);
  const VideoSamplingReport v =
      SampleVideoFrames(options.video_path, frames, options.video);
  Say(say, "video: kept " + std::to_string(v.files.size()) + " of " +
               std::to_string(v.num_frames_read) + " frames (" +
               std::to_string(v.num_blurred) + " judged blurred) into " +
               frames);
  return frames;
}

}  // namespace

SparseReconstruction ReconstructFromPhotos(const BuildOptions& options,
                                           const std::string& workspace,
                                           const ProgressFn& say) {
  SparseReconstruction sparse;
  sparse.images_dir = options.video_path.empty()
                          ? options.images_dir
                          : SampleVideoIntoWorkspace(options, workspace, say);
  const ImageSet set = LoadTrainingImages(sparse.images_dir, options, say);
  sparse.num_images = static_cast<int>(set.images.size());
  sparse.features = AdaptContrastThreshold(set, options.sfm.features,
                                           options.min_features_per_photo, say);
  SfmOptions sfm_options = options.sfm;
  sfm_options.features = sparse.features;
  sfm_options.workspace = workspace;
  if (!options.camera_path.empty())
    sfm_options.camera = ReadTrainingCalibration(options.camera_path, set, say);
  SfmReport sfm = RunStructureFromMotion(set, sfm_options, say);
  sparse.num_features = sfm.num_features;
  sparse.num_registered = sfm.num_registered_images;
  sparse.unregistered = sfm.unregistered;
  sparse.model = std::move(sfm.model);
  sparse.colmap_version = sfm.colmap_version;
  sparse.log_path = sfm.log_path;
  sparse.database = (fs::path(workspace) / "database.db").string();
  return sparse;
}

RegisteredFeatures ReadRegisteredFeatures(const SparseReconstruction& sparse,
                                          bool with_keypoints) {
  RegisteredFeatures features;
  ColmapDatabase db(sparse.database);
  std::map<std::string, int64_t> db_ids;
  for (const ColmapImageRow& r : db.ReadImages()) db_ids[r.name] = r.image_id;
  for (const auto& [id, im] : sparse.model.images) {
    auto it = db_ids.find(im.name);
    if (it == db_ids.end()) {
      throw std::runtime_error(sparse.database + ": image " + im.name +
                               " of the sparse model is missing");
    }
    features.descriptors[id] = db.ReadDescriptors(it->second);
    if (with_keypoints) features.keypoints[id] = db.ReadKeypoints(it->second);
  }
  return features;
}

TrackCollapseReport CollapseRegisteredTracks(
    const SparseReconstruction& sparse, const RegisteredFeatures& features,
    const TrackCollapseOptions& options, const ProgressFn& say) {
  TrackCollapseReport tracks = CollapseTracks(
      sparse.model,
      [&](int64_t id) -> const DescriptorMatrix& {
        return features.descriptors.at(id);
      },
      options);
  Say(say, "tracks: " + std::to_string(tracks.points.size()) +
               " points kept of " + std::to_string(sparse.model.points.size()) +
               " (dropped: " + std::to_string(tracks.dropped_short) +
               " short, " + std::to_string(tracks.dropped_error) +
               " high error, " + std::to_string(tracks.dropped_off_object) +
               " off object; " + std::to_string(tracks.split) + " split)");
  if (tracks.points.empty()) {
    throw std::runtime_error("no 3D point survived the track filters; see " +
                             sparse.log_path);
  }
  return tracks;
}

AffineViewReport AddSimulatedViews(const BuildOptions& options,
                                   const SparseReconstruction& sparse,
                                   const RegisteredFeatures& features,
                                   TrackCollapseReport* tracks,
                                   const ProgressFn& say) {
  const AffineViewReport r = AddAffineViews(
      sparse.model,
      [&](int64_t id) {
        return ReadImageGray(
            (fs::path(sparse.images_dir) / sparse.model.images.at(id).name)
                .string());
      },
      [&](int64_t id) -> const std::vector<Keypoint>& {
        return features.keypoints.at(id);
      },
      sparse.features, options.affine, options.tracks, tracks);
  char line[300];
  std::snprintf(line, sizeof(line),
                "affine views: %d simulated views of %d photos, %lld oblique "
                "descriptors tied to points, %d representatives added to %d "
                "of %zu points (%.1f s)",
                r.num_simulated_views, r.num_photos,
                static_cast<long long>(r.num_descriptors),
                r.num_representatives, r.num_points_gained,
                tracks->points.size(), r.seconds);
  Say(say, line);
  return r;
}

// A training photo's depth frame (named as the photo, or its stem with
// .png) in millimetres, or empty when it has none.
cv::Mat TrainingDepthFrame(const BuildOptions& options,
                           const std::string& name) {
  const fs::path file = fs::path(name).filename();
  fs::path path = fs::path(options.depth_dir) / file;
  if (!fs::exists(path))
    path = fs::path(options.depth_dir) / file.stem().concat(".png");
  if (!fs::exists(path)) return cv::Mat();
  return ReadDepthFrame(path.string(), options.depth_scale);
}

DepthScaleReport MeasureTrainingDepthScale(const BuildOptions& options,
                                           const SparseReconstruction& sparse,
                                           const ProgressFn& say) {
  DepthScaleReport r;
  try {
    r = MeasureDepthScale(sparse.model, [&](const std::string& name) {
      return TrainingDepthFrame(options, name);
    });
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(options.depth_dir + ": " + e.what());
  }
  if (r.num_observations < 20) {
    throw std::runtime_error(
        options.depth_dir + ": " + std::to_string(r.num_observations) +
        " observations of the reconstruction have a depth (in " +
        std::to_string(r.num_images) +
        " depth frames named as the photos); 20 are needed for the scale");
  }
  Say(say,
      Format("depth: %.6g mm per reconstruction unit from %d "
             "observations in %d depth frames (spread %.2f%%)",
             r.mm_per_unit, r.num_observations, r.num_images, 100 * r.spread));
  return r;
}

// The model's surface from the training photos' depth frames (and masks).
void FuseTrainingSurface(const BuildOptions& options, ObjectModel* model,
                         const ProgressFn& say) {
  const auto start = timing::Clock::now();
  SurfaceFusionReport r;
  try {
    model->surface = FuseSurface(
        *model, /*mm_per_unit=*/1.0,
        [&](const std::string& name) {
          return TrainingDepthFrame(options, name);
        },
        [&](const std::string& name) {
          if (options.masks_dir.empty()) return cv::Mat();
          const fs::path path = fs::path(options.masks_dir) /
                                (fs::path(name).filename().string() + ".png");
          return fs::exists(path)
                     ? cv::imread(path.string(), cv::IMREAD_GRAYSCALE)
                     : cv::Mat();
        },
        options.surface, &r);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(options.depth_dir + ": " + e.what());
  }
  Say(say, Format("surface: %zu points every %.3g mm from %lld depth samples "
                  "in %d frames (%.1f s)",
                  r.num_points, options.surface.spacing_mm,
                  static_cast<long long>(r.num_samples), r.num_photos,
                  Seconds(start)));
}

FrameStageResult EstimateModelFrame(const BuildOptions& options,
                                    const std::optional<BoardSpec>& board,
                                    const SparseReconstruction& sparse,
                                    TrackCollapseReport* tracks,
                                    const ProgressFn& say) {
  std::vector<Eigen::Vector3d> points;
  for (const CollapsedPoint& p : tracks->points) points.push_back(p.xyz);
  if (board) {
    return BoardObjectFrame(options.board, *board, sparse.images_dir,
                            sparse.model, points, tracks, say);
  }
  std::vector<Rigid3d> cams;
  std::vector<std::string> names;
  for (const auto& [id, im] : sparse.model.images) {
    cams.push_back(im.cam_from_world);
    names.push_back(im.name);
  }
  FrameStageResult result;
  result.frame = EstimateObjectFrame(points, cams, names, options.frame);
  return result;
}

namespace {

// A folder's name, or its parent's when the name only says what the folder
// holds (data/squirrel/images -> "squirrel").
std::string FolderName(const std::string& path) {
  fs::path p = fs::path(path).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();  // A trailing slash.
  std::string name = p.filename().string();
  std::string lower = name;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  static const std::set<std::string> kGeneric = {
      "images", "image", "imgs",  "img",   "photos",  "pictures",
      "frames", "rgb",   "color", "train", "training"};
  const std::string parent = p.parent_path().filename().string();
  if (kGeneric.count(lower) && !parent.empty() && parent != "." &&
      parent != "..")
    return parent;
  return name;
}

}  // namespace

std::string ModelName(const BuildOptions& options) {
  const std::string name = !options.name.empty() ? options.name
                           : options.from_colmap.empty()
                               ? FolderName(options.images_dir)
                               : FolderName(options.from_colmap);
  return name.empty() || name == "." ? "object" : name;
}

// [{"name": ..., "reason": ...}] of the photos left out.
nlohmann::json UnregisteredJson(const std::vector<UnregisteredPhoto>& photos) {
  nlohmann::json out = nlohmann::json::array();
  for (const UnregisteredPhoto& p : photos)
    out.push_back({{"name", p.name}, {"reason", p.reason}});
  return out;
}

nlohmann::json ModelSource(const BuildOptions& options,
                           const SparseReconstruction& sparse,
                           const FrameStageResult& frame,
                           const std::optional<BoardSpec>& board) {
  nlohmann::json source = {
      {"images_dir", options.images_dir},
      {"from_colmap", options.from_colmap},
      {"video", options.video_path},
      {"num_images", sparse.num_images},
      {"num_registered", sparse.num_registered},
      {"unregistered", UnregisteredJson(sparse.unregistered)},
      {"colmap_version", sparse.colmap_version},
      {"builder", "siftcloud scm-build"},
      {"created_utc", UtcNow()},
      {"up_axis", frame.frame.up_source},
      {"min_photos_found", options.self_detection.min_photos},
      {"points_dropped_unfound", 0}};
  source["support_plane_dropped"] = sparse.num_on_support_plane;
  if (options.object_rect) {
    const ObjectRect& r = *options.object_rect;
    source["object_rect"] = {{"image", r.image},
                             {"x", r.x},
                             {"y", r.y},
                             {"width", r.width},
                             {"height", r.height}};
  }
  if (frame.board && board) {
    const BoardSpec& spec = *board;
    const BoardFit& fit = *frame.board;
    source["board"] = {
        {"squares_x", spec.squares_x},
        {"squares_y", spec.squares_y},
        {"square_mm", spec.square_mm},
        {"marker_mm", spec.marker_mm},
        {"dictionary", spec.dictionary},
        {"views", fit.num_views},
        {"points", fit.num_points},
        {"residual_mm", fit.rms_residual_mm},
        {"rotation_median_deg", fit.rotation_median_deg},
        {"rotation_max_deg", fit.rotation_max_deg},
        {"points_below_board_dropped", frame.num_dropped_below_board}};
  }
  return source;
}

int DropUnfoundPoints(const SparseReconstruction& sparse,
                      RegisteredFeatures features,
                      const SelfDetectionOptions& options, ObjectModel* model,
                      const ProgressFn& say) {
  const auto start = timing::Clock::now();
  // The photos in the order of model->cameras (sparse.model.images').
  std::vector<FeatureSet> photos;
  for (const auto& [id, im] : sparse.model.images) {
    FeatureSet f;
    f.keypoints = std::move(features.keypoints.at(id));
    f.descriptors = std::move(features.descriptors.at(id));
    if (static_cast<size_t>(f.descriptors.rows()) != f.keypoints.size()) {
      throw std::runtime_error(
          sparse.database + ": image " + im.name + " has " +
          std::to_string(f.keypoints.size()) + " keypoints but " +
          std::to_string(f.descriptors.rows()) + " descriptors");
    }
    photos.push_back(std::move(f));
  }
  const std::vector<int> found = CountSelfDetections(*model, photos, options);
  std::vector<bool> keep(found.size());
  for (size_t i = 0; i < found.size(); ++i)
    keep[i] = found[i] >= options.min_photos;
  const int kept = static_cast<int>(std::count(keep.begin(), keep.end(), true));
  const int total = static_cast<int>(model->points.size());
  int dropped = 0;
  std::ostringstream line;
  line << "self-detection: ";
  if (kept == 0) {
    line << "no point is found in " << options.min_photos << " of the "
         << photos.size() << " photos; all " << total << " kept";
  } else {
    KeepPoints(model, keep);
    dropped = total - kept;
    line << dropped << " of " << total
         << " points dropped (found in fewer than " << options.min_photos
         << " of the " << photos.size()
         << " photos by the detector's matching)";
  }
  line << "; " << Seconds(start) << " s";
  Say(say, line.str());
  return dropped;
}

void QuantizeModel(const ProductQuantizerOptions& options, ObjectModel* model,
                   const ProgressFn& say) {
  const auto start = timing::Clock::now();
  QuantizeDescriptors(model, options);
  Say(say, "descriptors: " + std::to_string(model->views.size()) +
               " product-quantized to " +
               std::to_string(model->quantizer.subspaces) + " bytes each (" +
               DescriptorCodeName(*model) + ", " +
               std::to_string(model->quantizer.centroids) +
               " centroids per subspace" +
               (model->quantizer.rotated()
                    ? " over " + std::to_string(model->quantizer.dims) +
                          " principal components"
                    : std::string()) +
               "; " + std::to_string(Seconds(start)) + " s)");
}

namespace {

// Refuses, before any work, to overwrite a model without force or to write
// into a folder that does not exist.
void CheckOutput(const BuildOptions& options) {
  if (fs::exists(options.out) && !options.force) {
    throw std::runtime_error(options.out +
                             ": already exists; pass --force to overwrite it");
  }
  const fs::path out_dir = fs::absolute(options.out).parent_path();
  if (!fs::is_directory(out_dir)) {
    throw std::runtime_error(options.out + ": output folder " +
                             out_dir.string() + " does not exist");
  }
}

std::string WorkspaceFor(const BuildOptions& options) {
  if (!options.workspace.empty()) return options.workspace;
  return fs::path(options.out).replace_extension("").string() + "_workspace";
}

// The report's figures of the finished model.
void SummarizeModel(const ObjectModel& model, BuildReport* report) {
  report->num_points = static_cast<int>(model.points.size());
  report->num_views = static_cast<int>(model.views.size());
  double track_sum = 0, err_sum = 0;
  for (const PointStats& s : model.stats) {
    track_sum += s.track_length;
    err_sum += s.reproj_error_px;
  }
  report->mean_track_length = track_sum / model.stats.size();
  report->mean_reproj_error_px = err_sum / model.stats.size();
}

// The object's points alone: inside options.object_rect, or (without
// masks, a rectangle or a board) without the plane it stands on
// (builder/object_region.h), said in the progress.
void RestrictToObject(const BuildOptions& options, SparseReconstruction* sparse,
                      BuildReport* report, const ProgressFn& progress) {
  if (options.object_rect) {
    const ObjectRegionReport region =
        KeepInsideRect(*options.object_rect, &sparse->model);
    const ObjectRect& r = *options.object_rect;
    char line[400];
    std::snprintf(line, sizeof(line),
                  "object region: %d of %d points kept (%.0f%%) inside the "
                  "rectangle %.0f,%.0f %.0fx%.0f on %s (%d project into it) "
                  "at depths %.3g-%.3g from that camera%s",
                  region.kept, region.total,
                  region.total ? 100.0 * region.kept / region.total : 0.0, r.x,
                  r.y, r.width, r.height, r.image.c_str(), region.in_rect,
                  region.near, region.far,
                  region.plane_found ? (", " + std::to_string(region.on_plane) +
                                        " more on the supporting plane dropped")
                                           .c_str()
                                     : "; no supporting plane found");
    Say(progress, line);
    report->num_outside_object_rect = region.total - region.kept;
  } else if (options.masks_dir.empty() && options.board_path.empty() &&
             options.remove_support_plane) {
    // (With a board, the board's own plane drops what lies below it.)
    const SupportPlaneReport plane = RemoveSupportingPlane(&sparse->model);
    if (plane.found) {
      Say(progress, "support plane: " + std::to_string(plane.removed) + " of " +
                        std::to_string(plane.total) +
                        " points on the plane the object stands on (a "
                        "table) dropped (--keep-plane keeps them)");
    } else if (10 * plane.on_plane >= plane.total) {
      char line[300];
      std::snprintf(line, sizeof(line),
                    "support plane: none dropped (the largest plane holds "
                    "%d of %d points, %.0f%% of the cameras on one side of "
                    "it, its spread %.2f times the rest's; a support needs "
                    "25%%, 90%% and 1.25)",
                    plane.on_plane, plane.total,
                    100 * plane.camera_side_fraction, plane.spread_ratio);
      Say(progress, line);
    }
    sparse->num_on_support_plane = plane.removed;
    report->num_on_support_plane = plane.removed;
  }
}

// What the optional stages measured, in the model's source record.
void RecordMeasurements(const BuildOptions& options, const BuildReport& report,
                        nlohmann::json* source) {
  if (report.depth_scale) {
    (*source)["depth"] = {
        {"folder", options.depth_dir},
        {"depth_scale", options.depth_scale},
        {"observations", report.depth_scale->num_observations},
        {"frames", report.depth_scale->num_images},
        {"spread", report.depth_scale->spread}};
  }
  if (report.affine) {
    (*source)["affine_views"] = {
        {"tilts", options.affine.tilts},
        {"rotation_step_deg", options.affine.rotation_step_deg},
        {"representatives", report.affine->num_representatives},
        {"points", report.affine->num_points_gained}};
  }
}

}  // namespace

BuildReport RunBuild(const BuildOptions& options, const ProgressFn& progress) {
  options.Check();
  // A bad board file fails before hours of structure-from-motion.
  std::optional<BoardSpec> board;
  if (!options.board_path.empty()) board = ReadBoard(options.board_path);
  const auto start = timing::Clock::now();
  CheckOutput(options);
  BuildReport report;
  report.workspace = WorkspaceFor(options);

  SparseReconstruction sparse =
      options.from_colmap.empty()
          ? ReconstructFromPhotos(options, report.workspace, progress)
          : ReadColmapWorkspace(options.from_colmap, options.sfm.features,
                                progress);
  RestrictToObject(options, &sparse, &report, progress);
  report.num_images = sparse.num_images;
  report.num_registered = sparse.num_registered;
  report.unregistered = sparse.unregistered;
  report.num_features = sparse.num_features;
  report.raw_feature_bytes = sparse.num_features * (128 + 4 * 4);

  RegisteredFeatures features = ReadRegisteredFeatures(
      sparse, /*with_keypoints=*/options.self_detection.min_photos > 0 ||
                  options.affine_views);
  TrackCollapseReport tracks =
      CollapseRegisteredTracks(sparse, features, options.tracks, progress);
  if (options.affine_views)
    report.affine =
        AddSimulatedViews(options, sparse, features, &tracks, progress);
  BuildOptions framing = options;
  if (!options.depth_dir.empty()) {
    report.depth_scale = MeasureTrainingDepthScale(options, sparse, progress);
    framing.frame.mm_per_sfm_unit = report.depth_scale->mm_per_unit;
    framing.frame.measured_scale_source =
        Format("depth (%d observations)", report.depth_scale->num_observations);
  }
  const FrameStageResult frame =
      EstimateModelFrame(framing, board, sparse, &tracks, progress);
  report.up_source = frame.frame.up_source;
  report.units = frame.frame.units;
  report.scale_source = frame.frame.scale_source;
  report.board = frame.board;
  report.num_dropped_below_board = frame.num_dropped_below_board;

  ObjectModel model = AssembleModel(sparse.model, tracks, frame.frame,
                                    sparse.features, ModelName(options));
  model.descriptor_kind = sparse.descriptor_kind;
  model.source = ModelSource(options, sparse, frame, board);
  RecordMeasurements(options, report, &model.source);
  if (options.self_detection.min_photos > 0 && !model.views.empty()) {
    report.num_dropped_unfound = DropUnfoundPoints(
        sparse, std::move(features), options.self_detection, &model, progress);
    if (report.num_dropped_unfound > 0)
      model.source["points_dropped_unfound"] = report.num_dropped_unfound;
  }
  if (!options.depth_dir.empty() && options.fuse_surface && model.units == "mm")
    FuseTrainingSurface(options, &model, progress);
  SummarizeModel(model, &report);
  if (options.quantize && !model.views.empty())
    QuantizeModel(options.quantizer, &model, progress);

  const std::string bytes = SerializeModel(model);
  WriteFileAtomic(options.out, bytes);
  report.model_bytes = static_cast<int64_t>(bytes.size());
  if (!options.ply_path.empty()) WritePly(options.ply_path, model);
  report.total_s = Seconds(start);
  Say(progress, "model: " + options.out + " (" +
                    std::to_string(report.num_points) + " points, " +
                    std::to_string(report.num_views) + " descriptors, " +
                    std::to_string(report.model_bytes) + " bytes; " +
                    std::to_string(report.total_s) + " s total)");
  return report;
}

}  // namespace scm
