add_library(scm_builder
  image_set.cc
)
target_link_libraries(scm_builder PUBLIC scm_common PRIVATE opencv_core)

scm_add_test(scm_builder_image_set_test SOURCES image_set_test.cc
             LIBS scm_builder opencv_imgcodecs)
