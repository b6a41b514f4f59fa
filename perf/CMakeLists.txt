# Benchmarks: not part of the tests (docs/performance.md).
add_executable(qs_bench qs_bench.cpp)
target_link_libraries(qs_bench PRIVATE quicksand_app)
find_package(benchmark REQUIRED)
add_executable(qs_bench_kernels bench_kernels.cpp)
target_link_libraries(qs_bench_kernels PRIVATE quicksand_app benchmark::benchmark)
# The machine's ceilings (memory bandwidth, FMA peak) for the roofline in docs/performance.md.
add_executable(roofline roofline.cpp)
target_link_libraries(roofline PRIVATE fmt::fmt OpenMP::OpenMP_CXX)
set_target_properties(qs_bench qs_bench_kernels roofline PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})  # build/qs_bench
