// Scalar reference kernels: particle-pair and particle-wall contact forces over the
// contact lists. They write per-contact forces and torques into the lists; the
// engine then gathers them onto particles in a fixed order. These kernels are the
// reference that vectorised ones are tested against. No I/O, no allocation.
#pragma once
#include <cstddef>
#include <string>
#include <vector>

#include "state/contacts.hpp"
#include "state/domain.hpp"
#include "state/materials.hpp"
#include "state/particles.hpp"
#include "state/walls.hpp"

namespace qs {

// Bytes per particle of the SIMD pair kernel's packed copy of the particle state (one
// 96-byte record each, kept by the calling thread and refreshed every evaluation;
// System::memory_use counts it).
inline constexpr std::size_t kSimdPackedBytesPerParticle = 96;

struct KernelParams {
  double dt = 0;
  bool update_history = true;  // false for a set-up re-evaluation (nothing stored)
  HistoryLifetime lifetime = HistoryLifetime::Contact;
  RollingModel rolling = RollingModel::Epsd3;
  double rolling_stiffness = kDefaultRollingStiffness;  // K_r (EPSD3)
  // The K_r a kernel uses for rolling model R: EPSD's fixed value, else the one set
  // (EPSD3 reads it; None and EPSD2 have no rolling spring of this form).
  double rolling_stiffness_for(RollingModel R) const {
    return R == RollingModel::Epsd ? kEpsdRollingStiffness : rolling_stiffness;
  }
  // What the scene needs, chosen once per run (template flags, not per-contact
  // branches). Off only when no type pair uses it: friction = some mu > 0,
  // damping = some e < 1; rolling = None when every mu_r = 0. Each light variant gives
  // the same bits as the full kernel on such scenes (up to the sign of zero terms).
  bool friction = true;
  bool damping = true;
  // Loops shorter than this run on one thread: forking a team for a few thousand
  // cheap iterations costs more than it saves (far more on a loaded machine). The
  // default scene (1500 particles, ~7000 listed pairs) took 35.9 s on 2 threads with
  // 4096 and 28.3 s with 8192, the same as on 1 thread. The results do not depend on
  // it (every loop is deterministic for any thread count).
  std::int64_t parallel_min = 8192;
};

// What the material table needs (see KernelParams), decided once per run.
struct KernelFeatures {
  bool friction = true, damping = true, rolling = true;
};
KernelFeatures kernel_features(const MaterialTable& mt);

void pair_forces(const Particles& p, const Domain& dom, const MaterialTable& mt, const KernelParams& kp, PairList& pl);

void wall_forces(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt, const KernelParams& kp,
                 WallContactList& wl);

// SIMD (xsimd) flavours of the same kernels; they agree with the scalar reference bit
// for bit (tests/test_simd_kernels.cpp). The default build compiles them for three
// x86-64 levels (SSE2, AVX2 + FMA, AVX-512) and runs the best one this CPU supports;
// QS_NATIVE=ON builds one level, for the build machine. QS_SIMD (environment) or
// select_simd_arch forces a level.
void pair_forces_simd(const Particles& p, const Domain& dom, const MaterialTable& mt, const KernelParams& kp,
                      PairList& pl);
void wall_forces_simd(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
                      const KernelParams& kp, WallContactList& wl);

// One level's kernels (one per SIMD translation unit).
struct SimdKernels {
  const char* name = "";  // xsimd's name of the architecture: "sse2", "fma3+avx2", "avx512bw"
  std::size_t width = 1;  // doubles per batch
  void (*pair)(const Particles&, const Domain&, const MaterialTable&, const KernelParams&, PairList&) = nullptr;
  void (*wall)(const Particles&, const std::vector<Wall>&, const MaterialTable&, const KernelParams&,
               WallContactList&) = nullptr;
};
// The level in use: QS_SIMD's if set (checked on first use), else the best this CPU
// supports.
const SimdKernels& simd_kernels();
const char* simd_arch_name();  // simd_kernels().name
std::size_t simd_width();      // simd_kernels().width
// The levels built into this binary that this CPU can run, best first.
std::vector<SimdKernels> simd_levels();
// Picks a level by name ("sse2", "avx2", "avx512": the short names, or xsimd's
// names as printed); throws qs::Error naming it and the available ones if it is
// unknown, not built in, or not supported by this CPU. Not thread-safe: call it
// before a run, not during one.
void select_simd_arch(const std::string& name);
// Applies QS_SIMD if it is set (the front end calls it at start, so a bad value is an
// error before any work); no-op otherwise.
void select_simd_from_environment();

}  // namespace qs
