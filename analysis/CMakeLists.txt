# The closed loop's stability: its spectral radius and the delay margin.
add_library(qcar_analysis STATIC
  margin_report.cpp
  stability.cpp)
target_link_libraries(qcar_analysis
  PUBLIC qcar_plant qcar_actuator qcar_controller
  PRIVATE qcar_warnings Spectra::Spectra)
