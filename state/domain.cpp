#include "domain.hpp"

#include <algorithm>
#include <cmath>

#include "error.hpp"

namespace qs {

void Domain::wrap(Particles& p) const {
  for (int a = 0; a < 3; ++a) {
    if (!periodic[a]) continue;
    const double L = length(a);
    auto& xa = p.x[a];
    for (std::size_t i = 0; i < p.size(); ++i) {
      // LIGGGHTS remaps with a single add/subtract of the box length.
      if (xa[i] < lo[a]) xa[i] += L;
      if (xa[i] >= hi[a]) xa[i] -= L;
      if (xa[i] < lo[a] || xa[i] >= hi[a]) {
        // More than one box length away: only reachable after a blow-up.
        xa[i] = lo[a] + std::fmod(std::fmod(xa[i] - lo[a], L) + L, L);
        if (xa[i] >= hi[a]) xa[i] = lo[a];
      }
    }
  }
}

double Domain::set_length(int a, double new_length, Particles& p) {
  if (!periodic[a]) throw Error("Domain::set_length: axis " + std::to_string(a) + " is not periodic");
  if (!(new_length > 0.0)) throw Error("Domain::set_length: length must be positive");
  const double s = new_length / length(a);
  double maxd = 0.0;
  for (auto& xi : p.x[a]) {
    const double nx = lo[a] + (xi - lo[a]) * s;
    maxd = std::max(maxd, std::abs(nx - xi));
    xi = nx;
  }
  hi[a] = lo[a] + new_length;
  return maxd;
}

}  // namespace qs
