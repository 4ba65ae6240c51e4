#include "builder/build.h"
#include "builder/colmap_runner.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/file_util.h"
#include "common/model.h"
#include "eval/evaluate.h"
#include "tests/synth/depth_sensor.h"
#include "tests/synth/scene.h"
#include "tests/test_util.h"

namespace scm {
namespace {

// The model's training cameras aligned to the ground truth (scm-eval's
// alignment): the fit, and the median camera rotation error in degrees.
std::pair<Sim3d, double> AlignToTruth(const ObjectModel& model,
                                      const synth::Scene& scene) {
  std::vector<FrameTruth> truth;
  std::map<std::string, Rigid3d> by_name;
  for (const auto& t : scene.images) {
    truth.push_back({t.file, true, t.cam_from_object, 0, 0});
    by_name[t.file] = t.cam_from_object;
  }
  std::vector<std::pair<std::string, Rigid3d>> cams;
  for (const ModelCamera& c : model.cameras)
    cams.emplace_back(c.name, c.cam_from_object);
  const Sim3d gt_from_model = AlignModelToTruth(cams, truth).gt_from_model;
  std::vector<double> errors;
  for (const ModelCamera& c : model.cameras) {
    const Rigid3d aligned =
        gt_from_model.TransformCamFromSource(c.cam_from_object);
    errors.push_back(
        RotationAngleDeg(aligned.rotation, by_name.at(c.name).rotation));
  }
  std::sort(errors.begin(), errors.end());
  return {gt_from_model, errors[errors.size() / 2]};
}

TEST(RunBuild, SyntheticTurntableEndToEnd) {
  test::TempDir dir;
  synth::TurntableOptions render;
  render.num_views = 36;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderTurntable(render, &images);
  synth::WriteScene(dir.File("images"), scene, images, /*write_masks=*/true);

  BuildOptions options;
  options.images_dir = dir.File("images");
  options.masks_dir = dir.File("images/masks");
  options.camera_path = dir.File("images/camera.yaml");
  options.out = dir.File("object.scm");
  options.ply_path = dir.File("object.ply");
  options.sfm.features.max_num_features = 2000;
  options.sfm.pairs = PairSelection::kSequential;
  std::vector<std::string> progress;
  const BuildReport report =
      RunBuild(options, [&](const std::string& s) { progress.push_back(s); });
  EXPECT_GE(report.num_registered, 35);
  EXPECT_GT(report.num_points, 800);
  EXPECT_LT(report.mean_reproj_error_px, 1.0);
  EXPECT_GE(report.mean_track_length, 3.0);
  EXPECT_EQ(report.up_source, "ring");
  EXPECT_GE(progress.size(), 6u);

  const ObjectModel model = ReadModel(options.out);
  // Named by the folder above "images".
  EXPECT_EQ(model.name, std::filesystem::path(dir.path()).filename().string());
  EXPECT_EQ(model.cameras.size(), static_cast<size_t>(report.num_registered));
  EXPECT_EQ(model.feature_options, options.sfm.features);
  for (const PointStats& s : model.stats) EXPECT_GE(s.track_length, 3u);
  // The default descriptor code, and the filter recorded in the model.
  EXPECT_EQ(DescriptorCodeName(model), "opq16");
  EXPECT_EQ(model.format_version, 4u);
  EXPECT_EQ(model.source.value("min_photos_found", -1), 3);
  EXPECT_EQ(model.source.value("points_dropped_unfound", -1),
            report.num_dropped_unfound);

  const auto [gt_from_model_value, median_rotation_deg] =
      AlignToTruth(model, scene);
  const Sim3d* gt_from_model = &gt_from_model_value;
  EXPECT_LT(median_rotation_deg, 0.5) << "median camera rotation error (deg)";
  std::cerr << "synthetic turntable with masks: " << report.num_registered
            << "/36 registered, median camera rotation error "
            << median_rotation_deg << " deg\n";
  std::vector<Eigen::Vector3d> model_centres, gt_centres;
  for (const ModelCamera& c : model.cameras) {
    model_centres.push_back(c.cam_from_object.SourceCentreOfTarget());
    for (const auto& t : scene.images)
      if (t.file == c.name)
        gt_centres.push_back(t.cam_from_object.SourceCentreOfTarget());
  }
  EXPECT_LT(AlignmentRmsError(*gt_from_model, model_centres, gt_centres),
            0.01 * render.distance);
  // The model's z axis is the turntable axis: the alignment's rotation maps
  // model z onto ground-truth z (within a degree).
  const Eigen::Vector3d z = gt_from_model->rotation * Eigen::Vector3d::UnitZ();
  EXPECT_GT(z.z(), std::cos(M_PI / 180));
  // The model points lie on the box (within 3% of its size).
  int on_box = 0;
  for (const auto& p : model.points) {
    const Eigen::Vector3d q = *gt_from_model * p.cast<double>();
    const Eigen::Vector3d half(60, 45, 80);
    const Eigen::Vector3d d = (q - Eigen::Vector3d(0, 0, 80)).cwiseAbs() - half;
    if (d.maxCoeff() < 5 && d.maxCoeff() > -5) ++on_box;
  }
  EXPECT_GT(on_box, static_cast<int>(model.points.size() * 0.95));
  // The PLY export has a vertex per point.
  const std::string ply = ReadFileBytes(options.ply_path);
  EXPECT_NE(ply.find("element vertex " + std::to_string(model.points.size())),
            std::string::npos);

  // An existing model is never overwritten without --force.
  const std::string before = ReadFileBytes(options.out);
  EXPECT_THROW(RunBuild(options, nullptr), std::runtime_error);
  EXPECT_EQ(ReadFileBytes(options.out), before);

  // Metric scale without a board (the workspace's stages are reused): the
  // box's height, and the camera's distance from the turntable axis.
  options.force = true;
  const auto scale_error = [&](const char* what) {
    const ObjectModel m = ReadModel(options.out);
    EXPECT_EQ(m.units, "mm") << what;
    std::vector<Eigen::Vector3d> mc, gc;
    for (const ModelCamera& c : m.cameras) {
      for (const auto& t : scene.images) {
        if (t.file != c.name) continue;
        mc.push_back(c.cam_from_object.SourceCentreOfTarget());
        gc.push_back(t.cam_from_object.SourceCentreOfTarget());
      }
    }
    const double error =
        std::abs(EstimateSim3dUmeyama(mc, gc, true)->scale - 1.0);
    std::cerr << what << ": scale error " << 100 * error << "%\n";
    return error;
  };
  options.frame.object_size = 160;  // The box's height, its longest side.
  RunBuild(options, nullptr);
  EXPECT_LT(scale_error("--object-size 160"), 0.015);
  options.frame.object_size.reset();
  options.frame.ring_radius =
      render.distance * std::cos(render.elevations_deg[0] * M_PI / 180);
  RunBuild(options, nullptr);
  EXPECT_LT(scale_error("--ring-radius"), 0.005);

  // The self-detection filter (points found in fewer than 3 photos) only
  // removes points, and the report counts them: without it the same
  // reconstruction gives the first build's points plus the dropped ones.
  options.frame.ring_radius.reset();
  options.self_detection.min_photos = 0;
  const BuildReport unfiltered = RunBuild(options, nullptr);
  EXPECT_EQ(unfiltered.num_dropped_unfound, 0);
  EXPECT_EQ(ReadModel(options.out).source.value("min_photos_found", -1), 0);
  EXPECT_GT(report.num_dropped_unfound, 0);
  EXPECT_EQ(unfiltered.num_points,
            report.num_points + report.num_dropped_unfound);
  EXPECT_GT(report.num_points, unfiltered.num_points / 2);

  // Affine views (the same reconstruction): the same points, more
  // descriptors, each a view from a registered camera, and the model says
  // how it was made.
  options.affine_views = true;
  const BuildReport affine = RunBuild(options, nullptr);
  ASSERT_TRUE(affine.affine.has_value());
  EXPECT_EQ(affine.affine->num_photos, unfiltered.num_registered);
  EXPECT_EQ(affine.num_points, unfiltered.num_points);
  EXPECT_GT(affine.affine->num_representatives, unfiltered.num_points / 2);
  EXPECT_EQ(affine.num_views,
            unfiltered.num_views + affine.affine->num_representatives);
  const ObjectModel oblique = ReadModel(options.out);
  EXPECT_EQ(oblique.views.size(), static_cast<size_t>(affine.num_views));
  ASSERT_TRUE(oblique.source.contains("affine_views"));
  EXPECT_EQ(oblique.source["affine_views"].value("representatives", -1),
            affine.affine->num_representatives);
  EXPECT_EQ(oblique.source["affine_views"]["tilts"].size(),
            options.affine.tilts.size());
}

// RGB-D training photos (issue 24): the depth frames give the model its
// metric scale, within 0.5%, without a board.
TEST(RunBuild, MetricScaleFromTrainingDepth) {
  test::TempDir dir;
  synth::TurntableOptions render;
  render.num_views = 24;
  std::vector<cv::Mat> images, depths;
  const synth::Scene scene = synth::RenderTurntable(render, &images, &depths);
  synth::WriteScene(dir.File("images"), scene, images, /*write_masks=*/true);
  std::filesystem::create_directories(dir.File("depth"));
  synth::DepthSensorOptions sensor;  // Kinect-like, 0.1 mm units.
  for (size_t i = 0; i < images.size(); ++i) {
    cv::Mat gray;
    cv::cvtColor(images[i], gray, cv::COLOR_BGR2GRAY);
    sensor.seed = 7 + static_cast<uint32_t>(i);
    ASSERT_TRUE(
        cv::imwrite(dir.File("depth/" + scene.images[i].file),
                    synth::SimulateDepthSensor(depths[i], gray, sensor)));
  }
  BuildOptions options;
  options.images_dir = dir.File("images");
  options.masks_dir = dir.File("images/masks");
  options.camera_path = dir.File("images/camera.yaml");
  options.out = dir.File("object.scm");
  options.sfm.features.max_num_features = 2000;
  options.sfm.pairs = PairSelection::kSequential;
  options.depth_dir = dir.File("depth");
  options.depth_scale = sensor.depth_scale_mm;
  std::vector<std::string> progress;
  const BuildReport report =
      RunBuild(options, [&](const std::string& s) { progress.push_back(s); });
  ASSERT_TRUE(report.depth_scale.has_value());
  EXPECT_GT(report.depth_scale->num_observations, 1000);
  EXPECT_EQ(report.depth_scale->num_images, report.num_registered);
  EXPECT_EQ(report.units, "mm");
  const ObjectModel model = ReadModel(options.out);
  EXPECT_EQ(model.units, "mm");
  ASSERT_TRUE(model.source.contains("depth"));
  // The truth is in millimetres: a metric model needs no scale to align.
  const double scale = AlignToTruth(model, scene).first.scale;
  std::cerr << "scale from depth: error " << 100 * std::abs(scale - 1) << "% ("
            << report.depth_scale->num_observations << " observations, spread "
            << 100 * report.depth_scale->spread << "%)\n";
  EXPECT_LT(std::abs(scale - 1), 0.005);
  // Depth frames for none of the photos: refused, naming the folder.
  std::filesystem::remove_all(dir.File("depth"));
  std::filesystem::create_directories(dir.File("depth"));
  options.force = true;
  try {
    RunBuild(options, nullptr);
    FAIL() << "a build without depth frames was given a scale";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(dir.File("depth")), std::string::npos)
        << e.what();
  }
}

// The case that breaks naive structure-from-motion: a fixed camera in a
// textured room and no masks. Static-background suppression must keep COLMAP
// from reconstructing the room.
TEST(RunBuild, SyntheticTurntableStaticRoomWithoutMasks) {
  test::TempDir dir;
  synth::TurntableOptions render;
  render.num_views = 36;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderTurntable(render, &images);
  synth::WriteScene(dir.File("images"), scene, images, /*write_masks=*/false);
  BuildOptions options;
  options.images_dir = dir.File("images");
  options.camera_path = dir.File("images/camera.yaml");
  options.out = dir.File("object.scm");
  options.sfm.features.max_num_features = 2500;
  options.sfm.pairs = PairSelection::kSequential;
  std::vector<std::string> progress;
  const BuildReport report =
      RunBuild(options, [&](const std::string& s) { progress.push_back(s); });
  EXPECT_GE(report.num_registered, 35);
  bool reported = false;
  for (const auto& line : progress)
    reported = reported || line.find("dropped") != std::string::npos;
  EXPECT_TRUE(reported) << "the number of dropped static features is reported";
  const auto [gt_from_model, median_rotation_deg] =
      AlignToTruth(ReadModel(options.out), scene);
  EXPECT_LT(median_rotation_deg, 0.5) << "median camera rotation error (deg)";
}

// The fraction of a model's points inside the object's box (grown by 5 mm)
// once aligned to the scene's truth (the object stands on its base centre).
double FractionOnObject(const ObjectModel& model, const synth::Scene& scene,
                        const Eigen::Vector3d& dimensions) {
  const Sim3d gt_from_model = AlignToTruth(model, scene).first;
  int inside = 0;
  for (const Eigen::Vector3f& p : model.points) {
    const Eigen::Vector3d q = gt_from_model * p.cast<double>();
    inside += std::abs(q.x()) <= dimensions.x() / 2 + 5 &&
              std::abs(q.y()) <= dimensions.y() / 2 + 5 && q.z() >= -5 &&
              q.z() <= dimensions.z() + 5;
  }
  return model.points.empty() ? 0 : double(inside) / model.points.size();
}

// A walk-around of a box on a textured table, without masks: the table's
// points are most of the reconstruction; dropping the support plane (the
// default) leaves the box alone, and so does a rectangle drawn around the
// box on one photo.
TEST(RunBuild, WalkAroundWithoutMasksLeavesTheObjectAlone) {
  test::TempDir dir;
  synth::WalkaroundOptions render;
  render.num_views = 18;
  render.elevations_deg = {25, 45};
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderWalkaround(render, &images);
  synth::WriteScene(dir.File("images"), scene, images, /*write_masks=*/false);
  BuildOptions options;
  options.images_dir = dir.File("images");
  options.camera_path = dir.File("images/camera.yaml");
  options.workspace = dir.File("ws");
  options.out = dir.File("default.scm");
  options.sfm.features.max_num_features = 2000;
  const BuildReport by_default = RunBuild(options, nullptr);
  const ObjectModel default_model = ReadModel(options.out);
  const double on_box =
      FractionOnObject(default_model, scene, render.object.dimensions);
  EXPECT_GT(by_default.num_on_support_plane, 0);
  EXPECT_EQ(default_model.source.at("support_plane_dropped"),
            by_default.num_on_support_plane);
  options.remove_support_plane = false;
  options.out = dir.File("whole.scm");
  RunBuild(options, nullptr);
  const double whole =
      FractionOnObject(ReadModel(options.out), scene, render.object.dimensions);
  options.remove_support_plane = true;
  // The box's corners in the first photo, framed.
  const synth::ImageTruth& first = scene.images.front();
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  const Eigen::Vector3d d = render.object.dimensions;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d corner((c & 1 ? 0.5 : -0.5) * d.x(),
                                 (c & 2 ? 0.5 : -0.5) * d.y(),
                                 c & 4 ? d.z() : 0);
    const Eigen::Vector2d px =
        scene.camera.Project(first.cam_from_object * corner);
    x0 = std::min(x0, px.x()), y0 = std::min(y0, px.y());
    x1 = std::max(x1, px.x()), y1 = std::max(y1, px.y());
  }
  options.object_rect =
      ObjectRect{std::filesystem::path(first.file).filename().string(), x0, y0,
                 x1 - x0, y1 - y0};
  options.out = dir.File("rect.scm");
  std::vector<std::string> progress;
  const BuildReport report =
      RunBuild(options, [&](const std::string& s) { progress.push_back(s); });
  const ObjectModel model = ReadModel(options.out);
  const double rect = FractionOnObject(model, scene, d);
  std::cerr << "points on the box: " << 100 * on_box << "% of "
            << default_model.points.size() << " by default, " << 100 * whole
            << "% of " << ReadModel(dir.File("whole.scm")).points.size()
            << " with the table kept, " << 100 * rect << "% of "
            << model.points.size() << " with the rectangle\n";
  EXPECT_GE(on_box, 0.95);
  EXPECT_LT(whole, 0.5);
  EXPECT_GE(rect, 0.95);
  EXPECT_GT(report.num_outside_object_rect, 0);
  EXPECT_TRUE(std::any_of(progress.begin(), progress.end(), [](auto& l) {
    return l.find("object region:") != std::string::npos;
  }));
  EXPECT_EQ(model.source.at("object_rect").at("image"),
            options.object_rect->image);
}

// A workspace made entirely by COLMAP (its own SIFT, matcher and mapper)
// becomes a model whose descriptors are recorded as COLMAP SIFT.
TEST(RunBuild, FromColmapWorkspace) {
  test::TempDir dir;
  synth::TurntableOptions render;
  render.num_views = 36;
  render.textured_background = false;
  std::vector<cv::Mat> images;
  const synth::Scene scene = synth::RenderTurntable(render, &images);
  synth::WriteScene(dir.File("images"), scene, images, /*write_masks=*/false);
  const std::string ws = dir.File("colmap_ws");
  std::filesystem::create_directories(ws + "/sparse");
  const ColmapRunner colmap;
  const std::string log = ws + "/log.txt";
  colmap.Run(
      "feature_extractor",
      {"--database_path", ws + "/database.db", "--image_path",
       dir.File("images"), "--ImageReader.single_camera", "1",
       "--ImageReader.camera_model", "PINHOLE", "--ImageReader.camera_params",
       "600,600,320,240", "--SiftExtraction.use_gpu", "0",
       "--SiftExtraction.max_num_features", "1500"},
      log);
  colmap.Run("sequential_matcher",
             {"--database_path", ws + "/database.db", "--SiftMatching.use_gpu",
              "0", "--SequentialMatching.overlap", "5",
              "--SequentialMatching.loop_detection", "0"},
             log);
  colmap.Run("mapper",
             {"--database_path", ws + "/database.db", "--image_path",
              dir.File("images"), "--output_path", ws + "/sparse",
              "--Mapper.ba_refine_focal_length", "0",
              "--Mapper.ba_refine_principal_point", "0",
              "--Mapper.ba_refine_extra_params", "0"},
             log);

  BuildOptions options;
  options.from_colmap = ws;
  options.out = dir.File("object.scm");
  const BuildReport report = RunBuild(options, nullptr);
  EXPECT_GE(report.num_registered, 30);
  const ObjectModel model = ReadModel(options.out);
  EXPECT_EQ(model.descriptor_kind, DescriptorKind::kColmapSiftU8);
  EXPECT_EQ(model.name, "colmap_ws");
  EXPECT_GT(model.points.size(), 300u);
  const auto [gt_from_model, median_rotation_deg] = AlignToTruth(model, scene);
  EXPECT_LT(median_rotation_deg, 0.5);
  // COLMAP's descriptors are L1-root normalized and x512 like ours: rows
  // have unit norm after dividing by 512.
  const double norm = model.descriptors.row(0).cast<double>().norm() / 512.0;
  EXPECT_NEAR(norm, 1.0, 0.05);

  options.from_colmap = dir.File("images");  // Not a workspace.
  options.force = true;
  EXPECT_THROW(RunBuild(options, nullptr), std::runtime_error);
}

TEST(RunBuild, BadInput) {
  test::TempDir dir;
  BuildOptions options;
  options.images_dir = dir.File("none");
  options.out = dir.File("x.scm");
  EXPECT_THROW(RunBuild(options, nullptr), std::runtime_error);
  std::filesystem::create_directory(dir.File("empty"));
  options.images_dir = dir.File("empty");
  try {
    RunBuild(options, nullptr);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no readable images"),
              std::string::npos)
        << e.what();
  }
  options.out = dir.File("no/such/dir/x.scm");
  EXPECT_THROW(RunBuild(options, nullptr), std::runtime_error);
  EXPECT_FALSE(FileExists(dir.File("x.scm")));
}

TEST(ModelName, TheFolderOrTheOneAboveAGenericName) {
  BuildOptions o;
  o.images_dir = "data/squirrel/images";
  EXPECT_EQ(ModelName(o), "squirrel");
  o.images_dir = "data/squirrel/Photos/";
  EXPECT_EQ(ModelName(o), "squirrel");
  o.images_dir = "data/mug_photos";
  EXPECT_EQ(ModelName(o), "mug_photos");
  o.images_dir = "images";  // Nothing above it.
  EXPECT_EQ(ModelName(o), "images");
  o.images_dir = "./images/";
  EXPECT_EQ(ModelName(o), "images");
  o.name = "mug";
  EXPECT_EQ(ModelName(o), "mug");
  o = BuildOptions();
  o.from_colmap = "/work/kermit_ws";
  EXPECT_EQ(ModelName(o), "kermit_ws");
  o = BuildOptions();
  EXPECT_EQ(ModelName(o), "object");
}

TEST(BuildOptions, ExactlyOneSourceOfPhotos) {
  BuildOptions options;
  options.out = "x.scm";
  options.video_path = "walkaround.mp4";  // The README's --video command.
  EXPECT_NO_THROW(options.Check());
  options.images_dir = "photos";
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.video_path.clear();
  EXPECT_NO_THROW(options.Check());
  options.from_colmap = "workspace";
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.images_dir.clear();
  EXPECT_NO_THROW(options.Check());
  options.from_colmap.clear();
  try {
    options.Check();
    FAIL() << "no source of photos was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--video"), std::string::npos);
  }
}

TEST(BuildOptions, DepthIsTheOneScale) {
  BuildOptions options;
  options.out = "x.scm";
  options.images_dir = "photos";
  options.depth_dir = "depth";
  EXPECT_NO_THROW(options.Check());
  options.frame.object_size = 160;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.frame.object_size.reset();
  options.board_path = "board.yaml";
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.board_path.clear();
  options.depth_scale = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.depth_scale = 1;
  options.images_dir.clear();
  options.video_path = "clip.mp4";
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

TEST(BuildOptions, AffineViewsNeedThePhotos) {
  BuildOptions options;
  options.out = "x.scm";
  options.from_colmap = "workspace";
  options.affine_views = true;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.from_colmap.clear();
  options.images_dir = "photos";
  EXPECT_NO_THROW(options.Check());
  options.affine.tilts = {1.0};  // No tilt at all.
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace scm
