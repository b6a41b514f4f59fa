// The contact model of contact_model.hpp over xsimd batches: one lane per contact.
// Every function performs the same IEEE operations in the same order as its scalar
// twin (no FMA, no reciprocal estimates, no reassociation), so each lane gives the
// scalar result bit for bit. Where the scalar code branches, both sides are computed
// and the lane's side is selected; the selects reproduce the scalar values exactly
// (including `Ft = {}` giving +0). SI units; conventions as in contact_model.hpp.
#pragma once
// GCC 12 reports false -Wmaybe-uninitialized and -Wuninitialized warnings inside the
// AVX-512 intrinsics headers (the _mm512_undefined_pd()
// pass-through operand of e.g. _mm512_sqrt_pd, depending on inlining). The warning
// is attributed to the header's lines, so silencing it while the headers are parsed
// is enough; this header must therefore be the first to include xsimd.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include <xsimd/xsimd.hpp>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#include "contact_model.hpp"

namespace qs::model::simd {
inline namespace QS_KERNEL_ARCH_NS {

template <class B>
struct Vec3B {
  B x, y, z;
};

template <class B>
struct NormalB {
  B Fn, kn, kt, gammat;
};

// Per-lane pair constants (gathered from the material table).
template <class B>
struct PairConstantsB {
  B Yeff, Geff, beta, mu, mu_r, eta_r;
};

// -x as C++ evaluates it for doubles: flips the sign bit (-(+0) = -0). xsimd 8.1's
// unary minus (and xsimd::neg) on AVX-512 computes 0 - x instead, which gives +0 for
// x = +0 and would flip the sign of zero results against the scalar kernels. Use
// flip_sign(), never -x. (Not named neg: argument-dependent lookup would pick
// xsimd::neg, a better match for a batch argument.)
template <class B>
inline B flip_sign(const B& x) {
  return xsimd::bitwise_xor(x, B(-0.0));
}

// `a != b` as C++ evaluates it (true when either is NaN). xsimd 8.1 maps != on
// AVX-512 to _CMP_NEQ_OQ (false for NaN); !(a == b) is right on every arch.
template <class B>
inline auto not_equal(const B& a, const B& b) {
  return !(a == b);
}

// model::hertz, lane-wise.   ~ 14 flops + 3 sqrt
template <bool Damping, class B>
inline NormalB<B> hertz(const PairConstantsB<B>& c, const B& reff, const B& meff, const B& deltan, const B& vn) {
  const B sqrtval = xsimd::sqrt(reff * deltan);
  const B St = B(8.) * c.Geff * sqrtval;
  const B kn = B(4. / 3.) * c.Yeff * sqrtval;
  if constexpr (Damping) {
    const B Sn = B(2.) * c.Yeff * sqrtval;
    const B gamman = B(-2. * kSqrtFiveOverSix) * c.beta * xsimd::sqrt(Sn * meff);
    const B gammat = B(-2. * kSqrtFiveOverSix) * c.beta * xsimd::sqrt(St * meff);
    const B Fn = flip_sign(gamman) * vn + kn * deltan;
    return {Fn, kn, St, gammat};
  } else {
    (void)meff;
    (void)vn;
    return {kn * deltan, kn, St, B(0.0)};
  }
}

// model::tangential, lane-wise. `update` is uniform over the call. Updates s in
// place (the capped spring on sliding lanes) and returns the tangential force.   ~ 45 flops
template <bool Damping, class B>
inline Vec3B<B> tangential(Vec3B<B>& s, const Vec3B<B>& vtr, const Vec3B<B>& en, double dt, const B& kt,
                           const B& gammat, const B& mu, const B& Fn, bool update) {
  if (update) {
    const B bdt(dt);
    s.x = s.x + vtr.x * bdt;
    s.y = s.y + vtr.y * bdt;
    s.z = s.z + vtr.z * bdt;
    const B rsht = s.x * en.x + s.y * en.y + s.z * en.z;
    s.x = s.x - rsht * en.x;
    s.y = s.y - rsht * en.y;
    s.z = s.z - rsht * en.z;
  }
  const B shrmag = xsimd::sqrt(s.x * s.x + s.y * s.y + s.z * s.z);
  const Vec3B<B> Ft{flip_sign(kt * s.x), flip_sign(kt * s.y), flip_sign(kt * s.z)};
  const B Ft_shear = kt * shrmag;
  const B Ft_friction = mu * xsimd::abs(Fn);
  const auto sliding = Ft_shear > Ft_friction;
  const auto rescale = sliding && not_equal(shrmag, B(0.0));
  // Sliding side: cap, then store the capped spring (scalar: Ft = {} if |s| = 0).
  // Skipped (4 divisions) when no lane slides: the selects would discard it.
  const B zero(0.0);
  Vec3B<B> out{zero, zero, zero};
  if (xsimd::any(rescale)) {
    const B ratio = Ft_friction / Ft_shear;
    const Vec3B<B> Fc{Ft.x * ratio, Ft.y * ratio, Ft.z * ratio};
    s.x = xsimd::select(rescale, flip_sign(Fc.x) / kt, s.x);
    s.y = xsimd::select(rescale, flip_sign(Fc.y) / kt, s.y);
    s.z = xsimd::select(rescale, flip_sign(Fc.z) / kt, s.z);
    out = {xsimd::select(rescale, Fc.x, zero), xsimd::select(rescale, Fc.y, zero), xsimd::select(rescale, Fc.z, zero)};
  }
  // Sticking side: spring plus dashpot.
  if constexpr (Damping) {
    out.x = xsimd::select(sliding, out.x, Ft.x - gammat * vtr.x);
    out.y = xsimd::select(sliding, out.y, Ft.y - gammat * vtr.y);
    out.z = xsimd::select(sliding, out.z, Ft.z - gammat * vtr.z);
  } else {
    (void)gammat;
    out.x = xsimd::select(sliding, out.x, Ft.x);
    out.y = xsimd::select(sliding, out.y, Ft.y);
    out.z = xsimd::select(sliding, out.z, Ft.z);
  }
  return out;
}

// model::rolling<R>, lane-wise. Returns M (tau_i -= M, tau_j += M); Mh receives the
// torque the scalar code stores.   ~ 40 flops + 2 sqrt
template <RollingModel R, class B>
inline Vec3B<B> rolling(Vec3B<B>& Mh, const Vec3B<B>& wr, const Vec3B<B>& en, double dt, double K_r,
                        const model::RollingInput<B>& in) {
  const B &kn = in.kn, &kt = in.kt, &reff = in.reff, &Fn = in.Fn, &I_r = in.I_r, &mu_r = in.mu_r, &eta_r = in.eta_r;
  const B wr_dot = wr.x * en.x + wr.y * en.y + wr.z * en.z;
  const Vec3B<B> wt{wr.x - en.x * wr_dot, wr.y - en.y * wr_dot, wr.z - en.z * wr_dot};
  B kr;
  if constexpr (R == RollingModel::Epsd2) {
    kr = kt * reff * reff;
    (void)kn;
    (void)K_r;
  } else {
    kr = B(K_r) * kn * mu_r * mu_r * reff * reff;
    (void)kt;
  }
  const B dtkr = B(dt) * kr;
  const Vec3B<B> M{Mh.x + wt.x * dtkr, Mh.y + wt.y * dtkr, Mh.z + wt.z * dtkr};
  const B mag = xsimd::sqrt(M.x * M.x + M.y * M.y + M.z * M.z);
  const B Mmax = xsimd::abs(Fn) * reff * mu_r;
  const auto capped = mag > Mmax;
  Mh = M;
  if (xsimd::any(capped)) {  // skipped when no lane is capped (one division)
    const B factor = Mmax / mag;
    Mh.x = xsimd::select(capped, M.x * factor, M.x);
    Mh.y = xsimd::select(capped, M.y * factor, M.y);
    Mh.z = xsimd::select(capped, M.z * factor, M.z);
  }
  if constexpr (R != RollingModel::Epsd2) {
    const B coef = eta_r * B(2.0) * xsimd::sqrt(I_r * kr);
    return {xsimd::select(capped, Mh.x, M.x + coef * wt.x), xsimd::select(capped, Mh.y, M.y + coef * wt.y),
            xsimd::select(capped, Mh.z, M.z + coef * wt.z)};
  } else {
    (void)I_r;
    (void)eta_r;
    return Mh;
  }
}

}  // namespace QS_KERNEL_ARCH_NS
}  // namespace qs::model::simd
