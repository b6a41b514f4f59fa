// Stability guards and stress tests: time steps around the limit, size ratio
// 10, 100 m/s impacts, near-coincident centres, particles on a periodic boundary, a
// too-fast wall, momentum over a long quiet run; and the second-order convergence of
// the velocity Verlet integrator on a damped Hertz impact.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "state/error.hpp"
#include "engine/system.hpp"

#ifndef QS_QUIET_STEPS
#define QS_QUIET_STEPS 1000000
#endif

namespace {

using qs::Vec3;

constexpr double kEps = std::numeric_limits<double>::epsilon();

qs::MaterialTable table(double E, double e, double mu = 0.0, double mur = 0.0, double rho = 2500.0) {
  qs::Material m;
  m.name = "glass";
  m.density = rho;
  m.youngs_modulus = E;
  m.poisson_ratio = 0.25;
  qs::PairCoefficients c;
  c.restitution = e;
  c.friction = mu;
  c.rolling_friction = mur;
  return qs::MaterialTable({m}, c);
}

void box(qs::System& s, double lo, double hi, bool periodic) {
  s.domain.lo = {lo, lo, lo};
  s.domain.hi = {hi, hi, hi};
  s.domain.periodic = {periodic, periodic, periodic};
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

// A periodic simple-cubic lattice of n^3 spheres (radius uniform in [rmin_fraction, 1] r) at a
// spacing slightly below 2 r, so that neighbours overlap a little: a dense-ish packing.
void compressed_lattice(qs::System& s, int n, double r, double spacing, double vmax, std::uint64_t seed,
                        double rmin_fraction = 0.9) {
  box(s, 0.0, n * spacing, true);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ur(rmin_fraction * r, r), uv(-vmax, vmax);
  std::int64_t id = 1;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double ri = ur(rng);
        s.particles.add(id++, 0, ri, s.materials().material(0).density,
                        {(i + 0.5) * spacing, (j + 0.5) * spacing, (k + 0.5) * spacing}, {uv(rng), uv(rng), uv(rng)});
      }
}

// Hertz elastic energy of the touching pairs, U = 8/15 Y* sqrt(R*) delta^(5/2).
double elastic_energy(const qs::System& s) {
  double u = 0.0;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    const auto i = s.pairs.i[k], j = s.pairs.j[k];
    const double ri = s.particles.radius[i], rj = s.particles.radius[j];
    const double d = ri + rj - norm(s.pair_branch(k));
    if (d <= 0) continue;
    const double Y = s.materials().constants(s.particles.type[i], s.particles.type[j]).Yeff;
    u += 8.0 / 15.0 * Y * std::sqrt(ri * rj / (ri + rj)) * std::pow(d, 2.5);
  }
  return u;
}

bool all_finite(const qs::System& s) {
  for (int a = 0; a < 3; ++a)
    for (std::size_t i = 0; i < s.particles.size(); ++i)
      if (!std::isfinite(s.particles.x[a][i]) || !std::isfinite(s.particles.v[a][i]) ||
          !std::isfinite(s.particles.omega[a][i]))
        return false;
  return true;
}

// ---------------------------------------------------------------------------------
// Time step around the limit.

struct DenseCase {
  qs::System s;
  double limit = 0;
  DenseCase() {
    s.set_materials(table(7e8, 1.0));  // elastic, frictionless: total energy is conserved
    compressed_lattice(s, 3, 1e-3, 1.99e-3, 0.5, 11);
    limit = s.estimate_time_step().limit(s.settings.dt_fraction);
  }
};

TEST(TimeStep, JustBelowTheLimitRunsWithBoundedEnergy) {
  DenseCase c;
  c.s.settings.dt = 0.95 * c.limit;
  ASSERT_NO_THROW(c.s.setup());
  EXPECT_TRUE(c.s.dt_warning().empty());
  const double e0 = c.s.kinetic_energy() + elastic_energy(c.s);
  double emax = e0;
  for (int b = 0; b < 40; ++b) {
    ASSERT_NO_THROW(c.s.run(100));
    ASSERT_TRUE(all_finite(c.s));
    emax = std::max(emax, c.s.kinetic_energy() + elastic_energy(c.s));
  }
  std::printf("dt = 0.95 x limit %.4g s: E0 = %.6g J, max E over 4000 steps = %.6g J (x%.4f)\n", c.limit, e0, emax,
              emax / e0);
  EXPECT_GT(c.s.contact_count(), 0u);
  EXPECT_LT(emax, 1.05 * e0);  // symplectic: bounded oscillation, no growth
}

TEST(TimeStep, JustAboveTheLimitIsRefusedNamingDtAndTheLimit) {
  DenseCase c;
  c.s.settings.dt = 1.05 * c.limit;
  const std::string msg = message_of([&] { c.s.setup(); });
  EXPECT_TRUE(contains(msg, "time step dt = " + num(1.05 * c.limit) + " s exceeds 0.2 x min(Rayleigh")) << msg;
  EXPECT_TRUE(contains(msg, "= " + num(c.limit) + " s")) << msg;
}

TEST(TimeStep, FarAboveRayleighTheGuardsTripInsteadOfNaN) {
  DenseCase c;
  const double rayleigh = c.s.estimate_time_step().rayleigh;
  c.s.settings.dt = 20.0 * rayleigh;
  c.s.settings.allow_large_dt = true;
  ASSERT_NO_THROW(c.s.setup());
  EXPECT_FALSE(c.s.dt_warning().empty());
  std::string msg;
  std::int64_t steps = 0;
  try {
    for (; steps < 1000; ++steps) {
      c.s.advance();
      ASSERT_TRUE(all_finite(c.s)) << "NaN at step " << c.s.step << " without a guard trip";
    }
  } catch (const qs::InstabilityError& e) {
    msg = e.what();
  }
  std::printf("dt = 20 x Rayleigh: tripped after %lld steps: %s\n", static_cast<long long>(steps), msg.c_str());
  ASSERT_FALSE(msg.empty()) << "no guard tripped in 1000 steps";
  EXPECT_TRUE(contains(msg, "instability at step ")) << msg;
  EXPECT_TRUE(contains(msg, "likely cause: the time step is too large")) << msg;
  EXPECT_TRUE(contains(msg, "allow_large_dt = true let it through")) << msg;
}

// ---------------------------------------------------------------------------------
// Size ratio 10: a big sphere among small ones, across periodic boundaries. Every
// overlapping pair found by brute force (minimum image, O(N^2)) must be listed and
// marked touching, and no listed touching pair may be apart.

std::set<std::pair<std::int64_t, std::int64_t>> brute_force_contacts(const qs::System& s) {
  std::set<std::pair<std::int64_t, std::int64_t>> out;
  const auto& p = s.particles;
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i + 1; j < p.size(); ++j) {
      double dsq = 0;
      for (int a = 0; a < 3; ++a) {
        double d = p.x[a][i] - p.x[a][j];
        const double L = s.domain.length(a);
        d -= L * std::nearbyint(d / L);
        dsq += d * d;
      }
      const double rs = p.radius[i] + p.radius[j];
      if (dsq < rs * rs) out.insert(std::minmax(p.id[i], p.id[j]));
    }
  return out;
}

std::set<std::pair<std::int64_t, std::int64_t>> listed_contacts(const qs::System& s) {
  std::set<std::pair<std::int64_t, std::int64_t>> out;
  for (std::size_t k = 0; k < s.pairs.size(); ++k)
    if (s.pairs.touching[k]) out.insert(std::minmax(s.particles.id[s.pairs.i[k]], s.particles.id[s.pairs.j[k]]));
  return out;
}

TEST(Stability, SizeRatio10ContactsMatchBruteForce) {
  qs::System s;
  s.set_materials(table(7e8, 0.5, 0.3));
  const double R = 5e-3, r = 0.5e-3;
  box(s, 0.0, 0.024, true);
  // The big sphere near a corner: its neighbourhood wraps across three boundaries.
  const Vec3 c{1e-3, 1e-3, 23e-3};
  s.particles.add(1, 0, R, 2500, c);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int placed = 0;
  for (int tries = 0; placed < 150 && tries < 200000; ++tries) {
    Vec3 d{u(rng), u(rng), u(rng)};
    const double n = norm(d);
    if (n < 0.2 || n > 1.0) continue;
    d = (1.0 / n) * d;
    const double dist = R + r + 1e-3 * (0.5 + 0.5 * u(rng));  // a shell up to 1 mm off the surface
    Vec3 x = c + dist * d;
    for (int a = 0; a < 3; ++a) x[a] -= 0.024 * std::floor(x[a] / 0.024);
    bool ok = true;
    for (std::size_t j = 1; j < s.particles.size() && ok; ++j) {
      double dsq = 0;
      for (int a = 0; a < 3; ++a) {
        double dd = x[a] - s.particles.x[a][j];
        dd -= 0.024 * std::nearbyint(dd / 0.024);
        dsq += dd * dd;
      }
      ok = dsq > 4.4 * r * r;
    }
    if (!ok) continue;
    s.particles.add(2 + placed, 0, r, 2500, x, -1.0 * d);  // thrown onto the big sphere at 1 m/s
    ++placed;
  }
  ASSERT_EQ(placed, 150);
  s.settings.dt = 0.5 * s.estimate_time_step().limit(0.2);
  s.setup();
  std::size_t most = 0, checks = 0;
  std::set<std::pair<std::int64_t, std::int64_t>> seen;
  for (int b = 0; b < 600; ++b) {
    s.run(5);
    const auto brute = brute_force_contacts(s);
    const auto listed = listed_contacts(s);
    ASSERT_EQ(brute, listed) << "at step " << s.step;
    most = std::max(most, brute.size());
    seen.insert(brute.begin(), brute.end());
    ++checks;
  }
  const auto big = std::count_if(seen.begin(), seen.end(), [](const auto& p) { return p.first == 1; });
  std::printf(
      "size ratio 10: %zu checks against brute force (every 5 steps), up to %zu contacts at once, %zu "
      "distinct pairs, %zu of them with the big sphere\n",
      checks, most, seen.size(), static_cast<std::size_t>(big));
  EXPECT_GT(big, 30);  // the small spheres did reach the big one, across the boundaries
}

// ---------------------------------------------------------------------------------
// 100 m/s impacts (glass, e = 1) with the time step the engine's estimate allows.

struct Impact {
  double v_in = 0, v_out = 0, max_overlap = 0, radius = 0, ke_in = 0, ke_out = 0;
  std::int64_t steps_in_contact = 0;
};

// Two equal spheres approaching at +-v/2 (relative speed v) along x, or (wall) one
// sphere at v onto a wall at x = 0. dt = `dt_scale` x the engine's limit.
qs::System impact_system(double v, bool wall, double impact_velocity) {
  qs::System s;
  s.set_materials(table(7e10, 1.0));
  const double r = 1e-3;
  box(s, -0.01, 0.01, false);
  if (wall) {
    qs::Wall w;
    w.axis = 0;
    w.position = 0.0;
    w.name = "floor";
    s.walls = {w};
    s.particles.add(1, 0, r, 2500, {r + 0.05 * r, 0, 0}, {-v, 0, 0});
  } else {
    s.particles.add(1, 0, r, 2500, {-r - 0.05 * r, 0, 0}, {0.5 * v, 0, 0});
    s.particles.add(2, 0, r, 2500, {r + 0.05 * r, 0, 0}, {-0.5 * v, 0, 0});
  }
  s.settings.impact_velocity = impact_velocity;
  return s;
}

Impact run_impact(qs::System& s, bool wall) {
  Impact out;
  out.radius = s.particles.radius[0];
  auto overlap = [&] {
    if (wall) return out.radius - s.walls[0].distance(s.particles.x[0][0]);
    return 2 * out.radius - std::abs(s.particles.x[0][0] - s.particles.x[0][1]);
  };
  // Approach speed along x: positive before the impact, negative after a rebound.
  auto speed = [&] {
    if (wall) return -s.particles.v[0][0];
    const std::size_t a = s.particles.x[0][0] < s.particles.x[0][1] ? 0 : 1;
    return s.particles.v[0][a] - s.particles.v[0][1 - a];
  };
  s.setup();
  out.v_in = speed();
  out.ke_in = s.kinetic_energy();
  bool touched = false;
  for (int k = 0; k < 100000; ++k) {
    s.advance();
    const double d = overlap();
    if (d > 0) touched = true, ++out.steps_in_contact;
    out.max_overlap = std::max(out.max_overlap, d);
    if (touched && d < -0.01 * out.radius) break;
  }
  out.v_out = speed();
  out.ke_out = s.kinetic_energy();
  return out;
}

void check_impact(bool wall) {
  qs::System s = impact_system(100.0, wall, 100.0);
  const qs::TimeStepEstimate e = s.estimate_time_step();
  s.settings.dt = 0.99 * e.limit(0.2);
  const Impact im = run_impact(s, wall);
  // Hertz theory: delta_max = (15 m* v^2 / (16 Y* sqrt(R*)))^(2/5).
  const double m = s.particles.mass[0], r = im.radius;
  const double mstar = wall ? m : 0.5 * m, rstar = wall ? r : 0.5 * r;
  const double Y = wall ? s.materials().constants(0, 0).Yeff : s.materials().constants(0, 0).Yeff;
  const double dmax = std::pow(15 * mstar * 100.0 * 100.0 / (16 * Y * std::sqrt(rstar)), 0.4);
  std::printf(
      "100 m/s %s: dt = %.4g s (0.99 x 0.2 x min(Rayleigh %.4g, Hertz %.4g at %.4g m/s)), %lld steps in "
      "contact, max overlap %.4g m = %.3f%% of r (Hertz %.4g m), v_out/v_in = %.6f, KE_out/KE_in - 1 = %.3g\n",
      wall ? "sphere on wall" : "sphere on sphere", s.settings.dt, e.rayleigh, e.hertz, e.speed,
      static_cast<long long>(im.steps_in_contact), im.max_overlap, 100 * im.max_overlap / r, dmax, -im.v_out / im.v_in,
      im.ke_out / im.ke_in - 1.0);
  EXPECT_LT(im.v_out, 0.0);  // rebounded (relative velocity reversed)
  EXPECT_LT(im.max_overlap, s.settings.max_overlap_fraction * r);
  EXPECT_NEAR(im.max_overlap / dmax, 1.0, 0.05);
  EXPECT_NEAR(im.ke_out / im.ke_in, 1.0, 0.01);  // e = 1: kinetic energy back to within 1%
}

TEST(Stability, Impact100SphereOnSphere) { check_impact(false); }
TEST(Stability, Impact100SphereOnWall) { check_impact(true); }

TEST(Stability, Impact100WithTheDefaultImpactVelocityIsRayleighLimited) {
  // The time step the engine allows for these spheres at rest with the default
  // impact_velocity (1 m/s) ...
  qs::System rest = impact_system(0.0, false, 1.0);
  const qs::TimeStepEstimate e1 = rest.estimate_time_step();
  // ... and for the 100 m/s impact (the set-up check takes 2 x the largest particle
  // speed into the Hertz estimate whatever impact_velocity says).
  qs::System s = impact_system(100.0, false, 1.0);
  const qs::TimeStepEstimate e100 = s.estimate_time_step();
  std::printf(
      "glass r = 1 mm: Rayleigh %.4g s, Hertz %.4g s at 1 m/s, %.4g s at 100 m/s: Hertz limits only above "
      "%.3g m/s\n",
      e1.rayleigh, e1.hertz, e100.hertz, std::pow(e1.hertz / e1.rayleigh, 5.0));
  // The Rayleigh time is the smaller at both speeds, so both limits are the same dt:
  // the check does not refuse, and the guards do not trip (the impact is resolved in
  // about 12 steps, Impact100SphereOnSphere).
  EXPECT_LT(e100.rayleigh, e100.hertz);
  EXPECT_EQ(e1.limit(0.2), e100.limit(0.2));
  s.settings.dt = 0.99 * e1.limit(0.2);
  EXPECT_NO_THROW(s.setup());
  EXPECT_TRUE(s.dt_warning().empty());
  // A step sized by the Hertz time at 1 m/s alone (ignoring Rayleigh) is refused, naming
  // the 100 m/s the check used.
  qs::System h = impact_system(100.0, false, 1.0);
  h.settings.dt = 0.2 * e1.hertz;
  const std::string msg = message_of([&] { h.setup(); });
  EXPECT_TRUE(contains(msg, "exceeds 0.2 x min(Rayleigh")) << msg;
  EXPECT_TRUE(contains(msg, "at 100 m/s")) << msg;
}

// ---------------------------------------------------------------------------------
// Near-coincident centres.

TEST(Stability, NearCoincidentCentresAreRefusedNamingBothIds) {
  qs::System s;
  s.set_materials(table(7e8, 0.8, 0.5, 0.1));
  box(s, 0.0, 0.01, false);
  s.particles.add(7, 0, 1e-3, 2500, {5e-3, 5e-3, 5e-3});
  s.particles.add(42, 0, 1e-3, 2500, {5e-3 + 1e-12, 5e-3, 5e-3});
  s.settings.dt = 1e-7;
  const std::string msg = message_of([&] { s.setup(); });
  EXPECT_TRUE(contains(msg, "at set-up: particles ")) << msg;
  EXPECT_TRUE(contains(msg, " 7 ") || contains(msg, " 7 (")) << msg;
  EXPECT_TRUE(contains(msg, "42")) << msg;
  EXPECT_TRUE(contains(msg, "beyond max_overlap_fraction = 0.5")) << msg;
  // Also exactly coincident: refused, no division by zero reaches the forces.
  qs::System t = s;
  t.particles.x[0][1] = t.particles.x[0][0];
  EXPECT_TRUE(contains(message_of([&] { t.setup(); }), "beyond max_overlap_fraction"))
      << message_of([&] { t.setup(); });
}

// ---------------------------------------------------------------------------------
// Particles exactly on a periodic boundary.

void check_on_boundary(bool at_hi) {
  qs::System s;
  s.set_materials(table(7e8, 0.8, 0.5, 0.1));
  const double L = 0.01, r = 1e-3;
  box(s, 0.0, L, true);
  // Particle 1 exactly at x = lo (or x = hi, which wraps to lo); particle 2 across the
  // boundary, overlapping it by 1% of r through the periodic image.
  const double x1 = at_hi ? L : 0.0;
  const double x2 = L - 1.99 * r;
  s.particles.add(1, 0, r, 2500, {x1, 5e-3, 5e-3}, {0.1, 0.2, 0.0}, {0, 0, 30});
  s.particles.add(2, 0, r, 2500, {x2, 5e-3 + 0.1 * r, 5e-3}, {-0.3, 0.0, 0.1});
  s.settings.dt = 0.2 * s.estimate_time_step().limit(0.2);
  const Vec3 p0 = s.total_momentum();
  ASSERT_NO_THROW(s.setup());
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_GE(s.particles.x[0][i], 0.0);
    EXPECT_LT(s.particles.x[0][i], L);
  }
  EXPECT_EQ(s.contact_count(), 1u) << "the contact across the boundary was not found";
  const std::size_t i1 = s.particles.id[0] == 1 ? 0 : 1;
  EXPECT_EQ(s.particles.x[0][i1], 0.0);  // x == hi wraps to lo exactly
  double scale = 0.0;
  for (std::size_t i = 0; i < 2; ++i) scale += s.particles.mass[i] * norm(s.particles.vel(i));
  ASSERT_NO_THROW(s.run(3000));
  EXPECT_TRUE(all_finite(s));
  EXPECT_EQ(s.contact_count(), 0u);  // they pushed apart
  const Vec3 p = s.total_momentum();
  std::printf("on the boundary (x == %s): |P - P0| = %.3g kg m/s, sum m|v| = %.3g\n", at_hi ? "hi" : "lo", norm(p - p0),
              scale);
  EXPECT_LT(norm(p - p0), 1e-12 * scale);
}

TEST(Stability, ParticleOnPeriodicBoundaryLo) { check_on_boundary(false); }
TEST(Stability, ParticleOnPeriodicBoundaryHi) { check_on_boundary(true); }

// ---------------------------------------------------------------------------------
// Walls faster than skin / (2 dt).

qs::System wall_system(double vz) {
  qs::System s;
  s.set_materials(table(7e8, 0.8, 0.5, 0.1));
  box(s, 0.0, 0.01, false);
  qs::Wall w;
  w.axis = 2;
  w.position = 0.0;
  w.name = "piston";
  w.velocity = {5.0, 0.0, vz};  // the tangential part does not count
  s.walls = {w};
  s.particles.add(1, 0, 1e-3, 2500, {5e-3, 5e-3, 5e-3});
  s.settings.dt = 1e-6;
  s.settings.skin = 2e-4;  // limit skin / (2 dt) = 100 m/s
  return s;
}

TEST(Stability, WallFasterThanHalfTheSkinPerStepIsRefused) {
  qs::System ok = wall_system(99.0);
  ok.settings.allow_large_dt = true;  // the Hertz estimate at wall speed is not under test here
  EXPECT_NO_THROW(ok.setup());
  EXPECT_NO_THROW(ok.advance());

  qs::System bad = wall_system(-101.0);
  bad.settings.allow_large_dt = true;
  const std::string msg = message_of([&] { bad.setup(); });
  EXPECT_TRUE(contains(msg,
                       "at set-up: wall 'piston' moves at 101 m/s along its normal, above the limit "
                       "skin/(2 dt) = 0.0002 m / (2 x 1e-06 s) = 100 m/s"))
      << msg;

  // Changed during a run (as a servo would): refused at the next step, before it moves.
  const double z = ok.walls[0].position;
  ok.walls[0].velocity.z = 150.0;
  std::string run_msg;
  try {
    ok.advance();
  } catch (const qs::InstabilityError& e) {
    run_msg = e.what();
  }
  EXPECT_TRUE(contains(run_msg, "at step 2: wall 'piston' moves at 150 m/s")) << run_msg;
  EXPECT_EQ(ok.walls[0].position, z);
  EXPECT_EQ(ok.step, 1);
}

// ---------------------------------------------------------------------------------
// A quiet packing over many steps: total momentum drifts only by round-off.
//
// Pair forces enter the two particles with opposite signs exactly (force_j = -force),
// so momentum changes only through rounding: per step and particle the kick
// v += (dt/2 / m) f rounds (relative eps/2 each of the product, the quotient and the
// sum) and the force sum over a particle's contacts rounds (eps/2 per addition). A
// worst-case (linear) bound over N steps is therefore
//   |P_N - P_0| <= B = N * 4 eps * (dt * sum_k 2 |F_k| + sum_i m_i |v_i|),
// evaluated with the forces and speeds at sampled steps. Rounding errors behave like a
// random walk, so the drift observed is far below B (about sqrt(N) eps * ...).

TEST(Stability, QuietPackingMomentumDriftIsRoundOff) {
  qs::System s;
  s.set_materials(table(7e8, 0.3, 0.5, 0.1));
  compressed_lattice(s, 3, 1e-3, 1.99e-3, 1e-3, 3, 0.997);  // 27 spheres, all 81 neighbours touching
  s.settings.dt = 0.5 * s.estimate_time_step().limit(0.2);
  // Start with zero total momentum up to round-off.
  Vec3 p{};
  double msum = 0;
  for (std::size_t i = 0; i < s.particles.size(); ++i)
    p = p + s.particles.mass[i] * s.particles.vel(i), msum += s.particles.mass[i];
  for (std::size_t i = 0; i < s.particles.size(); ++i)
    for (int a = 0; a < 3; ++a) s.particles.v[a][i] -= p[a] / msum;
  s.setup();
  const Vec3 p0 = s.total_momentum();
  const std::int64_t N = QS_QUIET_STEPS, block = 1000;
  double bound = 0.0, max_drift = 0.0;
  for (std::int64_t done = 0; done < N; done += block) {
    double fsum = 0.0, mv = 0.0;
    for (std::size_t k = 0; k < s.pairs.size(); ++k)
      fsum += 2.0 * std::sqrt(s.pairs.force[0][k] * s.pairs.force[0][k] + s.pairs.force[1][k] * s.pairs.force[1][k] +
                              s.pairs.force[2][k] * s.pairs.force[2][k]);
    for (std::size_t i = 0; i < s.particles.size(); ++i) mv += s.particles.mass[i] * norm(s.particles.vel(i));
    bound += static_cast<double>(block) * 4.0 * kEps * (s.settings.dt * fsum + mv);
    s.run(block);
    max_drift = std::max(max_drift, norm(s.total_momentum() - p0));
  }
  double fsum = 0.0;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) fsum += std::abs(s.pairs.force[0][k]);
  std::printf(
      "quiet packing, %lld steps, %zu contacts, KE %.3g J: max |P - P0| = %.3g kg m/s, bound B = %.3g "
      "(ratio %.2g); dt * sum|F_x| = %.3g\n",
      static_cast<long long>(N), s.contact_count(), s.kinetic_energy(), max_drift, bound, max_drift / bound,
      s.settings.dt * fsum);
  EXPECT_GT(s.contact_count(), 20u);
  EXPECT_LE(max_drift, bound);
  EXPECT_TRUE(all_finite(s));
}

// ---------------------------------------------------------------------------------
// Convergence order of the integrator.
//
// Two equal spheres, head on, Hertz, no friction. What is measured matters:
//  - contact events: the elastic force goes as d^(3/2), the LIGGGHTS dashpot
//    (-2 sqrt(5/6) beta sqrt(2 Y* sqrt(R* d) m*) v_n) as d^(1/4), so a step that
//    straddles the onset or the separation carries a local error of order dt^(5/2)
//    (elastic) or dt^(5/4) (damped). So the spheres start in contact (overlap
//    d0 = 1e-3 r, approaching): no onset, and the set-up force evaluation is exact;
//  - overlap and relative velocity are compared at fixed times inside the contact,
//    t_m = m T (T = 1/16 of the elastic contact time, an integer number of steps at
//    every dt), before separation; the error is the largest over those times;
//  - the rebound velocity is read at t_end = 2 t_c, well after separation.
// The reference runs with dt_min / 16, so its own error is 1/256 of the finest run's.
//
// Elastic (e = 1): the scheme is velocity Verlet on a smooth conservative force, and
// every error is second order (asserted 1.8 - 2.3).
// Damped (e < 1): the force at step n+1 is evaluated with the half-step velocity
// v(n+1/2) (LIGGGHTS fix nve/sphere order: forces between the two half kicks), an
// O(dt) error in the dashpot force at every step, so the damped trajectory converges
// at first order (asserted 0.8 - 1.3), the error scaling with the damping. This is the
// engine's (and LIGGGHTS') behaviour, kept for parity, not a test artefact.

struct Track {
  std::vector<double> overlap, vrel;  // at t_m
  double rebound = 0;                 // relative velocity after separation
};

Track run_two_sphere(double e, double dt, double T, int samples, double t_end) {
  qs::System s;
  s.set_materials(table(7e8, e));
  const double r = 1e-3, d0 = 1e-3 * r;
  box(s, -0.01, 0.01, false);
  s.particles.add(1, 0, r, 2500, {-r + 0.5 * d0, 0, 0}, {0.5, 0, 0});
  s.particles.add(2, 0, r, 2500, {r - 0.5 * d0, 0, 0}, {-0.5, 0, 0});
  s.settings.dt = dt;
  s.setup();
  Track tr;
  auto state = [&](double& ov, double& vr) {
    const std::size_t a = s.particles.id[0] == 1 ? 0 : 1, b = 1 - a;
    ov = 2 * r - (s.particles.x[0][b] - s.particles.x[0][a]);
    vr = s.particles.v[0][a] - s.particles.v[0][b];  // approach speed, positive while closing
  };
  const std::int64_t per = std::llround(T / dt);
  for (int m = 1; m <= samples; ++m) {
    s.run(per);
    double ov, vr;
    state(ov, vr);
    tr.overlap.push_back(ov);
    tr.vrel.push_back(vr);
  }
  s.run(std::llround(t_end / dt) - s.step);
  double ov;
  state(ov, tr.rebound);
  EXPECT_LT(ov, 0.0) << "not separated at t_end";
  return tr;
}

double slope(const std::vector<double>& dts, const std::vector<double>& errs) {
  // least squares of log(err) on log(dt)
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double n = static_cast<double>(dts.size());
  for (std::size_t k = 0; k < dts.size(); ++k) {
    const double x = std::log(dts[k]), y = std::log(errs[k]);
    sx += x, sy += y, sxx += x * x, sxy += x * y;
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

struct Orders {
  double overlap = 0, velocity = 0, rebound = 0;
};

Orders convergence_table(double e) {
  // Elastic contact time at 1 m/s, t_c = 2.87 (m*^2 / (R* Y*^2 v))^(1/5).
  const qs::MaterialTable mt = table(7e8, e);
  const double r = 1e-3, m = 4.0 / 3.0 * std::numbers::pi * r * r * r * 2500;
  const double Y = mt.constants(0, 0).Yeff;
  const double tc = 2.87 * std::pow(0.25 * m * m / (0.5 * r * Y * Y * 1.0), 0.2);
  const int samples = 12;  // t_m up to 12/16 t_c
  const double T = tc / 16.0;
  const double dt0 = T / 2.0;  // coarsest: 32 steps per contact time (0.58 x the engine's limit)
  const int levels = 5;        // dt0 ... dt0 / 16
  const double dt_ref = dt0 / 256.0;
  const double t_end = 2.0 * tc;

  const Track ref = run_two_sphere(e, dt_ref, T, samples, t_end);
  // A damped contact is shorter: keep the times at which the reference still overlaps.
  int inside = 0;
  while (inside < samples && ref.overlap[static_cast<std::size_t>(inside)] > 0) ++inside;
  EXPECT_GE(inside, 6);
  std::vector<double> dts, e_ov, e_v, e_reb;
  std::printf("e = %.2f: t_c = %.4g s, %d fixed times in contact, reference dt = %.4g s, rebound %.9f m/s\n", e, tc,
              inside, dt_ref, -ref.rebound);
  std::printf("  %-12s %-14s %-14s %-14s\n", "dt (s)", "err overlap", "err v(t_m)", "err rebound");
  for (int l = 0; l < levels; ++l) {
    const double dt = dt0 / std::pow(2.0, l);
    const Track t = run_two_sphere(e, dt, T, samples, t_end);
    double eo = 0, ev = 0;
    for (std::size_t k = 0; k < static_cast<std::size_t>(inside); ++k) {
      eo = std::max(eo, std::abs(t.overlap[k] - ref.overlap[k]));
      ev = std::max(ev, std::abs(t.vrel[k] - ref.vrel[k]));
    }
    dts.push_back(dt);
    e_ov.push_back(eo);
    e_v.push_back(ev);
    e_reb.push_back(std::abs(t.rebound - ref.rebound));
    std::printf("  %-12.4g %-14.4g %-14.4g %-14.4g\n", dt, eo, ev, e_reb.back());
  }
  const Orders o{slope(dts, e_ov), slope(dts, e_v), slope(dts, e_reb)};
  std::printf("  observed order (log-log fit): overlap %.3f, velocity %.3f, rebound velocity %.3f\n", o.overlap,
              o.velocity, o.rebound);
  return o;
}

void expect_in(double v, double lo, double hi, const char* what) {
  EXPECT_GT(v, lo) << what;
  EXPECT_LT(v, hi) << what;
}

TEST(Convergence, TwoSphereImpactSecondOrder) {
  const Orders o = convergence_table(1.0);
  expect_in(o.overlap, 1.8, 2.3, "overlap");
  expect_in(o.velocity, 1.8, 2.3, "velocity");
  expect_in(o.rebound, 1.8, 2.3, "rebound velocity");
}

TEST(Convergence, TwoSphereDampedImpactFirstOrder) {
  const Orders o = convergence_table(0.5);
  expect_in(o.overlap, 0.8, 1.3, "overlap");
  expect_in(o.velocity, 0.8, 1.3, "velocity");
  expect_in(o.rebound, 0.7, 1.3, "rebound velocity");
}

}  // namespace
