// The ranges of the physical parameters, defined once. The scene and case parsers check
// a key against them (naming file, line and key) and MaterialTable::validate and
// System::setup check a state built in code against the same ones.
#pragma once
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

namespace qs {

struct Range {
  double lo, hi;
  bool lo_open, hi_open;

  bool contains(double x) const {
    return std::isfinite(x) && (lo_open ? x > lo : x >= lo) && (hi_open ? x < hi : x <= hi);
  }
  // "(0.05, 1]", or ">= 0" for a range without an upper bound.
  std::string text() const {
    std::ostringstream s;
    if (std::isinf(hi))
      s << (lo_open ? "> " : ">= ") << lo;
    else
      s << (lo_open ? "(" : "[") << lo << ", " << hi << (hi_open ? ")" : "]");
    return s.str();
  }
  // "" when x is in the range, else "must be in (0.05, 1], got 1.2".
  std::string problem(double x) const {
    if (contains(x)) return "";
    std::ostringstream s;
    s << (std::isinf(hi) ? "must be " : "must be in ") << text() << ", got " << x;
    return s.str();
  }
};

// Throws qs::Error "<what> must be in ..." when x is outside the range.
void check(const std::string& what, const Range& range, double x);

inline constexpr double kUnbounded = std::numeric_limits<double>::infinity();

inline constexpr Range kPositive{0.0, kUnbounded, true, true};      // density, Young's modulus
inline constexpr Range kNonnegative{0.0, kUnbounded, false, true};  // mu, mu_r, eta_r
inline constexpr Range kPoissonRange{-1.0, 0.5, true, true};
// Below 0.05 the Hertz damping coefficient grows without bound (LIGGGHTS refuses it too).
inline constexpr Range kRestitutionRange{0.05, 1.0, true, false};
// K_r of EPSD3 (LIGGGHTS 3.8.0 refuses K_r < 1).
inline constexpr Range kRollingStiffnessRange{1.0, kUnbounded, false, true};
inline constexpr Range kDtFractionRange{0.0, 1.0, true, false};

}  // namespace qs
