# The compiled-in default configuration is the file deploy/ ships.
file(READ ${PROJECT_SOURCE_DIR}/deploy/cyclonedds-loopback.xml QCAR_LOOPBACK_XML)
configure_file(loopback_config.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/loopback_config.hpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/deploy/cyclonedds-loopback.xml)

add_library(qcar_dds STATIC
  dds_support.cpp
  dds_transport.cpp
  distributed_run.cpp
  participant_node.cpp
  signals.cpp
  watch.cpp)
target_link_libraries(qcar_dds
  PUBLIC qcar_idl qcar_orchestrator
  PRIVATE qcar_warnings CLI11::CLI11)
target_include_directories(qcar_dds PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
