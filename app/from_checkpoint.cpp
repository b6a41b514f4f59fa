#include "from_checkpoint.hpp"

#include <algorithm>
#include <fmt/format.h>

#include "state/error.hpp"
#include "state/models.hpp"

namespace qs {

namespace {

std::string show(double v) { return fmt::format("{}", v); }
std::string show(const Vec3& v) { return fmt::format("[{}, {}, {}]", v.x, v.y, v.z); }
std::string show(bool v) { return v ? "true" : "false"; }
std::string show(std::int64_t v) { return std::to_string(v); }
std::string show(const std::string& v) { return "\"" + v + "\""; }

bool same(double a, double b) { return a == b || (a != a && b != b); }
bool same(const Vec3& a, const Vec3& b) { return same(a.x, b.x) && same(a.y, b.y) && same(a.z, b.z); }
template <class T>
bool same(const T& a, const T& b) {
  return a == b;
}

// "key: A in the checkpoint, B in the scene" when they differ.
struct Differences {
  std::vector<std::string> lines;
  template <class T>
  void add(const std::string& key, const T& checkpoint, const T& scene) {
    if (!same(checkpoint, scene))
      lines.push_back(fmt::format("{}: {} in the checkpoint, {} in the scene", key, show(checkpoint), show(scene)));
  }
};

// "a, b, c" of the names in a list of materials or walls ("none" when empty).
template <class List>
std::string listed_names(const List& list) {
  std::string s;
  for (const auto& x : list) s += (s.empty() ? "" : ", ") + x.name;
  return s.empty() ? std::string("none") : s;
}

std::string axes(const std::array<bool, 3>& p) {
  std::string s;
  for (int a = 0; a < 3; ++a)
    if (p[static_cast<std::size_t>(a)]) s += "xyz"[a];
  return s.empty() ? "none" : s;
}

void compare_settings(const Settings& ck, const Settings& sc, Differences& d) {
  d.add("run.dt", ck.dt, sc.dt);
  // An adaptive skin is compared as a mode: its value follows the motion.
  auto skin_text = [](const Settings& s) { return s.skin_auto ? std::string("adaptive") : show(s.skin); };
  if (ck.skin_auto != sc.skin_auto)
    d.lines.push_back(fmt::format("run.skin: {} in the checkpoint, {} in the scene", skin_text(ck), skin_text(sc)));
  else if (!ck.skin_auto)
    d.add("run.skin", ck.skin, sc.skin);
  d.add("run.gravity", ck.gravity, sc.gravity);
  d.add("run.history_lifetime", std::string(describe(kHistoryLifetimes, ck.lifetime).name),
        std::string(describe(kHistoryLifetimes, sc.lifetime).name));
  d.add("run.dt_fraction", ck.dt_fraction, sc.dt_fraction);
  d.add("run.impact_velocity", ck.impact_velocity, sc.impact_velocity);
  d.add("run.allow_large_dt", ck.allow_large_dt, sc.allow_large_dt);
  d.add("run.guard_every", ck.guard_every, sc.guard_every);
  d.add("run.max_overlap_fraction", ck.max_overlap_fraction, sc.max_overlap_fraction);
  d.add("run.energy_growth_limit", ck.energy_growth_limit, sc.energy_growth_limit);
  d.add("contact.rolling", std::string(describe(ck.rolling).name), std::string(describe(sc.rolling).name));
  d.add("contact.rolling_stiffness", ck.rolling_stiffness, sc.rolling_stiffness);
}

// The material table: the same names in the same order, or an error; other values listed.
void compare_materials(const MaterialTable& ck, const MaterialTable& sc, const std::string& who, Differences& d) {
  bool ok = ck.ntypes() == sc.ntypes();
  for (int t = 0; ok && t < ck.ntypes(); ++t) ok = ck.material(t).name == sc.material(t).name;
  if (!ok)
    throw Error(who + ": the scene's materials (" + listed_names(sc.materials()) + ") are not the checkpoint's (" +
                listed_names(ck.materials()) +
                "): the particles' types refer to them, so the names and their order must stay");
  for (int t = 0; t < ck.ntypes(); ++t) {
    const Material &a = ck.material(t), &b = sc.material(t);
    const std::string k = "material[" + a.name + "].";
    d.add(k + "density", a.density, b.density);
    d.add(k + "youngs_modulus", a.youngs_modulus, b.youngs_modulus);
    d.add(k + "poisson_ratio", a.poisson_ratio, b.poisson_ratio);
  }
  for (int a = 0; a < ck.ntypes(); ++a)
    for (int b = a; b < ck.ntypes(); ++b) {
      const PairCoefficients &x = ck.pair(a, b), &y = sc.pair(a, b);
      const std::string k = "contact[" + ck.material(a).name + "-" + ck.material(b).name + "].";
      d.add(k + "restitution", x.restitution, y.restitution);
      d.add(k + "friction", x.friction, y.friction);
      d.add(k + "rolling_friction", x.rolling_friction, y.rolling_friction);
      d.add(k + "rolling_damping", x.rolling_damping, y.rolling_damping);
    }
}

// The scene's walls in the checkpoint's order: the same names, axes and sides, or an error.
std::vector<Wall> match_walls(const std::vector<Wall>& ck, const std::vector<Wall>& sc, const std::string& who) {
  if (ck.size() != sc.size())
    throw Error(who + ": the scene's walls (" + listed_names(sc) + ") are not the checkpoint's (" + listed_names(ck) +
                "): glued particles refer to them; omit [[wall]] to keep the checkpoint's");
  std::vector<Wall> out;
  for (const Wall& c : ck) {
    auto it = std::find_if(sc.begin(), sc.end(), [&](const Wall& w) { return w.name == c.name; });
    if (it == sc.end())
      throw Error(who + ": the checkpoint's wall '" + c.name + "' is not among the scene's walls (" + listed_names(sc) + ")");
    if (it->axis != c.axis || it->upper != c.upper)
      throw Error(fmt::format("{}: wall '{}' is the {} {} wall in the checkpoint, the {} {} wall in the scene", who,
                              c.name, c.upper ? "upper" : "lower", "xyz"[c.axis], it->upper ? "upper" : "lower",
                              "xyz"[it->axis]));
    out.push_back(*it);
  }
  return out;
}

}  // namespace

Scene scene_on_checkpoint(const std::string& text, const std::string& name, const std::string& from,
                          StartState* report) {
  StartState rep;
  rep.path = from;
  System ck;
  read_checkpoint(from, ck, &rep.info);
  rep.hash = checkpoint_hash(from);
  const std::string who = name + " on checkpoint '" + from + "'";
  Scene sc = parse_scene(text, name, &ck);
  System& s = sc.system;

  if (s.domain.periodic != ck.domain.periodic)
    throw Error(who + ": [domain] periodic axes " + axes(s.domain.periodic) + " are not the checkpoint's (" +
                axes(ck.domain.periodic) + ")");
  if (sc.given.domain && (s.domain.lo != ck.domain.lo || s.domain.hi != ck.domain.hi))
    rep.kept.push_back(fmt::format("the box [{}, {}, {}] .. [{}, {}, {}] m (the scene's [domain] is ignored)",
                                   ck.domain.lo[0], ck.domain.lo[1], ck.domain.lo[2], ck.domain.hi[0], ck.domain.hi[1],
                                   ck.domain.hi[2]));
  Differences d;
  compare_materials(ck.materials(), s.materials(), who, d);
  if (sc.given.walls) s.walls = match_walls(ck.walls, s.walls, who);
  for (std::size_t w = 0; w < ck.walls.size(); ++w) {
    const Wall &a = ck.walls[w], &b = s.walls[w];
    if (sc.given.walls && a.position != b.position)
      rep.kept.push_back(fmt::format("wall '{}' at {} = {} m (the scene says {})", a.name, "xyz"[a.axis], a.position,
                                     b.position));
    d.add("wall[" + a.name + "].velocity", a.velocity, b.velocity);
    d.add("wall[" + a.name + "].material", ck.materials().material(a.type).name,
          s.materials().material(b.type).name);
  }
  for (const WallProgram& p : sc.programs) d.lines.push_back("wall[" + p.wall + "].motion: " + p.describe());
  // A skin of 0 is set-up's 0.5 r_min: resolved here so that the comparison is of values.
  if (!s.settings.skin_auto && !(s.settings.skin > 0.0) && ck.particles.size() > 0)
    s.settings.skin = 0.5 * *std::min_element(ck.particles.radius.begin(), ck.particles.radius.end());
  compare_settings(ck.settings, s.settings, d);
  rep.changed = std::move(d.lines);

  // The state with the scene's settings.
  System out = std::move(ck);
  const MaterialTable old = out.materials();
  out.settings = s.settings;
  out.set_materials(s.materials());
  for (int t = 0; t < old.ntypes(); ++t) {
    const double rho = out.materials().material(t).density;
    if (rho == old.material(t).density) continue;
    std::size_t count = 0;
    for (std::size_t i = 0; i < out.particles.size(); ++i) {
      if (out.particles.type[i] != t) continue;
      out.particles.mass[i] = sphere_mass(out.particles.radius[i], rho);
      ++count;
    }
    rep.changed.push_back(fmt::format("the masses of the {} particles of material '{}' follow its new density",
                                      count, old.material(t).name));
  }
  for (std::size_t w = 0; w < out.walls.size(); ++w) {
    out.walls[w].velocity = s.walls[w].velocity;
    out.walls[w].type = s.walls[w].type;
  }
  for (const GluedLayer& g : sc.glued_layers) {
    auto it = std::find_if(out.walls.begin(), out.walls.end(), [&](const Wall& w) { return w.name == g.wall; });
    if (it == out.walls.end()) throw Error(g.where + ": key 'wall' names an unknown wall '" + g.wall + "'");
    const std::size_t n = glue_layer(out, static_cast<std::size_t>(it - out.walls.begin()), g.thickness);
    std::size_t free = 0;
    for (const auto gl : out.particles.glue) free += gl == kFree;
    if (free == 0) throw Error(g.where + ": key 'thickness' glues every particle; nothing would move");
    rep.glued.push_back(fmt::format("{} particles glued to wall '{}' (within {} m)", n, g.wall, g.thickness));
  }
  sc.system = std::move(out);
  if (report) *report = std::move(rep);
  return sc;
}

}  // namespace qs
