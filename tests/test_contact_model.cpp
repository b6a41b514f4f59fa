// Contact-model tests: the Hertz / history / EPSD3 model of docs/engine.md (LIGGGHTS 3.8.0)
// against analytic solutions (Chung & Ooi 2011 benchmarks 1-3, a rolling sphere), against
// LIGGGHTS 3.8.0 (recorded numbers from notes/liggghts.md and a live run), and against the
// formulas of the document evaluated independently here for single contacts.
//
// Every test prints what it measured (std::printf), so a run of
//   qs_tests --gtest_filter='ContactModel*'
// doubles as a report. Tolerances are stated and justified beside each assertion.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "app/liggghts_bridge.hpp"
#include "engine/system.hpp"
#include "state/limits.hpp"
#include "state/models.hpp"

namespace {

using qs::Vec3;
constexpr double kPi = std::numbers::pi;

std::size_t index_of(const qs::System& s, std::int64_t id) {
  for (std::size_t k = 0; k < s.particles.size(); ++k)
    if (s.particles.id[k] == id) return k;
  ADD_FAILURE() << "particle id " << id << " not found";
  return 0;
}

double sphere_mass(double r, double rho) { return 4.0 * kPi / 3.0 * r * r * r * rho; }

// Adds a lower z wall at z = 0 of material `type`, moving with velocity v.
void add_floor(qs::System& s, std::int32_t type, const char* name, Vec3 v = {}) {
  qs::Wall w;
  w.axis = 2;
  w.upper = false;
  w.position = 0.0;
  w.velocity = v;
  w.type = type;
  w.name = name;
  s.walls.push_back(w);
}

// ---------------------------------------------------------------------------------------
// Hertz analytic solution of an elastic normal impact (no damping, no friction).
// F = k delta^{3/2}, k = 4/3 Y* sqrt(R*); m* delta'' = -F; approach speed v.
//   delta_max = (15 m* v^2 / (16 Y* sqrt(R*)))^{2/5}
//   F_max     = k delta_max^{3/2}
//   t_c       = 2 (delta_max / v) int_0^1 dx / sqrt(1 - x^{5/2})
//             = (delta_max / v) (4/5) B(2/5, 1/2)  = 2.9432 delta_max / v
//             = C (m*^2 / (R* Y*^2 v))^{1/5},  C = 2.9432 (15/16)^{2/5} = 2.8682
// The constant is evaluated exactly here with tgamma rather than the rounded 2.868.
struct HertzImpact {
  double delta_max, f_max, t_c, c_const;
};

HertzImpact hertz_impact(double Ys, double Rs, double ms, double v) {
  const double k = 4.0 / 3.0 * Ys * std::sqrt(Rs);
  const double dmax = std::pow(15.0 * ms * v * v / (16.0 * Ys * std::sqrt(Rs)), 0.4);
  const double integral = 0.4 * std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9);  // 1.47164
  const double tc = 2.0 * integral * dmax / v;
  const double c_const = 2.0 * integral * std::pow(15.0 / 16.0, 0.4);
  return {dmax, k * std::pow(dmax, 1.5), tc, c_const};
}

double ystar_same(double E, double nu) { return E / (2.0 * (1.0 - nu * nu)); }

// What a simulated normal impact produced.
struct ImpactRun {
  double delta_max = 0, f_max = 0;
  double t_c = 0;                   // from interpolated zero crossings of the overlap
  std::int64_t touching_steps = 0;  // force evaluations with the contact closed
  double v_out = 0;                 // rebound relative normal speed (positive)
  double dt = 0;
};

// Records overlap / force per step; t_c from linear interpolation of the overlap's
// zero crossings (near delta = 0 the overlap is linear in time because the force
// vanishes there, so the interpolation error is far below dt).
class ImpactRecorder {
 public:
  void sample(double t, double delta, double force, bool touching) {
    if (touching) ++out.touching_steps;
    if (delta > out.delta_max) out.delta_max = delta;
    if (touching && force > out.f_max) out.f_max = force;
    if (have_prev_) {
      if (prev_delta_ < 0.0 && delta >= 0.0) t_in_ = prev_t_ + (t - prev_t_) * (-prev_delta_) / (delta - prev_delta_);
      if (prev_delta_ >= 0.0 && delta < 0.0) {
        t_out_ = prev_t_ + (t - prev_t_) * prev_delta_ / (prev_delta_ - delta);
        ended_ = true;
      }
    }
    prev_t_ = t;
    prev_delta_ = delta;
    have_prev_ = true;
  }
  bool ended() const { return ended_; }
  ImpactRun finish() {
    out.t_c = t_out_ - t_in_;
    return out;
  }
  ImpactRun out;

 private:
  bool have_prev_ = false, ended_ = false;
  double prev_t_ = 0, prev_delta_ = 0, t_in_ = NAN, t_out_ = NAN;
};

// The overlap, the contact force and whether the contact is closed after a step.
struct ImpactSample {
  double delta, force;
  bool touching;
};

// Sets s up and steps it (time step dt) until the contact has closed and opened again,
// recording measure() after each step; at most 100000 steps.
template <class Measure>
ImpactRun record_impact(qs::System& s, double dt, Measure&& measure) {
  s.setup();
  ImpactRecorder rec;
  rec.out.dt = dt;
  const std::int64_t max_steps = 100000;
  for (std::int64_t k = 0; k < max_steps; ++k) {
    s.advance();
    const ImpactSample m = measure();
    rec.sample(s.time, m.delta, m.force, m.touching);
    if (rec.ended() && !m.touching) break;
  }
  EXPECT_TRUE(rec.ended()) << "contact did not end within " << max_steps << " steps";
  return rec.finish();
}

// Two identical spheres, head-on along x, approaching at relative speed v.
ImpactRun run_two_sphere_impact(const qs::Material& mat, double r, double v, double dt) {
  qs::System s;
  s.domain.lo = {-0.1, -0.1, -0.1};
  s.domain.hi = {0.1, 0.1, 0.1};
  // e = 1 (beta = 0: no normal or tangential dashpot), mu = 0, mu_r = 0: elastic Hertz.
  s.set_materials(qs::MaterialTable({mat}, qs::PairCoefficients{1.0, 0.0, 0.0, 0.0}));
  s.settings.dt = dt;
  s.settings.impact_velocity = v;
  s.settings.rolling = qs::RollingModel::Epsd3;
  const double gap = 1e-3 * r;
  s.particles.add(1, 0, r, mat.density, {-(r + 0.5 * gap), 0, 0}, {0.5 * v, 0, 0});
  s.particles.add(2, 0, r, mat.density, {r + 0.5 * gap, 0, 0}, {-0.5 * v, 0, 0});
  ImpactRun out = record_impact(s, dt, [&] {
    const std::size_t a = index_of(s, 1), b = index_of(s, 2);
    const double dist = norm(s.particles.pos(a) - s.particles.pos(b));
    return ImpactSample{2.0 * r - dist, norm(s.particles.f(a)), s.contact_count() > 0};
  });
  const std::size_t a = index_of(s, 1), b = index_of(s, 2);
  out.v_out = s.particles.v[0][b] - s.particles.v[0][a];
  return out;
}

// A sphere falling at speed v onto a lower z wall of material `wall_mat`.
ImpactRun run_sphere_wall_impact(const qs::Material& mat, const qs::Material& wall_mat, double r, double v, double dt) {
  qs::System s;
  s.domain.lo = {-1, -1, 0};
  s.domain.hi = {1, 1, 1};
  s.set_materials(qs::MaterialTable({mat, wall_mat}, qs::PairCoefficients{1.0, 0.0, 0.0, 0.0}));
  s.settings.dt = dt;
  s.settings.impact_velocity = v;
  s.settings.rolling = qs::RollingModel::Epsd3;
  const double gap = 2e-5 * r;
  s.particles.add(1, 0, r, mat.density, {0, 0, r + gap}, {0, 0, -v});
  add_floor(s, 1, "zlo");
  ImpactRun out = record_impact(s, dt, [&] {
    const double z = s.particles.x[2][0];
    return ImpactSample{r - z, norm(s.particles.f(0)), s.wall_contact_count() > 0};
  });
  out.v_out = s.particles.v[2][0];
  return out;
}

void check_against_hertz(const char* label, const ImpactRun& run, const HertzImpact& h, double v) {
  const double e_d = run.delta_max / h.delta_max - 1.0;
  const double e_f = run.f_max / h.f_max - 1.0;
  const double e_t = run.t_c / h.t_c - 1.0;
  const double e_count = static_cast<double>(run.touching_steps) * run.dt / h.t_c - 1.0;
  std::printf(
      "[%s] dt = %.4g s (t_c/dt = %.0f)\n"
      "  delta_max: sim %.10g m   Hertz %.10g m   rel.err %+.3e\n"
      "  F_max    : sim %.10g N   Hertz %.10g N   rel.err %+.3e\n"
      "  t_c      : sim %.10g s   Hertz %.10g s   rel.err %+.3e  (step count x dt: %+.3e; C = %.6f)\n"
      "  rebound / approach speed: %.12f\n",
      label, run.dt, h.t_c / run.dt, run.delta_max, h.delta_max, e_d, run.f_max, h.f_max, e_f, run.t_c, h.t_c, e_t,
      e_count, h.c_const, run.v_out / v);
  // 1 % (the benchmark's criterion). The model force is exactly k delta^{3/2} when e = 1
  // and mu = 0, so what remains is time discretisation at t_c/dt ~ 1000: sampling the
  // peak misses it by O((pi dt/t_c)^2) ~ 1e-5 and the interpolated duration is good to
  // O(dt/t_c)^2. A wrong Y*, R*, m* or a factor in k_n would show up as >= several %.
  EXPECT_NEAR(e_d, 0.0, 0.01) << label;
  EXPECT_NEAR(e_f, 0.0, 0.01) << label;
  EXPECT_NEAR(e_t, 0.0, 0.01) << label;
  // Tighter, for this engine: the measured errors are <= 1e-6 at t_c/dt = 1000 (time
  // discretisation, O((dt/t_c)^2)); 1e-5 leaves a 10x margin and catches, e.g., a mass or
  // radius that is off by 1e-4.
  EXPECT_NEAR(e_d, 0.0, 1e-5) << label;
  EXPECT_NEAR(e_f, 0.0, 1e-5) << label;
  EXPECT_NEAR(e_t, 0.0, 1e-5) << label;
  // The touching-step count resolves t_c to +-dt (0.1 % here); 1 % as well.
  EXPECT_NEAR(e_count, 0.0, 0.01) << label;
  // e = 1: velocity Verlet on a conservative force returns the approach speed up to
  // O(dt^2) errors; the notes measured |e - 1| ~ 5e-10 at t_c/dt ~ 4600. 1e-5 is loose.
  EXPECT_NEAR(run.v_out / v, 1.0, 1e-5) << label;
  ::testing::Test::RecordProperty(std::string(label) + "_delta_max_relerr", std::to_string(e_d));
  ::testing::Test::RecordProperty(std::string(label) + "_F_max_relerr", std::to_string(e_f));
  ::testing::Test::RecordProperty(std::string(label) + "_t_c_relerr", std::to_string(e_t));
}

// ---------------------------------------------------------------------------------------
// Chung & Ooi (2011), test 1: elastic normal impact of two identical spheres.
// Values as in YADE's reproduction of the benchmark (examples/ChungOoi2011/Test1.py):
// R = 0.01 m; glass E = 48 GPa, nu = 0.2, rho = 2800; limestone E = 20 GPa, nu = 0.25,
// rho = 2500; each sphere moves at 10 m/s towards the other (relative speed 20 m/s).
// (Whether the benchmark's "10 m/s" is per sphere or relative does not matter for the
// check: the analytic solution is evaluated for the same relative speed.)
// Contact: Y* = Y/(2(1-nu^2)), R* = R/2, m* = m/2.
TEST(ContactModelHertz, ChungOoiTest1TwoSpheresGlass) {
  const qs::Material glass{"glass", 2800, 4.8e10, 0.2};
  const double r = 0.01, v = 20.0;
  const double m = sphere_mass(r, glass.density);
  const HertzImpact h = hertz_impact(ystar_same(glass.youngs_modulus, glass.poisson_ratio), 0.5 * r, 0.5 * m, v);
  const ImpactRun run = run_two_sphere_impact(glass, r, v, h.t_c / 1000.0);
  check_against_hertz("C&O test 1, glass, two spheres", run, h, v);
}

TEST(ContactModelHertz, ChungOoiTest1TwoSpheresLimestone) {
  const qs::Material limestone{"limestone", 2500, 2.0e10, 0.25};
  const double r = 0.01, v = 20.0;
  const double m = sphere_mass(r, limestone.density);
  const HertzImpact h =
      hertz_impact(ystar_same(limestone.youngs_modulus, limestone.poisson_ratio), 0.5 * r, 0.5 * m, v);
  const ImpactRun run = run_two_sphere_impact(limestone, r, v, h.t_c / 1000.0);
  check_against_hertz("C&O test 1, limestone, two spheres", run, h, v);
}

// Chung & Ooi (2011), test 2: elastic normal impact of a sphere with a plane, R = 0.1 m,
// v = 0.2 m/s; aluminium alloy E = 70 GPa, nu = 0.33, rho = 2699; magnesium alloy
// E = 40 GPa, nu = 0.35, rho = 1800. The brief asks for a wall of the sphere's own
// material (Y* = Y/(2(1-nu^2))); the benchmark's "rigid plane" is covered as well with a
// wall 1000 times stiffer (as YADE does), where Y* -> Y/(1-nu^2). R* = R, m* = m.
// (YADE's script uses nu = 0.30 for the aluminium alloy; 0.33 is used here.)
struct WallCase {
  const char* label;
  qs::Material mat;
  double wall_stiffness_factor;
};

void run_wall_case(const WallCase& c) {
  const double r = 0.1, v = 0.2;
  qs::Material wall = c.mat;
  wall.name = "wall";
  wall.youngs_modulus *= c.wall_stiffness_factor;
  const double nu = c.mat.poisson_ratio;
  const double Ys = 1.0 / ((1.0 - nu * nu) / c.mat.youngs_modulus + (1.0 - nu * nu) / wall.youngs_modulus);
  const HertzImpact h = hertz_impact(Ys, r, sphere_mass(r, c.mat.density), v);
  const ImpactRun run = run_sphere_wall_impact(c.mat, wall, r, v, h.t_c / 1000.0);
  check_against_hertz(c.label, run, h, v);
}

TEST(ContactModelHertz, ChungOoiTest2SphereWallAluminium) {
  run_wall_case({"C&O test 2, Al alloy, same-material wall", {"al", 2699, 7.0e10, 0.33}, 1.0});
  run_wall_case({"C&O test 2, Al alloy, rigid (1000x) wall", {"al", 2699, 7.0e10, 0.33}, 1000.0});
}

TEST(ContactModelHertz, ChungOoiTest2SphereWallMagnesium) {
  run_wall_case({"C&O test 2, Mg alloy, same-material wall", {"mg", 1800, 4.0e10, 0.35}, 1.0});
  run_wall_case({"C&O test 2, Mg alloy, rigid (1000x) wall", {"mg", 1800, 4.0e10, 0.35}, 1000.0});
}

// ---------------------------------------------------------------------------------------
// Restitution (C&O test 3 style), with the exact set-ups of notes/liggghts.md:
// glass E = 4.8e10, nu = 0.2, rho = 2800, r = 0.01; e swept, mu = 0.5, mu_r = 0.1,
// eta_r = 0.3, K_r = 2.25, EPSD3; dt = 1e-8, skin (LIGGGHTS "neighbor") 0.001, 10000 steps.
//   pair: centres at x = -+0.01001 (gap 2e-5), velocities +-5 m/s along x, box +-0.1;
//   wall: centre at z = 0.01001 (1e-5 above the plane z = 0), vz = -10, box z in [0, 0.1].
qs::System restitution_scene(double e, bool wall) {
  qs::System s;
  s.domain.lo = {-0.1, -0.1, wall ? 0.0 : -0.1};
  s.domain.hi = {0.1, 0.1, 0.1};
  s.set_materials(
      qs::MaterialTable({qs::Material{"glass", 2800, 4.8e10, 0.2}}, qs::PairCoefficients{e, 0.5, 0.1, 0.3}));
  s.settings.dt = 1e-8;
  s.settings.skin = 0.001;
  s.settings.rolling = qs::RollingModel::Epsd3;
  s.settings.rolling_stiffness = 2.25;
  s.settings.impact_velocity = 10.0;
  if (wall) {
    s.particles.add(1, 0, 0.01, 2800, {0.0, 0.0, 0.01001}, {0.0, 0.0, -10.0});
    add_floor(s, 0, "zlo");
  } else {
    s.particles.add(1, 0, 0.01, 2800, {-0.01001, 0.0, 0.0}, {5.0, 0.0, 0.0});
    s.particles.add(2, 0, 0.01, 2800, {0.01001, 0.0, 0.0}, {-5.0, 0.0, 0.0});
  }
  return s;
}

constexpr std::int64_t kRestitutionSteps = 10000;

struct Restitution {
  double e_pair, v1_pair;  // e from relative velocity; final vx of particle 1
  double e_wall, vz_wall;  // e and final vz
};

Restitution measure_restitution(double e) {
  Restitution out{};
  {
    qs::System s = restitution_scene(e, false);
    s.setup();
    s.run(kRestitutionSteps);
    EXPECT_EQ(s.contact_count(), 0u) << "pair contact still closed after 10000 steps, e = " << e;
    const std::size_t a = index_of(s, 1), b = index_of(s, 2);
    out.v1_pair = s.particles.v[0][a];
    out.e_pair = (s.particles.v[0][b] - s.particles.v[0][a]) / 10.0;
  }
  {
    qs::System s = restitution_scene(e, true);
    s.setup();
    s.run(kRestitutionSteps);
    EXPECT_EQ(s.wall_contact_count(), 0u) << "wall contact still closed after 10000 steps, e = " << e;
    out.vz_wall = s.particles.v[2][0];
    out.e_wall = out.vz_wall / 10.0;
  }
  return out;
}

std::vector<double> restitution_sweep_values() {
  std::vector<double> es;
  for (int k = 2; k <= 10; ++k) es.push_back(0.1 * k);
  es.back() = 1.0;
  return es;
}

// The deviation of the measured e from the input is mostly a time-discretisation effect
// of the scheme (LIGGGHTS' too): the dashpot sees the half-step velocity v(n+1/2), which
// makes the damped collision first order in dt. At e = 0.2 it is 4.1e-5 at dt = 1e-8 and
// halves with dt; the continuous-model remainder is ~1e-6. At low e the measured value is
// below the input; above e ~ 0.6 the sign varies and |e_in - e| < 2e-6.
TEST(ContactModelRestitution, SweepIsMonotoneAndCloseToInput) {
  const std::vector<double> es = restitution_sweep_values();
  std::vector<Restitution> res;
  std::printf("  e_in   e_pair              e_in-e_pair   e_wall              e_in-e_wall\n");
  for (double e : es) {
    res.push_back(measure_restitution(e));
    const Restitution& r = res.back();
    std::printf("  %.2f   %.15f  %+.3e    %.15f  %+.3e\n", e, r.e_pair, e - r.e_pair, r.e_wall, e - r.e_wall);
  }
  for (std::size_t k = 0; k < es.size(); ++k) {
    const double e = es[k];
    const Restitution& r = res[k];
    if (e < 1.0) {
      // Loose bound: 1e-4, 2.5x the largest deviation measured (4.1e-5 at e = 0.2). A
      // wrong damping constant (e.g. sqrt(5/6) -> 1, or S_n vs k_n in gamma_n) moves e
      // by 1e-2 or more.
      EXPECT_LT(std::fabs(e - r.e_pair), 1e-4) << "e = " << e;
      EXPECT_LT(std::fabs(e - r.e_wall), 1e-4) << "e = " << e;
      // Below the input where the deviation is large enough to have a sign (e <= 0.5:
      // >= 1.2e-5; above that it is within +-2e-6 and changes sign).
      if (e <= 0.5 + 1e-12) {
        EXPECT_LT(r.e_pair, e) << "e = " << e;
        EXPECT_LT(r.e_wall, e) << "e = " << e;
      }
    } else {
      // e = 1: no damping; only the integrator's O(dt^2) error (5e-10 in the notes).
      EXPECT_NEAR(r.e_pair, 1.0, 1e-8);
      EXPECT_NEAR(r.e_wall, 1.0, 1e-8);
    }
    if (k > 0) {
      EXPECT_GT(r.e_pair, res[k - 1].e_pair) << "not monotone at e = " << e;
      EXPECT_GT(r.e_wall, res[k - 1].e_wall) << "not monotone at e = " << e;
    }
  }
  // First-order convergence of the deviation: the e = 0.2 pair at dt/2 (same duration).
  {
    qs::System s = restitution_scene(0.2, false);
    s.settings.dt = 0.5e-8;
    s.setup();
    s.run(2 * kRestitutionSteps);
    const double e_half = (s.particles.v[0][index_of(s, 2)] - s.particles.v[0][index_of(s, 1)]) / 10.0;
    const double ratio = (0.2 - res[0].e_pair) / (0.2 - e_half);
    std::printf("  e = 0.2 pair: e_in - e = %.4e at dt = 1e-8, %.4e at dt = 5e-9 (ratio %.3f)\n", 0.2 - res[0].e_pair,
                0.2 - e_half, ratio);
    // First order: ratio ~2 (measured 1.92; a continuous-model remainder of ~1e-6 keeps
    // it slightly below 2). [1.7, 2.3] separates it from zeroth (1) and second order (4).
    EXPECT_GT(ratio, 1.7);
    EXPECT_LT(ratio, 2.3);
  }
}

// The final velocities that LIGGGHTS 3.8.0 produced for these set-ups, recorded in
// notes/liggghts.md (printed there with %.17g). Runs without LIGGGHTS installed.
TEST(ContactModelRestitution, MatchesRecordedLiggghtsNumbers) {
  struct Row {
    double e, v1_pair, vz_wall;
  };
  const Row rows[] = {{0.2, -0.99979712741676896, 1.9996398732563261},
                      {0.5, -2.4999180583681051, 4.9998793637583203},
                      {0.8, -3.9999940545967765, 7.9999915602154941},
                      {1.0, -5.0000000027486085, 10.00000000350029}};
  for (const Row& row : rows) {
    const Restitution r = measure_restitution(row.e);
    const double e_lig_pair = -row.v1_pair / 5.0, e_lig_wall = row.vz_wall / 10.0;
    const double e_our_pair = -r.v1_pair / 5.0;
    std::printf(
        "  e = %.1f  pair: ours %.17g  LIGGGHTS %.17g  diff %.3e | wall: ours %.17g  LIGGGHTS %.17g  diff %.3e\n",
        row.e, e_our_pair, e_lig_pair, e_our_pair - e_lig_pair, r.e_wall, e_lig_wall, r.e_wall - e_lig_wall);
    // 1e-6 as asked: the model and the step order are LIGGGHTS', so agreement is expected
    // at rounding level (<1e-13); a single wrong term in the damping or integrator would
    // move e by far more than 1e-6 (e.g. dropping the damping's sqrt(5/6): ~1e-2).
    EXPECT_NEAR(e_our_pair, e_lig_pair, 1e-6) << "e = " << row.e;
    EXPECT_NEAR(r.e_wall, e_lig_wall, 1e-6) << "e = " << row.e;
  }
}

// Live comparison: the same scenes exported with qs::write_liggghts and run by the
// installed LIGGGHTS in a single invocation (one `include`d script per scene, separated
// by `clear`, to pay LIGGGHTS' start-up once), final velocities read from the dumps.
TEST(ContactModelRestitution, MatchesLiveLiggghts) {
  if (!qs::liggghts_available()) GTEST_SKIP() << "liggghts is not on PATH; live comparison skipped";
  namespace fs = std::filesystem;
  std::string tmpl = (fs::temp_directory_path() / "qs_contact_model_XXXXXX").string();
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  ASSERT_NE(mkdtemp(buf.data()), nullptr) << "cannot create a temporary directory";
  const std::string dir = buf.data();

  const std::vector<double> es = restitution_sweep_values();
  struct Scene {
    double e;
    bool wall;
    std::string dump;
  };
  std::vector<Scene> scenes;
  std::string master;
  for (double e : es)
    for (bool wall : {false, true}) {
      const std::string tag = std::to_string(scenes.size());
      qs::LiggghtsExport opt;
      opt.steps = kRestitutionSteps;
      opt.thermo_every = kRestitutionSteps;
      opt.dump_every = kRestitutionSteps;
      opt.data_file = "data_" + tag + ".lmp";
      opt.input_file = "in_" + tag + ".lmp";
      opt.dump_file = "dump_" + tag + ".liggghts";
      const qs::System s = restitution_scene(e, wall);
      qs::write_liggghts(s, dir, opt);
      if (!master.empty()) master += "clear\n";
      master += "include " + opt.input_file + "\n";
      scenes.push_back({e, wall, opt.dump_file});
    }
  { std::ofstream(fs::path(dir) / "in.all") << master; }
  const int rc = qs::run_liggghts(dir, "in.all", "log.all");
  ASSERT_EQ(rc, 0) << "LIGGGHTS failed; see " << dir << "/screen.txt";

  double worst = 0.0;
  for (const Scene& sc : scenes) {
    const auto frames = qs::read_liggghts_dump((fs::path(dir) / sc.dump).string());
    ASSERT_FALSE(frames.empty()) << sc.dump;
    const qs::DumpFrame& f = frames.back();
    ASSERT_EQ(f.step, kRestitutionSteps) << sc.dump;
    ASSERT_EQ(f.size(), sc.wall ? 1u : 2u) << sc.dump << ": LIGGGHTS lost atoms";
    double e_lig;
    if (sc.wall)
      e_lig = f.col.at("vz")[0] / 10.0;
    else
      e_lig = (f.col.at("vx")[1] - f.col.at("vx")[0]) / 10.0;  // rows sorted by id

    qs::System s = restitution_scene(sc.e, sc.wall);
    s.setup();
    s.run(kRestitutionSteps);
    double e_our;
    if (sc.wall)
      e_our = s.particles.v[2][0] / 10.0;
    else
      e_our = (s.particles.v[0][index_of(s, 2)] - s.particles.v[0][index_of(s, 1)]) / 10.0;
    std::printf("  %s e_in = %.1f: ours %.17g  LIGGGHTS %.17g  diff %+.3e\n", sc.wall ? "wall" : "pair", sc.e, e_our,
                e_lig, e_our - e_lig);
    // 1e-6: see MatchesRecordedLiggghtsNumbers.
    EXPECT_NEAR(e_our, e_lig, 1e-6) << (sc.wall ? "wall" : "pair") << " e = " << sc.e;
    worst = std::max(worst, std::abs(e_our - e_lig));
  }
  std::printf("  largest |e_ours - e_LIGGGHTS| = %.3e (LIGGGHTS files in %s)\n", worst, dir.c_str());
  RecordProperty("max_abs_e_diff_vs_liggghts", std::to_string(worst));
  if (!HasFailure()) fs::remove_all(dir);
}

// ---------------------------------------------------------------------------------------
// Rolling resistance: a sphere rolling on a plane under gravity, EPSD3 fully mobilised.
//
// With the rolling torque at its cap, M = mu_r R* F_n = mu_r R m g (R* = R for a wall),
// opposing the spin, and no sliding (v = c w, c = R - delta/2 the contact-point lever arm
// that the model uses for the tangential force's torque and the slip velocity):
//   m a = F_t,   I a / c = -c F_t - M   =>   a = -M c / (I + m c^2).
// With I = 0.4 m R^2 and c = R this is a = -(5/7) mu_r g, so the stopping distance is
//   d = v0^2 / (2|a|) = 7 v0^2 / (10 mu_r g).
// That result is not exact for this model:
//  * c = R - delta/2 instead of R: |a| is larger by a factor (1 + 0.214 delta/R), i.e.
//    the distance is shorter by ~6e-4 here (delta/R = 2.75e-3);
//  * the wall rolling quirk (w_rel = w (R - delta/2)/(R - delta)) only changes |w_rel|,
//    and once the torque is capped only its direction counts: no effect;
//  * the cap is reached only after a rotation M_max/k_r (3 steps here); while the spring
//    is elastic EPSD3 adds its dashpot eta_r 2 sqrt(I_r k_r) w, which at full spin is
//    ~60 M_max here. That start-up kick brakes the spin, the tangential spring then
//    passes the loss on to the translation (over ~50 ms of damped ringing), and the
//    rolling speed ends up lower by a fraction ~ 2 eta_r g / (1.4 v0 sqrt(K_r k_n/(1.4 m)))
//    (~0.55 % at v0 = 1 m/s), so the distance by ~1.1 %.
// Hence two checks: the distance from the start against 7 v0^2/(10 mu_r g) within 2 %,
// and the distance from the first capped step against v_eq^2/(2|a(c)|), exact for the
// capped phase. v_eq is the rolling speed implied by the angular momentum about the
// contact point, L = I w_y + m c v_x: the tangential force does not change it
// (dL/dt = -M), so it is insensitive to the slip ringing still going on at that time
// (the centre's speed v_x is not: it still carries the transient).
TEST(ContactModelRolling, Epsd3StoppingDistanceOnPlane) {
  const double R = 0.01, rho = 2500, E = 1e7, nu = 0.25;
  const double mu = 0.5, mu_r = 0.1, g = 9.81, v0 = 1.0;
  qs::System s;
  s.domain.lo = {-0.1, -0.1, 0.0};
  s.domain.hi = {1.5, 0.1, 0.1};
  s.set_materials(qs::MaterialTable({qs::Material{"soft", rho, E, nu}}, qs::PairCoefficients{0.5, mu, mu_r, 0.3}));
  s.settings.dt = 5e-5;
  s.settings.rolling = qs::RollingModel::Epsd3;
  s.settings.rolling_stiffness = 2.25;
  s.settings.gravity = {0, 0, -g};
  s.settings.impact_velocity = v0;
  // Start at the static overlap, where k_n delta = (4/3) Y* sqrt(R) delta^{3/2} = m g.
  const double m = sphere_mass(R, rho);
  const double I = 0.4 * m * R * R;
  const double Ys = ystar_same(E, nu);
  const double delta_eq = std::pow(m * g / (4.0 / 3.0 * Ys * std::sqrt(R)), 2.0 / 3.0);
  const double c = R - 0.5 * delta_eq;
  // Pure rolling in this model means zero slip v_tr = v - c (w x n), i.e. w_y = v0 / c.
  s.particles.add(1, 0, R, rho, {0.0, 0.0, R - delta_eq}, {v0, 0.0, 0.0}, {0.0, v0 / c, 0.0});
  add_floor(s, 0, "floor");
  s.setup();
  const qs::TimeStepEstimate est = s.estimate_time_step();
  std::printf("  delta_eq/R = %.4g, dt = %.3g s (limit %.3g s)\n", delta_eq / R, s.settings.dt,
              est.limit(s.settings.dt_fraction));

  const double a_ideal = 5.0 / 7.0 * mu_r * g;
  const double d_ideal = v0 * v0 / (2.0 * a_ideal);  // = 7 v0^2 / (10 mu_r g)
  const double a_exact = mu_r * g * R * c / (0.4 * R * R + c * c);
  const auto max_steps = static_cast<std::int64_t>(3.0 * v0 / a_ideal / s.settings.dt);
  const double t_settled = 0.1;  // s; the start-up ringing has decayed by then

  const double x0 = s.particles.x[0][0];
  double x_cap = NAN, v_eq_cap = NAN, t_cap = NAN;
  double x_stop = NAN, t_stop = NAN;
  double max_slip_early = 0.0, max_slip = 0.0, max_ft_ratio_early = 0.0, max_ft_ratio = 0.0;
  std::int64_t capped_steps = 0, moving_steps = 0;
  for (std::int64_t k = 0; k < max_steps; ++k) {
    s.advance();
    const double vx = s.particles.v[0][0];
    if (vx <= 0.0) {  // the velocity first reverses (the stored torque pushes it back)
      x_stop = s.particles.x[0][0];
      t_stop = s.time;
      break;
    }
    ++moving_steps;
    ASSERT_EQ(s.wall_contact_count(), 1u) << "lost the floor at t = " << s.time;
    std::size_t kc = 0;
    while (!s.wall_contacts.touching[kc]) ++kc;
    const double Fn = s.wall_contacts.force[2][kc];
    const double Ft = std::hypot(s.wall_contacts.force[0][kc], s.wall_contacts.force[1][kc]);
    const double Mh = std::hypot(s.wall_contacts.roll[0][kc], s.wall_contacts.roll[1][kc]);
    const double Mmax = mu_r * R * std::fabs(Fn);
    const double cz = R - 0.5 * (R - s.particles.x[2][0]);
    const double wy = s.particles.omega[1][0];
    if (std::fabs(Mh - Mmax) <= 1e-12 * Mmax) {
      ++capped_steps;
      if (std::isnan(x_cap)) {
        x_cap = s.particles.x[0][0];
        v_eq_cap = (I * wy + m * cz * vx) / (I / cz + m * cz);
        t_cap = s.time;
      }
    }
    const double slip = std::fabs(vx - cz * wy) / v0, ft_ratio = Ft / (mu * std::fabs(Fn));
    if (s.time < t_settled) {
      max_slip_early = std::max(max_slip_early, slip);
      max_ft_ratio_early = std::max(max_ft_ratio_early, ft_ratio);
    } else {
      max_slip = std::max(max_slip, slip);
      max_ft_ratio = std::max(max_ft_ratio, ft_ratio);
    }
  }
  ASSERT_FALSE(std::isnan(x_stop)) << "did not stop within " << max_steps << " steps";
  ASSERT_FALSE(std::isnan(x_cap)) << "the rolling torque never reached its cap";
  const double d = x_stop - x0, d_cap = x_stop - x_cap;
  const double d_cap_pred = v_eq_cap * v_eq_cap / (2.0 * a_exact);
  std::printf(
      "  stopped (v_x <= 0) after %.5f s; torque capped from t = %.3g s, rolling speed then %.9f m/s\n"
      "  distance from start  : %.9f m   7 v0^2/(10 mu_r g) = %.9f m   rel.err %+.3e\n"
      "  distance after capped: %.9f m   v_eq^2/(2|a(c)|)    = %.9f m   rel.err %+.3e\n"
      "  capped in %lld of %lld moving steps\n"
      "  t < %.2g s: max slip/v0 %.3e, max |F_t|/(mu F_n) %.3f;  later: %.3e, %.4f (5 mu_r/7 = %.4f)\n",
      t_stop, t_cap, v_eq_cap, d, d_ideal, d / d_ideal - 1.0, d_cap, d_cap_pred, d_cap / d_cap_pred - 1.0,
      static_cast<long long>(capped_steps), static_cast<long long>(moving_steps), t_settled, max_slip_early,
      max_ft_ratio_early, max_slip, max_ft_ratio, 5.0 * mu_r / 7.0 / mu);
  RecordProperty("stopping_distance_relerr", std::to_string(d / d_ideal - 1.0));
  RecordProperty("capped_distance_relerr", std::to_string(d_cap / d_cap_pred - 1.0));
  // 2 % (asked): covers the ~1.1 % start-up transient and the 6e-4 lever-arm effect
  // (measured -1.18 %).
  EXPECT_NEAR(d / d_ideal, 1.0, 0.02);
  // Capped phase: constant deceleration, integrated exactly by velocity Verlet; left
  // over are the integral of the decaying slip ringing and the stop detection (< v dt).
  // Measured ~1e-7; 1e-5 still fails for the c = R approximation (6e-4), a wrong cap
  // (R* or mu_r), I or lever arm (>= 1e-2).
  EXPECT_NEAR(d_cap / d_cap_pred, 1.0, 1e-5);
  // The start-up loss is the EPSD3 dashpot kick estimated above. The estimate ignores
  // that the elastic phase lasts only 3 steps, so allow 25 %.
  const double kn_eq = 4.0 / 3.0 * Ys * std::sqrt(R * delta_eq);
  const double loss_est = 2.0 * 0.3 * g / (1.4 * v0 * std::sqrt(2.25 * kn_eq / (1.4 * m)));
  std::printf("  rolling speed lost at start-up: %.4e (estimate %.4e)\n", 1.0 - v_eq_cap / v0, loss_est);
  EXPECT_NEAR((1.0 - v_eq_cap / v0) / loss_est, 1.0, 0.25);
  // The torque must be at its cap throughout (only the first few steps elastic).
  EXPECT_GT(capped_steps, moving_steps - 20);
  // Once settled, it rolls without sliding: F_t = m a = m a(c), far below mu F_n (1e-3
  // relative: F_n = m g up to the decayed normal ringing).
  const double ft_expected = a_exact / (mu * g);
  EXPECT_NEAR(max_ft_ratio, ft_expected, 1e-3 * ft_expected);
  // ... and without slip (measured ~1e-15 v0 once the ringing has decayed).
  EXPECT_LT(max_slip, 1e-8);
}

// ---------------------------------------------------------------------------------------
// Single contacts against the formulas of contact-physics.md, evaluated here with an
// independent implementation (own vector algebra, own effective constants).

struct Coeffs {
  double Ys, Gs, beta, mu, mu_r, eta_r, K_r;
};

Coeffs make_coeffs(const qs::Material& a, const qs::Material& b, const qs::PairCoefficients& pc, double K_r) {
  const double Ys = 1.0 / ((1.0 - a.poisson_ratio * a.poisson_ratio) / a.youngs_modulus +
                           (1.0 - b.poisson_ratio * b.poisson_ratio) / b.youngs_modulus);
  const double Gs = 1.0 / (2.0 * (2.0 - a.poisson_ratio) * (1.0 + a.poisson_ratio) / a.youngs_modulus +
                           2.0 * (2.0 - b.poisson_ratio) * (1.0 + b.poisson_ratio) / b.youngs_modulus);
  const double le = std::log(pc.restitution);
  const double beta = le / std::sqrt(le * le + kPi * kPi);
  return {Ys, Gs, beta, pc.friction, pc.rolling_friction, pc.rolling_damping, K_r};
}

struct RefOut {
  Vec3 F;             // force on A (on B: -F)
  Vec3 tau_a, tau_b;  // torques
  Vec3 s, Mh;         // history after the evaluation, relative to A
  double Fn = 0;
  bool sliding = false, capped = false;
};

Vec3 scale(double k, Vec3 a) { return {k * a.x, k * a.y, k * a.z}; }

// The model of the document for one contact whose geometry is given:
// n (unit, into A), delta, R*, m*, I_r, v_r = v_A - v_B, cw = c_A w_A + c_B w_B,
// w_roll = the relative spin the rolling model sees, lever arms c_A, c_B.
RefOut ref_model(Vec3 n, double delta, double Rs, double ms, double Ir, Vec3 vr, Vec3 cw, Vec3 w_roll, double ca,
                 double cb, const Coeffs& k, double dt, bool update) {
  RefOut o;
  const double vn = dot(vr, n);
  const Vec3 vt = vr - scale(vn, n);
  const Vec3 vtr = vt - cross(cw, n);
  const double sq = std::sqrt(Rs * delta);
  const double Sn = 2.0 * k.Ys * sq, kn = 4.0 / 3.0 * k.Ys * sq, kt = 8.0 * k.Gs * sq;
  const double gn = -2.0 * std::sqrt(5.0 / 6.0) * k.beta * std::sqrt(Sn * ms);
  const double gt = -2.0 * std::sqrt(5.0 / 6.0) * k.beta * std::sqrt(kt * ms);
  o.Fn = kn * delta - gn * vn;
  Vec3 s{};  // zero history before the first evaluation
  if (update) {
    s = s + scale(dt, vtr);
    s = s - scale(dot(s, n), n);
  }
  Vec3 Ft = scale(-kt, s);
  if (kt * norm(s) > k.mu * std::fabs(o.Fn)) {
    Ft = scale(k.mu * std::fabs(o.Fn) / (kt * norm(s)), Ft);
    s = scale(-1.0 / kt, Ft);
    o.sliding = true;
  } else {
    Ft = Ft - scale(gt, vtr);
  }
  o.s = s;
  o.F = scale(o.Fn, n) + Ft;
  o.tau_a = scale(-ca, cross(n, Ft));
  o.tau_b = scale(-cb, cross(n, Ft));
  const Vec3 wt = w_roll - scale(dot(w_roll, n), n);
  const double kr = k.K_r * kn * k.mu_r * k.mu_r * Rs * Rs;
  Vec3 M = scale(dt * kr, wt);  // zero stored torque before
  const double Mmax = std::fabs(o.Fn) * Rs * k.mu_r;
  if (norm(M) > Mmax) {
    M = scale(Mmax / norm(M), M);
    o.Mh = M;
    o.capped = true;
  } else {
    o.Mh = M;
    M = M + scale(k.eta_r * 2.0 * std::sqrt(Ir * kr), wt);
  }
  if (!update) o.Mh = {};  // a set-up evaluation stores nothing
  o.tau_a = o.tau_a - M;
  o.tau_b = o.tau_b + M;
  return o;
}

struct Body {
  Vec3 x, v, w;
  double r, m;
};

RefOut ref_pair(const Body& a, const Body& b, const Coeffs& k, double dt, bool update) {
  // Geometry in LIGGGHTS' order (d = x_A - x_B, r = sqrt(d.d), delta = (r_A + r_B) - r),
  // which the engine follows too: delta is then the same double in both (delta suffers
  // cancellation, so a different order would differ by ~ulp(r)/delta).
  const Vec3 d = a.x - b.x;
  const double r = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
  const double delta = (a.r + b.r) - r;
  const Vec3 n = scale(1.0 / r, d);
  const double ca = a.r - 0.5 * delta, cb = b.r - 0.5 * delta;
  const double Ia = a.m * a.r * a.r, Ib = b.m * b.r * b.r;
  return ref_model(n, delta, a.r * b.r / (a.r + b.r), a.m * b.m / (a.m + b.m), 1.4 * Ia * Ib / (Ia + Ib), a.v - b.v,
                   scale(ca, a.w) + scale(cb, b.w), a.w - b.w, ca, cb, k, dt, update);
}

// Lower z wall at height zw moving tangentially with vw: R* = r, m* = m, I_r = 1.4 m r^2,
// n = +z, rolling sees w (r - delta/2) / (r - delta).
RefOut ref_wall(const Body& a, double zw, Vec3 vw, const Coeffs& k, double dt, bool update) {
  const double dist = a.x.z - zw;
  const double delta = a.r - dist;
  const double ca = a.r - 0.5 * delta;
  return ref_model({0, 0, 1}, delta, a.r, a.m, 1.4 * a.m * a.r * a.r, a.v - vw, scale(ca, a.w),
                   scale(ca / (a.r - delta), a.w), ca, 0.0, k, dt, update);
}

// |got - want| <= rel |want| for a vector (norm-wise, so that components near zero do
// not demand more than the double precision of the whole vector).
void expect_vec(const char* what, Vec3 got, Vec3 want, double rel) {
  const double err = norm(got - want), scale_ = norm(want);
  std::printf("    %-26s engine (% .15e, % .15e, % .15e)\n    %-26s ref    (% .15e, % .15e, % .15e)  rel %.2e\n", what,
              got.x, got.y, got.z, "", want.x, want.y, want.z, scale_ > 0 ? err / scale_ : err);
  EXPECT_LE(err, rel * scale_) << what << ": engine (" << got.x << ", " << got.y << ", " << got.z << ") ref (" << want.x
                               << ", " << want.y << ", " << want.z << ")";
}

// 1e-12 relative (asked): the engine and the reference evaluate the same formulas with
// different association and 1/r vs division; that changes results by a few ulps times
// the mild conditioning of these expressions (no cancellation: approaching contacts, so
// k_n delta and -gamma_n v_n add). A wrong term is orders of magnitude larger.
constexpr double kRel = 1e-12;

const qs::Material kGlass{"glass", 2800, 4.8e10, 0.2};
const qs::Material kSteel{"steel", 7800, 2.1e11, 0.3};
constexpr double kKr = 1.7;  // not the 2.25 default, so that K_r is seen to be used
constexpr double kDt = 1e-6;

// The settings of the single-contact scenes: a 0.1 m box, glass and steel with the pair
// coefficients pc, EPSD3 rolling with K_r = kKr, dt = kDt.
void set_up_glass_steel(qs::System& s, const qs::PairCoefficients& pc) {
  s.domain.lo = {0, 0, 0};
  s.domain.hi = {0.1, 0.1, 0.1};
  s.set_materials(qs::MaterialTable({kGlass, kSteel}, pc));
  s.settings.dt = kDt;
  s.settings.rolling = qs::RollingModel::Epsd3;
  s.settings.rolling_stiffness = kKr;
  s.settings.impact_velocity = 1.0;
}

// Index of the first entry of a contact list that touched at the last evaluation.
template <class List>
std::size_t first_touching(const List& l) {
  std::size_t k = 0;
  while (!l.touching[k]) ++k;
  return k;
}

// The histories stored in entry k of a contact list against the reference's, times
// sign (the list's orientation); a set-up pass must store none.
template <class List>
void expect_stored_histories(const List& l, std::size_t k, const RefOut& ref, double sign) {
  const Vec3 sh{l.shear[0][k], l.shear[1][k], l.shear[2][k]};
  const Vec3 mh{l.roll[0][k], l.roll[1][k], l.roll[2][k]};
  if (norm(ref.s) == 0.0)
    EXPECT_EQ(norm(sh), 0.0) << "tangential history stored by a set-up pass";
  else
    expect_vec("stored spring s", sh, scale(sign, ref.s), kRel);
  if (norm(ref.Mh) == 0.0)
    EXPECT_EQ(norm(mh), 0.0) << "rolling history stored by a set-up pass";
  else
    expect_vec("stored rolling torque M_h", mh, scale(sign, ref.Mh), kRel);
}

struct PairScene {
  qs::System sys;
  Body a, b;
  Coeffs k;
};

// A (glass, r = 0.01, id 1) and B (steel, r = 0.006, id 2), overlapping by delta along
// the oblique direction n0 = (1, 2, -2)/3 (B = A + n0 (r_A + r_B - delta)).
PairScene make_pair_scene(double delta, Vec3 va, Vec3 vb, Vec3 wa, Vec3 wb, const qs::PairCoefficients& pc) {
  PairScene p;
  qs::System& s = p.sys;
  set_up_glass_steel(s, pc);
  const Vec3 n0{1.0 / 3.0, 2.0 / 3.0, -2.0 / 3.0};
  const double ra = 0.01, rb = 0.006;
  const Vec3 xa{0.05, 0.05, 0.05};
  const Vec3 xb = xa + scale(ra + rb - delta, n0);
  s.particles.add(1, 0, ra, kGlass.density, xa, va, wa);
  s.particles.add(2, 1, rb, kSteel.density, xb, vb, wb);
  p.a = {xa, va, wa, ra, sphere_mass(ra, kGlass.density)};
  p.b = {xb, vb, wb, rb, sphere_mass(rb, kSteel.density)};
  p.k = make_coeffs(kGlass, kSteel, pc, kKr);
  return p;
}

void compare_pair(qs::System& s, const RefOut& ref) {
  const std::size_t ia = index_of(s, 1), ib = index_of(s, 2);
  ASSERT_EQ(s.contact_count(), 1u);
  std::printf("    F_n = %.15e N, sliding %d, rolling capped %d\n", ref.Fn, ref.sliding, ref.capped);
  expect_vec("force on A", s.particles.f(ia), ref.F, kRel);
  expect_vec("force on B", s.particles.f(ib), -ref.F, kRel);
  expect_vec("torque on A", s.particles.tq(ia), ref.tau_a, kRel);
  expect_vec("torque on B", s.particles.tq(ib), ref.tau_b, kRel);
  // Stored history is relative to the list's particle i.
  const std::size_t k = first_touching(s.pairs);
  const double sign = s.particles.id[s.pairs.i[k]] == 1 ? 1.0 : -1.0;
  expect_stored_histories(s.pairs, k, ref, sign);
}

// Mirrors the engine's first half kick and drift (fix nve/sphere expressions), from the
// engine's own set-up forces (checked against the reference in the set-up cases), so
// that x(1) is bitwise the engine's and delta(1) is the same double.
void mirror_first_step(const qs::System& s, std::int64_t id, Body& b) {
  const std::size_t i = index_of(s, id);
  const double dt = s.settings.dt, dtf = 0.5 * dt;
  const double dtfm = dtf / s.particles.mass[i];
  const double dtir = (dtf / 0.4) / (s.particles.radius[i] * s.particles.radius[i] * s.particles.mass[i]);
  for (int a = 0; a < 3; ++a) {
    b.v[a] += dtfm * s.particles.force[a][i];
    b.x[a] += dt * b.v[a];
    b.w[a] += dtir * s.particles.torque[a][i];
  }
}

TEST(ContactModelSingleContact, PairSetupStickingElasticRolling) {
  // Approaching (v_n = -(v_A - v_B).n0 < 0), oblique, moderate spins.
  PairScene p = make_pair_scene(2e-5, {0.5, 0.4, -0.3}, {-0.2, 0.1, 0.3}, {10, -20, 5}, {-7, 3, 11},
                                qs::PairCoefficients{0.6, 0.4, 0.05, 0.25});
  const RefOut ref = ref_pair(p.a, p.b, p.k, kDt, false);
  ASSERT_FALSE(ref.sliding);
  ASSERT_FALSE(ref.capped) << "case meant to test the elastic rolling branch with its dashpot";
  ASSERT_LT(dot(p.a.v - p.b.v, ref.F), 0.0);  // sanity: repulsive while approaching
  p.sys.setup();
  compare_pair(p.sys, ref);
}

// A small overlap with fast spins: dt k_r |w_t| exceeds mu_r R* F_n, so the set-up pass
// already caps the rolling torque. (The Coulomb cap cannot act in a set-up pass: the
// history is zero and only the spring is tested; see the next case.)
constexpr double kSmallDelta = 1e-6;
const Vec3 kVaFast{0.3, -0.1, 0.2};
const Vec3 kWaFast{1500, -1000, 500}, kWbFast{-500, 300, 800};
// v_B = v_A - 0.01 n0 - t with t = (0.2, 0.1, 0.2) perpendicular to n0: slow approach.
const Vec3 kVbFast = kVaFast - Vec3{0.01 / 3.0, 0.02 / 3.0, -0.02 / 3.0} - Vec3{0.2, 0.1, 0.2};
const qs::PairCoefficients kFastCoeffs{0.6, 0.4, 0.3, 0.25};

TEST(ContactModelSingleContact, PairSetupCappedRolling) {
  PairScene p = make_pair_scene(kSmallDelta, kVaFast, kVbFast, kWaFast, kWbFast, kFastCoeffs);
  const RefOut ref = ref_pair(p.a, p.b, p.k, kDt, false);
  ASSERT_TRUE(ref.capped) << "case meant to test the rolling cap";
  ASSERT_FALSE(ref.sliding);
  p.sys.setup();
  compare_pair(p.sys, ref);
}

// First time step of the same contact: the spring grows by v_tr(1/2) dt, exceeds
// mu |F_n| (k_t |v_tr| dt >> mu F_n here), so the Coulomb cap acts, and the rolling
// torque is capped again; both capped histories are stored.
TEST(ContactModelSingleContact, PairFirstStepSlidingAndCappedRolling) {
  PairScene p = make_pair_scene(kSmallDelta, kVaFast, kVbFast, kWaFast, kWbFast, kFastCoeffs);
  p.sys.setup();
  Body a = p.a, b = p.b;
  a.x = p.sys.particles.pos(index_of(p.sys, 1));
  b.x = p.sys.particles.pos(index_of(p.sys, 2));
  mirror_first_step(p.sys, 1, a);
  mirror_first_step(p.sys, 2, b);
  p.sys.advance();
  // The integrator itself: x(1) must be what fix nve/sphere gives (bitwise, same ops).
  EXPECT_EQ(p.sys.particles.x[0][index_of(p.sys, 1)], a.x.x);
  EXPECT_EQ(p.sys.particles.x[2][index_of(p.sys, 2)], b.x.z);
  const RefOut ref = ref_pair(a, b, p.k, kDt, true);
  ASSERT_TRUE(ref.sliding) << "case meant to test the Coulomb cap";
  ASSERT_TRUE(ref.capped);
  compare_pair(p.sys, ref);
  // Coulomb limit: |F_t| = mu |F_n| exactly when sliding.
  const Vec3 Ft = ref.F - scale(ref.Fn, scale(1.0 / norm(a.x - b.x), a.x - b.x));
  EXPECT_NEAR(norm(Ft), kFastCoeffs.friction * std::fabs(ref.Fn), 1e-12 * std::fabs(ref.Fn));
}

struct WallScene {
  qs::System sys;
  Body a;
  Coeffs k;
  Vec3 vw;
};

// Glass sphere (r = 0.01) on a lower z wall of steel at z = 0 that slides with
// velocity vw (the wall's own material: pair coefficients [glass][steel]).
WallScene make_wall_scene(double delta, Vec3 v, Vec3 w, Vec3 vw, const qs::PairCoefficients& pc) {
  WallScene ws;
  qs::System& s = ws.sys;
  set_up_glass_steel(s, pc);
  const double r = 0.01;
  const Vec3 x{0.05, 0.05, r - delta};
  s.particles.add(1, 0, r, kGlass.density, x, v, w);
  add_floor(s, 1, "steel floor", vw);
  ws.a = {x, v, w, r, sphere_mass(r, kGlass.density)};
  ws.k = make_coeffs(kGlass, kSteel, pc, kKr);
  ws.vw = vw;
  return ws;
}

void compare_wall(qs::System& s, const RefOut& ref) {
  ASSERT_EQ(s.wall_contact_count(), 1u);
  std::printf("    F_n = %.15e N, sliding %d, rolling capped %d\n", ref.Fn, ref.sliding, ref.capped);
  expect_vec("force on sphere", s.particles.f(0), ref.F, kRel);
  expect_vec("torque on sphere", s.particles.tq(0), ref.tau_a, kRel);
  expect_vec("force on wall", s.walls[0].force, -ref.F, kRel);
  expect_stored_histories(s.wall_contacts, first_touching(s.wall_contacts), ref, 1.0);  // relative to the sphere
}

TEST(ContactModelSingleContact, WallSetupStickingElasticRolling) {
  // delta/r = 1e-3: the rolling quirk factor (r - delta/2)/(r - delta) = 1 + 5e-4 is
  // far above the 1e-12 tolerance, so using w instead would fail.
  WallScene ws =
      make_wall_scene(1e-5, {0.1, 0.2, -0.5}, {3, -4, 2}, {0.3, -0.2, 0.0}, qs::PairCoefficients{0.6, 0.4, 0.05, 0.25});
  const RefOut ref = ref_wall(ws.a, 0.0, ws.vw, ws.k, kDt, false);
  ASSERT_FALSE(ref.sliding);
  ASSERT_FALSE(ref.capped);
  ws.sys.setup();
  compare_wall(ws.sys, ref);
}

TEST(ContactModelSingleContact, WallFirstStepSlidingAndCappedRolling) {
  WallScene ws = make_wall_scene(kSmallDelta, {0.1, 0.2, -0.01}, {900, -700, 300}, {0.3, -0.2, 0.0}, kFastCoeffs);
  ws.sys.setup();
  {  // set-up pass first: capped rolling with zero history, sticking
    const RefOut ref0 = ref_wall(ws.a, 0.0, ws.vw, ws.k, kDt, false);
    ASSERT_TRUE(ref0.capped);
    compare_wall(ws.sys, ref0);
  }
  Body a = ws.a;
  mirror_first_step(ws.sys, 1, a);
  ws.sys.advance();
  EXPECT_EQ(ws.sys.particles.x[2][0], a.x.z);
  const RefOut ref = ref_wall(a, 0.0, ws.vw, ws.k, kDt, true);
  ASSERT_TRUE(ref.sliding) << "case meant to test the Coulomb cap";
  ASSERT_TRUE(ref.capped);
  compare_wall(ws.sys, ref);
}

// Every model choice has exactly one row, with its own name, in the table the scene
// parser, the checkpoint and the LIGGGHTS bridge read names from.
TEST(ModelTables, EveryRollingModelAndLifetimeHasOneRowWithADistinctName) {
  using namespace qs;
  const RollingModel all[] = {RollingModel::None, RollingModel::Epsd, RollingModel::Epsd2, RollingModel::Epsd3};
  std::set<std::string> names;
  for (RollingModel m : all) {
    int rows = 0;
    for (const auto& row : kRollingModels) rows += row.value == m;
    EXPECT_EQ(rows, 1) << to_string(m);
    EXPECT_EQ(describe(m).value, m);
    EXPECT_EQ(value_named(kRollingModels, describe(m).name), m);
    names.insert(describe(m).name);
  }
  EXPECT_EQ(names.size(), std::size(all));
  EXPECT_EQ(names_of(kRollingModels).size(), std::size(kRollingModels));
  EXPECT_FALSE(value_named(kRollingModels, "epsd4").has_value());
  // What LIGGGHTS 3.8.0 reads for each: EPSD2 has no dashpot, only EPSD3 takes K_r.
  EXPECT_TRUE(describe(RollingModel::Epsd).damping);
  EXPECT_FALSE(describe(RollingModel::Epsd2).damping);
  EXPECT_TRUE(describe(RollingModel::Epsd3).stiffness);
  EXPECT_FALSE(describe(RollingModel::Epsd).stiffness);
  for (HistoryLifetime l : {HistoryLifetime::Contact, HistoryLifetime::Liggghts})
    EXPECT_EQ(value_named(kHistoryLifetimes, describe(kHistoryLifetimes, l).name), l);
}

TEST(ParameterRanges, BoundsAreOpenOrClosedAsDocumented) {
  using namespace qs;
  EXPECT_FALSE(kRestitutionRange.contains(0.05));
  EXPECT_TRUE(kRestitutionRange.contains(1.0));
  EXPECT_FALSE(kPoissonRange.contains(0.5));
  EXPECT_TRUE(kRollingStiffnessRange.contains(1.0));
  EXPECT_FALSE(kNonnegative.contains(std::numeric_limits<double>::quiet_NaN()));
  EXPECT_FALSE(kNonnegative.contains(std::numeric_limits<double>::infinity()));
  EXPECT_EQ(kRestitutionRange.problem(1.2), "must be in (0.05, 1], got 1.2");
  EXPECT_EQ(kRollingStiffnessRange.problem(0.5), "must be >= 1, got 0.5");
  EXPECT_EQ(kRestitutionRange.problem(0.8), "");
}

}  // namespace
