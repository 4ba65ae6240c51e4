// scm-eval: score scm-detect's JSON Lines against ground truth.
#include <algorithm>
#include <iostream>

#include <CLI/CLI.hpp>

#include "common/cli.h"
#include "common/file_util.h"
#include "common/model.h"
#include "eval/evaluate.h"
#include "eval/multi_object.h"

int RunEval(int argc, char** argv) {
  CLI::App app{
      "scm-eval: pose errors and detection rates of scm-detect output against "
      "ground truth (synthetic scene.json or a dataset's cams.txt); the model "
      "frame is aligned to the ground truth through the model's own training "
      "cameras, and distances are to the object's centre"};
  std::string truth_path, detections_path;
  std::vector<std::string> train_truth_paths, model_paths;
  std::string per_frame_path;
  scm::EvaluationOptions options;
  app.add_option("--truth", truth_path,
                 "Ground truth of the test frames: a synthetic scene.json "
                 "(scm-synth frames, or multi for several objects per frame) "
                 "or a dataset's cams.txt")
      ->required()
      ->check(CLI::ExistingFile);
  bool no_align = false;
  auto* train = app.add_option("--train-truth", train_truth_paths,
                               "Ground truth of the model's training photos "
                               "(scene.json or cams.txt; matched by image "
                               "name); one per --model, in the same order")
                    ->check(CLI::ExistingFile);
  app.add_flag("--no-align", no_align,
               "Take the model's frame and units as the ground truth's (a "
               "model built with a board on a synthetic set, whose frame is "
               "the object's): errors without any fitted alignment")
      ->excludes(train);
  app.add_option("--model", model_paths,
                 "The model (.scm) the detections refer to; several (each "
                 "with its --train-truth) for a multi-object truth")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--detections", detections_path, "scm-detect's JSON Lines")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--max-rotation", options.max_rotation_deg,
                 "Correct within, degrees")
      ->check(scm::PositiveFinite())
      ->capture_default_str();
  app.add_option("--max-translation", options.max_translation_ratio,
                 "Correct within, fraction of the camera-object distance")
      ->check(scm::PositiveFinite())
      ->capture_default_str();
  app.add_option(
      "--per-frame", per_frame_path,
      "Also write one CSV row per frame (errors, detected, correct)");
  std::string frame_names_path;
  auto* names_opt =
      app.add_option("--frame-names", frame_names_path,
                     "A file of frame names, one per line: the k-th detection "
                     "line is the frame named on line k (a video's numbered "
                     "frames against a truth that names files)")
          ->check(CLI::ExistingFile);
  bool in_truth_order = false;
  app.add_flag("--in-truth-order", in_truth_order,
               "The k-th detection line is the truth's k-th frame (a video "
               "made from the truth's frames in order)")
      ->excludes(names_opt);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (train_truth_paths.empty() && !no_align) {
    std::cerr << "scm-eval: give --train-truth (to align the model to the "
                 "ground truth) or --no-align\n";
    return 2;
  }
  if (!no_align && train_truth_paths.size() != model_paths.size()) {
    std::cerr << "scm-eval: give one --train-truth per --model ("
              << model_paths.size() << " models, " << train_truth_paths.size()
              << " training truths)\n";
    return 2;
  }
  try {
    const bool multi = scm::IsMultiObjectScene(truth_path);
    if (multi && no_align) {
      std::cerr << "scm-eval: a multi-object truth needs --train-truth for "
                   "each model (its scene.json says which object the model "
                   "shows)\n";
      return 2;
    }
    if (!multi && model_paths.size() != 1) {
      std::cerr << "scm-eval: " << truth_path
                << " shows one object: give one --model\n";
      return 2;
    }
    // Each model's alignment and object centre (the per-axis median of its
    // points) in the truth frame.
    std::vector<scm::ObjectModel> models;
    std::vector<scm::Alignment> alignments;
    std::vector<Eigen::Vector3d> centres;
    for (size_t k = 0; k < model_paths.size(); ++k) {
      models.push_back(scm::ReadModel(model_paths[k]));
      const scm::ObjectModel& model = models.back();
      std::vector<std::pair<std::string, scm::Rigid3d>> cams;
      for (const auto& c : model.cameras)
        cams.emplace_back(c.name, c.cam_from_object);
      alignments.push_back(
          no_align ? scm::Alignment()
                   : scm::AlignModelToTruth(
                         cams, scm::ReadTruth(train_truth_paths[k])));
      Eigen::Vector3d median = Eigen::Vector3d::Zero();
      if (!model.points.empty()) {
        for (int a = 0; a < 3; ++a) {
          std::vector<float> v;
          for (const auto& p : model.points) v.push_back(p[a]);
          std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
          median[a] = v[v.size() / 2];
        }
      }
      centres.push_back(alignments.back().gt_from_model * median);
    }
    std::vector<scm::FrameResult> detections =
        scm::ReadDetections(detections_path);
    if (!frame_names_path.empty()) {
      scm::RenameFrames(scm::ReadFrameNames(frame_names_path), frame_names_path,
                        &detections);
    }
    // The truth's frame names, in order, for the mapping and the check that
    // the two files are about the same frames.
    std::vector<std::string> truth_names;
    if (multi) {
      for (const auto& f : scm::ReadMultiSceneTruth(truth_path).frames)
        truth_names.push_back(f.file);
    } else {
      for (const auto& f : scm::ReadTruth(truth_path))
        truth_names.push_back(f.file);
    }
    if (in_truth_order) {
      if (detections.size() > truth_names.size())
        throw std::runtime_error(
            detections_path + ": " + std::to_string(detections.size()) +
            " frames, more than the " + std::to_string(truth_names.size()) +
            " of " + truth_path + " (--in-truth-order)");
      truth_names.resize(detections.size());
      scm::RenameFrames(truth_names, truth_path, &detections);
    }
    scm::RequireMatchingFrames(detections, truth_names, detections_path,
                               truth_path);
    if (multi) {
      const scm::MultiSceneTruth truth = scm::ReadMultiSceneTruth(truth_path);
      std::vector<scm::ModelUnderTest> under_test;
      for (size_t k = 0; k < models.size(); ++k) {
        const scm::SceneObjectTruth shown =
            scm::ReadSceneObjectTruth(train_truth_paths[k]);
        scm::ModelUnderTest m;
        m.name = models[k].name;
        m.alignment = alignments[k];
        m.object_centre = centres[k];
        for (const auto& o : truth.objects)
          if (o.SameObject(shown)) m.object_id = o.id;
        if (m.object_id == 0) {
          throw std::runtime_error(train_truth_paths[k] + ": its object (" +
                                   shown.name + ") is not one of " +
                                   truth_path + "'s objects");
        }
        under_test.push_back(m);
      }
      const scm::MultiEvaluation e =
          scm::EvaluateMultiObject(truth, detections, under_test, options);
      if (!per_frame_path.empty()) {
        std::string csv = scm::MultiObjectCsvHeader() + "\n";
        for (const auto& r : e.rows) csv += r + "\n";
        scm::WriteFileAtomic(per_frame_path, csv);
      }
      std::cout << scm::MultiEvaluationMarkdown(e, under_test, options);
      return 0;
    }
    const scm::ObjectModel& model = models[0];
    const scm::Alignment& alignment = alignments[0];
    for (const auto& p : model.points)
      options.object_points.push_back(alignment.gt_from_model *
                                      p.cast<double>());
    // Distances are to the object's centre.
    if (!model.points.empty()) options.object_centre = centres[0];
    const std::vector<scm::FrameTruth> truth =
        scm::ReadTruth(truth_path, &options.units_per_cm);
    const scm::Evaluation e =
        scm::Evaluate(truth, detections, alignment, options);
    if (!per_frame_path.empty())
      scm::WriteFileAtomic(per_frame_path, scm::PerFrameCsv(e));
    std::cout << scm::EvaluationMarkdown(e, alignment, options);
  } catch (const std::exception& e) {
    std::cerr << "scm-eval: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) {
  return scm::RunTool("scm-eval", RunEval, argc, argv);
}
