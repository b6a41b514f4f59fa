#include "contact_model.hpp"
#include "kernels.hpp"

namespace qs {

namespace {

// Particle-wall contact of LIGGGHTS fix wall/gran (primitive planes): R* = r_i,
// m* = m_i, v_j = wall velocity, c_i = r_i - delta/2, history reset whenever the
// contact is open, and the rolling model sees w_i (r_i - delta/2) / (r_i - delta).
template <RollingModel R>
void wall_loop(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
               const KernelParams& kp, WallContactList& wl) {
  const double dt = kp.dt;
  const double K_r = (R == RollingModel::Epsd) ? 2.25 : kp.rolling_stiffness;
  const std::size_t n = wl.size();
  for (std::size_t k = 0; k < n; ++k) {
    const Wall& w = walls[wl.wall[k]];
    const std::uint32_t i = wl.i[k];
    const double radi = p.radius[i];
    const double dist = w.distance(p.x[static_cast<std::size_t>(w.axis)][i]);
    if (dist > radi) {  // LIGGGHTS walls touch at zero overlap already (pairs need overlap)
      wl.touching[k] = 0;
      for (int a = 0; a < 3; ++a) wl.shear[a][k] = wl.roll[a][k] = wl.force[a][k] = wl.torque[a][k] = 0.0;
      continue;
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
    const Vec3 vt{vr.x - vn * en.x, vr.y - vn * en.y, vr.z - vn * en.z};
    const double cr = radi - 0.5 * deltan;
    const Vec3 wi = p.ang(i);
    const Vec3 wr{cr * wi.x * rinv, cr * wi.y * rinv, cr * wi.z * rinv};
    const Vec3 vtr{vt.x - (d.z * wr.y - d.y * wr.z), vt.y - (d.x * wr.z - d.z * wr.x),
                   vt.z - (d.y * wr.x - d.x * wr.y)};

    const model::Normal nm = model::hertz(c, reff, mi, deltan, vn);
    Vec3 F{nm.Fn * en.x, nm.Fn * en.y, nm.Fn * en.z};
    Vec3 s{wl.shear[0][k], wl.shear[1][k], wl.shear[2][k]};
    const Vec3 Ft = model::tangential(s, vtr, en, dt, nm.kt, nm.gammat, c.mu, nm.Fn, kp.update_history);
    for (int a = 0; a < 3; ++a) wl.shear[a][k] = s[a];
    F = F + Ft;
    const Vec3 tor{en.y * Ft.z - en.z * Ft.y, en.z * Ft.x - en.x * Ft.z, en.x * Ft.y - en.y * Ft.x};
    Vec3 ti{-cr * tor.x, -cr * tor.y, -cr * tor.z};
    if constexpr (R != RollingModel::None) {
      const double I_r = 1.4 * mi * radi * radi;
      Vec3 Mh{wl.roll[0][k], wl.roll[1][k], wl.roll[2][k]};
      const Vec3 M = model::rolling<R>(Mh, wr, en, dt, nm.kn, nm.kt, reff, nm.Fn, I_r, c.mu_r,
                                       c.eta_r, K_r);
      if (kp.update_history)
        for (int a = 0; a < 3; ++a) wl.roll[a][k] = Mh[a];
      ti = ti - M;
    }
    for (int a = 0; a < 3; ++a) {
      wl.force[a][k] = F[a];
      wl.torque[a][k] = ti[a];
    }
  }
}

}  // namespace

void wall_forces(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt,
                 const KernelParams& kp, WallContactList& wl) {
  switch (kp.rolling) {
    case RollingModel::None: return wall_loop<RollingModel::None>(p, walls, mt, kp, wl);
    case RollingModel::Epsd: return wall_loop<RollingModel::Epsd>(p, walls, mt, kp, wl);
    case RollingModel::Epsd2: return wall_loop<RollingModel::Epsd2>(p, walls, mt, kp, wl);
    case RollingModel::Epsd3: return wall_loop<RollingModel::Epsd3>(p, walls, mt, kp, wl);
  }
}

}  // namespace qs
