# Contact kernels (scalar reference and xsimd): they read state/ and nothing else of ours.
#
# The SIMD kernels (pair_kernel_simd.cpp) are compiled once per x86-64 level, each an
# object library with its own instruction-set flags and its own namespace
# (kernels/arch.hpp); simd_dispatch.cpp picks the best level the CPU supports at run
# time. Everything else is compiled for the x86-64 baseline, so the binary runs on any
# x86-64. QS_NATIVE=ON compiles everything for the build machine and one level.
if(QS_NATIVE)
  set(QS_SIMD_LEVELS native)
else()
  set(QS_SIMD_LEVELS avx512 avx2 sse2)
endif()
set(QS_SIMD_FLAGS_native "")
set(QS_SIMD_FLAGS_sse2 "")
set(QS_SIMD_FLAGS_avx2 -mavx2 -mfma -mbmi -mbmi2 -mlzcnt -mpopcnt -mf16c)
set(QS_SIMD_FLAGS_avx512 ${QS_SIMD_FLAGS_avx2} -mavx512f -mavx512cd -mavx512dq -mavx512bw -mavx512vl)
set(QS_SIMD_LEVELS ${QS_SIMD_LEVELS} PARENT_SCOPE)

add_library(quicksand_kernels STATIC pair_kernel.cpp wall_kernel.cpp simd_dispatch.cpp)
target_include_directories(quicksand_kernels SYSTEM PUBLIC ${XSIMD_INCLUDE})
target_link_libraries(quicksand_kernels PUBLIC quicksand_state OpenMP::OpenMP_CXX)
foreach(level IN LISTS QS_SIMD_LEVELS)
  add_library(quicksand_simd_${level} OBJECT pair_kernel_simd.cpp)
  target_compile_definitions(quicksand_simd_${level} PRIVATE QS_KERNEL_ARCH_NS=${level})
  target_compile_options(quicksand_simd_${level} PRIVATE ${QS_SIMD_FLAGS_${level}})
  target_include_directories(quicksand_simd_${level} SYSTEM PRIVATE ${XSIMD_INCLUDE})
  target_link_libraries(quicksand_simd_${level} PRIVATE quicksand_state OpenMP::OpenMP_CXX)
  target_sources(quicksand_kernels PRIVATE $<TARGET_OBJECTS:quicksand_simd_${level}>)
  target_compile_definitions(quicksand_kernels PRIVATE QS_SIMD_LEVEL_${level})
endforeach()
message(STATUS "quicksand: SIMD kernel levels ${QS_SIMD_LEVELS} (chosen at run time; QS_SIMD forces one)")
