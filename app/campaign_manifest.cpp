#include "app/campaign_manifest.hpp"
#include "app/console.hpp"

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <sstream>
#include <toml.hpp>

#include "analysis/campaign.hpp"
#include "app/case.hpp"
#include "app/protocol_cmd.hpp"
#include "app/text_file.hpp"
#include "app/toml_reader.hpp"
#include "checkpoint/checkpoint.hpp"
#include "checkpoint/results.hpp"
#include "protocols/runner.hpp"
#include "state/error.hpp"

namespace qs::campaign {

namespace fs = std::filesystem;

const char* kind_name(Kind k) {
  return k == Kind::Prepare ? "prepare" : k == Kind::Checkpoint ? "checkpoint" : "shear";
}

namespace {
constexpr std::pair<Status, const char*> kStatusNames[] = {
    {Status::Pending, "pending"}, {Status::Running, "running"}, {Status::Done, "done"},
    {Status::Failed, "failed"},   {Status::Blocked, "blocked"}, {Status::Interrupted, "interrupted"}};
}  // namespace

const char* status_name(Status s) {
  for (const auto& [v, name] : kStatusNames)
    if (v == s) return name;
  return "pending";
}

Status parse_status(const std::string& s) {
  for (const auto& [v, name] : kStatusNames)
    if (s == name) return v;
  return Status::Pending;
}

namespace {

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

}  // namespace

std::string manifest_path(const Spec& s) { return (fs::path(s.root) / "manifest.toml").string(); }

void write_manifest(const Spec& s, const std::vector<Case>& cases) {
  std::ostringstream o;
  o << "# quicksand campaign manifest, rewritten after every change. Do not edit while the campaign runs.\n";
  o << "campaign = " << toml_string(s.name) << "\n";
  o << "file = " << toml_string(s.file) << "\n";
  o << "updated = " << toml_string(console::now_utc()) << "\n";
  for (const auto& c : cases) {
    o << "\n[[case]]\n";
    o << "id = " << toml_string(c.id) << "\n";
    o << "sample = " << toml_string(c.sample) << "\n";
    o << "kind = " << toml_string(kind_name(c.kind)) << "\n";
    if (c.kind == Kind::Shear) o << "csr = " << toml_number(c.csr) << "\n";
    if (c.cycles_after >= 0) o << "cycles_after_liquefaction = " << toml_number(c.cycles_after) << "\n";
    o << "status = " << toml_string(status_name(c.status)) << "\n";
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

std::map<std::string, Case> read_manifest(const Spec& s) {
  std::map<std::string, Case> out;
  const std::string path = manifest_path(s);
  if (!fs::exists(path)) return out;
  toml::value root;
  try {
    root = cfg::parse_toml(cfg::read_text_file(path, "manifest"), path);
  } catch (const std::exception& e) {
    throw Error("cannot read the manifest " + path + " (delete it to rebuild it from the case folders): " + e.what());
  }
  if (!root.contains("case")) return out;
  for (const auto& t : toml::find<toml::array>(root, "case")) {
    Case c;
    c.id = toml::find_or<std::string>(t, "id", "");
    c.status = parse_status(toml::find_or<std::string>(t, "status", "pending"));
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

std::string stored_case_text(const std::string& path) {
  System s;
  CheckpointInfo info;
  read_checkpoint(path, s, &info);
  return info.scene_text;
}

void record_results(Case& c) {
  c.checkpoint_hash = fs::exists(c.from) ? checkpoint_hash(c.from) : "";
  // The case's own CPU account covers attempts this campaign did not see end (a machine
  // stopped under it); the reaped sum covers work after a killed attempt's last
  // checkpoint. Either is a lower bound of what the case cost: keep the larger.
  try {
    c.cpu_seconds = std::max(c.cpu_seconds, protocols::read_cpu_account(c.dir));
  } catch (const std::exception& e) {
    console::warn(std::string("WARNING: ") + e.what() + "; the campaign's own CPU count is kept");
  }
  if (c.kind != Kind::Shear) return;
  c.result_hash = checkpoint_hash((fs::path(c.dir) / "shear_end.h5").string());
  const auto series = analysis::read_series((fs::path(c.dir) / "series.h5").string());
  const auto a = analysis::analyze_series(series);
  c.liquefied = a.il.reached;
  c.n_il = a.il.reached ? a.il.n_il : std::nan("");
  c.cycles = a.cycles_run;
}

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
    if (!fs::exists(c.case_file) || cfg::read_text_file(c.case_file, "case file") != info.scene_text) {
      std::ofstream f(c.case_file, std::ios::trunc);
      f << info.scene_text;
      if (!f) throw Error("cannot write " + c.case_file);
    }
  }
  if (!fs::exists(fs::path(c.dir) / "sample.h5"))
    write_sample_measures(s, parse_case(cfg::read_text_file(c.case_file, "case file"), c.case_file), c.dir);
}

}  // namespace qs::campaign
