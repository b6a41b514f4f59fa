#include "sample.hpp"

#include <cmath>
#include <fmt/format.h>

#include "state/error.hpp"

namespace qs::protocols {

std::vector<std::int64_t> draw_sites(std::mt19937_64& rng, std::int64_t sites, std::int64_t count) {
  if (count > sites) throw Error(fmt::format("{} particles do not fit on {} lattice sites", count, sites));
  std::vector<std::int64_t> site(static_cast<std::size_t>(sites));
  for (std::int64_t k = 0; k < sites; ++k) site[static_cast<std::size_t>(k)] = k;
  for (std::int64_t k = 0; k < count; ++k) {
    const std::uint64_t pick = static_cast<std::uint64_t>(k) + rng() % static_cast<std::uint64_t>(sites - k);
    std::swap(site[static_cast<std::size_t>(k)], site[pick]);
  }
  site.resize(static_cast<std::size_t>(count));
  return site;
}

MaterialTable case_materials(const MaterialConfig& m, double mu, double density_scale) {
  Material grain{"grain", m.density * density_scale, m.youngs_modulus, m.poisson_ratio};
  Material wall{"wall", m.density, m.youngs_modulus, m.poisson_ratio};
  PairCoefficients gg;
  gg.restitution = m.restitution;
  gg.friction = mu;
  gg.rolling_friction = m.rolling_friction;
  gg.rolling_damping = m.rolling_damping;
  MaterialTable t({grain, wall}, gg);
  PairCoefficients gw = gg;
  gw.friction = m.wall_friction;
  gw.rolling_friction = m.wall_rolling_friction;
  t.set_pair(kGrain, kWallMaterial, gw);
  t.set_pair(kWallMaterial, kWallMaterial, gw);
  return t;
}

void set_grain_friction(System& s, double mu, double mu_r) {
  PairCoefficients c = s.materials().pair(kGrain, kGrain);
  c.friction = mu;
  c.rolling_friction = mu_r;
  s.set_pair_coefficients(kGrain, kGrain, c);
}

void set_density_scale(System& s, const MaterialConfig& m, double factor) {
  MaterialTable t = s.materials();
  std::vector<Material> mats = t.materials();
  mats[kGrain].density = m.density * factor;
  MaterialTable nt(mats, t.pair(kGrain, kGrain));
  for (int a = 0; a < t.ntypes(); ++a)
    for (int b = a; b < t.ntypes(); ++b) nt.set_pair(a, b, t.pair(a, b));
  s.set_materials(nt);
  const double rho = mats[kGrain].density;
  for (std::size_t i = 0; i < s.particles.size(); ++i) {
    if (s.particles.type[i] != kGrain) continue;
    s.particles.mass[i] = sphere_mass(s.particles.radius[i], rho);
  }
}

Gradation case_gradation(const SampleConfig& c) {
  if (c.gradation == "F65") return f65_gradation(c.count, c.d_min, c.d_max, c.classes);
  return user_gradation(c.count, c.class_diameters, c.class_values, c.class_counts);
}

System build_sample(const CaseConfig& c, const Gradation& g, double friction, double density_scale) {
  System s;
  s.set_materials(case_materials(c.material, friction, density_scale));
  s.settings.dt = c.engine.dt;
  s.settings.skin = c.engine.skin;
  s.settings.skin_auto = c.engine.skin == 0.0;
  s.settings.dt_fraction = c.engine.dt_fraction;
  s.settings.allow_large_dt = c.engine.allow_large_dt;
  s.settings.rolling = c.material.rolling_friction > 0 || c.material.wall_rolling_friction > 0 ? RollingModel::Epsd3
                                                                                               : RollingModel::None;
  s.settings.rolling_stiffness = c.material.rolling_stiffness;
  s.settings.lifetime = HistoryLifetime::Contact;

  std::int64_t total = 0;
  double dmax = 0;
  for (const auto& k : g.classes) {
    total += k.count;
    if (k.count > 0) dmax = std::max(dmax, k.diameter);
  }
  if (total <= 0) throw Error("sample: the gradation has no particles");
  const int n = static_cast<int>(std::ceil(std::cbrt(static_cast<double>(total)) - 1e-9));
  const double spacing = c.sample.lattice_spacing * dmax;
  for (int a = 0; a < 3; ++a) {
    s.domain.lo[static_cast<std::size_t>(a)] = 0.0;
    s.domain.hi[static_cast<std::size_t>(a)] = n * spacing;
    s.domain.periodic[static_cast<std::size_t>(a)] = false;
  }
  const int order[3] = {2, 0, 1};
  for (int a : order)
    for (int up = 0; up < 2; ++up) {
      Wall w;
      w.axis = a;
      w.upper = up == 1;
      w.position = up ? n * spacing : 0.0;
      w.type = kWallMaterial;
      w.name = std::string(up ? "upper_" : "lower_") + "xyz"[a];
      s.walls.push_back(w);
    }
  std::mt19937_64 rng(c.sample.seed);
  const std::int64_t sites = static_cast<std::int64_t>(n) * n * n;
  const std::vector<std::int64_t> where = draw_sites(rng, sites, total);
  const double rho = c.material.density * density_scale;
  std::int64_t k = 0;
  for (const auto& cls : g.classes)
    for (std::int64_t m = 0; m < cls.count; ++m, ++k) {
      const std::int64_t site = where[static_cast<std::size_t>(k)];
      const int ix = static_cast<int>(site % n), iy = static_cast<int>((site / n) % n),
                iz = static_cast<int>(site / (static_cast<std::int64_t>(n) * n));
      const Vec3 x{(ix + 0.5) * spacing, (iy + 0.5) * spacing, (iz + 0.5) * spacing};
      s.particles.add(k + 1, kGrain, 0.5 * cls.diameter, rho, x, Vec3{}, Vec3{});
    }
  return s;
}

}  // namespace qs::protocols
