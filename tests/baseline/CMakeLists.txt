# The detector benchmark's baseline pipeline (scripts/bench_detect.sh).
add_executable(scm-orb-baseline orb_baseline.cc)
target_link_libraries(scm-orb-baseline PRIVATE scm_common CLI11::CLI11
                      opencv_features2d opencv_calib3d)
