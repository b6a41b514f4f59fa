#include "case.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "app/toml_reader.hpp"

namespace qs {

namespace {

using cfg::Reader;
using cfg::where;
using protocols::CaseConfig;

std::vector<double> numbers(Reader& r, const std::string& k) {
  const auto& x = r.raw(k);
  if (!x.is_array()) throw Error(where(x) + ": key '" + r.key(k) + "' must be an array of numbers");
  std::vector<double> out;
  for (const auto& e : x.as_array()) {
    if (e.is_floating())
      out.push_back(e.as_floating());
    else if (e.is_integer())
      out.push_back(static_cast<double>(e.as_integer()));
    else
      throw Error(where(e) + ": key '" + r.key(k) + "' must be an array of numbers");
  }
  return out;
}

double in_range(Reader& r, const std::string& k, double def, double lo, double hi, bool lo_open = false) {
  return r.in(k, Range{lo, hi, lo_open, false}, def);
}

std::int64_t positive_int(Reader& r, const std::string& k, std::int64_t def) {
  const std::int64_t v = r.integer(k, def);
  if (v <= 0) r.fail(k, "must be > 0, got " + std::to_string(v));
  return v;
}

void read_servo(Reader& s, protocols::ServoConfig& c) {
  c.max_strain_rate = s.positive("max_strain_rate", c.max_strain_rate);
  c.free_rate = s.nonnegative("free_rate", c.free_rate);
  c.free_below = in_range(s, "free_below", c.free_below, 0.0, 1.0);
  c.gain = s.positive("gain", c.gain);
  c.loaded_gain = s.nonnegative("loaded_gain", c.loaded_gain);
  c.fast_below = in_range(s, "fast_below", c.fast_below, 0.0, 1.0);
  c.interval = positive_int(s, "interval", c.interval);
  c.tolerance = in_range(s, "tolerance", c.tolerance, 0.0, 0.5, true);
  c.quiet_ratio = s.positive("quiet_ratio", c.quiet_ratio);
  c.hold_steps = s.integer("hold_steps", c.hold_steps);
  if (c.hold_steps < 0) s.fail("hold_steps", "must be >= 0");
  c.max_steps = positive_int(s, "max_steps", c.max_steps);
  s.finish();
}

// The paper's interval between PC's velocity injections, 1e5 steps of its 2e-9 s
// (0.2 ms), in steps of dt, rounded to a multiple of the servo interval: a case with
// another time step injects as often in time as the paper did.
std::int64_t paper_kick_interval_steps(double dt, std::int64_t interval) {
  const double steps = 1e5 * 2e-9 / dt;
  const auto k = std::max<std::int64_t>(1, std::llround(steps / static_cast<double>(interval)));
  return k * interval;
}

// Named accelerations ([case] preset; docs/user-guide.md "Presets", measured by
// perf/accuracy.py and perf/preparation.py, perf/results/accuracy.json and
// preparation.json): defaults that the case file's own keys override. Time steps, the
// shear rate, and the preparation's open choices that only set how fast it runs: the
// stage-1 wall speed and the servo gain of the loaded stages 3-5 (stage 2, where the
// packing jams and settles, keeps the reference's servo). Mass scaling with the
// servo's rates held fixed did not converge at 100x and 1000x in the study.
struct Preset {
  const char* name;
  double prep_dt;          // s, [engine] dt (the preparation's)
  double shear_dt;         // s, [shear] dt (0 = the preparation's)
  double shear_gamma_dot;  // 1/s
  double dt_fraction;      // the time-step check's bound that the preset needs
  // Preparation (0: the default of protocols/config.hpp).
  double stage1_wall_velocity;  // m/s
  double loaded_gain;           // 1/s, [preparation.servo] loaded_gain
};
constexpr Preset kPresets[] = {
    {"reference", 0, 0, 0, 0, 0, 0},  // the paper's settings: the defaults, untouched
    // prep 16x dt, stage-1 walls 4x faster, gain 3 /s in stages 3-5; shear 8x dt
    {"fast", 3.2e-8, 1.6e-8, 1.0, 0.5, 1.0, 3.0},
    // the same preparation; shear 16x dt, 3x rate
    {"fastest", 3.2e-8, 3.2e-8, 3.0, 0.5, 1.0, 3.0},
};

void apply_preset(Reader& r, CaseConfig& c) {
  std::vector<std::string> names;
  for (const auto& p : kPresets) names.emplace_back(p.name);
  const std::string want = r.choice("preset", names, "reference");
  for (const auto& p : kPresets) {
    if (want != p.name) continue;
    c.preset = p.name;
    if (p.prep_dt == 0) return;  // "reference": the defaults of protocols/config.hpp stay the one source
    c.engine.dt = p.prep_dt;
    c.engine.dt_fraction = p.dt_fraction;
    c.shear.dt = p.shear_dt;
    c.shear.gamma_dot = p.shear_gamma_dot;
    if (p.stage1_wall_velocity > 0) c.preparation.stage1_wall_velocity = p.stage1_wall_velocity;
    if (p.loaded_gain > 0) c.preparation.servo.loaded_gain = p.loaded_gain;
  }
}

}  // namespace

// A case file has one of the protocol tables (both kinds have [run] and [output]).
static bool is_case_text(const toml::value& root) {
  if (!root.is_table()) return false;
  for (const char* t : cfg::kCaseTables)
    if (root.contains(t)) return true;
  return false;
}

// A scene file has one of the tables only scenes have.
static bool is_scene_text(const toml::value& root) {
  if (!root.is_table() || is_case_text(root)) return false;
  for (const char* t : {"domain", "particle", "generate", "wall", "contact", "glued_layer"})  // not [material]: cases have one
    if (root.contains(t)) return true;
  return false;
}

bool is_case_file(const std::string& path) {
  return is_case_text(cfg::parse_toml(cfg::read_text_file(path, "input file"), path));
}

CaseConfig parse_case(const std::string& text, const std::string& name) {
  const toml::value root = cfg::parse_toml(text, name);
  if (is_scene_text(root))
    throw Error(name +
                ": this is a scene file (it has scene tables such as [domain] and no [case]): `quicksand run` runs it and `quicksand check` "
                "validates it; prepare, shear, sweep and campaign take a case file ([case], [sample], "
                "[preparation], [shear]; docs/user-guide.md)");
  CaseConfig c;
  c.text = text;
  c.source = name;
  Reader top(root, "");
  if (auto r = top.table("case")) {
    c.name = r->string("name", c.name);
    if (c.name.empty() || c.name.find('/') != std::string::npos)
      r->fail("name", "must be a non-empty name without '/'");
    apply_preset(*r, c);
    r->finish();
  }
  c.output = "out/" + c.name;
  if (auto r = top.table("material")) {
    auto& m = c.material;
    m.density = r->positive("density", m.density);
    m.youngs_modulus = r->positive("youngs_modulus", m.youngs_modulus);
    m.poisson_ratio = r->in("poisson_ratio", kPoissonRange, m.poisson_ratio);
    m.restitution = r->in("restitution", kRestitutionRange, m.restitution);
    m.friction = r->in("friction", kNonnegative, m.friction);
    m.rolling_friction = r->in("rolling_friction", kNonnegative, m.rolling_friction);
    m.rolling_damping = r->in("rolling_damping", kNonnegative, m.rolling_damping);
    m.rolling_stiffness = r->in("rolling_stiffness", kRollingStiffnessRange, m.rolling_stiffness);
    m.wall_friction = r->in("wall_friction", kNonnegative, m.wall_friction);
    m.wall_rolling_friction = r->in("wall_rolling_friction", kNonnegative, m.wall_rolling_friction);
    r->finish();
  }
  if (auto r = top.table("sample")) {
    auto& s = c.sample;
    s.count = positive_int(*r, "count", s.count);
    if (s.count > 100'000'000) r->fail("count", "must be <= 1e8");
    s.gradation = r->choice("gradation", {"F65", "classes"}, s.gradation);
    if (s.gradation == "F65") {
      s.d_min = r->positive("d_min", s.d_min);
      s.d_max = r->positive("d_max", s.d_max);
      if (!(s.d_max > s.d_min)) r->fail("d_max", "must exceed d_min");
      const std::int64_t classes = r->integer("classes", s.classes);  // checked before it is narrowed
      if (classes < 1 || classes > 1000) r->fail("classes", "must be in [1, 1000]");
      s.classes = static_cast<int>(classes);
      for (const char* k : {"diameters", "fractions", "counts"})
        if (r->has(k)) r->fail(k, "is for gradation = \"classes\"");
    } else {
      if (!r->has("diameters")) r->fail("gradation", "\"classes\" needs 'diameters' and 'fractions' or 'counts'");
      s.class_diameters = numbers(*r, "diameters");
      if (r->has("fractions") == r->has("counts")) r->fail("diameters", "needs exactly one of 'fractions' or 'counts'");
      s.class_counts = r->has("counts");
      s.class_values = numbers(*r, s.class_counts ? "counts" : "fractions");
      if (s.class_values.size() != s.class_diameters.size())
        r->fail(s.class_counts ? "counts" : "fractions", "must have as many entries as 'diameters'");
      if (s.class_counts) {  // whole numbers, at most 1e8 in all (the limit of 'count')
        double total = 0;
        for (double x : s.class_values) {
          if (!(x >= 0) || x != std::floor(x)) r->fail("counts", "must be whole numbers >= 0");
          total += x;
        }
        if (total > 1e8) r->fail("counts", "add up to more than 1e8 particles");
      }
      for (const char* k : {"d_min", "d_max", "classes"})
        if (r->has(k)) r->fail(k, "is for gradation = \"F65\"");
    }
    s.lattice_spacing = in_range(*r, "lattice_spacing", s.lattice_spacing, 1.0, 10.0, true);
    const std::int64_t seed = r->integer("seed", static_cast<std::int64_t>(s.seed));
    if (seed < 0) r->fail("seed", "must be >= 0");
    s.seed = static_cast<std::uint64_t>(seed);
    r->finish();
  }
  // [run]: the engine's settings, named as in scene files; [engine] is its old name.
  const char* engine_table = "run";
  if (top.has("engine")) {
    if (top.has("run")) throw Error(name + ": [engine] is the old name of [run]: give one of them");
    engine_table = "engine";
    c.deprecations.push_back(name + ": [engine] is deprecated; call the table [run] (the name scene files use)");
  }
  if (auto r = top.table(engine_table)) {
    auto& e = c.engine;
    e.dt = r->positive("dt", e.dt);
    e.skin = r->nonnegative("skin", e.skin);
    e.dt_fraction = r->in("dt_fraction", kDtFractionRange, e.dt_fraction);
    const std::int64_t threads = r->integer("threads", e.threads);
    if (threads < 0 || threads > 4096) r->fail("threads", "must be in [0, 4096] (0 = OpenMP default)");
    e.threads = static_cast<int>(threads);
    e.allow_large_dt = r->boolean("allow_large_dt", e.allow_large_dt);
    r->finish();
  }
  if (auto r = top.table("preparation")) {
    auto& p = c.preparation;
    bool n_stage_given = false;
    p.protocol = r->choice("protocol", {"PA", "PB", "PC"}, p.protocol);
    p.p0 = r->positive("p0", p.p0);
    p.mu_1 = r->nonnegative("mu_1", p.mu_1);
    if (r->has("mu_r_1")) p.mu_r_1 = r->nonnegative("mu_r_1", 0.0);
    p.stage1_void_ratio = r->positive("stage1_void_ratio", p.stage1_void_ratio);
    p.stage1_wall_velocity = r->positive("stage1_wall_velocity", p.stage1_wall_velocity);
    p.stage2_ratio = r->positive("stage2_ratio", p.stage2_ratio);
    p.stage3_ratio = r->positive("stage3_ratio", p.stage3_ratio);
    p.vertical_ratio = r->positive("vertical_ratio", p.vertical_ratio);
    p.horizontal_ratio = r->positive("horizontal_ratio", p.horizontal_ratio);
    p.density_scale = in_range(*r, "density_scale", p.density_scale, 1.0, 1e8);
    if (auto b = r->table("pb")) {
      if (p.protocol != "PB") b->fail("lambda", "[preparation.pb] is only for protocol = \"PB\"");
      p.lambda = in_range(*b, "lambda", p.lambda, 1.0, 1.1, true);
      p.pb_v1 = b->nonnegative("v1", p.pb_v1);
      b->finish();
    }
    if (auto q = r->table("pc")) {
      if (p.protocol != "PC") q->fail("v1", "[preparation.pc] is only for protocol = \"PC\"");
      p.pc_v1 = q->nonnegative("v1", p.pc_v1);
      if (q->has("n_stage")) {
        p.pc_n_stage = positive_int(*q, "n_stage", p.pc_n_stage);
        n_stage_given = true;
      }
      p.pc_kicks = q->integer("kicks", p.pc_kicks);
      if (p.pc_kicks < 0) q->fail("kicks", "must be >= 0");
      q->finish();
    }
    if (auto s = r->table("servo")) read_servo(*s, p.servo);
    if (p.protocol == "PC" && !n_stage_given) p.pc_n_stage = paper_kick_interval_steps(c.engine.dt, p.servo.interval);
    if (p.protocol == "PC" && p.pc_n_stage % p.servo.interval != 0)
      r->fail("protocol", "PC needs pc.n_stage to be a multiple of servo.interval");
    r->finish();
  }
  if (auto r = top.table("shear")) {
    auto& s = c.shear;
    s.csr = in_range(*r, "csr", s.csr, 0.0, 2.0, true);
    s.gamma_dot = r->positive("gamma_dot", s.gamma_dot);
    s.glue_thickness = in_range(*r, "glue_thickness", s.glue_thickness, 0.0, 20.0, true);
    s.p0_source = r->choice("p0_source", {"nominal", "measured"}, s.p0_source);
    s.stress_volume = r->choice("stress_volume", {"between_layers", "wall_gap"}, s.stress_volume);
    s.density_scale = in_range(*r, "density_scale", s.density_scale, 1.0, 1e8);
    s.dt = r->nonnegative("dt", s.dt);
    s.skin = r->nonnegative("skin", s.skin);
    s.control_interval = positive_int(*r, "control_interval", s.control_interval);
    s.record_interval = positive_int(*r, "record_interval", s.record_interval);
    if (s.record_interval % s.control_interval != 0)
      r->fail("record_interval", "must be a multiple of control_interval (" + std::to_string(s.control_interval) + ")");
    s.ru_threshold = in_range(*r, "ru_threshold", s.ru_threshold, 0.0, 1.0, true);
    s.p_threshold = r->nonnegative("p_threshold", s.p_threshold);
    s.cycles_after_liquefaction = r->nonnegative("cycles_after_liquefaction", s.cycles_after_liquefaction);
    s.max_cycles = r->positive("max_cycles", s.max_cycles);
    s.strain_limit = in_range(*r, "strain_limit", s.strain_limit, 0.0, 1.0, true);
    s.max_steps = positive_int(*r, "max_steps", s.max_steps);
    r->finish();
  }
  if (auto r = top.table("output")) {
    c.output = r->string("directory", c.output);
    if (c.output.empty()) r->fail("directory", "must not be empty");
    // checkpoint_every, as in scene files; checkpoint_interval is its old name.
    const char* every = "checkpoint_every";
    if (r->has("checkpoint_interval")) {
      if (r->has("checkpoint_every"))
        r->fail("checkpoint_interval", "is the old name of checkpoint_every: give one of them");
      every = "checkpoint_interval";
      c.deprecations.push_back(name +
                               ": [output] checkpoint_interval is deprecated; call it checkpoint_every (the name "
                               "scene files use)");
    }
    c.shear.checkpoint_interval = r->integer(every, c.shear.checkpoint_interval);
    if (c.shear.checkpoint_interval < 0) r->fail(every, "must be >= 0 (0 = off)");
    c.shear.checkpoint_minutes = r->nonnegative("checkpoint_minutes", c.shear.checkpoint_minutes);
    c.dump_every = r->integer("dump_every", c.dump_every);
    if (c.dump_every < 0) r->fail("dump_every", "must be >= 0 (0 = off)");
    c.dump_contacts = r->boolean("dump_contacts", c.dump_contacts);
    r->finish();
  }
  top.finish();
  return c;
}

CaseConfig load_case(const std::string& path) { return parse_case(cfg::read_text_file(path, "case file"), path); }

}  // namespace qs
