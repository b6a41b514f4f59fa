# Benchmarks: not part of the tests (docs/performance.md).
add_executable(qs_bench qs_bench.cpp)
target_link_libraries(qs_bench PRIVATE quicksand_app)
find_package(benchmark REQUIRED)
add_executable(qs_bench_kernels bench_kernels.cpp)
target_link_libraries(qs_bench_kernels PRIVATE quicksand_app benchmark::benchmark)
set_target_properties(qs_bench qs_bench_kernels PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})  # build/qs_bench
