# Fuzzing support (docs/RELIABILITY.md): the readers' fuzzer inputs, the
# seed corpus, and a regression test run in every build. The libFuzzer
# targets themselves are built with SCM_FUZZ (clang); scripts/fuzz.sh.
add_library(scm_fuzz_support STATIC fuzz_inputs.cc seeds.cc)
target_link_libraries(scm_fuzz_support PUBLIC scm_builder scm_common
                      PRIVATE scm_legacy_model)

add_executable(scm-fuzz-seeds make_seeds_main.cc)
target_link_libraries(scm-fuzz-seeds PRIVATE scm_fuzz_support)

scm_add_test(scm_fuzz_regression_test SOURCES fuzz_regression_test.cc
             LIBS scm_fuzz_support)
if(TARGET scm_fuzz_regression_test)
  target_compile_definitions(scm_fuzz_regression_test
                             PRIVATE SCM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

if(SCM_FUZZ)
  foreach(target model calibration colmap_model colmap_database)
    add_executable(scm_fuzz_${target} fuzz_target.cc)
    target_compile_definitions(scm_fuzz_${target}
                               PRIVATE SCM_FUZZ_TARGET="${target}")
    target_link_libraries(scm_fuzz_${target} PRIVATE scm_fuzz_support)
    target_link_options(scm_fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()
