// Stress, density, coordination, fabric and the sample summary (measures.hpp).
#include "measures.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "state/error.hpp"

namespace qs::analysis {

namespace {
std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}
}  // namespace

// ---- stress ----------------------------------------------------------------------------

StressSummary stress_summary(const Mat3& s) {
  StressSummary out;
  out.p = (s[0][0] + s[1][1] + s[2][2]) / 3.0;
  double ss = 0.0;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      const double d = 0.5 * (s[a][b] + s[b][a]) - (a == b ? out.p : 0.0);
      ss += d * d;
    }
  out.q = std::sqrt(1.5 * ss);
  out.tau = -s[0][2];
  return out;
}

double pore_pressure_ratio(double p, double p0) {
  if (!(p0 > 0.0)) throw Error("r_u needs p0 > 0, got p0 = " + num(p0));
  return 1.0 - p / p0;
}

double specimen_volume(const System& sys) {
  double v = 1.0;
  for (int a = 0; a < 3; ++a) {
    double lo = sys.domain.lo[static_cast<std::size_t>(a)], hi = sys.domain.hi[static_cast<std::size_t>(a)];
    if (!sys.domain.periodic[static_cast<std::size_t>(a)])
      for (const auto& w : sys.walls)
        if (w.axis == a) (w.upper ? hi : lo) = w.position;
    if (!(hi > lo))
      throw Error(std::string("specimen volume: axis ") + "xyz"[a] + " has no positive extent (walls crossed?)");
    v *= hi - lo;
  }
  return v;
}

Mat3 specimen_stress(const System& sys) { return sys.contact_stress(specimen_volume(sys)); }

StressParts stress_parts(const System& sys, double volume, bool include_walls) {
  StressParts out;
  out.volume = volume > 0.0 ? volume : specimen_volume(sys);
  auto add = [&](const double l[3], const double n[3], const double f[3]) {
    const double fn = f[0] * n[0] + f[1] * n[1] + f[2] * n[2];
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) {
        const double nb = fn * n[b];
        out.total[a][b] += l[a] * f[b];
        out.normal[a][b] += l[a] * nb;
        out.tangential[a][b] += l[a] * (f[b] - nb);
      }
  };
  const auto& pr = sys.pairs;
  for (std::size_t k = 0; k < pr.size(); ++k) {
    if (!pr.touching[k]) continue;
    const Vec3 br = sys.pair_branch(k);
    const double len = norm(br);
    if (!(len > 0.0)) continue;  // coincident centres: no direction, no lever arm
    const double l[3] = {br.x, br.y, br.z}, n[3] = {br.x / len, br.y / len, br.z / len};
    const double f[3] = {pr.force[0][k], pr.force[1][k], pr.force[2][k]};
    add(l, n, f);
  }
  const auto& wc = sys.wall_contacts;
  for (std::size_t k = 0; include_walls && k < wc.size(); ++k) {
    if (!wc.touching[k]) continue;
    const Wall& w = sys.walls[wc.wall[k]];
    const auto ax = static_cast<std::size_t>(w.axis);
    double l[3] = {0, 0, 0}, n[3] = {0, 0, 0};
    l[ax] = w.normal_sign() * w.distance(sys.particles.x[ax][wc.i[k]]);  // wall to centre
    n[ax] = w.normal_sign();
    const double f[3] = {wc.force[0][k], wc.force[1][k], wc.force[2][k]};
    add(l, n, f);
  }
  for (Mat3* m : {&out.total, &out.normal, &out.tangential})
    for (auto& row : *m)
      for (auto& v : row) v /= out.volume;
  return out;
}

// ---- density ---------------------------------------------------------------------------

double solid_volume(const Particles& p, bool include_glued) {
  double v = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (include_glued || p.glue[i] == kFree)
      v += 4.0 / 3.0 * std::numbers::pi * p.radius[i] * p.radius[i] * p.radius[i];
  return v;
}

double void_ratio(const System& sys, double volume) {
  const double vs = solid_volume(sys.particles);
  if (!(vs > 0.0)) throw Error("void ratio: the system holds no particles");
  return (volume > 0.0 ? volume : specimen_volume(sys)) / vs - 1.0;
}

double relative_density(double e, double e_max, double e_min) {
  if (!(e_max > e_min))
    throw Error("relative density: e_max (" + num(e_max) + ") must exceed e_min (" + num(e_min) + ")");
  return (e_max - e) / (e_max - e_min);
}

// ---- coordination ----------------------------------------------------------------------

Coordination coordination_from_counts(const std::vector<int>& counts) {
  Coordination c;
  c.n_particles = counts.size();
  std::size_t ends = 0;
  for (int k : counts) {
    if (k < 0) throw Error("coordination: negative contact count");
    ends += static_cast<std::size_t>(k);
    if (k == 0) ++c.n_p0;
    if (k == 1) ++c.n_p1;
  }
  if (ends % 2 != 0) throw Error("coordination: contact ends do not pair up (odd sum " + std::to_string(ends) + ")");
  c.n_contacts = ends / 2;
  if (c.n_particles > 0) c.z = 2.0 * static_cast<double>(c.n_contacts) / static_cast<double>(c.n_particles);
  const std::size_t den = c.n_particles - c.n_p0 - c.n_p1;
  if (den > 0)
    c.z_m = (2.0 * static_cast<double>(c.n_contacts) - static_cast<double>(c.n_p1)) / static_cast<double>(den);
  return c;
}

namespace {
bool counted_pair(const System& sys, std::size_t k) {
  const auto& g = sys.particles.glue;
  return sys.pairs.touching[k] && g[sys.pairs.i[k]] == kFree && g[sys.pairs.j[k]] == kFree;
}
}  // namespace

Coordination coordination(const System& sys) {
  const auto& p = sys.particles;
  std::vector<int> per(p.size(), 0);
  for (std::size_t k = 0; k < sys.pairs.size(); ++k)
    if (counted_pair(sys, k)) {
      ++per[sys.pairs.i[k]];
      ++per[sys.pairs.j[k]];
    }
  std::vector<int> counted;
  counted.reserve(p.size());
  std::size_t excluded = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.glue[i] == kFree)
      counted.push_back(per[i]);
    else
      ++excluded;
  Coordination c = coordination_from_counts(counted);
  c.n_excluded = excluded;
  return c;
}

// ---- fabric ----------------------------------------------------------------------------

Fabric fabric(const std::vector<Vec3>& normals) {
  Fabric f;
  f.n_contacts = normals.size();
  if (normals.empty()) return f;
  for (std::size_t k = 0; k < normals.size(); ++k) {
    const double len = norm(normals[k]);
    if (!(len > 0.0) || !std::isfinite(len))
      throw Error("fabric: contact normal " + std::to_string(k) + " has no direction");
    const Vec3 n = (1.0 / len) * normals[k];
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) f.phi[a][b] += n[a] * n[b];
  }
  double aa = 0.0;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      f.phi[a][b] /= static_cast<double>(normals.size());
      f.a[a][b] = 7.5 * (f.phi[a][b] - (a == b ? 1.0 / 3.0 : 0.0));
      aa += f.a[a][b] * f.a[a][b];
    }
  f.a_c = std::sqrt(1.5 * aa);
  Eigen::Matrix3d m;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) m(a, b) = f.a[a][b];
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(m);
  if (es.info() != Eigen::Success) throw Error("fabric: eigen decomposition failed");
  for (int k = 0; k < 3; ++k) {  // Eigen sorts ascending; principal[0] is the largest
    f.principal[static_cast<std::size_t>(k)] = es.eigenvalues()(2 - k);
    const auto v = es.eigenvectors().col(2 - k);
    f.directions[static_cast<std::size_t>(k)] = Vec3{v(0), v(1), v(2)};
  }
  return f;
}

std::vector<Vec3> contact_normals(const System& sys) {
  std::vector<Vec3> n;
  for (std::size_t k = 0; k < sys.pairs.size(); ++k)
    if (counted_pair(sys, k)) {
      const Vec3 b = sys.pair_branch(k);
      const double len = norm(b);
      if (len > 0.0) n.push_back((1.0 / len) * b);
    }
  return n;
}

Fabric fabric(const System& sys) { return fabric(contact_normals(sys)); }

ContactTable touching_contacts(const System& sys) {
  ContactTable t;
  const PairList& pl = sys.pairs;
  const Particles& p = sys.particles;
  for (std::size_t k = 0; k < pl.size(); ++k) {
    if (!pl.touching[k]) continue;
    const std::uint32_t i = pl.i[k], j = pl.j[k];
    const Vec3 l = sys.pair_branch(k);
    const double d = std::sqrt(l.x * l.x + l.y * l.y + l.z * l.z);
    const Vec3 nrm{l.x / d, l.y / d, l.z / d};
    const Vec3 f{pl.force[0][k], pl.force[1][k], pl.force[2][k]};
    const double fnn = f.x * nrm.x + f.y * nrm.y + f.z * nrm.z;
    t.i.push_back(i);
    t.j.push_back(j);
    t.id_i.push_back(p.id[i]);
    t.id_j.push_back(p.id[j]);
    t.branch.push_back(l);
    t.normal_force.push_back({fnn * nrm.x, fnn * nrm.y, fnn * nrm.z});
    t.tangential_force.push_back({f.x - fnn * nrm.x, f.y - fnn * nrm.y, f.z - fnn * nrm.z});
    t.overlap.push_back(p.radius[i] + p.radius[j] - d);
  }
  return t;
}

// ---- core -----------------------------------------------------------------------------

double sphere_slab_volume(double z, double r, double a, double b) {
  const double lo = std::clamp(a - z, -r, r), hi = std::clamp(b - z, -r, r);
  if (!(hi > lo)) return 0.0;
  auto cap = [r](double t) { return std::numbers::pi * (r * r * t - t * t * t / 3.0); };  // volume below height t
  return cap(hi) - cap(lo);
}

CoreMeasures core_measures(const System& sys, double margin) {
  CoreMeasures c;
  c.margin = margin;
  const auto& d = sys.domain;
  double zlo = kNaN, zhi = kNaN;
  for (const auto& w : sys.walls)
    if (w.axis == 2) (w.upper ? zhi : zlo) = w.position;
  const auto& p = sys.particles;
  if (!d.periodic[0] || !d.periodic[1] || d.periodic[2] || !std::isfinite(zlo) || !std::isfinite(zhi) || p.size() == 0)
    return c;
  double dsum = 0.0;
  for (double r : p.radius) dsum += 2.0 * r;
  const double dmean = dsum / static_cast<double>(p.size());
  c.lo = zlo + margin * dmean;
  c.hi = zhi - margin * dmean;
  if (!(c.hi > c.lo)) throw Error("core measures: the margin of " + num(margin) + " mean diameters leaves no core");
  c.volume = d.length(0) * d.length(1) * (c.hi - c.lo);
  double vs = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) vs += sphere_slab_volume(p.x[2][i], p.radius[i], c.lo, c.hi);
  c.solid_volume = vs;
  c.e = c.volume / vs - 1.0;
  auto inside = [&](double z) { return z >= c.lo && z <= c.hi; };
  std::vector<int> per(p.size(), 0);
  std::vector<Vec3> normals;
  for (std::size_t k = 0; k < sys.pairs.size(); ++k) {
    if (!counted_pair(sys, k)) continue;
    ++per[sys.pairs.i[k]];
    ++per[sys.pairs.j[k]];
    const Vec3 b = sys.pair_branch(k);  // x_i - image(x_j): the midpoint is x_i - b / 2
    if (inside(p.x[2][sys.pairs.i[k]] - 0.5 * b.z) && norm(b) > 0.0) normals.push_back(b);
  }
  std::size_t ends = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.glue[i] != kFree || !inside(p.x[2][i])) continue;
    ++c.n_particles;
    ends += static_cast<std::size_t>(per[i]);
    if (per[i] == 0) ++c.n_p0;
    if (per[i] == 1) ++c.n_p1;
  }
  const std::size_t den = c.n_particles - c.n_p0 - c.n_p1;
  if (den > 0) c.z_m = (static_cast<double>(ends) - static_cast<double>(c.n_p1)) / static_cast<double>(den);
  c.a_c = fabric(normals).a_c;
  c.defined = true;
  return c;
}

// ---- sample summary --------------------------------------------------------------------

SampleSummary summarize_sample(const System& sys, double e_max, double e_min, double stress_volume) {
  SampleSummary s;
  s.step = sys.step;
  s.time = sys.time;
  s.volume = specimen_volume(sys);
  s.solid_volume = solid_volume(sys.particles);
  s.e = void_ratio(sys, s.volume);
  s.e_max = e_max;
  s.e_min = e_min;
  s.d_r = relative_density(s.e, e_max, e_min);
  const Coordination c = coordination(sys);
  s.n_particles = static_cast<std::int64_t>(c.n_particles);
  s.n_contacts = static_cast<std::int64_t>(c.n_contacts);
  s.n_rattlers = static_cast<std::int64_t>(c.rattlers());
  s.n_excluded = static_cast<std::int64_t>(c.n_excluded);
  s.z_m = c.z_m;
  s.z = c.z;
  const Fabric f = fabric(sys);
  s.a_c = f.a_c;
  s.fabric_principal = f.principal;
  for (std::size_t k = 0; k < 3; ++k)
    for (int a = 0; a < 3; ++a) s.fabric_directions[k][static_cast<std::size_t>(a)] = f.directions[k][a];
  s.sigma = sys.contact_stress(stress_volume > 0.0 ? stress_volume : s.volume);
  const StressSummary st = stress_summary(s.sigma);
  s.p = st.p;
  s.q = st.q;
  s.tau = st.tau;
  const CoreMeasures core = core_measures(sys);
  if (core.defined) {
    s.core_margin = core.margin;
    s.e_core = core.e;
    s.d_r_core = relative_density(core.e, e_max, e_min);
    s.z_m_core = core.z_m;
    s.a_c_core = core.a_c;
  }
  return s;
}

double table2_void_ratio(const SampleSummary& s) { return std::isfinite(s.e_core) ? s.e_core : s.e; }
double table2_relative_density(const SampleSummary& s) { return std::isfinite(s.d_r_core) ? s.d_r_core : s.d_r; }

}  // namespace qs::analysis
