#include "eval/evaluate.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "common/file_util.h"
#include "common/ground_truth.h"
#include "common/strings.h"
#include "eval/calibration.h"

namespace scm {
double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

PoseError ComparePose(const Rigid3d& estimated_cam_from_model,
                      const Rigid3d& truth_cam_from_object,
                      const Alignment& alignment,
                      const Eigen::Vector3d& object_centre) {
  const Rigid3d est =
      alignment.gt_from_model.TransformCamFromSource(estimated_cam_from_model);
  PoseError e;
  e.rotation_deg =
      RotationAngleDeg(est.rotation, truth_cam_from_object.rotation);
  const Eigen::Vector3d error =
      est.translation - truth_cam_from_object.translation;
  e.translation = error.norm();
  const Eigen::Vector3d ray = truth_cam_from_object * object_centre;
  e.distance = ray.norm();
  if (e.distance > 0) {
    const double along = error.dot(ray / e.distance);
    e.translation_along = std::abs(along);
    e.translation_lateral = (error - along * ray / e.distance).norm();
  }
  e.translation_ratio = e.distance > 0 ? e.translation / e.distance : 0;
  return e;
}

std::vector<FrameTruth> ReadSceneTruth(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::vector<FrameTruth> out;
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    double fx = 0, fy = 0, cx = 0, cy = 0;
    if (j.contains("camera") && j["camera"].is_object()) {
      const nlohmann::json& c = j["camera"];
      fx = c.value("fx", 0.0);
      fy = c.value("fy", 0.0);
      cx = c.value("cx", 0.0);
      cy = c.value("cy", 0.0);
    }
    for (const auto& e : j.at("images")) {
      FrameTruth t;
      t.file = e.at("file").get<std::string>();
      t.fx = fx;
      t.fy = fy;
      t.cx = cx;
      t.cy = cy;
      t.object_present = e.at("object_present").get<bool>();
      if (t.object_present) {
        t.cam_from_object = PoseFromJson(e.at("cam_from_object").at("R"),
                                         e.at("cam_from_object").at("t"));
        t.requested_occlusion = e.value("requested_occlusion", 0.0);
        t.occluded_fraction = e.value("occluded_fraction", 0.0);
      }
      out.push_back(t);
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": not a scene.json: " + e.what());
  }
  return out;
}

std::vector<FrameTruth> ReadCamsTxtTruth(const std::string& path) {
  std::vector<FrameTruth> out;
  for (const GroundTruthCamera& c : ReadCamsTxt(path).cameras) {
    FrameTruth t;
    t.file = c.name;
    t.cam_from_object = c.cam_from_world;
    t.fx = c.fx;
    t.fy = c.fy;
    t.cx = c.cx;
    t.cy = c.cy;
    out.push_back(t);
  }
  return out;
}

namespace {

double UnitsPerCm(std::string units) {
  std::transform(units.begin(), units.end(), units.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (units.rfind("mm", 0) == 0 || units.rfind("millimet", 0) == 0) return 10;
  if (units.rfind("cm", 0) == 0 || units.rfind("centimet", 0) == 0) return 1;
  if (units == "m" || units.rfind("metre", 0) == 0 ||
      units.rfind("meter", 0) == 0)
    return 0.01;
  return 0;
}

}  // namespace

std::vector<FrameTruth> ReadTruth(const std::string& path,
                                  double* units_per_cm) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  char c = 0;
  while (in.get(c) && std::isspace(static_cast<unsigned char>(c))) {
  }
  if (c == '{') {
    if (units_per_cm) {
      in.seekg(0);
      try {
        const nlohmann::json j = nlohmann::json::parse(in);
        *units_per_cm = UnitsPerCm(j.value("units", std::string()));
      } catch (const std::exception&) {
        *units_per_cm = 0;  // ReadSceneTruth reports the problem.
      }
    }
    return ReadSceneTruth(path);
  }
  if (units_per_cm) *units_per_cm = UnitsPerCm(ReadCamsTxt(path).units);
  return ReadCamsTxtTruth(path);
}

FrameResult FrameResultOf(const FrameRecord& record) {
  FrameResult r;
  r.frame = record.frame;
  r.timing_ms = record.timing_ms;
  r.num_features = record.num_features;
  r.detections = record.detections;
  double best = -1;
  for (const ReportedDetection& det : r.detections) {
    if (det.score > best) {
      best = det.score;
      r.cam_from_object = det.cam_from_object;
      r.confidence = det.confidence;
      r.confidence_features = det.confidence_features;
    }
  }
  return r;
}

std::vector<FrameResult> ReadDetections(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::vector<FrameResult> out;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty()) continue;
    try {
      out.push_back(FrameResultOf(ParseJsonLine(line)));
    } catch (const std::exception& e) {
      throw std::runtime_error(path + ":" + std::to_string(n) +
                               ": bad detection line: " + e.what());
    }
  }
  return out;
}

Alignment AlignModelToTruth(
    const std::vector<std::pair<std::string, Rigid3d>>& model_cameras,
    const std::vector<FrameTruth>& training_truth, bool rigid) {
  std::map<std::string, Rigid3d> truth;
  for (const FrameTruth& t : training_truth)
    if (t.object_present) truth[t.file] = t.cam_from_object;
  std::vector<Eigen::Vector3d> src, dst;
  for (const auto& [name, pose] : model_cameras) {
    auto it = truth.find(name);
    if (it == truth.end()) continue;
    src.push_back(pose.SourceCentreOfTarget());
    dst.push_back(it->second.SourceCentreOfTarget());
  }
  const auto sim = EstimateSim3dUmeyama(src, dst, /*estimate_scale=*/!rigid);
  if (!sim) {
    throw std::runtime_error(
        "cannot align the model to the ground truth: fewer than 3 training "
        "cameras with ground truth (" +
        std::to_string(src.size()) + ")");
  }
  Alignment a;
  a.gt_from_model = *sim;
  a.rms_residual = AlignmentRmsError(*sim, src, dst);
  a.num_cameras = static_cast<int>(src.size());
  return a;
}

void RenameFrames(const std::vector<std::string>& names,
                  const std::string& source,
                  std::vector<FrameResult>* results) {
  if (names.size() != results->size()) {
    throw std::runtime_error(
        source + ": " + std::to_string(names.size()) + " frame names for " +
        std::to_string(results->size()) +
        " detection lines; give one name per processed frame, in order");
  }
  for (size_t k = 0; k < names.size(); ++k) (*results)[k].frame = names[k];
}

std::vector<std::string> ReadFrameNames(const std::string& path) {
  std::istringstream in(ReadFileBytes(path));
  std::vector<std::string> names;
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!line.empty()) names.push_back(line);
  }
  if (names.empty()) throw std::runtime_error(path + ": no frame names");
  return names;
}

void RequireMatchingFrames(const std::vector<FrameResult>& results,
                           const std::vector<std::string>& truth_names,
                           const std::string& detections_path,
                           const std::string& truth_path) {
  const std::set<std::string> truth(truth_names.begin(), truth_names.end());
  for (const FrameResult& r : results)
    if (truth.count(r.frame)) return;
  std::string example;
  if (!results.empty() && !truth_names.empty()) {
    example = " (its first frame is '" + results.front().frame +
              "', the truth's first is '" + truth_names.front() + "')";
  }
  throw std::runtime_error(
      detections_path + ": none of its " + std::to_string(results.size()) +
      " frames is named like one of the " + std::to_string(truth_names.size()) +
      " frames of " + truth_path + example +
      "; for a video or a camera, whose frames are numbered, give "
      "--frame-names FILE (one name per processed frame) or "
      "--in-truth-order");
}

namespace {

// The ADD / ADD-S points (evenly chosen, at most max_add_points) and their
// diameter (0 without points).
std::vector<Eigen::Vector3d> AddPoints(const EvaluationOptions& options,
                                       double* diameter) {
  std::vector<Eigen::Vector3d> pts;
  if (options.object_points.empty()) return pts;
  const size_t n = options.object_points.size();
  const size_t step =
      std::max<size_t>(1, n / std::max(1, options.max_add_points));
  for (size_t i = 0; i < n; i += step) pts.push_back(options.object_points[i]);
  for (size_t i = 0; i < pts.size(); ++i)
    for (size_t j = i + 1; j < pts.size(); ++j)
      *diameter = std::max(*diameter, (pts[i] - pts[j]).norm());
  return pts;
}

// A frame's truth and what was reported, before the pose is scored: errors
// NaN, the distance and the true viewing direction.
FrameEvaluation FrameOf(const FrameTruth& t, const FrameResult& r,
                        const EvaluationOptions& options) {
  FrameEvaluation f;
  f.file = t.file;
  f.object_present = t.object_present;
  f.requested_occlusion = t.requested_occlusion;
  f.occluded_fraction = t.occluded_fraction;
  f.detected = r.cam_from_object.has_value();
  f.rotation_deg = f.translation = f.translation_ratio =
      std::numeric_limits<double>::quiet_NaN();
  f.add = f.add_s = f.projection_px = std::numeric_limits<double>::quiet_NaN();
  f.translation_along = f.translation_lateral =
      std::numeric_limits<double>::quiet_NaN();
  f.distance = options.object_centre
                   ? (t.cam_from_object * *options.object_centre).norm()
                   : t.cam_from_object.translation.norm();
  f.num_features = r.num_features;
  if (f.detected) {
    f.confidence = r.confidence;
    f.confidence_features = r.confidence_features;
  }
  const Eigen::Vector3d v =
      t.cam_from_object.SourceCentreOfTarget() -
      options.object_centre.value_or(Eigen::Vector3d::Zero());
  f.view_elevation_deg =
      v.norm() > 0
          ? std::asin(std::clamp(v.z() / v.norm(), -1.0, 1.0)) * 180 / M_PI
          : 0;
  f.view_azimuth_deg = std::atan2(v.y(), v.x()) * 180 / M_PI;
  f.nearest_training_view_deg = std::numeric_limits<double>::quiet_NaN();
  if (v.norm() > 0 && !options.training_view_directions.empty()) {
    double best = -1;
    for (const Eigen::Vector3d& d : options.training_view_directions)
      best = std::max(best, d.dot(v.normalized()));
    f.nearest_training_view_deg =
        std::acos(std::clamp(best, -1.0, 1.0)) * 180 / M_PI;
  }
  return f;
}

// ADD, ADD-S and (with the frame's intrinsics) the 2D projection error of
// the estimate `est` (truth frame) over the points; true when the
// projection error was computed.
bool ScorePoints(const FrameTruth& t, const Rigid3d& est,
                 const std::vector<Eigen::Vector3d>& pts, FrameEvaluation* f) {
  double add = 0, add_s = 0;
  std::vector<Eigen::Vector3d> gt_pts;
  for (const auto& p : pts) gt_pts.push_back(t.cam_from_object * p);
  for (size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector3d q = est * pts[i];
    add += (q - gt_pts[i]).norm();
    double best = std::numeric_limits<double>::max();
    for (const auto& g : gt_pts) best = std::min(best, (q - g).norm());
    add_s += best;
  }
  f->add = add / pts.size();
  f->add_s = add_s / pts.size();
  if (!(t.fx > 0 && t.fy > 0)) return false;
  // Points behind either camera count as far off (1e6 px).
  auto project = [&](const Eigen::Vector3d& q) {
    return q.z() > 1e-9 ? Eigen::Vector2d(t.fx * q.x() / q.z() + t.cx,
                                          t.fy * q.y() / q.z() + t.cy)
                        : Eigen::Vector2d(1e6, 1e6);
  };
  double sum = 0;
  for (size_t i = 0; i < pts.size(); ++i)
    sum += (project(est * pts[i]) - project(gt_pts[i])).norm();
  f->projection_px = sum / pts.size();
  return true;
}

// The detected pose's errors and whether it is correct; ADD and the
// projection error when there are points.
void ScorePose(const FrameTruth& t, const Rigid3d& cam_from_model,
               const Alignment& alignment, const EvaluationOptions& options,
               const std::vector<Eigen::Vector3d>& pts, Evaluation* e,
               FrameEvaluation* f) {
  const Rigid3d est =
      alignment.gt_from_model.TransformCamFromSource(cam_from_model);
  const PoseError pe =
      ComparePose(cam_from_model, t.cam_from_object, alignment,
                  options.object_centre.value_or(Eigen::Vector3d::Zero()));
  f->rotation_deg = pe.rotation_deg;
  f->translation = pe.translation;
  f->translation_along = pe.translation_along;
  f->translation_lateral = pe.translation_lateral;
  f->translation_ratio = f->translation / f->distance;
  f->correct = f->rotation_deg <= options.max_rotation_deg &&
               f->translation_ratio <= options.max_translation_ratio;
  if (e->has_add && ScorePoints(t, est, pts, f)) e->has_projection = true;
}

// Counts a frame with the object into its occlusion level's bin and the
// overall one.
void AddToBins(const FrameEvaluation& f, const EvaluationOptions& options,
               Evaluation* e) {
  // Translation in centimetres: of the camera position, as the BOP
  // toolkit's n cm n degree metric uses the translation vector.
  const double cm = e->has_cm_deg ? f.translation / options.units_per_cm : 0;
  for (BinStats* bin : {&e->by_occlusion[f.requested_occlusion], &e->all}) {
    ++bin->frames;
    bin->detected += f.detected;
    if (f.detected && e->has_add) {
      bin->add_pass += f.add < options.add_fraction * e->diameter;
      bin->add_s_pass += f.add_s < options.add_fraction * e->diameter;
      bin->proj_pass += f.projection_px < options.max_projection_px;
    }
    if (f.detected && e->has_cm_deg) {
      for (int k = 0; k < 3; ++k) {
        const double lim = 2 * k + 1;
        bin->cm_deg_pass[k] += cm < lim && f.rotation_deg < lim;
      }
    }
    if (f.correct) {
      ++bin->correct;
      bin->rotation_deg.push_back(f.rotation_deg);
      bin->translation_ratio.push_back(f.translation_ratio);
    }
  }
}

}  // namespace

Evaluation Evaluate(const std::vector<FrameTruth>& truth,
                    const std::vector<FrameResult>& results,
                    const Alignment& alignment,
                    const EvaluationOptions& options) {
  std::map<std::string, const FrameResult*> by_name;
  for (const FrameResult& r : results) by_name[r.frame] = &r;
  Evaluation e;
  const std::vector<Eigen::Vector3d> pts = AddPoints(options, &e.diameter);
  e.has_add = e.diameter > 0;
  e.has_cm_deg = options.units_per_cm > 0;
  for (const FrameTruth& t : truth) {
    auto it = by_name.find(t.file);
    if (it == by_name.end()) {
      ++e.missing_frames;
      continue;
    }
    const FrameResult& r = *it->second;
    for (const auto& [stage, ms] : r.timing_ms)
      e.timing_ms[stage].push_back(ms);
    FrameEvaluation f = FrameOf(t, r, options);
    if (!t.object_present) {
      ++e.negatives;
      e.false_positives += f.detected;
      e.frames.push_back(f);
      continue;
    }
    if (f.detected)
      ScorePose(t, *r.cam_from_object, alignment, options, pts, &e, &f);
    AddToBins(f, options, &e);
    e.frames.push_back(f);
  }
  return e;
}

std::vector<Eigen::Vector3d> TrainingViewDirections(
    const std::vector<FrameTruth>& training_truth,
    const std::vector<std::string>& names,
    const Eigen::Vector3d& object_centre) {
  const std::set<std::string> wanted(names.begin(), names.end());
  std::vector<Eigen::Vector3d> out;
  for (const FrameTruth& t : training_truth) {
    if (!wanted.count(t.file)) continue;
    const Eigen::Vector3d v =
        t.cam_from_object.SourceCentreOfTarget() - object_centre;
    if (v.norm() > 0) out.push_back(v.normalized());
  }
  return out;
}

std::string PerFrameCsv(const Evaluation& e) {
  std::ostringstream s;
  s << "frame,object_present,requested_occlusion,occluded_fraction,detected,"
       "correct,rotation_deg,translation,translation_ratio,distance,add,"
       "add_s,view_elevation_deg,view_azimuth_deg,num_features,"
       "projection_px,confidence,confidence_features,"
       "nearest_training_view_deg,translation_along,translation_lateral\n";
  for (const FrameEvaluation& f : e.frames) {
    s << Format(
        "%s,%d,%.3f,%.4f,%d,%d,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.2f,%.2f,%d,"
        "%.6g,%.4f,",
        f.file.c_str(), f.object_present, f.requested_occlusion,
        f.occluded_fraction, f.detected, f.correct, f.rotation_deg,
        f.translation, f.translation_ratio, f.distance, f.add, f.add_s,
        f.view_elevation_deg, f.view_azimuth_deg, f.num_features,
        f.projection_px, f.confidence);
    // The confidence's figures, space-separated in one field.
    for (size_t i = 0; i < f.confidence_features.size(); ++i) {
      s << Format("%s%.6g", i ? " " : "", f.confidence_features[i]);
    }
    s << Format(",%.2f,%.6g,%.6g\n", f.nearest_training_view_deg,
                f.translation_along, f.translation_lateral);
  }
  return s.str();
}

namespace {

// Detection and success rates by occlusion level.
std::string SuccessTable(const Evaluation& e) {
  std::ostringstream s;
  s << "| occlusion | frames | detected | correct | success | median rot (deg) "
       "| median trans (%) | wrong pose |\n";
  s << "|-----------|--------|----------|---------|---------|------------------"
       "|------------------|------------|\n";
  auto row = [&](const std::string& label, const BinStats& b) {
    s << Format(
        "| %-9s | %6d | %8d | %7d | %6.1f%% | %16.3f | %16.3f | %10d |\n",
        label.c_str(), b.frames, b.detected, b.correct,
        b.frames ? 100.0 * b.correct / b.frames : 0.0, Median(b.rotation_deg),
        100 * Median(b.translation_ratio), b.detected - b.correct);
  };
  for (const auto& [occ, b] : e.by_occlusion) {
    row(Format("%.0f%%", 100 * occ), b);
  }
  row("all", e.all);
  return s.str();
}

// ADD, ADD-S, n cm n degrees and the 2D projection by occlusion level.
std::string PoseMetricsTable(const Evaluation& e,
                             const EvaluationOptions& options) {
  std::ostringstream s;
  s << Format(
      "\npose metrics (fraction of frames with the object): ADD and "
      "ADD-S below %.2f x the diameter (%.4g)%s%s\n\n",
      options.add_fraction, e.diameter, e.has_cm_deg ? "; n cm n degrees" : "",
      e.has_projection ? "; 2D projection: mean point reprojection below "
                         "the pixel limit"
                       : "");
  const std::string proj_label = Format("%.0f px", options.max_projection_px);
  s << "| occlusion | ADD     | ADD-S   | 1cm 1deg | 3cm 3deg | 5cm 5deg | "
       "2D proj "
    << proj_label << " |\n";
  s << "|-----------|---------|---------|----------|----------|----------|"
       "----------|\n";
  auto pct = [](int n, int d) { return d ? 100.0 * n / d : 0.0; };
  auto cell = [&](int n, int d, bool known) {
    if (known) return Format(" %7.1f%% |", pct(n, d));
    return Format("        - |");
  };
  auto metric_row = [&](const std::string& label, const BinStats& b) {
    s << Format("| %-9s | %6.1f%% | %6.1f%% |", label.c_str(),
                pct(b.add_pass, b.frames), pct(b.add_s_pass, b.frames));
    for (int k = 0; k < 3; ++k)
      s << cell(b.cm_deg_pass[k], b.frames, e.has_cm_deg);
    s << cell(b.proj_pass, b.frames, e.has_projection) << "\n";
  };
  for (const auto& [occ, b] : e.by_occlusion) {
    metric_row(Format("%.0f%%", 100 * occ), b);
  }
  metric_row("overall", e.all);
  return s.str();
}

}  // namespace

std::string EvaluationMarkdown(const Evaluation& e, const Alignment& alignment,
                               const EvaluationOptions& options) {
  std::ostringstream s;
  if (alignment.num_cameras > 0) {
    s << Format(
        "alignment: %d training cameras, RMS residual %.4g "
        "(ground-truth units)\n",
        alignment.num_cameras, alignment.rms_residual);
  } else {
    s << Format(
        "alignment: none (the model's frame and units are taken as "
        "the ground truth's)\n");
  }
  s << Format(
      "correct: rotation <= %.1f deg and translation <= %.1f%% of "
      "the distance\n\n",
      options.max_rotation_deg, 100 * options.max_translation_ratio);
  s << SuccessTable(e);
  s << Format("\nobject-free frames: %d, false detections: %d\n", e.negatives,
              e.false_positives);
  if (e.missing_frames > 0)
    s << "frames without a detection line: " << e.missing_frames << "\n";
  if (e.has_add || e.has_cm_deg) s << PoseMetricsTable(e, options);
  const CalibrationReport calibration = CalibrationOf(e);
  if (calibration.detections > 0) {
    s << "\nconfidence (the JSON line's `confidence`: the probability of a "
         "right pose) against the poses' outcome, frames with the object:\n\n"
      << CalibrationMarkdown(calibration);
  }
  s << TimingMarkdown(e.timing_ms);
  return s.str();
}

CalibrationReport CalibrationOf(const Evaluation& e) {
  std::vector<double> confidence;
  std::vector<int> correct;
  int positives = 0;
  for (const FrameEvaluation& f : e.frames) {
    if (!f.object_present) continue;
    ++positives;
    if (!f.detected || f.confidence < 0) continue;
    confidence.push_back(f.confidence);
    correct.push_back(f.correct);
  }
  return Calibrate(confidence, correct, positives);
}

std::string TimingMarkdown(
    const std::map<std::string, std::vector<double>>& timing_ms) {
  if (timing_ms.empty()) return "";
  std::ostringstream s;
  auto percentile = [](std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(std::lround(q * (v.size() - 1)))];
  };
  s << "\n| stage | frames | p50 ms | p95 ms | mean ms |\n"
       "|-------|--------|--------|--------|---------|\n";
  for (const auto& [stage, v] : timing_ms) {
    double mean = 0;
    for (double x : v) mean += x / v.size();
    s << Format("| %s | %zu | %.1f | %.1f | %.1f |\n", stage.c_str(), v.size(),
                percentile(v, 0.5), percentile(v, 0.95), mean);
  }
  const auto total = timing_ms.find("total");
  if (total != timing_ms.end()) {
    double sum = 0;
    for (double x : total->second) sum += x;
    s << Format("\nthroughput: %.2f frames/s (from the mean total)\n",
                sum > 0 ? 1000.0 * total->second.size() / sum : 0.0);
  }
  return s.str();
}

}  // namespace scm
