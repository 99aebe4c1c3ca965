# The templates a lab copies: each builds here and, installed under
# share/qcar/examples, on its own against find_package(qcar).
add_subdirectory(c-controller)
add_subdirectory(c-participant)
# The sanitizers' C++ runtime, which libqcar-participant needs, comes with
# the C++ driver only.
if(QCAR_SANITIZE)
  set_target_properties(c_controller c_actuator PROPERTIES LINKER_LANGUAGE CXX)
endif()
target_link_libraries(byo_controller PRIVATE qcar_warnings)

option(QCAR_WITH_FASTDDS "Build the Fast DDS interop examples (needs libfastrtps-dev)" ON)
if(QCAR_WITH_FASTDDS)
  find_package(fastrtps QUIET)
  find_package(fastcdr QUIET)
endif()
if(QCAR_WITH_FASTDDS AND NOT (fastrtps_FOUND AND fastcdr_FOUND))
  message(STATUS "Fast DDS not found: the interop examples are not built (bash deploy/install-deps.sh test)")
elseif(QCAR_WITH_FASTDDS)
  add_subdirectory(fastdds)
  target_link_libraries(fastdds_controller PRIVATE qcar_warnings)
  target_link_libraries(fastdds_observer PRIVATE qcar_warnings)
endif()

