// Scalar reference kernels: particle-pair and particle-wall contact forces over the
// contact lists. They write per-contact forces and torques into the lists; the
// engine then gathers them onto particles in a fixed order. These kernels are the
// reference that vectorised ones are tested against. No I/O, no allocation.
#pragma once
#include <vector>

#include "../engine/contacts.hpp"
#include "../engine/domain.hpp"
#include "../engine/materials.hpp"
#include "../engine/particles.hpp"
#include "../engine/walls.hpp"

namespace qs {

struct KernelParams {
  double dt = 0;
  bool update_history = true;  // false for a set-up re-evaluation (nothing stored)
  HistoryLifetime lifetime = HistoryLifetime::Contact;
  RollingModel rolling = RollingModel::Epsd3;
  double rolling_stiffness = 2.25;  // K_r (EPSD3)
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
  // Write the pairs' j-side records (PairList::jside) with non-temporal full-line
  // stores (AVX-512 builds; elsewhere ignored; a template flag of the pair loop). A
  // record is read back only by the force sums after the whole pair loop, so once the
  // step's data outgrow the cache it is gone from it by then: streaming saves reading
  // each line in before it is overwritten. For short lists, where it would still be
  // cached, it costs. No effect on values. docs/performance.md "Scaling": 145-163 ->
  // 117-132 ns per particle-step from 59319 to 1.1e6 spheres, 82-87 -> 95 at 2197
  // (hence System's stream_min_pairs).
  bool stream_jside = false;
};

// What the material table needs (see KernelParams), decided once per run.
struct KernelFeatures {
  bool friction = true, damping = true, rolling = true;
};
KernelFeatures kernel_features(const MaterialTable& mt);

void pair_forces(const Particles& p, const Domain& dom, const MaterialTable& mt,
                 const KernelParams& kp, PairList& pl);

void wall_forces(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
                 const KernelParams& kp, WallContactList& wl);

// SIMD (xsimd) flavours of the same kernels, for the architecture the build targets;
// they agree with the scalar reference bit for bit (tests/test_simd_kernels.cpp).
void pair_forces_simd(const Particles& p, const Domain& dom, const MaterialTable& mt,
                      const KernelParams& kp, PairList& pl);
void wall_forces_simd(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
                      const KernelParams& kp, WallContactList& wl);
// Name of the SIMD architecture compiled in ("avx512bw", "avx2", "sse2", ...).
const char* simd_arch_name();
std::size_t simd_width();

}  // namespace qs
