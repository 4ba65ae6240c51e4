find_package(PkgConfig REQUIRED)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET sqlite3)

add_library(scm_builder
  affine_views.cc
  board_frame.cc
  build.cc
  catalog_build.cc
  colmap_database.cc
  colmap_model.cc
  colmap_runner.cc
  depth_scale.cc
  surface_fusion.cc
  exif.cc
  feature_matching.cc
  image_retrieval.cc
  image_set.cc
  object_frame.cc
  object_region.cc
  ply_export.cc
  self_detection.cc
  sfm.cc
  sfm_stages.cc
  stage_manifest.cc
  static_background.cc
  tracks.cc
  video_frames.cc
)
target_link_libraries(scm_builder
  PUBLIC scm_common scm_board opencv_core
  PRIVATE PkgConfig::SQLITE3 opencv_imgproc opencv_imgcodecs opencv_videoio
          opencv_video)

add_executable(scm-build build_main.cc)
target_link_libraries(scm-build PRIVATE scm_builder scm_cli)

add_executable(scm-calibration calibration_main.cc)
target_link_libraries(scm-calibration PRIVATE scm_builder scm_cli)

scm_add_test(scm_builder_image_set_test SOURCES image_set_test.cc
             LIBS scm_builder opencv_imgcodecs)
scm_add_test(scm_builder_colmap_database_test SOURCES colmap_database_test.cc
             LIBS scm_builder scm_synth)
scm_add_test(scm_builder_colmap_runner_test SOURCES colmap_runner_test.cc
             LIBS scm_builder)
scm_add_test(scm_builder_sfm_test SLOW SOURCES sfm_test.cc LIBS scm_builder scm_synth)
scm_add_test(scm_builder_sfm_stages_test SOURCES sfm_stages_test.cc
             LIBS scm_builder opencv_imgcodecs opencv_imgproc)
scm_add_test(scm_builder_build_test SLOW SOURCES build_test.cc
             LIBS scm_builder scm_eval scm_synth opencv_imgcodecs)
scm_add_test(scm_builder_tracks_test SOURCES tracks_test.cc LIBS scm_builder)
scm_add_test(scm_builder_affine_views_test SOURCES affine_views_test.cc
             LIBS scm_builder opencv_imgproc)
scm_add_test(scm_builder_self_detection_test SOURCES self_detection_test.cc
  LIBS scm_builder)
scm_add_test(scm_builder_object_region_test SOURCES object_region_test.cc LIBS scm_builder)
scm_add_test(scm_builder_object_frame_test SOURCES object_frame_test.cc LIBS scm_builder)
scm_add_test(scm_builder_build_real_data_test SLOW SOURCES build_real_data_test.cc
             LIBS scm_builder)
scm_add_test(scm_builder_static_background_test SOURCES static_background_test.cc
             LIBS scm_builder scm_synth opencv_imgproc)
scm_add_test(scm_builder_video_frames_test SOURCES video_frames_test.cc
             LIBS scm_builder scm_synth opencv_imgproc opencv_videoio)
scm_add_test(scm_builder_feature_matching_test SOURCES feature_matching_test.cc
             LIBS scm_builder scm_synth)
scm_add_test(scm_builder_colmap_model_test SOURCES colmap_model_test.cc LIBS scm_builder)
scm_add_test(scm_builder_exif_test SOURCES exif_test.cc LIBS scm_builder opencv_imgcodecs)
scm_add_test(scm_builder_ply_export_test SOURCES ply_export_test.cc LIBS scm_builder)
scm_add_test(scm_builder_stage_manifest_test SOURCES stage_manifest_test.cc
             LIBS scm_builder)
scm_add_test(scm_builder_image_retrieval_test SOURCES image_retrieval_test.cc
             LIBS scm_builder scm_synth opencv_imgproc)
scm_add_test(scm_builder_board_frame_test SOURCES board_frame_test.cc
             LIBS scm_builder)
scm_add_test(scm_builder_surface_fusion_test SOURCES surface_fusion_test.cc
             LIBS scm_builder scm_synth)
