#include "campaign.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "state/error.hpp"
#include "checkpoint/h5io.hpp"
#include "checkpoint/results.hpp"

extern char** environ;

namespace qs::analysis {

namespace fs = std::filesystem;

SeriesAnalysis analyze_series(const ShearSeries& s, const LiquefactionCriteria& c, double tau_tolerance) {
  s.check();
  SeriesAnalysis a;
  a.cycles = count_cycles(s.gamma, s.direction);
  a.il = initial_liquefaction(s.r_u, s.p, a.cycles, s.time, c);
  if (s.tau_amp > 0.0)
    a.instability = cyclic_instability(s.tau, s.direction, a.cycles, s.tau_amp,
                                       a.il.reached ? a.il.row : kNotLiquefied, tau_tolerance);
  a.peaks = cycle_peaks(s.gamma, a.cycles);
  a.cycles_run = a.cycles.empty() ? 0.0 : a.cycles.back();
  return a;
}

namespace {
std::vector<fs::path> subfolders(const fs::path& p) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(p))
    // replaced-<k>/: earlier results moved aside by --overwrite, not part of the campaign
    if (e.is_directory() && e.path().filename().string().rfind("replaced-", 0) != 0) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}
}  // namespace

Campaign analyze_campaign(const std::string& dir, const CampaignOptions& opt) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error("campaign '" + dir + "': not a folder");
  Campaign c;
  // A sample folder itself (it holds sample.h5) is a campaign of that one sample.
  fs::path here = fs::absolute(dir).lexically_normal();
  if (here.filename().empty()) here = here.parent_path();
  const bool one_sample = fs::is_regular_file(here / "sample.h5");
  c.folder = (one_sample ? here.parent_path() : here).string();
  c.options = opt;
  for (const fs::path& sdir : one_sample ? std::vector<fs::path>{here} : subfolders(dir)) {
    const fs::path sample_file = sdir / "sample.h5";
    std::vector<fs::path> case_dirs;
    for (const fs::path& cdir : subfolders(sdir))
      if (fs::is_regular_file(cdir / "series.h5")) case_dirs.push_back(cdir);
    if (!fs::is_regular_file(sample_file)) {
      if (!case_dirs.empty())
        throw Error("campaign '" + dir + "': sample folder '" + sdir.filename().string() +
                    "' holds shear tests but no sample.h5");
      continue;
    }
    CampaignSample cs;
    cs.folder = sdir.filename().string();
    cs.summary = read_sample_summary(sample_file.string());
    if (cs.summary.sample.empty()) cs.summary.sample = cs.folder;
    std::vector<double> n_il, csr;
    for (const fs::path& cdir : case_dirs) {
      CampaignCase cc;
      cc.name = cdir.filename().string();
      cc.series_path = (fs::path(cs.folder) / cc.name / "series.h5").string();
      const ShearSeries s = read_series((cdir / "series.h5").string());
      cc.csr = s.csr();
      cc.result = analyze_series(s, opt.criteria, opt.tau_tolerance);
      if (cc.result.il.reached && cc.result.il.n_il > 0.0 && cc.csr > 0.0) {
        n_il.push_back(cc.result.il.n_il);
        csr.push_back(cc.csr);
      }
      cs.cases.push_back(std::move(cc));
    }
    if (n_il.size() < 2) {
      cs.fit_note = std::to_string(n_il.size()) + " test(s) reached initial liquefaction; a fit needs 2";
    } else {
      try {
        cs.fit = fit_power_law(n_il, csr);
        cs.crr = cs.fit.crr(opt.n_ref);
        cs.se_log_crr = cs.fit.se_log_crr(opt.n_ref);
      } catch (const Error& e) {
        cs.fit_note = e.what();
      }
    }
    c.samples.push_back(std::move(cs));
  }
  std::map<std::string, std::vector<const CampaignSample*>> by_protocol;
  for (const auto& s : c.samples) by_protocol[s.summary.protocol].push_back(&s);
  for (const auto& [name, list] : by_protocol) {
    CampaignProtocol p;
    p.name = name;
    std::vector<double> dr, crr;
    for (const CampaignSample* s : list) {
      p.samples.push_back(s->summary.sample);
      const double d_r = table2_relative_density(s->summary);
      if (std::isfinite(s->crr) && std::isfinite(d_r)) {
        dr.push_back(d_r);
        crr.push_back(s->crr);
      }
    }
    if (dr.size() < 2) {
      p.fit_note = std::to_string(dr.size()) + " sample(s) with a CRR; a fit needs 2";
    } else {
      try {
        p.fit = fit_exponential(dr, crr);
      } catch (const Error& e) {
        p.fit_note = e.what();
      }
    }
    c.protocols.push_back(std::move(p));
  }
  return c;
}

void write_campaign_summary(const std::string& path, const Campaign& c) {
  h5::write_atomic(path, "campaign summary", [&](const h5::Node& root) {
    root.attr("kind", std::string("quicksand-campaign-summary"));
    root.attr("format_version", std::int64_t{1});
    root.attr("campaign", c.folder);
    root.attr("ru_threshold", c.options.criteria.ru_threshold);
    root.attr("p_threshold", c.options.criteria.p_threshold);
    root.attr("n_ref", c.options.n_ref);
    root.attr("tau_tolerance", c.options.tau_tolerance);
    const h5::Node samples = root.create_group("samples");
    for (const auto& s : c.samples) {
      const h5::Node g = samples.create_group(s.summary.sample);
      const SampleSummary& m = s.summary;
      g.attr("folder", s.folder);
      g.attr("protocol", m.protocol);
      g.attr("mu_1", m.mu_1);
      g.attr("e", m.e);
      g.attr("d_r", m.d_r);
      g.attr("e_core", m.e_core);
      g.attr("d_r_core", m.d_r_core);
      g.attr("z_m_core", m.z_m_core);
      g.attr("a_c_core", m.a_c_core);
      g.attr("z_m", m.z_m);
      g.attr("a_c", m.a_c);
      g.attr("p", m.p);
      g.attr("n_particles", m.n_particles);
      g.attr("fit_a", s.fit.a);
      g.attr("fit_b", s.fit.b);
      g.attr("fit_r2", s.fit.r2);
      g.attr("fit_n", static_cast<std::int64_t>(s.fit.n));
      g.attr("fit_se_b", s.fit.se_b);
      g.attr("crr", s.crr);
      g.attr("se_log_crr", s.se_log_crr);
      g.attr("fit_note", s.fit_note);
      const h5::Node cases = g.create_group("cases");
      for (const auto& cc : s.cases) {
        const h5::Node k = cases.create_group(cc.name);
        const SeriesAnalysis& a = cc.result;
        k.attr("series", cc.series_path);
        k.attr("csr", cc.csr);
        k.attr("reached", std::int64_t{a.il.reached ? 1 : 0});
        k.attr("n_il", a.il.n_il);
        k.attr("il_row", static_cast<std::int64_t>(a.il.reached ? a.il.row : a.cycles.size()));
        k.attr("il_time", a.il.time);
        k.attr("il_criterion", a.il.criterion);
        k.attr("cycles_run", a.cycles_run);
        k.attr("instability", std::int64_t{a.instability.found ? 1 : 0});
        k.attr("instability_kind",
               std::string(a.instability.kind == Instability::Kind::StrainReversal ? "strain_reversal"
                           : a.instability.kind == Instability::Kind::RunEnded     ? "run_ended"
                                                                                   : "none"));
        k.attr("instability_cycle", a.instability.cycle);
        k.attr("tau_peak_ratio", a.instability.tau_peak_ratio);
        k.write("cycle", a.cycles, {a.cycles.size()});
        std::vector<double> pc, pmax, pmin;
        for (const auto& p : a.peaks) {
          pc.push_back(p.cycle);
          pmax.push_back(p.gamma_max);
          pmin.push_back(p.gamma_min);
        }
        k.write("peak_cycle", pc, {pc.size()});
        k.write("peak_gamma_max", pmax, {pmax.size()});
        k.write("peak_gamma_min", pmin, {pmin.size()});
      }
    }
    const h5::Node prot = root.create_group("protocols");
    for (const auto& p : c.protocols) {
      const h5::Node g = prot.create_group(p.name.empty() ? "unknown" : p.name);
      g.attr("fit_c", p.fit.c);
      g.attr("fit_m", p.fit.m);
      g.attr("fit_r2", p.fit.r2);
      g.attr("fit_se_m", p.fit.se_m);
      g.attr("fit_n", static_cast<std::int64_t>(p.fit.n));
      g.attr("fit_note", p.fit_note);
      g.write_strings("samples", p.samples);
    }
  });
}

namespace {
// Runs argv[0] with arguments; returns the exit status (or -1 if it could not start).
// quiet: stdout and stderr go to /dev/null.
int run_process(const std::vector<std::string>& args, bool quiet) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  if (quiet) {
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  }
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return -1;
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}
}  // namespace

std::string default_figures_script() {
  // An installed binary (cmake --install): <prefix>/bin/quicksand and
  // <prefix>/share/quicksand/figures.py. A build tree: the source tree's copy.
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "quicksand" / "figures.py";
    if (fs::is_regular_file(installed, ec)) return installed.string();
  }
#ifdef QS_SOURCE_DIR
  return std::string(QS_SOURCE_DIR) + "/analysis/figures.py";
#else
  return "analysis/figures.py";
#endif
}

std::string figures_python_problem(const std::string& python) {
  if (::access(python.c_str(), X_OK) != 0)
    return "no Python interpreter at " + python + " (Debian: apt-get install python3)";
  const int rc = run_process({python, "-c", "import matplotlib, h5py, numpy"}, true);
  if (rc != 0)
    return python +
           " cannot import matplotlib, h5py and numpy (Debian: python3-matplotlib python3-h5py "
           "python3-numpy, or scripts/install-deps.sh)";
  return "";
}

void make_figures(const FiguresOptions& opt) {
  const std::string out = opt.out.empty() ? opt.campaign : opt.out;
  const std::string script = opt.script.empty() ? default_figures_script() : opt.script;
  if (!fs::is_regular_file(script)) throw Error("figures: script '" + script + "' not found");
  const std::string problem = figures_python_problem(opt.python);
  if (!problem.empty()) throw Error("figures: " + problem);
  const Campaign c = analyze_campaign(opt.campaign, opt.analysis);
  if (c.samples.empty()) throw Error("campaign '" + opt.campaign + "': no sample folder with a sample.h5");
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw Error("figures: cannot create output folder '" + out + "': " + ec.message());
  const std::string summary = (fs::path(out) / "campaign_summary.h5").string();
  write_campaign_summary(summary, c);
  std::vector<std::string> args{opt.python, script, summary, "--out", out};
  if (opt.quiet) args.push_back("--quiet");
  const int rc = run_process(args, false);
  if (rc != 0) throw Error("figures: " + script + " failed (exit status " + std::to_string(rc) + ") on " + summary);
}

}  // namespace qs::analysis
