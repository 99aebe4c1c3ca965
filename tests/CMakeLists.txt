find_package(GTest REQUIRED)  # found already: the top level adds tests/ only then
include(GoogleTest)

# Instrumented builds run several times slower (deploy/sanitize.sh sets 4):
# every test's timeout below is multiplied by this, as QCAR_TEST_TIME_SCALE
# scales the reaction-time bounds inside the tests.
set(QCAR_TEST_TIMEOUT_SCALE 1 CACHE STRING "Factor applied to every test's timeout")
if(NOT QCAR_TEST_TIMEOUT_SCALE MATCHES "^[1-9][0-9]*$")
  message(FATAL_ERROR "QCAR_TEST_TIMEOUT_SCALE must be a positive integer, got '${QCAR_TEST_TIMEOUT_SCALE}'")
endif()
function(qcar_timeout out seconds)
  math(EXPR scaled "${seconds} * ${QCAR_TEST_TIMEOUT_SCALE}")
  set(${out} ${scaled} PARENT_SCOPE)
endfunction()
qcar_timeout(qcar_timeout_120 120)
qcar_timeout(qcar_timeout_180 180)
qcar_timeout(qcar_timeout_240 240)
qcar_timeout(qcar_timeout_300 300)
qcar_timeout(qcar_timeout_60 60)

# Unit tests, a folder per folder of the code (tests/unit/<folder>/).
add_executable(qcar_unit_tests
  unit/actuator/actuator_test.cpp
  unit/analysis/stability_test.cpp
  unit/common/data_files_test.cpp
  unit/common/run_graph_test.cpp
  unit/common/scenario_test.cpp
  unit/common/utf8_test.cpp
  unit/controller/controller_test.cpp
  unit/controller/road_estimate_test.cpp
  unit/controller/road_preview_test.cpp
  unit/dds/connections_test.cpp
  unit/dds/exit_counts_test.cpp
  unit/dds/grant_server_test.cpp
  unit/dds/buffers_test.cpp
  unit/dds/grant_flow_test.cpp
  unit/dds/signals_test.cpp
  unit/engine/in_process_transport_test.cpp
  unit/engine/lead_test.cpp
  unit/engine/network_test.cpp
  unit/engine/step_window_test.cpp
  unit/plant/plant_test.cpp
  unit/plant/road_test.cpp
  unit/results/comfort_test.cpp
  unit/results/recorder_test.cpp
  unit/results/latency_test.cpp
  unit/studies/sweep_test.cpp)
target_include_directories(qcar_unit_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/unit)
target_link_libraries(qcar_unit_tests PRIVATE qcar_studies qcar_dds qcar_warnings GTest::gtest_main)
target_compile_definitions(qcar_unit_tests PRIVATE QCAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(qcar_unit_tests PROPERTIES LABELS unit TIMEOUT ${qcar_timeout_120})

# Test binaries that run the built programs: they get the paths of the
# programs and the sources, and the shared command helpers.
function(qcar_program_test target source label timeout)
  add_executable(${target} ${source})
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${target} PRIVATE qcar_results qcar_warnings nlohmann_json::nlohmann_json
                                          GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    QCAR_BIN="$<TARGET_FILE:qcar>" QCAR_BIN_DIR="$<TARGET_FILE_DIR:qcar>" QCAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(${target} qcar qcar-plant qcar-controller qcar-actuator qcar-link)
  qcar_timeout(scaled_timeout ${timeout})
  gtest_discover_tests(${target} PROPERTIES LABELS ${label} TIMEOUT ${scaled_timeout} ${ARGN})
endfunction()

qcar_program_test(qcar_cli_tests cli/cli_test.cpp cli 120)
target_sources(qcar_cli_tests PRIVATE cli/reliability_test.cpp cli/reliability4_test.cpp cli/second_pass_test.cpp)
add_dependencies(qcar_cli_tests byo_controller qcar_rogue)
if(TARGET fastdds_controller)
  add_dependencies(qcar_cli_tests fastdds_controller fastdds_observer)
endif()
# A test-only intruder that publishes untrusted samples into a run.
add_executable(qcar_rogue integration/rogue_publisher.cpp)
target_link_libraries(qcar_rogue PRIVATE qcar_dds qcar_warnings)

qcar_program_test(qcar_integration_tests integration/distributed_test.cpp integration 180)
target_link_libraries(qcar_integration_tests PRIVATE qcar_dds)  # the participant test
add_dependencies(qcar_integration_tests qcar_rogue)
qcar_program_test(qcar_second_pass_tests integration/second_pass_test.cpp integration 180)
# Real-time pacing depends on the wall clock: run alone, never beside other tests.
qcar_program_test(qcar_realtime_tests integration/realtime_test.cpp integration 120 RUN_SERIAL TRUE)

# Shell-driven integration tests that need root; exit code 77 means skipped.
# Arguments: the bin directory, the source directory, a scratch directory.
set(QCAR_ROOT_TESTS
  netns_multihost ${PROJECT_SOURCE_DIR}/deploy/netns-multihost.sh
  loopback_only ${CMAKE_CURRENT_SOURCE_DIR}/integration/loopback_only.sh
  netns_packet_delay ${CMAKE_CURRENT_SOURCE_DIR}/integration/netns_packet_delay.sh
  netns_packet_loss ${CMAKE_CURRENT_SOURCE_DIR}/integration/netns_packet_loss.sh
  dds_security ${CMAKE_CURRENT_SOURCE_DIR}/integration/security.sh
  vanished_interface ${CMAKE_CURRENT_SOURCE_DIR}/integration/vanished_interface.sh
  # A single-node Slurm cluster of its own runs a sharded sweep (deploy/slurm-sweep.sh).
  sweep_slurm ${CMAKE_CURRENT_SOURCE_DIR}/integration/sweep_slurm.sh)
while(QCAR_ROOT_TESTS)
  list(POP_FRONT QCAR_ROOT_TESTS name script)
  add_test(NAME ${name}
           COMMAND bash ${script} $<TARGET_FILE_DIR:qcar> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/${name}_work)
  set_tests_properties(${name} PROPERTIES LABELS integration TIMEOUT ${qcar_timeout_120} SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
endwhile()

# The golden byte-identity test (#19): timeseries.csv of the paper's cases and
# one of each kind of model, simulate and run over DDS, and a sharded sweep,
# against the SHA-256s in tests/integration/golden/ (record them with --update).
add_test(NAME golden_timeseries
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/golden_timeseries.sh $<TARGET_FILE_DIR:qcar>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/golden_timeseries_work)
set_tests_properties(golden_timeseries PROPERTIES LABELS integration TIMEOUT ${qcar_timeout_180})

# A sharded sweep run by GNU parallel, locally and through --sshlogin (deploy/parallel-sweep.sh).
add_test(NAME sweep_gnu_parallel
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/sweep_gnu_parallel.sh $<TARGET_FILE_DIR:qcar>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/sweep_gnu_parallel_work)
set_tests_properties(sweep_gnu_parallel PROPERTIES LABELS cli TIMEOUT ${qcar_timeout_180} SKIP_RETURN_CODE 77)

# The plain-C bring-your-own controller in an attached run (examples/c-controller).
# Its copy that misreports input_step (the step before), for the orchestrator to refuse.
add_executable(byo_controller_misreporting ${PROJECT_SOURCE_DIR}/examples/c-controller/byo_controller.c)
target_compile_definitions(byo_controller_misreporting PRIVATE QCAR_TEST_MISREPORT_INPUT_STEP)
target_link_libraries(byo_controller_misreporting PRIVATE qcar_idl)
add_dependencies(qcar_cli_tests byo_controller_misreporting)
add_test(NAME byo_c_controller
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/byo_c_controller.sh $<TARGET_FILE_DIR:qcar>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/byo_c_controller_work)
set_tests_properties(byo_c_controller PROPERTIES LABELS integration TIMEOUT ${qcar_timeout_240})
add_test(NAME participant_library
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/participant_library.sh $<TARGET_FILE_DIR:qcar>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/participant_library_work)
set_tests_properties(participant_library PROPERTIES LABELS integration TIMEOUT ${qcar_timeout_240})
find_package(Threads REQUIRED)
add_executable(participant_misuse integration/participant_misuse.c)
target_link_libraries(participant_misuse PRIVATE qcar::participant Threads::Threads)
if(QCAR_SANITIZE)  # the sanitizers' C++ runtime comes with the C++ driver only
  set_target_properties(participant_misuse PROPERTIES LINKER_LANGUAGE CXX)
endif()
add_dependencies(qcar_cli_tests c_controller c_actuator participant_misuse)
# The C API's misuse, through the shared library as a user's program links it.
add_executable(participant_api_tests unit/participant/participant_api_test.cpp)
target_link_libraries(participant_api_tests PRIVATE qcar::participant qcar_warnings GTest::gtest_main)
gtest_discover_tests(participant_api_tests PROPERTIES LABELS unit TIMEOUT ${qcar_timeout_60})
add_test(NAME participant_abi
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/participant_abi.sh $<TARGET_FILE:qcar_participant>
                 ${PROJECT_SOURCE_DIR}/participant/include/qcar/participant.h)
set_tests_properties(participant_abi PROPERTIES LABELS package TIMEOUT ${qcar_timeout_60})

# qcar watch on a live run, a failed run and no run.
add_test(NAME qcar_watch
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/watch.sh $<TARGET_FILE_DIR:qcar> ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/qcar_watch_work)
set_tests_properties(qcar_watch PROPERTIES LABELS integration TIMEOUT ${qcar_timeout_180})
# The live view in headless Chromium and over curl (qcar watch --serve).
add_test(NAME live_view
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/live_view.sh $<TARGET_FILE_DIR:qcar> ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/live_view_work)
set_tests_properties(live_view PROPERTIES LABELS integration TIMEOUT ${qcar_timeout_180} SKIP_RETURN_CODE 77)
# The live view's HTTP server under hostile requests (Host, bodies, methods, ranges, made-up runs).
add_test(NAME live_server_limits
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/live_server_limits.sh $<TARGET_FILE_DIR:qcar>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/live_server_limits_work)
set_tests_properties(live_server_limits PROPERTIES LABELS integration TIMEOUT ${qcar_timeout_60} SKIP_RETURN_CODE 77)
# qcar report --html: static pages that open from the file system, bounded.
add_test(NAME report_html
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/report_html.sh $<TARGET_FILE_DIR:qcar> ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/report_html_work)
set_tests_properties(report_html PROPERTIES LABELS integration TIMEOUT ${qcar_timeout_180} SKIP_RETURN_CODE 77)

# A Fast DDS controller and observer in runs of Cyclone participants (examples/fastdds).
if(TARGET fastdds_controller)
  add_test(NAME fastdds_interop
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/fastdds_interop.sh $<TARGET_FILE_DIR:qcar>
                   ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/fastdds_interop_work)
  set_tests_properties(fastdds_interop PROPERTIES LABELS integration TIMEOUT ${qcar_timeout_300})
endif()

# Every benchmark, briefly (the full run: bench/run.sh). It checks that they
# run and print their tables, not their numbers.
add_test(NAME bench_smoke
         COMMAND bash ${PROJECT_SOURCE_DIR}/bench/run.sh --smoke --bin $<TARGET_FILE_DIR:qcar>)
# Passes on the script's exit code alone: it fails (set -e) on any part that
# fails, down to the last table's rows.
set_tests_properties(bench_smoke PROPERTIES LABELS bench TIMEOUT ${qcar_timeout_300} RUN_SERIAL TRUE)
# The UDP-drop measurement of #17 (bench/udp_drops.sh), one short run per machine state.
add_test(NAME bench_udp_drops_smoke
         COMMAND bash ${PROJECT_SOURCE_DIR}/bench/udp_drops.sh $<TARGET_FILE_DIR:qcar> 1 0.5)
set_tests_properties(bench_udp_drops_smoke PROPERTIES LABELS bench TIMEOUT ${qcar_timeout_120} RUN_SERIAL TRUE
                     SKIP_RETURN_CODE 77)
# The folders include each other one way only (docs/architecture.md).
add_test(NAME folder_dependencies
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_folder_dependencies.py ${PROJECT_SOURCE_DIR})
set_tests_properties(folder_dependencies PROPERTIES LABELS unit TIMEOUT ${qcar_timeout_60})
# The product configures with the paper's set of packages alone (#22).
add_test(NAME paper_set_configures
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/paper_set_configures.sh ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/paper_set_configures_work)
set_tests_properties(paper_set_configures PROPERTIES LABELS unit TIMEOUT ${qcar_timeout_60})
# No product file over 450 lines, no folder over a quarter of the lines (#19).
add_test(NAME product_shape
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_product_shape.py ${PROJECT_SOURCE_DIR})
set_tests_properties(product_shape PROPERTIES LABELS unit TIMEOUT ${qcar_timeout_60})
# Short smoke version of the soak test (the full one: bench/soak.sh, 1 000 000 steps).
add_test(NAME bench_soak_smoke
         COMMAND bash ${PROJECT_SOURCE_DIR}/bench/soak.sh --steps 1000000 --interval 0.5 --max-slowdown 3
                 --bin $<TARGET_FILE_DIR:qcar>)
set_tests_properties(bench_soak_smoke PROPERTIES LABELS bench TIMEOUT ${qcar_timeout_300} RUN_SERIAL TRUE)

add_test(NAME install_smoke
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/install_smoke.sh ${PROJECT_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/install_smoke_work)
set_tests_properties(install_smoke PROPERTIES LABELS integration TIMEOUT ${qcar_timeout_300})

# The .deb packages: built, resolved by apt, installed (or unpacked), run.
add_test(NAME deb_package
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/deb_package.sh ${PROJECT_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/deb_package_work)
set_tests_properties(deb_package PROPERTIES LABELS package TIMEOUT ${qcar_timeout_300})

if(QCAR_FUZZ)
  add_subdirectory(fuzz)
endif()
