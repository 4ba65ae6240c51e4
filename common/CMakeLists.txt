add_library(scm_common
  camera.cc
  catalog.cc
  crc32.cc
  detection_record.cc
  features.cc
  file_util.cc
  ground_truth.cc
  image_io.cc
  model.cc
  surface_cloud.cc
  model_sections.cc
  model_picture.cc
  nearest_neighbors.cc
  product_quantizer.cc
  rigid3.cc
  sift.cc
  strings.cc
  text_tree.cc
)
target_include_directories(scm_common PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/siftcloud>)
# The instruction set changes Eigen's alignment (and so its heap and struct
# layout): everything that shares Eigen objects with these libraries,
# including programs built against the installed package, must be compiled
# with the same flags, so they are part of the interface.
if(SCM_NATIVE)
  target_compile_options(scm_common PUBLIC -march=native -mno-avx512f)
endif()
target_link_libraries(scm_common
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
         opencv_core opencv_imgproc
  PRIVATE opencv_imgcodecs opencv_features2d opencv_flann)

# The ChArUco board adapter (OpenCV's aruco module, libopencv-contrib-dev).
add_library(scm_board board.cc)
target_link_libraries(scm_board
  PUBLIC scm_common opencv_core
  PRIVATE opencv_aruco opencv_calib3d opencv_imgcodecs opencv_imgproc)

# What the command-line tools share (common/cli.h); not installed.
add_library(scm_cli STATIC cli.cc)
target_link_libraries(scm_cli PUBLIC scm_common CLI11::CLI11)

add_executable(scm-board board_main.cc)
target_link_libraries(scm-board PRIVATE scm_board scm_cli)

add_executable(scm-info info_main.cc)
target_link_libraries(scm-info PRIVATE scm_cli opencv_imgcodecs)

scm_add_test(scm_common_camera_test SOURCES camera_test.cc
             LIBS scm_common opencv_calib3d)
scm_add_test(scm_common_text_tree_test SOURCES text_tree_test.cc LIBS scm_common)
scm_add_test(scm_common_rigid3_test SOURCES rigid3_test.cc LIBS scm_common)
scm_add_test(scm_common_crc32_test SOURCES crc32_test.cc LIBS scm_common)
scm_add_test(scm_common_model_picture_test SOURCES model_picture_test.cc
             LIBS scm_common opencv_imgproc)
scm_add_test(scm_common_strings_test SOURCES strings_test.cc LIBS scm_common)
scm_add_test(scm_common_box_test SOURCES box_test.cc LIBS scm_common)
scm_add_test(scm_common_detection_record_test SOURCES detection_record_test.cc
             LIBS scm_common)
scm_add_test(scm_common_cli_test SOURCES cli_test.cc LIBS scm_cli)
scm_add_test(scm_common_nearest_neighbors_test SOURCES nearest_neighbors_test.cc
             LIBS scm_common)
scm_add_test(scm_common_features_test SOURCES features_test.cc
             LIBS scm_common scm_synth)
scm_add_test(scm_common_sift_test SOURCES sift_test.cc
             LIBS scm_common scm_synth)
scm_add_test(scm_common_image_io_test SOURCES image_io_test.cc
             LIBS scm_common opencv_imgcodecs)
scm_add_test(scm_common_file_util_test SOURCES file_util_test.cc
             LIBS scm_common)
scm_add_test(scm_common_catalog_test SOURCES catalog_test.cc
             LIBS scm_common)
scm_add_test(scm_common_model_test SOURCES model_test.cc
             LIBS scm_common scm_legacy_model)
scm_add_test(scm_common_product_quantizer_test SOURCES product_quantizer_test.cc
  LIBS scm_common)
scm_add_test(scm_common_ground_truth_test SOURCES ground_truth_test.cc LIBS scm_common)
scm_add_test(scm_common_board_test SOURCES board_test.cc
             LIBS scm_board opencv_imgcodecs opencv_imgproc)
