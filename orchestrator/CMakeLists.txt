add_library(qcar_orchestrator STATIC
  child_processes.cpp
  comfort.cpp
  in_process_transport.cpp
  lockstep.cpp
  output_dir.cpp
  paper.cpp
  progress.cpp
  recorder.cpp
  simulate.cpp
  sweep.cpp
  stability.cpp)
target_link_libraries(qcar_orchestrator
  PUBLIC qcar_plant qcar_actuator qcar_controller
  PRIVATE qcar_warnings nlohmann_json::nlohmann_json Spectra::Spectra)

target_compile_definitions(qcar_orchestrator PRIVATE
  QCAR_REPORT_SCRIPT_SOURCE="${CMAKE_CURRENT_SOURCE_DIR}/qcar_report.py")

# The lockstep over DDS: the DDS transport, `qcar run` and `qcar watch`.
add_library(qcar_distributed STATIC
  dds_transport.cpp
  distributed_run.cpp
  watch.cpp)
target_link_libraries(qcar_distributed PUBLIC qcar_orchestrator qcar_dds PRIVATE qcar_warnings)

add_executable(qcar qcar_main.cpp)
target_link_libraries(qcar PRIVATE qcar_distributed qcar_warnings CLI11::CLI11)

add_executable(qcar-link link_node.cpp)
target_link_libraries(qcar-link PRIVATE qcar_dds qcar_warnings)
