# The lockstep over DDS: the DDS transport, `qcar run` and `qcar watch`.
add_library(qcar_orchestrator STATIC
  dds_transport.cpp
  distributed_run.cpp
  run_roster.cpp
  watch.cpp)
target_link_libraries(qcar_orchestrator PUBLIC qcar_results qcar_dds PRIVATE qcar_warnings)
