#include "app/analysis_cmd.hpp"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <memory>

#include "analysis/campaign.hpp"
#include "checkpoint/results.hpp"
#include "measures/measures.hpp"
#include "measures/series.hpp"
#include "checkpoint/checkpoint.hpp"
#include "state/error.hpp"
#include "protocols/state.hpp"

namespace qs {

namespace {

namespace an = qs::analysis;
namespace fs = std::filesystem;

struct AnalyzeArgs {
  std::string path, write, sample, protocol;
  double e_max = an::kEMax, e_min = an::kEMin, mu_1 = an::kNaN;
  an::LiquefactionCriteria criteria;
  bool json = false;
};

struct FiguresArgs {
  an::FiguresOptions opt;
};

// JSON number: NaN and infinities become null.
std::string jnum(double v) { return std::isfinite(v) ? fmt::format("{}", v) : "null"; }
std::string jstr(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o + "\"";
}
std::string jmat(const Mat3& m) {
  return fmt::format("[[{},{},{}],[{},{},{}],[{},{},{}]]", jnum(m[0][0]), jnum(m[0][1]), jnum(m[0][2]), jnum(m[1][0]),
                     jnum(m[1][1]), jnum(m[1][2]), jnum(m[2][0]), jnum(m[2][1]), jnum(m[2][2]));
}

void print_sample(const an::SampleSummary& s, bool json, const std::string& source) {
  if (json) {
    fmt::print(
        "{{\"source\":{},\"sample\":{},\"protocol\":{},\"step\":{},\"time\":{},\"e\":{},\"d_r\":{},\"e_max\":{},"
        "\"e_min\":{},\"z_m\":{},\"z\":{},\"n_particles\":{},\"n_contacts\":{},\"n_rattlers\":{},\"n_excluded\":{},"
        "\"a_c\":{},\"fabric_principal\":[{},{},{}],\"p\":{},\"q\":{},\"tau\":{},\"sigma\":{},\"core_margin\":{},"
        "\"e_core\":{},\"d_r_core\":{},\"z_m_core\":{},\"a_c_core\":{}}}\n",
        jstr(source), jstr(s.sample), jstr(s.protocol), s.step, jnum(s.time), jnum(s.e), jnum(s.d_r), jnum(s.e_max),
        jnum(s.e_min), jnum(s.z_m), jnum(s.z), s.n_particles, s.n_contacts, s.n_rattlers, s.n_excluded, jnum(s.a_c),
        jnum(s.fabric_principal[0]), jnum(s.fabric_principal[1]), jnum(s.fabric_principal[2]), jnum(s.p), jnum(s.q),
        jnum(s.tau), jmat(s.sigma), jnum(s.core_margin), jnum(s.e_core), jnum(s.d_r_core), jnum(s.z_m_core),
        jnum(s.a_c_core));
    return;
  }
  fmt::print("{}: step {}, t = {:.6g} s\n", source, s.step, s.time);
  if (!s.sample.empty() || !s.protocol.empty()) fmt::print("  sample {} (protocol {})\n", s.sample, s.protocol);
  fmt::print("  void ratio e = {:.4f}, D_r = {:.1f}% (e_max {}, e_min {})\n", s.e, 100 * s.d_r, s.e_max, s.e_min);
  fmt::print("  z_m = {:.3f} (mechanical), z = {:.3f}; N_p = {}, N_c = {}, rattlers {}, glued/frozen left out {}\n",
             s.z_m, s.z, s.n_particles, s.n_contacts, s.n_rattlers, s.n_excluded);
  fmt::print("  fabric a_c = {:.4f}; principal values of a: {:.4f} {:.4f} {:.4f}\n", s.a_c, s.fabric_principal[0],
             s.fabric_principal[1], s.fabric_principal[2]);
  if (std::isfinite(s.e_core))
    fmt::print(
        "  core (leaving {:g} mean diameters at each z wall): e = {:.4f}, D_r = {:.1f}%, z_m = {:.3f}, a_c = {:.4f}\n",
        s.core_margin, s.e_core, 100 * s.d_r_core, s.z_m_core, s.a_c_core);
  fmt::print("  p = {:.6g} Pa, q = {:.6g} Pa, tau = -sigma_xz = {:.6g} Pa\n", s.p, s.q, s.tau);
  fmt::print("  sigma (Pa, compression positive, row i = branch component i):\n");
  for (const auto& r : s.sigma) fmt::print("    {:14.6g} {:14.6g} {:14.6g}\n", r[0], r[1], r[2]);
}

const char* instability_text(an::Instability::Kind k) {
  switch (k) {
    case an::Instability::Kind::StrainReversal:
      return "wall reversed before tau reached tau_amp";
    case an::Instability::Kind::RunEnded:
      return "liquefied before tau reached tau_amp, and the run ended";
    default:
      return "none";
  }
}

void print_series(const an::ShearSeries& s, const an::SeriesAnalysis& a, bool json, const std::string& source) {
  if (json) {
    std::string peaks;
    for (const auto& p : a.peaks)
      peaks += fmt::format("{}{{\"cycle\":{},\"gamma_max\":{},\"gamma_min\":{}}}", peaks.empty() ? "" : ",", p.cycle,
                           jnum(p.gamma_max), jnum(p.gamma_min));
    fmt::print(
        "{{\"source\":{},\"sample\":{},\"csr\":{},\"p0\":{},\"tau_amp\":{},\"rows\":{},\"cycles_run\":{},"
        "\"initial_liquefaction\":{{\"reached\":{},\"n_il\":{},\"time\":{},\"criterion\":{}}},"
        "\"instability\":{{\"found\":{},\"kind\":{},\"cycle\":{},\"tau_peak_ratio\":{}}},\"peaks\":[{}]}}\n",
        jstr(source), jstr(s.sample), jnum(s.csr()), jnum(s.p0), jnum(s.tau_amp), s.size(), jnum(a.cycles_run),
        a.il.reached ? "true" : "false", jnum(a.il.n_il), jnum(a.il.time), jstr(a.il.criterion),
        a.instability.found ? "true" : "false", jstr(instability_text(a.instability.kind)), jnum(a.instability.cycle),
        jnum(a.instability.tau_peak_ratio), peaks);
    return;
  }
  fmt::print("{}: sample {}, CSR = {:.4g} (tau_amp {:.6g} Pa, p0 {:.6g} Pa), {} rows\n", source, s.sample, s.csr(),
             s.tau_amp, s.p0, s.size());
  fmt::print("  cycles run: {:.4f}\n", a.cycles_run);
  if (a.il.reached)
    fmt::print("  initial liquefaction: N_IL = {:.4f} (by {}, t = {:.6g} s, row {})\n", a.il.n_il, a.il.criterion,
               a.il.time, a.il.row);
  else
    fmt::print("  initial liquefaction: not reached\n");
  if (a.instability.found)
    fmt::print("  cyclic instability: yes, in the half-cycle starting at N = {:.4f} ({}; peak tau = {:.3f} tau_amp)\n",
               a.instability.cycle, instability_text(a.instability.kind), a.instability.tau_peak_ratio);
  else
    fmt::print("  cyclic instability: none{}\n", s.tau_amp > 0 ? "" : " (tau_amp not set: not checked)");
  fmt::print("  peak gamma per cycle:\n    cycle      gamma_max      gamma_min\n");
  for (const auto& p : a.peaks) fmt::print("    {:5d} {:14.6g} {:14.6g}\n", p.cycle, p.gamma_max, p.gamma_min);
}

void analyze(const AnalyzeArgs& args) {
  std::string path = args.path;
  if (fs::is_directory(path)) {
    // A shear test's folder (series.h5), else a sample folder (sample.h5, then prepared.h5).
    std::string found;
    for (const char* name : {"series.h5", "sample.h5", "prepared.h5"})
      if (found.empty() && fs::is_regular_file(fs::path(path) / name)) found = (fs::path(path) / name).string();
    if (found.empty()) throw Error("analyze: folder '" + args.path + "' holds no series.h5, sample.h5 or prepared.h5");
    path = found;
  }
  if (!fs::exists(path)) throw Error("analyze: '" + path + "' does not exist");
  const std::string kind = an::hdf5_file_kind(path);
  if (kind == kCheckpointKind) {
    System sys;
    CheckpointInfo info;
    read_checkpoint(path, sys, &info);
    // A shear test's checkpoint: its stress over the volume the test measures it in.
    double stress_volume = 0.0;
    if (const auto c = info.protocol.find("command");
        c != info.protocol.end() && c->second == "shear" && info.protocol.count("shear.volume"))
      stress_volume = protocols::get_double(info.protocol, "shear.volume");
    an::SampleSummary s = an::summarize_sample(sys, args.e_max, args.e_min, stress_volume);
    if (stress_volume > 0.0 && !args.json)
      fmt::print(
          "{}: a shear test's state; stress over its volume ({:.6g} m^3: between the glued layers, or the "
          "wall gap, as the test measured it)\n",
          path, stress_volume);
    s.sample = args.sample;
    s.protocol = args.protocol;
    s.mu_1 = args.mu_1;
    print_sample(s, args.json, path);
    if (!args.write.empty()) {
      an::write_sample_summary(args.write, s);
      if (!args.json) fmt::print("  wrote {}\n", args.write);
    }
  } else if (kind == an::kSeriesKind) {
    if (!args.write.empty()) throw Error("analyze: --write applies to checkpoints (it writes a sample summary)");
    const an::ShearSeries s = an::read_series(path);
    print_series(s, an::analyze_series(s, args.criteria), args.json, path);
  } else if (kind == "quicksand-sample-summary") {
    print_sample(an::read_sample_summary(path), args.json, path);
  } else {
    throw Error("analyze: '" + path + "' is neither a checkpoint, a shear series nor a sample summary" +
                (kind.empty() ? std::string(" (not HDF5, or no root attribute 'kind')") : " (kind '" + kind + "')"));
  }
}

// Runs f, turning exceptions into the front end's messages and exit codes.
template <class F>
void guarded(int& exit_code, F&& f) {
  try {
    f();
    exit_code = 0;
  } catch (const Error& e) {
    fmt::print(stderr, "quicksand: error: {}\n", e.what());
    exit_code = 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "quicksand: error: {}\n", e.what());
    exit_code = 3;
  }
}

}  // namespace

void add_analysis_commands(CLI::App& app, int& exit_code) {
  auto a = std::make_shared<AnalyzeArgs>();
  auto* an_cmd = app.add_subcommand(
      "analyze",
      "Measures of a checkpoint (e, D_r, z_m, a_c, p, q, stress) or of a shear series (N_IL, cycles, "
      "instability); see docs/analysis.md");
  an_cmd
      ->add_option("path", a->path,
                   "Checkpoint .h5, series.h5, sample.h5, or a folder holding one (a test's series.h5 first)")
      ->required();
  an_cmd->add_option("--e-max", a->e_max, "e_max of the relative density")->capture_default_str();
  an_cmd->add_option("--e-min", a->e_min, "e_min of the relative density")->capture_default_str();
  an_cmd->add_option("--ru-threshold", a->criteria.ru_threshold, "Initial liquefaction at r_u >= this")
      ->capture_default_str();
  an_cmd->add_option("--p-threshold", a->criteria.p_threshold, "... or at p < this (Pa)")->capture_default_str();
  an_cmd->add_flag("--json", a->json, "Print one JSON object instead of text");
  an_cmd->add_option("--write", a->write, "Checkpoints: write the sample summary (sample.h5) to this file");
  an_cmd->add_option("--sample", a->sample, "Sample name stored by --write (e.g. PA-D)");
  an_cmd->add_option("--protocol", a->protocol, "Preparation protocol stored by --write (PA, PB, PC)");
  an_cmd->add_option("--mu1", a->mu_1, "Preparation friction mu_1 stored by --write");
  an_cmd->callback([a, &exit_code] { guarded(exit_code, [&] { analyze(*a); }); });

  auto f = std::make_shared<FiguresArgs>();
  auto* fig = app.add_subcommand("figures",
                                 "Figures 4-7 and Table 2 of a campaign folder (DIR/<sample>/sample.h5, "
                                 "DIR/<sample>/<case>/series.h5); runs figures.py (--script)");
  fig->add_option("campaign", f->opt.campaign, "Campaign folder")->required();
  fig->add_option("--out", f->opt.out, "Output folder (default: the campaign folder)");
  fig->add_option("--python", f->opt.python, "Python 3 with matplotlib and h5py")->capture_default_str();
  fig->add_option("--script", f->opt.script,
                  "Figure script (default: PREFIX/share/quicksand/figures.py beside an installed PREFIX/bin/quicksand, "
                  "else the source tree's analysis/figures.py)");
  fig->add_option("--ru-threshold", f->opt.analysis.criteria.ru_threshold, "Initial liquefaction at r_u >= this")
      ->capture_default_str();
  fig->add_option("--p-threshold", f->opt.analysis.criteria.p_threshold, "... or at p < this (Pa)")
      ->capture_default_str();
  fig->add_flag("--quiet,-q", f->opt.quiet, "Print nothing but errors");
  fig->callback([f, &exit_code] { guarded(exit_code, [&] { an::make_figures(f->opt); }); });
}

}  // namespace qs
