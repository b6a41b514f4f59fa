// Writes the inputs of tests/test_analysis_cli.sh into a folder: a checkpoint of a
// simple cubic lattice (z_m = 6, a_c = 0), a shear series that liquefies at N = 2.5 and
// a two-sample campaign. Usage: make_analysis_fixtures DIR
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "checkpoint/results.hpp"
#include "measures/measures.hpp"
#include "measures/series.hpp"
#include "checkpoint/checkpoint.hpp"
#include "state/error.hpp"

namespace an = qs::analysis;
namespace fs = std::filesystem;

namespace {

// Triangle strain wave (amplitude A, period T, N = t / T) with r_u = rate * t.
an::ShearSeries series(const std::string& sample, double csr, double n_il, double cycles) {
  const double T = 0.02, A = 1e-3, p0 = 100e3;
  const int per = 40;
  an::ShearSeries s;
  s.sample = sample;
  s.p0 = p0;
  s.tau_amp = csr * p0;
  s.gamma_dot = 4 * A / T;
  s.height = 0.01;
  an::CycleCounter live;
  const int rows = static_cast<int>(cycles * per) + 1;
  for (int k = 0; k < rows; ++k) {
    const double t = k * T / per, ph = t / T - std::floor(t / T);
    const double g = ph < 0.25 ? 4 * A * ph : (ph < 0.75 ? A * (2 - 4 * ph) : A * (4 * ph - 4));
    const int dir = (ph < 0.25 || ph >= 0.75) ? 1 : -1;
    const double ru = std::min(1.0, 0.99 * t / (n_il * T));
    const double p = p0 * (1 - ru), tau = s.tau_amp * g / A;
    const qs::Mat3 sig{{{p, 0, -tau}, {0, p, 0}, {-tau, 0, p}}};  // tau = -sigma_xz
    s.append_row(k, t, g, sig, dir, live.add(g, dir), std::nan(""));
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_analysis_fixtures DIR\n");
    return 2;
  }
  const fs::path dir = argv[1];
  try {
    fs::create_directories(dir);
    qs::System s;
    const int m = 4;
    const double r = 1e-3, d = 2 * r * (1 - 1e-4);
    s.domain.lo = {0, 0, 0};
    s.domain.hi = {m * d, m * d, m * d};
    s.domain.periodic = {true, true, true};
    s.set_materials(qs::MaterialTable({qs::Material{"sand", 2650, 7e10, 0.25}}, qs::PairCoefficients{}));
    s.settings.dt = 1e-8;
    std::int64_t id = 0;
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j)
        for (int k = 0; k < m; ++k)
          s.particles.add(id++, 0, r, 2650, qs::Vec3{(i + 0.5) * d, (j + 0.5) * d, (k + 0.5) * d});
    s.setup();
    qs::CheckpointInfo info;
    info.stage = "prepared";
    qs::write_checkpoint(s, (dir / "lattice.h5").string(), info);
    an::write_series((dir / "series.h5").string(), series("PA-D", 0.2, 2.5, 4.0));
    const struct {
      const char* name;
      const char* protocol;
      double e, a, b;
    } samples[] = {{"PA-D", "PA", 0.586, 0.30, 0.2}, {"PA-L", "PA", 0.653, 0.2, 0.25}};
    for (const auto& sp : samples) {
      an::SampleSummary sum;
      sum.sample = sp.name;
      sum.protocol = sp.protocol;
      sum.e = sp.e;
      sum.d_r = an::relative_density(sp.e);
      sum.z_m = 5.0;
      sum.a_c = 0.1;
      const fs::path sdir = dir / "campaign" / sp.name;
      fs::create_directories(sdir);
      an::write_sample_summary((sdir / "sample.h5").string(), sum);
      for (double n : {3.0, 9.0}) {
        const double csr = sp.a * std::pow(n, -sp.b);
        char name[16];
        std::snprintf(name, sizeof name, "n%d", static_cast<int>(n));
        fs::create_directories(sdir / name);
        an::write_series((sdir / name / "series.h5").string(), series(sp.name, csr, n, n + 1));
      }
    }
  } catch (const qs::Error& e) {
    std::fprintf(stderr, "make_analysis_fixtures: %s\n", e.what());
    return 1;
  }
  return 0;
}
