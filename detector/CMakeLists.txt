add_library(scm_detector
  frame_source.cc
)
target_link_libraries(scm_detector PUBLIC scm_common opencv_core
                      PRIVATE opencv_videoio)

scm_add_test(scm_detector_frame_source_test SOURCES frame_source_test.cc
             LIBS scm_detector opencv_imgcodecs opencv_videoio)
