// scm-eval: score scm-detect's JSON Lines against ground truth.
#include <algorithm>
#include <iostream>
#include <optional>
#include <stdexcept>

#include <CLI/CLI.hpp>

#include "common/catalog.h"
#include "common/cli.h"
#include "common/file_util.h"
#include "common/model.h"
#include "eval/evaluate.h"
#include "eval/multi_object.h"

namespace {

struct EvalArgs {
  std::string truth_path, detections_path;
  std::vector<std::string> train_truth_paths, model_paths;
  std::string catalog_path;
  // The catalog's models (after --model's): their names, as scm-detect
  // --catalog reports them.
  std::vector<std::string> catalog_names;
  std::string per_frame_path, frame_names_path;
  bool no_align = false, in_truth_order = false, rigid_align = false;
  scm::EvaluationOptions options;
};

void AddInputOptions(CLI::App& app, EvalArgs* a) {
  app.add_option("--truth", a->truth_path,
                 "Ground truth of the test frames: a synthetic scene.json "
                 "(scm-synth frames, or multi for several objects per frame) "
                 "or a dataset's cams.txt")
      ->required()
      ->check(CLI::ExistingFile);
  auto* train = app.add_option("--train-truth", a->train_truth_paths,
                               "Ground truth of the model's training photos "
                               "(scene.json or cams.txt; matched by image "
                               "name); one per --model, in the same order")
                    ->check(CLI::ExistingFile);
  app.add_flag("--rigid-align", a->rigid_align,
               "Align the model frame to the ground truth without a scale: "
               "a metric model's own scale error then counts (the errors of "
               "metric poses, e.g. with --depth)");
  app.add_flag("--no-align", a->no_align,
               "Take the model's frame and units as the ground truth's (a "
               "model built with a board on a synthetic set, whose frame is "
               "the object's): errors without any fitted alignment")
      ->excludes(train);
  app.add_option("--model", a->model_paths,
                 "The model (.scm) the detections refer to; several (each "
                 "with its --train-truth) for a multi-object truth")
      ->check(CLI::ExistingFile);
  app.add_option("--catalog", a->catalog_path,
                 "A catalog manifest (scm-synth catalog): its models, each "
                 "with its training set's scene.json as its --train-truth, "
                 "named as scm-detect --catalog names them")
      ->check(CLI::ExistingFile)
      ->excludes("--no-align");
  app.add_option("--detections", a->detections_path, "scm-detect's JSON Lines")
      ->required()
      ->check(CLI::ExistingFile);
}

void AddScoringOptions(CLI::App& app, scm::EvaluationOptions* o) {
  app.add_option("--max-rotation", o->max_rotation_deg,
                 "Correct within, degrees")
      ->check(scm::PositiveFinite())
      ->capture_default_str();
  app.add_option("--max-translation", o->max_translation_ratio,
                 "Correct within, fraction of the camera-object distance")
      ->check(scm::PositiveFinite())
      ->capture_default_str();
}

// --per-frame, and how detection lines are named after truth frames.
void AddFrameOptions(CLI::App& app, EvalArgs* a) {
  app.add_option(
      "--per-frame", a->per_frame_path,
      "Also write one CSV row per frame (errors, detected, correct, the "
      "viewing direction and its angle to the nearest training view)");
  auto* names_opt =
      app.add_option("--frame-names", a->frame_names_path,
                     "A file of frame names, one per line: the k-th detection "
                     "line is the frame named on line k (a video's numbered "
                     "frames against a truth that names files)")
          ->check(CLI::ExistingFile);
  app.add_flag("--in-truth-order", a->in_truth_order,
               "The k-th detection line is the truth's k-th frame (a video "
               "made from the truth's frames in order)")
      ->excludes(names_opt);
}

// --catalog's models and training truths appended to --model's.
void AddCatalog(EvalArgs* a) {
  if (a->catalog_path.empty()) return;
  for (const scm::CatalogEntry& e : scm::ReadCatalog(a->catalog_path).objects) {
    if (e.images.empty())
      throw std::runtime_error(a->catalog_path + ": object '" + e.name +
                               "' has no \"images\" (its training set, "
                               "whose scene.json aligns its model)");
    a->model_paths.push_back(e.model);
    a->train_truth_paths.push_back(e.images + "/scene.json");
    a->catalog_names.push_back(e.name);
  }
}

// The usage errors CLI11 does not see; an exit code when there is one.
std::optional<int> CheckAlignmentUsage(const EvalArgs& a) {
  if (a.model_paths.empty()) {
    std::cerr << "scm-eval: give --model (or --catalog)\n";
    return 2;
  }
  if (a.train_truth_paths.empty() && !a.no_align) {
    std::cerr << "scm-eval: give --train-truth (to align the model to the "
                 "ground truth) or --no-align\n";
    return 2;
  }
  if (!a.no_align && a.train_truth_paths.size() != a.model_paths.size()) {
    std::cerr << "scm-eval: give one --train-truth per --model ("
              << a.model_paths.size() << " models, "
              << a.train_truth_paths.size() << " training truths)\n";
    return 2;
  }
  return std::nullopt;
}

std::optional<int> CheckTruthUsage(const EvalArgs& a, bool multi) {
  if (multi && a.no_align) {
    std::cerr << "scm-eval: a multi-object truth needs --train-truth for "
                 "each model (its scene.json says which object the model "
                 "shows)\n";
    return 2;
  }
  if (!multi && a.model_paths.size() != 1) {
    std::cerr << "scm-eval: " << a.truth_path
              << " shows one object: give one --model\n";
    return 2;
  }
  return std::nullopt;
}

// The models, each with its alignment and its object centre (the per-axis
// median of its points) in the truth frame.
struct AlignedModels {
  std::vector<scm::ObjectModel> models;
  std::vector<scm::Alignment> alignments;
  std::vector<Eigen::Vector3d> centres;
};

AlignedModels ReadAlignedModels(const EvalArgs& a) {
  AlignedModels out;
  for (size_t k = 0; k < a.model_paths.size(); ++k) {
    out.models.push_back(scm::ReadModel(a.model_paths[k]));
    const size_t first_of_catalog =
        a.model_paths.size() - a.catalog_names.size();
    if (k >= first_of_catalog)
      out.models.back().name = a.catalog_names[k - first_of_catalog];
    const scm::ObjectModel& model = out.models.back();
    std::vector<std::pair<std::string, scm::Rigid3d>> cams;
    for (const auto& c : model.cameras)
      cams.emplace_back(c.name, c.cam_from_object);
    out.alignments.push_back(
        a.no_align
            ? scm::Alignment()
            : scm::AlignModelToTruth(
                  cams, scm::ReadTruth(a.train_truth_paths[k]), a.rigid_align));
    Eigen::Vector3d median = Eigen::Vector3d::Zero();
    if (!model.points.empty()) {
      for (int axis = 0; axis < 3; ++axis) {
        std::vector<float> v;
        for (const auto& p : model.points) v.push_back(p[axis]);
        std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
        median[axis] = v[v.size() / 2];
      }
    }
    out.centres.push_back(out.alignments.back().gt_from_model * median);
  }
  return out;
}

// The detection lines, named after the truth's frames (--frame-names,
// --in-truth-order), checked to be about the same frames.
std::vector<scm::FrameResult> ReadDetectionsAsTruthFrames(const EvalArgs& a,
                                                          bool multi) {
  std::vector<scm::FrameResult> detections =
      scm::ReadDetections(a.detections_path);
  if (!a.frame_names_path.empty()) {
    scm::RenameFrames(scm::ReadFrameNames(a.frame_names_path),
                      a.frame_names_path, &detections);
  }
  // The truth's frame names, in order, for the mapping and the check that
  // the two files are about the same frames.
  std::vector<std::string> truth_names;
  if (multi) {
    for (const auto& f : scm::ReadMultiSceneTruth(a.truth_path).frames)
      truth_names.push_back(f.file);
  } else {
    for (const auto& f : scm::ReadTruth(a.truth_path))
      truth_names.push_back(f.file);
  }
  if (a.in_truth_order) {
    if (detections.size() > truth_names.size())
      throw std::runtime_error(
          a.detections_path + ": " + std::to_string(detections.size()) +
          " frames, more than the " + std::to_string(truth_names.size()) +
          " of " + a.truth_path + " (--in-truth-order)");
    truth_names.resize(detections.size());
    scm::RenameFrames(truth_names, a.truth_path, &detections);
  }
  scm::RequireMatchingFrames(detections, truth_names, a.detections_path,
                             a.truth_path);
  return detections;
}

// Several objects per frame (scm-synth multi): each model is the truth
// object its training truth shows.
void EvaluateMulti(const EvalArgs& a, const AlignedModels& aligned,
                   const std::vector<scm::FrameResult>& detections) {
  const scm::MultiSceneTruth truth = scm::ReadMultiSceneTruth(a.truth_path);
  std::vector<scm::ModelUnderTest> under_test;
  for (size_t k = 0; k < aligned.models.size(); ++k) {
    const scm::SceneObjectTruth shown =
        scm::ReadSceneObjectTruth(a.train_truth_paths[k]);
    scm::ModelUnderTest m;
    m.name = aligned.models[k].name;
    m.alignment = aligned.alignments[k];
    m.object_centre = aligned.centres[k];
    for (const auto& o : truth.objects)
      if (o.SameObject(shown)) m.object_id = o.id;
    // A catalog's other objects are not in the frames: each of their
    // detections is false. A --model's object must be (a wrong
    // --train-truth, else).
    const bool from_catalog =
        k >= aligned.models.size() - a.catalog_names.size();
    if (m.object_id == 0 && !from_catalog) {
      throw std::runtime_error(a.train_truth_paths[k] + ": its object (" +
                               shown.name + ") is not one of " + a.truth_path +
                               "'s objects");
    }
    under_test.push_back(m);
  }
  const scm::MultiEvaluation e =
      scm::EvaluateMultiObject(truth, detections, under_test, a.options);
  if (!a.per_frame_path.empty()) {
    std::string csv = scm::MultiObjectCsvHeader() + "\n";
    for (const auto& r : e.rows) csv += r + "\n";
    scm::WriteFileAtomic(a.per_frame_path, csv);
  }
  std::cout << scm::MultiEvaluationMarkdown(e, under_test, a.options);
}

void EvaluateSingle(const EvalArgs& a, const AlignedModels& aligned,
                    const std::vector<scm::FrameResult>& detections) {
  scm::EvaluationOptions options = a.options;
  const scm::ObjectModel& model = aligned.models[0];
  const scm::Alignment& alignment = aligned.alignments[0];
  for (const auto& p : model.points)
    options.object_points.push_back(alignment.gt_from_model * p.cast<double>());
  // Distances are to the object's centre.
  if (!model.points.empty()) options.object_centre = aligned.centres[0];
  const std::vector<scm::FrameTruth> truth =
      scm::ReadTruth(a.truth_path, &options.units_per_cm);
  if (!a.train_truth_paths.empty()) {
    // Each frame's angle to the nearest of the model's training views.
    std::vector<std::string> names;
    for (const auto& c : model.cameras) names.push_back(c.name);
    options.training_view_directions = scm::TrainingViewDirections(
        scm::ReadTruth(a.train_truth_paths[0]), names,
        options.object_centre.value_or(Eigen::Vector3d::Zero()));
  }
  const scm::Evaluation e =
      scm::Evaluate(truth, detections, alignment, options);
  if (!a.per_frame_path.empty())
    scm::WriteFileAtomic(a.per_frame_path, scm::PerFrameCsv(e));
  std::cout << scm::EvaluationMarkdown(e, alignment, options);
}

}  // namespace

int RunEval(int argc, char** argv) {
  CLI::App app{
      "scm-eval: pose errors and detection rates of scm-detect output against "
      "ground truth (synthetic scene.json or a dataset's cams.txt); the model "
      "frame is aligned to the ground truth through the model's own training "
      "cameras, and distances are to the object's centre"};
  EvalArgs args;
  AddInputOptions(app, &args);
  AddScoringOptions(app, &args.options);
  AddFrameOptions(app, &args);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    AddCatalog(&args);
  } catch (const std::exception& e) {
    std::cerr << "scm-eval: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  if (const std::optional<int> rc = CheckAlignmentUsage(args)) return *rc;
  try {
    const bool multi = scm::IsMultiObjectScene(args.truth_path);
    if (const std::optional<int> rc = CheckTruthUsage(args, multi)) return *rc;
    const AlignedModels aligned = ReadAlignedModels(args);
    const std::vector<scm::FrameResult> detections =
        ReadDetectionsAsTruthFrames(args, multi);
    if (multi) {
      EvaluateMulti(args, aligned, detections);
    } else {
      EvaluateSingle(args, aligned, detections);
    }
  } catch (const std::exception& e) {
    std::cerr << "scm-eval: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) {
  return scm::RunTool("scm-eval", RunEval, argc, argv);
}
