# A controller and an observer on eProsima Fast DDS (libfastrtps-dev), with
# type support written against idl/qcar.idl: interop with another DDS
# implementation (docs/interop-fastdds.md). The controller's law is qcar's
# DDS-free qcar::controller. It builds inside qcar's tree, and on its own
# against an installed qcar:
#   cmake -S /usr/share/qcar/examples/fastdds -B build && cmake --build build
cmake_minimum_required(VERSION 3.22)
if(NOT TARGET qcar::controller)
  project(qcar_fastdds_examples LANGUAGES CXX)
  find_package(qcar 0.1 REQUIRED)
endif()
find_package(CLI11 REQUIRED)
find_package(fastrtps QUIET)
find_package(fastcdr QUIET)
if(NOT fastrtps_FOUND OR NOT fastcdr_FOUND)
  message(FATAL_ERROR "Fast DDS not found: run deploy/install-deps.sh (libfastrtps-dev), "
                      "or configure qcar with -DQCAR_WITH_FASTDDS=OFF to build without the interop examples")
endif()
add_library(qcar_fastdds STATIC qcar_fastdds.cpp)
target_link_libraries(qcar_fastdds PUBLIC fastrtps fastcdr CLI11::CLI11 qcar::common)
target_compile_features(qcar_fastdds PUBLIC cxx_std_17)
add_executable(fastdds_controller fastdds_controller.cpp)
target_link_libraries(fastdds_controller PRIVATE qcar_fastdds qcar::controller)
add_executable(fastdds_observer fastdds_observer.cpp)
target_link_libraries(fastdds_observer PRIVATE qcar_fastdds)
