// Small helpers shared by the unit tests (test_invariants.cpp, test_neighbor.cpp): a
// portable random number source and minimum-image distances computed independently of
// qs::Domain::image.
#pragma once
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>

#include "state/domain.hpp"
#include "state/particles.hpp"
#include "state/vec3.hpp"

namespace qs_test {

// Deterministic uniform numbers (the bit manipulation is portable, unlike
// std::uniform_real_distribution).
struct Rng {
  std::mt19937_64 g;
  explicit Rng(std::uint64_t s) : g(s) {}
  double uniform() { return static_cast<double>(g() >> 11) * 0x1.0p-53; }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  int integer(int n) { return static_cast<int>(g() % static_cast<std::uint64_t>(n)); }
  qs::Vec3 vec(double a) { return {uniform(-a, a), uniform(-a, a), uniform(-a, a)}; }
  qs::Vec3 unit() {
    for (;;) {
      const qs::Vec3 v = vec(1.0);
      const double n = norm(v);
      if (n > 0.1 && n <= 1.0) return (1.0 / n) * v;
    }
  }
};

// Minimum-image component, computed independently of Domain::image.
inline double min_image(const qs::Domain& dom, int a, double dx) {
  if (!dom.periodic[static_cast<std::size_t>(a)]) return dx;
  const double L = dom.length(a);
  return dx - L * std::nearbyint(dx / L);
}

// Whether a sphere of radius r at x stays clear of every particle of p (minimum
// image): the acceptance test of random sequential addition.
inline bool overlaps_none(const qs::Particles& p, const qs::Domain& dom, const qs::Vec3& x, double r) {
  for (std::size_t j = 0; j < p.size(); ++j) {
    double dsq = 0;
    for (int a = 0; a < 3; ++a) {
      const double d = min_image(dom, a, x[a] - p.x[a][j]);
      dsq += d * d;
    }
    if (!(dsq > (r + p.radius[j]) * (r + p.radius[j]))) return false;
  }
  return true;
}

}  // namespace qs_test
