// Run-time choice of the SIMD kernels' level (kernels.hpp). Compiled with the
// baseline flags: nothing here may use an instruction the oldest level lacks.
#include <cstdlib>
#include <string>
#include <vector>

#include "kernels.hpp"
#include "state/error.hpp"

// The levels built in (kernels/CMakeLists.txt defines QS_SIMD_LEVEL_<name>).
#define QS_DECLARE_LEVEL(level)     \
  namespace qs::simd_level::level { \
  SimdKernels kernels();            \
  }
#ifdef QS_SIMD_LEVEL_native
QS_DECLARE_LEVEL(native)
#endif
#ifdef QS_SIMD_LEVEL_avx512
QS_DECLARE_LEVEL(avx512)
#endif
#ifdef QS_SIMD_LEVEL_avx2
QS_DECLARE_LEVEL(avx2)
#endif
#ifdef QS_SIMD_LEVEL_sse2
QS_DECLARE_LEVEL(sse2)
#endif

namespace qs {

namespace {

struct Level {
  const char* short_name;
  SimdKernels k;
  bool supported;
};

// Best first. AVX-512: the subsets xsimd's avx512bw level and its flags use
// (F, CD, DQ, BW, VL); __builtin_cpu_supports also checks that the OS saves the
// registers (XCR0).
std::vector<Level> built_levels() {
  std::vector<Level> v;
#ifdef QS_SIMD_LEVEL_native
  v.push_back({"native", simd_level::native::kernels(), true});
#endif
#ifdef QS_SIMD_LEVEL_avx512
  v.push_back({"avx512", simd_level::avx512::kernels(),
               __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512cd") &&
                   __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw") &&
                   __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx2") &&
                   __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi2")});
#endif
#ifdef QS_SIMD_LEVEL_avx2
  v.push_back({"avx2", simd_level::avx2::kernels(),
               __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi2")});
#endif
#ifdef QS_SIMD_LEVEL_sse2
  v.push_back({"sse2", simd_level::sse2::kernels(), true});  // x86-64 baseline
#endif
  return v;
}

const std::vector<Level>& levels() {
  static const std::vector<Level> v = built_levels();
  return v;
}

const SimdKernels* chosen = nullptr;

std::string available_names() {
  std::string s;
  for (const Level& l : levels())
    if (l.supported) s += (s.empty() ? "" : ", ") + std::string(l.short_name) + " (" + l.k.name + ")";
  return s;
}

const SimdKernels& best() {
  for (const Level& l : levels())
    if (l.supported) return l.k;
  throw Error("no SIMD kernel level of this build runs on this CPU");  // unreachable: sse2 always does
}

}  // namespace

void select_simd_arch(const std::string& name) {
  for (const Level& l : levels()) {
    if (name != l.short_name && name != l.k.name) continue;
    if (!l.supported)
      throw Error("SIMD level '" + name + "': this CPU does not support it (it supports: " + available_names() + ")");
    chosen = &l.k;
    return;
  }
  throw Error("SIMD level '" + name + "' is not built into this binary (available here: " + available_names() + ")");
}

void select_simd_from_environment() {
  const char* env = std::getenv("QS_SIMD");
  if (env == nullptr || *env == '\0') return;
  try {
    select_simd_arch(env);
  } catch (const Error& e) {
    throw Error(std::string("environment variable QS_SIMD: ") + e.what());
  }
}

const SimdKernels& simd_kernels() {
  if (chosen == nullptr) {
    select_simd_from_environment();
    if (chosen == nullptr) chosen = &best();
  }
  return *chosen;
}

const char* simd_arch_name() { return simd_kernels().name; }
std::size_t simd_width() { return simd_kernels().width; }

std::vector<SimdKernels> simd_levels() {
  std::vector<SimdKernels> v;
  for (const Level& l : levels())
    if (l.supported) v.push_back(l.k);
  return v;
}

void pair_forces_simd(const Particles& p, const Domain& dom, const MaterialTable& mt, const KernelParams& kp,
                      PairList& pl) {
  simd_kernels().pair(p, dom, mt, kp, pl);
}

void wall_forces_simd(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
                      const KernelParams& kp, WallContactList& wl) {
  simd_kernels().wall(p, walls, mt, kp, wl);
}

}  // namespace qs
