cmake_minimum_required(VERSION 3.22)
project(qcar VERSION 0.1.0 LANGUAGES C CXX)

option(QCAR_BUILD_TESTS "Build the GoogleTest suites" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(QCAR_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(QCAR_FUZZ "Also build the libFuzzer targets of tests/fuzz (needs Clang; implies QCAR_SANITIZE)" OFF)
if(QCAR_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "QCAR_FUZZ needs Clang (libFuzzer): configure with CC=clang CXX=clang++")
  endif()
  set(QCAR_SANITIZE ON)
  # Coverage for the fuzzers in every library they call.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(QCAR_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Every executable lands in build/bin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SUNDIALS 6 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CycloneDDS REQUIRED)

add_library(qcar_warnings INTERFACE)
target_compile_options(qcar_warnings INTERFACE
  $<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion>)

configure_file(common/qcar_version.hpp.in ${PROJECT_BINARY_DIR}/generated/qcar_version.hpp @ONLY)

add_subdirectory(common)
add_subdirectory(idl)
add_subdirectory(plant)
add_subdirectory(actuator)
add_subdirectory(controller)
add_subdirectory(orchestrator)
add_subdirectory(dds)
add_subdirectory(deploy/netdelay)
add_subdirectory(bench)
add_subdirectory(examples)

if(QCAR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

include(GNUInstallDirs)
install(TARGETS qcar qcar-plant qcar-controller qcar-actuator qcar-link RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES idl/qcar.idl DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar/idl)
install(FILES deploy/cyclonedds-loopback.xml deploy/cyclonedds-multihost.xml
        DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar/dds)
install(FILES deploy/systemd/qcar-participant@.service deploy/systemd/participant.env
        DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar/systemd)
install(FILES scenarios/paper.toml DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar/scenarios)
install(PROGRAMS orchestrator/qcar_report.py DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar)
install(FILES docs/protocol.md docs/scenario-keys.md deploy/netem-recipes.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
if(TARGET qcar-netdelay)
  install(TARGETS qcar-netdelay RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# Regenerates docs/scenario-keys.md below its marker line from the validator's table.
add_custom_target(scenario-keys-doc
  COMMAND sh -c "{ sed '/^<!-- generated below this line/q' docs/scenario-keys.md && \"$1\" scenario keys; } > docs/scenario-keys.md.new && mv docs/scenario-keys.md.new docs/scenario-keys.md" sh $<TARGET_FILE:qcar>
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
  DEPENDS qcar
  VERBATIM)
