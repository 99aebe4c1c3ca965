# qcar-link: a relay participant that applies a link's wall-clock model.
add_executable(qcar-link link_node.cpp)
target_link_libraries(qcar-link PRIVATE qcar_dds qcar_warnings)
