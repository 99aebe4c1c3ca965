# The bring-your-own-controller template in plain C (tests/integration/byo_c_controller.sh runs it).
add_executable(byo_controller c-controller/byo_controller.c)
target_link_libraries(byo_controller PRIVATE qcar_idl)
