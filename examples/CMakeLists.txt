# The bring-your-own-controller template in plain C (tests/integration/byo_c_controller.sh runs it).
add_executable(byo_controller c-controller/byo_controller.c)
target_link_libraries(byo_controller PRIVATE qcar_idl)

# A controller and an observer on eProsima Fast DDS (libfastrtps-dev), with
# type support written against idl/qcar.idl: interop with another DDS
# implementation (tests/integration/fastdds_interop.sh).
option(QCAR_WITH_FASTDDS "Build the Fast DDS interop examples (needs libfastrtps-dev)" ON)
if(QCAR_WITH_FASTDDS)
  find_package(fastrtps QUIET)
  find_package(fastcdr QUIET)
  if(NOT fastrtps_FOUND OR NOT fastcdr_FOUND)
    message(FATAL_ERROR "Fast DDS not found: run deploy/install-deps.sh (libfastrtps-dev), "
                        "or configure with -DQCAR_WITH_FASTDDS=OFF to build without the interop examples")
  endif()
  add_library(qcar_fastdds STATIC fastdds/qcar_fastdds.cpp)
  target_link_libraries(qcar_fastdds PUBLIC fastrtps fastcdr)
  target_compile_features(qcar_fastdds PUBLIC cxx_std_17)
  add_executable(fastdds_controller fastdds/fastdds_controller.cpp)
  target_link_libraries(fastdds_controller PRIVATE qcar_fastdds qcar_controller qcar_warnings)
  add_executable(fastdds_observer fastdds/fastdds_observer.cpp)
  target_link_libraries(fastdds_observer PRIVATE qcar_fastdds qcar_warnings)
endif()
