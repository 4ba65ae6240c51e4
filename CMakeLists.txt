cmake_minimum_required(VERSION 3.18)
project(siftcloud VERSION 0.1.0 LANGUAGES CXX)

# Modules link only downward: scm_builder and scm_detector depend on
# scm_common and never on each other. CMake enforces the absence of cycles.
set_property(GLOBAL PROPERTY GLOBAL_DEPENDS_NO_CYCLES ON)
include(GNUInstallDirs)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SCM_WERROR "Treat compiler warnings as errors (on in CI)" OFF)
# Optionally use the building machine's vector instructions (short of
# AVX-512, whose Eigen code paths trip GCC 12's -Wmaybe-uninitialized in its
# own intrinsics headers). Measured (docs/RESULTS.md): the exact matcher
# gains 1.7x, the default kd-tree detector path nothing. Off by default:
# the flags change Eigen's memory layout, so programs built against the
# installed package must use them too (they are exported with scm_common).
option(SCM_NATIVE "Optimise for the building machine's CPU (-march=native)" OFF)
option(SCM_BUILD_TESTS "Build the unit and end-to-end tests" ON)
# Memory and undefined-behaviour checking (docs/RELIABILITY.md). The slow
# end-to-end tests are left out of such a build; scripts/sanitize.sh builds
# and runs the rest.
option(SCM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# libFuzzer targets for the file readers (fuzz/); needs clang, implies
# SCM_SANITIZE. scripts/fuzz.sh builds and runs them.
option(SCM_FUZZ "Build the libFuzzer targets (clang only)" OFF)
# The Python module (python/, pybind11): the libraries are then built with
# position-independent code, to link into it. Not in sanitizer builds.
option(SCM_PYTHON "Build the Python module (needs pybind11-dev)" ON)
if(SCM_SANITIZE OR SCM_FUZZ)
  set(SCM_PYTHON OFF)
endif()
if(SCM_PYTHON)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

add_compile_options(-Wall -Wextra)
if(SCM_NATIVE)
  add_compile_options(-march=native -mno-avx512f)
endif()
if(SCM_WERROR)
  add_compile_options(-Werror)
endif()
if(SCM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SCM_FUZZ needs clang (CXX=clang++)")
  endif()
  set(SCM_SANITIZE ON)
  # Coverage for libFuzzer in every library; the fuzz targets link the
  # fuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(SCM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d aruco
             videoio video calib3d highgui)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Ceres 2 REQUIRED)

# Third-party headers are system headers: their warnings are not ours.
include_directories(SYSTEM ${OpenCV_INCLUDE_DIRS})

if(SCM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
endif()

# scm_add_test(NAME SOURCES... LIBS ...): one GoogleTest executable, registered
# with CTest, using the project's seeding test main.
function(scm_add_test name)
  if(NOT SCM_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "SLOW" "" "SOURCES;LIBS" ${ARGN})
  # Slow end-to-end tests are not part of a sanitizer build (its time is
  # spent on the unit tests and the fuzzers).
  if(ARG_SLOW AND SCM_SANITIZE)
    return()
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} scm_test_main GTest::gmock)
  add_test(NAME ${name} COMMAND ${name}
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endfunction()

add_subdirectory(common)
add_subdirectory(builder)
add_subdirectory(detector)
add_subdirectory(eval)
add_subdirectory(tests)
add_subdirectory(fuzz)
if(SCM_PYTHON)
  add_subdirectory(python)
endif()

if(SCM_SANITIZE AND SCM_BUILD_TESTS)
  # The unit tests CI runs under the sanitizers (scripts/sanitize.sh
  # --quick): common/, the builder's readers and small units, the
  # detector's units, the fuzz regressions. One target, so one parallel
  # build; the list file tells the script which tests to run.
  set(SCM_SANITIZE_QUICK_TESTS
    scm_common_camera_test scm_common_rigid3_test scm_common_text_tree_test
    scm_common_image_io_test scm_common_file_util_test scm_common_model_test
    scm_common_product_quantizer_test scm_common_crc32_test
    scm_common_box_test scm_common_strings_test
    scm_common_nearest_neighbors_test scm_common_detection_record_test
    scm_common_ground_truth_test scm_common_board_test
    scm_builder_ply_export_test scm_builder_stage_manifest_test
    scm_builder_board_frame_test
    scm_builder_colmap_model_test scm_builder_colmap_runner_test
    scm_builder_tracks_test scm_builder_self_detection_test
    scm_builder_object_frame_test
    scm_builder_image_set_test scm_builder_exif_test
    scm_detector_frame_source_test scm_detector_gating_test
    scm_detector_posit_test
    scm_detector_descriptor_index_test scm_detector_pose_test
    scm_detector_pose_refine_test scm_detector_guided_matching_test
    scm_detector_smoothing_test scm_detector_sinks_test
    scm_detector_hess_check_test scm_detector_confidence_test
    scm_detector_detection_stream_test scm_detector_ransac_test
    scm_detector_detector_test scm_detector_flow_tracker_test
    scm_detector_surface_support_test scm_detector_depth_test
    scm_detector_stereo_test
    scm_builder_affine_views_test
    scm_eval_calibration_test scm_fuzz_regression_test)
  add_custom_target(scm_sanitize_quick)
  add_dependencies(scm_sanitize_quick ${SCM_SANITIZE_QUICK_TESTS})
  string(REPLACE ";" "\n" quick_lines "${SCM_SANITIZE_QUICK_TESTS}")
  file(WRITE ${PROJECT_BINARY_DIR}/sanitize_quick_tests.txt "${quick_lines}\n")
endif()
if(SCM_FUZZ)
  add_custom_target(scm_fuzz_all)
  add_dependencies(scm_fuzz_all scm-fuzz-seeds scm_fuzz_model
                   scm_fuzz_calibration scm_fuzz_colmap_model
                   scm_fuzz_colmap_database)
endif()

# Installation: the tools, and the detector's C++ API as a CMake package
# (find_package(siftcloud); examples/detect_api builds against it).
include(CMakePackageConfigHelpers)
install(TARGETS scm-build scm-calibration scm-detect scm-info scm-eval
                scm-fit-confidence scm-board
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS scm_common scm_detector EXPORT siftcloudTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
# The public headers, by name: the detector and tracker, models, cameras,
# transforms, features, image loading, and what they include. Internals (the
# SIFT extractor, P3P, POSIT, the text-tree parser, timing, the tools'
# helpers) are not installed.
set(SCM_PUBLIC_HEADERS_common
  box.h camera.h detection_record.h features.h image_io.h model.h
  nearest_neighbors.h product_quantizer.h rigid3.h surface_cloud.h)
set(SCM_PUBLIC_HEADERS_detector
  confidence.h depth.h descriptor_index.h detection_stream.h detector.h
  flow_tracker.h frame_source.h gating.h guided_matching.h hess_check.h
  live_window.h pose.h ransac.h sinks.h smoothing.h stereo.h
  surface_support.h)
foreach(module common detector)
  set(headers)
  foreach(h ${SCM_PUBLIC_HEADERS_${module}})
    list(APPEND headers ${PROJECT_SOURCE_DIR}/${module}/${h})
  endforeach()
  install(FILES ${headers}
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/siftcloud/${module})
endforeach()
set(SCM_PACKAGE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/siftcloud)
install(EXPORT siftcloudTargets NAMESPACE siftcloud::
        DESTINATION ${SCM_PACKAGE_DIR})
configure_package_config_file(cmake/siftcloudConfig.cmake.in
  ${PROJECT_BINARY_DIR}/siftcloudConfig.cmake
  INSTALL_DESTINATION ${SCM_PACKAGE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/siftcloudConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/siftcloudConfig.cmake
              ${PROJECT_BINARY_DIR}/siftcloudConfigVersion.cmake
        DESTINATION ${SCM_PACKAGE_DIR})
