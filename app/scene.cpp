#include "scene.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <fmt/format.h>
#include <toml.hpp>

#include "app/toml_reader.hpp"
#include "state/error.hpp"
#include "state/models.hpp"

namespace qs {

namespace fs = std::filesystem;

namespace {

using cfg::Reader;
using cfg::where;

int axis_of(Reader& r, const std::string& k) {
  const std::string s = r.choice(k, {"x", "y", "z"}, "z");
  return s == "x" ? 0 : (s == "y" ? 1 : 2);
}

// A material name; may be omitted when the scene defines exactly one material.
int material_of(Reader& r, const std::string& k, const MaterialTable& mt) {
  if (!r.has(k) && mt.ntypes() == 1) return 0;
  const std::string name = r.string(k);
  const int t = mt.find(name);
  if (t < 0) r.fail(k, "names an unknown material '" + name + "'");
  return t;
}

PairCoefficients read_coefficients(Reader& r, const PairCoefficients& def) {
  PairCoefficients c;
  c.restitution = r.in("restitution", kRestitutionRange, def.restitution);
  c.friction = r.in("friction", kNonnegative, def.friction);
  c.rolling_friction = r.in("rolling_friction", kNonnegative, def.rolling_friction);
  c.rolling_damping = r.in("rolling_damping", kNonnegative, def.rolling_damping);
  return c;
}

constexpr std::int64_t kMaxGenerated = 100'000'000;  // particles and lattice sites of one [[generate]]

// Random placement on a sparse lattice: sites spaced by `spacing` fill the region;
// `count` of them are drawn without replacement by a seeded generator.
void generate(Reader& g, System& s, std::int64_t& next_id) {
  const std::int64_t count = g.integer("count");
  if (count <= 0) g.fail("count", "must be > 0");
  if (count > kMaxGenerated) g.fail("count", "must be <= 1e8");
  if (next_id > (std::int64_t{1} << 31) - count) g.fail("count", "would give ids beyond 2^31");
  const int type = material_of(g, "material", s.materials());
  double rmin, rmax;
  if (g.has("radius")) {
    rmin = rmax = g.positive("radius");
    if (g.has("radius_min") || g.has("radius_max")) g.fail("radius", "cannot be combined with radius_min / radius_max");
  } else {
    rmin = g.positive("radius_min");
    rmax = g.positive("radius_max");
    if (rmax < rmin) g.fail("radius_max", "must be >= radius_min");
  }
  const Vec3 dlo{s.domain.lo[0], s.domain.lo[1], s.domain.lo[2]};
  const Vec3 dhi{s.domain.hi[0], s.domain.hi[1], s.domain.hi[2]};
  const Vec3 lo = g.vec3("region_lo", dlo), hi = g.vec3("region_hi", dhi);
  const double spacing = g.number("spacing", 2.0 * rmax * 1.05);
  if (!(spacing >= 2.0 * rmax)) g.fail("spacing", "must be >= the largest diameter so that no two particles overlap");
  const std::uint64_t seed = static_cast<std::uint64_t>(g.integer("seed", 1));
  const double vmax = g.nonnegative("velocity_max", 0.0);
  const double wmax = g.nonnegative("angular_velocity_max", 0.0);
  int n[3];
  double nsites = 1.0;
  for (int a = 0; a < 3; ++a) {
    const double len = hi[a] - lo[a];
    if (!(len >= spacing)) g.fail("region_hi", "region must be at least one lattice spacing wide on every axis");
    nsites *= std::floor(len / spacing);
  }
  // Every site is listed before the draw: a region of more than 1e8 sites is refused
  // before anything is allocated (often a radius in mm where metres were meant).
  if (nsites > static_cast<double>(kMaxGenerated))
    g.fail("spacing", fmt::format("gives {:.3g} lattice sites in the region, more than 1e8 (radius {:.3g} m, spacing "
                                  "{:.3g} m): a smaller region or a larger spacing, or are the sizes in metres?",
                                  nsites, rmax, spacing));
  for (int a = 0; a < 3; ++a) n[a] = static_cast<int>(std::floor((hi[a] - lo[a]) / spacing));
  const std::int64_t sites = static_cast<std::int64_t>(n[0]) * n[1] * n[2];
  if (sites < count)
    g.fail("count", "is " + std::to_string(count) + " but the region holds only " + std::to_string(sites) +
                        " lattice sites at spacing " + std::to_string(spacing) + " m");
  std::mt19937_64 rng(seed);
  std::vector<std::int64_t> site(static_cast<std::size_t>(sites));
  for (std::int64_t k = 0; k < sites; ++k) site[static_cast<std::size_t>(k)] = k;
  // Partial Fisher-Yates with our own index draw (std::uniform_int_distribution is
  // not specified bit-for-bit across standard libraries).
  auto draw = [&](std::uint64_t bound) { return rng() % bound; };
  auto unif = [&](double a, double b) { return a + (b - a) * (static_cast<double>(rng() >> 11) * 0x1.0p-53); };
  const double density = s.materials().material(type).density;
  for (std::int64_t k = 0; k < count; ++k) {
    const std::uint64_t pick = static_cast<std::uint64_t>(k) + draw(static_cast<std::uint64_t>(sites - k));
    std::swap(site[static_cast<std::size_t>(k)], site[pick]);
    const std::int64_t sidx = site[static_cast<std::size_t>(k)];
    const int ix = static_cast<int>(sidx % n[0]);
    const int iy = static_cast<int>((sidx / n[0]) % n[1]);
    const int iz = static_cast<int>(sidx / (static_cast<std::int64_t>(n[0]) * n[1]));
    const Vec3 pos{lo.x + (ix + 0.5) * spacing, lo.y + (iy + 0.5) * spacing, lo.z + (iz + 0.5) * spacing};
    // Uniform in diameter between the bounds.
    const double r = rmin == rmax ? rmin : unif(rmin, rmax);
    const Vec3 v{unif(-vmax, vmax), unif(-vmax, vmax), unif(-vmax, vmax)};
    const Vec3 w{unif(-wmax, wmax), unif(-wmax, wmax), unif(-wmax, wmax)};
    s.particles.add(next_id++, type, r, density, pos, v, w);
  }
  g.finish();
}

// [[wall.motion]]: the segments of a wall's program (engine/wall_program.hpp).
WallProgram read_program(Reader& w, const std::string& wall) {
  WallProgram p;
  p.wall = wall;
  auto segs = w.tables("motion");
  if (segs.empty()) w.fail("motion", "must be an array of tables [[wall.motion]] with at least one segment");
  for (std::size_t k = 0; k < segs.size(); ++k) {
    Reader& m = segs[k];
    WallSegment s;
    const bool constant = m.has("velocity"), sinusoid = m.has("amplitude");
    if (constant == sinusoid)
      m.fail(constant ? "amplitude" : "velocity",
             "a segment gives either 'velocity' (constant) or 'amplitude' and 'period' (a sinusoid)");
    if (constant) {
      s.velocity = m.vec3("velocity");
    } else {
      s.sinusoid = true;
      s.amplitude = m.vec3("amplitude");
      s.period = m.positive("period");
      s.phase = m.number("phase", 0.0);
    }
    if (m.has("steps") && m.has("duration")) m.fail("duration", "cannot be combined with 'steps'");
    if (m.has("steps")) {
      s.steps = m.integer("steps");
      if (s.steps < 1) m.fail("steps", "must be >= 1");
    }
    if (m.has("duration")) s.duration = m.positive("duration");
    if (s.steps < 0 && s.duration < 0 && k + 1 < segs.size())
      m.fail("steps", "is missing: only the last segment may be open-ended (give 'steps' or 'duration')");
    m.finish();
    p.segments.push_back(s);
  }
  return p;
}

}  // namespace

std::size_t glue_layer(System& s, std::size_t w, double thickness) {
  const Wall& wl = s.walls.at(w);
  std::size_t count = 0;
  for (std::size_t i = 0; i < s.particles.size(); ++i) {
    if (s.particles.glue[i] != kFree) continue;
    if (wl.distance(s.particles.x[static_cast<std::size_t>(wl.axis)][i]) < thickness) {
      s.particles.glue[i] = static_cast<std::int8_t>(w);
      ++count;
    }
  }
  return count;
}

namespace {

std::string resolve_from(const std::string& from, const std::string& name) {
  if (from.empty() || fs::path(from).is_absolute()) return from;
  return (fs::path(name).parent_path() / from).lexically_normal().string();
}

}  // namespace

std::string scene_from_key(const std::string& text, const std::string& name) {
  try {
    const toml::value root = cfg::parse_toml(text, name);
    if (!root.is_table() || !root.contains("run") || !root.at("run").is_table()) return "";
    const auto& run = root.at("run");
    if (!run.contains("from") || !run.at("from").is_string()) return "";
    return resolve_from(run.at("from").as_string().str, name);
  } catch (const Error&) {
    return "";
  }
}

Scene parse_scene(const std::string& text, const std::string& name, const System* base) {
  const toml::value root = cfg::parse_toml(text, name);
  Scene sc;
  sc.source = name;
  System& s = sc.system;
  Reader top(root, "");

  // [run]
  {
    if (root.is_table())
      for (const char* t : cfg::kCaseTables)
        if (root.contains(t))
          throw Error(name + ": this is a case file (it has [" + t +
                      "]): `quicksand prepare` runs it and `quicksand check` validates it; `run` takes a scene file "
                      "(docs/scene-format.md)");
    auto r = top.table("run");
    if (!r) throw Error(name + ": missing table [run] (dt and steps are required)");
    Settings& st = s.settings;
    st.dt = r->positive("dt");
    sc.steps = r->integer("steps");
    if (sc.steps < 0) r->fail("steps", "must be >= 0");
    st.skin = r->nonnegative("skin", 0.0);
    st.skin_auto = st.skin == 0.0;  // 0 (the default): the adaptive skin
    st.gravity = r->vec3("gravity", Vec3{});
    st.lifetime =
        *value_named(kHistoryLifetimes, r->choice("history_lifetime", names_of(kHistoryLifetimes), "contact"));
    st.dt_fraction = r->positive("dt_fraction", 0.2);
    if (st.dt_fraction > 1.0) r->fail("dt_fraction", "must be <= 1");
    st.impact_velocity = r->positive("impact_velocity", 1.0);
    st.allow_large_dt = r->boolean("allow_large_dt", false);
    // Stability guards (docs/engine.md).
    st.guard_every = r->integer("guard_every", Settings{}.guard_every);
    if (st.guard_every < 0) r->fail("guard_every", "must be >= 0 (0 = off)");
    st.max_overlap_fraction = r->nonnegative("max_overlap_fraction", Settings{}.max_overlap_fraction);
    if (!(st.max_overlap_fraction < 1.0)) r->fail("max_overlap_fraction", "must be < 1 (0 = off)");
    st.energy_growth_limit = r->nonnegative("energy_growth_limit", Settings{}.energy_growth_limit);
    // `from` is read by scene_from_key before the checkpoint is loaded; here it is checked.
    if (r->has("from") && r->string("from").empty()) r->fail("from", "must name a checkpoint file");
    r->finish();
  }
  // [domain]
  if (auto d = top.table("domain")) {
    sc.given.domain = true;
    const Vec3 lo = d->vec3("lo"), hi = d->vec3("hi");
    for (int a = 0; a < 3; ++a) {
      if (!(hi[a] > lo[a])) d->fail("hi", "must exceed lo on every axis");
      s.domain.lo[static_cast<std::size_t>(a)] = lo[a];
      s.domain.hi[static_cast<std::size_t>(a)] = hi[a];
    }
    s.domain.periodic = d->bool3("periodic", {false, false, false});
    d->finish();
  } else if (base) {
    s.domain = base->domain;
  } else {
    throw Error(name + ": missing table [domain] (only a scene that starts from a checkpoint, with `run --from` or "
                "[run] from, may omit it)");
  }
  // [[material]]
  std::vector<Material> mats;
  for (auto& m : top.tables("material")) {
    Material mt;
    mt.name = m.string("name");
    mt.density = m.positive("density");
    mt.youngs_modulus = m.positive("youngs_modulus");
    mt.poisson_ratio = m.in("poisson_ratio", kPoissonRange);
    for (const auto& o : mats)
      if (o.name == mt.name) m.fail("name", "repeats material name '" + mt.name + "'");
    m.finish();
    mats.push_back(mt);
  }
  if (mats.empty() && base) mats = base->materials().materials();
  if (mats.empty()) throw Error(name + ": at least one [[material]] is required");
  // [contact]
  {
    PairCoefficients def;
    s.set_materials(MaterialTable(mats, def));
    // Omitted on a base state: the base's coefficients, pair by pair (the names of
    // the materials agree or app/from_checkpoint.cpp refuses the scene).
    if (base && !top.has("contact")) {
      s.settings.rolling = base->settings.rolling;
      s.settings.rolling_stiffness = base->settings.rolling_stiffness;
      const int nb = base->materials().ntypes();
      for (int a = 0; a < s.materials().ntypes() && a < nb; ++a)
        for (int b = a; b < s.materials().ntypes() && b < nb; ++b)
          s.set_pair_coefficients(a, b, base->materials().pair(a, b));
    }
    if (auto c = top.table("contact")) {
      s.settings.rolling = *value_named(kRollingModels, c->choice("rolling", names_of(kRollingModels), "epsd3"));
      s.settings.rolling_stiffness = c->in("rolling_stiffness", kRollingStiffnessRange, kDefaultRollingStiffness);
      def = read_coefficients(*c, def);
      s.set_materials(MaterialTable(mats, def));
      for (auto& p : c->tables("pair")) {
        const auto& arr = p.raw("materials");
        if (!arr.is_array() || arr.as_array().size() != 2 || !arr.as_array()[0].is_string() ||
            !arr.as_array()[1].is_string())
          p.fail("materials", "must be an array of two material names");
        const int a = s.materials().find(arr.as_array()[0].as_string().str);
        const int b = s.materials().find(arr.as_array()[1].as_string().str);
        if (a < 0 || b < 0) p.fail("materials", "names an unknown material");
        s.set_pair_coefficients(a, b, read_coefficients(p, def));
        p.finish();
      }
      c->finish();
    }
  }
  // [[wall]]
  for (auto& w : top.tables("wall")) {
    Wall wl;
    wl.name = w.string("name", "wall" + std::to_string(s.walls.size()));
    wl.axis = axis_of(w, "axis");
    wl.upper = w.choice("side", {"lower", "upper"}, "lower") == "upper";
    // On a base state a wall of the same name lends its position (the state's, kept
    // anyway) and material as defaults.
    const Wall* same = nullptr;
    for (std::size_t k = 0; base && k < base->walls.size(); ++k)
      if (base->walls[k].name == wl.name) same = &base->walls[k];
    wl.position = same ? w.number("position", same->position) : w.number("position");
    if (w.has("motion")) {
      if (w.has("velocity"))
        w.fail("motion", "cannot be combined with 'velocity' (the program's first segment gives the velocity)");
      sc.programs.push_back(read_program(w, wl.name));
    }
    wl.velocity = w.vec3("velocity", Vec3{});
    wl.type = same && !w.has("material") ? same->type : material_of(w, "material", s.materials());
    if (s.domain.periodic[static_cast<std::size_t>(wl.axis)])
      w.fail("axis", std::string("is periodic in ") + (sc.given.domain ? "[domain]" : "the checkpoint's box") +
                         "; walls need a bounded axis");
    for (const auto& o : s.walls)
      if (o.name == wl.name) w.fail("name", "repeats wall name '" + wl.name + "'");
    w.finish();
    s.walls.push_back(wl);
  }
  if (s.walls.size() > kMaxWalls) throw Error(name + ": at most 6 [[wall]] tables");
  sc.given.walls = !s.walls.empty();
  if (base && !sc.given.walls) s.walls = base->walls;
  if (base)
    for (const char* t : {"particle", "generate"})
      if (top.has(t))
        throw Error(top.tables(t).front().context() + ": a scene that starts from a checkpoint takes its particles "
                    "from it; [[" + t + "]] is not allowed here");
  // [[particle]] and [[generate]]
  std::int64_t next_id = 1;
  std::set<std::int64_t> ids;
  for (auto& p : top.tables("particle")) {
    const std::int64_t id = p.integer("id", next_id);
    if (id < 1 || id >= (std::int64_t{1} << 31)) p.fail("id", "must be in [1, 2^31)");  // the engine's id range
    if (!ids.insert(id).second) p.fail("id", "repeats particle id " + std::to_string(id));
    next_id = std::max(next_id, id + 1);
    const int type = material_of(p, "material", s.materials());
    const double r = p.positive("radius");
    const Vec3 x = p.vec3("position"), v = p.vec3("velocity", Vec3{}), w = p.vec3("angular_velocity", Vec3{});
    const std::string glued = p.string("glued", "none");
    std::int8_t g = kFree;
    if (glued == "frozen")
      g = kFrozen;
    else if (glued != "none") {
      auto it = std::find_if(s.walls.begin(), s.walls.end(), [&](const Wall& wl) { return wl.name == glued; });
      if (it == s.walls.end()) p.fail("glued", "must be 'none', 'frozen' or a wall name, got '" + glued + "'");
      g = static_cast<std::int8_t>(it - s.walls.begin());
    }
    p.finish();
    s.particles.add(id, type, r, s.materials().material(type).density, x, v, w, g);
  }
  for (auto& g : top.tables("generate")) generate(g, s, next_id);
  if (s.particles.size() == 0 && !base) throw Error(name + ": no particles ([[particle]] or [[generate]])");
  // [[glued_layer]]: free particles whose centre lies within `thickness` of a wall.
  for (auto& gl : top.tables("glued_layer")) {
    const std::string wname = gl.string("wall");
    auto it = std::find_if(s.walls.begin(), s.walls.end(), [&](const Wall& wl) { return wl.name == wname; });
    if (it == s.walls.end()) gl.fail("wall", "names an unknown wall '" + wname + "'");
    const double th = gl.positive("thickness");
    gl.finish();
    if (base) {
      sc.glued_layers.push_back({wname, th, gl.context()});
      continue;
    }
    const std::size_t count = glue_layer(s, static_cast<std::size_t>(it - s.walls.begin()), th);
    if (count == s.particles.size()) gl.fail("thickness", "glues every particle; nothing would move");
  }
  // [output]
  if (auto o = top.table("output")) {
    sc.output.directory = o->string("directory", "out");
    sc.output.thermo_every = o->integer("thermo_every", 100);
    if (sc.output.thermo_every < 0) o->fail("thermo_every", "must be >= 0");
    sc.output.liggghts = o->boolean("liggghts", false);
    sc.output.liggghts_dump_every = o->integer("liggghts_dump_every", 0);
    if (sc.output.liggghts_dump_every < 0) o->fail("liggghts_dump_every", "must be >= 0");
    sc.output.checkpoint_every = o->integer("checkpoint_every", 0);
    if (sc.output.checkpoint_every < 0) o->fail("checkpoint_every", "must be >= 0 (0 = off)");
    sc.output.checkpoint_minutes = o->nonnegative("checkpoint_minutes", OutputSettings{}.checkpoint_minutes);
    sc.output.checkpoint_compress = o->boolean("checkpoint_compress", false);
    sc.output.dump_every = o->integer("dump_every", 0);
    if (sc.output.dump_every < 0) o->fail("dump_every", "must be >= 0 (0 = off)");
    sc.output.dump_contacts = o->boolean("dump_contacts", false);
    o->finish();
  }
  top.finish();
  return sc;
}

Scene load_scene(const std::string& path) { return parse_scene(cfg::read_text_file(path, "scene file"), path); }

}  // namespace qs
