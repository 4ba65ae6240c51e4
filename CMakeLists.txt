cmake_minimum_required(VERSION 3.18)
project(siftcloud VERSION 0.1.0 LANGUAGES CXX)

# Modules link only downward: scm_builder and scm_detector depend on
# scm_common and never on each other. CMake enforces the absence of cycles.
set_property(GLOBAL PROPERTY GLOBAL_DEPENDS_NO_CYCLES ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SCM_WERROR "Treat compiler warnings as errors (on in CI)" OFF)
# The tools are built where they run (scripts/setup.sh): use the machine's
# vector instructions (Eigen's products in the matchers gain most), short of
# AVX-512, whose Eigen code paths trip GCC 12's -Wmaybe-uninitialized inside
# its own intrinsics headers and gain nothing measurable here.
option(SCM_NATIVE "Optimise for the building machine's CPU (-march=native)" ON)
option(SCM_BUILD_TESTS "Build the unit and end-to-end tests" ON)

add_compile_options(-Wall -Wextra)
if(SCM_NATIVE)
  add_compile_options(-march=native -mno-avx512f)
endif()
if(SCM_WERROR)
  add_compile_options(-Werror)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d
             videoio video calib3d)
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
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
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
