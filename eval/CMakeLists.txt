add_library(scm_eval calibration.cc evaluate.cc multi_object.cc)
target_link_libraries(scm_eval PUBLIC scm_common)

add_executable(scm-eval eval_main.cc)
target_link_libraries(scm-eval PRIVATE scm_eval scm_cli)

scm_add_test(scm_eval_calibration_test SOURCES calibration_test.cc LIBS scm_eval)
scm_add_test(scm_eval_evaluate_test SOURCES evaluate_test.cc LIBS scm_eval)
scm_add_test(scm_eval_multi_object_test SOURCES multi_object_test.cc
             LIBS scm_eval)

add_executable(scm-fit-confidence fit_confidence_main.cc)
target_link_libraries(scm-fit-confidence PRIVATE scm_eval scm_cli)
