# Benchmarks: Google Benchmark for the in-process engine; bench/*.sh for the
# distributed ones. bench/run.sh runs them all and prints one table.
find_package(benchmark REQUIRED)
add_executable(qcar_engine_bench engine_bench.cpp)
target_link_libraries(qcar_engine_bench PRIVATE qcar_results benchmark::benchmark qcar_warnings)
target_compile_definitions(qcar_engine_bench PRIVATE QCAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(qcar_dds_ring dds_ring.cpp)
target_link_libraries(qcar_dds_ring PRIVATE qcar_dds qcar_warnings)
