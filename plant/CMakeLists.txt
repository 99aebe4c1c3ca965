add_library(qcar_plant STATIC
  exact_step.cpp
  plant.cpp
  quarter_car.cpp
  plant_component.cpp
  road.cpp)
target_link_libraries(qcar_plant PUBLIC qcar_common PRIVATE $<BUILD_INTERFACE:qcar_warnings>)

add_executable(qcar-plant plant_node.cpp)
target_link_libraries(qcar-plant PRIVATE qcar_plant qcar::participant qcar_warnings)

install(TARGETS qcar-plant RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
