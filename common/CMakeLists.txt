add_library(qcar_common STATIC
  child_processes.cpp
  csv.cpp
  data_files.cpp
  run_name.cpp
  termination.cpp
  text_file.cpp
  utf8.cpp
  cvode_integrator.cpp
  linear.cpp
  run_graph.cpp
  network_link.cpp
  scenario.cpp
  scenario_keys.cpp
  scenario_text.cpp)
target_include_directories(qcar_common PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/qcar>)
target_compile_features(qcar_common PUBLIC cxx_std_17)
target_link_libraries(qcar_common
  PUBLIC Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:qcar_warnings> tomlplusplus::tomlplusplus
          SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared
          SUNDIALS::sunmatrixdense_shared SUNDIALS::sunlinsoldense_shared)
