add_library(qcar_controller STATIC controller.cpp controller_component.cpp delay_predictor.cpp road_compensation.cpp)
# The plant model supplies A and B for the predictor.
target_link_libraries(qcar_controller PUBLIC qcar_common PRIVATE qcar_plant $<BUILD_INTERFACE:qcar_warnings>)

add_executable(qcar-controller controller_node.cpp)
target_link_libraries(qcar-controller PRIVATE qcar_controller qcar::participant qcar_warnings)

install(TARGETS qcar-controller RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
