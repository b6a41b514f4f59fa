// xsimd flavour of the particle-pair and particle-wall kernels (placeholder: calls
// the scalar reference until the vector code lands).
#include <xsimd/xsimd.hpp>

#include "kernels.hpp"

namespace qs {

const char* simd_arch_name() { return xsimd::default_arch::name(); }
std::size_t simd_width() { return xsimd::batch<double>::size; }

void pair_forces_simd(const Particles& p, const Domain& dom, const MaterialTable& mt, const KernelParams& kp,
                      PairList& pl) {
  pair_forces(p, dom, mt, kp, pl);
}

void wall_forces_simd(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
                      const KernelParams& kp, WallContactList& wl) {
  wall_forces(p, walls, mt, kp, wl);
}

}  // namespace qs
