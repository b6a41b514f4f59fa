// Parity with LIGGGHTS 3.8.0. A dense polydisperse periodic box
// with two walls, two particle materials and a wall material, sliding contacts and
// capped rolling torques present, is run by quicksand and by the Debian liggghts
// binary from the same state (data file + input script written by the bridge), with
// the LIGGGHTS-compatible history lifetime.
//   - per-particle forces and torques after the first step: 1e-10 relative;
//   - pair stress tensor and kinetic energy every 100 steps over 2000 steps: 1e-6.
// The test needs `liggghts` on PATH (scripts/install-deps.sh installs it); without it
// the test is skipped with a message, never passed silently.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <unistd.h>

#include "app/liggghts_bridge.hpp"
#include "engine/wall_program.hpp"
#include "engine/system.hpp"
#include "scenes.hpp"

namespace {

namespace fs = std::filesystem;

qs::MaterialTable parity_materials() {
  std::vector<qs::Material> m = {{"grainA", 2650, 5e8, 0.25}, {"grainB", 2500, 3e8, 0.3}, {"steel", 7800, 2e9, 0.28}};
  qs::MaterialTable t(m, qs::PairCoefficients{0.6, 0.5, 0.1, 0.3});
  t.set_pair(0, 1, qs::PairCoefficients{0.7, 0.4, 0.15, 0.25});
  t.set_pair(1, 1, qs::PairCoefficients{0.5, 0.3, 0.05, 0.2});
  t.set_pair(0, 2, qs::PairCoefficients{0.8, 0.6, 0.12, 0.4});
  t.set_pair(1, 2, qs::PairCoefficients{0.65, 0.35, 0.08, 0.35});
  return t;
}

// Compresses a sparse lattice of 1200 spheres (radii 0.5..1 mm) into a dense packing
// by shrinking the periodic cell and moving the walls; returns the compressed state
// with random velocities and spins so that contacts slide and rolling caps.
qs::System make_dense_state(qs::RollingModel rolling) {
  qs::System s;
  s.set_materials(parity_materials());
  s.settings.dt = 5e-7;
  s.settings.skin = 2e-4;
  s.settings.lifetime = qs::HistoryLifetime::Liggghts;
  s.settings.rolling = rolling;
  s.settings.rolling_stiffness = 2.25;
  std::mt19937_64 rng(7);
  qs_test::Lattice l;  // radii 0.5..1 mm, spacing 2.1 mm
  l.nz = 12;
  l.type = [](int i, int j, int k) { return (i + j + k) % 3 == 0 ? 1 : 0; };
  qs_test::fill_lattice(s, l, rng);
  const double vwall = 0.25;  // m/s
  qs_test::add_z_walls(s, 2, {0, 0, vwall}, {0, 0, -vwall});
  s.setup();
  const double L0 = s.domain.length(0);
  const int nsteps = 37000;
  for (int k = 0; k < nsteps; ++k) {
    // Shrink x and y by 30% and the wall gap by a third: solid fraction ~0.2 -> ~0.6.
    const double L = L0 * (1.0 - 0.3 * (k + 1) / nsteps);
    s.set_periodic_length(0, L);
    s.set_periodic_length(1, L);
    s.advance();
  }
  for (auto& w : s.walls) w.velocity = {};
  s.run(2000);
  // Stir: random velocities and spins, so that contacts slide and rolling caps.
  std::uniform_real_distribution<double> v1(-0.2, 0.2), w1(-300, 300);
  for (std::size_t i = 0; i < s.particles.size(); ++i)
    for (int a = 0; a < 3; ++a) {
      s.particles.v[a][i] = v1(rng);
      s.particles.omega[a][i] = w1(rng);
    }
  return s;
}

// A fresh System (zero history) holding the state of `src`.
qs::System fresh_copy(const qs::System& src) {
  qs::System s;
  s.domain = src.domain;
  s.set_materials(src.materials());
  s.settings = src.settings;
  s.settings.gravity = {0, 0, -9.81};
  s.walls = src.walls;
  for (auto& w : s.walls) w.force = {};
  s.walls[1].velocity = {0.05, 0, 0};  // the top wall shears in x (LIGGGHTS `shear x`)
  const auto& p = src.particles;
  std::vector<std::size_t> order(p.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return p.id[a] < p.id[b]; });
  for (auto i : order)
    s.particles.add(p.id[i], p.type[i], p.radius[i], src.materials().material(p.type[i]).density, p.pos(i), p.vel(i),
                    p.ang(i));
  return s;
}

double rel(double a, double b, double scale) { return std::abs(a - b) / scale; }

// The largest per-particle deviation of a vector (force or torque: the engine's `ours`,
// the frame's columns `cols`) relative to the particle's own magnitude, floored at
// 1e-6 of the frame's RMS so that a particle whose contacts nearly cancel does not
// divide by ~0.
double max_relative_deviation(const qs::System& s, const std::array<std::vector<double>, 3>& ours,
                              const qs::DumpFrame& f, const char* const (&cols)[3]) {
  const std::size_t n = f.size();
  const auto idx = s.particles.index_of_ids();
  double rms = 0;
  for (std::size_t r = 0; r < n; ++r)
    for (const char* c : cols) rms += f.col.at(c)[r] * f.col.at(c)[r];
  rms = std::sqrt(rms / static_cast<double>(n));
  double worst = 0;
  for (std::size_t r = 0; r < n; ++r) {
    const auto i = static_cast<std::size_t>(idx[static_cast<std::size_t>(f.col.at("id")[r])]);
    double d = 0, l = 0;
    for (int a = 0; a < 3; ++a) {
      const double fa = f.col.at(cols[a])[r];
      d += std::pow(ours[a][i] - fa, 2);
      l += fa * fa;
    }
    worst = std::max(worst, std::sqrt(d) / std::max(std::sqrt(l), 1e-6 * rms));
  }
  return worst;
}

// Advances s with `step` to nsteps and returns the largest relative deviations of the
// pair stress (box volume, upper triangle as LIGGGHTS' compute pressure; off-diagonal
// components relative to the mean normal stress p, as they can be near zero) and of
// the kinetic energy from LIGGGHTS' thermo rows, one every `every` steps from row 1.
std::pair<double, double> run_against_thermo(qs::System& s, const std::function<void()>& step, std::int64_t nsteps,
                                             std::int64_t every,
                                             const std::map<std::string, std::vector<double>>& thermo) {
  const char* pv[6] = {"pv[1]", "pv[2]", "pv[3]", "pv[4]", "pv[5]", "pv[6]"};
  const int comp[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
  double smax = 0, kmax = 0;
  std::size_t row = 1;
  while (s.step < nsteps) {
    step();
    if (s.step % every) continue;
    const qs::Mat3 sig = s.contact_stress(s.domain.volume(), false);
    const double p = std::abs(thermo.at(pv[0])[row] + thermo.at(pv[1])[row] + thermo.at(pv[2])[row]) / 3;
    for (int c = 0; c < 6; ++c) smax = std::max(smax, rel(sig[comp[c][0]][comp[c][1]], thermo.at(pv[c])[row], p));
    const double ke = thermo.at("KinEng")[row];
    kmax = std::max(kmax, rel(s.kinetic_energy(), ke, ke));
    ++row;
  }
  return {smax, kmax};
}

class LiggghtsParity : public ::testing::TestWithParam<qs::RollingModel> {};

TEST_P(LiggghtsParity, DensePolydisperseBoxWithWalls) {
  if (!qs::liggghts_available()) GTEST_SKIP() << "liggghts not on PATH: run scripts/install-deps.sh";
  const qs::RollingModel model = GetParam();
  std::printf("rolling model %s\n", qs::to_string(model));
  const qs::System dense = make_dense_state(model);
  const fs::path dir =
      fs::temp_directory_path() / ("qs_parity_" + std::to_string(::getpid()) + "_" + qs::to_string(model));
  fs::remove_all(dir);

  // --- LIGGGHTS: one process for step 1 (dump every step), one for 2000 steps.
  const std::int64_t nsteps = 2000, every = 100;
  {
    qs::System s = fresh_copy(dense);
    s.settings.skin = dense.settings.skin;
    qs::LiggghtsExport a;
    a.steps = 1;
    a.thermo_every = 1;
    a.dump_every = 1;
    a.input_file = "in.step1";
    a.dump_file = "dump.step1";
    qs::write_liggghts(s, dir.string(), a);
    qs::LiggghtsExport b;
    b.steps = nsteps;
    b.thermo_every = every;
    b.dump_every = 0;
    b.input_file = "in.run";
    qs::write_liggghts(s, dir.string(), b);
  }
  ASSERT_EQ(qs::run_liggghts(dir.string(), "in.step1", "log.step1"), 0) << "see " << dir / "screen.txt";
  ASSERT_EQ(qs::run_liggghts(dir.string(), "in.run", "log.run"), 0) << "see " << dir / "screen.txt";
  const auto frames = qs::read_liggghts_dump((dir / "dump.step1").string());
  ASSERT_EQ(frames.size(), 2u);
  const auto& f1 = frames[1];
  ASSERT_EQ(f1.step, 1);
  const auto thermo = qs::read_liggghts_thermo((dir / "log.run").string());
  ASSERT_EQ(thermo.at("Step").size(), static_cast<std::size_t>(nsteps / every + 1));

  // --- quicksand on the same state.
  qs::System s = fresh_copy(dense);
  s.setup();
  const std::size_t n = s.particles.size();
  ASSERT_EQ(f1.size(), n);
  s.advance();

  // Contacts present after step 1: sliding ones and capped rolling torques.
  std::size_t touching = 0, sliding = 0, capped = 0;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    if (!s.pairs.touching[k]) continue;
    ++touching;
    const auto i = s.pairs.i[k], j = s.pairs.j[k];
    qs::Vec3 d;
    for (int a = 0; a < 3; ++a)
      d[a] = s.particles.x[a][i] - (s.particles.x[a][j] + s.pairs.image[a][k] * s.domain.length(a));
    const double r = qs::norm(d);
    const qs::Vec3 en = (1.0 / r) * d;
    const qs::Vec3 F{s.pairs.force[0][k], s.pairs.force[1][k], s.pairs.force[2][k]};
    const double Fn = qs::dot(F, en);
    const qs::Vec3 Ft = F - Fn * en;
    const auto& c = s.materials().constants(s.particles.type[i], s.particles.type[j]);
    if (qs::norm(Ft) >= c.mu * std::abs(Fn) * (1 - 1e-9)) ++sliding;
    const double delta = s.particles.radius[i] + s.particles.radius[j] - r;
    const double cri = s.particles.radius[i] - 0.5 * delta;
    const qs::Vec3 ti{s.pairs.torque_i[0][k], s.pairs.torque_i[1][k], s.pairs.torque_i[2][k]};
    const qs::Vec3 M = -(ti + cri * qs::cross(en, Ft));
    const double reff = s.particles.radius[i] * s.particles.radius[j] / (s.particles.radius[i] + s.particles.radius[j]);
    if (qs::norm(M) >= c.mu_r * reff * std::abs(Fn) * (1 - 1e-9)) ++capped;
  }
  std::printf(
      "parity scene: %zu particles, coordination %.2f, %zu touching pairs, %zu sliding, %zu capped rolling, %zu wall "
      "contacts\n",
      n, 2.0 * static_cast<double>(touching) / static_cast<double>(n), touching, sliding, capped,
      s.wall_contact_count());
  EXPECT_GT(2 * touching, 4 * n) << "mean coordination below 4: the packing is not dense";
  EXPECT_GT(sliding, 10u);
  if (model != qs::RollingModel::None) {
    EXPECT_GT(capped, 10u);
  }
  EXPECT_GT(s.wall_contact_count(), 20u);

  // Per-particle forces and torques after step 1, and the largest position difference.
  const char* fc[3] = {"fx", "fy", "fz"};
  const char* tc[3] = {"tqx", "tqy", "tqz"};
  const char* xc[3] = {"x", "y", "z"};
  const double fmax = max_relative_deviation(s, s.particles.force, f1, fc);
  const double tmax = max_relative_deviation(s, s.particles.torque, f1, tc);
  const auto idx = s.particles.index_of_ids();
  double xmax = 0;
  for (std::size_t r = 0; r < n; ++r) {
    const auto i = static_cast<std::size_t>(idx[static_cast<std::size_t>(f1.col.at("id")[r])]);
    for (int a = 0; a < 3; ++a) xmax = std::max(xmax, std::abs(s.particles.x[a][i] - f1.col.at(xc[a])[r]));
  }
  std::printf("step 1: max relative force deviation %.3e, torque %.3e, max position difference %.3e m\n", fmax, tmax,
              xmax);
  EXPECT_LT(fmax, 1e-10);
  EXPECT_LT(tmax, 1e-10);

  // Stress and kinetic energy every 100 steps.
  const auto [smax, kmax] = run_against_thermo(s, [&] { s.advance(); }, nsteps, every, thermo);
  std::printf("over %lld steps: max relative stress deviation %.3e, kinetic energy %.3e\n",
              static_cast<long long>(nsteps), smax, kmax);
  EXPECT_LT(smax, 1e-6);
  EXPECT_LT(kmax, 1e-6);
  fs::remove_all(dir);
}

// A wall motion program against LIGGGHTS' moving mesh: the upper wall of the dense
// box moves down, follows half a sinusoid and stops; LIGGGHTS gets it as a mesh moved
// by `fix move/mesh linear/variable` (the bridge's export), at rest at set-up as ours.
// The same bounds as above: forces after step 1, 1e-10; stress and kinetic energy every
// 100 steps over 2000 steps, 1e-6.
TEST(LiggghtsWallProgram, MovingWallMatchesMoveMesh) {
  if (!qs::liggghts_available()) GTEST_SKIP() << "liggghts not on PATH: run scripts/install-deps.sh";
  const qs::System dense = make_dense_state(qs::RollingModel::Epsd3);
  const fs::path dir = fs::temp_directory_path() / ("qs_parity_program_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  qs::WallProgram prog;
  prog.wall = dense.walls[1].name;
  qs::WallSegment down, wave, rest;
  down.velocity = {0, 0, -0.02};
  down.steps = 800;
  wave.sinusoid = true;
  wave.amplitude = {0, 0, 5e-6};
  wave.period = 4e-4;
  wave.duration = 4e-4;
  prog.segments = {down, wave};  // then at rest
  auto state = [&] {
    qs::System s = fresh_copy(dense);
    for (auto& w : s.walls) w.velocity = {};  // a programmed wall rests at set-up
    return s;
  };
  const std::int64_t nsteps = 2000, every = 100;
  {
    const qs::System s = state();
    qs::LiggghtsExport a;
    a.steps = 1;
    a.thermo_every = 1;
    a.dump_every = 1;
    a.input_file = "in.step1";
    a.dump_file = "dump.step1";
    a.programs = {prog};
    qs::write_liggghts(s, dir.string(), a);
    qs::LiggghtsExport b = a;
    b.steps = nsteps;
    b.thermo_every = every;
    b.dump_every = 0;
    b.input_file = "in.run";
    qs::write_liggghts(s, dir.string(), b);
  }
  ASSERT_EQ(qs::run_liggghts(dir.string(), "in.step1", "log.step1"), 0) << "see " << dir / "screen.txt";
  ASSERT_EQ(qs::run_liggghts(dir.string(), "in.run", "log.run"), 0) << "see " << dir / "screen.txt";
  const auto frames = qs::read_liggghts_dump((dir / "dump.step1").string());
  ASSERT_EQ(frames.size(), 2u);
  const auto& f1 = frames[1];
  const auto thermo = qs::read_liggghts_thermo((dir / "log.run").string());
  ASSERT_EQ(thermo.at("Step").size(), static_cast<std::size_t>(nsteps / every + 1));

  qs::System s = state();
  s.setup();
  const double dt = s.settings.dt, z0 = s.walls[1].position;
  auto step = [&] {
    s.walls[1].velocity = prog.velocity(s.step, dt);
    s.advance();
  };
  step();
  const std::size_t n = s.particles.size();
  ASSERT_EQ(f1.size(), n);
  std::size_t lid_contacts = 0;
  for (std::size_t k = 0; k < s.wall_contacts.size(); ++k) lid_contacts += s.wall_contacts.touching[k] && s.wall_contacts.wall[k] == 1;
  EXPECT_GT(lid_contacts, 10u) << "the moving wall must touch the packing";
  const char* fc[3] = {"fx", "fy", "fz"};
  const double fmax = max_relative_deviation(s, s.particles.force, f1, fc);
  const auto [smax, kmax] = run_against_thermo(s, step, nsteps, every, thermo);
  std::printf("moving wall: %zu contacts on it at step 1, moved %.3e m; step-1 force deviation %.3e; over %lld steps "
              "stress %.3e, kinetic energy %.3e\n",
              lid_contacts, z0 - s.walls[1].position, fmax, static_cast<long long>(nsteps), smax, kmax);
  EXPECT_NEAR(z0 - s.walls[1].position, 0.02 * 800 * dt, 1e-14);  // the sinusoid returns: net 8 um down (rounding of 1600 moves)
  EXPECT_LT(fmax, 1e-10);
  EXPECT_LT(smax, 1e-6);
  EXPECT_LT(kmax, 1e-6);
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Rolling, LiggghtsParity,
                         ::testing::Values(qs::RollingModel::Epsd3, qs::RollingModel::Epsd, qs::RollingModel::Epsd2,
                                           qs::RollingModel::None),
                         [](const auto& param_info) { return std::string(qs::to_string(param_info.param)); });

}  // namespace
