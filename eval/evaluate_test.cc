#include "eval/evaluate.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

TEST(Evaluate, AlignsAndScores) {
  // Ground truth: training cameras on a ring; the model is the truth scaled
  // by 1/100, rotated and shifted.
  Sim3d model_from_gt;
  model_from_gt.scale = 0.01;
  model_from_gt.rotation = AngleAxisDeg(40, {1, 2, 3});
  model_from_gt.translation = {0.3, -0.2, 1};
  std::vector<FrameTruth> train;
  std::vector<std::pair<std::string, Rigid3d>> model_cams;
  for (int i = 0; i < 12; ++i) {
    FrameTruth t;
    t.file = "img" + std::to_string(i);
    const double a = 2 * M_PI * i / 12;
    t.cam_from_object = LookAt({500 * std::cos(a), 500 * std::sin(a), 200},
                               {0, 0, 80}, {0, 0, 1});
    train.push_back(t);
    model_cams.emplace_back(
        t.file, model_from_gt.TransformCamFromSource(t.cam_from_object));
  }
  const Alignment al = AlignModelToTruth(model_cams, train);
  EXPECT_LT(al.rms_residual, 1e-9);
  EXPECT_EQ(al.num_cameras, 12);

  std::vector<FrameTruth> test;
  std::vector<FrameResult> results;
  for (int i = 0; i < 4; ++i) {
    FrameTruth t;
    t.file = "f" + std::to_string(i);
    t.cam_from_object = LookAt({400, -100.0 * i, 300}, {0, 0, 80}, {0, 0, 1});
    t.requested_occlusion = i < 2 ? 0.0 : 0.4;
    if (i != 1) {  // Frame 1 without intrinsics: no 2D projection error.
      t.fx = t.fy = 600;
      t.cx = 320;
      t.cy = 240;
    }
    test.push_back(t);
    FrameResult r;
    r.frame = t.file;
    Rigid3d est = model_from_gt.TransformCamFromSource(t.cam_from_object);
    if (i == 3)
      est.rotation = AngleAxisDeg(20, {0, 0, 1}) * est.rotation;  // Wrong.
    if (i != 2) r.cam_from_object = est;  // i = 2 missed.
    results.push_back(r);
  }
  FrameTruth negative;
  negative.file = "neg";
  negative.object_present = false;
  test.push_back(negative);
  FrameResult fp;
  fp.frame = "neg";
  fp.cam_from_object = Rigid3d();
  results.push_back(fp);

  EvaluationOptions with_points;
  for (int x = -1; x <= 1; x += 2)
    for (int y = -1; y <= 1; y += 2)
      for (int z = -1; z <= 1; z += 2)
        with_points.object_points.emplace_back(40 * x, 40 * y, 80 + 40 * z);
  with_points.units_per_cm = 10;  // Millimetres.
  const Evaluation ea = Evaluate(test, results, al, with_points);
  EXPECT_NEAR(ea.diameter, 80 * std::sqrt(3.0), 1e-9);
  EXPECT_EQ(ea.all.add_pass, 2);  // The two right ones; not the 20-degree one.
  EXPECT_EQ(ea.all.add_s_pass, 2);
  EXPECT_EQ(ea.all.cm_deg_pass[0], 2);  // Exact: within 1 cm, 1 degree.
  EXPECT_EQ(ea.all.cm_deg_pass[2], 2);
  EXPECT_LT(ea.frames[0].add, 1e-6);
  EXPECT_GT(ea.frames[3].add, 0.1 * ea.diameter);
  EXPECT_LE(ea.frames[3].add_s, ea.frames[3].add);
  // 2D projection: exact for frame 0, unknown for frame 1 (no intrinsics),
  // far off for the 20-degree one.
  EXPECT_TRUE(ea.has_projection);
  EXPECT_LT(ea.frames[0].projection_px, 1e-6);
  EXPECT_TRUE(std::isnan(ea.frames[1].projection_px));
  EXPECT_GT(ea.frames[3].projection_px, 20);
  EXPECT_EQ(ea.all.proj_pass, 1);
  EXPECT_NE(EvaluationMarkdown(ea, al, with_points).find("2D proj 5 px"),
            std::string::npos);
  EXPECT_NE(EvaluationMarkdown(ea, al, with_points).find("5cm 5deg"),
            std::string::npos);

  const Evaluation e = Evaluate(test, results, al, EvaluationOptions());
  EXPECT_EQ(e.all.frames, 4);
  EXPECT_EQ(e.all.detected, 3);
  EXPECT_EQ(e.all.correct, 2);
  EXPECT_EQ(e.by_occlusion.at(0.0).correct, 2);
  EXPECT_EQ(e.by_occlusion.at(0.4).correct, 0);
  EXPECT_EQ(e.false_positives, 1);
  ASSERT_EQ(e.all.rotation_deg.size(), 2u);
  EXPECT_LT(e.all.rotation_deg[0], 1e-6);
  EXPECT_LT(e.all.translation_ratio[0], 1e-9);
  const std::string md = EvaluationMarkdown(e, al, EvaluationOptions());
  EXPECT_NE(md.find("| 0%"), std::string::npos) << md;
  EXPECT_NE(md.find("false detections: 1"), std::string::npos) << md;
  // Per frame: the wrong one is 20 degrees off, the missed one has no error.
  ASSERT_EQ(e.frames.size(), 5u);
  EXPECT_TRUE(e.frames[0].correct);
  EXPECT_FALSE(e.frames[2].detected);
  EXPECT_TRUE(std::isnan(e.frames[2].rotation_deg));
  EXPECT_NEAR(e.frames[3].rotation_deg, 20, 1e-6);
  EXPECT_FALSE(e.frames[3].correct);
  EXPECT_FALSE(e.frames[4].object_present);
  const std::string csv = PerFrameCsv(e);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 6);
  EXPECT_NE(csv.find("f3,1,0.400,0.0000,1,0,20,"), std::string::npos) << csv;
}

TEST(Evaluate, AngleToTheNearestTrainingView) {
  // Training cameras on the equator at azimuths 0 and 90 degrees; a frame
  // from 60 degrees above azimuth 0 is 60 degrees from the nearest one.
  auto looking_from = [](double elevation_deg, double azimuth_deg) {
    const double e = elevation_deg * M_PI / 180, a = azimuth_deg * M_PI / 180;
    const Eigen::Vector3d centre =
        500 * Eigen::Vector3d(std::cos(e) * std::cos(a),
                              std::cos(e) * std::sin(a), std::sin(e));
    FrameTruth t;
    // Only the centre matters here: an identity rotation.
    t.cam_from_object = Rigid3d(Eigen::Quaterniond::Identity(), -centre);
    return t;
  };
  std::vector<FrameTruth> training = {looking_from(0, 0), looking_from(0, 90),
                                      looking_from(0, 180)};
  training[0].file = "a.png";
  training[1].file = "b.png";
  training[2].file = "unregistered.png";
  EvaluationOptions options;
  options.training_view_directions = TrainingViewDirections(
      training, {"a.png", "b.png"}, Eigen::Vector3d::Zero());
  ASSERT_EQ(options.training_view_directions.size(), 2u);
  std::vector<FrameTruth> test = {looking_from(60, 0), looking_from(0, 170)};
  test[0].file = "up.png";
  test[1].file = "back.png";
  std::vector<FrameResult> results(2);
  results[0].frame = "up.png";
  results[1].frame = "back.png";
  const Evaluation e = Evaluate(test, results, Alignment(), options);
  ASSERT_EQ(e.frames.size(), 2u);
  EXPECT_NEAR(e.frames[0].nearest_training_view_deg, 60, 1e-6);
  // The camera at 180 degrees did not register: 80 degrees to b.png.
  EXPECT_NEAR(e.frames[1].nearest_training_view_deg, 80, 1e-6);
  EXPECT_NE(PerFrameCsv(e).find(",60.00,nan,nan\n"), std::string::npos)
      << PerFrameCsv(e);
  // Without training views: not computed.
  const Evaluation none = Evaluate(test, results, Alignment(), {});
  EXPECT_TRUE(std::isnan(none.frames[0].nearest_training_view_deg));
}

TEST(ComparePose, SplitsTheTranslationErrorAlongAndAcrossTheView) {
  const Rigid3d truth(Eigen::Quaterniond::Identity(),
                      Eigen::Vector3d(0, 0, 500));
  const Rigid3d est(Eigen::Quaterniond::Identity(), Eigen::Vector3d(3, 0, 504));
  const PoseError e =
      ComparePose(est, truth, Alignment(), Eigen::Vector3d::Zero());
  EXPECT_NEAR(e.translation, 5, 1e-12);
  EXPECT_NEAR(e.translation_along, 4, 1e-12);
  EXPECT_NEAR(e.translation_lateral, 3, 1e-12);
}

TEST(AlignModelToTruth, RigidKeepsTheModelsScale) {
  // The model's cameras 2% too far apart: the similarity takes the scale
  // out, the rigid fit leaves it (a residual).
  std::vector<FrameTruth> truth;
  std::vector<std::pair<std::string, Rigid3d>> model;
  for (int i = 0; i < 8; ++i) {
    const double a = i * M_PI / 4;
    const Eigen::Vector3d c(500 * std::cos(a), 500 * std::sin(a),
                            100 * (i % 2));
    FrameTruth t;
    t.file = "c" + std::to_string(i);
    t.cam_from_object = Rigid3d(Eigen::Quaterniond::Identity(), -c);
    truth.push_back(t);
    model.emplace_back(t.file,
                       Rigid3d(Eigen::Quaterniond::Identity(), -1.02 * c));
  }
  const Alignment sim = AlignModelToTruth(model, truth);
  EXPECT_NEAR(sim.gt_from_model.scale, 1 / 1.02, 1e-9);
  EXPECT_LT(sim.rms_residual, 1e-9);
  const Alignment rigid = AlignModelToTruth(model, truth, /*rigid=*/true);
  EXPECT_EQ(rigid.gt_from_model.scale, 1);
  EXPECT_GT(rigid.rms_residual, 5);
}

TEST(ReadDetections, BestScoreAndErrors) {
  test::TempDir dir;
  std::ofstream(dir.File("d.jsonl"))
      << R"({"frame":"a.png","detections":[{"score":0.2,"R":[1,0,0,0,1,0,0,0,1],"t":[0,0,1]},)"
      << R"({"score":0.9,"R":[1,0,0,0,1,0,0,0,1],"t":[0,0,5]}]})"
      << "\n"
      << R"({"frame":7,"detections":[]})"
      << "\n";
  const auto r = ReadDetections(dir.File("d.jsonl"));
  ASSERT_EQ(r.size(), 2u);
  ASSERT_TRUE(r[0].cam_from_object.has_value());
  EXPECT_EQ(r[0].cam_from_object->translation.z(), 5);
  EXPECT_EQ(r[1].frame, "7");
  EXPECT_FALSE(r[1].cam_from_object.has_value());
  std::ofstream(dir.File("bad.jsonl")) << "{not json\n";
  try {
    ReadDetections(dir.File("bad.jsonl"));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.jsonl:1"), std::string::npos);
  }
  EXPECT_THROW(ReadSceneTruth(dir.File("d.jsonl")), std::runtime_error);
}

TEST(ReadDetections, ANameThatIsNotUtf8IsReadExactlyFromFrameHex) {
  test::TempDir dir;
  std::ofstream(dir.File("d.jsonl"))
      << R"({"frame":"bad\\xff.png","frame_hex":"626164ff2e706e67",)"
      << R"("detections":[]})"
      << "\n";
  const auto r = ReadDetections(dir.File("d.jsonl"));
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].frame, "bad\xff.png");
}

TEST(Evaluate, LatencyPerStageFromTheDetectionLines) {
  test::TempDir dir;
  {
    std::ofstream out(dir.File("d.jsonl"));
    // 20 frames: total 100 + i ms, features 60 ms, one slow match.
    for (int i = 0; i < 20; ++i) {
      out << R"({"frame":"f)" << i << R"(.png","detections":[],"timing_ms":)"
          << R"({"features":60,"match":)" << (i == 19 ? 400 : 20)
          << R"(,"total":)" << 100 + i << R"(},"num_features":)" << 1000 + i
          << "}\n";
    }
  }
  const std::vector<FrameResult> results = ReadDetections(dir.File("d.jsonl"));
  ASSERT_EQ(results.size(), 20u);
  EXPECT_EQ(results[3].timing_ms.at("total"), 103);
  std::vector<FrameTruth> truth;
  for (int i = 0; i < 20; ++i)
    truth.push_back({"f" + std::to_string(i) + ".png", false, Rigid3d(), 0, 0});
  const Evaluation e =
      Evaluate(truth, results, Alignment(), EvaluationOptions());
  ASSERT_EQ(e.timing_ms.at("match").size(), 20u);
  const std::string md =
      EvaluationMarkdown(e, Alignment(), EvaluationOptions());
  // p50 of 100..119 is 110 (index round(0.5 * 19) = 10), p95 118.
  EXPECT_NE(md.find("| total | 20 | 110.0 | 118.0 | 109.5 |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| match | 20 | 20.0 | 20.0 | 39.0 |"), std::string::npos)
      << md;
  EXPECT_NE(md.find("throughput: 9.13 frames/s"), std::string::npos) << md;
  EXPECT_NE(md.find("alignment: none"), std::string::npos) << md;
  EXPECT_EQ(results[5].num_features, 1005);
  EXPECT_NE(PerFrameCsv(e).find(",1005,"), std::string::npos);
}

TEST(Evaluate, ViewingDirectionOfEachFrame) {
  // A camera 45 degrees up on the object's -y side, looking at its centre.
  const Rigid3d cam = LookAt({0, -100, 100}, {0, 0, 0}, {0, 0, 1});
  const std::vector<FrameTruth> truth = {{"a.png", true, cam, 0, 0}};
  FrameResult result;
  result.frame = "a.png";
  result.cam_from_object = cam;
  result.num_features = 800;
  const std::vector<FrameResult> results = {result};
  const Evaluation e =
      Evaluate(truth, results, Alignment(), EvaluationOptions());
  ASSERT_EQ(e.frames.size(), 1u);
  EXPECT_NEAR(e.frames[0].view_elevation_deg, 45, 1e-9);
  EXPECT_NEAR(e.frames[0].view_azimuth_deg, -90, 1e-9);
  EXPECT_EQ(e.frames[0].num_features, 800);
  EXPECT_TRUE(e.frames[0].correct);
}

}  // namespace
}  // namespace scm
