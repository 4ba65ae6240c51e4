#include "eval/multi_object.h"

#include <algorithm>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

// Two objects; model "a" is object 1 in a frame scaled by 1/100, model "b"
// is object 2 in the truth's own frame.
struct Fixture {
  MultiSceneTruth truth;
  std::vector<ModelUnderTest> models;
  Sim3d model_from_gt_a;

  Fixture() {
    model_from_gt_a.scale = 0.01;
    model_from_gt_a.rotation = AngleAxisDeg(30, {1, 0, 2});
    model_from_gt_a.translation = {0.1, 0.2, -0.3};
    ModelUnderTest a;
    a.name = "a";
    a.object_id = 1;
    a.alignment.gt_from_model = model_from_gt_a.Inverse();
    a.alignment.num_cameras = 10;
    a.object_centre = {0, 0, 60};
    ModelUnderTest b;
    b.name = "b";
    b.object_id = 2;
    models = {a, b};
  }

  // A copy of object `id` at a viewpoint.
  CopyTruth Copy(int id, double x, double hidden = 0) const {
    return {id, LookAt({x, -600, 300}, {0, 0, 60}, {0, 0, 1}), hidden};
  }
  // A detection of the copy's pose by model `name`, turned by `error_deg`.
  ReportedDetection Detect(const std::string& name, const CopyTruth& c,
                           double error_deg = 0) const {
    ReportedDetection d;
    d.model = name;
    d.score = 0.5;
    d.cam_from_object =
        name == "a" ? model_from_gt_a.TransformCamFromSource(c.cam_from_object)
                    : c.cam_from_object;
    d.cam_from_object.rotation =
        AngleAxisDeg(error_deg, {0, 1, 0}) * d.cam_from_object.rotation;
    return d;
  }
};

TEST(EvaluateMultiObject, MatchesCopiesOneToOne) {
  Fixture fx;
  std::vector<FrameResult> results;
  // f0: two copies of object 1, one of object 2; all found, plus a second
  // detection of the first copy (a duplicate: false, wrong pose).
  MultiFrameTruth f0{"f0",
                     {fx.Copy(1, -200), fx.Copy(1, 200, 0.35), fx.Copy(2, 0)}};
  FrameResult r0;
  r0.frame = "f0";
  r0.detections = {
      fx.Detect("a", f0.copies[1], 1.0), fx.Detect("a", f0.copies[0]),
      fx.Detect("a", f0.copies[0], 2.0), fx.Detect("b", f0.copies[2])};
  // f1: object 2 only; model a reports something (object absent), b's
  // detection is 10 degrees off (wrong pose and a miss).
  MultiFrameTruth f1{"f1", {fx.Copy(2, 100)}};
  FrameResult r1;
  r1.frame = "f1";
  r1.detections = {fx.Detect("a", fx.Copy(1, 0)),
                   fx.Detect("b", f1.copies[0], 10.0)};
  // f2: nothing, nothing reported. f3: no detection line.
  MultiFrameTruth f2{"f2", {}}, f3{"f3", {fx.Copy(1, 0)}};
  FrameResult r2;
  r2.frame = "f2";
  r2.timing_ms["total"] = 100;
  fx.truth.frames = {f0, f1, f2, f3};
  results = {r0, r1, r2};

  const MultiEvaluation e =
      EvaluateMultiObject(fx.truth, results, fx.models, EvaluationOptions());
  const DetectionCounts& a = e.per_model.at("a");
  EXPECT_EQ(a.copies, 2);  // f3 has no line: not scored.
  EXPECT_EQ(a.detections, 4);
  EXPECT_EQ(a.true_positives, 2);
  EXPECT_EQ(a.wrong_pose, 1);     // The duplicate.
  EXPECT_EQ(a.object_absent, 1);  // In f1.
  EXPECT_DOUBLE_EQ(a.Precision(), 0.5);
  EXPECT_DOUBLE_EQ(a.Recall(), 1.0);
  // The duplicate lost to the exact detection (closest rotation first).
  ASSERT_EQ(a.rotation_deg.size(), 2u);
  EXPECT_LT(std::min(a.rotation_deg[0], a.rotation_deg[1]), 1e-6);
  EXPECT_NEAR(std::max(a.rotation_deg[0], a.rotation_deg[1]), 1.0, 1e-6);
  EXPECT_EQ(a.by_hidden.at(3).first, 1);  // The copy 35% hidden.
  EXPECT_EQ(a.by_hidden.at(3).second, 1);
  const DetectionCounts& b = e.per_model.at("b");
  EXPECT_EQ(b.copies, 2);
  EXPECT_EQ(b.true_positives, 1);
  EXPECT_EQ(b.wrong_pose, 1);
  EXPECT_DOUBLE_EQ(b.Recall(), 0.5);
  EXPECT_EQ(e.all.copies, 4);
  EXPECT_EQ(e.all.true_positives, 3);
  EXPECT_EQ(e.all.false_positives(), 3);
  EXPECT_EQ(e.frames, 3);
  EXPECT_EQ(e.frames_exact, 1);  // f2.
  EXPECT_EQ(e.missing_frames, 1);
  // One row per copy and per false detection.
  EXPECT_EQ(e.rows.size(), 4u + 3u);
  const std::string md = MultiEvaluationMarkdown(e, fx.models, {});
  EXPECT_NE(md.find("| a | 2 | 4 | 2 | 1 | 1 | 0 | 0 | 50.0% | 100.0% |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| all | 4 | 6 | 3 | 2 | 1 | 0 | 1 | 50.0% | 75.0% |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| total | 1 |"), std::string::npos) << md;
}

TEST(EvaluateMultiObject, CountsDetectionsOnAnotherObject) {
  Fixture fx;
  SceneObjectTruth one, two;
  one.id = 1;
  two.id = 2;
  one.shape = two.shape = "box";
  one.dimensions = two.dimensions = {100, 80, 120};
  one.diameter = two.diameter = 175;
  fx.truth.objects = {one, two};
  // Object 2 alone; model a reports it at object 2's copy (the wrong
  // object) and somewhere else (absent, not on another object).
  MultiFrameTruth f{"f", {fx.Copy(2, 0)}};
  CopyTruth elsewhere = fx.Copy(2, 0);
  elsewhere.cam_from_object.translation += Eigen::Vector3d(400, 0, 0);
  FrameResult r;
  r.frame = "f";
  r.detections = {fx.Detect("a", f.copies[0]), fx.Detect("a", elsewhere),
                  fx.Detect("b", f.copies[0])};
  fx.truth.frames = {f};
  const MultiEvaluation e =
      EvaluateMultiObject(fx.truth, {r}, fx.models, EvaluationOptions());
  EXPECT_EQ(e.per_model.at("a").object_absent, 2);
  EXPECT_EQ(e.per_model.at("a").wrong_object, 1);
  EXPECT_EQ(e.per_model.at("b").true_positives, 1);
  EXPECT_EQ(e.per_model.at("b").wrong_object, 0);
  EXPECT_EQ(e.all.wrong_object, 1);
  EXPECT_EQ(std::count_if(e.rows.begin(), e.rows.end(),
                          [](const std::string& row) {
                            return row.find(",false_wrong_object,") !=
                                   std::string::npos;
                          }),
            1);
}

TEST(EvaluateMultiObject, UnknownModelAndSharedNames) {
  Fixture fx;
  fx.truth.frames = {{"f0", {fx.Copy(1, 0)}}};
  FrameResult r;
  r.frame = "f0";
  r.detections = {fx.Detect("c", fx.Copy(1, 0))};
  try {
    EvaluateMultiObject(fx.truth, {r}, fx.models, {});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'c'"), std::string::npos);
  }
  fx.models[1].name = "a";
  EXPECT_THROW(EvaluateMultiObject(fx.truth, {}, fx.models, {}),
               std::runtime_error);
}

TEST(ReadMultiSceneTruth, ReadsCopiesAndRejectsOthers) {
  test::TempDir dir;
  const std::string pose = R"({"R":[1,0,0,0,1,0,0,0,1],"t":[0,0,500]})";
  const std::string object =
      R"({"id":1,"name":"box","shape":"box","dimensions":[120,90,160],)"
      R"("texture_seed":1,"texture":"mixed","diameter":220})";
  std::ofstream(dir.File("multi.json"))
      << R"({"layout":"multi","objects":[)" << object
      << R"(],"images":[{"file":"f0.png","instances":[{"object_id":1,)"
      << R"("cam_from_object":)" << pose
      << R"(,"occluded_fraction":0.25}]},{"file":"f1.png","instances":[]}]})";
  EXPECT_TRUE(IsMultiObjectScene(dir.File("multi.json")));
  const MultiSceneTruth t = ReadMultiSceneTruth(dir.File("multi.json"));
  ASSERT_EQ(t.objects.size(), 1u);
  EXPECT_EQ(t.objects[0].dimensions.z(), 160);
  ASSERT_EQ(t.frames.size(), 2u);
  ASSERT_EQ(t.frames[0].copies.size(), 1u);
  EXPECT_EQ(t.frames[0].copies[0].cam_from_object.translation.z(), 500);
  EXPECT_EQ(t.frames[0].copies[0].occluded_fraction, 0.25);
  EXPECT_TRUE(t.frames[1].copies.empty());

  // A training scene's object is the same object (ids and names aside).
  std::ofstream(dir.File("train.json"))
      << R"({"layout":"turntable","object":)" << object << R"(,"images":[]})";
  EXPECT_FALSE(IsMultiObjectScene(dir.File("train.json")));
  SceneObjectTruth shown = ReadSceneObjectTruth(dir.File("train.json"));
  EXPECT_TRUE(shown.SameObject(t.objects[0]));
  shown.texture_seed = 2;
  EXPECT_FALSE(shown.SameObject(t.objects[0]));

  // A copy of an unknown object; a cams.txt as a training truth.
  std::ofstream(dir.File("bad.json"))
      << R"({"layout":"multi","objects":[)" << object
      << R"(],"images":[{"file":"f0.png","instances":[{"object_id":4,)"
      << R"("cam_from_object":)" << pose << "}]}]}";
  try {
    ReadMultiSceneTruth(dir.File("bad.json"));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown object id 4"),
              std::string::npos)
        << e.what();
  }
  std::ofstream(dir.File("cams.txt")) << "# name fx fy cx cy ...\n";
  EXPECT_FALSE(IsMultiObjectScene(dir.File("cams.txt")));
  EXPECT_THROW(ReadSceneObjectTruth(dir.File("cams.txt")), std::runtime_error);
}

}  // namespace
}  // namespace scm
