add_library(qcar_actuator STATIC actuator_component.cpp transport_delay.cpp)
target_link_libraries(qcar_actuator PUBLIC qcar_common PRIVATE $<BUILD_INTERFACE:qcar_warnings>)

add_executable(qcar-actuator actuator_node.cpp)
target_link_libraries(qcar-actuator PRIVATE qcar_actuator qcar::participant qcar_warnings)

install(TARGETS qcar-actuator RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
