#include "builder/build.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "builder/colmap_database.h"
#include "builder/ply_export.h"
#include "builder/self_detection.h"
#include "common/camera.h"
#include "common/file_util.h"
#include "common/image_io.h"

namespace scm {
namespace {

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// Detects the board in every registered photo, fits it to the
// reconstruction and derives the object frame from it; drops the collapsed
// points on or below the board.
ObjectFrame BoardObjectFrame(
    const BuildOptions& options, const BoardSpec& spec,
    const std::string& images_dir, const SfmModel& sfm,
    const std::vector<Eigen::Vector3d>& points, TrackCollapseReport* tracks,
    BuildReport* report, const std::function<void(const std::string&)>& say) {
  namespace fs = std::filesystem;
  const auto start = std::chrono::steady_clock::now();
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
  const BoardFit fit = FitBoard(views, spec, options.board);
  const double detect_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  char line[400];
  std::snprintf(line, sizeof(line),
                "board: found in %d of %zu registered images (%.1f s); %d "
                "board points (%d observations) fit with %.3f mm residual; "
                "scale %.4g mm per reconstruction unit; rotations from the "
                "board alone agree with the reconstruction's to %.3f deg "
                "(median), %.3f deg (worst)",
                fit.num_views, views.size(), detect_s, fit.num_points,
                fit.num_observations, fit.rms_residual_mm,
                1.0 / fit.world_from_board.scale, fit.rotation_median_deg,
                fit.rotation_max_deg);
  say(line);
  if (!fit.disagreeing_views.empty()) {
    std::string names;
    for (size_t i = 0; i < fit.disagreeing_views.size() && i < 5; ++i)
      names += (i ? ", " : "") + fit.disagreeing_views[i];
    say("warning: " + std::to_string(fit.disagreeing_views.size()) +
        " views disagree with the board by more than " +
        std::to_string(options.board.max_rotation_disagreement_deg) + " deg (" +
        names + (fit.disagreeing_views.size() > 5 ? ", ..." : "") +
        "); their reconstructed poses may be wrong");
  }
  std::vector<bool> keep;
  const ObjectFrame frame =
      ObjectFrameFromBoard(fit, points, views, spec, options.board, &keep);
  std::vector<CollapsedPoint> kept;
  for (size_t i = 0; i < keep.size(); ++i) {
    if (keep[i]) kept.push_back(std::move(tracks->points[i]));
  }
  report->num_dropped_below_board =
      static_cast<int>(tracks->points.size() - kept.size());
  tracks->points = std::move(kept);
  char kept_line[200];
  std::snprintf(kept_line, sizeof(kept_line),
                "board: %d points of the board, what it lies on or the "
                "surroundings (lower than %.1f mm above it, or away from the "
                "object) left out of the model, %zu kept",
                report->num_dropped_below_board, options.board.clearance_mm,
                tracks->points.size());
  say(kept_line);
  report->board = fit;
  return frame;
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
  frame.Check();
  if (quantize) quantizer.Check();
  if (min_features_per_photo < 0)
    throw std::invalid_argument("--min-features must be >= 0");
  if (max_images > 65535) {
    throw std::invalid_argument(
        "--max-images above 65535: the model file indexes its cameras with "
        "16 bits");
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

BuildReport RunBuild(const BuildOptions& options,
                     const std::function<void(const std::string&)>& progress) {
  namespace fs = std::filesystem;
  options.Check();
  // A bad board file fails before hours of structure-from-motion.
  std::optional<BoardSpec> board;
  if (!options.board_path.empty()) board = ReadBoard(options.board_path);
  const auto start = std::chrono::steady_clock::now();
  auto say = [&](const std::string& s) {
    if (progress) progress(s);
  };
  if (fs::exists(options.out) && !options.force) {
    throw std::runtime_error(options.out +
                             ": already exists; pass --force to overwrite it");
  }
  const fs::path out_dir = fs::absolute(options.out).parent_path();
  if (!fs::is_directory(out_dir)) {
    throw std::runtime_error(options.out + ": output folder " +
                             out_dir.string() + " does not exist");
  }
  BuildReport report;
  report.workspace =
      options.workspace.empty()
          ? (fs::path(options.out).replace_extension("").string() +
             "_workspace")
          : options.workspace;

  SfmModel sfm_model;
  std::string colmap_version, log_path, db_path;
  std::string images_dir;  // Where the photos are (frames of a video).
  DescriptorKind descriptor_kind = DescriptorKind::kRootSiftU8;
  FeatureOptions feature_options = options.sfm.features;
  if (!options.from_colmap.empty()) {
    // A workspace made elsewhere: database.db and the largest sparse model.
    const fs::path ws(options.from_colmap);
    db_path = (ws / "database.db").string();
    if (!FileExists(db_path)) {
      throw std::runtime_error(options.from_colmap +
                               ": no database.db in this COLMAP workspace");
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
      if (m.images.size() > sfm_model.images.size()) sfm_model = std::move(m);
    }
    if (sfm_model.images.empty()) {
      throw std::runtime_error(
          options.from_colmap +
          ": no binary sparse model (sparse/N/points3D.bin); convert a "
          "text model with `colmap model_converter --output_type BIN`");
    }
    {
      ColmapDatabase db(db_path);
      report.num_images = static_cast<int>(db.ReadImages().size());
    }
    report.num_registered = static_cast<int>(sfm_model.images.size());
    colmap_version = "external workspace";
    log_path = db_path;
    descriptor_kind = DescriptorKind::kColmapSiftU8;
    say("from COLMAP workspace " + options.from_colmap + ": " +
        std::to_string(report.num_registered) + " of " +
        std::to_string(report.num_images) + " images registered, " +
        std::to_string(sfm_model.points.size()) + " points");
  } else {
    images_dir = options.images_dir;
    if (!options.video_path.empty()) {
      images_dir = (fs::path(report.workspace) / "frames").string();
      std::error_code ec;
      fs::remove_all(images_dir, ec);
      const VideoSamplingReport v =
          SampleVideoFrames(options.video_path, images_dir, options.video);
      say("video: kept " + std::to_string(v.files.size()) + " of " +
          std::to_string(v.num_frames_read) + " frames (" +
          std::to_string(v.num_blurred) + " judged blurred) into " +
          images_dir);
    }
    ImageSetOptions set_options;
    set_options.images_dir = images_dir;
    set_options.masks_dir = options.masks_dir;
    set_options.max_images = options.max_images;
    const ImageSet set = LoadImageSet(set_options);
    for (const std::string& s : set.skipped)
      say("warning: skipping non-image file " + s);
    for (const std::string& s : set.unreadable)
      say("warning: skipping unreadable image " + s);
    if (!options.masks_dir.empty() && !set.missing_masks.empty()) {
      say("warning: " + std::to_string(set.missing_masks.size()) +
          " images have no mask (first: " + set.missing_masks.front() + ")");
    }
    if (set.images.empty()) {
      throw std::runtime_error(options.images_dir + ": no readable images");
    }
    report.num_images = static_cast<int>(set.images.size());
    say("images: " + std::to_string(report.num_images) + " in " +
        options.images_dir);

    if (options.min_features_per_photo > 0) {
      const auto choose_start = std::chrono::steady_clock::now();
      const ContrastChoice c = ChooseContrastThreshold(
          set, feature_options, options.min_features_per_photo);
      if (c.threshold != feature_options.contrast_threshold) {
        std::ostringstream line;
        line << "features: weak texture: median " << c.initial_median
             << " features per photo at contrast threshold "
             << feature_options.contrast_threshold << " (" << c.sample_size
             << " photos sampled); using " << c.threshold << " (median "
             << c.median << "; "
             << std::chrono::duration<double>(std::chrono::steady_clock::now() -
                                              choose_start)
                    .count()
             << " s)";
        say(line.str());
        feature_options.contrast_threshold = c.threshold;
      }
    }
    SfmOptions sfm_options = options.sfm;
    sfm_options.features = feature_options;
    sfm_options.workspace = report.workspace;
    if (!options.camera_path.empty()) {
      sfm_options.camera = ReadCalibration(options.camera_path);
      say("camera: " + options.camera_path + ": " +
          DescribeIntrinsics(*sfm_options.camera) + ", fixed in mapping");
      // Photos of another size get the calibration rescaled, with a warning;
      // another aspect ratio is refused (CalibrationForImage), before any
      // work is done.
      std::set<std::pair<int, int>> sizes;
      for (const ImageEntry& e : set.images) {
        if (!sizes.insert({e.width, e.height}).second) continue;
        std::string note;
        CalibrationForImage(*sfm_options.camera, e.width, e.height,
                            options.camera_path, &note);
        if (!note.empty()) say("warning: " + note);
      }
    }
    SfmReport sfm = RunStructureFromMotion(set, sfm_options, say);
    report.num_features = sfm.num_features;
    report.raw_feature_bytes = sfm.num_features * (128 + 4 * 4);
    report.num_registered = sfm.num_registered_images;
    sfm_model = std::move(sfm.model);
    colmap_version = sfm.colmap_version;
    log_path = sfm.log_path;
    db_path = (fs::path(report.workspace) / "database.db").string();
  }

  // Features of the registered images, from the database, matched by
  // image name (ids in an external workspace need not follow ours).
  std::map<int64_t, DescriptorMatrix> descriptors;
  std::map<int64_t, std::vector<Keypoint>> keypoints;
  {
    ColmapDatabase db(db_path);
    std::map<std::string, int64_t> db_ids;
    for (const ColmapImageRow& r : db.ReadImages()) db_ids[r.name] = r.image_id;
    for (const auto& [id, im] : sfm_model.images) {
      auto it = db_ids.find(im.name);
      if (it == db_ids.end()) {
        throw std::runtime_error(db_path + ": image " + im.name +
                                 " of the sparse model is missing");
      }
      descriptors[id] = db.ReadDescriptors(it->second);
      if (options.self_detection.min_photos > 0)
        keypoints[id] = db.ReadKeypoints(it->second);
    }
  }
  TrackCollapseReport tracks = CollapseTracks(
      sfm_model,
      [&](int64_t id) -> const DescriptorMatrix& { return descriptors.at(id); },
      options.tracks);
  say("tracks: " + std::to_string(tracks.points.size()) + " points kept of " +
      std::to_string(sfm_model.points.size()) +
      " (dropped: " + std::to_string(tracks.dropped_short) + " short, " +
      std::to_string(tracks.dropped_error) + " high error, " +
      std::to_string(tracks.dropped_off_object) + " off object; " +
      std::to_string(tracks.split) + " split)");
  if (tracks.points.empty()) {
    throw std::runtime_error("no 3D point survived the track filters; see " +
                             log_path);
  }

  std::vector<Eigen::Vector3d> points;
  for (const CollapsedPoint& p : tracks.points) points.push_back(p.xyz);
  ObjectFrame frame;
  if (!options.board_path.empty()) {
    frame = BoardObjectFrame(options, *board, images_dir, sfm_model, points,
                             &tracks, &report, say);
  } else {
    std::vector<Rigid3d> cams;
    std::vector<std::string> names;
    for (const auto& [id, im] : sfm_model.images) {
      cams.push_back(im.cam_from_world);
      names.push_back(im.name);
    }
    frame = EstimateObjectFrame(points, cams, names, options.frame);
  }
  report.up_source = frame.up_source;
  report.units = frame.units;
  report.scale_source = frame.scale_source;

  const std::string name =
      !options.name.empty() ? options.name
      : options.from_colmap.empty()
          ? fs::path(options.images_dir).lexically_normal().filename().string()
          : fs::path(options.from_colmap)
                .lexically_normal()
                .filename()
                .string();
  ObjectModel model = AssembleModel(sfm_model, tracks, frame, feature_options,
                                    name.empty() ? "object" : name);
  model.descriptor_kind = descriptor_kind;
  model.source = {{"images_dir", options.images_dir},
                  {"from_colmap", options.from_colmap},
                  {"video", options.video_path},
                  {"num_images", report.num_images},
                  {"num_registered", report.num_registered},
                  {"colmap_version", colmap_version},
                  {"builder", "siftcloud scm-build"},
                  {"created_utc", UtcNow()},
                  {"up_axis", frame.up_source},
                  {"min_photos_found", options.self_detection.min_photos},
                  {"points_dropped_unfound", 0}};
  if (report.board) {
    const BoardSpec& spec = *board;
    model.source["board"] = {
        {"squares_x", spec.squares_x},
        {"squares_y", spec.squares_y},
        {"square_mm", spec.square_mm},
        {"marker_mm", spec.marker_mm},
        {"dictionary", spec.dictionary},
        {"views", report.board->num_views},
        {"points", report.board->num_points},
        {"residual_mm", report.board->rms_residual_mm},
        {"rotation_median_deg", report.board->rotation_median_deg},
        {"rotation_max_deg", report.board->rotation_max_deg},
        {"points_below_board_dropped", report.num_dropped_below_board}};
  }
  if (options.self_detection.min_photos > 0 && !model.views.empty()) {
    const auto self_start = std::chrono::steady_clock::now();
    // The photos in the order of model.cameras (sfm_model.images').
    std::vector<FeatureSet> photos;
    for (const auto& [id, im] : sfm_model.images) {
      FeatureSet f;
      f.keypoints = std::move(keypoints.at(id));
      f.descriptors = std::move(descriptors.at(id));
      if (static_cast<size_t>(f.descriptors.rows()) != f.keypoints.size()) {
        throw std::runtime_error(
            db_path + ": image " + im.name + " has " +
            std::to_string(f.keypoints.size()) + " keypoints but " +
            std::to_string(f.descriptors.rows()) + " descriptors");
      }
      photos.push_back(std::move(f));
    }
    const std::vector<int> found =
        CountSelfDetections(model, photos, options.self_detection);
    std::vector<bool> keep(found.size());
    for (size_t i = 0; i < found.size(); ++i)
      keep[i] = found[i] >= options.self_detection.min_photos;
    const int kept =
        static_cast<int>(std::count(keep.begin(), keep.end(), true));
    const int total = static_cast<int>(model.points.size());
    std::ostringstream line;
    line << "self-detection: ";
    if (kept == 0) {
      line << "no point is found in " << options.self_detection.min_photos
           << " of the " << photos.size() << " photos; all " << total
           << " kept";
    } else {
      KeepPoints(&model, keep);
      report.num_dropped_unfound = total - kept;
      model.source["points_dropped_unfound"] = report.num_dropped_unfound;
      line << report.num_dropped_unfound << " of " << total
           << " points dropped (found in fewer than "
           << options.self_detection.min_photos << " of the " << photos.size()
           << " photos by the detector's matching)";
    }
    line << "; "
         << std::chrono::duration<double>(std::chrono::steady_clock::now() -
                                          self_start)
                .count()
         << " s";
    say(line.str());
  }
  report.num_points = static_cast<int>(model.points.size());
  report.num_views = static_cast<int>(model.views.size());
  double track_sum = 0, err_sum = 0;
  for (const PointStats& s : model.stats) {
    track_sum += s.track_length;
    err_sum += s.reproj_error_px;
  }
  report.mean_track_length = track_sum / model.stats.size();
  report.mean_reproj_error_px = err_sum / model.stats.size();

  if (options.quantize && !model.views.empty()) {
    const auto quantize_start = std::chrono::steady_clock::now();
    QuantizeDescriptors(&model, options.quantizer);
    say("descriptors: " + std::to_string(model.views.size()) +
        " product-quantized to " + std::to_string(model.quantizer.subspaces) +
        " bytes each (" + DescriptorCodeName(model) + ", " +
        std::to_string(model.quantizer.centroids) + " centroids per subspace" +
        (model.quantizer.rotated()
             ? " over " + std::to_string(model.quantizer.dims) +
                   " principal components"
             : std::string()) +
        "; " +
        std::to_string(std::chrono::duration<double>(
                           std::chrono::steady_clock::now() - quantize_start)
                           .count()) +
        " s)");
  }
  const std::string bytes = SerializeModel(model);
  WriteFileAtomic(options.out, bytes);
  report.model_bytes = static_cast<int64_t>(bytes.size());
  if (!options.ply_path.empty()) WritePly(options.ply_path, model);
  report.total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  say("model: " + options.out + " (" + std::to_string(report.num_points) +
      " points, " + std::to_string(report.num_views) + " descriptors, " +
      std::to_string(report.model_bytes) + " bytes; " +
      std::to_string(report.total_s) + " s total)");
  return report;
}

}  // namespace scm
