# Benchmarks: Google Benchmark for the in-process engine; bench/*.sh for the
# distributed ones. bench/run.sh runs them all and prints one table.
find_package(benchmark QUIET)  # in the test set of packages (deploy/install-deps.sh test)
if(benchmark_FOUND)
  add_executable(qcar_engine_bench engine_bench.cpp)
  target_link_libraries(qcar_engine_bench PRIVATE qcar_results benchmark::benchmark qcar_warnings)
  target_compile_definitions(qcar_engine_bench PRIVATE QCAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
else()
  message(STATUS "Google Benchmark not found: qcar_engine_bench is not built (bash deploy/install-deps.sh test)")
endif()

add_executable(qcar_dds_ring dds_ring.cpp)
target_link_libraries(qcar_dds_ring PRIVATE qcar_dds qcar_warnings)
