// Strength-curve fits (measures.hpp): straight lines in log space by least squares.
// GCC 12 reports false -Wmaybe-uninitialized warnings inside Eigen's AVX-512 packet
// code (in the sanitizer build). They are attributed to Eigen's lines, so silencing
// them while its headers are parsed is enough (as kernels/contact_model_simd.hpp does
// for the intrinsics headers).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <Eigen/Cholesky>
#include <Eigen/LU>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
#include <cmath>

#include "state/error.hpp"
#include "fits.hpp"

namespace qs::analysis {

namespace {

struct LineFit {
  double intercept = 0, slope = 0, r2 = kNaN;
  double var_intercept = kNaN, var_slope = kNaN, cov = kNaN;
};

// Least squares y = intercept + slope x; variances from the residual variance with
// n - 2 degrees of freedom (NaN for two points).
LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y, const char* what) {
  const std::size_t n = x.size();
  if (n < 2) throw Error(std::string(what) + " needs at least 2 points, got " + std::to_string(n));
  // Normal equations in fixed-size Eigen types, with x centred for conditioning.
  double xm = 0.0, ym = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    xm += x[k];
    ym += y[k];
  }
  xm /= static_cast<double>(n);
  ym /= static_cast<double>(n);
  Eigen::Matrix2d AtA = Eigen::Matrix2d::Zero();
  Eigen::Vector2d Atb = Eigen::Vector2d::Zero();
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Vector2d row(1.0, x[k] - xm);
    AtA += row * row.transpose();
    Atb += row * y[k];
  }
  if (!(AtA(1, 1) > 1e-14 * (1.0 + xm * xm) * static_cast<double>(n)))
    throw Error(std::string(what) + ": all abscissae are equal, the slope is undetermined");
  const Eigen::Vector2d beta = AtA.ldlt().solve(Atb);  // intercept at x = xm, slope
  double sse = 0.0, sst = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double r = y[k] - (beta(0) + beta(1) * (x[k] - xm));
    sse += r * r;
    sst += (y[k] - ym) * (y[k] - ym);
  }
  LineFit f;
  f.slope = beta(1);
  f.intercept = beta(0) - beta(1) * xm;
  f.r2 = sst > 0.0 ? 1.0 - sse / sst : (sse == 0.0 ? 1.0 : kNaN);
  if (n > 2) {
    // Covariance of (intercept at xm, slope), moved to the intercept at x = 0.
    const Eigen::Matrix2d c = sse / static_cast<double>(n - 2) * AtA.inverse();
    f.var_slope = c(1, 1);
    f.cov = c(0, 1) - xm * c(1, 1);
    f.var_intercept = c(0, 0) - 2.0 * xm * c(0, 1) + xm * xm * c(1, 1);
  }
  return f;
}

std::vector<double> logs(const std::vector<double>& v, const char* what, const char* name) {
  std::vector<double> out(v.size());
  for (std::size_t k = 0; k < v.size(); ++k) {
    if (!(v[k] > 0.0) || !std::isfinite(v[k]))
      throw Error(std::string(what) + ": " + name + "[" + std::to_string(k) + "] = " + std::to_string(v[k]) +
                  " must be finite and > 0");
    out[k] = std::log(v[k]);
  }
  return out;
}

void check_same(const std::vector<double>& x, const std::vector<double>& y, const char* what) {
  if (x.size() != y.size())
    throw Error(std::string(what) + ": " + std::to_string(x.size()) + " x values but " + std::to_string(y.size()) +
                " y values");
}

}  // namespace

double PowerLawFit::operator()(double x) const { return a * std::pow(x, -b); }

double PowerLawFit::se_log_crr(double n_ref) const {
  const double l = std::log(n_ref);
  // ln CRR = ln a - b ln N: var = var(ln a) + l^2 var(b) - 2 l cov(ln a, b).
  return std::sqrt(se_log_a * se_log_a + l * l * se_b * se_b - 2.0 * l * cov_log_a_b);
}

PowerLawFit fit_power_law(const std::vector<double>& x, const std::vector<double>& y) {
  const char* what = "power-law fit CSR = a N^-b";
  check_same(x, y, what);
  const LineFit f = fit_line(logs(x, what, "N"), logs(y, what, "CSR"), what);
  PowerLawFit p;
  p.n = x.size();
  p.a = std::exp(f.intercept);
  p.b = -f.slope;
  p.r2 = f.r2;
  p.se_log_a = std::sqrt(f.var_intercept);
  p.se_b = std::sqrt(f.var_slope);
  p.cov_log_a_b = -f.cov;  // cov(ln a, -slope)
  return p;
}

double ExponentialFit::operator()(double x) const { return c * std::exp(m * x); }

ExponentialFit fit_exponential(const std::vector<double>& x, const std::vector<double>& y) {
  const char* what = "exponential fit CRR = c exp(m D_r)";
  check_same(x, y, what);
  for (std::size_t k = 0; k < x.size(); ++k)
    if (!std::isfinite(x[k])) throw Error(std::string(what) + ": D_r[" + std::to_string(k) + "] is not finite");
  const LineFit f = fit_line(x, logs(y, what, "CRR"), what);
  ExponentialFit e;
  e.n = x.size();
  e.c = std::exp(f.intercept);
  e.m = f.slope;
  e.r2 = f.r2;
  e.se_log_c = std::sqrt(f.var_intercept);
  e.se_m = std::sqrt(f.var_slope);
  return e;
}

}  // namespace qs::analysis
