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
find_package(spectra 1.0 REQUIRED)  # sparse eigenvalues for the stability analysis (libspectra-dev)

include(GNUInstallDirs)
# Installed programs find libqcar-participant beside them, in any prefix.
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

add_library(qcar_warnings INTERFACE)
target_compile_options(qcar_warnings INTERFACE
  $<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion>)

configure_file(common/qcar_version.hpp.in ${PROJECT_BINARY_DIR}/generated/qcar_version.hpp @ONLY)

add_subdirectory(common)
add_subdirectory(idl)
add_subdirectory(dds)
# The components of the lockstep: each folder is its DDS-free library (with
# its in_process_<folder>() for engine/), its node and the node's install;
# its roles, connections and stages are rows of common/run_graph.cpp.
set(QCAR_COMPONENTS plant actuator controller)
foreach(component IN LISTS QCAR_COMPONENTS)
  add_subdirectory(${component})
endforeach()
add_subdirectory(engine)
add_subdirectory(analysis)
add_subdirectory(results)
add_subdirectory(studies)
add_subdirectory(orchestrator)
add_subdirectory(link)
add_subdirectory(cli)
add_subdirectory(participant)

# The DDS-free component libraries and the IDL types, for other CMake
# projects: find_package(qcar) gives qcar::common, qcar::plant,
# qcar::actuator, qcar::controller and qcar::idl (the generated C types on
# Cyclone DDS). The same names work inside this build.
set(QCAR_EXPORTED_LIBRARIES common plant actuator controller idl)
foreach(component IN LISTS QCAR_EXPORTED_LIBRARIES)
  set_target_properties(qcar_${component} PROPERTIES EXPORT_NAME ${component})
  add_library(qcar::${component} ALIAS qcar_${component})
  list(APPEND QCAR_EXPORTED_TARGETS qcar_${component})
endforeach()
add_subdirectory(deploy/netdelay)
add_subdirectory(bench)
add_subdirectory(examples)

# The paper's set of packages (deploy/install-deps.sh paper) has no
# GoogleTest: the product builds without the suites.
if(QCAR_BUILD_TESTS)
  find_package(GTest QUIET)
  if(GTest_FOUND)
    enable_testing()
    add_subdirectory(tests)
  else()
    message(STATUS "GoogleTest not found: the test suites are not built (bash deploy/install-deps.sh test)")
  endif()
endif()

# Two components, packaged as qcar and qcar-dev (deploy/packaging.cmake).
# runtime: the programs, their data and the documentation.
# (Each component's node is installed by its folder.)
install(TARGETS qcar qcar-link
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
if(TARGET qcar-netdelay)
  install(TARGETS qcar-netdelay RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
endif()
install(FILES idl/qcar.idl DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar/idl COMPONENT runtime)
install(FILES deploy/cyclonedds-loopback.xml deploy/cyclonedds-multihost.xml
        DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar/dds COMPONENT runtime)
install(FILES deploy/systemd/qcar-participant@.service deploy/systemd/participant.env
        DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar/systemd COMPONENT runtime)
install(DIRECTORY scenarios/ DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar/scenarios COMPONENT runtime)
install(PROGRAMS studies/qcar_report.py DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar COMPONENT runtime)
install(FILES studies/qcar_report_data.py DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar COMPONENT runtime)
install(PROGRAMS studies/qcar_report_html.py DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar COMPONENT runtime)
install(FILES README.md docs/architecture.md docs/road-aware-dbc.md docs/protocol.md docs/scenario-keys.md docs/interop-fastdds.md docs/participant-library.md deploy/netem-recipes.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT runtime)

# dev: the component libraries, the IDL types, the package config and the
# example sources.
install(TARGETS ${QCAR_EXPORTED_TARGETS} EXPORT qcarTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev)
foreach(dir common plant actuator controller)
  install(DIRECTORY ${dir}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/qcar/${dir} COMPONENT dev
          FILES_MATCHING PATTERN "*.hpp")
endforeach()
install(FILES ${PROJECT_BINARY_DIR}/idl/qcar.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/qcar COMPONENT dev)
set(QCAR_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/qcar)
install(EXPORT qcarTargets NAMESPACE qcar:: DESTINATION ${QCAR_CMAKE_DIR} COMPONENT dev)
include(CMakePackageConfigHelpers)
configure_package_config_file(deploy/qcarConfig.cmake.in ${PROJECT_BINARY_DIR}/qcarConfig.cmake
                              INSTALL_DESTINATION ${QCAR_CMAKE_DIR} PATH_VARS CMAKE_INSTALL_DATADIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/qcarConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/qcarConfig.cmake ${PROJECT_BINARY_DIR}/qcarConfigVersion.cmake
        DESTINATION ${QCAR_CMAKE_DIR} COMPONENT dev)
install(DIRECTORY examples/c-controller examples/c-participant examples/fastdds examples/python-controller
        DESTINATION ${CMAKE_INSTALL_DATADIR}/qcar/examples COMPONENT dev)

include(deploy/packaging.cmake)

# Regenerates docs/scenario-keys.md below its marker line from the validator's table.
add_custom_target(scenario-keys-doc
  COMMAND sh -c "{ sed '/^<!-- generated below this line/q' docs/scenario-keys.md && \"$1\" scenario keys; } > docs/scenario-keys.md.new && mv docs/scenario-keys.md.new docs/scenario-keys.md" sh $<TARGET_FILE:qcar>
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
  DEPENDS qcar
  VERBATIM)
