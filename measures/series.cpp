#include "series.hpp"

#include "state/error.hpp"
#include "measures.hpp"

namespace qs::analysis {

void ShearSeries::append_row(std::int64_t st, double t, double g, const Mat3& sig, int dir, double cyc, double zm) {
  const StressSummary s = stress_summary(sig);
  step.push_back(st);
  time.push_back(t);
  gamma.push_back(g);
  tau.push_back(s.tau);
  p.push_back(s.p);
  q.push_back(s.q);
  r_u.push_back(pore_pressure_ratio(s.p, p0));
  cycle.push_back(cyc);
  z_m.push_back(zm);
  std::array<double, 9> flat{};
  for (std::size_t k = 0; k < 9; ++k) flat[k] = sig[k / 3][k % 3];
  sigma.push_back(flat);
  direction.push_back(static_cast<std::int8_t>(dir > 0 ? 1 : (dir < 0 ? -1 : 0)));
}

void ShearSeries::check() const {
  const std::size_t n = step.size();
  auto same = [&](std::size_t m, const char* name) {
    if (m != n)
      throw Error("shear series '" + sample + "': column " + name + " has " + std::to_string(m) + " rows, step has " +
                  std::to_string(n));
  };
  same(time.size(), "time");
  same(gamma.size(), "gamma");
  same(tau.size(), "tau");
  same(p.size(), "p");
  same(q.size(), "q");
  same(r_u.size(), "r_u");
  same(cycle.size(), "cycle");
  same(z_m.size(), "z_m");
  same(sigma.size(), "sigma");
  same(direction.size(), "direction");
  if (!quarters.empty()) same(quarters.size(), "quarters");
  for (std::size_t r = 0; r < n; ++r)
    if (direction[r] < -1 || direction[r] > 1)
      throw Error("shear series '" + sample + "': direction at row " + std::to_string(r) + " is " +
                  std::to_string(direction[r]) + ", must be +1, -1 or 0");
}

}  // namespace qs::analysis
