add_library(scm_synth
  depth_sensor.cc
  mesh.cc
  render.cc
  scene.cc
  texture.cc
)
target_link_libraries(scm_synth
  PUBLIC scm_common scm_board opencv_core opencv_imgproc
  PRIVATE opencv_imgcodecs)

add_executable(scm-synth synth_main.cc)
target_link_libraries(scm-synth PRIVATE scm_synth CLI11::CLI11 opencv_imgcodecs
                      opencv_imgproc)

scm_add_test(scm_synth_render_test SOURCES render_test.cc LIBS scm_synth)
scm_add_test(scm_synth_scene_test SOURCES scene_test.cc
             LIBS scm_synth opencv_imgcodecs)
scm_add_test(scm_synth_mesh_test SOURCES mesh_test.cc LIBS scm_synth)
scm_add_test(scm_synth_depth_sensor_test SOURCES depth_sensor_test.cc
             LIBS scm_synth)

find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(scm_synth_benchmark synth_benchmark.cc)
  target_link_libraries(scm_synth_benchmark PRIVATE scm_synth benchmark::benchmark)
endif()
