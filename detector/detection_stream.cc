#include "detector/detection_stream.h"

#include <cmath>
#include <filesystem>

#include <chrono>
#include <fstream>
#include <stdexcept>

#include "common/file_util.h"
#include "common/strings.h"
#include "detector/confidence.h"

namespace scm {

double ResidentMegabytes() {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key) {
    if (key == "VmRSS:") {
      double kb = 0;
      status >> kb;
      return kb / 1024.0;
    }
    status.ignore(1 << 16, '\n');
  }
  return -1;
}

void FrameCameraOptions::Check() const {
  if (!calibration && !(fx > 0))
    throw std::invalid_argument(
        "frame camera: give a calibration or a focal length fx > 0");
}

CameraIntrinsics FrameCameraOptions::ForFrame(int width, int height,
                                              std::string* note) const {
  if (calibration) {
    return CalibrationForImage(*calibration, width, height, calibration_path,
                               note);
  }
  CameraIntrinsics camera = CameraIntrinsics::Pinhole(width, height, fx);
  camera.fy = fy > 0 ? fy : fx;
  if (cx >= 0) camera.cx = cx;
  if (cy >= 0) camera.cy = cy;
  return camera;
}

void DetectionStreamOptions::Check() const {
  if (every < 1)
    throw std::invalid_argument("detection stream: every must be 1 or more");
  if (max_frames < 0)
    throw std::invalid_argument(
        "detection stream: max_frames must be 0 or more");
  if (!(smooth > 0 && smooth <= 1))
    throw std::invalid_argument("detection stream: smooth must be in (0, 1]");
  flow.Check();
  camera.Check();
  if (!depth_dir.empty()) {
    if (!(depth_scale > 0) || !std::isfinite(depth_scale))
      throw std::invalid_argument(
          "detection stream: depth_scale must be positive");
    if (depth_mm_per_unit && !(*depth_mm_per_unit > 0))
      throw std::invalid_argument(
          "detection stream: depth_mm_per_unit must be positive");
    depth.Check();
  }
  if (stereo) {
    if (right_dir.empty() == !side_by_side)
      throw std::invalid_argument(
          "detection stream: a stereo rig needs right frames from a folder "
          "or side-by-side frames (one of the two)");
    if (stereo_mm_per_unit && !(*stereo_mm_per_unit > 0))
      throw std::invalid_argument(
          "detection stream: stereo_mm_per_unit must be positive");
    stereo_options.Check();
  } else if (!right_dir.empty() || side_by_side) {
    throw std::invalid_argument(
        "detection stream: right frames need a stereo rig");
  }
}

DetectionStream::DetectionStream(const Detector& detector,
                                 const DetectionStreamOptions& options,
                                 const DetectionStreamSinks& sinks)
    : detector_(detector), options_(options), sinks_(sinks) {
  options_.Check();
  // Depth and stereo are metric: a model without units cannot be compared
  // with them.
  const bool depth_units =
      !options_.depth_dir.empty() && !options_.depth_mm_per_unit;
  const bool stereo_units = options_.stereo && !options_.stereo_mm_per_unit;
  for (const ObjectModel& m : detector_.models()) {
    if (m.units == "mm") continue;
    const char* flag = depth_units ? "--depth" : "--stereo";
    if (depth_units || stereo_units)
      throw std::invalid_argument(
          std::string(flag) + ": model " + m.name + " has no metric units (" +
          m.units +
          "); build it in millimetres (--board, --object-size, "
          "--known-distance) or give " +
          flag + "-mm-per-unit");
  }
  for (const ObjectModel& m : detector_.models())
    noise_px_.push_back(ModelNoisePx(m));
  summary_.found.assign(detector_.models().size(), 0);
  if (options_.track) {
    tracker_ = std::make_unique<SequenceTracker>(detector_, options_.flow);
    if (options_.smooth < 1.0)
      smoother_ = std::make_unique<PoseSmoother>(options_.smooth);
  }
}

DetectionStream::~DetectionStream() = default;

bool DetectionStream::Run(FrameSource* source) {
  Frame frame;
  for (int n = 0; source->Next(&frame); ++n) {
    if (n % options_.every != 0) continue;
    if (options_.max_frames > 0 && summary_.processed >= options_.max_frames)
      break;
    if (!Process(frame)) return false;
    if (quit_) break;
  }
  return true;
}

DetectionStreamSummary DetectionStream::summary() const {
  DetectionStreamSummary s = summary_;
  if (tracker_) {
    s.flow_frames = tracker_->flow_frames();
    s.detector_frames = tracker_->detector_frames();
  }
  return s;
}

bool DetectionStream::Process(const Frame& frame) {
  ++summary_.processed;
  FrameRecord record;
  record.frame = frame.name;
  record.skipped = frame.skipped;
  summary_.skipped += frame.skipped;
  if (!frame.error.empty() || frame.image.empty())
    return Fail(frame.error.empty() ? "empty frame" : frame.error, &record);
  if (options_.side_by_side) {
    // The left half is the frame, the right half its stereo partner.
    if (frame.image.cols < 32 || frame.image.cols % 2 != 0)
      return Fail("--side-by-side: the frame is " +
                      std::to_string(frame.image.cols) +
                      " pixels wide, not two halves of equal width",
                  &record);
    const int half = frame.image.cols / 2;
    Frame left = frame;
    left.image = frame.image(cv::Rect(0, 0, half, frame.image.rows)).clone();
    return ProcessFrame(
        left, frame.image(cv::Rect(half, 0, half, frame.image.rows)).clone(),
        &record);
  }
  return ProcessFrame(frame, cv::Mat(), &record);
}

bool DetectionStream::ProcessFrame(const Frame& frame, const cv::Mat& right,
                                   FrameRecord* out) {
  FrameRecord& record = *out;
  bool ok = true;
  const std::optional<CameraIntrinsics> camera = CameraOf(frame, &record, &ok);
  if (!camera) return ok;
  const auto t0 = std::chrono::steady_clock::now();
  const std::optional<DetectionReport> report =
      Detect(frame, *camera, &record, &ok);
  if (!report) return ok;
  std::vector<Detection> shown = report->detections;
  double depth_ms = -1;
  if (!options_.depth_dir.empty()) {
    const auto td = std::chrono::steady_clock::now();
    if (!ApplyDepth(frame, *camera, &shown, &record, &ok)) return ok;
    depth_ms = std::chrono::duration<double, std::milli>(
                   std::chrono::steady_clock::now() - td)
                   .count();
  }
  double stereo_ms = -1;
  if (options_.stereo) {
    const auto ts = std::chrono::steady_clock::now();
    if (!ApplyStereo(frame, *camera, right, &shown, &record, &ok)) return ok;
    stereo_ms = std::chrono::duration<double, std::milli>(
                    std::chrono::steady_clock::now() - ts)
                    .count();
  }
  Smooth(&shown);
  const double total_ms = std::chrono::duration<double, std::milli>(
                              std::chrono::steady_clock::now() - t0)
                              .count();
  for (const Detection& d : shown) {
    record.detections.push_back(RecordOf(d));
    ++summary_.found[d.model_index];
  }
  record.timing_ms = report->timing_ms;
  if (depth_ms >= 0) record.timing_ms["depth"] = depth_ms;
  if (stereo_ms >= 0) record.timing_ms["stereo"] = stereo_ms;
  record.timing_ms["total"] = total_ms;
  record.num_features = report->num_features;
  if (!WriteLine(&record)) return false;
  return WriteBopAndOverlay(frame, *camera, shown, total_ms);
}

std::optional<CameraIntrinsics> DetectionStream::CameraOf(const Frame& frame,
                                                          FrameRecord* record,
                                                          bool* ok) {
  const int width = frame.image.cols, height = frame.image.rows;
  if (!options_.camera.calibration)
    return options_.camera.ForFrame(width, height, nullptr);
  // Another size is rescaled (warned once); another aspect ratio is an
  // error of this frame (a folder may mix sizes).
  std::string note;
  CameraIntrinsics camera;
  try {
    camera = options_.camera.ForFrame(width, height, &note);
  } catch (const std::exception& e) {
    if (!warned_aspect_) {
      Log("error", Printable(e.what()));
      warned_aspect_ = true;
    }
    *ok = Fail(e.what(), record);
    return std::nullopt;
  }
  if (!note.empty() && !warned_size_) {
    Log("warning", Printable(note));
    warned_size_ = true;
  }
  return camera;
}

std::optional<DetectionReport> DetectionStream::Detect(
    const Frame& frame, const CameraIntrinsics& camera, FrameRecord* record,
    bool* ok) {
  try {
    return tracker_ ? tracker_->Next(frame.image, camera)
                    : detector_.Detect(frame.image, camera);
  } catch (const std::exception& e) {
    // Never a crash on a frame: the frame is reported, the run goes on.
    *ok = Fail(std::string("detection failed: ") + e.what(), record);
    return std::nullopt;
  }
}

bool DetectionStream::ApplyDepth(const Frame& frame,
                                 const CameraIntrinsics& camera,
                                 std::vector<Detection>* detections,
                                 FrameRecord* record, bool* ok) {
  namespace fs = std::filesystem;
  const fs::path name = fs::path(frame.name).filename();
  fs::path path = fs::path(options_.depth_dir) / name;
  std::error_code error;
  if (!fs::exists(path, error))
    path = fs::path(options_.depth_dir) / name.stem().concat(".png");
  cv::Mat depth;
  try {
    depth = ReadDepthFrame(path.string(), options_.depth_scale);
  } catch (const std::exception& e) {
    *ok = Fail(std::string("depth: ") + e.what(), record);
    return false;
  }
  if (options_.depth_rig) {
    try {
      StereoCalibration rig = *options_.depth_rig;
      rig.left = camera;
      rig.right = CalibrationForImage(options_.depth_rig->right, depth.cols,
                                      depth.rows, options_.depth_rig_path);
      depth = RegisterDepthToColour(depth, rig);
    } catch (const std::exception& e) {
      *ok = Fail("depth: " + path.string() + ": " + e.what(), record);
      return false;
    }
  }
  if (depth.cols != frame.image.cols || depth.rows != frame.image.rows) {
    *ok = Fail("depth: " + path.string() + " is " + std::to_string(depth.cols) +
                   "x" + std::to_string(depth.rows) + ", the frame " +
                   std::to_string(frame.image.cols) + "x" +
                   std::to_string(frame.image.rows) +
                   " (depth frames must be registered to the colour frames)",
               record);
    return false;
  }
  std::vector<Detection> kept;
  for (Detection& d : *detections) {
    const ObjectModel& model = detector_.models()[d.model_index];
    DepthOptions options = options_.depth;
    // --depth-mm-per-unit is for the models without metric units.
    options.mm_per_unit =
        model.units == "mm"
            ? 1.0
            : options_.depth_mm_per_unit.value_or(options_.depth.mm_per_unit);
    const DepthReport r = RefineWithDepth(model, d, depth, camera,
                                          detector_.options().guided, options);
    if (std::abs(r.scale_ratio - 1) > options.max_scale_change &&
        !warned_depth_scale_) {
      Log("warning",
          Format("depth: %s's inliers are %.3g times as far in the depth "
                 "frame %s as the pose puts them: not refined (check "
                 "--depth-scale, the model's units and the registration)",
                 Printable(model.name).c_str(), r.scale_ratio,
                 Printable(path.string()).c_str()));
      warned_depth_scale_ = true;
    }
    if (r.rejected) continue;
    d.cam_from_object = r.cam_from_object;
    d.depth_points = r.num_points;
    d.depth_rms_mm = r.depth_rms_mm;
    d.depth_reproj_px = r.reproj_rms_px;
    d.depth_free_space = r.FreeSpaceFraction();
    d.depth_surface = r.surface;
    kept.push_back(d);
  }
  *detections = std::move(kept);
  return true;
}

// A right-frame search region at least this many pixels across is searched
// from the input resolution (not the upsampled octave).
constexpr int kCoarseRightPx = 160;

bool DetectionStream::ApplyStereo(const Frame& frame,
                                  const CameraIntrinsics& camera,
                                  const cv::Mat& right_half,
                                  std::vector<Detection>* detections,
                                  FrameRecord* record, bool* ok) {
  namespace fs = std::filesystem;
  cv::Mat right = right_half;
  std::string right_name = frame.name + " (right half)";
  if (right.empty()) {
    const fs::path path =
        fs::path(options_.right_dir) / fs::path(frame.name).filename();
    right_name = path.string();
    try {
      right = ReadImageGray(path.string());
    } catch (const std::exception& e) {
      *ok = Fail(std::string("stereo: ") + e.what(), record);
      return false;
    }
  }
  if (detections->empty()) return true;
  StereoCalibration rig;
  rig.left = camera;
  rig.right_from_left = options_.stereo->right_from_left;
  std::string note;
  try {
    rig.right = CalibrationForImage(options_.stereo->right, right.cols,
                                    right.rows, options_.stereo_path, &note);
  } catch (const std::exception& e) {
    *ok =
        Fail(std::string("stereo: right frame ") + right_name + ": " + e.what(),
             record);
    return false;
  }
  if (!note.empty() && !warned_right_size_) {
    Log("warning", Printable("stereo: right frames: " + note));
    warned_right_size_ = true;
  }
  StereoFrames frames;
  try {
    frames.left = ToGray8(frame.image);
    frames.right = ToGray8(right);
  } catch (const std::exception& e) {
    *ok =
        Fail(std::string("stereo: right frame ") + right_name + ": " + e.what(),
             record);
    return false;
  }
  // The right frame's SIFT features, extracted once where any detection can
  // lie (the first detection asks for them); patches for the inliers that
  // no descriptor finds (stereo.h).
  std::vector<StereoOptions> per_detection;
  for (const Detection& d : *detections) {
    StereoOptions o = options_.stereo_options;
    o.mm_per_unit = detector_.models()[d.model_index].units == "mm"
                        ? 1.0
                        : options_.stereo_mm_per_unit.value_or(
                              options_.stereo_options.mm_per_unit);
    per_detection.push_back(o);
  }
  std::optional<FeatureSet> features;
  auto right_features = [&]() -> const FeatureSet* {
    if (features) return &*features;
    features.emplace();
    cv::Rect roi;
    for (size_t i = 0; i < detections->size(); ++i)
      roi |= RightSearchRegion(detector_.models()[(*detections)[i].model_index],
                               (*detections)[i], rig, per_detection[i]);
    if (roi.empty()) return &*features;
    try {
      ExtractionRegion region;
      region.roi = roi;
      // An object this large is found at the input resolution: the
      // upsampled octave (four times the pixels) is for small ones.
      FeatureOptions o = detector_.FrameFeatureOptions(right.cols);
      if (std::min(roi.width, roi.height) >= kCoarseRightPx &&
          o.extractor == SiftImplementation::kNative)
        o.first_octave = std::max(o.first_octave, 0);
      *features = ExtractFeatures(frames.right, o, region);
    } catch (const std::invalid_argument&) {
      // An unusable right frame: no features, the monocular poses stay.
    }
    return &*features;
  };
  for (size_t i = 0; i < detections->size(); ++i) {
    Detection& d = (*detections)[i];
    const ObjectModel& model = detector_.models()[d.model_index];
    StereoFrames with_features = frames;
    with_features.right_features = right_features();
    const StereoReport r =
        RefineWithStereo(model, d, with_features, rig, per_detection[i]);
    d.cam_from_object = r.cam_from_object;
    d.stereo_matches = r.num_matches;
    d.stereo_inliers = r.num_inliers;
    d.stereo_rms_mm = r.rms_mm;
    d.stereo_reproj_left_px = r.reproj_left_px;
    d.stereo_reproj_right_px = r.reproj_right_px;
    d.stereo_refined = r.refined;
  }
  return true;
}

void DetectionStream::Smooth(std::vector<Detection>* detections) {
  if (!smoother_) return;
  std::vector<bool> seen(detector_.models().size(), false);
  for (Detection& d : *detections) {
    if (seen[d.model_index]) continue;  // First instance only.
    seen[d.model_index] = true;
    d.cam_from_object = smoother_->Update(d.model_index, d.cam_from_object);
  }
  for (size_t k = 0; k < seen.size(); ++k)
    if (!seen[k]) smoother_->Reset(static_cast<int>(k));
}

bool DetectionStream::Fail(const std::string& error, FrameRecord* record) {
  record->error = error;
  ++summary_.errors;
  if (tracker_) tracker_->Reset();
  return WriteLine(record);
}

bool DetectionStream::WriteLine(FrameRecord* record) {
  if (options_.log_memory) record->rss_mb = ResidentMegabytes();
  if (!sinks_.jsonl) return true;
  std::ostream& out = *sinks_.jsonl;
  out << WriteJsonLine(*record) << "\n" << std::flush;
  if (out) return true;
  // No result is lost silently: a full disk or a closed pipe stops the run.
  Log("error", (sinks_.jsonl_path.empty() ? std::string("standard output")
                                          : sinks_.jsonl_path) +
                   ": write failed (disk full or output closed); stopping");
  return false;
}

bool DetectionStream::WriteBopAndOverlay(const Frame& frame,
                                         const CameraIntrinsics& camera,
                                         const std::vector<Detection>& shown,
                                         double total_ms) {
  try {
    if (sinks_.bop) {
      const std::optional<int> image_id = BopImageId(frame.name);
      if (!image_id && !warned_image_id_) {
        Log("warning", "--bop: " + Printable(frame.name) +
                           " has no number in its name; frames without one "
                           "get their position in the input as im_id");
        warned_image_id_ = true;
      }
      sinks_.bop->Write(sinks_.bop_scene_id, image_id.value_or(frame.index),
                        shown, total_ms / 1000.0);
    }
    if (sinks_.overlay)
      sinks_.overlay->Write(frame.name, frame.image, camera, shown);
    if (sinks_.window &&
        !sinks_.window->Show(frame.name, frame.image, camera, shown, total_ms))
      quit_ = true;
  } catch (const std::exception& e) {
    Log("error", Printable(e.what()));
    return false;
  }
  return true;
}

void DetectionStream::Log(const std::string& kind, const std::string& message) {
  if (sinks_.log)
    *sinks_.log << sinks_.tool << ": " << kind << ": " << message << "\n";
}

DetectionRecord DetectionStream::RecordOf(const Detection& d) const {
  DetectionRecord r;
  r.model = d.model_name;
  r.score = d.score;
  r.confidence = d.confidence;
  const ConfidenceFeatures features =
      ConfidenceFeaturesOf(d, noise_px_[d.model_index]);
  r.confidence_features.assign(features.begin(), features.end());
  r.cam_from_object = d.cam_from_object;
  r.units = detector_.models()[d.model_index].units;
  r.num_inliers = d.num_inliers;
  r.num_matches = d.num_matches;
  r.num_gated = d.num_gated;
  r.mean_reproj_px = d.mean_reproj_px;
  r.mean_view_angle_deg = d.mean_view_angle_deg;
  r.alternative_rms_ratio = d.alternative_rms_ratio;
  if (d.exclusive_support >= 0) r.exclusive_support = d.exclusive_support;
  r.guided = d.guided;
  r.tracked = d.tracked;
  r.flow = d.flow;
  r.rotation_std_deg = d.rotation_std_deg;
  r.translation_std_ratio = d.translation_std_ratio;
  if (d.surface_support >= 0) r.surface_support = d.surface_support;
  if (d.depth_points >= 0) {
    r.depth = DetectionRecord::Depth{d.depth_points, d.depth_rms_mm,
                                     d.depth_reproj_px, d.depth_free_space,
                                     d.depth_surface};
  }
  if (d.stereo_matches >= 0) {
    r.stereo = DetectionRecord::Stereo{
        d.stereo_matches,        d.stereo_inliers,         d.stereo_rms_mm,
        d.stereo_reproj_left_px, d.stereo_reproj_right_px, d.stereo_refined};
  }
  return r;
}

}  // namespace scm
