# libFuzzer targets (QCAR_FUZZ=ON, Clang, with ASan and UBSan). Each is also
# a CTest test (label fuzz) that fuzzes for QCAR_FUZZ_SECONDS from the seed
# corpus in corpus/<target>; new inputs go to the build tree, and findings
# (crash-*, leak-*, timeout-*) to ${CMAKE_CURRENT_BINARY_DIR}.
set(QCAR_FUZZ_SECONDS 30 CACHE STRING "Seconds each fuzz test runs")
foreach(target scenario override csv)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE qcar_common)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus_${target})
  add_test(NAME fuzz_${target}
           COMMAND ${CMAKE_COMMAND} -E env bash -c
             "mkdir -p '${work}' && exec \"$0\" -max_total_time=${QCAR_FUZZ_SECONDS} -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix='${CMAKE_CURRENT_BINARY_DIR}/' '${work}' '${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target}'"
             $<TARGET_FILE:fuzz_${target}>)
  set_tests_properties(fuzz_${target} PROPERTIES LABELS fuzz TIMEOUT 600)
endforeach()
