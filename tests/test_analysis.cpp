// Analysis measures (analysis/measures.hpp, series.hpp, campaign.hpp): known answers
// computed by hand, synthetic series with exact cycle counts and N_IL, fits on seeded
// noisy data, file round trips and refusals, and the figure script on a generated
// campaign.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

#include "analysis/campaign.hpp"
#include "checkpoint/results.hpp"
#include "measures/measures.hpp"
#include "measures/series.hpp"
#include "checkpoint/checkpoint.hpp"
#include "state/error.hpp"

namespace an = qs::analysis;
namespace fs = std::filesystem;
using qs::Vec3;

namespace {

constexpr double kPi = std::numbers::pi;

// A fresh folder in the temp space, removed at the end of the test (kept, and its path
// printed, if QS_KEEP_TEST_FILES is set: to look at the figures).
struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name) {
    path = fs::temp_directory_path() / ("qs_analysis_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    if (std::getenv("QS_KEEP_TEST_FILES"))
      std::printf("kept %s\n", path.c_str());
    else
      fs::remove_all(path);
  }
};

qs::System empty_system(std::array<bool, 3> periodic, std::array<double, 3> lo, std::array<double, 3> hi) {
  qs::System s;
  s.domain.lo = lo;
  s.domain.hi = hi;
  s.domain.periodic = periodic;
  s.set_materials(
      qs::MaterialTable({qs::Material{"sand", 2650, 7e10, 0.25}}, qs::PairCoefficients{0.8, 0.5, 0.1, 0.3}));
  s.settings.dt = 1e-8;
  return s;
}

// m x m x m spheres of radius r on a simple cubic lattice of spacing d that fills a
// periodic box of side m d (ids 0, 1, ..., z fastest).
qs::System periodic_cubic_lattice(int m, double r, double d) {
  qs::System s = empty_system({true, true, true}, {0, 0, 0}, {m * d, m * d, m * d});
  std::int64_t id = 0;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j)
      for (int k = 0; k < m; ++k) s.particles.add(id++, 0, r, 2650, Vec3{(i + 0.5) * d, (j + 0.5) * d, (k + 0.5) * d});
  return s;
}

// Hertz normal force of two static spheres (no dashpot at zero velocity), from the
// textbook formula with LIGGGHTS' effective modulus: F = 4/3 Y* sqrt(R* d) d.
double hertz(double E, double nu, double reff, double overlap) {
  const double ystar = 1.0 / (2.0 * (1.0 - nu * nu) / E);
  return 4.0 / 3.0 * ystar * std::sqrt(reff * overlap) * overlap;
}

bool near_rel(double a, double b, double rel) { return std::abs(a - b) <= rel * std::max(std::abs(a), std::abs(b)); }

}  // namespace

// ---- 1. known answers ------------------------------------------------------------------

TEST(Stress, SummaryInvariants) {
  // Hydrostatic: p = s, q = 0. Axial (triaxial) s1 = 150, s3 = 75 kPa: q = s1 - s3.
  qs::Mat3 iso{{{100e3, 0, 0}, {0, 100e3, 0}, {0, 0, 100e3}}};
  auto a = an::stress_summary(iso);
  EXPECT_DOUBLE_EQ(a.p, 100e3);
  EXPECT_NEAR(a.q, 0.0, 1e-9);
  qs::Mat3 k0{{{75e3, 0, 0}, {0, 75e3, 0}, {0, 0, 150e3}}};
  a = an::stress_summary(k0);
  EXPECT_DOUBLE_EQ(a.p, 100e3);
  EXPECT_NEAR(a.q, 75e3, 1e-6);
  // Simple shear: q = sqrt(3) |tau| for a pure shear sigma_xz = sigma_zx = -tau.
  qs::Mat3 sh{{{0, 0, -10e3}, {0, 0, 0}, {-10e3, 0, 0}}};
  a = an::stress_summary(sh);
  EXPECT_DOUBLE_EQ(a.tau, 10e3);
  EXPECT_NEAR(a.q, std::sqrt(3.0) * 10e3, 1e-6);
  EXPECT_DOUBLE_EQ(an::pore_pressure_ratio(25e3, 100e3), 0.75);
  EXPECT_THROW(an::pore_pressure_ratio(1.0, 0.0), qs::Error);
}

TEST(Stress, TwoParticlesByHand) {
  qs::System s = empty_system({false, false, false}, {-0.01, -0.01, -0.01}, {0.01, 0.01, 0.01});
  const double r1 = 1e-3, r2 = 0.8e-3, overlap = 2e-6;
  const double dist = r1 + r2 - overlap;
  const Vec3 n{1 / std::sqrt(3.0), -1 / std::sqrt(3.0), 1 / std::sqrt(3.0)};
  s.particles.add(1, 0, r1, 2650, Vec3{0, 0, 0});
  s.particles.add(2, 0, r2, 2650, dist * n);
  s.setup();
  const double F = hertz(7e10, 0.25, r1 * r2 / (r1 + r2), overlap);
  const double V = 0.02 * 0.02 * 0.02;
  EXPECT_DOUBLE_EQ(an::specimen_volume(s), V);
  const qs::Mat3 sig = an::specimen_stress(s);
  // sigma_ab = F |l| n_a n_b / V (either orientation of the pair gives the same).
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      EXPECT_TRUE(near_rel(sig[a][b], F * dist * n[a] * n[b] / V, 1e-9)) << a << b << ": " << sig[a][b];
  const auto parts = an::stress_parts(s);
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      EXPECT_DOUBLE_EQ(parts.total[a][b], sig[a][b]);
      EXPECT_NEAR(parts.tangential[a][b], 0.0, 1e-12 * std::abs(sig[0][0]));
    }
  const auto st = an::stress_summary(sig);
  EXPECT_TRUE(near_rel(st.p, F * dist / (3 * V), 1e-9));
  std::printf("[two particles] F = %.6g N, p = %.6g Pa (hand %.6g Pa)\n", F, st.p, F * dist / (3 * V));
}

TEST(Stress, ParticleOnWallByHand) {
  // Periodic x, y; walls bound z to [0, H]. One sphere pressed into the lower wall.
  const double L = 0.01, H = 0.008, r = 1e-3, overlap = 3e-6;
  qs::System s = empty_system({true, true, false}, {0, 0, -0.001}, {L, L, 0.01});
  s.walls.push_back(qs::Wall{2, false, 0.0, {}, 0, "bottom"});
  s.walls.push_back(qs::Wall{2, true, H, {}, 0, "top"});
  s.particles.add(1, 0, r, 2650, Vec3{0.004, 0.005, r - overlap});
  s.setup();
  ASSERT_EQ(s.wall_contact_count(), 1u);
  const double V = L * L * H;
  EXPECT_DOUBLE_EQ(an::specimen_volume(s), V);  // the wall gap, not the box
  const double F = hertz(7e10, 0.25, r, overlap);
  const qs::Mat3 sig = an::specimen_stress(s);
  EXPECT_TRUE(near_rel(sig[2][2], (r - overlap) * F / V, 1e-9)) << sig[2][2];
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      if (a != 2 || b != 2) {
        EXPECT_NEAR(sig[a][b], 0.0, 1e-12 * sig[2][2]);
      }
  // Void ratio of this specimen: V / (4/3 pi r^3) - 1.
  EXPECT_TRUE(near_rel(an::void_ratio(s), V / (4.0 / 3.0 * kPi * r * r * r) - 1.0, 1e-14));
}

TEST(Stress, NormalPlusTangentialIsTotal) {
  // Two spheres sliding past each other with friction: a tangential force builds up.
  qs::System s = empty_system({false, false, false}, {-0.01, -0.01, -0.01}, {0.01, 0.01, 0.01});
  const double r = 1e-3;
  s.particles.add(1, 0, r, 2650, Vec3{0, 0, 0}, Vec3{0.05, 0, 0});
  s.particles.add(2, 0, r, 2650, Vec3{0, 0, 2 * r - 4e-6}, Vec3{-0.05, 0, 0});
  s.setup();
  s.run(50);
  ASSERT_EQ(s.contact_count(), 1u);
  const auto parts = an::stress_parts(s);
  const qs::Mat3 total = s.contact_stress(parts.volume);
  double tmax = 0.0;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      EXPECT_DOUBLE_EQ(parts.total[a][b], total[a][b]);
      EXPECT_NEAR(parts.normal[a][b] + parts.tangential[a][b], total[a][b], 1e-12 * std::abs(total[2][2]));
      tmax = std::max(tmax, std::abs(parts.tangential[a][b]));
    }
  EXPECT_GT(tmax, 1e-3 * std::abs(total[2][2]));  // the split is not trivially all-normal
  EXPECT_NEAR(parts.normal[0][2], parts.normal[2][0], 1e-12 * std::abs(total[2][2]));
}

TEST(Fabric, SimpleCubicLattice) {
  // 4 x 4 x 4 spheres on a simple cubic lattice in a periodic box, slightly overlapping:
  // every particle has 6 contacts along +-x, +-y, +-z.
  const int m = 4;
  const double r = 1e-3, d = 2 * r * (1 - 1e-4);
  qs::System s = periodic_cubic_lattice(m, r, d);
  s.setup();
  const auto c = an::coordination(s);
  EXPECT_EQ(c.n_particles, 64u);
  EXPECT_EQ(c.n_contacts, 192u);
  EXPECT_EQ(c.rattlers(), 0u);
  EXPECT_DOUBLE_EQ(c.z_m, 6.0);
  EXPECT_DOUBLE_EQ(c.z, 6.0);
  const auto f = an::fabric(s);
  EXPECT_EQ(f.n_contacts, 192u);
  EXPECT_NEAR(f.a_c, 0.0, 1e-12);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(f.phi[a][a], 1.0 / 3.0, 1e-14);
  // Stress: 64 contacts per axis, each F d: sigma_aa = 64 F d / (m d)^3; p the same.
  const double F = hertz(7e10, 0.25, r / 2, 2 * r - d);
  const auto st = an::stress_summary(an::specimen_stress(s));
  EXPECT_TRUE(near_rel(st.p, 64 * F * d / std::pow(m * d, 3), 1e-9));
  EXPECT_NEAR(st.q, 0.0, 1e-9 * st.p);
  // e of a simple cubic packing: 6/pi - 1.
  EXPECT_TRUE(near_rel(an::void_ratio(s), std::pow(d / (2 * r), 3) * 6 / kPi - 1, 1e-12));
  std::printf("[sc lattice] z_m = %.15g, a_c = %.3g, e = %.6f (6/pi - 1 = %.6f)\n", c.z_m, f.a_c, an::void_ratio(s),
              6 / kPi - 1);
}

TEST(Core, SimpleCubicLatticeBetweenWallsIsTheBulk) {
  // 12 layers of a 4 x 4 simple cubic lattice (periodic x, y), with empty gaps of 0.25
  // and 0.75 spacings at the z walls. A core leaving 2.5 spacings at each wall is 8
  // spacings thick: it holds 8 whole periods of the lattice, so its exact sphere-slab
  // volumes give the simple cubic packing's e, 8 layers of 6-contact particles, and as
  // many z contacts as x and y ones (a_c = 0); the box counts the gaps.
  const int m = 4, n = 12;
  const double r = 1e-3, d = 2 * r * (1 - 1e-4), g1 = 0.25 * d, g2 = 0.75 * d, H = n * d + g1 + g2;
  qs::System s = empty_system({true, true, false}, {0, 0, -0.001}, {m * d, m * d, H + 0.001});
  s.walls.push_back(qs::Wall{2, false, 0.0, {}, 0, "bottom"});
  s.walls.push_back(qs::Wall{2, true, H, {}, 0, "top"});
  std::int64_t id = 0;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j)
      for (int k = 0; k < n; ++k)
        s.particles.add(id++, 0, r, 2650, Vec3{(i + 0.5) * d, (j + 0.5) * d, g1 + (k + 0.5) * d});
  s.setup();
  const double e_sc = std::pow(d / (2 * r), 3) * 6 / kPi - 1;
  const an::CoreMeasures c = an::core_measures(s, 2.5 * d / (2 * r));
  ASSERT_TRUE(c.defined);
  EXPECT_TRUE(near_rel(c.hi - c.lo, 8 * d, 1e-12));
  EXPECT_TRUE(near_rel(c.e, e_sc, 1e-12)) << c.e << " vs " << e_sc;
  EXPECT_EQ(c.n_particles, static_cast<std::size_t>(8 * m * m));
  EXPECT_DOUBLE_EQ(c.z_m, 6.0);
  EXPECT_NEAR(c.a_c, 0.0, 1e-12);
  EXPECT_TRUE(near_rel(an::void_ratio(s), H / (n * d) * (e_sc + 1) - 1, 1e-12));  // the box: looser
  // A sphere cut by the slab's planes counts with its part inside.
  EXPECT_TRUE(near_rel(an::sphere_slab_volume(0.0, r, 0.0, 1.0), 2.0 / 3.0 * kPi * r * r * r, 1e-14));
  EXPECT_TRUE(near_rel(an::sphere_slab_volume(0.0, r, -1.0, 1.0), 4.0 / 3.0 * kPi * r * r * r, 1e-14));
  EXPECT_EQ(an::sphere_slab_volume(0.0, r, 2 * r, 1.0), 0.0);
  // Not a prepared specimen (z periodic, or lateral walls): not defined.
  qs::System p = empty_system({true, true, true}, {0, 0, 0}, {m * d, m * d, m * d});
  p.particles.add(1, 0, r, 2650, Vec3{d, d, d});
  EXPECT_FALSE(an::core_measures(p).defined);
  EXPECT_TRUE(std::isnan(an::core_measures(p).e));
}

TEST(Fabric, KnownNormals) {
  // All along z: phi = diag(0, 0, 1), a = diag(-5/2, -5/2, 5), a_c = sqrt(3/2 * 37.5) = 7.5.
  const auto f = an::fabric(std::vector<Vec3>{{0, 0, 1}, {0, 0, -2}, {0, 0, 0.5}});
  EXPECT_DOUBLE_EQ(f.a_c, 7.5);
  EXPECT_DOUBLE_EQ(f.principal[0], 5.0);
  EXPECT_DOUBLE_EQ(std::abs(f.directions[0].z), 1.0);
  // Six lattice directions: isotropic.
  const auto g = an::fabric(std::vector<Vec3>{{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}});
  EXPECT_NEAR(g.a_c, 0.0, 1e-15);
  EXPECT_THROW(an::fabric(std::vector<Vec3>{{0, 0, 0}}), qs::Error);
}

TEST(Fabric, AnisotropicDistributionMatchesAnalytic) {
  // Normals drawn from E(n) = (1 + a_ij n_i n_j) / (4 pi) with a = a0 diag(-1/2, -1/2, 1)
  // (rejection sampling): phi = I/3 + 2/15 a, so the measured a must be a and
  // a_c = sqrt(3/2 a:a) = 3/2 a0. Sampling error: sd(n_z^2) = sqrt(4/45) ~ 0.3 for
  // near-uniform normals, so sd(a_zz) ~ 7.5 * 0.3 / sqrt(N) and sd(a_c) ~ 1.5 sd(a_zz).
  // The distribution is tilted (rotated about y) so the principal direction is not an axis.
  const double a0 = 0.4, tilt = 0.5;
  std::mt19937_64 rng(12345);
  std::normal_distribution<double> gauss;
  std::uniform_real_distribution<double> u(0, 1);
  const Vec3 axis{std::sin(tilt), 0, std::cos(tilt)};
  std::vector<Vec3> normals;
  const std::size_t N = 1000000;
  while (normals.size() < N) {
    Vec3 v{gauss(rng), gauss(rng), gauss(rng)};
    v = (1 / qs::norm(v)) * v;
    const double c = qs::dot(v, axis);
    const double density = 1 + a0 * (1.5 * c * c - 0.5);
    if (u(rng) * (1 + a0) < density) normals.push_back(v);
  }
  const auto f = an::fabric(normals);
  const double expected = 1.5 * a0, sd = 1.5 * 7.5 * 0.3 / std::sqrt(double(N)), tol = 4 * sd;
  EXPECT_NEAR(f.a_c, expected, tol);
  EXPECT_NEAR(f.principal[0], a0, tol / 1.5);
  EXPECT_NEAR(f.principal[1], -a0 / 2, tol / 1.5);
  EXPECT_NEAR(f.principal[2], -a0 / 2, tol / 1.5);
  EXPECT_GT(std::abs(qs::dot(f.directions[0], axis)), 0.999);
  std::printf(
      "[fabric] a_c measured %.5f, analytic %.5f (sd %.4f, N = %zu); principal %.4f %.4f %.4f; "
      "major direction . axis = %.6f\n",
      f.a_c, expected, sd, N, f.principal[0], f.principal[1], f.principal[2], std::abs(qs::dot(f.directions[0], axis)));
}

TEST(Coordination, RattlersAndGluedExcluded) {
  // A tetrahedron A B C D of mutual contacts (6), E hanging on A (N_p1), I isolated
  // (N_p0), F frozen touching B, G free touching only F (a rattler once F is left out),
  // H glued to the bottom wall touching D. Counted: N_p = 7 (A..E, G, I), N_c = 7,
  // N_p0 = 2 (G, I), N_p1 = 1 (E): z_m = (14 - 1) / (7 - 2 - 1) = 3.25, z = 2.
  const double r = 1e-3, a = 2 * r * 0.999;
  qs::System s = empty_system({false, false, false}, {-0.02, -0.02, -0.02}, {0.02, 0.02, 0.02});
  s.walls.push_back(qs::Wall{2, false, -0.015, {}, 0, "bottom"});
  const Vec3 A{0, 0, 0}, B{a, 0, 0}, C{a / 2, a * std::sqrt(3.0) / 2, 0},
      D{a / 2, a * std::sqrt(3.0) / 6, a * std::sqrt(2.0 / 3.0)};
  s.particles.add(1, 0, r, 2650, A);
  s.particles.add(2, 0, r, 2650, B);
  s.particles.add(3, 0, r, 2650, C);
  s.particles.add(4, 0, r, 2650, D);
  s.particles.add(5, 0, r, 2650, A - Vec3{a, 0, 0});                       // E
  s.particles.add(6, 0, r, 2650, B + Vec3{a, 0, 0}, {}, {}, qs::kFrozen);  // F
  s.particles.add(7, 0, r, 2650, B + Vec3{a, 0, -a});                      // G touches F only
  s.particles.add(8, 0, r, 2650, D + Vec3{0, 0, a}, {}, {}, 0);            // H glued to wall 0
  s.particles.add(9, 0, r, 2650, Vec3{-0.012, 0.012, -0.012});             // I
  s.setup();
  ASSERT_EQ(s.contact_count(), 10u);  // the engine sees 6 + E-A + F-B + G-F + H-D
  const auto c = an::coordination(s);
  EXPECT_EQ(c.n_particles, 7u);
  EXPECT_EQ(c.n_excluded, 2u);
  EXPECT_EQ(c.n_contacts, 7u);
  EXPECT_EQ(c.n_p0, 2u);
  EXPECT_EQ(c.n_p1, 1u);
  EXPECT_DOUBLE_EQ(c.z_m, 3.25);
  EXPECT_DOUBLE_EQ(c.z, 2.0);
  EXPECT_EQ(an::fabric(s).n_contacts, 7u);
  // The count function alone: Thornton's formula on hand-made counts.
  const auto h = an::coordination_from_counts({3, 3, 3, 4, 1, 0, 0, 2});  // 16 ends -> N_c = 8
  EXPECT_DOUBLE_EQ(h.z_m, (16.0 - 1) / (8 - 2 - 1));
  EXPECT_THROW(an::coordination_from_counts({1, 1, 1}), qs::Error);
}

// ---- 2. cycle counting and N_IL -----------------------------------------------------

namespace {

// The cycle count of gamma = A sin(2 pi t / T) by the paper's definition: quarter k
// (k = floor(4 t / T)) starts at mark k/4 and is interpolated linearly in gamma: |g|/A
// on the way out (even k), 1 - |g|/A on the way back (odd k).
double sine_cycles(double t, double T, double A) {
  const int k = static_cast<int>(std::floor(4 * t / T + 1e-9));
  const double g = std::abs(A * std::sin(2 * kPi * t / T)) / A;
  return 0.25 * k + 0.25 * (k % 2 == 0 ? g : 1 - g);
}

// Rows of a sampled strain history with the wall direction at each row = the sign of
// the next increment (the direction the wall moves from that row on).
std::vector<std::int8_t> directions_of(const std::vector<double>& g) {
  std::vector<std::int8_t> d(g.size(), 1);
  for (std::size_t r = 0; r + 1 < g.size(); ++r) d[r] = g[r + 1] >= g[r] ? 1 : -1;
  if (g.size() > 1) d.back() = d[g.size() - 2];
  return d;
}

// Triangle wave of amplitude A and period T (constant wall speed), starting at 0 upward.
double triangle(double t, double T, double A) {
  const double ph = t / T - std::floor(t / T);
  if (ph < 0.25) return 4 * A * ph;
  if (ph < 0.75) return A * (2 - 4 * ph);
  return A * (4 * ph - 4);
}

}  // namespace

TEST(Cycles, SineGivesExactFractionalCounts) {
  const double T = 0.02, A = 1e-3;
  const int per_cycle = 400;
  std::vector<double> t, g;
  for (int k = 0; k <= static_cast<int>(3.3 * per_cycle); ++k) {  // ends mid-quarter heading out
    t.push_back(k * T / per_cycle);
    g.push_back(A * std::sin(2 * kPi * t.back() / T));
  }
  const auto d = directions_of(g);
  const auto n = an::count_cycles(g, d);
  an::CycleCounter live(A);  // the first amplitude given: the live count is exact too
  double worst = 0.0, worst_live = 0.0;
  for (std::size_t r = 0; r < g.size(); ++r) {
    const double want = sine_cycles(t[r], T, A);
    worst = std::max(worst, std::abs(n[r] - want));
    worst_live = std::max(worst_live, std::abs(live.add(g[r], d[r]) - want));
  }
  EXPECT_LT(worst, 1e-12);
  EXPECT_LT(worst_live, 1e-12);  // constant amplitude: the live estimate is exact too
  an::CycleCounter blind;        // without it the first quarter holds at 0 until the reversal
  EXPECT_EQ(blind.add(g[0], d[0]), 0.0);
  EXPECT_EQ(blind.add(g[50], d[50]), 0.0);
  EXPECT_NEAR(n[per_cycle / 8], 0.25 * std::sin(kPi / 4), 1e-12);  // t = T/8
  EXPECT_NEAR(n.back(), sine_cycles(t.back(), T, A), 1e-12);
  const auto ev = an::cycle_events(g, d);
  ASSERT_EQ(ev.size(), 1u + 13u);  // start + 13 quarter events in 3.3 cycles
  EXPECT_EQ(ev[1].kind, an::CycleEvent::Kind::PositiveAmplitude);
  EXPECT_DOUBLE_EQ(ev[1].position, per_cycle / 4);
  EXPECT_EQ(ev[2].kind, an::CycleEvent::Kind::Zero);
  EXPECT_NEAR(ev[2].position, per_cycle / 2, 1e-9);
  EXPECT_DOUBLE_EQ(ev[3].mark, 0.75);
  const auto peaks = an::cycle_peaks(g, n);
  ASSERT_EQ(peaks.size(), 4u);
  EXPECT_NEAR(peaks[1].gamma_max, A, 1e-15);
  EXPECT_NEAR(peaks[1].gamma_min, -A, 1e-15);
  std::printf("[sine] 3.3 cycles, %zu rows: max |N - exact| batch %.2g, live %.2g\n", g.size(), worst, worst_live);
}

TEST(Cycles, GrowingAmplitudeLiveVersusBatch) {
  // Amplitude doubles every cycle: the live count cannot know the next amplitude on the
  // way out (it holds at the quarter mark once past the previous amplitude), but agrees
  // with the batch count on every way back to zero and at every event.
  const double T = 1.0;
  std::vector<double> g;
  const int per = 200;
  for (int k = 0; k <= 4 * per; ++k) {
    const double t = double(k) / per;
    g.push_back(triangle(t, T, 1e-4 * std::pow(2.0, std::floor(t / T))));
  }
  // (The triangle is 0 at whole cycles, so changing the amplitude there is continuous.)
  const auto d = directions_of(g);
  const auto batch = an::count_cycles(g, d);
  an::CycleCounter live;
  int differ_out = 0;
  for (std::size_t r = 0; r < g.size(); ++r) {
    const double t = double(r) / per, exact = t / T;  // triangle: N is linear in time
    EXPECT_NEAR(batch[r], exact, 1e-12) << "row " << r;
    const double l = live.add(g[r], d[r]);
    const double ph = 4 * (t - std::floor(t));
    const bool heading_out = (ph < 1 || (ph >= 2 && ph < 3));
    if (!heading_out) {
      EXPECT_NEAR(l, exact, 1e-12) << "row " << r;
    }
    if (std::abs(l - exact) > 1e-9) ++differ_out;
    EXPECT_LE(l, std::floor(4 * t + 1e-9) / 4 + 0.25 + 1e-12);  // never past the next mark
  }
  EXPECT_GT(differ_out, 0);  // the estimate really is an estimate
}

TEST(Cycles, DriftWithoutZeroCrossingsAndMirroring) {
  // Reversals at +2, +1, +3, +1.5 (x 1e-3): after the first, the strain never returns to
  // zero, so each reversal is the next amplitude: marks 0.25, 0.75, 1.25, 1.75.
  std::vector<double> knots{0, 2, 1, 3, 1.5, 2.5};
  std::vector<double> g;
  for (std::size_t k = 0; k + 1 < knots.size(); ++k)
    for (int i = 0; i < 10; ++i) g.push_back(1e-3 * (knots[k] + (knots[k + 1] - knots[k]) * i / 10.0));
  g.push_back(1e-3 * knots.back());
  const auto d = directions_of(g);
  const auto ev = an::cycle_events(g, d);
  ASSERT_EQ(ev.size(), 5u);
  EXPECT_DOUBLE_EQ(ev[1].mark, 0.25);
  EXPECT_DOUBLE_EQ(ev[2].mark, 0.75);
  EXPECT_EQ(ev[2].kind, an::CycleEvent::Kind::NegativeAmplitude);
  EXPECT_DOUBLE_EQ(ev[3].mark, 1.25);
  EXPECT_DOUBLE_EQ(ev[4].mark, 1.75);
  const auto n = an::count_cycles(g, d);
  EXPECT_NEAR(n[15], 0.5, 1e-12);  // half way from +2 to +1
  // A test that starts in -x counts the same as its mirror image.
  std::vector<double> gm(g.size());
  std::vector<std::int8_t> dm(d.size());
  for (std::size_t r = 0; r < g.size(); ++r) {
    gm[r] = -g[r];
    dm[r] = static_cast<std::int8_t>(-d[r]);
  }
  const auto nm = an::count_cycles(gm, dm);
  for (std::size_t r = 0; r < g.size(); ++r) EXPECT_DOUBLE_EQ(nm[r], n[r]);
  EXPECT_DOUBLE_EQ(an::cycle_events(gm, dm)[1].gamma, -2e-3);
  EXPECT_THROW(an::count_cycles(g, std::vector<std::int8_t>(3, 1)), qs::Error);
}

TEST(Cycles, CounterStateRoundTrips) {
  const double T = 0.01, A = 5e-4;
  std::vector<double> g;
  for (int k = 0; k < 1000; ++k) g.push_back(triangle(k * T / 300.0, T, A * (1 + 0.1 * k / 300.0)));
  const auto d = directions_of(g);
  an::CycleCounter a;
  for (std::size_t r = 0; r < 437; ++r) a.add(g[r], d[r]);
  an::CycleCounter b = an::CycleCounter::load(a.save());
  EXPECT_EQ(b.rows(), a.rows());
  EXPECT_EQ(b.events().size(), a.events().size());
  for (std::size_t r = 437; r < g.size(); ++r) ASSERT_EQ(a.add(g[r], d[r]), b.add(g[r], d[r])) << "row " << r;
  auto bad = a.save();
  bad["cycles.quarter"] = "1.5";
  EXPECT_THROW(an::CycleCounter::load(bad), qs::Error);
  bad.erase("cycles.quarter");
  try {
    an::CycleCounter::load(bad);
    FAIL();
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find("cycles.quarter"), std::string::npos) << e.what();
  }
}

namespace {
// A constant-volume test at constant wall speed: gamma a triangle wave (N = t / T), r_u
// ramping linearly in time, tau = tau_amp at every reversal.
an::ShearSeries synthetic_series(double p0, double tau_amp, double T, double A, double ru_rate, int rows_per_cycle,
                                 double cycles) {
  an::ShearSeries s;
  s.sample = "TEST";
  s.p0 = p0;
  s.tau_amp = tau_amp;
  s.gamma_dot = 4 * A / T;
  s.height = 0.01;
  const int rows = static_cast<int>(cycles * rows_per_cycle) + 1;
  std::vector<double> g(static_cast<std::size_t>(rows));
  for (int k = 0; k < rows; ++k) g[static_cast<std::size_t>(k)] = triangle(k * T / rows_per_cycle, T, A);
  const auto d = directions_of(g);
  an::CycleCounter live;
  for (int k = 0; k < rows; ++k) {
    const auto uk = static_cast<std::size_t>(k);
    const double t = k * T / rows_per_cycle;
    const double ru = std::min(1.0, ru_rate * t);
    const double p = p0 * (1 - ru);
    const double tau = tau_amp * g[uk] / A;                 // reaches +-tau_amp at the reversals
    qs::Mat3 sig{{{p, 0, -tau}, {0, p, 0}, {-tau, 0, p}}};  // tau = -sigma_xz
    s.append_row(k, t, g[uk], sig, d[uk], live.add(g[uk], d[uk]), std::nan(""));
  }
  return s;
}
}  // namespace

TEST(Liquefaction, RampCrossingMidQuarter) {
  // r_u = t / 4.5 T reaches 0.99 at t* = 4.455 T: N_IL = 4.455 (in the second quarter of
  // cycle 4; rows every T/96, so the crossing lies between rows 427 and 428). With p0 = 200 kPa, r_u = 0.99
  // means p = 2 kPa, so the r_u criterion comes first (p < 1 kPa only at r_u = 0.995).
  const double T = 0.05, p0 = 200e3;
  const an::ShearSeries s = synthetic_series(p0, 20e3, T, 1e-3, 1.0 / (4.5 * T), 96, 5.25);
  const auto a = an::analyze_series(s);
  ASSERT_TRUE(a.il.reached);
  EXPECT_EQ(a.il.criterion, "r_u");
  EXPECT_NEAR(a.il.n_il, 4.455, 1e-12);
  EXPECT_NEAR(a.il.time, 4.455 * T, 1e-12);
  EXPECT_GT(a.il.fraction, 0.01);
  EXPECT_LT(a.il.fraction, 0.99);  // really between rows
  // r_u threshold 0.999 (p = 0.2 kPa): now p < 1 kPa (r_u = 0.995, t = 4.4775 T) is first.
  an::LiquefactionCriteria c;
  c.ru_threshold = 0.999;
  const auto b = an::analyze_series(s, c);
  EXPECT_EQ(b.il.criterion, "p");
  EXPECT_NEAR(b.il.n_il, 4.4775, 1e-12);
  // Never reached.
  c.ru_threshold = 2.0;
  c.p_threshold = -1.0;
  EXPECT_FALSE(an::analyze_series(s, c).il.reached);
  EXPECT_FALSE(a.instability.found);  // tau reaches tau_amp in every loading half-cycle
  std::printf("[N_IL] expected 4.455, measured %.15g (fraction %.3f between rows)\n", a.il.n_il, a.il.fraction);
}

TEST(Liquefaction, CyclicInstabilityFlagged) {
  const double T = 0.05, A = 1e-3, tau_amp = 20e3;
  an::ShearSeries s = synthetic_series(100e3, tau_amp, T, A, 0.0, 100, 4.0);
  // In the half-cycle from the reversal at N = 2.75 to the one at N = 3.25 the shear
  // stress peaks at 80 % of tau_amp: the wall was reversed by a strain limit.
  for (std::size_t r = 0; r < s.size(); ++r)
    if (s.cycle[r] > 2.75 + 1e-9 && s.cycle[r] < 3.25 + 1e-9) s.tau[r] *= 0.8;
  auto a = an::analyze_series(s);
  ASSERT_TRUE(a.instability.found);
  EXPECT_EQ(a.instability.kind, an::Instability::Kind::StrainReversal);
  EXPECT_NEAR(a.instability.cycle, 2.75, 1e-12);
  EXPECT_NEAR(a.instability.tau_peak_ratio, 0.8, 1e-12);
  // A run that liquefies while heading out, before tau_amp, and ends there: flagged as
  // RunEnded (r_u = 0.99 at t = 2.08 T, inside the loading quarter from N = 2).
  an::ShearSeries t = synthetic_series(100e3, tau_amp, T, A, 0.99 / (2.08 * T), 100, 2.1);
  a = an::analyze_series(t);
  ASSERT_TRUE(a.il.reached);
  EXPECT_NEAR(a.il.n_il, 2.08, 1e-9);
  ASSERT_TRUE(a.instability.found);
  EXPECT_EQ(a.instability.kind, an::Instability::Kind::RunEnded);
  EXPECT_NEAR(a.instability.cycle, 1.75, 1e-12);
  // The same end without liquefying (stopped by max_cycles or a step budget a little
  // into the quarter), or having liquefied a cycle before and run on: not flagged.
  EXPECT_FALSE(an::analyze_series(synthetic_series(100e3, tau_amp, T, A, 0.0, 100, 2.1)).instability.found);
  const auto late = an::analyze_series(synthetic_series(100e3, tau_amp, T, A, 0.99 / (1.1 * T), 100, 2.1));
  ASSERT_TRUE(late.il.reached);
  EXPECT_FALSE(late.instability.found);
  // Stopped at a whole cycle (gamma = 0, tau = 0, the loading quarter not begun): stable.
  EXPECT_FALSE(an::analyze_series(synthetic_series(100e3, tau_amp, T, A, 0.0, 100, 2.0)).instability.found);
  EXPECT_FALSE(an::analyze_series(synthetic_series(100e3, tau_amp, T, A, 0.0, 100, 1.9)).instability.found);
}

// ---- 3. fits ---------------------------------------------------------------------------

TEST(Fits, PowerLawRecoversParameters) {
  const double a = 0.3, b = 0.25;
  const std::vector<double> N{3, 6, 12, 25, 50, 100};
  std::vector<double> y;
  for (double n : N) y.push_back(a * std::pow(n, -b));
  auto f = an::fit_power_law(N, y);
  EXPECT_NEAR(f.a, a, 1e-12);
  EXPECT_NEAR(f.b, b, 1e-12);
  EXPECT_NEAR(f.r2, 1.0, 1e-12);
  EXPECT_NEAR(f.crr(), a * std::pow(20.0, -b), 1e-12);
  // Seeded 3 % log-normal noise, repeated: the estimates scatter about the truth and
  // the standard error is honest (|b_hat - b| < se_b in ~63 % of trials for t with 4
  // degrees of freedom).
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 0.03);
  int within = 0, trials = 400;
  double mean_b = 0, mean_crr = 0;
  for (int k = 0; k < trials; ++k) {
    std::vector<double> yn;
    for (double v : y) yn.push_back(v * std::exp(noise(rng)));
    f = an::fit_power_law(N, yn);
    mean_b += f.b / trials;
    mean_crr += f.crr() / trials;
    if (std::abs(f.b - b) < f.se_b) ++within;
    if (k == 0) {
      EXPECT_NEAR(f.b, b, 0.05);
      EXPECT_GT(f.r2, 0.8);
      std::printf(
          "[power law] one noisy fit: a = %.4f (0.3), b = %.4f +- %.4f (0.25), R2 = %.4f, CRR = %.4f +- %.1f%%\n", f.a,
          f.b, f.se_b, f.r2, f.crr(), 100 * f.se_log_crr());
    }
  }
  EXPECT_NEAR(mean_b, b, 0.005);
  EXPECT_NEAR(mean_crr, a * std::pow(20.0, -b), 0.002);
  EXPECT_GT(within, int(0.53 * trials));
  EXPECT_LT(within, int(0.73 * trials));
  std::printf("[power law] %d trials: mean b = %.4f, |b_hat - b| < se_b in %.1f%%\n", trials, mean_b,
              100.0 * within / trials);
}

TEST(Fits, ExponentialRecoversParameters) {
  const double c = 0.05, m = 2.0;
  const std::vector<double> dr{0.10, 0.13, 0.25, 0.31, 0.35, 0.50, 0.53};
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 0.02);
  std::vector<double> y;
  for (double x : dr) y.push_back(c * std::exp(m * x) * std::exp(noise(rng)));
  const auto f = an::fit_exponential(dr, y);
  EXPECT_NEAR(f.m, m, 3 * f.se_m);
  EXPECT_NEAR(f.m, m, 0.2);
  EXPECT_NEAR(f.c, c, 0.005);
  EXPECT_GT(f.r2, 0.9);
  std::printf("[exponential] c = %.4f (0.05), m = %.3f +- %.3f (2.0), R2 = %.4f\n", f.c, f.m, f.se_m, f.r2);
}

TEST(Fits, RefusesBadInput) {
  EXPECT_THROW(an::fit_power_law({5}, {0.2}), qs::Error);
  EXPECT_THROW(an::fit_power_law({5, 5, 5}, {0.2, 0.1, 0.3}), qs::Error);
  try {
    an::fit_power_law({5, -1, 7}, {0.2, 0.1, 0.3});
    FAIL();
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find("N[1]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(an::fit_exponential({0.1, 0.2}, {0.1, 0.0}), qs::Error);
  EXPECT_THROW(an::fit_exponential({0.1, 0.2}, {0.1}), qs::Error);
  // Two points: an exact line, no standard errors.
  const auto f = an::fit_power_law({2, 20}, {0.3, 0.15});
  EXPECT_NEAR(f.crr(20), 0.15, 1e-14);
  EXPECT_TRUE(std::isnan(f.se_b));
}

// ---- files -------------------------------------------------------------------------------

TEST(Files, SeriesRoundTripAndRefusals) {
  TempDir tmp("series");
  const an::ShearSeries s = synthetic_series(100e3, 15e3, 0.05, 1e-3, 0.2, 40, 2.0);
  const std::string path = (tmp.path / "series.h5").string();
  an::write_series(path, s);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  const an::ShearSeries r = an::read_series(path);
  EXPECT_EQ(r.sample, s.sample);
  EXPECT_EQ(r.p0, s.p0);
  EXPECT_EQ(r.tau_amp, s.tau_amp);
  EXPECT_EQ(r.step, s.step);
  EXPECT_EQ(r.gamma, s.gamma);
  EXPECT_EQ(r.r_u, s.r_u);
  EXPECT_EQ(r.direction, s.direction);
  EXPECT_EQ(r.sigma, s.sigma);
  EXPECT_EQ(r.cycle, s.cycle);
  EXPECT_TRUE(std::isnan(r.z_m[3]));
  EXPECT_EQ(an::hdf5_file_kind(path), an::kSeriesKind);
  auto expect_error = [](const std::function<void()>& f, const std::string& want) {
    try {
      f();
      ADD_FAILURE() << "no error; wanted '" << want << "'";
    } catch (const qs::Error& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  };
  expect_error([&] { an::read_series((tmp.path / "none.h5").string()); }, "no such file");
  { std::ofstream(tmp.path / "text.h5") << "not hdf5\n"; }
  expect_error([&] { an::read_series((tmp.path / "text.h5").string()); }, "not an HDF5 file");
  an::SampleSummary sum;
  an::write_sample_summary((tmp.path / "sample.h5").string(), sum);
  expect_error([&] { an::read_series((tmp.path / "sample.h5").string()); }, "not a shear series");
  expect_error([&] { an::read_sample_summary(path); }, "not a sample summary");
  // Mismatched columns are refused at write time, naming the column.
  an::ShearSeries bad = s;
  bad.tau.pop_back();
  expect_error([&] { an::write_series((tmp.path / "bad.h5").string(), bad); }, "column tau");
  EXPECT_FALSE(fs::exists(tmp.path / "bad.h5"));
}

TEST(Files, SampleSummaryFromCheckpoint) {
  TempDir tmp("sample");
  const int m = 3;
  const double r = 1e-3, d = 2 * r * (1 - 2e-4);
  qs::System s = periodic_cubic_lattice(m, r, d);
  s.particles.x[2][0] += 1e-7;  // a little anisotropy (less than the 4e-7 m overlap)
  s.setup();
  const std::string ck = (tmp.path / "prepared.h5").string();
  qs::write_checkpoint(s, ck, qs::CheckpointInfo{});
  qs::System back;
  qs::read_checkpoint(ck, back);
  an::SampleSummary a = an::summarize_sample(s), b = an::summarize_sample(back);
  EXPECT_EQ(a.e, b.e);
  EXPECT_EQ(a.z_m, b.z_m);
  EXPECT_EQ(a.a_c, b.a_c);
  EXPECT_EQ(a.sigma, b.sigma);
  b.sample = "PA-D";
  b.protocol = "PA";
  b.mu_1 = 0.1;
  const std::string path = (tmp.path / "sample.h5").string();
  an::write_sample_summary(path, b);
  const an::SampleSummary c = an::read_sample_summary(path);
  EXPECT_EQ(c.sample, "PA-D");
  EXPECT_EQ(c.protocol, "PA");
  EXPECT_EQ(c.mu_1, 0.1);
  EXPECT_EQ(c.e, b.e);
  EXPECT_EQ(c.d_r, an::relative_density(b.e));
  EXPECT_EQ(c.sigma, b.sigma);
  EXPECT_EQ(c.fabric_directions, b.fabric_directions);
  EXPECT_EQ(c.n_contacts, 81);
  // A fully periodic box has no core: NaN written, NaN read.
  EXPECT_TRUE(std::isnan(c.e_core) && std::isnan(c.z_m_core) && std::isnan(c.core_margin));
  b.core_margin = 2.0;
  b.e_core = 0.5861;
  b.d_r_core = 0.5;
  b.z_m_core = 5.1;
  b.a_c_core = 0.12;
  an::write_sample_summary(path, b);
  const an::SampleSummary k = an::read_sample_summary(path);
  EXPECT_EQ(k.core_margin, 2.0);
  EXPECT_EQ(k.e_core, 0.5861);
  EXPECT_EQ(k.d_r_core, 0.5);
  EXPECT_EQ(k.z_m_core, 5.1);
  EXPECT_EQ(k.a_c_core, 0.12);
}

// ---- 4. figures on a tiny generated campaign ------------------------------------------

namespace {
// A campaign of 2 protocols x 2 samples x 3 CSRs. Sample k liquefies at
// N_IL = (a_k / CSR)^(1/b) (ramp of r_u chosen so), the largest-N case never does.
void make_campaign(const fs::path& dir) {
  struct Sample {
    const char* name;
    const char* protocol;
    double a, b, e, z_m, a_c, mu_1;
  };
  const Sample samples[] = {{"PA-D", "PA", 0.30, 0.20, 0.586, 5.45, 0.06, 0.1},
                            {"PA-L", "PA", 0.20, 0.25, 0.653, 4.33, 0.37, 0.4},
                            {"PB-D", "PB", 0.22, 0.22, 0.585, 4.66, 0.18, 0.1},
                            {"PB-L", "PB", 0.16, 0.25, 0.630, 4.29, 0.34, 0.4}};
  const double T = 0.02, A = 1e-3, p0 = 100e3;
  for (const Sample& sp : samples) {
    an::SampleSummary sum;
    sum.sample = sp.name;
    sum.protocol = sp.protocol;
    sum.mu_1 = sp.mu_1;
    sum.e = sp.e;
    sum.d_r = an::relative_density(sp.e);
    sum.z_m = sp.z_m;
    sum.a_c = sp.a_c;
    sum.p = p0;
    fs::create_directories(dir / sp.name);
    an::write_sample_summary((dir / sp.name / "sample.h5").string(), sum);
    for (double n_target : {2.3, 6.6, 30.0}) {
      const double csr = sp.a * std::pow(n_target, -sp.b);
      const bool reaches = n_target < 20;
      const double cycles = reaches ? n_target + 1.0 : 8.0;
      const double rate = reaches ? 0.99 / (n_target * T) : 0.5 / (cycles * T);
      an::ShearSeries s = synthetic_series(p0, csr * p0, T, A, rate, 40, cycles);
      s.sample = sp.name;
      // Post-liquefaction strains grow: scale gamma after N_IL (the loops widen).
      const fs::path cdir = dir / sp.name / ("csr" + std::to_string(int(std::round(1000 * csr))));
      fs::create_directories(cdir);
      an::write_series((cdir / "series.h5").string(), s);
    }
  }
  fs::create_directories(dir / "notes");  // a folder that is no sample: ignored
}
}  // namespace

TEST(Figures, CampaignAnalysisAndScript) {
  TempDir tmp("campaign");
  make_campaign(tmp.path);
  // The C++ side: N_IL recovered, fits per sample recover a and b, CRR = a 20^-b.
  const an::Campaign c = an::analyze_campaign(tmp.path.string());
  ASSERT_EQ(c.samples.size(), 4u);
  for (const auto& s : c.samples) {
    ASSERT_EQ(s.cases.size(), 3u) << s.summary.sample;
    int reached = 0;
    for (const auto& k : s.cases) reached += k.result.il.reached;
    EXPECT_EQ(reached, 2) << s.summary.sample;
    EXPECT_TRUE(s.fit_note.empty()) << s.fit_note;
  }
  EXPECT_NEAR(c.samples[0].fit.a, 0.30, 1e-6);
  EXPECT_NEAR(c.samples[0].fit.b, 0.20, 1e-6);
  EXPECT_NEAR(c.samples[0].crr, 0.30 * std::pow(20.0, -0.20), 1e-6);
  ASSERT_EQ(c.protocols.size(), 2u);
  EXPECT_EQ(c.protocols[0].fit.n, 2u);

  const std::string problem = an::figures_python_problem("/usr/bin/python3");
  if (!problem.empty()) GTEST_SKIP() << "figure script not run: " << problem;
  an::FiguresOptions opt;
  opt.campaign = tmp.path.string();
  opt.out = (tmp.path / "figures").string();
  opt.quiet = true;
  an::make_figures(opt);
  std::vector<std::string> want{"fig5_csr_vs_nil.png", "fig6_crr_vs_dr.png", "fig7_crr_vs_fabric.png"};
  for (const auto& s : c.samples)
    for (const auto& k : s.cases) want.push_back("fig4_" + s.summary.sample + "_" + k.name + ".png");
  for (const auto& name : want) {
    const fs::path p = fs::path(opt.out) / name;
    ASSERT_TRUE(fs::exists(p)) << name;
    EXPECT_GT(fs::file_size(p), 2000u) << name;
    std::ifstream in(p, std::ios::binary);
    char magic[8] = {};
    in.read(magic, 8);
    EXPECT_EQ(std::string(magic, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << name;
  }
  std::ifstream csv(fs::path(opt.out) / "table2.csv");
  std::string line;
  std::vector<std::string> lines;
  while (std::getline(csv, line)) lines.push_back(line);
  ASSERT_EQ(lines.size(), 5u);
  EXPECT_EQ(lines[0].rfind("sample,protocol,mu_1,e0,D_r_percent,z_m0,a_c0", 0), 0u) << lines[0];
  // A fit through 2 points is exact: no R^2, and the row says so (and that its CRR at
  // N = 20 lies beyond the tests' N_IL).
  EXPECT_EQ(lines[1].rfind("PA-D,PA,0.1,0.586,52.2,5.45,0.06,3,2,0.3000,0.2000,,", 0), 0u) << lines[1];
  EXPECT_NE(lines[1].find("fit through 2 points (exact, no R2)"), std::string::npos) << lines[1];
  EXPECT_NE(lines[1].find("CRR extrapolated"), std::string::npos) << lines[1];
  EXPECT_TRUE(fs::file_size(fs::path(opt.out) / "table2.md") > 200u);
  // A broken script is reported with its exit status.
  const fs::path broken = tmp.path / "broken.py";
  std::ofstream(broken) << "import sys\nsys.exit(5)\n";
  opt.script = broken.string();
  try {
    an::make_figures(opt);
    FAIL();
  } catch (const qs::Error& e) {
    EXPECT_NE(std::string(e.what()).find("exit status 5"), std::string::npos) << e.what();
  }
  EXPECT_NE(an::figures_python_problem("/nonexistent/python3").find("no Python interpreter"), std::string::npos);
}
