#include "app/campaign.hpp"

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
#include <fmt/format.h>

#include "analysis/campaign.hpp"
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

// ---------------------------------------------------------------------------------
// The campaign file

namespace {

bool valid_folder_name(const std::string& s) {
  if (s.empty() || s == "." || s == ".." || s == "report") return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) return false;
  return true;
}

std::vector<double> csr_list(cfg::Reader& r, const std::string& k) {
  std::vector<double> out;
  const auto& x = r.raw(k);
  if (!x.is_array()) r.fail(k, "must be an array of cyclic stress ratios, e.g. [0.1, 0.15]");
  for (const auto& e : x.as_array()) {
    double v = 0;
    if (e.is_floating())
      v = e.as_floating();
    else if (e.is_integer())
      v = static_cast<double>(e.as_integer());
    else
      throw Error(cfg::where(e) + ": key '" + r.key(k) + "' must hold numbers");
    if (!(v > 0 && v <= 2))
      throw Error(cfg::where(e) + ": key '" + r.key(k) + "': CSR " + fmt::format("{}", v) + " is outside (0, 2]");
    for (double w : out)
      if (fmt::format("{:g}", w) == fmt::format("{:g}", v))
        throw Error(cfg::where(e) + ": key '" + r.key(k) + "': CSR " + fmt::format("{:g}", v) + " is listed twice");
    out.push_back(v);
  }
  return out;
}

std::string absolute_from(const fs::path& base, const std::string& p) {
  return fs::weakly_canonical(fs::path(p).is_absolute() ? fs::path(p) : base / p).string();
}

}  // namespace

Spec load_spec(const std::string& path) {
  if (!fs::is_regular_file(path)) throw Error("campaign file '" + path + "' does not exist");
  toml::value root;
  try {
    root = toml::parse(path);
  } catch (const std::exception& e) {
    throw Error("cannot parse " + path + ": " + e.what());
  }
  Spec s;
  s.file = fs::weakly_canonical(path).string();
  const fs::path base = fs::path(s.file).parent_path();
  s.name = fs::path(path).stem().string();
  cfg::Reader top(root, "");
  std::optional<std::vector<double>> default_csr;  // an empty list: samples are only prepared
  std::string output;
  if (auto r = top.table("campaign")) {
    s.name = r->string("name", s.name);
    output = r->string("output", "");
    const auto jobs = r->integer("jobs", 0), threads = r->integer("threads", 0);
    if (jobs < 0 || jobs > 4096) r->fail("jobs", "must be in [0, 4096] (0 = automatic)");
    if (threads < 0 || threads > 4096) r->fail("threads", "must be in [0, 4096] (0 = automatic)");
    s.jobs = static_cast<int>(jobs);
    s.threads = static_cast<int>(threads);
    s.report = r->boolean("report", true);
    if (r->has("csr")) default_csr = csr_list(*r, "csr");
    r->finish();
  }
  if (s.name.empty()) throw Error(path + ": [campaign] name is empty");
  s.root = absolute_from(base, output.empty() ? "out/" + s.name : output);
  std::set<std::string> names;
  for (auto& r : top.tables("sample")) {
    SampleSpec x;
    const bool has_case = r.has("case"), has_ck = r.has("checkpoint");
    if (!has_case && !has_ck)
      throw Error(r.context() + ": a sample needs 'case' (a case file to prepare) or 'checkpoint' (a prepared sample)");
    if (has_case) {
      x.case_file = absolute_from(base, r.string("case"));
      if (!fs::is_regular_file(x.case_file)) r.fail("case", "names '" + x.case_file + "', which does not exist");
    }
    if (has_ck) {
      x.checkpoint = absolute_from(base, r.string("checkpoint"));
      if (!fs::is_regular_file(x.checkpoint))
        r.fail("checkpoint", "names '" + x.checkpoint + "', which does not exist");
    }
    std::string default_name;
    if (has_case)
      default_name = load_case(x.case_file).name;
    else
      default_name = fs::path(x.checkpoint).parent_path().filename().string();
    x.name = r.string("name", default_name);
    if (!valid_folder_name(x.name))
      r.fail("name", "'" + x.name + "' is not a folder name (letters, digits, '-', '_', '.'; not 'report')");
    if (!names.insert(x.name).second) r.fail("name", "'" + x.name + "' names two samples");
    if (!r.has("csr") && !default_csr)
      throw Error(r.context() + ": sample '" + x.name +
                  "' has no 'csr' list and [campaign] has none (csr = [] "
                  "prepares the sample only)");
    x.csr = r.has("csr") ? csr_list(r, "csr") : *default_csr;
    if (r.has("past_liquefaction")) {
      x.past_liquefaction = csr_list(r, "past_liquefaction");
      for (double v : x.past_liquefaction)
        if (std::find(x.csr.begin(), x.csr.end(), v) == x.csr.end())
          r.fail("past_liquefaction", fmt::format("CSR {:g} is not in the sample's csr list", v));
    }
    x.past_liquefaction_cycles = r.number("past_liquefaction_cycles", x.past_liquefaction_cycles);
    if (!(x.past_liquefaction_cycles >= 0.0 && x.past_liquefaction_cycles <= 1e6))
      r.fail("past_liquefaction_cycles", "must be in [0, 1e6] cycles");
    r.finish();
    s.samples.push_back(std::move(x));
  }
  top.finish();
  if (s.samples.empty()) throw Error(path + ": no [[sample]] tables: a campaign needs at least one sample");
  return s;
}

// ---------------------------------------------------------------------------------
// Cases and the manifest

namespace {

enum class Kind { Prepare, Checkpoint, Shear };
const char* kind_name(Kind k) {
  return k == Kind::Prepare ? "prepare" : k == Kind::Checkpoint ? "checkpoint" : "shear";
}

struct Case {
  std::string id;  // "<sample>/prepare" or "<sample>/csr-<CSR>"
  std::string sample;
  Kind kind = Kind::Shear;
  double csr = 0;
  double cycles_after = -1;  // shear: cycles past initial liquefaction (-1: the case file's)
  std::string dir;           // absolute
  std::string rel;           // relative to the root
  std::string case_file, from;
  int depends = -1;  // the case that makes `from` (-1: none)
  // Manifest fields.
  std::string status = "pending";  // pending, running, done, failed, blocked
  std::string started, ended, host, error, checkpoint_hash, result_hash;
  int attempts = 0;
  double cpu_seconds = 0;  // user + system time of the case's processes, summed over its attempts
  bool liquefied = false;
  double n_il = std::nan(""), cycles = std::nan("");
};

std::string now_utc() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string toml_string(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\')
      o += '\\', o += c;
    else if (c == '\n')
      o += "\\n";
    else if (c == '\t')
      o += "\\t";
    else if (static_cast<unsigned char>(c) < 0x20)
      o += fmt::format("\\u{:04x}", static_cast<int>(c));
    else
      o += c;
  }
  return o + "\"";
}

std::string toml_number(double v) { return std::isfinite(v) ? fmt::format("{}", v) : "nan"; }

std::string manifest_path(const Spec& s) { return (fs::path(s.root) / "manifest.toml").string(); }

// Written atomically (tmp + rename) after every change, by rank 0 only.
void write_manifest(const Spec& s, const std::vector<Case>& cases) {
  std::ostringstream o;
  o << "# quicksand campaign manifest, rewritten after every change. Do not edit while the campaign runs.\n";
  o << "campaign = " << toml_string(s.name) << "\n";
  o << "file = " << toml_string(s.file) << "\n";
  o << "updated = " << toml_string(now_utc()) << "\n";
  for (const auto& c : cases) {
    o << "\n[[case]]\n";
    o << "id = " << toml_string(c.id) << "\n";
    o << "sample = " << toml_string(c.sample) << "\n";
    o << "kind = " << toml_string(kind_name(c.kind)) << "\n";
    if (c.kind == Kind::Shear) o << "csr = " << toml_number(c.csr) << "\n";
    if (c.cycles_after >= 0) o << "cycles_after_liquefaction = " << toml_number(c.cycles_after) << "\n";
    o << "status = " << toml_string(c.status) << "\n";
    o << "folder = " << toml_string(c.rel) << "\n";
    o << "checkpoint_hash = " << toml_string(c.checkpoint_hash) << "\n";
    if (c.kind == Kind::Shear) {
      o << "result_hash = " << toml_string(c.result_hash) << "\n";
      o << "liquefied = " << (c.liquefied ? "true" : "false") << "\n";
      o << "n_il = " << toml_number(c.n_il) << "\n";
      o << "cycles = " << toml_number(c.cycles) << "\n";
    }
    o << "attempts = " << c.attempts << "\n";
    o << "cpu_seconds = " << fmt::format("{:.3f}", c.cpu_seconds) << "\n";  // always a TOML float
    o << "started = " << toml_string(c.started) << "\n";
    o << "ended = " << toml_string(c.ended) << "\n";
    o << "host = " << toml_string(c.host) << "\n";
    o << "error = " << toml_string(c.error) << "\n";
  }
  const std::string path = manifest_path(s), tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::trunc);
    f << o.str();
    f.flush();
    if (!f) throw Error("cannot write " + tmp);
  }
  fs::rename(tmp, path);
}

// The previous run's records, by case id (empty without a manifest).
std::map<std::string, Case> read_manifest(const Spec& s) {
  std::map<std::string, Case> out;
  const std::string path = manifest_path(s);
  if (!fs::exists(path)) return out;
  toml::value root;
  try {
    root = toml::parse(path);
  } catch (const std::exception& e) {
    throw Error("cannot read the manifest " + path + " (delete it to rebuild it from the case folders): " + e.what());
  }
  if (!root.contains("case")) return out;
  for (const auto& t : toml::find<toml::array>(root, "case")) {
    Case c;
    c.id = toml::find_or<std::string>(t, "id", "");
    c.status = toml::find_or<std::string>(t, "status", "pending");
    c.attempts = static_cast<int>(toml::find_or<std::int64_t>(t, "attempts", 0));
    c.cpu_seconds = toml::find_or<double>(t, "cpu_seconds", 0.0);
    c.error = toml::find_or<std::string>(t, "error", "");
    c.started = toml::find_or<std::string>(t, "started", "");
    c.ended = toml::find_or<std::string>(t, "ended", "");
    c.host = toml::find_or<std::string>(t, "host", "");
    if (!c.id.empty()) out[c.id] = c;
  }
  return out;
}

std::vector<Case> make_cases(const Spec& s) {
  std::vector<Case> cases;
  for (const auto& x : s.samples) {
    Case p;
    p.sample = x.name;
    p.rel = x.name;
    p.dir = (fs::path(s.root) / x.name).string();
    p.case_file = x.case_file.empty() ? (fs::path(p.dir) / "case.toml").string() : x.case_file;
    if (x.checkpoint.empty()) {
      p.kind = Kind::Prepare;
      p.id = x.name + "/prepare";
      p.from = (fs::path(p.dir) / "prepared.h5").string();
    } else {
      p.kind = Kind::Checkpoint;
      p.id = x.name + "/checkpoint";
      p.from = x.checkpoint;
    }
    const int pi = static_cast<int>(cases.size());
    cases.push_back(p);
    for (double v : x.csr) {
      Case c;
      c.kind = Kind::Shear;
      c.sample = x.name;
      c.csr = v;
      if (std::find(x.past_liquefaction.begin(), x.past_liquefaction.end(), v) != x.past_liquefaction.end())
        c.cycles_after = x.past_liquefaction_cycles;
      c.rel = x.name + "/" + fmt::format("csr-{:g}", v);
      c.id = c.rel;
      c.dir = (fs::path(s.root) / c.rel).string();
      c.case_file = p.case_file;
      c.from = p.from;
      c.depends = pi;
      cases.push_back(c);
    }
  }
  return cases;
}

bool finished_outputs(const Case& c) {
  const fs::path d(c.dir);
  switch (c.kind) {
    case Kind::Prepare:
      return fs::exists(d / "prepared.h5") && fs::exists(d / "sample.h5");
    case Kind::Checkpoint:
      return fs::exists(c.from) && fs::exists(d / "sample.h5") && fs::exists(c.case_file);
    case Kind::Shear:
      return fs::exists(d / "shear_end.h5") && fs::exists(d / "series.h5");
  }
  return false;
}

// Stored case text of a checkpoint (for folders left by another case).
std::string stored_case_text(const std::string& path) {
  System s;
  CheckpointInfo info;
  read_checkpoint(path, s, &info);
  return info.scene_text;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Fills the manifest's result fields of a finished case from its outputs.
void record_results(Case& c) {
  c.checkpoint_hash = fs::exists(c.from) ? checkpoint_hash(c.from) : "";
  if (c.kind != Kind::Shear) return;
  c.result_hash = checkpoint_hash((fs::path(c.dir) / "shear_end.h5").string());
  const auto series = analysis::read_series((fs::path(c.dir) / "series.h5").string());
  const auto a = analysis::analyze_series(series);
  c.liquefied = a.il.reached;
  c.n_il = a.il.reached ? a.il.n_il : std::nan("");
  c.cycles = a.cycles_run;
}

// The last line of a case's log that says what went wrong.
std::string log_error(const std::string& dir, int status) {
  std::ifstream in(fs::path(dir) / "log.txt");
  std::string line, last, err;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    last = line;
    if (line.find("error") != std::string::npos) err = line;
  }
  std::string why = !err.empty() ? err : last;
  const std::string code =
      status >= 128 ? fmt::format("killed by signal {}", status - 128) : fmt::format("exit status {}", status);
  return why.empty() ? code : code + ": " + why;
}

// A sample given as a checkpoint: its case text (unless a case file is given) and its
// measures are written into the sample's folder once.
void adopt_checkpoint(const Case& c, const SampleSpec& x) {
  fs::create_directories(c.dir);
  System s;
  CheckpointInfo info;
  read_checkpoint(c.from, s, &info);
  const auto cmd = info.protocol.find("command");
  const auto st = info.protocol.find("status");
  if (cmd == info.protocol.end() || cmd->second != "prepare" || st == info.protocol.end() || st->second != "done")
    throw Error("sample '" + x.name + "': checkpoint '" + c.from + "' is not a prepared sample (stage '" + info.stage +
                "'); give the prepared.h5 of `quicksand prepare`");
  if (x.case_file.empty()) {
    if (info.scene_text.empty())
      throw Error("sample '" + x.name + "': checkpoint '" + c.from + "' stores no case; give 'case' too");
    if (!fs::exists(c.case_file) || read_text(c.case_file) != info.scene_text) {
      std::ofstream f(c.case_file, std::ios::trunc);
      f << info.scene_text;
      if (!f) throw Error("cannot write " + c.case_file);
    }
  }
  if (!fs::exists(fs::path(c.dir) / "sample.h5"))
    write_sample_measures(s, parse_case(read_text(c.case_file), c.case_file), c.dir);
}

// ---------------------------------------------------------------------------------
// Running cases: child processes on this machine; messages between ranks.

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

std::string host_name() {
  char buf[256] = {};
  ::gethostname(buf, sizeof buf - 1);
  return buf;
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
      log << "# quicksand campaign " << now_utc() << " on " << host_name() << ":";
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
        const double cpu = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                           1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
        out.push_back({it->second, exit_status(st), cpu});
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
  const std::string where = fmt::format("{} rank {}", host_name(), t.rank());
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

class Lock {
 public:
  explicit Lock(const std::string& root) {
    const std::string path = (fs::path(root) / ".campaign.lock").string();
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT, 0644);
    if (fd_ < 0) throw Error("cannot open " + path);
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0)
      throw Error("another `quicksand campaign` is running on " + root + " (it holds " + path + ")");
  }
  ~Lock() {
    if (fd_ >= 0) ::close(fd_);
  }

 private:
  int fd_ = -1;
};

// Rank 0 (or the only process): schedule, record, report.
int coordinate(const Spec& spec, const Options& opt, Transport* t) {
  std::optional<Lock> lock;
  if (!opt.dry_run) {
    fs::create_directories(spec.root);
    lock.emplace(spec.root);
  }
  std::vector<Case> cases = make_cases(spec);
  const auto old = read_manifest(spec);
  std::set<std::string> ids;
  for (const auto& c : cases) ids.insert(c.id);
  for (const auto& [id, c] : old)
    if (!ids.count(id) && !opt.quiet)
      fmt::print("campaign: note: {} is in the manifest but not in {} any more (its folder is left alone)\n", id,
                 spec.file);

  // Reconcile with the previous run.
  std::map<std::string, const SampleSpec*> sample_of;
  for (const auto& x : spec.samples) sample_of[x.name] = &x;
  int skipped = 0;
  for (auto& c : cases) {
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
      if (!opt.dry_run) adopt_checkpoint(c, *sample_of.at(c.sample));
      c.status = "done";
      if (!opt.dry_run) record_results(c);
      continue;
    }
    if (c.status == "failed" && opt.retry_failed) c.status = "pending", c.error.clear();
    if (c.status == "failed") continue;
    if (c.status == "blocked") c.status = "pending";
    const bool outputs = finished_outputs(c);
    if (c.status == "done" && !outputs) {
      if (!opt.quiet) fmt::print("campaign: {} was done but its outputs are missing: running it again\n", c.id);
      c.status = "pending";
    } else if (c.status != "done" && outputs) {
      c.status = "done";  // finished after the last manifest write (or the manifest is new)
    } else if (c.status != "done") {
      c.status = "pending";
    }
    if (c.status == "done") {
      ++skipped;
      if (!opt.dry_run) record_results(c);
      if (c.ended.empty()) c.ended = now_utc();
    }
  }
  // A folder must hold this case's run: a prepared sample of another case is refused.
  // Keys the preparation does not read (shear, output, threads) may have changed since.
  for (const auto& c : cases) {
    if (c.kind != Kind::Prepare) continue;
    for (const char* f : {"prepared.h5", "checkpoint.h5"}) {
      const fs::path p = fs::path(c.dir) / f;
      if (c.status != "failed" && fs::exists(p)) {
        const auto diff = config_differences(stored_case_text(p.string()), read_text(c.case_file), kShearOverrides);
        if (!diff.empty())
          throw Error("campaign: " + p.string() + " was made from another case than " + c.case_file + " (" +
                      diff.front() + (diff.size() > 1 ? fmt::format(", and {} more", diff.size() - 1) : "") +
                      "); move that folder away or give the sample another name");
      }
      if (fs::exists(fs::path(c.dir) / "prepared.h5")) break;
    }
  }

  auto [jobs, threads] =
      split_cores(opt.jobs > 0 ? opt.jobs : spec.jobs, opt.threads > 0 ? opt.threads : spec.threads, t != nullptr);
  const int ranks = t ? t->size() : 1;
  if (!opt.quiet)
    fmt::print("campaign {}: {} sample(s), {} cases ({} done before) in {}; {} case(s) at once x {} thread(s){}\n",
               spec.name, spec.samples.size(), cases.size(), skipped, spec.root, jobs, threads,
               ranks > 1 ? fmt::format(" on each of {} MPI ranks", ranks) : "");

  auto command = [&](const Case& c) -> std::vector<std::string> {
    const std::string log = (fs::path(c.dir) / "log.txt").string();
    // --progress: a line a minute in the case's log.txt, so a long case shows how far it is.
    if (fs::exists(fs::path(c.dir) / "checkpoint.h5")) return {c.id, log, "resume", c.dir, "--progress"};
    if (c.kind == Kind::Prepare) return {c.id, log, "prepare", c.case_file, "--out", c.dir, "--progress"};
    std::vector<std::string> f{c.id,     log,    "shear",     c.case_file,
                               "--from", c.from, "--csr",     fmt::format("{:.17g}", c.csr),
                               "--out",  c.dir,  "--progress"};
    if (c.cycles_after >= 0) f.insert(f.end(), {"--cycles-after-liquefaction", fmt::format("{:.17g}", c.cycles_after)});
    return f;
  };

  if (opt.dry_run) {
    for (const auto& c : cases) {
      std::string what;
      if (c.status == "pending") {
        const auto f = command(c);
        for (std::size_t k = 2; k < f.size(); ++k) what += " " + f[k];
        what = "would run: quicksand" + what;
      }
      fmt::print("  {:<28} {:<8} {}\n", c.id, c.status, what.empty() ? c.error : what);
    }
    return 0;
  }
  write_manifest(spec, cases);

  LocalSlots local(jobs, threads);
  std::vector<int> remote_free(static_cast<std::size_t>(ranks), 0);
  for (int r = 1; r < ranks; ++r) remote_free[static_cast<std::size_t>(r)] = jobs;
  int running = 0;
  const std::string here = t ? fmt::format("{} rank 0", host_name()) : host_name();
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < cases.size(); ++i) index[cases[i].id] = i;

  auto finish = [&](const std::string& id, int status, const std::string& where, const std::string& why,
                    double cpu_seconds) {
    Case& c = cases[index.at(id)];
    --running;
    c.cpu_seconds += cpu_seconds;
    c.ended = now_utc();
    c.host = where;
    if (status == 0 && finished_outputs(c)) {
      try {
        record_results(c);
        c.status = "done";
        c.error.clear();
      } catch (const std::exception& e) {
        c.status = "failed";
        c.error = std::string("outputs unreadable: ") + e.what();
      }
    } else if (interrupted_status(status)) {
      c.status = "interrupted";  // resumed by the next run
      c.error.clear();
    } else {
      c.status = "failed";
      c.error = !why.empty() ? why : status == 0 ? "exited without its outputs" : log_error(c.dir, status);
    }
    if (!opt.quiet) {
      if (c.status == "done")
        fmt::print(
            "campaign: {} done{} ({})\n", c.id,
            c.kind == Kind::Shear ? (c.liquefied ? fmt::format(", N_IL = {:.4f}", c.n_il) : ", no liquefaction") : "",
            where);
      else if (c.status == "interrupted")
        fmt::print("campaign: {} interrupted (the next run resumes it)\n", c.id);
      else
        fmt::print("campaign: {} FAILED: {} (log {}/log.txt)\n", c.id, c.error, c.dir);
    }
    write_manifest(spec, cases);
  };

  const StopSignals catcher(on_signal);
  int forwarded = 0;
  for (;;) {
    bool event = false;
    if (g_signal && g_signal != forwarded) {
      forwarded = g_signal;
      if (!opt.quiet)
        fmt::print("campaign: signal {}: stopping; the running cases write their checkpoints\n", forwarded);
      local.signal_all(forwarded);
      for (int r = 1; r < ranks; ++r) t->send(r, kSignal, std::to_string(forwarded));
    }
    // Hand out every case whose sample is ready, in file order, to free slots.
    for (auto& c : cases) {
      if (forwarded) break;
      if (c.status != "pending") continue;
      if (c.depends >= 0) {
        const auto& d = cases[static_cast<std::size_t>(c.depends)];
        if (d.status == "failed" || d.status == "blocked") {
          c.status = "blocked";
          c.error = "its sample " + d.id + " failed";
          event = true;
          continue;
        }
        if (d.status != "done") continue;
      }
      int target = -1;
      if (local.free() > 0)
        target = 0;
      else
        for (int r = 1; r < ranks; ++r)
          if (remote_free[static_cast<std::size_t>(r)] > 0) {
            target = r;
            break;
          }
      if (target < 0) break;
      fs::create_directories(c.dir);
      const auto f = command(c);
      c.status = "running";
      c.started = now_utc();
      c.ended.clear();
      ++c.attempts;
      ++running;
      event = true;
      if (!opt.quiet)
        fmt::print("campaign: {} {} ({})\n", c.id, f[2] == "resume" ? "resumes from its checkpoint" : "started",
                   target == 0 ? here : fmt::format("rank {}", target));
      if (target == 0) {
        c.host = here;
        try {
          local.launch(f);
        } catch (const std::exception& e) {
          write_manifest(spec, cases);
          finish(c.id, 127, here, e.what(), 0.0);
          continue;
        }
      } else {
        --remote_free[static_cast<std::size_t>(target)];
        c.host = fmt::format("rank {}", target);
        t->send(target, kTask, pack(f));
      }
      write_manifest(spec, cases);
    }
    for (const auto& [id, st, cpu] : local.reap()) {
      event = true;
      finish(id, st, here, "", cpu);
    }
    if (t) {
      int from = 0, tag = 0;
      std::string msg;
      while (t->receive(from, tag, msg)) {
        event = true;
        if (tag != kDone) continue;
        const auto f = unpack(msg);
        ++remote_free[static_cast<std::size_t>(from)];
        finish(f.at(0), std::stoi(f.at(1)), f.at(2), f.at(3), f.size() > 4 ? std::stod(f.at(4)) : 0.0);
      }
    }
    if (running == 0) {
      bool more = false;
      for (const auto& c : cases) more |= c.status == "pending";
      if (!more || forwarded) break;
    }
    if (!event) nap();
  }
  write_manifest(spec, cases);
  if (t)
    for (int r = 1; r < ranks; ++r) t->send(r, kStop, "");

  int done = 0, failed = 0, blocked = 0;
  for (const auto& c : cases) {
    done += c.status == "done";
    failed += c.status == "failed";
    blocked += c.status == "blocked";
  }
  int rc = failed + blocked > 0 ? 1 : 0;
  if (forwarded) {
    if (!opt.quiet)
      fmt::print("campaign {}: stopped by signal {}; {} of {} cases done; run the same command to continue\n",
                 spec.name, forwarded, done, cases.size());
    return 128 + forwarded;
  }
  if (!opt.quiet) {
    fmt::print("campaign {}: {} of {} cases done, {} failed, {} blocked by a failed sample; manifest {}\n", spec.name,
               done, cases.size(), failed, blocked, manifest_path(spec));
    for (const auto& c : cases)
      if (c.status == "failed") fmt::print("  failed: {}: {}\n", c.id, c.error);
    if (failed) fmt::print("  (`quicksand campaign {} --retry-failed` runs them again)\n", spec.file);
  }
  bool any_shear = false;
  for (const auto& c : cases) any_shear |= c.kind == Kind::Shear && c.status == "done";
  if (spec.report && !opt.no_report && any_shear) {
    analysis::FiguresOptions fo;
    fo.campaign = spec.root;
    fo.out = (fs::path(spec.root) / "report").string();
    fo.quiet = true;
    try {
      analysis::make_figures(fo);
      if (!opt.quiet) fmt::print("report: {}/ (table2.md, table2.csv, fig4-fig7 PNGs, campaign_summary.h5)\n", fo.out);
    } catch (const std::exception& e) {
      fmt::print(stderr, "quicksand: error: campaign report: {}\n", e.what());
      rc = 1;
    }
  }
  return rc;
}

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
    fmt::print(stderr, "quicksand: error: {}\n", e.what());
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
