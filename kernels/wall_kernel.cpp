#include "contact_scalar.hpp"
#include "kernels.hpp"

namespace qs {

namespace {

template <RollingModel R, bool Friction, bool Damping>
void wall_loop(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
               const KernelParams& kp, WallContactList& wl) {
  const double K_r = (R == RollingModel::Epsd) ? 2.25 : kp.rolling_stiffness;
  const std::int64_t n = static_cast<std::int64_t>(wl.size());
#pragma omp parallel for schedule(static) if (n > kp.parallel_min)
  for (std::int64_t k = 0; k < n; ++k)
    detail::wall_contact<R, Friction, Damping>(p, walls, mt, kp, K_r, wl, static_cast<std::size_t>(k));
}

template <RollingModel R>
void dispatch_flags(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
                    const KernelParams& kp, WallContactList& wl) {
  if (kp.friction) {
    if (kp.damping) wall_loop<R, true, true>(p, walls, mt, kp, wl);
    else wall_loop<R, true, false>(p, walls, mt, kp, wl);
  } else {
    if (kp.damping) wall_loop<R, false, true>(p, walls, mt, kp, wl);
    else wall_loop<R, false, false>(p, walls, mt, kp, wl);
  }
}

}  // namespace

void wall_forces(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
                 const KernelParams& kp, WallContactList& wl) {
  switch (kp.rolling) {
    case RollingModel::None: return dispatch_flags<RollingModel::None>(p, walls, mt, kp, wl);
    case RollingModel::Epsd: return dispatch_flags<RollingModel::Epsd>(p, walls, mt, kp, wl);
    case RollingModel::Epsd2: return dispatch_flags<RollingModel::Epsd2>(p, walls, mt, kp, wl);
    case RollingModel::Epsd3: return dispatch_flags<RollingModel::Epsd3>(p, walls, mt, kp, wl);
  }
}

}  // namespace qs
