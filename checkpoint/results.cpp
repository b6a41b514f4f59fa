#include "results.hpp"

#include <cmath>

#include "checkpoint/config.hpp"
#include "checkpoint/h5io.hpp"
#include "state/error.hpp"

namespace qs::analysis {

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
    root.attr("engine_version", s.engine_version);
    root.attr("sample_hash", s.sample_hash);
    root.attr("case_text", s.case_text);
    root.attr("case_hash", scene_hash(s.case_text));
    root.attr("dt", s.dt);
    root.attr("units", std::string("p0, tau_amp Pa; gamma_dot 1/s; height m; stress_volume m^3; dt s"));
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
    if (!s.quarters.empty()) g.write("quarters", s.quarters);
    std::vector<double> sig;
    sig.reserve(9 * s.size());
    for (const auto& row : s.sigma) sig.insert(sig.end(), row.begin(), row.end());
    g.write("sigma", sig, {n, 3, 3});
    const std::pair<const char*, const char*> units[] = {
        {"step", "1"}, {"time", "s"},  {"gamma", "1"},  {"tau", "Pa"}, {"p", "Pa"},          {"q", "Pa"},
        {"r_u", "1"},  {"cycle", "cycles"}, {"z_m", "1"}, {"sigma", "Pa"}, {"direction", "1"}};
    for (const auto& [name, u] : units) g.units(name, u);
    if (!s.quarters.empty()) g.units("quarters", "1");
    g.attr("sigma_columns", std::string("s_xx s_xy s_xz s_yx s_yy s_yz s_zx s_zy s_zz (series.csv)"));
  });
}

ShearSeries read_series(const std::string& path) {
  const h5::Node root = h5::open_file_of_kind(path, "shear series", kSeriesKind, kSeriesFormatVersion);
  ShearSeries s;
  s.sample = root.attr_string("sample");
  s.p0 = root.attr_double("p0");
  s.tau_amp = root.attr_double("tau_amp");
  s.gamma_dot = root.attr_double("gamma_dot");
  s.height = root.attr_double("height");
  s.stress_volume = root.has_attr("stress_volume") ? root.attr_double("stress_volume") : 0.0;
  if (root.has_attr("engine_version")) s.engine_version = root.attr_string("engine_version");
  if (root.has_attr("sample_hash")) s.sample_hash = root.attr_string("sample_hash");
  if (root.has_attr("case_text")) s.case_text = root.attr_string("case_text");
  if (root.has_attr("dt")) s.dt = root.attr_double("dt");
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
  if (g.has("quarters")) {
    s.quarters = g.read_ints("quarters");
    if (s.quarters.size() != n) g.fail("dataset /series/quarters has " + std::to_string(s.quarters.size()) +
                                       " values, expected " + std::to_string(n));
  }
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

namespace {
constexpr const char* kSampleKind = "quicksand-sample-summary";
constexpr std::int64_t kSampleFormatVersion = 1;
std::vector<double> flat(const Mat3& m) {
  std::vector<double> v;
  for (const auto& r : m) v.insert(v.end(), r.begin(), r.end());
  return v;
}
Mat3 unflat(const std::vector<double>& v) {
  Mat3 m{};
  for (std::size_t k = 0; k < 9; ++k) m[k / 3][k % 3] = v[k];
  return m;
}
}  // namespace

void write_sample_summary(const std::string& path, const SampleSummary& s) {
  h5::write_atomic(path, "sample summary", [&](const h5::Node& r) {
    r.attr("kind", std::string(kSampleKind));
    r.attr("format_version", kSampleFormatVersion);
    r.attr("sample", s.sample);
    r.attr("protocol", s.protocol);
    r.attr("mu_1", s.mu_1);
    r.attr("step", s.step);
    r.attr("time", s.time);
    r.attr("volume", s.volume);
    r.attr("solid_volume", s.solid_volume);
    r.attr("e", s.e);
    r.attr("d_r", s.d_r);
    r.attr("e_max", s.e_max);
    r.attr("e_min", s.e_min);
    r.attr("n_particles", s.n_particles);
    r.attr("n_contacts", s.n_contacts);
    r.attr("n_rattlers", s.n_rattlers);
    r.attr("n_excluded", s.n_excluded);
    r.attr("z_m", s.z_m);
    r.attr("z", s.z);
    r.attr("a_c", s.a_c);
    r.attr("fabric_principal", std::vector<double>(s.fabric_principal.begin(), s.fabric_principal.end()), {3});
    r.attr("fabric_directions", flat(s.fabric_directions), {3, 3});
    r.attr("p", s.p);
    r.attr("q", s.q);
    r.attr("tau", s.tau);
    r.attr("sigma", flat(s.sigma), {3, 3});
    r.attr("core_margin", s.core_margin);
    r.attr("e_core", s.e_core);
    r.attr("d_r_core", s.d_r_core);
    r.attr("z_m_core", s.z_m_core);
    r.attr("a_c_core", s.a_c_core);
    // The measures are attributes (no datasets): their units in one attribute.
    r.attr("units", std::string("time: s; volume, solid_volume: m^3; p, q, tau, sigma: Pa; core_margin: m; "
                                "step and counts: 1; e, d_r, e_max, e_min, z, z_m, a_c, fabric and the core "
                                "measures: 1"));
  });
}

SampleSummary read_sample_summary(const std::string& path) {
  const h5::Node r = h5::open_file_of_kind(path, "sample summary", kSampleKind, kSampleFormatVersion);
  SampleSummary s;
  s.sample = r.attr_string("sample");
  s.protocol = r.attr_string("protocol");
  s.mu_1 = r.attr_double("mu_1");
  s.step = r.attr_int("step");
  s.time = r.attr_double("time");
  s.volume = r.attr_double("volume");
  s.solid_volume = r.attr_double("solid_volume");
  s.e = r.attr_double("e");
  s.d_r = r.attr_double("d_r");
  s.e_max = r.attr_double("e_max");
  s.e_min = r.attr_double("e_min");
  s.n_particles = r.attr_int("n_particles");
  s.n_contacts = r.attr_int("n_contacts");
  s.n_rattlers = r.attr_int("n_rattlers");
  s.n_excluded = r.attr_int("n_excluded");
  s.z_m = r.attr_double("z_m");
  s.z = r.attr_double("z");
  s.a_c = r.attr_double("a_c");
  const auto fp = r.attr_doubles("fabric_principal", 3);
  for (std::size_t k = 0; k < 3; ++k) s.fabric_principal[k] = fp[k];
  s.fabric_directions = unflat(r.attr_doubles("fabric_directions", 9));
  s.p = r.attr_double("p");
  s.q = r.attr_double("q");
  s.tau = r.attr_double("tau");
  s.sigma = unflat(r.attr_doubles("sigma", 9));
  auto optional = [&](const char* k) { return r.has_attr(k) ? r.attr_double(k) : kNaN; };
  s.core_margin = optional("core_margin");
  s.e_core = optional("e_core");
  s.d_r_core = optional("d_r_core");
  s.z_m_core = optional("z_m_core");
  s.a_c_core = optional("a_c_core");
  return s;
}

}  // namespace qs::analysis
