# Participants of one's own on libqcar-participant, in C: a controller
# (passive, SFC) and an actuator (the exact shift, pipelined by its lead).
# They build inside qcar's tree, and on their own against an installed qcar:
#   cmake -S /usr/share/qcar/examples/c-participant -B build && cmake --build build
# (or: cc controller.c $(pkg-config --cflags --libs qcar-participant)).
cmake_minimum_required(VERSION 3.22)
if(NOT TARGET qcar::participant)
  project(c_participant LANGUAGES C)
  find_package(qcar 0.1 REQUIRED)
endif()
add_executable(c_controller controller.c)
target_link_libraries(c_controller PRIVATE qcar::participant)
add_executable(c_actuator actuator.c)
target_link_libraries(c_actuator PRIVATE qcar::participant)
