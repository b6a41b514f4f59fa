// The contact model of LIGGGHTS 3.8.0 `pair_style gran model hertz tangential history
// rolling_friction epsd3` (and its epsd / epsd2 siblings), as stateless inline
// functions shared by the scalar particle-pair and particle-wall kernels and by the
// SIMD kernels' scalar tails (contact_model_simd.hpp is their per-lane twin).
// Expression order follows LIGGGHTS so that rounding matches.
//
// Conventions (docs/engine.md): n points from j (or the wall) into
// i; v_n = (v_i - v_j) . n < 0 while approaching; forces are those on i; SI units.
#pragma once
#include <cmath>

#include "arch.hpp"
#include "state/materials.hpp"
#include "state/vec3.hpp"

namespace qs::model {
inline namespace QS_KERNEL_ARCH_NS {

struct Normal {
  double Fn, kn, kt, gammat;
};

// Hertz normal force with restitution damping (LIGGGHTS normal_model_hertz).
//   s = sqrt(R* delta); S_n = 2 Y* s; k_n = 4/3 Y* s; k_t = S_t = 8 G* s;
//   gamma_{n,t} = -2 sqrt(5/6) beta sqrt(S_{n,t} m*);  F_n = k_n delta - gamma_n v_n.
// F_n is not clipped (limitForce off): it may turn slightly attractive at the end of
// unloading, exactly as in LIGGGHTS.   ~ 14 flops + 3 sqrt
// Damping = false drops the dashpots (every e = 1, beta = 0): the same bits.
inline constexpr double kSqrtFiveOverSix = 0.91287092917527685576161630466800355658790782499663875;
template <bool Damping = true>
inline Normal hertz(const PairConstants& c, double reff, double meff, double deltan, double vn) {
  const double sqrtval = std::sqrt(reff * deltan);
  const double St = 8. * c.Geff * sqrtval;
  const double kn = 4. / 3. * c.Yeff * sqrtval;
  if constexpr (Damping) {
    const double Sn = 2. * c.Yeff * sqrtval;
    const double gamman = -2. * kSqrtFiveOverSix * c.beta * std::sqrt(Sn * meff);
    const double gammat = -2. * kSqrtFiveOverSix * c.beta * std::sqrt(St * meff);
    const double Fn = -gamman * vn + kn * deltan;
    return {Fn, kn, St, gammat};
  } else {
    (void)meff;
    (void)vn;
    return {kn * deltan, kn, St, 0.0};
  }
}

// History tangential spring with a Coulomb limit (LIGGGHTS tangential_model_history).
// `update` is false for a set-up re-evaluation (no increment, no projection).
// Returns the tangential force on i; updates the spring s in place.   ~ 40 flops
template <bool Damping = true>
inline Vec3 tangential(Vec3& s, Vec3 vtr, Vec3 en, double dt, double kt, double gammat, double mu, double Fn,
                       bool update) {
  if (update) {
    s.x += vtr.x * dt;
    s.y += vtr.y * dt;
    s.z += vtr.z * dt;
    const double rsht = s.x * en.x + s.y * en.y + s.z * en.z;
    s.x -= rsht * en.x;
    s.y -= rsht * en.y;
    s.z -= rsht * en.z;
  }
  const double shrmag = std::sqrt(s.x * s.x + s.y * s.y + s.z * s.z);
  Vec3 Ft{-(kt * s.x), -(kt * s.y), -(kt * s.z)};
  const double Ft_shear = kt * shrmag;  // the spring alone is tested
  const double Ft_friction = mu * std::fabs(Fn);
  if (Ft_shear > Ft_friction) {  // sliding: cap, store the capped spring, no dashpot
    if (shrmag != 0.0) {
      const double ratio = Ft_friction / Ft_shear;
      Ft.x *= ratio;
      Ft.y *= ratio;
      Ft.z *= ratio;
      s.x = -Ft.x / kt;
      s.y = -Ft.y / kt;
      s.z = -Ft.z / kt;
    } else {
      Ft = {};
    }
  } else if constexpr (Damping) {  // sticking: spring plus tangential dashpot
    Ft.x -= gammat * vtr.x;
    Ft.y -= gammat * vtr.y;
    Ft.z -= gammat * vtr.z;
  } else {
    (void)gammat;
  }
  return Ft;
}

// Rolling resistance (LIGGGHTS rolling_model_epsd3 and siblings). `wr` is the
// relative spin used by the model (w_i - w_j for pairs; the wall quirk for walls).
//   EPSD3: k_r = K_r k_n mu_r^2 R*^2, dashpot eta_r 2 sqrt(I_r k_r) added after storing;
//   EPSD:  the same with K_r = kEpsdRollingStiffness = 2.25 (the caller passes it:
//   KernelParams::rolling_stiffness_for); EPSD2: k_r = k_t R*^2, no dashpot.
// Returns M: tau_i -= M, tau_j += M. Updates the stored torque Mh.   ~ 35 flops
template <class T>
struct RollingInput {  // one contact's (T = double) or one batch's (T = an xsimd batch)
  T kn, kt;            // the normal model's stiffness and the tangential one (N/m)
  T reff, Fn;          // R* (m) and the normal force (N)
  T I_r;               // the rolling dashpot's inertia (kRollingInertiaFactor, kg m^2)
  T mu_r, eta_r;       // the pair's rolling friction and viscous damping coefficients
};
template <RollingModel R>
inline Vec3 rolling(Vec3& Mh, Vec3 wr, Vec3 en, double dt, double K_r, const RollingInput<double>& in) {
  const double kn = in.kn, kt = in.kt, reff = in.reff, Fn = in.Fn, I_r = in.I_r, mu_r = in.mu_r, eta_r = in.eta_r;
  const double wr_dot = wr.x * en.x + wr.y * en.y + wr.z * en.z;
  const Vec3 wt{wr.x - en.x * wr_dot, wr.y - en.y * wr_dot, wr.z - en.z * wr_dot};
  double kr;
  if constexpr (R == RollingModel::Epsd2) {
    kr = kt * reff * reff;
    (void)kn;
    (void)K_r;
  } else {
    kr = K_r * kn * mu_r * mu_r * reff * reff;
    (void)kt;
  }
  const double dtkr = dt * kr;
  Vec3 M{Mh.x + wt.x * dtkr, Mh.y + wt.y * dtkr, Mh.z + wt.z * dtkr};
  const double mag = std::sqrt(M.x * M.x + M.y * M.y + M.z * M.z);
  const double Mmax = std::fabs(Fn) * reff * mu_r;
  if (mag > Mmax) {
    const double factor = Mmax / mag;
    M.x *= factor;
    M.y *= factor;
    M.z *= factor;
    Mh = M;
  } else {
    Mh = M;
    if constexpr (R != RollingModel::Epsd2) {
      const double coef = eta_r * 2 * std::sqrt(I_r * kr);
      M.x += coef * wt.x;
      M.y += coef * wt.y;
      M.z += coef * wt.z;
    } else {
      (void)I_r;
      (void)eta_r;
    }
  }
  return M;
}

}  // namespace QS_KERNEL_ARCH_NS
}  // namespace qs::model
