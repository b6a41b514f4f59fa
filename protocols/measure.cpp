#include "measure.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "measures/measures.hpp"

namespace qs::protocols {

int find_wall(const System& s, int axis, bool upper) {
  for (std::size_t w = 0; w < s.walls.size(); ++w)
    if (s.walls[w].axis == axis && s.walls[w].upper == upper) return static_cast<int>(w);
  return -1;
}

double specimen_length(const System& s, int a) {
  const int lo = find_wall(s, a, false), hi = find_wall(s, a, true);
  if (lo >= 0 && hi >= 0)
    return s.walls[static_cast<std::size_t>(hi)].position - s.walls[static_cast<std::size_t>(lo)].position;
  return s.domain.length(a);
}

std::array<double, 3> axis_stresses(const System& s) {
  std::array<double, 3> out{};
  const double V = analysis::specimen_volume(s);
  bool need_tensor = false;
  for (int a = 0; a < 3; ++a) {
    const int lo = find_wall(s, a, false), hi = find_wall(s, a, true);
    if (lo < 0 || hi < 0) {
      need_tensor = true;
      continue;
    }
    const double area = V / specimen_length(s, a);
    // Force of the particles on the wall: -e_a on the lower, +e_a on the upper wall.
    const double f =
        0.5 * (-s.walls[static_cast<std::size_t>(lo)].force[a] + s.walls[static_cast<std::size_t>(hi)].force[a]);
    out[static_cast<std::size_t>(a)] = f / area;
  }
  if (need_tensor) {
    const Mat3 sig = s.contact_stress(V, true);
    for (int a = 0; a < 3; ++a)
      if (find_wall(s, a, false) < 0 || find_wall(s, a, true) < 0) out[static_cast<std::size_t>(a)] = sig[a][a];
  }
  return out;
}

double normal_elastic_energy(const System& s) {
  double e = 0.0;
  const auto& P = s.particles;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    if (!s.pairs.touching[k]) continue;
    const Vec3 l = s.pair_branch(k);
    const double d = norm(l);
    if (!(d > 0.0)) continue;
    const Vec3 f{s.pairs.force[0][k], s.pairs.force[1][k], s.pairs.force[2][k]};
    const double fn = dot(f, l) / d;
    const double delta = P.radius[s.pairs.i[k]] + P.radius[s.pairs.j[k]] - d;
    if (fn > 0.0 && delta > 0.0) e += 0.4 * fn * delta;
  }
  for (std::size_t k = 0; k < s.wall_contacts.size(); ++k) {
    if (!s.wall_contacts.touching[k]) continue;
    const Wall& w = s.walls[s.wall_contacts.wall[k]];
    const auto i = s.wall_contacts.i[k];
    const double delta = P.radius[i] - w.distance(P.x[static_cast<std::size_t>(w.axis)][i]);
    const double fn = w.normal_sign() * s.wall_contacts.force[static_cast<std::size_t>(w.axis)][k];
    if (fn > 0.0 && delta > 0.0) e += 0.4 * fn * delta;
  }
  return e;
}

double energy_ratio(const System& s) {
  const double el = normal_elastic_energy(s);
  // Rattlers (fewer than two touching contacts) keep their kinetic energy in a cage
  // without gravity or global damping and would hold the ratio up for ever. Rotation
  // is left out too: with EPSD3 rolling resistance a few particles in a settled
  // packing can keep spinning (seen in 216-sphere samples at 10 kPa, where the
  // rotational part grew while the stresses stood at their targets).
  const auto& P = s.particles;
  std::vector<std::uint8_t> nc(P.size(), 0);
  auto bump = [&](std::uint32_t i) { nc[i] = static_cast<std::uint8_t>(std::min(2, nc[i] + 1)); };
  for (std::size_t k = 0; k < s.pairs.size(); ++k)
    if (s.pairs.touching[k]) {
      bump(s.pairs.i[k]);
      bump(s.pairs.j[k]);
    }
  for (std::size_t k = 0; k < s.wall_contacts.size(); ++k)
    if (s.wall_contacts.touching[k]) bump(s.wall_contacts.i[k]);
  double ke = 0.0;
  for (std::size_t i = 0; i < P.size(); ++i) {
    if (P.glue[i] != kFree || nc[i] < 2) continue;
    const Vec3 v = P.vel(i);
    ke += 0.5 * P.mass[i] * dot(v, v);
  }
  return el > 0.0 ? ke / el : INFINITY;
}

}  // namespace qs::protocols
