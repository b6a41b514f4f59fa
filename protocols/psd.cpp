#include "psd.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <numeric>

#include "state/error.hpp"

namespace qs::protocols {

double f65_cvd(double x) {
  x = std::clamp(x, 0.0, 1.0);
  // I_x(a, b) for integers a = 2, b = 4: sum_{j=a}^{a+b-1} C(a+b-1, j) x^j (1-x)^(a+b-1-j).
  const double y = 1.0 - x;
  return 10.0 * x * x * y * y * y + 10.0 * x * x * x * y * y + 5.0 * x * x * x * x * y + x * x * x * x * x;
}

namespace {

void assign_counts(Gradation& g, std::int64_t total) {
  if (total <= 0) throw Error("the particle count must be > 0, got " + std::to_string(total));
  std::vector<double> w(g.classes.size());
  double sum = 0;
  for (std::size_t k = 0; k < w.size(); ++k) {
    const double d = g.classes[k].diameter;
    w[k] = g.classes[k].volume_fraction / (d * d * d);
    sum += w[k];
  }
  std::int64_t assigned = 0;
  std::vector<std::pair<double, std::size_t>> rem;
  for (std::size_t k = 0; k < w.size(); ++k) {
    const double exact = static_cast<double>(total) * w[k] / sum;
    g.classes[k].count = static_cast<std::int64_t>(std::floor(exact));
    assigned += g.classes[k].count;
    rem.push_back({exact - std::floor(exact), k});
  }
  // Largest remainder; equal remainders go to the smaller class first.
  std::stable_sort(rem.begin(), rem.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (std::size_t k = 0; assigned < total; ++k, ++assigned) ++g.classes[rem[k % rem.size()].second].count;
}

}  // namespace

void characterize(Gradation& g) {
  // Volume fractions actually realized by the integer counts.
  std::vector<double> vol(g.classes.size());
  double total = 0;
  for (std::size_t k = 0; k < vol.size(); ++k) {
    const double d = g.classes[k].diameter;
    vol[k] = static_cast<double>(g.classes[k].count) * d * d * d;
    total += vol[k];
  }
  std::vector<double> cum(vol.size());
  double c = 0;
  // Each class's volume is centred on its diameter: the fraction passing at d_k is the
  // volume of the smaller classes plus half of class k.
  for (std::size_t k = 0; k < vol.size(); ++k) {
    cum[k] = c + 0.5 * vol[k] / total;
    c += vol[k] / total;
  }
  auto dq = [&](double q) {
    if (q <= cum[0]) return g.classes[0].diameter;
    for (std::size_t k = 1; k < cum.size(); ++k)
      if (q <= cum[k]) {
        const double t = (q - cum[k - 1]) / (cum[k] - cum[k - 1]);
        return g.classes[k - 1].diameter + t * (g.classes[k].diameter - g.classes[k - 1].diameter);
      }
    return g.classes.back().diameter;
  };
  g.d10 = dq(0.10);
  g.d30 = dq(0.30);
  g.d50 = dq(0.50);
  g.d60 = dq(0.60);
  g.cu = g.d60 / g.d10;
}

Gradation f65_gradation(std::int64_t total, double d_min, double d_max, int nclasses) {
  if (!(d_min > 0 && d_max > d_min))
    throw Error(fmt::format("gradation: need 0 < d_min < d_max, got d_min = {} m, d_max = {} m", d_min, d_max));
  if (nclasses < 1 || nclasses > 1000)
    throw Error("gradation: classes must be in [1, 1000], got " + std::to_string(nclasses));
  Gradation g;
  for (int k = 0; k < nclasses; ++k) {
    const double x0 = static_cast<double>(k) / nclasses, x1 = static_cast<double>(k + 1) / nclasses;
    SizeClass s;
    s.diameter = d_min + 0.5 * (x0 + x1) * (d_max - d_min);
    s.volume_fraction = f65_cvd(x1) - f65_cvd(x0);
    g.classes.push_back(s);
  }
  assign_counts(g, total);
  characterize(g);
  return g;
}

Gradation user_gradation(std::int64_t total, const std::vector<double>& diameters, const std::vector<double>& values,
                         bool counts_given) {
  if (diameters.empty()) throw Error("gradation: no classes given");
  if (diameters.size() != values.size())
    throw Error(fmt::format("gradation: {} diameters but {} {}", diameters.size(), values.size(),
                            counts_given ? "counts" : "fractions"));
  for (std::size_t k = 0; k < diameters.size(); ++k) {
    if (!(diameters[k] > 0) || !std::isfinite(diameters[k]))
      throw Error(fmt::format("gradation: diameter {} must be > 0", k + 1));
    if (k > 0 && !(diameters[k] > diameters[k - 1]))
      throw Error(fmt::format("gradation: diameters must increase (class {})", k + 1));
    if (!(values[k] >= 0) || !std::isfinite(values[k]))
      throw Error(fmt::format("gradation: class {} {} must be >= 0", k + 1, counts_given ? "count" : "fraction"));
  }
  Gradation g;
  double sum = 0;
  for (std::size_t k = 0; k < diameters.size(); ++k)
    sum += counts_given ? values[k] * diameters[k] * diameters[k] * diameters[k] : values[k];
  if (!(sum > 0)) throw Error("gradation: the classes are all empty");
  for (std::size_t k = 0; k < diameters.size(); ++k) {
    SizeClass s;
    s.diameter = diameters[k];
    const double d3 = diameters[k] * diameters[k] * diameters[k];
    s.volume_fraction = (counts_given ? values[k] * d3 : values[k]) / sum;
    if (counts_given) s.count = static_cast<std::int64_t>(values[k]);
    g.classes.push_back(s);
  }
  if (!counts_given) assign_counts(g, total);
  characterize(g);
  return g;
}

std::string Gradation::describe() const {
  std::string s = "  class  diameter_mm  volume_fraction  count\n";
  std::int64_t n = 0;
  for (std::size_t k = 0; k < classes.size(); ++k) {
    s += fmt::format("  {:5d}  {:11.5f}  {:15.5f}  {:5d}\n", k + 1, classes[k].diameter * 1e3,
                     classes[k].volume_fraction, classes[k].count);
    n += classes[k].count;
  }
  s += fmt::format("  {} particles; D10 = {:.4f} mm, D30 = {:.4f} mm, D50 = {:.4f} mm, D60 = {:.4f} mm, Cu = {:.3f}\n",
                   n, d10 * 1e3, d30 * 1e3, d50 * 1e3, d60 * 1e3, cu);
  return s;
}

}  // namespace qs::protocols
