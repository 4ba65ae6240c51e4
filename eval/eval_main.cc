// scm-eval: score scm-detect's JSON Lines against ground truth.
#include <algorithm>
#include <iostream>

#include <CLI/CLI.hpp>

#include "common/file_util.h"
#include "common/model.h"
#include "eval/evaluate.h"

int RunEval(int argc, char** argv) {
  CLI::App app{
      "scm-eval: pose errors and detection rates of scm-detect output against "
      "ground truth (synthetic scene.json or a dataset's cams.txt); the model "
      "frame is aligned to the ground truth through the model's own training "
      "cameras, and distances are to the object's centre"};
  std::string truth_path, train_truth_path, model_path, detections_path;
  std::string per_frame_path;
  scm::EvaluationOptions options;
  app.add_option("--truth", truth_path,
                 "Ground truth of the test frames: a synthetic scene.json or a "
                 "dataset's cams.txt")
      ->required()
      ->check(CLI::ExistingFile);
  bool no_align = false;
  auto* train = app.add_option("--train-truth", train_truth_path,
                               "Ground truth of the model's training photos "
                               "(scene.json or cams.txt; matched by image "
                               "name)")
                    ->check(CLI::ExistingFile);
  app.add_flag("--no-align", no_align,
               "Take the model's frame and units as the ground truth's (a "
               "model built with a board on a synthetic set, whose frame is "
               "the object's): errors without any fitted alignment")
      ->excludes(train);
  app.add_option("--model", model_path,
                 "The model (.scm) the detections refer to")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--detections", detections_path, "scm-detect's JSON Lines")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--max-rotation", options.max_rotation_deg,
                 "Correct within, degrees")
      ->capture_default_str();
  app.add_option("--max-translation", options.max_translation_ratio,
                 "Correct within, fraction of the camera-object distance")
      ->capture_default_str();
  app.add_option(
      "--per-frame", per_frame_path,
      "Also write one CSV row per frame (errors, detected, correct)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (train_truth_path.empty() && !no_align) {
    std::cerr << "scm-eval: give --train-truth (to align the model to the "
                 "ground truth) or --no-align\n";
    return 2;
  }
  try {
    const scm::ObjectModel model = scm::ReadModel(model_path);
    std::vector<std::pair<std::string, scm::Rigid3d>> cams;
    for (const auto& c : model.cameras)
      cams.emplace_back(c.name, c.cam_from_object);
    const scm::Alignment alignment =
        no_align
            ? scm::Alignment()
            : scm::AlignModelToTruth(cams, scm::ReadTruth(train_truth_path));
    for (const auto& p : model.points)
      options.object_points.push_back(alignment.gt_from_model *
                                      p.cast<double>());
    // Distances are to the object's centre: the per-axis median of the
    // model's points, in the truth frame.
    if (!model.points.empty()) {
      Eigen::Vector3d median;
      for (int a = 0; a < 3; ++a) {
        std::vector<float> v;
        for (const auto& p : model.points) v.push_back(p[a]);
        std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
        median[a] = v[v.size() / 2];
      }
      options.object_centre = alignment.gt_from_model * median;
    }
    const std::vector<scm::FrameTruth> truth =
        scm::ReadTruth(truth_path, &options.units_per_cm);
    const scm::Evaluation e = scm::Evaluate(
        truth, scm::ReadDetections(detections_path), alignment, options);
    if (!per_frame_path.empty())
      scm::WriteFileAtomic(per_frame_path, scm::PerFrameCsv(e));
    std::cout << scm::EvaluationMarkdown(e, alignment, options);
  } catch (const std::exception& e) {
    std::cerr << "scm-eval: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) { return RunEval(argc, argv); }
