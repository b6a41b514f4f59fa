// The SIMD kernels are compiled once per x86-64 level, each in its own translation
// unit with its own instruction-set flags (kernels/CMakeLists.txt), and one is chosen
// at run time (simd_dispatch.cpp). Every inline function and template the kernels
// share with those units lives in an inline namespace named after the level
// (QS_KERNEL_ARCH_NS, "base" outside the SIMD units), so that the linker can never
// merge an AVX-512 copy of, say, detail::pair_contact into the SSE2 kernels: each
// level's machine code stays its own. Callers write model::hertz(...) as before.
#pragma once
#ifndef QS_KERNEL_ARCH_NS
#define QS_KERNEL_ARCH_NS base
#endif
