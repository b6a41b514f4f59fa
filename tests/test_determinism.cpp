// Determinism: the trajectory of a dense sample after 1e4 steps is
// bit-for-bit the same for 1, 2 and 3 OpenMP threads, for the scalar and the SIMD
// kernels, and for the light kernels where they apply (mu_r = 0: no rolling work;
// mu = 0: no tangential history; e = 1: no dashpots) against the full ones.
#include <gtest/gtest.h>
#include <omp.h>

#include <cstring>
#include <random>

#include "engine/system.hpp"
#include "scenes.hpp"

namespace {

// 1000 polydisperse spheres (radius ratio 2) compressed into a periodic box with two
// walls, then stirred so that contacts slide and rolling caps.
qs::System dense_sample(const qs::PairCoefficients& coeff) {
  qs::System s;
  s.set_materials(qs::MaterialTable({{"grain", 2650, 5e8, 0.25}, {"steel", 7800, 2e9, 0.28}}, coeff));
  s.settings.dt = 5e-7;
  s.settings.skin = 2e-4;
  s.settings.gravity = {0, 0, -9.81};
  std::mt19937_64 rng(11);
  qs_test::Lattice l;  // 10 x 10 x 10, radii 0.5..1 mm, spacing 2.1 mm
  l.spin_scale = 100;
  qs_test::fill_lattice(s, l, rng);
  qs_test::add_z_walls(s, 1, {0, 0, 2.0}, {0.02, 0, -2.0});
  return s;
}

// Runs a fast compression (walls at 2 m/s, periodic cell shrinking 28%) for 4000
// steps, then a sheared phase, for `steps` steps in all, and returns the state.
qs::System run(qs::System s, int threads, std::int64_t steps) {
  omp_set_num_threads(threads);
  s.settings.parallel_min = 0;  // fork a team for every loop, however short
  s.setup();
  const double L0 = s.domain.length(0);
  const std::int64_t squeeze = 4000;
  for (std::int64_t k = 0; k < steps; ++k) {
    if (k < squeeze) {
      const double L = L0 * (1.0 - 0.28 * static_cast<double>(k + 1) / static_cast<double>(squeeze));
      s.set_periodic_length(0, L);
      s.set_periodic_length(1, L);
    } else if (k == squeeze) {
      s.walls[0].velocity = {};
      s.walls[1].velocity = {0.05, 0, 0};
    }
    s.advance();
  }
  return s;
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

void expect_identical(const qs::System& a, const qs::System& b, const char* what) {
  EXPECT_TRUE(same_bits(a.particles.id, b.particles.id)) << what << ": memory order differs";
  for (int c = 0; c < 3; ++c) {
    EXPECT_TRUE(same_bits(a.particles.x[c], b.particles.x[c])) << what << ": positions differ";
    EXPECT_TRUE(same_bits(a.particles.v[c], b.particles.v[c])) << what << ": velocities differ";
    EXPECT_TRUE(same_bits(a.particles.omega[c], b.particles.omega[c])) << what << ": spins differ";
    EXPECT_TRUE(same_bits(a.particles.force[c], b.particles.force[c])) << what << ": forces differ";
    EXPECT_TRUE(same_bits(a.particles.torque[c], b.particles.torque[c])) << what << ": torques differ";
    // Histories by value: the full kernel may store -0.0 where the light one keeps
    // +0.0 (mu = 0: the capped spring is -0 * s / k_t); nothing else may differ.
    EXPECT_EQ(a.pairs.shear[c], b.pairs.shear[c]) << what << ": tangential history differs";
    EXPECT_EQ(a.pairs.roll[c], b.pairs.roll[c]) << what << ": rolling history differs";
  }
  for (std::size_t w = 0; w < a.walls.size(); ++w)
    for (int c = 0; c < 3; ++c) {
      const double fa = a.walls[w].force[c], fb = b.walls[w].force[c];
      EXPECT_EQ(std::memcmp(&fa, &fb, sizeof(double)), 0) << what << ": wall forces differ";
    }
}

constexpr std::int64_t kSteps = 10000;  // the thread test
constexpr std::int64_t kShort = 5000;   // kernel-flavour tests

TEST(Determinism, OneTwoThreeThreadsBitwise) {
  const qs::System init = dense_sample(qs::PairCoefficients{0.6, 0.5, 0.1, 0.3});
  const qs::System a = run(init, 1, kSteps);
  const qs::System b = run(init, 2, kSteps);
  const qs::System c = run(init, 3, kSteps);
  std::printf("after %lld steps: %zu contacts, %zu wall contacts, %lld neighbour builds\n",
              static_cast<long long>(kSteps), a.contact_count(), a.wall_contact_count(),
              static_cast<long long>(a.neighbor_stats.builds));
  EXPECT_GT(2 * a.contact_count(), 3 * a.particles.size()) << "not a dense sample";
  expect_identical(a, b, "1 vs 2 threads");
  expect_identical(a, c, "1 vs 3 threads");
}

TEST(Determinism, AdaptiveSkinOneTwoThreadsBitwise) {
  // The adaptive skin is chosen from a max-reduction of the displacements: the same
  // skins, builds and bits for any thread count.
  qs::System init = dense_sample(qs::PairCoefficients{0.6, 0.5, 0.1, 0.3});
  init.settings.skin_auto = true;
  const qs::System a = run(init, 1, kShort);
  const qs::System b = run(init, 2, kShort);
  EXPECT_EQ(a.neighbor_stats.builds, b.neighbor_stats.builds);
  EXPECT_EQ(a.settings.skin, b.settings.skin);
  std::printf("adaptive skin: %lld builds, skin %.4g m at the end\n", static_cast<long long>(a.neighbor_stats.builds),
              a.settings.skin);
  expect_identical(a, b, "adaptive skin, 1 vs 2 threads");
}

TEST(Determinism, TeamChangedBetweenStepsBitwise) {
  // What the adaptive team size (engine/thread_governor.hpp) relies on: the team may
  // change between any two steps without changing a bit. Here it alternates 2, 1, 3
  // threads every 7 steps, against one thread throughout; then the governor itself,
  // on, from a team of 2.
  const qs::System init = dense_sample(qs::PairCoefficients{0.6, 0.5, 0.1, 0.3});
  const qs::System a = run(init, 1, kShort);
  qs::System b = init;
  omp_set_num_threads(2);
  b.settings.parallel_min = 0;
  b.setup();
  const int teams[3] = {2, 1, 3};
  const double L0 = b.domain.length(0);
  for (std::int64_t k = 0; k < kShort; ++k) {
    if (k % 7 == 0) omp_set_num_threads(teams[(k / 7) % 3]);
    // the same driving as run()
    if (k < 4000) {
      const double L = L0 * (1.0 - 0.28 * static_cast<double>(k + 1) / 4000.0);
      b.set_periodic_length(0, L);
      b.set_periodic_length(1, L);
    } else if (k == 4000) {
      b.walls[0].velocity = {};
      b.walls[1].velocity = {0.05, 0, 0};
    }
    b.advance();
  }
  expect_identical(a, b, "team changed every 7 steps");
  qs::set_adaptive_threads(true);
  const qs::System c = run(init, 2, kShort);
  qs::set_adaptive_threads(false);
  std::printf("governor: team %d at the end, %lld probes, %lld switches\n", c.thread_governor().team(),
              static_cast<long long>(c.thread_governor().probes()), static_cast<long long>(c.thread_governor().switches()));
  EXPECT_GT(c.thread_governor().probes(), 0) << "the governor never probed";
  expect_identical(a, c, "adaptive team from 2 threads");
}

TEST(Determinism, ScalarAndSimdKernelsBitwise) {
  qs::System init = dense_sample(qs::PairCoefficients{0.6, 0.5, 0.1, 0.3});
  init.settings.kernel = qs::KernelFlavour::Scalar;
  const qs::System a = run(init, 2, kShort);
  init.settings.kernel = qs::KernelFlavour::Simd;
  const qs::System b = run(init, 2, kShort);
  expect_identical(a, b, "scalar vs SIMD");
}

// Light kernels against the full ones where the scene does not need a part.
void light_vs_full(const qs::PairCoefficients& c, const char* what) {
  qs::System init = dense_sample(c);
  init.settings.light_kernels = false;
  const qs::System full = run(init, 2, kShort);
  init.settings.light_kernels = true;
  const qs::System light = run(init, 2, kShort);
  expect_identical(full, light, what);
}

TEST(Determinism, LightKernelNoRollingBitwise) { light_vs_full({0.6, 0.5, 0.0, 0.3}, "mu_r = 0"); }
TEST(Determinism, LightKernelNoFrictionBitwise) { light_vs_full({0.6, 0.0, 0.1, 0.3}, "mu = 0"); }
TEST(Determinism, LightKernelNoDampingBitwise) { light_vs_full({1.0, 0.5, 0.1, 0.3}, "e = 1"); }

}  // namespace
