// The campaign file: [campaign] and its [[sample]] tables, validated (load_spec).
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>

#include "app/campaign.hpp"
#include "app/case.hpp"
#include "app/toml_reader.hpp"
#include "state/error.hpp"

namespace qs::campaign {

namespace fs = std::filesystem;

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
  const toml::value root = cfg::parse_toml(cfg::read_text_file(path, "campaign file"), path);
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
}  // namespace qs::campaign
