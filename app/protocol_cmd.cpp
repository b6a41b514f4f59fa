#include "protocol_cmd.hpp"

#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>
#include <sstream>
#include <fmt/format.h>
#include <omp.h>
#include <sys/wait.h>
#include <unistd.h>

#include "checkpoint/config.hpp"
#include "checkpoint/dump.hpp"
#include "checkpoint/results.hpp"
#include "measures/measures.hpp"
#include "app/case.hpp"
#include "app/checkpoint_cmd.hpp"
#include "app/console.hpp"
#include "app/output_folder.hpp"
#include "app/spawn.hpp"
#include "state/error.hpp"
#include "protocols/measure.hpp"
#include "protocols/preparation.hpp"
#include "protocols/runner.hpp"
#include "protocols/sample.hpp"
#include "protocols/shear.hpp"
#include "qs_revision.hpp"  // QS_GIT_REVISION, generated at build time

namespace qs {

namespace fs = std::filesystem;
using namespace protocols;

namespace {

// SIGTERM (a batch system's time limit, `kill`) and SIGINT (Ctrl-C) while a protocol
// runs: the run writes checkpoint.h5 at its next control point and exits with 128 +
// the signal, so `quicksand resume` continues it exactly. Repeated signals change
// nothing (a campaign passes on the signal its cases also got from the terminal or the
// batch system); kill -9 ends a run at once, and resume continues from the last
// checkpoint.
void on_stop_signal(int sig) { protocols::request_stop(sig); }

std::string engine_version() { return std::string(QS_VERSION) + " (rev " + QS_GIT_REVISION + ")"; }

void set_threads(int threads, const CaseConfig& c) {
  const int n = threads > 0 ? threads : c.engine.threads;
  if (n > 0) omp_set_num_threads(n);
}

}  // namespace

void add_progress_options(CLI::App* cmd) {
  cmd->add_flag_function(
      "--progress", [](std::int64_t) {},
      "Accepted for old scripts: progress lines always go to the log, and to stdout "
                              "when it is a file or a pipe");
  cmd->add_option_function<double>(
         "--progress-every", [](double sec) { console::set_line_seconds(sec); },
         "Seconds between progress lines in log.txt and a redirected stdout (default 60; a terminal's line is "
         "rewritten every second)")
      ->check(CLI::Range(0.1, 1e6));
}

namespace {

std::string kpa(double pa) { return fmt::format("{:.2f}", pa / 1e3); }

// "sigma_x 76.60 / 75 kPa, sigma_y ..., sigma_z ...": the axis stresses against their
// targets (a target of 0, stage 1's, is left out).
std::string against_targets(const std::array<double, 3>& stress, const std::array<double, 3>& target) {
  std::string out;
  const char* name[] = {"sigma_x", "sigma_y", "sigma_z"};
  for (std::size_t k = 0; k < 3; ++k) {
    out += fmt::format("{}{} {}", k ? ", " : "", name[k], kpa(stress[k]));
    if (target[k] != 0) out += fmt::format(" / {:.4g}", target[k] / 1e3);
    out += " kPa";
  }
  return out;
}

// Progress lines: labelled stresses against their targets, the criteria the stage waits
// for, and an ETA where the run's length is bounded.
std::function<void(const Progress&)> progress_printer(bool shear) {
  struct Start {
    bool set = false;
    double fraction = 0;
    std::chrono::steady_clock::time_point t;
  };
  auto start = std::make_shared<Start>();
  return [shear, start](const Progress& p) {
    std::string s = fmt::format("{} | step {} | t {:.4g} s | ", p.stage, p.step, p.time);
    if (shear) {
      s += fmt::format("p {} kPa | tau {} kPa | gamma {:.3e} | r_u {:.3f}", kpa(p.stress[0]), kpa(p.stress[1]),
                       p.stress[2], p.extra);
    } else {
      s += against_targets(p.stress, p.target);
    }
    s += fmt::format(" | {} | {:.0f} steps/s", p.note, p.steps_per_second);
    const auto now = std::chrono::steady_clock::now();
    if (p.fraction >= 0) {
      if (!start->set) *start = {true, p.fraction, now};
      const double df = p.fraction - start->fraction;
      if (df > 0 && p.fraction < 1)
        s += fmt::format(" | ETA <= {} ({})",
                         console::duration((1 - p.fraction) / df *
                                           std::chrono::duration<double>(now - start->t).count()),
                         p.eta_basis);
    }
    console::progress(s);
  };
}

// Trajectory frames at the protocol's control points ([output] dump_every), and one of
// the final state.
std::shared_ptr<DumpSeries> attach_dumps(RunControl& rc, const CaseConfig& c, const std::string& dir, bool fresh,
                                         const System& s) {
  auto d = std::make_shared<DumpSeries>(dir, DumpSettings{c.dump_every, c.dump_contacts}, fresh, s.step);
  if (d->enabled()) rc.after_control = [d](const System& sys) { d->maybe_write(sys); };
  return d;
}

// Calls `hook` after whatever the run already does at a control point (the dumps).
void chain_control_hook(RunControl& rc, const ControlHook& hook) {
  if (!hook) return;
  rc.after_control = [first = rc.after_control, hook](const System& sys) {
    if (first) first(sys);
    hook(sys);
  };
}

void final_dump(DumpSeries& d, const System& s) {
  if (d.enabled()) d.write(s);
}

void warn_deprecations(const CaseConfig& c) {
  for (const std::string& d : c.deprecations) console::warn("WARNING: " + d);
}

// One line per finished preparation stage.
void print_stage(const StageReport& r) {
  const std::string st = against_targets(r.stress, r.target);
  console::print("done: {}: {} steps, {:.6g} s simulated, {} wall{}; {}; e = {:.4f}, z = {:.3f}, z_m = {:.3f}\n",
                 r.stage, r.steps, r.simulated, console::duration(r.wall), r.resumed ? " since the resume" : "", st,
                 r.void_ratio, r.z, r.z_m);
}

RunControl run_control(const CaseConfig& c, const std::string& dir, bool shear) {
  RunControl rc;
  rc.directory = dir;
  rc.checkpoint_interval = c.shear.checkpoint_interval;
  rc.checkpoint_minutes = c.shear.checkpoint_minutes;
  rc.progress = progress_printer(shear);
  rc.progress_seconds = console::tick_seconds();
  if (!shear) rc.stage_done = print_stage;
  rc.engine_version = engine_version();
  return rc;
}

void report_prepared(const System& s, const std::string& path) {
  const auto st = axis_stresses(s);
  console::print(
      "prepared: {} (step {}, t = {:.6g} s): sigma_xx {:.2f}, sigma_yy {:.2f}, sigma_zz {:.2f} kPa, e = {:.4f}, "
      "{} contacts\n",
      path, s.step, s.time, st[0] / 1e3, st[1] / 1e3, st[2] / 1e3, analysis::void_ratio(s), s.contact_count());
}

int finish_shear(const Shear& sh, const System& s, const std::string& dir) {
  {
    console::print(
        "shear: {} after {} steps (t = {:.6g} s); p0 = {:.2f} kPa, tau_amp = {:.2f} kPa; {} quarter cycles; "
        "initial liquefaction {}{}\n",
        sh.stop_reason(), s.step, s.time, sh.p0() / 1e3, sh.tau_amp() / 1e3,
        sh.rows().empty() ? 0 : sh.rows().back().quarters,
        sh.liquefied() ? fmt::format("at step {}", sh.liquefaction_step()) : std::string("not reached"),
        sh.limit_reversals()
            ? fmt::format("; {} reversals at the strain limit (cyclic instability)", sh.limit_reversals())
            : "");
    console::print("outputs: {}/series.h5 (and series.csv), {}/shear_end.h5\n", dir, dir);
  }
  return 0;
}

// Why a prepare folder that holds results is refused: the case of the sample there
// against the requested one ("" when there is no checkpoint to compare).
std::string earlier_sample(const std::string& dir, const CaseConfig& c) {
  for (const char* name : {"prepared.h5", "checkpoint.h5"}) {
    const std::string path = (fs::path(dir) / name).string();
    if (!fs::exists(path)) continue;
    CheckpointInfo info;
    System s;
    try {
      read_checkpoint(path, s, &info);
    } catch (const Error&) {
      return std::string(name) + " there does not read as a checkpoint";
    }
    const auto diff = config_differences(info.scene_text, c.text, {"output"});
    if (diff.empty()) return std::string(name) + " there comes from this same case";
    std::string list;
    for (std::size_t k = 0; k < diff.size() && k < 6; ++k) list += (k ? "; " : "") + diff[k];
    if (diff.size() > 6) list += fmt::format("; and {} more", diff.size() - 6);
    return std::string(name) + " there comes from a different case: " + list;
  }
  return "";
}

}  // namespace

int run_prepare(CaseConfig c, const std::string& out, int threads, bool dry_run, bool overwrite,
                const ControlHook& on_control) {
  set_threads(threads, c);
  if (!out.empty()) c.output = out;
  Preparation prep(c);
  const Gradation g = case_gradation(c.sample);
  std::optional<FolderLock> lock;
  if (!dry_run) {
    fs::create_directories(c.output);
    lock.emplace(c.output);
    console::open_log(c.output);
    warn_deprecations(c);
    claim_folder(c.output, overwrite, earlier_sample(c.output, c));
    std::FILE* f = std::fopen((fs::path(c.output) / "gradation.txt").c_str(), "w");
    if (f) {
      fmt::print(f, "{}", g.describe());
      std::fclose(f);
    }
  }
  console::print("{}: {} {} particles, protocol {}{}, output {}\n{}", c.source, c.name, c.sample.count,
               c.preparation.protocol, c.preset == "reference" ? "" : ", preset " + c.preset,
               dry_run ? "(dry run)" : c.output, g.describe());
  System s = prep.initial_state();
  if (dry_run) {
    warn_deprecations(c);
    s.setup();  // validates the state and the time step
    const auto e = s.estimate_time_step();
    fmt::print("{}: valid; dt = {:.4g} s = {:.3f} of the smaller of Rayleigh {:.4g} s and Hertz {:.4g} s; {} stages\n",
               c.source, s.settings.dt, s.settings.dt / std::min(e.rayleigh, e.hertz), e.rayleigh, e.hertz,
               prep.stage_count());
    for (int k = 1; k <= prep.stage_count(); ++k) fmt::print("  {}\n", prep.stage_description(k));
    return 0;
  }
  auto rc = run_control(c, c.output, false);
  const auto dumps = attach_dumps(rc, c, c.output, true, s);
  chain_control_hook(rc, on_control);
  const StopSignals graceful(on_stop_signal);
  const std::string path = prep.run(s, rc);
  final_dump(*dumps, s);
  console::end_progress();
  write_sample_measures(s, c, c.output);
  report_prepared(s, path);
  console::print("outputs: {}/prepared.h5 (the sample), {}_stage<k>.h5 (every stage), sample.h5 (its measures)\n",
               c.output, (fs::path(c.output) / c.preparation.protocol).string());
  return 0;
}

namespace {

// Reads a prepared sample and refuses anything else.
System read_prepared(const std::string& path, CheckpointInfo& info) {
  System s;
  read_checkpoint(path, s, &info);
  auto it = info.protocol.find("command");
  const std::string cmd = it == info.protocol.end() ? "" : it->second;
  auto st = info.protocol.find("status");
  if (cmd != "prepare" || st == info.protocol.end() || st->second != "done")
    throw Error("checkpoint '" + path + "' is not a prepared sample (stage '" + info.stage + "'" +
                (cmd.empty() ? "" : ", command '" + cmd + "'") +
                "); use the prepared.h5 that `quicksand prepare` writes");
  return s;
}

}  // namespace

int run_shear(CaseConfig c, const std::string& from, const std::string& out, int threads, bool overwrite,
              const ControlHook& on_control) {
  set_threads(threads, c);
  CheckpointInfo info;
  System s = read_prepared(from, info);
  // The sample must come from this case: everything but the shear test and the
  // outputs (which differ by design between the tests of a sweep) must match.
  CheckpointExpectation want;
  want.command = "prepare";
  want.check_scene = true;
  want.scene_text = c.text;
  want.allowed_overrides = kShearOverrides;
  expect_checkpoint(from, info, want);
  const std::string dir = out.empty() ? (fs::path(c.output) / fmt::format("csr-{:g}", c.shear.csr)).string() : out;
  {  // --overwrite would move the sample itself aside
    std::error_code ec;
    const fs::path f = fs::weakly_canonical(from, ec).parent_path(), d = fs::weakly_canonical(dir, ec);
    if (f == d)
      throw Error("--out '" + dir + "' is the folder of the sample '" + from +
                  "': a shear test goes into a folder of its own (the default is <sample folder>/csr-<CSR>)");
  }
  fs::create_directories(dir);
  const FolderLock lock(dir);
  console::open_log(dir);
  warn_deprecations(c);
  claim_folder(dir, overwrite);
  Shear sh(c);
  sh.begin(s, c.preparation.p0);
  auto rc = run_control(c, dir, true);
  rc.parent_hash = checkpoint_hash(from);
  const auto dumps = attach_dumps(rc, c, dir, true, s);
  chain_control_hook(rc, on_control);
  console::print(
        "shear: CSR {} from {} into {}; h = {:.6g} m, p0 = {:.2f} kPa ({}), p at the start {:.2f} kPa (stress "
        "volume: {})\n",
        c.shear.csr, from, dir, sh.height(), sh.p0() / 1e3, c.shear.p0_source, sh.p_start() / 1e3,
        c.shear.stress_volume == "wall_gap" ? "the wall gap" : "between the glued layers");
  const StopSignals graceful(on_stop_signal);
  sh.run(s, rc);
  final_dump(*dumps, s);
  console::end_progress();
  return finish_shear(sh, s, dir);
}

namespace {

std::vector<double> parse_csr_list(const std::string& s) {
  std::vector<double> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !(v > 0 && v <= 2))
      throw Error("--csr: '" + item + "' is not a cyclic stress ratio in (0, 2]");
    out.push_back(v);
  }
  if (out.empty()) throw Error("--csr: no values");
  return out;
}

int run_sweep(const std::string& case_path, const std::string& from, const std::vector<double>& csrs,
              const std::string& out, int jobs, int threads, bool overwrite) {
  const CaseConfig c = load_case(case_path);
  CheckpointInfo info;
  (void)read_prepared(from, info);  // refuse a bad checkpoint before starting anything
  const std::string root = out.empty() ? c.output : out;
  fs::create_directories(root);
  console::open_log(root);
  const std::string self = self_executable();
  if (jobs <= 0) jobs = usable_cores();
  const int per = threads > 0 ? threads : 1;
  struct Job {
    double csr;
    std::string dir;
    pid_t pid = -1;
    int status = -1;
  };
  std::vector<Job> all;
  for (double x : csrs) all.push_back({x, (fs::path(root) / fmt::format("csr-{:g}", x)).string()});
  std::size_t next = 0, running = 0;
  auto start = [&](Job& j) {
    fs::create_directories(j.dir);
    std::vector<std::string> args{
        self,    "shear", case_path,   "--from",           from, "--csr", fmt::format("{:.17g}", j.csr),
        "--out", j.dir,   "--threads", std::to_string(per)};
    if (overwrite) args.push_back("--overwrite");
    j.pid = spawn_logged(args, (fs::path(j.dir) / "log.txt").string(), false);
    console::print("sweep: started CSR {} (pid {}) -> {}\n", j.csr, j.pid, j.dir);
    ++running;
  };
  while (next < all.size() || running > 0) {
    while (running < static_cast<std::size_t>(jobs) && next < all.size()) start(all[next++]);
    int status = 0;
    const pid_t pid = ::wait(&status);
    if (pid < 0) break;
    for (auto& j : all)
      if (j.pid == pid) {
        j.status = exit_status(status);
        --running;
        console::print("sweep: CSR {} {} (log {}/log.txt)\n", j.csr,
                     j.status == 0 ? "finished" : fmt::format("FAILED with status {}", j.status), j.dir);
      }
  }
  int failed = 0;
  for (const auto& j : all) failed += j.status != 0;
  console::print("sweep: {} of {} cases finished, {} failed; outputs under {}\n", all.size() - failed, all.size(), failed,
               root);
  return failed ? 1 : 0;
}

}  // namespace

int check_case(const std::string& path) { return run_prepare(load_case(path), "", 0, true, false); }

// The prepared sample's measures, <dir>/sample.h5, for `figures` and Table 2.
void write_sample_measures(const System& s, const CaseConfig& c, const std::string& dir) {
  analysis::SampleSummary sum = analysis::summarize_sample(s);
  sum.sample = c.name;
  sum.protocol = c.preparation.protocol;
  sum.mu_1 = c.preparation.mu_1;
  analysis::write_sample_summary((fs::path(dir) / "sample.h5").string(), sum);
}

int resume_prepare(const std::string& dir, const CheckpointInfo& info, int threads) {
  CaseConfig c = parse_case(info.scene_text, "the case stored in " + dir + "/checkpoint.h5");
  set_threads(threads, c);
  c.output = dir;
  Preparation prep(c);
  prep.load_state(info.protocol);
  System s;
  read_checkpoint((fs::path(dir) / "checkpoint.h5").string(), s);
  if (prep.finished()) {
    // A run killed between prepared.h5 and sample.h5 leaves the measures to write.
    if (!fs::exists(fs::path(dir) / "sample.h5")) write_sample_measures(s, c, dir);
    console::print("{}: the preparation has already finished\n", dir);
    return 0;
  }
  auto rc = run_control(c, dir, false);
  rc.parent_hash = info.parent_hash;
  rc.cpu_before = protocols::resume_cpu_account(dir);
  const auto dumps = attach_dumps(rc, c, dir, false, s);
  const StopSignals graceful(on_stop_signal);
  const std::string path = prep.run(s, rc);
  final_dump(*dumps, s);
  console::end_progress();
  write_sample_measures(s, c, dir);
  report_prepared(s, path);
  return 0;
}

int resume_shear(const std::string& dir, const CheckpointInfo& info, int threads) {
  CaseConfig c = parse_case(info.scene_text, "the case stored in " + dir + "/checkpoint.h5");
  set_threads(threads, c);
  c.shear.csr = protocols::get_double(info.protocol, "shear.csr");
  // The test's own stop rule (the command line may have overridden the case's); older
  // checkpoints did not store it and ran the case's.
  if (info.protocol.count("shear.cycles_after_liquefaction"))
    c.shear.cycles_after_liquefaction = protocols::get_double(info.protocol, "shear.cycles_after_liquefaction");
  Shear sh(c);
  sh.load_state(info.protocol);
  System s;
  read_checkpoint((fs::path(dir) / "checkpoint.h5").string(), s);
  sh.load_rows(dir, s.step);
  if (!sh.stop_reason().empty()) {
    console::print("{}: the shear test has already finished ({})\n", dir, sh.stop_reason());
    return 0;
  }
  auto rc = run_control(c, dir, true);
  rc.parent_hash = info.parent_hash;
  rc.cpu_before = protocols::resume_cpu_account(dir);
  const auto dumps = attach_dumps(rc, c, dir, false, s);
  const StopSignals graceful(on_stop_signal);
  sh.run(s, rc);
  final_dump(*dumps, s);
  console::end_progress();
  return finish_shear(sh, s, dir);
}

void add_protocol_commands(CLI::App& app, int& exit_code) {
  register_resume_handler("prepare", [](const std::string& dir, const CheckpointInfo& info, int threads) {
    return resume_prepare(dir, info, threads);
  });
  register_resume_handler("shear", [](const std::string& dir, const CheckpointInfo& info, int threads) {
    return resume_shear(dir, info, threads);
  });
  struct Opts {
    std::string case_path, from, out, csr_list, dir;
    double csr = 0, cycles_after = -1;
    int threads = 0, jobs = 0;
    bool quiet = false, dry_run = false, overwrite = false;
  };
  const std::string overwrite_help =
      "Replace the results of an earlier run in the output folder: they are moved into <out>/replaced-<k>/ "
      "(nothing is deleted). Without it such a folder is refused";
  auto o = std::make_shared<Opts>();
  auto* prep = app.add_subcommand("prepare",
                                  "Prepare a sample by the case's protocol (PA, PB or PC), writing a checkpoint "
                                  "after every stage, prepared.h5 at the end and checkpoint.h5 for `resume`");
  prep->add_option("case", o->case_path, "Case file (TOML; see docs/user-guide.md)")
      ->required()
      ->check(CLI::ExistingFile);
  prep->add_option("--out", o->out, "Output directory (default: [output] directory, or out/<case name>)");
  prep->add_option("--threads,-t", o->threads,
                   "OpenMP threads (default: [engine] threads, else OMP_NUM_THREADS or all cores); "
                   "bitwise the same results for any count")
      ->check(CLI::PositiveNumber);
  prep->add_flag("--quiet,-q", o->quiet, "Print nothing but errors");
  add_progress_options(prep);
  prep->add_flag("--overwrite", o->overwrite, overwrite_help);
  prep->add_flag("--dry-run", o->dry_run,
                 "Validate the case, build the initial sample and check the time step; run nothing");
  prep->callback([o, &exit_code] {
    console::set_quiet(o->quiet);
    exit_code = run_prepare(load_case(o->case_path), o->out, o->threads, o->dry_run, o->overwrite);
  });

  auto* sh = app.add_subcommand("shear", "Constant-volume cyclic simple shear at one CSR from a prepared sample");
  sh->add_option("case", o->case_path, "Case file (its [shear] table; the sample must come from the same case)")
      ->required()
      ->check(CLI::ExistingFile);
  sh->add_option("--from", o->from, "Prepared checkpoint (prepared.h5 of `quicksand prepare`)")
      ->required()
      ->check(CLI::ExistingFile);
  sh->add_option("--csr", o->csr, "Cyclic stress ratio tau_amp / p0 (overrides [shear] csr)")
      ->check(CLI::Range(1e-9, 2.0));
  sh->add_option("--cycles-after-liquefaction", o->cycles_after,
                 "Cycles to run on after initial liquefaction (overrides [shear] cycles_after_liquefaction; "
                 "stored in the checkpoints, so `resume` keeps it)")
      ->check(CLI::Range(0.0, 1e6));
  sh->add_option("--out", o->out, "Output directory (default: <[output] directory>/csr-<CSR>)");
  sh->add_option("--threads,-t", o->threads, "OpenMP threads")->check(CLI::PositiveNumber);
  sh->add_flag("--quiet,-q", o->quiet, "Print nothing but errors");
  sh->add_flag("--overwrite", o->overwrite, overwrite_help);
  add_progress_options(sh);
  sh->callback([o, &exit_code] {
    CaseConfig c = load_case(o->case_path);
    if (o->csr > 0) c.shear.csr = o->csr;
    if (o->cycles_after >= 0) c.shear.cycles_after_liquefaction = o->cycles_after;
    console::set_quiet(o->quiet);
    exit_code = run_shear(c, o->from, o->out, o->threads, o->overwrite);
  });

  auto* sw = app.add_subcommand("sweep",
                                "Cyclic shear tests at several CSRs from one prepared sample, run concurrently "
                                "as separate processes (a failed case does not stop the others)");
  sw->add_option("case", o->case_path, "Case file")->required()->check(CLI::ExistingFile);
  sw->add_option("--from", o->from, "Prepared checkpoint")->required()->check(CLI::ExistingFile);
  sw->add_option("--csr", o->csr_list, "Comma-separated CSRs, e.g. 0.1,0.15,0.2")->required();
  sw->add_option("--out", o->out, "Root directory; case i goes to <root>/csr-<CSR_i> (default: [output] directory)");
  sw->add_option("--jobs,-j", o->jobs, "Cases run at once (default: the number of cores)")->check(CLI::PositiveNumber);
  sw->add_option("--threads,-t", o->threads, "OpenMP threads per case (default 1)")->check(CLI::PositiveNumber);
  sw->add_flag("--quiet,-q", o->quiet, "Print nothing but errors");
  sw->add_flag("--overwrite", o->overwrite, "Pass --overwrite to every shear test (see `quicksand shear --help`)");
  sw->callback([o, &exit_code] {
    console::set_quiet(o->quiet);
    exit_code = run_sweep(o->case_path, o->from, parse_csr_list(o->csr_list), o->out, o->jobs, o->threads,
                          o->overwrite);
  });
}

}  // namespace qs
