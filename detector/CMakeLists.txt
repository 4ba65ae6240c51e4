add_library(scm_detector
  confidence.cc
  depth.cc
  descriptor_index.cc
  detection_stream.cc
  detector.cc
  flow_tracker.cc
  frame_source.cc
  gating.cc
  guided_matching.cc
  hess_check.cc
  live_window.cc
  p3p.cc
  pose.cc
  pose_refine.cc
  posit.cc
  ransac.cc
  sinks.cc
  smoothing.cc
  stereo.cc
  surface_support.cc
)
target_link_libraries(scm_detector PUBLIC scm_common opencv_core
                      PRIVATE Ceres::ceres opencv_videoio opencv_video opencv_calib3d opencv_imgproc opencv_imgcodecs
                              opencv_highgui)

add_executable(scm-detect detect_main.cc)
target_link_libraries(scm-detect PRIVATE scm_detector scm_cli)

scm_add_test(scm_detector_frame_source_test SOURCES frame_source_test.cc
             LIBS scm_detector opencv_imgcodecs opencv_videoio)
scm_add_test(scm_detector_confidence_test SOURCES confidence_test.cc
             LIBS scm_detector)
scm_add_test(scm_detector_gating_test SOURCES gating_test.cc LIBS scm_detector)
scm_add_test(scm_detector_surface_support_test SOURCES surface_support_test.cc
             LIBS scm_detector)
scm_add_test(scm_detector_posit_test SOURCES posit_test.cc LIBS scm_detector)
scm_add_test(scm_detector_hess_check_test SOURCES hess_check_test.cc LIBS scm_detector)
scm_add_test(scm_detector_descriptor_index_test SOURCES descriptor_index_test.cc
             LIBS scm_detector)
scm_add_test(scm_detector_pose_test SOURCES pose_test.cc LIBS scm_detector)
scm_add_test(scm_detector_p3p_test SOURCES p3p_test.cc LIBS scm_detector)
scm_add_test(scm_detector_ransac_test SOURCES ransac_test.cc LIBS scm_detector)
# The detector class and the flow tracker on a flat textured card
# (card_fixture.h): a model without structure from motion, exact poses.
scm_add_test(scm_detector_depth_test SOURCES depth_test.cc
             LIBS scm_detector scm_synth opencv_imgcodecs)
scm_add_test(scm_detector_detector_test SOURCES detector_test.cc
             LIBS scm_detector scm_synth)
scm_add_test(scm_detector_flow_tracker_test SOURCES flow_tracker_test.cc
             LIBS scm_detector scm_synth)
scm_add_test(scm_detector_pose_refine_test SOURCES pose_refine_test.cc
             LIBS scm_detector)
scm_add_test(scm_detector_guided_matching_test SOURCES guided_matching_test.cc
             LIBS scm_detector)
scm_add_test(scm_detector_smoothing_test SOURCES smoothing_test.cc
             LIBS scm_detector)
scm_add_test(scm_detector_detection_stream_test SOURCES detection_stream_test.cc
             LIBS scm_detector opencv_imgcodecs opencv_imgproc)
scm_add_test(scm_detector_sinks_test SOURCES sinks_test.cc
             LIBS scm_detector opencv_imgcodecs opencv_imgproc)
if(SCM_SANITIZE AND TARGET scm_detector_frame_source_test)
  # Opening a non-video file makes OpenCV probe cameras through libgphoto2
  # and libusb, which leak from plugins they unload; only slow unwinding
  # reaches the library names that scripts/lsan.supp suppresses.
  set_tests_properties(scm_detector_frame_source_test PROPERTIES ENVIRONMENT
    "ASAN_OPTIONS=detect_leaks=1:fast_unwind_on_malloc=0")
endif()
scm_add_test(scm_detector_stereo_test SOURCES stereo_test.cc
             LIBS scm_detector scm_synth)
