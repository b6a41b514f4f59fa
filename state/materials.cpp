#include "materials.hpp"

#include <cmath>
#include <numbers>

#include "error.hpp"
#include "limits.hpp"
#include "models.hpp"

namespace qs {

const char* to_string(RollingModel m) { return describe(m).name; }

double effective_youngs(const Material& a, const Material& b) {
  const double na = a.poisson_ratio, nb = b.poisson_ratio;
  return 1.0 / ((1.0 - na * na) / a.youngs_modulus + (1.0 - nb * nb) / b.youngs_modulus);
}

double effective_shear(const Material& a, const Material& b) {
  const double na = a.poisson_ratio, nb = b.poisson_ratio;
  return 1.0 / (2.0 * (2.0 - na) * (1.0 + na) / a.youngs_modulus + 2.0 * (2.0 - nb) * (1.0 + nb) / b.youngs_modulus);
}

double damping_beta(double e) {
  const double l = std::log(e);
  return l / std::sqrt(l * l + std::numbers::pi * std::numbers::pi);
}

MaterialTable::MaterialTable(std::vector<Material> mats, PairCoefficients defaults)
    : materials_(std::move(mats)),
      coeff_(materials_.size() * materials_.size(), defaults),
      derived_(materials_.size() * materials_.size()) {
  for (int a = 0; a < ntypes(); ++a)
    for (int b = 0; b < ntypes(); ++b) derive(a, b);
}

int MaterialTable::find(const std::string& name) const {
  for (int t = 0; t < ntypes(); ++t)
    if (materials_[static_cast<std::size_t>(t)].name == name) return t;
  return -1;
}

void MaterialTable::set_pair(int a, int b, const PairCoefficients& c) {
  coeff_[idx(a, b)] = c;
  coeff_[idx(b, a)] = c;
  derive(a, b);
  derive(b, a);
}

void MaterialTable::derive(int a, int b) {
  const auto& c = coeff_[idx(a, b)];
  auto& d = derived_[idx(a, b)];
  d.Yeff = effective_youngs(material(a), material(b));
  d.Geff = effective_shear(material(a), material(b));
  d.beta = damping_beta(c.restitution);
  d.mu = c.friction;
  d.mu_r = c.rolling_friction;
  d.eta_r = c.rolling_damping;
}

void check(const std::string& what, const Range& range, double x) {
  if (const std::string p = range.problem(x); !p.empty()) throw Error(what + " " + p);
}

void MaterialTable::validate() const {
  if (materials_.empty()) throw Error("no materials defined");
  for (const auto& m : materials_) {
    const std::string who = "material '" + m.name + "': ";
    check(who + "density", kPositive, m.density);
    check(who + "youngs_modulus", kPositive, m.youngs_modulus);
    check(who + "poisson_ratio", kPoissonRange, m.poisson_ratio);
  }
  for (int a = 0; a < ntypes(); ++a)
    for (int b = a; b < ntypes(); ++b) {
      const auto& c = pair(a, b);
      const std::string who = "pair ('" + material(a).name + "', '" + material(b).name + "'): ";
      check(who + "restitution", kRestitutionRange, c.restitution);
      check(who + "friction", kNonnegative, c.friction);
      check(who + "rolling_friction", kNonnegative, c.rolling_friction);
      check(who + "rolling_damping", kNonnegative, c.rolling_damping);
    }
}

}  // namespace qs
