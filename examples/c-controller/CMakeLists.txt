# The bring-your-own-controller template in plain C. It builds inside qcar's
# tree, and on its own against an installed qcar:
#   cmake -S /usr/share/qcar/examples/c-controller -B build && cmake --build build
cmake_minimum_required(VERSION 3.22)
if(NOT TARGET qcar::idl)
  project(byo_controller LANGUAGES C)
  find_package(qcar 0.1 REQUIRED)
endif()
add_executable(byo_controller byo_controller.c)
target_link_libraries(byo_controller PRIVATE qcar::idl)
