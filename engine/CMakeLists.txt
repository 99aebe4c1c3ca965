# The lockstep loop, its step window and the in-process transport: DDS-free.
# The transport calls each component of QCAR_COMPONENTS through its entry.
set(QCAR_COMPONENT_DECLARATIONS "")
set(QCAR_COMPONENT_ENTRIES "")
set(component_libraries "")
foreach(component IN LISTS QCAR_COMPONENTS)
  string(APPEND QCAR_COMPONENT_DECLARATIONS "InProcessEntry in_process_${component}();\n")
  string(APPEND QCAR_COMPONENT_ENTRIES "      in_process_${component}(),\n")
  list(APPEND component_libraries qcar_${component})
endforeach()
configure_file(in_process_components.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/in_process_components.cpp @ONLY)

add_library(qcar_engine STATIC
  in_process_transport.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/in_process_components.cpp
  lockstep.cpp)
target_link_libraries(qcar_engine
  PUBLIC qcar_common ${component_libraries}
  PRIVATE qcar_warnings)
