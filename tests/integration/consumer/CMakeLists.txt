# A project outside qcar that uses the installed package (install_smoke.sh).
cmake_minimum_required(VERSION 3.22)
project(qcar_consumer LANGUAGES CXX)
find_package(qcar 0.1 REQUIRED)
add_executable(closed_loop closed_loop.cpp)
target_link_libraries(closed_loop PRIVATE qcar::plant qcar::actuator qcar::controller)
