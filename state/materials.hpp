// Materials per type and contact coefficients per type pair, with the effective
// values LIGGGHTS 3.8.0 derives (docs: shared contact-physics, "Materials").
#pragma once
#include <string>
#include <vector>

namespace qs {

struct Material {
  std::string name;
  double density = 2650;         // kg/m^3
  double youngs_modulus = 7e10;  // Pa
  double poisson_ratio = 0.25;
};

// Coefficients of a type pair (symmetric).
struct PairCoefficients {
  double restitution = 0.8;       // e in (0.05, 1]
  double friction = 0.5;          // mu >= 0
  double rolling_friction = 0.1;  // mu_r >= 0
  double rolling_damping = 0.3;   // eta_r >= 0 (EPSD/EPSD3 dashpot)
};

enum class RollingModel { None, Epsd, Epsd2, Epsd3 };
// K_r of the rolling stiffness k_r = K_r k_n mu_r^2 R*^2: fixed at 2.25 in LIGGGHTS'
// EPSD, a parameter of EPSD3 (`rolling_stiffness`) whose default is the same value.
inline constexpr double kEpsdRollingStiffness = 2.25;
inline constexpr double kDefaultRollingStiffness = kEpsdRollingStiffness;
// The rolling dashpot's inertia, LIGGGHTS' I_r = 1.4 m r^2 per sphere (7/5 m r^2: the
// moment of inertia of a sphere about a point of its surface), combined over a pair as
// 1.4 I_i I_j / (I_i + I_j) with I = m r^2. Written as this factor times the product,
// in that order, for LIGGGHTS' rounding.
inline constexpr double kRollingInertiaFactor = 1.4;
const char* to_string(RollingModel m);  // its name (state/models.hpp)

// Derived per-pair constants used by the kernels.
struct PairConstants {
  double Yeff = 0, Geff = 0, beta = 0;  // beta = ln e / sqrt(ln^2 e + pi^2) <= 0
  double mu = 0, mu_r = 0, eta_r = 0;
};

class MaterialTable {
 public:
  MaterialTable() = default;
  MaterialTable(std::vector<Material> mats, PairCoefficients defaults);

  int ntypes() const { return static_cast<int>(materials_.size()); }
  const Material& material(int t) const { return materials_.at(static_cast<std::size_t>(t)); }
  const std::vector<Material>& materials() const { return materials_; }
  int find(const std::string& name) const;  // -1 if unknown

  void set_pair(int a, int b, const PairCoefficients& c);
  const PairCoefficients& pair(int a, int b) const { return coeff_[idx(a, b)]; }
  const PairConstants& constants(int a, int b) const { return derived_[idx(a, b)]; }
  const PairConstants* constants_data() const { return derived_.data(); }

  // Throws qs::Error naming the material or pair with an out-of-range value.
  void validate() const;

 private:
  std::size_t idx(int a, int b) const {
    return static_cast<std::size_t>(a) * materials_.size() + static_cast<std::size_t>(b);
  }
  void derive(int a, int b);
  std::vector<Material> materials_;
  std::vector<PairCoefficients> coeff_;
  std::vector<PairConstants> derived_;
};

double effective_youngs(const Material& a, const Material& b);
double effective_shear(const Material& a, const Material& b);
double damping_beta(double restitution);

}  // namespace qs
