// One contact through the scalar reference model: the per-contact code of the
// scalar kernels, shared with the SIMD kernels' tails (so both evaluate the same
// expressions). No I/O, no allocation.
#pragma once
#include "contact_model.hpp"
#include "kernels.hpp"

namespace qs::detail {
inline namespace QS_KERNEL_ARCH_NS {

// One particle-pair contact k of the list: geometry, then hertz, tangential and
// rolling in LIGGGHTS' order. Writes the force on i and the torques on both sides at
// index k (zero when open).
template <RollingModel R, bool Friction, bool Damping>
inline void pair_contact(const Particles& p, const double (&L)[3], const PairConstants* pc, std::size_t nt,
                         const KernelParams& kp, double K_r, PairList& pl, std::size_t k) {
  const double dt = kp.dt;
  const std::uint32_t i = pl.i[k], j = pl.j[k];
  // Form the partner's image first, then subtract (LIGGGHTS' rounding).
  const double xj = p.x[0][j] + pl.image[0][k] * L[0];
  const double yj = p.x[1][j] + pl.image[1][k] * L[1];
  const double zj = p.x[2][j] + pl.image[2][k] * L[2];
  const Vec3 d{p.x[0][i] - xj, p.x[1][i] - yj, p.x[2][i] - zj};
  const double rsq = d.x * d.x + d.y * d.y + d.z * d.z;
  const double radi = p.radius[i], radj = p.radius[j];
  const double radsum = radi + radj;
  if (rsq >= radsum * radsum) {
    pl.touching[k] = 0;
    if (kp.lifetime == HistoryLifetime::Contact) {
      for (int a = 0; a < 3; ++a) pl.shear[a][k] = pl.roll[a][k] = 0.0;
    }
    for (int a = 0; a < 3; ++a) pl.force[a][k] = pl.torque_i[a][k] = pl.torque_j[a][k] = 0.0;
    return;
  }
  pl.touching[k] = 1;
  const PairConstants& c = pc[static_cast<std::size_t>(p.type[i]) * nt + static_cast<std::size_t>(p.type[j])];
  const double r = std::sqrt(rsq);
  const double rinv = 1.0 / r;
  const Vec3 en{d.x * rinv, d.y * rinv, d.z * rinv};
  const double deltan = radsum - r;
  const double mi = p.mass[i], mj = p.mass[j];
  // A frozen or glued partner has infinite mass: m* is the other one's mass.
  double meff = mi * mj / (mi + mj);
  if (p.glue[i] != kFree) meff = mj;
  if (p.glue[j] != kFree) meff = mi;
  const double reff = radi * radj / (radi + radj);

  const Vec3 vr{p.v[0][i] - p.v[0][j], p.v[1][i] - p.v[1][j], p.v[2][i] - p.v[2][j]};
  const double vn = vr.x * en.x + vr.y * en.y + vr.z * en.z;
  const model::Normal nm = model::hertz<Damping>(c, reff, meff, deltan, vn);
  Vec3 F{nm.Fn * en.x, nm.Fn * en.y, nm.Fn * en.z};
  Vec3 ti{}, tj{};
  const Vec3 wi = p.ang(i), wj = p.ang(j);
  if constexpr (Friction) {
    const Vec3 vt{vr.x - vn * en.x, vr.y - vn * en.y, vr.z - vn * en.z};
    const double cri = radi - 0.5 * deltan, crj = radj - 0.5 * deltan;
    const Vec3 wr{(cri * wi.x + crj * wj.x) * rinv, (cri * wi.y + crj * wj.y) * rinv, (cri * wi.z + crj * wj.z) * rinv};
    const Vec3 vtr{vt.x - (d.z * wr.y - d.y * wr.z), vt.y - (d.x * wr.z - d.z * wr.x),
                   vt.z - (d.y * wr.x - d.x * wr.y)};
    Vec3 s{pl.shear[0][k], pl.shear[1][k], pl.shear[2][k]};
    const Vec3 Ft = model::tangential<Damping>(s, vtr, en, dt, nm.kt, nm.gammat, c.mu, nm.Fn, kp.update_history);
    pl.shear[0][k] = s.x;
    pl.shear[1][k] = s.y;
    pl.shear[2][k] = s.z;
    F.x += Ft.x;
    F.y += Ft.y;
    F.z += Ft.z;
    const Vec3 tor{en.y * Ft.z - en.z * Ft.y, en.z * Ft.x - en.x * Ft.z, en.x * Ft.y - en.y * Ft.x};
    ti = {-cri * tor.x, -cri * tor.y, -cri * tor.z};
    tj = {-crj * tor.x, -crj * tor.y, -crj * tor.z};
  }
  if constexpr (R != RollingModel::None) {
    const double Ii = mi * radi * radi, Ij = mj * radj * radj;
    const double I_r = kRollingInertiaFactor * Ii * Ij / (Ii + Ij);
    const Vec3 wrel{wi.x - wj.x, wi.y - wj.y, wi.z - wj.z};
    Vec3 Mh{pl.roll[0][k], pl.roll[1][k], pl.roll[2][k]};
    const Vec3 M = model::rolling<R>(Mh, wrel, en, dt, K_r, {nm.kn, nm.kt, reff, nm.Fn, I_r, c.mu_r, c.eta_r});
    if (kp.update_history) {
      pl.roll[0][k] = Mh.x;
      pl.roll[1][k] = Mh.y;
      pl.roll[2][k] = Mh.z;
    }
    ti = ti - M;
    tj = tj + M;
  }
  for (int a = 0; a < 3; ++a) {
    pl.force[a][k] = F[a];
    pl.torque_i[a][k] = ti[a];
    pl.torque_j[a][k] = tj[a];
  }
}

// Particle-wall contact of LIGGGHTS fix wall/gran (primitive planes): R* = r_i,
// m* = m_i, v_j = wall velocity, c_i = r_i - delta/2, history reset whenever the
// contact is open, and the rolling model sees w_i (r_i - delta/2) / (r_i - delta).
template <RollingModel R, bool Friction, bool Damping>
inline void wall_contact(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
                         const KernelParams& kp, double K_r, WallContactList& wl, std::size_t k) {
  const double dt = kp.dt;
  const Wall& w = walls[wl.wall[k]];
  const std::uint32_t i = wl.i[k];
  const double radi = p.radius[i];
  const double dist = w.distance(p.x[static_cast<std::size_t>(w.axis)][i]);
  if (dist > radi) {  // LIGGGHTS walls touch at zero overlap already (pairs need overlap)
    wl.touching[k] = 0;
    for (int a = 0; a < 3; ++a) wl.shear[a][k] = wl.roll[a][k] = wl.force[a][k] = wl.torque[a][k] = 0.0;
    return;
  }
  wl.touching[k] = 1;
  const PairConstants& c = mt.constants(p.type[i], w.type);
  Vec3 d{};
  d[w.axis] = w.normal_sign() * dist;  // from the contact point to the centre
  const double r = dist;
  const double rinv = 1.0 / r;
  const Vec3 en{d.x * rinv, d.y * rinv, d.z * rinv};
  const double deltan = radi - r;
  const double mi = p.mass[i];
  const double reff = radi;

  const Vec3 vr = p.vel(i) - w.velocity;
  const double vn = vr.x * en.x + vr.y * en.y + vr.z * en.z;
  const double cr = radi - 0.5 * deltan;
  const Vec3 wi = p.ang(i);
  const Vec3 wr{cr * wi.x * rinv, cr * wi.y * rinv, cr * wi.z * rinv};
  const model::Normal nm = model::hertz<Damping>(c, reff, mi, deltan, vn);
  Vec3 F{nm.Fn * en.x, nm.Fn * en.y, nm.Fn * en.z};
  Vec3 ti{};
  if constexpr (Friction) {
    const Vec3 vt{vr.x - vn * en.x, vr.y - vn * en.y, vr.z - vn * en.z};
    const Vec3 vtr{vt.x - (d.z * wr.y - d.y * wr.z), vt.y - (d.x * wr.z - d.z * wr.x),
                   vt.z - (d.y * wr.x - d.x * wr.y)};
    Vec3 s{wl.shear[0][k], wl.shear[1][k], wl.shear[2][k]};
    const Vec3 Ft = model::tangential<Damping>(s, vtr, en, dt, nm.kt, nm.gammat, c.mu, nm.Fn, kp.update_history);
    for (int a = 0; a < 3; ++a) wl.shear[a][k] = s[a];
    F = F + Ft;
    const Vec3 tor{en.y * Ft.z - en.z * Ft.y, en.z * Ft.x - en.x * Ft.z, en.x * Ft.y - en.y * Ft.x};
    ti = {-cr * tor.x, -cr * tor.y, -cr * tor.z};
  }
  if constexpr (R != RollingModel::None) {
    // Rolling against a wall sees w_i (r_i - delta/2) / (r_i - delta) (LIGGGHTS quirk).
    const double I_r = kRollingInertiaFactor * mi * radi * radi;
    Vec3 Mh{wl.roll[0][k], wl.roll[1][k], wl.roll[2][k]};
    const Vec3 M = model::rolling<R>(Mh, wr, en, dt, K_r, {nm.kn, nm.kt, reff, nm.Fn, I_r, c.mu_r, c.eta_r});
    if (kp.update_history)
      for (int a = 0; a < 3; ++a) wl.roll[a][k] = Mh[a];
    ti = ti - M;
  }
  for (int a = 0; a < 3; ++a) {
    wl.force[a][k] = F[a];
    wl.torque[a][k] = ti[a];
  }
}

}  // namespace QS_KERNEL_ARCH_NS
}  // namespace qs::detail
