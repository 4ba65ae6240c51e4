// End to end: rendered turntable -> scm-build's pipeline -> model ->
// detector on rendered test frames (clutter, distractors, occluders,
// object-free frames) -> scm-eval's scoring against the ground truth, after
// aligning the model frame to it through the model's own training cameras.
#include <algorithm>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "builder/build.h"
#include "common/model.h"
#include "detector/detector.h"
#include "detector/flow_tracker.h"
#include "eval/evaluate.h"
#include "tests/synth/mesh.h"
#include "tests/synth/render.h"
#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

std::vector<FrameTruth> TruthOf(const synth::Scene& scene) {
  std::vector<FrameTruth> out;
  for (const synth::ImageTruth& t : scene.images) {
    out.push_back({t.file, t.object_present, t.cam_from_object,
                   t.requested_occlusion, t.occluded_fraction});
  }
  return out;
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// One model for all tests here: building it is most of the time.
class DetectEndToEnd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    synth::TurntableOptions render;
    render.num_views = 36;
    // Two rings cover the test frames' elevations (5 to 70 degrees).
    render.elevations_deg = {25, 55};
    std::vector<cv::Mat> train;
    const synth::Scene train_scene = synth::RenderTurntable(render, &train);
    synth::WriteScene(dir_->File("train"), train_scene, train,
                      /*write_masks=*/true);
    BuildOptions build;
    build.images_dir = dir_->File("train");
    build.masks_dir = dir_->File("train/masks");
    build.camera_path = dir_->File("train/camera.yaml");
    build.out = dir_->File("object.scm");
    build.sfm.pairs = PairSelection::kSequential;
    RunBuild(build, nullptr);
    model_ = new ObjectModel(ReadModel(build.out));
    std::vector<std::pair<std::string, Rigid3d>> cams;
    for (const ModelCamera& c : model_->cameras)
      cams.emplace_back(c.name, c.cam_from_object);
    alignment_ = new Alignment(AlignModelToTruth(cams, TruthOf(train_scene)));
    distance_ = render.distance;
  }
  static void TearDownTestSuite() {
    delete alignment_;
    delete model_;
    delete dir_;
  }

  static test::TempDir* dir_;
  static ObjectModel* model_;
  static Alignment* alignment_;
  static double distance_;
};

test::TempDir* DetectEndToEnd::dir_ = nullptr;
ObjectModel* DetectEndToEnd::model_ = nullptr;
Alignment* DetectEndToEnd::alignment_ = nullptr;
double DetectEndToEnd::distance_ = 0;

TEST_F(DetectEndToEnd, SyntheticTurntableModelOnTestFrames) {
  const ObjectModel& model = *model_;
  const Alignment& alignment = *alignment_;
  EXPECT_LT(alignment.rms_residual, 0.005 * distance_);

  synth::TestFramesOptions frames;
  frames.num_frames = 40;
  frames.num_negatives = 20;
  frames.occlusions = {0.0, 0.2, 0.4, 0.6};
  frames.min_distance = 350;
  frames.max_distance = 700;
  frames.seed = 5;
  std::vector<cv::Mat> test_images;
  const synth::Scene test_scene = synth::RenderTestFrames(frames, &test_images);

  const Detector detector({model}, DetectorOptions());
  // Frames of the training size keep the model's octaves; twice as wide
  // ones start an octave later (unless the octave is given).
  const int octave = model.feature_options.first_octave;
  EXPECT_EQ(detector.FrameFeatureOptions(640).first_octave, octave);
  EXPECT_EQ(detector.FrameFeatureOptions(1280).first_octave, octave + 1);
  EXPECT_EQ(detector.FrameFeatureOptions(2560).first_octave, octave + 2);
  DetectorOptions fixed;
  fixed.first_octave = octave;
  EXPECT_EQ(Detector({model}, fixed).FrameFeatureOptions(1280).first_octave,
            octave);
  std::vector<FrameResult> results;
  for (size_t i = 0; i < test_images.size(); ++i) {
    const DetectionReport r =
        detector.Detect(test_images[i], test_scene.camera);
    FrameResult fr;
    fr.frame = test_scene.images[i].file;
    if (!r.detections.empty())
      fr.cam_from_object = r.detections[0].cam_from_object;
    results.push_back(fr);
  }
  const Evaluation e =
      Evaluate(TruthOf(test_scene), results, alignment, EvaluationOptions());
  std::fprintf(stderr, "%s",
               EvaluationMarkdown(e, alignment, EvaluationOptions()).c_str());
  ASSERT_FALSE(e.all.rotation_deg.empty());
  EXPECT_EQ(e.false_positives, 0);
  // The detector issue's targets: >= 98% unoccluded and >= 90% at 60%
  // occlusion (measured 10, 10, 10, 9 of 10 on 2026-12-14).
  EXPECT_EQ(e.by_occlusion.at(0.0).correct, 10) << "of 10 unoccluded frames";
  EXPECT_GE(e.by_occlusion.at(0.2).correct, 9) << "of 10 frames 20% occluded";
  EXPECT_GE(e.by_occlusion.at(0.4).correct, 9) << "of 10 frames 40% occluded";
  EXPECT_GE(e.by_occlusion.at(0.6).correct, 9) << "of 10 frames 60% occluded";
  EXPECT_LT(Median(e.all.rotation_deg), 0.5);
  EXPECT_LT(Median(e.all.translation_ratio), 0.005);
}

// Trust at the extremes (issue 18): frames with 80% of the object hidden
// behind an occluder, among clutter and distractors, get right poses or
// none.
TEST_F(DetectEndToEnd, HeavyOcclusionGivesRightPosesOrNone) {
  const Detector detector({*model_}, DetectorOptions());
  synth::TestFramesOptions frames;
  frames.num_frames = 20;
  frames.occlusions = {0.8};
  frames.min_distance = 350;
  frames.max_distance = 700;
  frames.seed = 9;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderTestFrames(frames, &images);
  int right = 0, wrong = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    for (const Detection& d :
         detector.Detect(images[i], scene.camera).detections) {
      const Rigid3d est =
          alignment_->gt_from_model.TransformCamFromSource(d.cam_from_object);
      const Rigid3d& truth = scene.images[i].cam_from_object;
      const bool ok = RotationAngleDeg(est.rotation, truth.rotation) < 5 &&
                      (est.translation - truth.translation).norm() <
                          0.05 * truth.translation.norm();
      (ok ? right : wrong) += 1;
    }
  }
  std::fprintf(stderr, "80%% occluded: %d right, %d wrong of %d frames\n",
               right, wrong, frames.num_frames);
  EXPECT_EQ(wrong, 0);
  // Measured 14 of 20 (2026-12-18).
  EXPECT_GE(right, 10) << "of " << frames.num_frames;
}

// Look-alikes (issue 18): the object's own side-face textures wrapped on
// a 50 mm can, without the object, on a plain background, get no pose.
// Before the surface support check (surface_support.h): 5 poses on 12
// frames at the defaults (22-37 inliers, 1 px mean error, confidence
// 0.66-0.96), 7 at --min-confidence 0, their support 0.20-0.45 (right
// poses 0.66 and above).
TEST_F(DetectEndToEnd, LookAlikesGiveNoPose) {
  const Detector detector({*model_}, DetectorOptions());
  DetectorOptions off;
  off.support.enabled = false;
  const Detector without_support({*model_}, off);
  int unchecked = 0;
  const CameraIntrinsics camera = CameraIntrinsics::Pinhole(640, 480, 600);
  const synth::TexturedMesh object = synth::MakeObject(synth::ObjectSpec());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  int poses = 0;
  const int num_frames = 12;
  for (int f = 0; f < num_frames; ++f) {
    // 50 mm across: the texture stretched by a third around it.
    synth::TexturedMesh can = synth::MakeCylinder(25, 160, 48, 77);
    can.materials[0] = object.materials[f % 4];
    synth::FrameBuffer buffer(camera.width, camera.height);
    buffer.Clear(cv::Vec3f(0.45f, 0.5f, 0.55f));
    // Upright, turned, seen from 10-30 degrees above, its middle in the
    // middle of the frame, 350-550 mm away.
    const Eigen::Quaterniond r = AngleAxisDeg(-110 + 10 * u(rng), {1, 0, 0}) *
                                 AngleAxisDeg(180 * u(rng), {0, 0, 1});
    const Rigid3d cam_from_can(
        r, Eigen::Vector3d(20 * u(rng), 20 * u(rng), 450 + 100 * u(rng)) -
               (r * Eigen::Vector3d(0, 0, 80)));
    synth::RenderMesh(can, cam_from_can, camera, synth::Lighting(), 1, &buffer);
    const cv::Mat frame = synth::FinishImage(buffer, 0.6, 2.0, 1.0, 100 + f);
    poses += static_cast<int>(detector.Detect(frame, camera).detections.size());
    unchecked += static_cast<int>(
        without_support.Detect(frame, camera).detections.size());
  }
  std::fprintf(stderr, "look-alike frames: %d poses of %d (%d unchecked)\n",
               poses, num_frames, unchecked);
  EXPECT_EQ(poses, 0);
  // The frames do fool the rest of verification: the check is what
  // rejects them.
  EXPECT_GE(unchecked, 3);
}

// Two copies of the object in one frame. Test frames centre the object, so
// each of two frames is turned by a pure camera rotation (the homography
// K R K^-1, exact for any scene) to the left and to the right, and the
// right one's object is pasted by its mask into the left one.
// A model the builder gave a lower contrast threshold (weak texture) loads
// together with others: frames are extracted at the lowest threshold. Other
// differences in the feature options are refused.
TEST_F(DetectEndToEnd, ModelsWithDifferentContrastThresholdsLoadTogether) {
  ObjectModel low = *model_;
  low.name = "low";
  low.feature_options.contrast_threshold =
      model_->feature_options.contrast_threshold / 2;
  const Detector both({*model_, low}, DetectorOptions());
  EXPECT_EQ(both.feature_options().contrast_threshold,
            low.feature_options.contrast_threshold);
  ObjectModel other = *model_;
  other.name = "other";
  other.feature_options.first_octave += 1;
  EXPECT_THROW(Detector({*model_, other}, DetectorOptions()),
               std::invalid_argument);
}

TEST_F(DetectEndToEnd, FindsTwoInstancesInOneFrame) {
  synth::TestFramesOptions frames;
  frames.num_frames = 12;
  frames.max_distractors = 0;
  frames.min_distance = 600;
  frames.max_distance = 750;
  frames.seed = 17;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderTestFrames(frames, &images);
  const CameraIntrinsics& cam = scene.camera;
  auto to_mat = [](const Eigen::Matrix3d& m) {
    cv::Mat out(3, 3, CV_64F);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) out.at<double>(i, j) = m(i, j);
    return out;
  };
  const cv::Mat k = to_mat(cam.K());
  auto turn = [&](const cv::Mat& image, double yaw_deg, int interpolation,
                  Rigid3d* cam_from_object) {
    const Eigen::Matrix3d r =
        AngleAxisDeg(yaw_deg, {0, 1, 0}).toRotationMatrix();
    const cv::Mat h = k * to_mat(r) * k.inv();
    cv::Mat out;
    cv::warpPerspective(image, out, h, image.size(), interpolation);
    *cam_from_object = Rigid3d(r, Eigen::Vector3d::Zero()) * *cam_from_object;
    return out;
  };
  DetectorOptions one, two;
  two.max_instances = 2;
  const Detector single({*model_}, one), multi({*model_}, two);
  int pairs = 0, both_found = 0, wrong = 0, single_count = 0;
  for (size_t a = 0; a + 1 < images.size(); a += 2, ++pairs) {
    const size_t b = a + 1;
    std::vector<Rigid3d> truth = {scene.images[a].cam_from_object,
                                  scene.images[b].cam_from_object};
    cv::Mat composite = turn(images[a], -13, cv::INTER_LINEAR, &truth[0]);
    Rigid3d unused = truth[1];
    const cv::Mat right = turn(images[b], 13, cv::INTER_LINEAR, &truth[1]);
    cv::Mat mask =
        turn(scene.images[b].object_mask, 13, cv::INTER_NEAREST, &unused);
    cv::dilate(mask, mask, cv::Mat::ones(5, 5, CV_8U));
    right.copyTo(composite, mask);
    const DetectionReport r = multi.Detect(composite, cam);
    std::vector<bool> found(2, false);
    for (const Detection& d : r.detections) {
      const Rigid3d est =
          alignment_->gt_from_model.TransformCamFromSource(d.cam_from_object);
      bool matched = false;
      for (int t = 0; t < 2; ++t) {
        const double rot = RotationAngleDeg(est.rotation, truth[t].rotation);
        const double trans = (est.translation - truth[t].translation).norm() /
                             truth[t].translation.norm();
        if (rot < 5 && trans < 0.05 && !found[t]) found[t] = matched = true;
      }
      wrong += !matched;
    }
    both_found += found[0] && found[1];
    single_count +=
        static_cast<int>(single.Detect(composite, cam).detections.size());
  }
  std::fprintf(stderr,
               "two-copy frames: %d, both found in %d, wrong detections %d, "
               "single-instance detections %d\n",
               pairs, both_found, wrong, single_count);
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(both_found, pairs - 1) << "of " << pairs << " two-copy frames";
  EXPECT_EQ(single_count, pairs) << "max_instances 1: one per frame";
}

// One or two copies a frame, with room for three instances: each copy is
// reported once. A second detection of a copy from its matches outside the
// first inliers' box (a repeat) was seen on evaluate.sh's two-model frames
// (frame 12: 164 and 80 inliers, the same pose); these frames did not
// produce one before the check in DetectModel either, so this guards the
// behaviour rather than reproducing that frame.
TEST_F(DetectEndToEnd, OneCopyIsOneInstance) {
  // One or two copies side by side, in clutter (as evaluate.sh's
  // several-objects frames, where a repeat was reported).
  synth::MultiFramesOptions frames;
  synth::ObjectSpec object;
  object.id = 1;
  object.name = "box";
  frames.objects = {object};
  frames.num_frames = 30;
  frames.max_instances = 2;
  frames.seed = 6;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderMultiFrames(frames, &images);
  DetectorOptions options;
  options.max_instances = 3;
  options.coarse_first = DetectorOptions::CoarseFirst::kOff;
  const Detector detector({*model_}, options);
  const double half_size =
      0.5 * (model_->bbox_max - model_->bbox_min).cast<double>().norm();
  int detections = 0, copies = 0, repeats = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    copies += static_cast<int>(scene.images[i].instances.size());
    const DetectionReport r = detector.Detect(images[i], scene.camera);
    detections += static_cast<int>(r.detections.size());
    for (size_t a = 0; a < r.detections.size(); ++a)
      for (size_t b = a + 1; b < r.detections.size(); ++b)
        repeats += (r.detections[a].cam_from_object.translation -
                    r.detections[b].cam_from_object.translation)
                       .norm() < half_size;
  }
  std::fprintf(stderr, "frames %zu, copies %d, detections %d, repeats %d\n",
               images.size(), copies, detections, repeats);
  EXPECT_GE(detections, copies * 3 / 4);
  EXPECT_EQ(repeats, 0);
}

// A turntable sequence for the tracking tests: 72 steps of 5 degrees at 40
// degrees elevation.
synth::Scene RenderSequence(std::vector<cv::Mat>* images) {
  synth::TurntableOptions render;
  render.num_views = 72;
  render.elevations_deg = {40};
  render.seed = 7;
  return synth::RenderTurntable(render, images);
}

// Tracking through a sequence (the object turning 5 degrees per frame), with
// one frame where the object is gone: tracking finds the object near the
// previous pose, reports the empty frame as absent, and detects it again.
TEST_F(DetectEndToEnd, TracksThroughASequence) {
  std::vector<cv::Mat> images;
  const synth::Scene scene = RenderSequence(&images);
  const Detector detector({*model_}, DetectorOptions());
  std::vector<Detection> previous;
  int correct = 0, tracked = 0, frames = 0;
  const int gap = 10;
  for (int i = 0; i < 24; ++i) {
    if (i == gap) {
      const cv::Mat empty(images[i].size(), CV_8UC3, cv::Scalar(90, 90, 90));
      const DetectionReport r = detector.Track(empty, scene.camera, previous);
      EXPECT_TRUE(r.detections.empty()) << "object-free frame " << i;
      previous = r.detections;
      continue;
    }
    ++frames;
    const DetectionReport r = detector.Track(images[i], scene.camera, previous);
    previous = r.detections;
    if (r.detections.empty()) continue;
    const Detection& d = r.detections[0];
    tracked += d.tracked;
    const Rigid3d est =
        alignment_->gt_from_model.TransformCamFromSource(d.cam_from_object);
    const Rigid3d& truth = scene.images[i].cam_from_object;
    correct += RotationAngleDeg(est.rotation, truth.rotation) < 5 &&
               (est.translation - truth.translation).norm() <
                   0.05 * truth.translation.norm();
  }
  std::fprintf(stderr, "tracking: %d/%d correct, %d tracked\n", correct, frames,
               tracked);
  EXPECT_EQ(correct, frames);
  // Frames 0 and gap + 1 start from nothing; every other one is tracked.
  EXPECT_GE(tracked, frames - 2);
}

// Tracking by optical flow (SequenceTracker) through the same kind of
// sequence: most frames are answered by flow alone, every pose stays right,
// the object-free frame is absent, and the object is found again after it.
TEST_F(DetectEndToEnd, TracksBySequenceTrackerWithOpticalFlow) {
  std::vector<cv::Mat> images;
  const synth::Scene scene = RenderSequence(&images);
  const Detector detector({*model_}, DetectorOptions());
  FlowTrackingOptions flow_options;
  flow_options.refresh_every = 6;
  SequenceTracker tracker(detector, flow_options);
  int correct = 0, by_flow = 0, frames = 0;
  const int gap = 14;
  double worst_rot = 0;
  for (int i = 0; i < 30; ++i) {
    if (i == gap) {
      const cv::Mat empty(images[i].size(), CV_8UC3, cv::Scalar(90, 90, 90));
      EXPECT_TRUE(tracker.Next(empty, scene.camera).detections.empty())
          << "object-free frame " << i;
      continue;
    }
    ++frames;
    const DetectionReport r = tracker.Next(images[i], scene.camera);
    if (r.detections.empty()) continue;
    const Detection& d = r.detections[0];
    by_flow += d.flow;
    if (d.flow) {
      EXPECT_TRUE(r.timing_ms.count("flow")) << i;
      EXPECT_EQ(d.inlier_pixels.size(), d.inlier_views.size());
      EXPECT_EQ(static_cast<int>(d.inlier_views.size()), d.num_inliers);
    }
    const Rigid3d est =
        alignment_->gt_from_model.TransformCamFromSource(d.cam_from_object);
    const Rigid3d& truth = scene.images[i].cam_from_object;
    const double rot = RotationAngleDeg(est.rotation, truth.rotation);
    worst_rot = std::max(worst_rot, rot);
    correct += rot < 5 && (est.translation - truth.translation).norm() <
                              0.05 * truth.translation.norm();
  }
  std::fprintf(stderr,
               "flow tracking: %d/%d correct, %d by flow (%d by SIFT), worst "
               "rotation %.2f deg\n",
               correct, frames, by_flow, tracker.detector_frames(), worst_rot);
  EXPECT_EQ(correct, frames);
  // Of 29 frames with the object, refreshes every 6 frames and two starts
  // (frame 0, after the gap) leave at least 20 to flow.
  EXPECT_GE(by_flow, 20);
  EXPECT_EQ(by_flow, tracker.flow_frames());
}

// A sequence that jumps (the object turning 5 degrees a frame, then 65
// degrees at once) and loses the object for a frame: the tracker answers
// the jump and the return by full detection, and no reported pose is off by
// more than 5 degrees (tracking never reports a weak local fit).
TEST_F(DetectEndToEnd, TrackingFallsBackToFullDetectionOnAJump) {
  std::vector<cv::Mat> images;
  const synth::Scene scene = RenderSequence(&images);
  const Detector detector({*model_}, DetectorOptions());
  SequenceTracker tracker(detector, FlowTrackingOptions());
  const std::vector<int> order = {0, 1, 2, 3, 4, 5, 18, 19, 20, -1, 21, 22};
  int reported = 0;
  double worst_rot = 0;
  for (size_t f = 0; f < order.size(); ++f) {
    const int i = order[f];
    if (i < 0) {
      const cv::Mat empty(images[0].size(), CV_8UC3, cv::Scalar(90, 90, 90));
      EXPECT_TRUE(tracker.Next(empty, scene.camera).detections.empty());
      continue;
    }
    const DetectionReport r = tracker.Next(images[i], scene.camera);
    if (f == 6) {
      // The jump: the prediction is 65 degrees off; a full detection.
      EXPECT_TRUE(r.timing_ms.count("fallback")) << "frame " << i;
    }
    if (r.detections.empty()) continue;
    ++reported;
    const Rigid3d est = alignment_->gt_from_model.TransformCamFromSource(
        r.detections[0].cam_from_object);
    const Rigid3d& truth = scene.images[i].cam_from_object;
    const double rot = RotationAngleDeg(est.rotation, truth.rotation);
    worst_rot = std::max(worst_rot, rot);
    EXPECT_LT(rot, 5) << "frame " << i;
    EXPECT_LT((est.translation - truth.translation).norm(),
              0.05 * truth.translation.norm())
        << "frame " << i;
  }
  std::fprintf(stderr, "jump sequence: %d of 11 reported, worst %.2f deg\n",
               reported, worst_rot);
  EXPECT_GE(reported, 10);
}

}  // namespace
}  // namespace scm
