# Test support shared by every module's tests: the seeding test main and
# helpers. Tests link it; libraries never do.
if(SCM_BUILD_TESTS)
  add_library(scm_test_main STATIC test_main.cc test_util.cc)
  target_link_libraries(scm_test_main PUBLIC scm_common GTest::gtest
                        GTest::gmock opencv_core)
endif()

# Writers of the model formats the library reads but no longer writes: a
# fixture of the model tests and the fuzz seed corpus, never of a library.
add_library(scm_legacy_model STATIC legacy_model.cc)
target_link_libraries(scm_legacy_model PUBLIC scm_common)

add_subdirectory(synth)
add_subdirectory(baseline)

if(SCM_BUILD_TESTS AND NOT SCM_SANITIZE)
  add_test(NAME scm_cli_test
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli_test.sh $<TARGET_FILE:scm-build>
                   $<TARGET_FILE:scm-info> $<TARGET_FILE:scm-synth>
                   $<TARGET_FILE:scm-detect> $<TARGET_FILE:scm-eval>
                   $<TARGET_FILE:scm-board> $<TARGET_FILE:scm-fuzz-seeds>
                   $<TARGET_FILE:scm-calibration>
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  # scripts/evaluate.sh --quick: the report generation end to end.
  add_test(NAME scm_evaluate_test
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/evaluate_test.sh
                   ${PROJECT_BINARY_DIR}
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  # The installed package and the example that builds against it.
  add_test(NAME scm_package_test
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/package_test.sh
                   ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endif()

scm_add_test(scm_detect_e2e_test SLOW SOURCES e2e/detect_e2e_test.cc
             LIBS scm_builder scm_detector scm_eval scm_synth)
scm_add_test(scm_catalog_e2e_test SLOW SOURCES e2e/catalog_e2e_test.cc
             LIBS scm_builder scm_detector scm_eval scm_synth)
scm_add_test(scm_board_e2e_test SLOW SOURCES e2e/board_e2e_test.cc
             LIBS scm_builder scm_detector scm_eval scm_synth opencv_imgproc)
scm_add_test(scm_dtu_localize_test SLOW SOURCES e2e/dtu_localize_test.cc
             LIBS scm_builder scm_detector scm_eval)

# Reliability (docs/RELIABILITY.md): builder faults, and a short detector
# soak (scripts/soak_detect.sh runs the full 2,000 frames).
if(SCM_BUILD_TESTS AND NOT SCM_SANITIZE)
  add_test(NAME scm_builder_faults_test
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/builder_faults_test.sh
                   ${PROJECT_BINARY_DIR}
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  add_test(NAME scm_soak_test
           COMMAND env SCM_SKIP_SETUP=1 SCM_BUILD_DIR=${PROJECT_BINARY_DIR}
                   bash ${PROJECT_SOURCE_DIR}/scripts/soak_detect.sh 300 1
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endif()

# The README's main command, end to end (render, build, detect, score).
if(SCM_BUILD_TESTS AND NOT SCM_SANITIZE)
  add_test(NAME scm_demo_test
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/demo_test.sh ${PROJECT_BINARY_DIR}
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endif()

# The detector soak's input generator (scripts/soak_detect.sh).
add_executable(scm-soak-frames soak/soak_frames.cc)
target_link_libraries(scm-soak-frames PRIVATE scm_common opencv_imgcodecs
                      opencv_imgproc opencv_videoio)

# Real photos resized for the detector benchmark, and OpenCV's SIFT timed
# alone on them (scripts/bench_detect.sh).
add_executable(scm-real-frames bench/real_frames.cc)
target_link_libraries(scm-real-frames PRIVATE scm_common CLI11::CLI11
                      opencv_features2d opencv_imgcodecs opencv_imgproc)
