#include "series.hpp"

#include "engine/error.hpp"
#include "h5io.hpp"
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
  for (std::size_t r = 0; r < n; ++r)
    if (direction[r] < -1 || direction[r] > 1)
      throw Error("shear series '" + sample + "': direction at row " + std::to_string(r) + " is " +
                  std::to_string(direction[r]) + ", must be +1, -1 or 0");
}

void write_series(const std::string& path, const ShearSeries& s) {
  s.check();
  h5::write_atomic(path, "shear series", [&](const h5::Node& root) {
    root.attr("kind", std::string(kSeriesKind));
    root.attr("format_version", kSeriesFormatVersion);
    root.attr("sample", s.sample);
    root.attr("p0", s.p0);
    root.attr("tau_amp", s.tau_amp);
    root.attr("csr", s.csr());
    root.attr("gamma_dot", s.gamma_dot);
    root.attr("height", s.height);
    root.attr("stress_volume", s.stress_volume);
    const h5::Node g = root.create_group("series");
    const hsize_t n = s.size();
    g.write("step", s.step);
    g.write("time", s.time, {n});
    g.write("gamma", s.gamma, {n});
    g.write("tau", s.tau, {n});
    g.write("p", s.p, {n});
    g.write("q", s.q, {n});
    g.write("r_u", s.r_u, {n});
    g.write("cycle", s.cycle, {n});
    g.write("z_m", s.z_m, {n});
    g.write("direction", s.direction);
    std::vector<double> sig;
    sig.reserve(9 * s.size());
    for (const auto& row : s.sigma) sig.insert(sig.end(), row.begin(), row.end());
    g.write("sigma", sig, {n, 3, 3});
  });
}

ShearSeries read_series(const std::string& path) {
  const h5::Node root = h5::open_file(path, "shear series");
  if (!root.has_attr("kind") || root.attr_string("kind") != kSeriesKind)
    root.fail(std::string("not a shear series (root attribute kind is not '") + kSeriesKind + "')");
  const std::int64_t version = root.attr_int("format_version");
  if (version > kSeriesFormatVersion)
    root.fail("format_version " + std::to_string(version) + " is newer than this quicksand reads (" +
              std::to_string(kSeriesFormatVersion) + ")");
  ShearSeries s;
  s.sample = root.attr_string("sample");
  s.p0 = root.attr_double("p0");
  s.tau_amp = root.attr_double("tau_amp");
  s.gamma_dot = root.attr_double("gamma_dot");
  s.height = root.attr_double("height");
  s.stress_volume = root.has_attr("stress_volume") ? root.attr_double("stress_volume") : 0.0;
  const h5::Node g = root.open_group("series");
  s.step = g.read_ints("step");
  const std::size_t n = s.step.size();
  auto col = [&](const char* name) {
    std::vector<hsize_t> dims;
    std::vector<double> v = g.read_doubles(name, &dims);
    if (dims.size() != 1 || dims[0] != n)
      g.fail(std::string("dataset /series/") + name + " has " + std::to_string(v.size()) + " values, expected " +
             std::to_string(n) + " (one per step)");
    return v;
  };
  s.time = col("time");
  s.gamma = col("gamma");
  s.tau = col("tau");
  s.p = col("p");
  s.q = col("q");
  s.r_u = col("r_u");
  s.cycle = col("cycle");
  s.z_m = col("z_m");
  const std::vector<std::int64_t> dir = g.read_ints("direction");
  if (dir.size() != n)
    g.fail("dataset /series/direction has " + std::to_string(dir.size()) + " values, expected " + std::to_string(n));
  for (std::size_t r = 0; r < n; ++r) {
    if (dir[r] < -1 || dir[r] > 1)
      g.fail("dataset /series/direction row " + std::to_string(r) + " is " + std::to_string(dir[r]) + ", not +1/-1/0");
    s.direction.push_back(static_cast<std::int8_t>(dir[r]));
  }
  std::vector<hsize_t> dims;
  const std::vector<double> sig = g.read_doubles("sigma", &dims);
  if (dims.size() != 3 || dims[0] != n || dims[1] != 3 || dims[2] != 3)
    g.fail("dataset /series/sigma must be " + std::to_string(n) + " x 3 x 3");
  s.sigma.resize(n);
  for (std::size_t r = 0; r < n; ++r)
    for (std::size_t k = 0; k < 9; ++k) s.sigma[r][k] = sig[9 * r + k];
  return s;
}

std::string hdf5_file_kind(const std::string& path) { return h5::file_kind(path); }

}  // namespace qs::analysis
