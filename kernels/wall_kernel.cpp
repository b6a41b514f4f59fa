#include "contact_model.hpp"
#include "kernels.hpp"

namespace qs {

namespace {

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
    const Vec3 Ft =
        model::tangential<Damping>(s, vtr, en, dt, nm.kt, nm.gammat, c.mu, nm.Fn, kp.update_history);
    for (int a = 0; a < 3; ++a) wl.shear[a][k] = s[a];
    F = F + Ft;
    const Vec3 tor{en.y * Ft.z - en.z * Ft.y, en.z * Ft.x - en.x * Ft.z, en.x * Ft.y - en.y * Ft.x};
    ti = {-cr * tor.x, -cr * tor.y, -cr * tor.z};
  }
  if constexpr (R != RollingModel::None) {
    // Rolling against a wall sees w_i (r_i - delta/2) / (r_i - delta) (LIGGGHTS quirk).
    const double I_r = 1.4 * mi * radi * radi;
    Vec3 Mh{wl.roll[0][k], wl.roll[1][k], wl.roll[2][k]};
    const Vec3 M = model::rolling<R>(Mh, wr, en, dt, nm.kn, nm.kt, reff, nm.Fn, I_r, c.mu_r, c.eta_r, K_r);
    if (kp.update_history)
      for (int a = 0; a < 3; ++a) wl.roll[a][k] = Mh[a];
    ti = ti - M;
  }
  for (int a = 0; a < 3; ++a) {
    wl.force[a][k] = F[a];
    wl.torque[a][k] = ti[a];
  }
}

template <RollingModel R, bool Friction, bool Damping>
void wall_loop(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
               const KernelParams& kp, WallContactList& wl) {
  const double K_r = (R == RollingModel::Epsd) ? 2.25 : kp.rolling_stiffness;
  const std::int64_t n = static_cast<std::int64_t>(wl.size());
#pragma omp parallel for schedule(static)
  for (std::int64_t k = 0; k < n; ++k)
    wall_contact<R, Friction, Damping>(p, walls, mt, kp, K_r, wl, static_cast<std::size_t>(k));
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
