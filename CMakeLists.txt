cmake_minimum_required(VERSION 3.20)
project(quicksand VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(QS_NATIVE "Compile for the build machine's CPU (-march=native): picks the SIMD architecture of the kernels" ON)
option(QS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(QS_BUILD_TESTS "Build the GoogleTest suite" ON)

add_compile_options(-Wall -Wextra)
if(QS_NATIVE)
  add_compile_options(-march=native)
endif()
if(QS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()
# Bitwise agreement with LIGGGHTS and across builds: no fused multiply-add contraction.
add_compile_options(-ffp-contract=off)

find_package(fmt REQUIRED)
find_package(OpenMP REQUIRED)
find_path(XSIMD_INCLUDE xsimd/xsimd.hpp REQUIRED)  # header-only; its CMake package wants xtl
find_package(CLI11 CONFIG QUIET)
find_path(TOML11_INCLUDE toml.hpp REQUIRED)
find_path(CLI11_INCLUDE CLI/CLI.hpp REQUIRED)

# The git revision, read at every build (cmake/revision.cmake), not only at configure time.
set(QS_REVISION_HEADER ${CMAKE_BINARY_DIR}/generated/qs_revision.hpp)
add_custom_target(qs_revision ALL
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${QS_REVISION_HEADER} -P ${CMAKE_SOURCE_DIR}/cmake/revision.cmake
  BYPRODUCTS ${QS_REVISION_HEADER}
  COMMENT "git revision")

# Engine and kernels: no files, no command line.
add_library(quicksand_core STATIC
  engine/particles.cpp engine/domain.cpp engine/materials.cpp engine/contacts.cpp
  engine/neighbor.cpp engine/system.cpp engine/guards.cpp
  kernels/pair_kernel.cpp kernels/wall_kernel.cpp kernels/pair_kernel_simd.cpp)
target_include_directories(quicksand_core PUBLIC ${CMAKE_SOURCE_DIR})
target_include_directories(quicksand_core SYSTEM PUBLIC ${XSIMD_INCLUDE})
target_link_libraries(quicksand_core PUBLIC OpenMP::OpenMP_CXX)

# HDF5 checkpoints (docs/checkpoint-format.md).
enable_language(C)  # FindHDF5 probes the compiler wrapper with a C file
find_package(HDF5 REQUIRED COMPONENTS C)
add_library(quicksand_checkpoint STATIC checkpoint/checkpoint.cpp)
target_include_directories(quicksand_checkpoint PUBLIC ${CMAKE_SOURCE_DIR})
target_include_directories(quicksand_checkpoint SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(quicksand_checkpoint PRIVATE ${HDF5_DEFINITIONS})
target_link_libraries(quicksand_checkpoint PUBLIC quicksand_core PRIVATE ${HDF5_LIBRARIES})
target_sources(quicksand_checkpoint PRIVATE checkpoint/config.cpp)
target_include_directories(quicksand_checkpoint SYSTEM PRIVATE ${TOML11_INCLUDE})

# The study's protocols: sample generation, servo-controlled preparation (PA/PB/PC),
# cyclic simple shear. No file parsing here (app/case.cpp reads case files).
add_library(quicksand_protocols STATIC protocols/psd.cpp protocols/sample.cpp protocols/state.cpp
  protocols/measure.cpp protocols/runner.cpp protocols/preparation.cpp protocols/shear.cpp)
target_include_directories(quicksand_protocols PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(quicksand_protocols PUBLIC quicksand_core quicksand_checkpoint quicksand_analysis fmt::fmt)

# Scene files and the LIGGGHTS bridge (the front end's library, used by tests too).
add_library(quicksand_app STATIC app/scene.cpp app/liggghts_bridge.cpp app/run.cpp app/case.cpp app/protocol_cmd.cpp)
target_include_directories(quicksand_app PUBLIC ${CMAKE_SOURCE_DIR} ${TOML11_INCLUDE} ${CLI11_INCLUDE})
target_compile_definitions(quicksand_app PUBLIC QS_VERSION="${PROJECT_VERSION}")
target_include_directories(quicksand_app PUBLIC ${CMAKE_BINARY_DIR}/generated)
add_dependencies(quicksand_app qs_revision)
target_link_libraries(quicksand_app PUBLIC quicksand_core quicksand_checkpoint quicksand_protocols fmt::fmt)

# Analysis: measures, shear series, campaign summaries and figures (docs/analysis.md).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
add_library(quicksand_analysis STATIC
  analysis/h5io.cpp analysis/series.cpp analysis/measures.cpp analysis/cycles.cpp analysis/fits.cpp
  analysis/campaign.cpp)
target_include_directories(quicksand_analysis PUBLIC ${CMAKE_SOURCE_DIR})
target_include_directories(quicksand_analysis SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(quicksand_analysis PRIVATE ${HDF5_DEFINITIONS} QS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(quicksand_analysis PUBLIC quicksand_core PRIVATE Eigen3::Eigen fmt::fmt ${HDF5_LIBRARIES})
target_sources(quicksand_app PRIVATE app/analysis_cmd.cpp)
target_link_libraries(quicksand_app PUBLIC quicksand_analysis)
target_sources(quicksand_app PRIVATE app/checkpoint_cmd.cpp app/spawn.cpp app/campaign.cpp app/campaign_mpi.cpp)

# Campaigns across machines (`mpirun -n K quicksand campaign`): OpenMPI is optional;
# without it everything else builds and campaigns run on one machine.
option(QS_MPI "Use MPI for campaigns across machines when it is found" ON)
if(QS_MPI)
  find_package(MPI COMPONENTS CXX)
endif()
if(QS_MPI AND MPI_CXX_FOUND)
  target_compile_definitions(quicksand_app PRIVATE QS_HAVE_MPI)
  target_link_libraries(quicksand_app PRIVATE MPI::MPI_CXX)
  message(STATUS "quicksand: campaigns with MPI (${MPI_CXX_LIBRARY_VERSION_STRING})")
else()
  message(STATUS "quicksand: campaigns without MPI (install libopenmpi-dev for mpirun campaigns)")
endif()

add_executable(quicksand app/main.cpp)
target_link_libraries(quicksand PRIVATE quicksand_app)
add_dependencies(quicksand qs_revision)
# cmake --install build --prefix PREFIX: PREFIX/bin/quicksand finds
# PREFIX/share/quicksand/figures.py (analysis::default_figures_script).
install(TARGETS quicksand RUNTIME DESTINATION bin)
install(FILES analysis/figures.py DESTINATION share/quicksand)

if(QS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# Benchmarks (perf/): not part of the tests.
add_executable(qs_bench perf/qs_bench.cpp)
target_link_libraries(qs_bench PRIVATE quicksand_app)
find_package(benchmark REQUIRED)
add_executable(qs_bench_kernels perf/bench_kernels.cpp)
target_link_libraries(qs_bench_kernels PRIVATE quicksand_app benchmark::benchmark)
