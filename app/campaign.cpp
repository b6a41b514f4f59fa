// Campaigns: the scheduler (rank 0 hands out cases to local child processes and other
// ranks, records them in the manifest, reports) and the worker of the other ranks.
#include "app/campaign.hpp"
#include "protocols/runner.hpp"

#include <sys/file.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <algorithm>
#include <cmath>
#include <ctime>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>
#include <fmt/format.h>

#include "analysis/campaign.hpp"
#include "app/campaign_manifest.hpp"
#include "app/console.hpp"
#include "app/output_folder.hpp"
#include "app/campaign_transport.hpp"
#include "app/case.hpp"
#include "app/protocol_cmd.hpp"
#include "app/spawn.hpp"
#include "app/toml_reader.hpp"
#include "checkpoint/checkpoint.hpp"
#include "checkpoint/config.hpp"
#include "checkpoint/results.hpp"
#include "state/error.hpp"

namespace qs::campaign {

namespace fs = std::filesystem;

// Running cases: child processes on this machine; messages between ranks.
namespace {

enum Tag { kTask = 1, kDone = 2, kStop = 3, kSignal = 4 };

// A task: the case id and the arguments after the executable ("--threads N" is added
// by the rank that runs it, from its own cores).
std::string pack(const std::vector<std::string>& fields) {
  std::string o;
  for (const auto& f : fields) o += f + '\x1f';
  return o;
}
std::vector<std::string> unpack(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == '\x1f')
      out.push_back(cur), cur.clear();
    else
      cur += c;
  }
  return out;
}

// The cases this process runs as children.
class LocalSlots {
 public:
  LocalSlots(int capacity, int threads) : capacity_(capacity), threads_(threads), self_(self_executable()) {}
  int free() const { return capacity_ - static_cast<int>(running_.size()); }
  bool busy() const { return !running_.empty(); }
  // fields: id, log path, args...
  void launch(const std::vector<std::string>& fields) {
    std::vector<std::string> args = {self_};
    args.insert(args.end(), fields.begin() + 2, fields.end());
    args.push_back("--threads");
    args.push_back(std::to_string(threads_));
    {
      std::ofstream log(fields[1], std::ios::app);
      log << "# quicksand campaign " << console::now_utc() << " on " << console::host_name() << ":";
      for (const auto& a : args) log << " " << a;
      log << "\n";
    }
    const pid_t pid = spawn_logged(args, fields[1], true);
    running_[pid] = fields[0];
  }
  // Finished children: (id, exit status, CPU seconds of the child and its descendants).
  struct Reaped {
    std::string id;
    int status;
    double cpu_seconds;
  };
  std::vector<Reaped> reap() {
    std::vector<Reaped> out;
    for (auto it = running_.begin(); it != running_.end();) {
      int st = 0;
      struct rusage ru {};
      const pid_t r = ::wait4(it->first, &st, WNOHANG, &ru);
      if (r == it->first) {
        out.push_back({it->second, exit_status(st), protocols::rusage_cpu_seconds(ru)});
        it = running_.erase(it);
      } else {
        ++it;
      }
    }
    return out;
  }
  int threads() const { return threads_; }
  void signal_all(int sig) {
    for (const auto& [pid, id] : running_) ::kill(pid, sig);
  }

 private:
  int capacity_, threads_;
  std::string self_;
  std::map<pid_t, std::string> running_;
};

void nap() { std::this_thread::sleep_for(std::chrono::milliseconds(20)); }

// SIGTERM/SIGINT to a campaign: no new cases; the running ones are passed the signal
// (they write their checkpoint and exit), recorded as interrupted, and the campaign
// exits with 128 + the signal. The next run resumes them.
volatile std::sig_atomic_t g_signal = 0;
void on_signal(int sig) { g_signal = sig; }
// Exit statuses of a case stopped by a signal it could checkpoint on.
bool interrupted_status(int st) { return st == 128 + SIGTERM || st == 128 + SIGINT; }

// Ranks other than 0: run what rank 0 sends until it says stop.
int worker(Transport& t, int jobs, int threads) {
  LocalSlots slots(jobs, threads);
  const StopSignals catcher(on_signal);
  const std::string where = fmt::format("{} rank {}", console::host_name(), t.rank());
  bool stop = false;
  int forwarded = 0;
  while (!stop || slots.busy()) {
    bool idle = true;
    int from = 0, tag = 0;
    std::string msg;
    if (g_signal && g_signal != forwarded) slots.signal_all(forwarded = g_signal);
    while (t.receive(from, tag, msg)) {
      idle = false;
      if (tag == kStop)
        stop = true;
      else if (tag == kSignal)
        slots.signal_all(std::stoi(msg));
      else if (tag == kTask) {
        const auto f = unpack(msg);
        try {
          slots.launch(f);
        } catch (const std::exception& e) {
          t.send(0, kDone, pack({f[0], "127", where, e.what()}));
        }
      }
    }
    for (const auto& [id, st, cpu] : slots.reap()) {
      idle = false;
      t.send(0, kDone, pack({id, std::to_string(st), where, "", fmt::format("{}", cpu)}));
    }
    if (idle) nap();
  }
  return 0;
}

// Cases at once and threads per case on this machine.
std::pair<int, int> split_cores(int jobs, int threads, bool mpi) {
  const int cores = usable_cores();
  const int share = std::max(1, cores / (mpi ? local_ranks() : 1));
  if (jobs <= 0) jobs = mpi ? 1 : std::max(1, share / std::max(1, threads));
  if (threads <= 0) threads = std::max(1, share / jobs);
  return {jobs, threads};
}

// Rank 0 (or the only process): schedule, record, report.
class Scheduler {
 public:
  Scheduler(const Spec& spec, const Options& opt, Transport* t)
      : spec_(spec), opt_(opt), t_(t), ranks_(t ? t->size() : 1) {}

  int run() {
    std::optional<FolderLock> lock;
    if (!opt_.dry_run) {
      fs::create_directories(spec_.root);
      lock.emplace(spec_.root, ".campaign.lock", "another `quicksand campaign`");
      console::open_log(spec_.root);
    }
    cases_ = make_cases(spec_);
    for (std::size_t i = 0; i < cases_.size(); ++i) index_[cases_[i].id] = i;
    reconcile();
    check_folders();
    std::tie(jobs_, threads_) = split_cores(opt_.jobs > 0 ? opt_.jobs : spec_.jobs,
                                            opt_.threads > 0 ? opt_.threads : spec_.threads, t_ != nullptr);
    if (!opt_.quiet)
      console::print("campaign {}: {} sample(s), {} cases ({} done before) in {}; {} case(s) at once x {} thread(s){}\n",
                 spec_.name, spec_.samples.size(), cases_.size(), skipped_, spec_.root, jobs_, threads_,
                 ranks_ > 1 ? fmt::format(" on each of {} MPI ranks", ranks_) : "");
    if (opt_.dry_run) return dry_run();
    write_manifest(spec_, cases_);
    schedule();
    write_manifest(spec_, cases_);
    if (t_)
      for (int r = 1; r < ranks_; ++r) t_->send(r, kStop, "");
    return summarize();
  }

 private:
  // Statuses from the previous run's manifest and from what the case folders hold.
  void reconcile() {
    const auto old = read_manifest(spec_);
    for (const auto& [id, c] : old)
      if (!index_.count(id) && !opt_.quiet)
        console::print("campaign: note: {} is in the manifest but not in {} any more (its folder is left alone)\n", id,
                   spec_.file);
    std::map<std::string, const SampleSpec*> sample_of;
    for (const auto& x : spec_.samples) sample_of[x.name] = &x;
    for (auto& c : cases_) {
      if (auto it = old.find(c.id); it != old.end()) {
        c.status = it->second.status;
        c.attempts = it->second.attempts;
        c.cpu_seconds = it->second.cpu_seconds;
        c.error = it->second.error;
        c.started = it->second.started;
        c.ended = it->second.ended;
        c.host = it->second.host;
      }
      if (c.kind == Kind::Checkpoint) {
        if (!opt_.dry_run) adopt_checkpoint(c, *sample_of.at(c.sample));
        c.status = Status::Done;
        if (!opt_.dry_run) record_results(c);
        continue;
      }
      if (c.status == Status::Failed && opt_.retry_failed) c.status = Status::Pending, c.error.clear();
      if (c.status == Status::Failed) continue;
      const bool outputs = finished_outputs(c);
      if (c.status == Status::Done && !outputs) {
        if (!opt_.quiet) console::print("campaign: {} was done but its outputs are missing: running it again\n", c.id);
        c.status = Status::Pending;
      } else if (c.status != Status::Done) {
        // Done if it finished after the last manifest write (or the manifest is new).
        c.status = outputs ? Status::Done : Status::Pending;
      }
      if (c.status == Status::Done) {
        ++skipped_;
        if (!opt_.dry_run) record_results(c);
        if (c.ended.empty()) c.ended = console::now_utc();
      }
    }
  }

  // A folder must hold this case's run: a prepared sample of another case is refused.
  // Keys the preparation does not read (shear, output, threads) may have changed since.
  void check_folders() const {
    for (const auto& c : cases_) {
      if (c.kind != Kind::Prepare) continue;
      for (const char* f : {"prepared.h5", "checkpoint.h5"}) {
        const fs::path p = fs::path(c.dir) / f;
        if (c.status != Status::Failed && fs::exists(p)) {
          const auto diff = config_differences(stored_case_text(p.string()),
                                               cfg::read_text_file(c.case_file, "case file"), kShearOverrides);
          if (!diff.empty())
            throw Error("campaign: " + p.string() + " was made from another case than " + c.case_file + " (" +
                        diff.front() + (diff.size() > 1 ? fmt::format(", and {} more", diff.size() - 1) : "") +
                        "); move that folder away or give the sample another name");
        }
        if (fs::exists(fs::path(c.dir) / "prepared.h5")) break;
      }
    }
  }

  // A case with a checkpoint in its folder resumes from it.
  static bool resumes(const Case& c) { return fs::exists(fs::path(c.dir) / "checkpoint.h5"); }

  // The task of a case: its id, its log, and the quicksand arguments that run it.
  static std::vector<std::string> command(const Case& c) {
    const std::string log = (fs::path(c.dir) / "log.txt").string();
    // --progress: a line a minute in the case's log.txt, so a long case shows how far it is.
    if (resumes(c)) return {c.id, log, "resume", c.dir, "--progress"};
    // A fresh start: the campaign owns its case folders, so what an earlier failed
    // attempt left there is moved aside (--overwrite), not refused.
    if (c.kind == Kind::Prepare)
      return {c.id, log, "prepare", c.case_file, "--out", c.dir, "--progress", "--overwrite"};
    std::vector<std::string> f{c.id,     log,    "shear",      c.case_file,
                               "--from", c.from, "--csr",      fmt::format("{:.17g}", c.csr),
                               "--out",  c.dir,  "--progress", "--overwrite"};
    if (c.cycles_after >= 0) f.insert(f.end(), {"--cycles-after-liquefaction", fmt::format("{:.17g}", c.cycles_after)});
    return f;
  }

  int dry_run() const {
    for (const auto& c : cases_) {
      std::string what;
      if (c.status == Status::Pending) {
        const auto f = command(c);
        for (std::size_t k = 2; k < f.size(); ++k) what += " " + f[k];
        what = "would run: quicksand" + what;
      }
      console::print("  {:<28} {:<8} {}\n", c.id, status_name(c.status), what.empty() ? c.error : what);
    }
    return 0;
  }

  // Hands out cases and collects them until none is left to run, or a signal stops it.
  void schedule() {
    local_.emplace(jobs_, threads_);
    remote_free_.assign(static_cast<std::size_t>(ranks_), 0);
    for (int r = 1; r < ranks_; ++r) remote_free_[static_cast<std::size_t>(r)] = jobs_;
    here_ = t_ ? fmt::format("{} rank 0", console::host_name()) : console::host_name();
    // Free slots go first to the cases that resume from a checkpoint (work an interrupted
    // run left goes on before new work starts, so a CSR added to an earlier sample does
    // not keep a half-run test waiting), then to the others, each in file order. Looked up
    // once: a case this run starts ends done, interrupted or failed, never pending again.
    order_.clear();
    for (const bool resuming : {true, false})
      for (std::size_t k = 0; k < cases_.size(); ++k)
        if (resumes(cases_[k]) == resuming) order_.push_back(k);
    const StopSignals catcher(on_signal);
    for (;;) {
      bool event = forward_signal();
      event |= dispatch();
      for (const auto& [id, st, cpu] : local_->reap()) {
        event = true;
        finish(id, st, here_, "", cpu);
      }
      event |= receive();
      if (running_ == 0) {
        bool more = false;
        for (const auto& c : cases_) more |= c.status == Status::Pending;
        if (!more || forwarded_) break;
      }
      if (!event) nap();
    }
  }

  // A signal to the campaign goes to every running case (they write their checkpoint).
  bool forward_signal() {
    if (!g_signal || g_signal == forwarded_) return false;
    forwarded_ = g_signal;
    if (!opt_.quiet)
      console::print("campaign: signal {}: stopping; the running cases write their checkpoints\n", forwarded_);
    local_->signal_all(forwarded_);
    for (int r = 1; r < ranks_; ++r) t_->send(r, kSignal, std::to_string(forwarded_));
    return false;
  }

  // A free slot: 0 for this process, a rank, or -1 if none.
  int free_slot() const {
    if (local_->free() > 0) return 0;
    for (int r = 1; r < ranks_; ++r)
      if (remote_free_[static_cast<std::size_t>(r)] > 0) return r;
    return -1;
  }

  // Hands out every case whose sample is ready to free slots, in the order of order_.
  bool dispatch() {
    bool event = false;
    for (const std::size_t k : order_) {
      Case& c = cases_[k];
      if (forwarded_) break;
      if (c.status != Status::Pending) continue;
      if (c.depends >= 0) {
        const auto& d = cases_[static_cast<std::size_t>(c.depends)];
        if (d.status == Status::Failed || d.status == Status::Blocked) {
          c.status = Status::Blocked;
          c.error = "its sample " + d.id + " failed";
          event = true;
          continue;
        }
        if (d.status != Status::Done) continue;
      }
      const int target = free_slot();
      if (target < 0) break;
      fs::create_directories(c.dir);
      const auto f = command(c);
      c.status = Status::Running;
      c.started = console::now_utc();
      c.ended.clear();
      ++c.attempts;
      ++running_;
      event = true;
      if (!opt_.quiet)
        console::print("campaign: {} {} ({})\n", c.id, f[2] == "resume" ? "resumes from its checkpoint" : "started",
                   target == 0 ? here_ : fmt::format("rank {}", target));
      if (target == 0) {
        c.host = here_;
        try {
          local_->launch(f);
        } catch (const std::exception& e) {
          write_manifest(spec_, cases_);
          finish(c.id, 127, here_, e.what(), 0.0);
          continue;
        }
      } else {
        --remote_free_[static_cast<std::size_t>(target)];
        c.host = fmt::format("rank {}", target);
        t_->send(target, kTask, pack(f));
      }
      write_manifest(spec_, cases_);
    }
    return event;
  }

  // The other ranks' finished cases.
  bool receive() {
    if (!t_) return false;
    bool event = false;
    int from = 0, tag = 0;
    std::string msg;
    while (t_->receive(from, tag, msg)) {
      event = true;
      if (tag != kDone) continue;
      const auto f = unpack(msg);
      ++remote_free_[static_cast<std::size_t>(from)];
      finish(f.at(0), std::stoi(f.at(1)), f.at(2), f.at(3), f.size() > 4 ? std::stod(f.at(4)) : 0.0);
    }
    return event;
  }

  // Records a finished case process: done, interrupted or failed.
  void finish(const std::string& id, int status, const std::string& where, const std::string& why, double cpu_seconds) {
    Case& c = cases_[index_.at(id)];
    --running_;
    c.cpu_seconds += cpu_seconds;
    c.ended = console::now_utc();
    c.host = where;
    if (status == 0 && finished_outputs(c)) {
      try {
        record_results(c);
        c.status = Status::Done;
        c.error.clear();
      } catch (const std::exception& e) {
        c.status = Status::Failed;
        c.error = std::string("outputs unreadable: ") + e.what();
      }
    } else if (interrupted_status(status)) {
      c.status = Status::Interrupted;  // resumed by the next run
      c.error.clear();
    } else {
      c.status = Status::Failed;
      c.error = !why.empty() ? why : status == 0 ? "exited without its outputs" : log_error(c.dir, status);
    }
    if (!opt_.quiet) {
      if (c.status == Status::Done)
        console::print(
            "campaign: {} done{} ({})\n", c.id,
            c.kind == Kind::Shear ? (c.liquefied ? fmt::format(", N_IL = {:.4f}", c.n_il) : ", no liquefaction") : "",
            where);
      else if (c.status == Status::Interrupted)
        console::print("campaign: {} interrupted (the next run resumes it)\n", c.id);
      else
        console::print("campaign: {} FAILED: {} (log {}/log.txt)\n", c.id, c.error, c.dir);
    }
    write_manifest(spec_, cases_);
  }

  // The closing lines and the report; the exit code.
  int summarize() const {
    int done = 0, failed = 0, blocked = 0;
    for (const auto& c : cases_) {
      done += c.status == Status::Done;
      failed += c.status == Status::Failed;
      blocked += c.status == Status::Blocked;
    }
    if (forwarded_) {
      if (!opt_.quiet)
        console::print("campaign {}: stopped by signal {}; {} of {} cases done; run the same command to continue\n",
                   spec_.name, forwarded_, done, cases_.size());
      return 128 + forwarded_;
    }
    if (!opt_.quiet) {
      console::print("campaign {}: {} of {} cases done, {} failed, {} blocked by a failed sample; manifest {}\n",
                 spec_.name, done, cases_.size(), failed, blocked, manifest_path(spec_));
      for (const auto& c : cases_)
        if (c.status == Status::Failed) console::print("  failed: {}: {}\n", c.id, c.error);
      if (failed) console::print("  (`quicksand campaign {} --retry-failed` runs them again)\n", spec_.file);
    }
    return (failed + blocked > 0 ? 1 : 0) | report();
  }

  // Table 2 and the figures over the campaign's results (1 if that failed).
  int report() const {
    bool any_shear = false;
    for (const auto& c : cases_) any_shear |= c.kind == Kind::Shear && c.status == Status::Done;
    if (!spec_.report || opt_.no_report || !any_shear) return 0;
    analysis::FiguresOptions fo;
    fo.campaign = spec_.root;
    fo.out = (fs::path(spec_.root) / "report").string();
    fo.quiet = true;
    try {
      analysis::make_figures(fo);
      if (!opt_.quiet) console::print("report: {}/ (table2.md, table2.csv, fig4-fig7 PNGs, campaign_summary.h5)\n", fo.out);
    } catch (const std::exception& e) {
      console::error(fmt::format("quicksand: error: campaign report: {}", e.what()));
      return 1;
    }
    return 0;
  }

  const Spec& spec_;
  const Options& opt_;
  Transport* t_;
  const int ranks_;
  std::vector<Case> cases_;
  std::map<std::string, std::size_t> index_;
  std::vector<std::size_t> order_;  // dispatch order (schedule)
  int skipped_ = 0, jobs_ = 1, threads_ = 1;
  std::optional<LocalSlots> local_;
  std::vector<int> remote_free_;
  int running_ = 0, forwarded_ = 0;
  std::string here_;
};

int coordinate(const Spec& spec, const Options& opt, Transport* t) { return Scheduler(spec, opt, t).run(); }

}  // namespace

int run(const std::string& file, const Options& opt) {
  Spec spec = load_spec(file);
  if (!opt.out.empty()) spec.root = fs::absolute(opt.out).lexically_normal().string();
  int announced = 1;
  const bool mpi = launched_by_mpi(&announced);
  if (!mpi || opt.dry_run) return coordinate(spec, opt, nullptr);
  std::unique_ptr<Transport> t = start_mpi();
  if (t->size() == 1) return coordinate(spec, opt, nullptr);
  if (t->rank() != 0) {
    const auto [jobs, threads] =
        split_cores(opt.jobs > 0 ? opt.jobs : spec.jobs, opt.threads > 0 ? opt.threads : spec.threads, true);
    return worker(*t, jobs, threads);
  }
  try {
    return coordinate(spec, opt, t.get());
  } catch (const std::exception& e) {
    console::error(fmt::format("quicksand: error: {}", e.what()));
    t->abort(2);
  }
  return 2;
}

void add_commands(CLI::App& app, int& exit_code) {
  auto file = std::make_shared<std::string>();
  auto o = std::make_shared<Options>();
  auto* c = app.add_subcommand(
      "campaign",
      "Run a campaign file: prepare every sample once, then every shear case from its prepared checkpoint, with a "
      "manifest and the report (Table 2, Figs. 4-7); run it again to continue after an interruption. Under `mpirun -n "
      "K` the cases are spread over the K ranks (rank 0 keeps the manifest). See docs/user-guide.md, Campaigns");
  c->add_option("file", *file, "Campaign file (TOML)")->required()->check(CLI::ExistingFile);
  c->add_option("--out", o->out, "Output root (overrides [campaign] output)");
  c->add_option("--jobs,-j", o->jobs, "Cases at once on each machine/rank (default: cores / threads; 1 per MPI rank)")
      ->check(CLI::PositiveNumber);
  c->add_option("--threads,-t", o->threads,
                "OpenMP threads per case (default: cores / jobs); results are the same bits "
                "for any count")
      ->check(CLI::PositiveNumber);
  c->add_flag("--retry-failed", o->retry_failed, "Run failed cases again (from their checkpoint.h5 if they have one)");
  c->add_flag("--no-report", o->no_report, "Skip the report at the end");
  c->add_flag("--dry-run", o->dry_run, "Print the cases, their status and what would run; run nothing");
  c->add_flag("--quiet,-q", o->quiet, "Print nothing but errors");
  c->callback([file, o, &exit_code] { exit_code = run(*file, *o); });
}

}  // namespace qs::campaign
