// Test scenes shared by several test files: a lattice of polydisperse spheres in a
// box periodic in x and y between two z walls, the set-up of the dense samples of
// the checkpoint, determinism and LIGGGHTS parity tests.
#pragma once
#include <cstdint>
#include <functional>
#include <random>

#include "engine/system.hpp"

namespace qs_test {

struct Lattice {
  int nx = 10, ny = 10, nz = 10;  // sites along x, y, z
  double rmin = 0.5e-3, rmax = 1e-3;
  double spacing = 2.1 * 1e-3;             // m between lattice sites (>= 2 rmax)
  double vmax = 0.05;                      // velocity components uniform in [-vmax, vmax]
  double spin_scale = 0.0;                 // spins: components uniform in [-vmax, vmax] times this (0: none)
  std::function<int(int, int, int)> type;  // material of site (i, j, k); empty: 0
};

// Sets s.domain to [0, nx s] x [0, ny s] x [0, nz s + 2 rmax], periodic in x and y, and
// adds one sphere per site (ids 1, 2, ... in x-fastest order) at ((i + 1/2) s,
// (j + 1/2) s, rmax + (k + 1/2) s) with the density of its material (s.materials() must be
// set). Per particle, rng draws the radius, then the velocity, then the spin.
inline void fill_lattice(qs::System& s, const Lattice& l, std::mt19937_64& rng) {
  s.domain.lo = {0, 0, 0};
  s.domain.hi = {l.nx * l.spacing, l.ny * l.spacing, l.nz * l.spacing + 2 * l.rmax};
  s.domain.periodic = {true, true, false};
  std::uniform_real_distribution<double> ur(l.rmin, l.rmax), uv(-l.vmax, l.vmax);
  std::int64_t id = 1;
  for (int k = 0; k < l.nz; ++k)
    for (int j = 0; j < l.ny; ++j)
      for (int i = 0; i < l.nx; ++i) {
        const int type = l.type ? l.type(i, j, k) : 0;
        const double r = ur(rng);
        const qs::Vec3 v{uv(rng), uv(rng), uv(rng)};
        qs::Vec3 w{};
        if (l.spin_scale > 0) w = {uv(rng) * l.spin_scale, uv(rng) * l.spin_scale, uv(rng) * l.spin_scale};
        s.particles.add(id++, type, r, s.materials().material(type).density,
                        {(i + 0.5) * l.spacing, (j + 0.5) * l.spacing, l.rmax + (k + 0.5) * l.spacing}, v, w);
      }
}

// Two walls of material `type` bounding z at the box: "bottom" (lower, at 0) and "top"
// (upper, at domain.hi z), with the given velocities.
inline void add_z_walls(qs::System& s, int type, qs::Vec3 v_bottom, qs::Vec3 v_top) {
  qs::Wall lo, hi;
  lo.axis = hi.axis = 2;
  lo.upper = false;
  hi.upper = true;
  lo.position = 0.0;
  hi.position = s.domain.hi[2];
  lo.type = hi.type = type;
  lo.name = "bottom";
  hi.name = "top";
  lo.velocity = v_bottom;
  hi.velocity = v_top;
  s.walls = {lo, hi};
}

}  // namespace qs_test
