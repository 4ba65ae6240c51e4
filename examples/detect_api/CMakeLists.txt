# Builds against an installed siftcloud:
#   cmake --install build --prefix /opt/siftcloud
#   cmake -S examples/detect_api -B /tmp/example -DCMAKE_PREFIX_PATH=/opt/siftcloud
#   cmake --build /tmp/example
cmake_minimum_required(VERSION 3.18)
project(siftcloud_detect_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(siftcloud 0.1 REQUIRED)
add_executable(detect_example detect_example.cc)
target_link_libraries(detect_example PRIVATE siftcloud::scm_detector)
