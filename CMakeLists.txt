cmake_minimum_required(VERSION 3.20)
project(quicksand VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(QS_NATIVE "Compile everything for the build machine's CPU (-march=native) and one SIMD kernel level; default: a portable x86-64 binary that picks its kernels at run time" OFF)
option(QS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(QS_BUILD_TESTS "Build the GoogleTest suite" ON)

option(QS_WERROR "Treat compiler warnings as errors (CI sets it)" OFF)
add_compile_options(-Wall -Wextra -Wshadow -Wconversion)
if(QS_WERROR)
  add_compile_options(-Werror)
endif()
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

# The layers, each a folder with its own library, linked only downwards (README,
# "Layout"; tests/test_layers.sh checks the includes against the same table):
#   state <- kernels <- engine <- measures <- checkpoint <- protocols, analysis <- app
enable_language(C)  # FindHDF5 probes the compiler wrapper with a C file
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# The Python module (python/, docs/python.md): on when pybind11 and Python 3 are found.
# It links the static libraries into a shared object, so they are built
# position-independent then (no change of results: -ffp-contract=off holds).
# Debian's /usr/bin/python3 (its numpy, h5py, matplotlib) unless Python_EXECUTABLE says.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python COMPONENTS Interpreter Development.Module QUIET)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET)
if(pybind11_FOUND AND Python_FOUND)
  option(QS_PYTHON "Build the quicksand Python module (pybind11)" ON)
else()
  option(QS_PYTHON "Build the quicksand Python module (pybind11)" OFF)
endif()
if(QS_PYTHON)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "QS_PYTHON=ON needs pybind11 (Debian: pybind11-dev)")
  endif()
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

add_subdirectory(state)
add_subdirectory(kernels)
add_subdirectory(engine)
add_subdirectory(measures)
add_subdirectory(checkpoint)
add_subdirectory(protocols)
add_subdirectory(analysis)
add_subdirectory(app)
if(QS_PYTHON)
  add_subdirectory(python)
endif()

if(QS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

add_subdirectory(perf)
