# The live view's page, compiled in (qcar watch --serve).
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/live_page.html QCAR_LIVE_PAGE_HTML)
configure_file(live_page.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/orchestrator/live_page.hpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/live_page.html)
# cpp-httplib (libcpp-httplib-dev), compiled: its flags must match its library's.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

# The lockstep over DDS: the DDS transport, `qcar run` and `qcar watch`.
add_library(qcar_orchestrator STATIC
  dds_transport.cpp
  distributed_run.cpp
  live_server.cpp
  live_view.cpp
  live_stream.cpp
  run_directory.cpp
  run_roster.cpp
  watch.cpp)
target_link_libraries(qcar_orchestrator PUBLIC qcar_results qcar_dds PRIVATE PkgConfig::HTTPLIB qcar_warnings)
target_include_directories(qcar_orchestrator PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
