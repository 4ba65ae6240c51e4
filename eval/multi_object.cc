#include "eval/multi_object.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include <nlohmann/json.hpp>

#include "common/strings.h"

namespace scm {
namespace {

nlohmann::json ParseFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  try {
    return nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": not JSON: " + e.what());
  }
}

SceneObjectTruth ObjectFromJson(const nlohmann::json& o) {
  SceneObjectTruth t;
  t.id = o.at("id").get<int>();
  t.name = o.at("name").get<std::string>();
  t.shape = o.at("shape").get<std::string>();
  const auto d = o.at("dimensions").get<std::vector<double>>();
  if (d.size() != 3) throw std::runtime_error("dimensions need 3 values");
  t.dimensions = Eigen::Vector3d(d[0], d[1], d[2]);
  t.texture_seed = o.at("texture_seed").get<uint32_t>();
  t.texture = o.at("texture").get<std::string>();
  t.obj_path = o.value("obj_path", std::string());
  t.diameter = o.value("diameter", 0.0);
  return t;
}

}  // namespace

bool SceneObjectTruth::SameObject(const SceneObjectTruth& o) const {
  // Scene files print dimensions with full precision: a small tolerance.
  return shape == o.shape && texture == o.texture &&
         texture_seed == o.texture_seed && obj_path == o.obj_path &&
         (dimensions - o.dimensions).cwiseAbs().maxCoeff() < 1e-6;
}

double DetectionCounts::Precision() const {
  return detections > 0 ? static_cast<double>(true_positives) / detections : 1;
}

double DetectionCounts::Recall() const {
  return copies > 0 ? static_cast<double>(true_positives) / copies : 1;
}

bool IsMultiObjectScene(const std::string& path) {
  std::ifstream in(path);
  char c = 0;
  while (in.get(c) && std::isspace(static_cast<unsigned char>(c))) {
  }
  if (c != '{') return false;
  const nlohmann::json j = ParseFile(path);
  return j.is_object() && j.value("layout", std::string()) == "multi";
}

MultiSceneTruth ReadMultiSceneTruth(const std::string& path) {
  const nlohmann::json j = ParseFile(path);
  MultiSceneTruth truth;
  try {
    if (j.value("layout", std::string()) != "multi")
      throw std::runtime_error("layout is not \"multi\"");
    std::set<int> ids;
    for (const auto& o : j.at("objects")) {
      truth.objects.push_back(ObjectFromJson(o));
      if (!ids.insert(truth.objects.back().id).second)
        throw std::runtime_error("object id " +
                                 std::to_string(truth.objects.back().id) +
                                 " appears twice");
    }
    for (const auto& e : j.at("images")) {
      MultiFrameTruth f;
      f.file = e.at("file").get<std::string>();
      for (const auto& c : e.at("instances")) {
        CopyTruth copy;
        copy.object_id = c.at("object_id").get<int>();
        if (!ids.count(copy.object_id))
          throw std::runtime_error(f.file + ": unknown object id " +
                                   std::to_string(copy.object_id));
        copy.cam_from_object = PoseFromJson(c.at("cam_from_object").at("R"),
                                            c.at("cam_from_object").at("t"));
        copy.occluded_fraction = c.value("occluded_fraction", 0.0);
        f.copies.push_back(copy);
      }
      truth.frames.push_back(f);
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(path +
                             ": not a multi-object scene.json: " + e.what());
  }
  return truth;
}

SceneObjectTruth ReadSceneObjectTruth(const std::string& path) {
  std::ifstream in(path);
  char c = 0;
  while (in.get(c) && std::isspace(static_cast<unsigned char>(c))) {
  }
  if (c != '{') {
    throw std::runtime_error(
        path +
        ": not a synthetic scene.json: a multi-object truth needs each "
        "model's training scene.json, to know which object it shows");
  }
  const nlohmann::json j = ParseFile(path);
  try {
    return ObjectFromJson(j.at("object"));
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": no object description: " + e.what());
  }
}

std::string MultiObjectCsvHeader() {
  return "frame,model,kind,occluded_fraction,rotation_deg,translation_ratio,"
         "distance";
}

namespace {

// One --per-frame row (MultiObjectCsvHeader).
void AddRow(const std::string& frame, const std::string& model,
            const char* kind, double hidden, double rot, double ratio,
            double distance, MultiEvaluation* e) {
  e->rows.push_back(Format("%s,%s,%s,%.4f,%.6g,%.6g,%.6g", frame.c_str(),
                           model.c_str(), kind, hidden, rot, ratio, distance));
}

// A one-to-one matching of a model's detections to its object's copies.
struct Matching {
  std::vector<std::vector<PoseError>> errors;  // [detection][copy].
  std::vector<int> det_copy, copy_det;         // -1: unmatched.
};

// Every pair within the limits, closest rotation first.
Matching MatchOneToOne(const std::vector<const ReportedDetection*>& dets,
                       const std::vector<const CopyTruth*>& copies,
                       const ModelUnderTest& m,
                       const EvaluationOptions& options) {
  Matching out;
  std::vector<std::tuple<double, size_t, size_t>> pairs;
  out.errors.resize(dets.size());
  for (size_t i = 0; i < dets.size(); ++i) {
    for (size_t k = 0; k < copies.size(); ++k) {
      out.errors[i].push_back(ComparePose(dets[i]->cam_from_object,
                                          copies[k]->cam_from_object,
                                          m.alignment, m.object_centre));
      const PoseError& pe = out.errors[i].back();
      if (pe.rotation_deg <= options.max_rotation_deg &&
          pe.translation_ratio <= options.max_translation_ratio)
        pairs.emplace_back(pe.rotation_deg, i, k);
    }
  }
  std::sort(pairs.begin(), pairs.end());
  out.det_copy.assign(dets.size(), -1);
  out.copy_det.assign(copies.size(), -1);
  for (const auto& [rot, i, k] : pairs) {
    if (out.det_copy[i] >= 0 || out.copy_det[k] >= 0) continue;
    out.det_copy[i] = static_cast<int>(k);
    out.copy_det[k] = static_cast<int>(i);
  }
  return out;
}

// Scores one model in one frame: its counts, errors and rows. True when
// every copy was found and no detection was false.
// Whether a false detection of model m lies on a copy of another object:
// the centre it puts m's object at is within half that object's diameter
// of the copy's centre.
bool OnAnotherObject(const ReportedDetection& d, const ModelUnderTest& m,
                     const MultiFrameTruth& f,
                     const std::map<int, const SceneObjectTruth*>& objects) {
  const Rigid3d est =
      m.alignment.gt_from_model.TransformCamFromSource(d.cam_from_object);
  const Eigen::Vector3d at = est * m.object_centre;
  for (const CopyTruth& t : f.copies) {
    if (t.object_id == m.object_id) continue;
    const auto it = objects.find(t.object_id);
    if (it == objects.end()) continue;
    const SceneObjectTruth& o = *it->second;
    // Objects stand on their base centre, z up.
    const Eigen::Vector3d centre =
        t.cam_from_object *
        Eigen::Vector3d(0, 0,
                        0.5 * (o.shape == "obj" ? o.dimensions.maxCoeff()
                                                : o.dimensions.z()));
    if ((at - centre).norm() <= 0.5 * o.diameter) return true;
  }
  return false;
}

bool ScoreModelInFrame(const MultiFrameTruth& f, const FrameResult& r,
                       const ModelUnderTest& m,
                       const std::map<int, const SceneObjectTruth*>& objects,
                       const EvaluationOptions& options, MultiEvaluation* e) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  DetectionCounts& c = e->per_model[m.name];
  std::vector<const CopyTruth*> copies;
  for (const CopyTruth& t : f.copies)
    if (t.object_id == m.object_id) copies.push_back(&t);
  std::vector<const ReportedDetection*> dets;
  for (const ReportedDetection& d : r.detections)
    if (d.model == m.name) dets.push_back(&d);
  const Matching match = MatchOneToOne(dets, copies, m, options);
  const auto& errors = match.errors;
  bool exact = true;
  c.copies += static_cast<int>(copies.size());
  c.detections += static_cast<int>(dets.size());
  for (size_t k = 0; k < copies.size(); ++k) {
    const int bin = std::clamp(
        static_cast<int>(std::floor(copies[k]->occluded_fraction * 10)), 0, 9);
    auto& b = c.by_hidden[bin];
    ++b.first;
    if (match.copy_det[k] < 0) {
      exact = false;
      AddRow(f.file, m.name, "miss", copies[k]->occluded_fraction, nan, nan,
             nan, e);
      continue;
    }
    ++b.second;
    ++c.true_positives;
    const PoseError& pe = errors[match.copy_det[k]][k];
    c.rotation_deg.push_back(pe.rotation_deg);
    c.translation_ratio.push_back(pe.translation_ratio);
    AddRow(f.file, m.name, "found", copies[k]->occluded_fraction,
           pe.rotation_deg, pe.translation_ratio, pe.distance, e);
  }
  for (size_t i = 0; i < dets.size(); ++i) {
    if (match.det_copy[i] >= 0) continue;
    exact = false;
    if (OnAnotherObject(*dets[i], m, f, objects)) {
      ++c.wrong_object;
      AddRow(f.file, m.name, "false_wrong_object", nan, nan, nan, nan, e);
    }
    if (copies.empty()) {
      ++c.object_absent;
      AddRow(f.file, m.name, "false_absent", nan, nan, nan, nan, e);
    } else {
      ++c.wrong_pose;
      // The errors against the nearest copy (by rotation).
      size_t best = 0;
      for (size_t k = 1; k < copies.size(); ++k)
        if (errors[i][k].rotation_deg < errors[i][best].rotation_deg) best = k;
      AddRow(f.file, m.name, "false_wrong_pose", nan,
             errors[i][best].rotation_deg, errors[i][best].translation_ratio,
             errors[i][best].distance, e);
    }
  }
  return exact;
}

// e->all: the sum over the models.
void SumOverModels(MultiEvaluation* e) {
  for (const auto& [name, c] : e->per_model) {
    DetectionCounts& a = e->all;
    a.copies += c.copies;
    a.detections += c.detections;
    a.true_positives += c.true_positives;
    a.wrong_pose += c.wrong_pose;
    a.object_absent += c.object_absent;
    a.wrong_object += c.wrong_object;
    a.rotation_deg.insert(a.rotation_deg.end(), c.rotation_deg.begin(),
                          c.rotation_deg.end());
    a.translation_ratio.insert(a.translation_ratio.end(),
                               c.translation_ratio.begin(),
                               c.translation_ratio.end());
    for (const auto& [bin, n] : c.by_hidden) {
      a.by_hidden[bin].first += n.first;
      a.by_hidden[bin].second += n.second;
    }
  }
}

}  // namespace

MultiEvaluation EvaluateMultiObject(const MultiSceneTruth& truth,
                                    const std::vector<FrameResult>& results,
                                    const std::vector<ModelUnderTest>& models,
                                    const EvaluationOptions& options) {
  std::map<std::string, const ModelUnderTest*> by_name;
  for (const ModelUnderTest& m : models) {
    if (!by_name.emplace(m.name, &m).second)
      throw std::runtime_error("two models are named '" + m.name +
                               "' (scm-build --name tells them apart)");
  }
  std::map<std::string, const FrameResult*> by_frame;
  for (const FrameResult& r : results) by_frame[r.frame] = &r;
  MultiEvaluation e;
  for (const ModelUnderTest& m : models) e.per_model[m.name];
  std::map<int, const SceneObjectTruth*> objects;
  for (const SceneObjectTruth& o : truth.objects) objects[o.id] = &o;
  for (const MultiFrameTruth& f : truth.frames) {
    const auto it = by_frame.find(f.file);
    if (it == by_frame.end()) {
      ++e.missing_frames;
      continue;
    }
    const FrameResult& r = *it->second;
    ++e.frames;
    for (const auto& [stage, ms] : r.timing_ms)
      e.timing_ms[stage].push_back(ms);
    for (const ReportedDetection& d : r.detections) {
      if (!by_name.count(d.model))
        throw std::runtime_error(
            f.file + ": a detection of model '" + d.model +
            "', which no --model is (the models' names: scm-info)");
    }
    bool exact = true;
    for (const ModelUnderTest& m : models)
      exact = ScoreModelInFrame(f, r, m, objects, options, &e) && exact;
    e.frames_exact += exact;
  }
  SumOverModels(&e);
  return e;
}

std::string MultiEvaluationMarkdown(const MultiEvaluation& e,
                                    const std::vector<ModelUnderTest>& models,
                                    const EvaluationOptions& options) {
  std::ostringstream s;
  for (const ModelUnderTest& m : models) {
    s << "model " << m.name
      << (m.object_id > 0 ? " (object " + std::to_string(m.object_id) + ")"
                          : std::string(" (its object is not in the frames)"))
      << ": ";
    if (m.alignment.num_cameras > 0) {
      s << "aligned through " << m.alignment.num_cameras
        << " training cameras, RMS residual "
        << Format("%.4g", m.alignment.rms_residual)
        << " (ground-truth units)\n";
    } else {
      s << "no alignment (its frame and units taken as the truth's)\n";
    }
  }
  s << Format(
      "true positive: a detection within %.1f deg and %.1f%% of the distance "
      "of a copy of its model's object, matched one to one\n\n",
      options.max_rotation_deg, 100 * options.max_translation_ratio);
  s << "| model | copies | detections | true pos. | false: wrong pose | "
       "false: object absent | of them on another object | misses | "
       "precision | recall | median rot (deg) | median trans (%) |\n"
       "|-------|--------|------------|-----------|-------------------|-----"
       "-----------------|---|--------|-----------|--------|---------------"
       "---|------------------|\n";
  auto line = [&](const std::string& name, const DetectionCounts& c) {
    s << Format(
        "| %s | %d | %d | %d | %d | %d | %d | %d | %.1f%% | %.1f%% | "
        "%.3f | %.3f |\n",
        name.c_str(), c.copies, c.detections, c.true_positives, c.wrong_pose,
        c.object_absent, c.wrong_object, c.copies - c.true_positives,
        100 * c.Precision(), 100 * c.Recall(), Median(c.rotation_deg),
        100 * Median(c.translation_ratio));
  };
  for (const ModelUnderTest& m : models) line(m.name, e.per_model.at(m.name));
  line("all", e.all);
  s << "\nframes: " << e.frames
    << ", with every copy found and nothing false: " << e.frames_exact << "\n";
  if (e.missing_frames > 0)
    s << "frames without a detection line: " << e.missing_frames << "\n";
  s << "\nrecall against the copy's hidden fraction (hidden by the other "
       "objects)\n\n"
       "| hidden | copies | found | recall |\n"
       "|--------|--------|-------|--------|\n";
  for (const auto& [bin, n] : e.all.by_hidden) {
    s << Format("| %d-%d%% | %d | %d | %.1f%% |\n", 10 * bin, 10 * bin + 10,
                n.first, n.second, n.first ? 100.0 * n.second / n.first : 0.0);
  }
  s << TimingMarkdown(e.timing_ms);
  return s.str();
}

}  // namespace scm
