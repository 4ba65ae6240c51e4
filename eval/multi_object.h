#pragma once

// Precision and recall with several modelled objects per frame: the truth
// of `scm-synth multi` frames (every copy of every object in each frame)
// against the detections of several models.

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/rigid3.h"
#include "eval/evaluate.h"

namespace scm {

// An object of a synthetic scene, as its scene.json describes it.
struct SceneObjectTruth {
  int id = 0;
  std::string name;
  std::string shape;
  Eigen::Vector3d dimensions = Eigen::Vector3d::Zero();
  uint32_t texture_seed = 0;
  std::string texture;
  std::string obj_path;  // Shape "obj" only.
  double diameter = 0;

  // The same object: shape, size, textures (not the id or name, which a
  // scene assigns).
  bool SameObject(const SceneObjectTruth& o) const;
};

// One copy of an object in a frame.
struct CopyTruth {
  int object_id = 0;
  Rigid3d cam_from_object;
  double occluded_fraction = 0;
};

struct MultiFrameTruth {
  std::string file;
  std::vector<CopyTruth> copies;
};

struct MultiSceneTruth {
  std::vector<SceneObjectTruth> objects;
  std::vector<MultiFrameTruth> frames;
};

// Whether a truth file is a multi-object scene.json (layout "multi").
bool IsMultiObjectScene(const std::string& path);

// Reads a multi-object scene.json. Throws std::runtime_error naming the
// file.
MultiSceneTruth ReadMultiSceneTruth(const std::string& path);

// The object a single-object scene.json (a model's training set) shows.
// Throws std::runtime_error naming the file when it has none (a cams.txt,
// say).
SceneObjectTruth ReadSceneObjectTruth(const std::string& path);

// A model under test, paired with the scene's object it was built from.
struct ModelUnderTest {
  std::string name;     // As the detections name it.
  int object_id = 0;    // 0: its object is not in the truth's frames.
  Alignment alignment;  // Model frame -> the object's truth frame.
  Eigen::Vector3d object_centre = Eigen::Vector3d::Zero();  // Truth frame.
};

struct DetectionCounts {
  int copies = 0;          // Copies in the truth.
  int detections = 0;      // Reported.
  int true_positives = 0;  // Matched one-to-one to a copy, within limits.
  int wrong_pose = 0;      // False: the object is in the frame.
  int object_absent = 0;   // False: the object is not in the frame.
  // Of the false ones (either kind): those that lie on a copy of another
  // object (its centre within half that object's diameter), a detection
  // labelled with the wrong object.
  int wrong_object = 0;
  std::vector<double> rotation_deg, translation_ratio;  // True positives.
  // Copies and those found, by hidden fraction (bins of 10%: 0..9).
  std::map<int, std::pair<int, int>> by_hidden;

  int false_positives() const { return wrong_pose + object_absent; }
  double Precision() const;  // 1 when nothing was reported.
  double Recall() const;     // 1 when there was nothing to find.
};

struct MultiEvaluation {
  std::map<std::string, DetectionCounts> per_model;
  DetectionCounts all;
  int frames = 0;
  int frames_exact = 0;  // Every copy found, nothing false.
  int missing_frames = 0;
  std::map<std::string, std::vector<double>> timing_ms;
  // One row per copy and per false detection, for --per-frame.
  std::vector<std::string> rows;
};

// Scores each frame: a model's detections are matched one-to-one to the
// copies of its object, closest rotation first among the pairs within
// options' limits (the rest are false positives, the unmatched copies
// misses). Detections of a model not in `models` throw
// std::runtime_error naming it.
MultiEvaluation EvaluateMultiObject(const MultiSceneTruth& truth,
                                    const std::vector<FrameResult>& results,
                                    const std::vector<ModelUnderTest>& models,
                                    const EvaluationOptions& options);

// Header line of MultiEvaluation::rows.
std::string MultiObjectCsvHeader();

std::string MultiEvaluationMarkdown(const MultiEvaluation& e,
                                    const std::vector<ModelUnderTest>& models,
                                    const EvaluationOptions& options);

}  // namespace scm
