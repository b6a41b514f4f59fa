#include "contact_scalar.hpp"
#include "dispatch.hpp"
#include "kernels.hpp"

namespace qs {

namespace {

template <RollingModel R, bool Friction, bool Damping>
void pair_loop(const Particles& p, const Domain& dom, const MaterialTable& mt, const KernelParams& kp, PairList& pl) {
  const double L[3] = {dom.length(0), dom.length(1), dom.length(2)};
  const double K_r = kp.rolling_stiffness_for(R);
  const std::size_t nt = static_cast<std::size_t>(mt.ntypes());
  const PairConstants* pc = mt.constants_data();
  const std::int64_t n = static_cast<std::int64_t>(pl.size());
  // Contacts are independent: any thread count gives the same bits.
#pragma omp parallel for schedule(static) if (n > kp.parallel_min)
  for (std::int64_t k = 0; k < n; ++k)
    detail::pair_contact<R, Friction, Damping>(p, L, pc, nt, kp, K_r, pl, static_cast<std::size_t>(k));
}

}  // namespace

KernelFeatures kernel_features(const MaterialTable& mt) {
  bool friction = false, damping = false, rolling = false;
  for (int a = 0; a < mt.ntypes(); ++a)
    for (int b = 0; b < mt.ntypes(); ++b) {
      const PairConstants& c = mt.constants(a, b);
      friction = friction || c.mu > 0.0;
      damping = damping || c.beta != 0.0;
      rolling = rolling || c.mu_r > 0.0;
    }
  return {friction, damping, rolling};
}

void pair_forces(const Particles& p, const Domain& dom, const MaterialTable& mt, const KernelParams& kp, PairList& pl) {
  detail::dispatch_model(kp, [&]<RollingModel R, bool Fr, bool Da>() { pair_loop<R, Fr, Da>(p, dom, mt, kp, pl); });
}

}  // namespace qs
