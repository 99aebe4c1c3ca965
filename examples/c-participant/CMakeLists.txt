# Participants of one's own on libqcar-participant, in C: a controller
# (passive, SFC) and an actuator (the exact shift, pipelined by its lead).
add_executable(c_controller controller.c)
target_link_libraries(c_controller PRIVATE qcar::participant)
add_executable(c_actuator actuator.c)
target_link_libraries(c_actuator PRIVATE qcar::participant m)
