# The compiled-in default configuration is the file deploy/ ships.
file(READ ${PROJECT_SOURCE_DIR}/deploy/cyclonedds-loopback.xml QCAR_LOOPBACK_XML)
configure_file(loopback_config.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/loopback_config.hpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/deploy/cyclonedds-loopback.xml)

# What every DDS process of qcar shares: configuration, entities, roles and
# the generic node that serves a role's binding. Knows no component and no
# orchestrator (docs/architecture.md).
add_library(qcar_dds STATIC
  config.cpp
  connections.cpp
  entities.cpp
  exit_counts.cpp
  grant_server.cpp
  identity.cpp
  node_options.cpp
  participant.cpp
  preview_buffer.cpp
  process.cpp
  roles.cpp
  signals.cpp)
target_link_libraries(qcar_dds
  PUBLIC qcar_idl qcar_common CLI11::CLI11
  PRIVATE qcar_warnings)
target_include_directories(qcar_dds PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
