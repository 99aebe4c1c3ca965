# The lockstep loop, its step window and the in-process transport: DDS-free.
add_library(qcar_engine STATIC
  in_process_transport.cpp
  lockstep.cpp)
target_link_libraries(qcar_engine
  PUBLIC qcar_plant qcar_actuator qcar_controller
  PRIVATE qcar_warnings)
