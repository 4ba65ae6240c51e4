// End to end, a catalog: 12 rendered objects (three alike pairs among
// them, two of the same labels on boxes of other depths, one of the same
// box with other labels) -> scm-build --catalog's BuildCatalog -> one detector
// over all 12 models -> frames showing four objects each (twins together) ->
// scored per copy by scm-eval's multi-object matching, against each model
// alone on the same frames. (Building is most of the time, about 25 s of CPU
// per object; scripts/bench_catalog.sh runs 100.) The 30 objects
// (SCM_CATALOG_E2E_OBJECTS=30) do not pass yet: freshly built, 48 of 60
// copies, and obj_005, obj_010 and obj_015 each lose a copy their model
// alone finds (docs/experiments.md, 2026-12-22, session 18).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>

#include <gtest/gtest.h>

#include "builder/catalog_build.h"
#include "common/catalog.h"
#include "common/file_util.h"
#include "common/model.h"
#include "detector/detector.h"
#include "eval/multi_object.h"
#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

std::vector<FrameTruth> TruthOf(const synth::Scene& scene) {
  std::vector<FrameTruth> out;
  for (const synth::ImageTruth& t : scene.images)
    out.push_back({t.file, t.object_present, t.cam_from_object,
                   t.requested_occlusion, t.occluded_fraction});
  return out;
}

// The frames of the copies at most 40% hidden that a model missed, from
// the evaluation's rows.
std::set<std::string> MissedVisible(const MultiEvaluation& e,
                                    const std::string& model) {
  std::set<std::string> missed;
  for (const std::string& row : e.rows) {
    char frame[128] = {0}, name[64] = {0}, kind[32] = {0};
    double hidden = 0;
    if (std::sscanf(row.c_str(), "%127[^,],%63[^,],%31[^,],%lf", frame, name,
                    kind, &hidden) == 4 &&
        name == model && std::string(kind) == "miss" && hidden < 0.4)
      missed.insert(frame);
  }
  return missed;
}

// The catalog's evaluation, and each object's copies found (and visible
// copies missed) by its own model alone on the same frames.
struct CatalogRun {
  MultiEvaluation catalog;
  std::map<std::string, int> found_alone;
  std::map<std::string, std::set<std::string>> missed_visible_alone;
};

// The detections of `detector` on `images`, for the evaluation.
std::vector<FrameResult> DetectAll(const Detector& detector,
                                   const std::vector<cv::Mat>& images,
                                   const synth::Scene& scene) {
  std::vector<FrameResult> results;
  for (size_t i = 0; i < images.size(); ++i) {
    FrameResult r;
    r.frame = scene.images[i].file;
    for (const Detection& d :
         detector.Detect(images[i], scene.camera).detections) {
      ReportedDetection rd;
      rd.model = d.model_name;
      rd.score = d.score;
      rd.cam_from_object = d.cam_from_object;
      r.detections.push_back(rd);
    }
    results.push_back(r);
  }
  return results;
}

// Builds the catalog, renders the frames, detects and scores them, with
// the catalog and with each model alone.
CatalogRun* RunCatalog(synth::CatalogObjects* objects_out) {
  // SCM_CATALOG_E2E_OBJECTS (at least 8) runs another size by hand.
  const char* env = std::getenv("SCM_CATALOG_E2E_OBJECTS");
  const int num_objects = env ? std::max(8, std::atoi(env)) : 12;
  // SCM_CATALOG_E2E_DIR keeps the catalog (built objects are reused) and
  // the frames there, for scm-detect and scm-eval by hand.
  const char* keep = std::getenv("SCM_CATALOG_E2E_DIR");
  test::TempDir temp;
  const std::filesystem::path root = keep ? keep : temp.path();
  const auto file = [&](const std::string& name) {
    return (root / name).string();
  };
  const synth::CatalogObjects objects =
      synth::MakeCatalogObjects(num_objects, /*alike_pairs=*/3, /*seed=*/5);
  Catalog catalog;
  catalog.path = file("catalog.json");
  std::vector<synth::Scene> training;
  for (const synth::ObjectSpec& spec : objects.objects) {
    synth::TurntableOptions tt;
    tt.object = spec;
    tt.num_views = 24;
    tt.elevations_deg = {25, 55};
    tt.seed = static_cast<uint32_t>(spec.id);
    std::vector<cv::Mat> images;
    training.push_back(synth::RenderTurntable(tt, &images));
    const std::string folder = file(spec.name);
    synth::WriteScene(folder, training.back(), images, /*write_masks=*/true);
    catalog.objects.push_back({spec.name, spec.id,
                               file("models/" + spec.name + ".scm"), folder,
                               folder + "/masks", folder + "/camera.yaml"});
  }
  BuildOptions common;
  CatalogBuildOptions jobs;
  jobs.jobs = 2;
  const std::vector<CatalogBuildRow> rows =
      BuildCatalog(common, catalog, jobs, nullptr);
  std::fprintf(stderr, "%s", CatalogBuildTable(rows).c_str());

  std::vector<ObjectModel> models;
  std::vector<ModelUnderTest> under_test;
  for (size_t k = 0; k < rows.size(); ++k) {
    const bool ok =
        rows[k].status == "built" || (keep && rows[k].status == "kept");
    EXPECT_TRUE(ok) << rows[k].name << ": " << rows[k].status << " "
                    << rows[k].error;
    if (!ok) return nullptr;
    models.push_back(ReadModel(catalog.objects[k].model));
    models.back().name = catalog.objects[k].name;
    std::vector<std::pair<std::string, Rigid3d>> cams;
    for (const ModelCamera& c : models.back().cameras)
      cams.emplace_back(c.name, c.cam_from_object);
    ModelUnderTest m;
    m.name = catalog.objects[k].name;
    m.object_id = catalog.objects[k].id;
    m.alignment = AlignModelToTruth(cams, TruthOf(training[k]));
    // The truth frame's centre: the object stands on its base centre.
    m.object_centre =
        Eigen::Vector3d(0, 0, 0.5 * objects.objects[k].dimensions.z());
    under_test.push_back(m);
  }

  // Four objects a frame, in turn: each object twice, and each alike pair
  // (the last six objects) together in a frame.
  synth::MultiFramesOptions frames;
  frames.objects = objects.objects;
  frames.objects_per_frame = 4;
  frames.num_frames = 2 * num_objects / 4;
  frames.max_distractors = 2;
  frames.seed = 8;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderMultiFrames(frames, &images);
  if (keep) {
    synth::WriteScene(file("frames"), scene, images, /*write_masks=*/false);
    WriteFileAtomic(catalog.path, CatalogJson(catalog, root.string()));
  }

  MultiSceneTruth truth;
  for (const synth::SceneObject& o : scene.objects) {
    SceneObjectTruth t;
    t.id = o.spec.id;
    t.name = o.spec.name;
    t.shape = o.spec.shape;
    t.dimensions = o.spec.dimensions;
    t.diameter = o.diameter;
    truth.objects.push_back(t);
  }
  for (size_t i = 0; i < images.size(); ++i) {
    MultiFrameTruth f;
    f.file = scene.images[i].file;
    for (const synth::InstanceTruth& c : scene.images[i].instances)
      f.copies.push_back({c.object_id, c.cam_from_object, c.occluded_fraction});
    truth.frames.push_back(f);
  }
  auto* run = new CatalogRun();
  for (size_t k = 0; k < models.size(); ++k) {
    const Detector alone({models[k]}, DetectorOptions());
    const MultiEvaluation e =
        EvaluateMultiObject(truth, DetectAll(alone, images, scene),
                            {under_test[k]}, EvaluationOptions());
    run->found_alone[under_test[k].name] =
        e.per_model.at(under_test[k].name).true_positives;
    run->missed_visible_alone[under_test[k].name] =
        MissedVisible(e, under_test[k].name);
  }
  const Detector detector(std::move(models), DetectorOptions());
  run->catalog = EvaluateMultiObject(truth, DetectAll(detector, images, scene),
                                     under_test, EvaluationOptions());
  std::fprintf(stderr, "%s",
               MultiEvaluationMarkdown(run->catalog, under_test, {}).c_str());
  *objects_out = objects;
  return run;
}

class CatalogEndToEnd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    objects_ = new synth::CatalogObjects();
    run_ = RunCatalog(objects_);
  }
  static void TearDownTestSuite() {
    delete run_;
    delete objects_;
  }
  // Each model's object is a label twin: the same front and back labels as
  // another object's, on a box of another depth.
  static bool LabelTwin(int k) {
    return objects_->alike_of[k] >= 0 && objects_->alike_kind[k] == "label";
  }
  // No false detection (none on another object's copy), for the objects
  // `which` selects; the per-model failures said.
  static void ExpectNothingFalse(bool (*which)(int)) {
    ASSERT_NE(run_, nullptr);
    for (size_t k = 0; k < objects_->objects.size(); ++k) {
      if (!which(static_cast<int>(k))) continue;
      const std::string& name = objects_->objects[k].name;
      const DetectionCounts& c = run_->catalog.per_model.at(name);
      EXPECT_EQ(c.false_positives(), 0) << name;
      EXPECT_EQ(c.wrong_object, 0) << name;
    }
  }
  // Each object found in its frames, at least as often as its own model
  // alone finds it there.
  static void ExpectFoundAsAlone(bool (*which)(int)) {
    ASSERT_NE(run_, nullptr);
    for (size_t k = 0; k < objects_->objects.size(); ++k) {
      if (!which(static_cast<int>(k))) continue;
      const std::string& name = objects_->objects[k].name;
      const int found = run_->catalog.per_model.at(name).true_positives;
      EXPECT_GE(found, 1) << name << " never found";
      EXPECT_GE(found, run_->found_alone.at(name))
          << name << ": copies its model alone finds are lost in the catalog";
    }
  }
  // Every copy at most 40% hidden found, unless its model alone misses it
  // too; of those, at most `max_missed_alone` over the objects.
  static void ExpectVisibleFound(bool (*which)(int), int max_missed_alone) {
    ASSERT_NE(run_, nullptr);
    int missed_alone = 0;
    for (size_t k = 0; k < objects_->objects.size(); ++k) {
      if (!which(static_cast<int>(k))) continue;
      const std::string& name = objects_->objects[k].name;
      const std::set<std::string>& alone = run_->missed_visible_alone.at(name);
      missed_alone += static_cast<int>(alone.size());
      for (const std::string& frame : MissedVisible(run_->catalog, name)) {
        EXPECT_TRUE(alone.count(frame)) << name << " missed in " << frame
                                        << ", which its model alone finds";
      }
    }
    EXPECT_LE(missed_alone, max_missed_alone);
  }
  static synth::CatalogObjects* objects_;
  static CatalogRun* run_;
};

synth::CatalogObjects* CatalogEndToEnd::objects_ = nullptr;
CatalogRun* CatalogEndToEnd::run_ = nullptr;

// The objects that are not label twins (distinct objects, and the pair of
// the same box with other labels).
TEST_F(CatalogEndToEnd, ObjectsFoundAndNoneConfused) {
  ExpectNothingFalse([](int k) { return !LabelTwin(k); });
  ExpectFoundAsAlone([](int k) { return !LabelTwin(k); });
}

// The label twins (two pairs) are never reported on each other's copies:
// where the frame does not tell them apart, neither is reported. (Before
// the votes, 2026-12-21, one twin was reported on the other's copy.)
TEST_F(CatalogEndToEnd, LabelTwinsNeverConfused) {
  ExpectNothingFalse([](int k) { return LabelTwin(k); });
}

// Not met yet (issue 22): every label twin's copies found. Measured
// 2026-12-22: obj_011's unhidden copy beside its twin's gets no detection
// (the votes between the two poses, 78 against 87, do not decide); with 30
// objects obj_025's and obj_029's the same way.
TEST_F(CatalogEndToEnd, DISABLED_LabelTwinsFound) {
  ExpectFoundAsAlone([](int k) { return LabelTwin(k); });
  ExpectVisibleFound([](int k) { return LabelTwin(k); }, 0);
}

// Every visible copy the models alone find is found in the catalog, and
// the models alone miss none of them (12 objects; with 30, on models kept
// from an earlier build, they missed two of 43: obj_015 at 949 mm, obj_027
// 35% hidden at 1081 mm, about 70 px across).
TEST_F(CatalogEndToEnd, VisibleCopiesFound) {
  ExpectVisibleFound([](int k) { return !LabelTwin(k); }, 0);
}

}  // namespace
}  // namespace scm
