// Strength-curve fits of the study (Figs. 5-7): least squares in log space (Eigen).
#pragma once
#include <cstddef>
#include <vector>

#include "measures/measures.hpp"

namespace qs::analysis {

// ---- strength curves ------------------------------------------------------------------

// y = a x^-b by least squares of log y on log x (Eigen). r2 is in log space.
struct PowerLawFit {
  double a = kNaN, b = kNaN, r2 = kNaN;
  double se_log_a = kNaN, se_b = kNaN, cov_log_a_b = kNaN;  // NaN with two points
  std::size_t n = 0;
  double operator()(double x) const;
  double crr(double n_ref = 20.0) const { return (*this)(n_ref); }  // CRR = CSR at N_IL = 20
  double se_log_crr(double n_ref = 20.0) const;                     // standard error of ln CRR (delta method)
};
PowerLawFit fit_power_law(const std::vector<double>& x, const std::vector<double>& y);

// y = c exp(m x) by least squares of log y on x (Eigen). r2 is in log space.
struct ExponentialFit {
  double c = kNaN, m = kNaN, r2 = kNaN;
  double se_log_c = kNaN, se_m = kNaN;
  std::size_t n = 0;
  double operator()(double x) const;
};
ExponentialFit fit_exponential(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace qs::analysis
