add_library(qcar_dds STATIC
  dds_support.cpp
  dds_transport.cpp
  distributed_run.cpp
  participant_node.cpp
  signals.cpp)
target_link_libraries(qcar_dds
  PUBLIC qcar_idl qcar_orchestrator
  PRIVATE qcar_warnings CLI11::CLI11)
