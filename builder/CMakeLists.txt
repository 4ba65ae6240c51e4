find_package(PkgConfig REQUIRED)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET sqlite3)

add_library(scm_builder
  colmap_database.cc
  colmap_model.cc
  colmap_runner.cc
  image_set.cc
  sfm.cc
)
target_link_libraries(scm_builder
  PUBLIC scm_common opencv_core
  PRIVATE PkgConfig::SQLITE3 opencv_imgproc)

scm_add_test(scm_builder_image_set_test SOURCES image_set_test.cc
             LIBS scm_builder opencv_imgcodecs)
scm_add_test(scm_builder_colmap_database_test SOURCES colmap_database_test.cc
             LIBS scm_builder scm_synth)
scm_add_test(scm_builder_colmap_runner_test SOURCES colmap_runner_test.cc
             LIBS scm_builder)
scm_add_test(scm_builder_sfm_test SOURCES sfm_test.cc LIBS scm_builder scm_synth)
