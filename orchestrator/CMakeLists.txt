add_library(qcar_orchestrator STATIC
  child_processes.cpp
  comfort.cpp
  in_process_transport.cpp
  lockstep.cpp
  network_link.cpp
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

add_executable(qcar qcar_main.cpp)
target_link_libraries(qcar PRIVATE qcar_orchestrator qcar_dds qcar_warnings CLI11::CLI11)

add_executable(qcar-link link_node.cpp)
target_link_libraries(qcar-link PRIVATE qcar_dds qcar_warnings)
