// Orthogonal box; each axis periodic or bounded. Periodic lengths may change during
// a run (set_length remaps positions affinely), which is how later protocols
// control lateral stress through the periodic cell.
#pragma once
#include <array>

#include "particles.hpp"

namespace qs {

struct Domain {
  std::array<double, 3> lo{0, 0, 0}, hi{1, 1, 1};
  std::array<bool, 3> periodic{false, false, false};

  double length(int a) const { return hi[a] - lo[a]; }
  double volume() const { return length(0) * length(1) * length(2); }

  // Image offset (in box lengths) that brings x_j nearest to x_i along axis a:
  // d = x_i - (x_j + img * L) is the minimum-image difference.
  int image(int a, double xi, double xj) const {
    if (!periodic[a]) return 0;
    const double d = xi - xj, half = 0.5 * length(a);
    return d > half ? 1 : (d < -half ? -1 : 0);
  }

  // Puts positions of periodic axes back into [lo, hi).
  void wrap(Particles& p) const;

  // Changes the length of periodic axis a to new_length, scaling positions about lo
  // (affine remap). Returns the largest displacement this caused.
  double set_length(int a, double new_length, Particles& p);
};

}  // namespace qs
