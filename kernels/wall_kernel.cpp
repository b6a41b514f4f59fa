#include "contact_scalar.hpp"
#include "dispatch.hpp"
#include "kernels.hpp"

namespace qs {

namespace {

template <RollingModel R, bool Friction, bool Damping>
void wall_loop(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt, const KernelParams& kp,
               WallContactList& wl) {
  const double K_r = kp.rolling_stiffness_for(R);
  const std::int64_t n = static_cast<std::int64_t>(wl.size());
#pragma omp parallel for schedule(static) if (n > kp.parallel_min)
  for (std::int64_t k = 0; k < n; ++k)
    detail::wall_contact<R, Friction, Damping>(p, walls, mt, kp, K_r, wl, static_cast<std::size_t>(k));
}

}  // namespace

void wall_forces(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt, const KernelParams& kp,
                 WallContactList& wl) {
  detail::dispatch_model(kp, [&]<RollingModel R, bool Fr, bool Da>() { wall_loop<R, Fr, Da>(p, walls, mt, kp, wl); });
}

}  // namespace qs
