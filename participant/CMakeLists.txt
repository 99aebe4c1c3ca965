# libqcar-participant: the C API for a participant of one's own
# (include/qcar/participant.h, docs/participant-library.md), a shared
# library over the same generic node qcar's own participants run
# (dds/component_node.hpp). It exports the C API alone (qcar-participant.map).
add_library(qcar_participant SHARED participant.cpp)
set_target_properties(qcar_participant PROPERTIES
  OUTPUT_NAME qcar-participant
  VERSION 1.0.0
  SOVERSION 1
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib
  C_VISIBILITY_PRESET hidden
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON
  LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/qcar-participant.map)
target_include_directories(qcar_participant PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(qcar_participant PRIVATE qcar_dds qcar_warnings)
target_link_options(qcar_participant PRIVATE
  -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/qcar-participant.map -Wl,--no-undefined)
add_library(qcar::participant ALIAS qcar_participant)
# What it links in statically goes into a shared object.
set_target_properties(qcar_dds qcar_common qcar_idl PROPERTIES POSITION_INDEPENDENT_CODE ON)
