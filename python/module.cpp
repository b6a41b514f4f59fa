// The `quicksand` Python module (pybind11): a System to load, step, read and change
// from Python, through the same C++ functions the command line uses (scene files,
// checkpoints, the time loop's wall programs, the study's measures). docs/python.md
// documents it: which results are views into the engine's arrays and which are copies.
#include <omp.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <cstdint>
#include <memory>
#include <optional>
#include <algorithm>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <toml.hpp>

#include "app/case.hpp"
#include "app/console.hpp"
#include "app/from_checkpoint.hpp"
#include "app/protocol_cmd.hpp"
#include "app/run.hpp"
#include "app/scene.hpp"
#include "app/text_file.hpp"
#include "checkpoint/checkpoint.hpp"
#include "measures/measures.hpp"
#include "state/error.hpp"

namespace py = pybind11;
namespace an = qs::analysis;

namespace {

// One System as Python holds it: the scene it came from (settings, walls' motion
// programs, its text for checkpoints), and whether a set-up pass is due before the
// next step. Held by pointer: the resolved programs point into scene.programs.
class PySystem {
 public:
  static std::unique_ptr<PySystem> from_scene_text(const std::string& text, const std::string& name,
                                                   const std::string& from) {
    auto h = std::make_unique<PySystem>();
    std::string ck = from.empty() ? qs::scene_from_key(text, name) : from;
    if (ck.empty()) {
      h->scene_ = qs::parse_scene(text, name);
    } else {
      qs::StartState start;
      h->scene_ = qs::scene_on_checkpoint(text, name, ck, &start);
      h->parent_hash_ = start.hash;
      h->from_ = std::filesystem::absolute(ck).lexically_normal().string();
      h->setup_due_ = !start.continues();  // a state that continues exactly is restored as set up
    }
    h->scene_text_ = text;
    h->has_scene_ = true;
    return h;
  }
  static std::unique_ptr<PySystem> from_scene(const std::string& path, const std::string& from) {
    return from_scene_text(qs::cfg::read_text_file(path, "scene file"), path, from);
  }
  static std::unique_ptr<PySystem> from_checkpoint(const std::string& path) {
    auto h = std::make_unique<PySystem>();
    qs::CheckpointInfo info;
    qs::System sys;
    qs::read_checkpoint(path, sys, &info);
    // A run's checkpoint (the command line's, or this module's from a scene) holds its
    // scene: read it again for the wall programs, which count from the run's first step,
    // as `resume` does. Other checkpoints (a preparation's, a shear test's) hold a case.
    const auto cmd = info.protocol.find("command");
    const auto flag = info.protocol.find("scene");
    const bool scene = cmd != info.protocol.end() &&
                       (cmd->second == "run" || (cmd->second == "python" && flag != info.protocol.end() &&
                                                 flag->second == "1"));
    if (scene) {
      const auto from = info.protocol.find("from");
      try {
        h->scene_ = qs::parse_scene(info.scene_text, path + ":/scene", from != info.protocol.end() ? &sys : nullptr);
      } catch (const qs::Error& e) {
        throw qs::Error("checkpoint '" + path + "': the stored scene does not load: " + e.what());
      }
      h->scene_.glued_layers.clear();  // applied when the run started; the state has them
      if (from != info.protocol.end()) h->from_ = from->second;
      if (info.protocol.count("start_step") != 0) {
        h->start_ = qs::protocol_int(info, "start_step", path);
        h->programs_armed_ = true;
      }
      h->has_scene_ = true;
    }
    h->scene_.system = std::move(sys);
    h->scene_.source = path;
    h->scene_text_ = info.scene_text;
    h->stage_ = info.stage;
    h->parent_hash_ = qs::checkpoint_hash(path);
    h->setup_due_ = false;  // restored as set up: advance() continues exactly
    if (h->programs_armed_) h->programs_ = qs::resolve_programs(h->scene_);
    return h;
  }

  qs::System& sys() { return scene_.system; }
  const qs::System& sys() const { return scene_.system; }
  // The state for an observer: set up first if a set-up is due, so that the lists,
  // forces and branch vectors belong to the positions.
  const qs::System& observed() {
    setup();
    return scene_.system;
  }
  const std::string& stage() const { return stage_; }
  const std::string& scene_text() const { return scene_text_; }

  // Validates the state and evaluates the forces at it (System::setup) when that is due
  // (never set up, or a setter changed what the set-up checks); else nothing, so that
  // a restored state continues exactly. The wall programs count from the first set-up
  // (or the run's first step, for a run's checkpoint) and keep counting after later ones.
  void setup() {
    if (!setup_due_) return;
    scene_.system.setup();
    setup_due_ = false;
    if (programs_armed_)
      programs_ = qs::resolve_programs(scene_);  // checked again at the new dt and skin
    else
      arm_programs();
  }
  void advance(std::int64_t n) {
    if (n < 0) throw py::value_error(fmt::format("advance: n must be >= 0, got {}", n));
    setup();
    if (!programs_armed_) arm_programs();
    qs::System& s = scene_.system;
    for (std::int64_t k = 0; k < n; ++k) {
      qs::apply_programs(s, programs_, start_);
      s.advance();
      if ((k & 255) == 255 && PyErr_CheckSignals() != 0) throw py::error_already_set();  // Ctrl-C
    }
  }
  void require_setup() { setup_due_ = true; }
  void write_checkpoint(const std::string& path, const std::string& stage) {
    setup();  // a pending change is checked and its forces evaluated before it is saved
    qs::CheckpointInfo info;
    info.stage = stage;
    info.engine_version = qs::engine_version();
    info.scene_text = scene_text_;
    info.parent_hash = parent_hash_;
    info.protocol = {{"command", "python"},
                     {"scene", has_scene_ ? "1" : "0"},
                     {"start_step", std::to_string(programs_armed_ ? start_ : scene_.system.step)}};
    if (!from_.empty()) info.protocol["from"] = from_;
    scene_.system.check_stability();
    qs::write_checkpoint(scene_.system, path, info);
  }

 private:
  void arm_programs() {
    programs_ = qs::resolve_programs(scene_);
    start_ = scene_.system.step;
    programs_armed_ = true;
  }

  qs::Scene scene_;
  std::string scene_text_, parent_hash_, stage_, from_;
  qs::ResolvedPrograms programs_;
  std::int64_t start_ = 0;
  bool setup_due_ = true;  // never set up, or a setter changed what the set-up checks
  bool programs_armed_ = false;
  bool has_scene_ = false;  // scene_text_ is a scene (else a case, or nothing)
};

// A numpy view of a vector the System owns: no copy; `base` keeps the System alive
// while the view lives. Read-only: writes go through the setters, which keep the
// invariants (a set-up pass after moved particles, the masses with the radii).
template <typename T, typename Vec>
py::array view(const Vec& v, py::handle base) {
  py::array a(py::dtype::of<T>(), {static_cast<py::ssize_t>(v.size())}, {static_cast<py::ssize_t>(sizeof(T))},
              v.data(), base);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}
py::tuple view3(const std::array<std::vector<double>, 3>& v, py::handle base) {
  return py::make_tuple(view<double>(v[0], base), view<double>(v[1], base), view<double>(v[2], base));
}

py::array_t<double> mat3(const qs::Mat3& m) {
  py::array_t<double> a({3, 3});
  auto r = a.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < 3; ++i)
    for (py::ssize_t j = 0; j < 3; ++j) r(i, j) = m[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
  return a;
}
py::array_t<double> vec3s(const std::vector<qs::Vec3>& v) {
  py::array_t<double> a({static_cast<py::ssize_t>(v.size()), py::ssize_t{3}});
  auto r = a.mutable_unchecked<2>();
  for (py::ssize_t k = 0; k < static_cast<py::ssize_t>(v.size()); ++k) {
    const qs::Vec3& x = v[static_cast<std::size_t>(k)];
    r(k, 0) = x.x;
    r(k, 1) = x.y;
    r(k, 2) = x.z;
  }
  return a;
}
template <typename T>
py::array_t<T> copy(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

// An (N, 3) float array, one row per particle in memory order, into the three axes of `dst`.
void set_rows(std::array<std::vector<double>, 3>& dst, const py::array_t<double, py::array::c_style | py::array::forcecast>& a,
              const char* what) {
  const std::size_t n = dst[0].size();
  if (a.ndim() != 2 || a.shape(1) != 3 || static_cast<std::size_t>(a.shape(0)) != n)
    throw py::value_error(fmt::format("{}: expected an array of shape ({}, 3), one row per particle in memory order",
                                      what, n));
  auto r = a.unchecked<2>();
  for (std::size_t i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) {
      const double x = r(static_cast<py::ssize_t>(i), d);
      if (!std::isfinite(x)) throw py::value_error(fmt::format("{}: row {} is not finite", what, i));
    }
  for (std::size_t i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) dst[static_cast<std::size_t>(d)][i] = r(static_cast<py::ssize_t>(i), d);
}

std::size_t wall_index(const qs::System& s, const std::string& name) {
  for (std::size_t w = 0; w < s.walls.size(); ++w)
    if (s.walls[w].name == name) return w;
  std::string names;
  for (const auto& w : s.walls) names += (names.empty() ? "" : ", ") + w.name;
  throw py::value_error(fmt::format("no wall named '{}' (the walls: {})", name, names.empty() ? "none" : names));
}

int axis_of(const std::string& a) {
  if (a == "x") return 0;
  if (a == "y") return 1;
  if (a == "z") return 2;
  throw py::value_error(fmt::format("axis must be 'x', 'y' or 'z', got '{}'", a));
}

// A list of dicts, one per item, each filled by fill(dict, item).
template <class Range, class Fill>
py::list dict_list(const Range& items, Fill fill) {
  py::list out;
  for (const auto& x : items) {
    py::dict d;
    fill(d, x);
    out.append(d);
  }
  return out;
}

py::dict sample_dict(const an::SampleSummary& m) {
  py::dict d;
  d["step"] = m.step;
  d["time"] = m.time;
  d["volume"] = m.volume;
  d["solid_volume"] = m.solid_volume;
  d["e"] = m.e;
  d["D_r"] = m.d_r;
  d["n_particles"] = m.n_particles;
  d["n_contacts"] = m.n_contacts;
  d["n_rattlers"] = m.n_rattlers;
  d["z_m"] = m.z_m;
  d["z"] = m.z;
  d["a_c"] = m.a_c;
  d["fabric_principal"] = py::make_tuple(m.fabric_principal[0], m.fabric_principal[1], m.fabric_principal[2]);
  d["fabric_directions"] = mat3(m.fabric_directions);
  d["p"] = m.p;
  d["q"] = m.q;
  d["tau"] = m.tau;
  d["sigma"] = mat3(m.sigma);
  d["core_margin"] = m.core_margin;
  d["e_core"] = m.e_core;
  d["D_r_core"] = m.d_r_core;
  d["z_m_core"] = m.z_m_core;
  d["a_c_core"] = m.a_c_core;
  return d;
}

// A Python value as a TOML value, for System.build: dict -> table, list, tuple or
// numpy array -> array, numpy scalars as their Python values; `key` names it in errors.
toml::value to_toml(py::handle o, const std::string& key) {
  if (py::hasattr(o, "dtype") && py::hasattr(o, "tolist")) return to_toml(o.attr("tolist")(), key);  // numpy
  if (py::isinstance<py::bool_>(o)) return toml::value(o.cast<bool>());
  if (py::isinstance<py::str>(o)) return toml::value(o.cast<std::string>());
  if (py::isinstance<py::int_>(o)) return toml::value(o.cast<std::int64_t>());
  if (py::isinstance<py::float_>(o)) return toml::value(o.cast<double>());
  if (py::isinstance<py::dict>(o)) {
    toml::table t;
    for (auto kv : o.cast<py::dict>()) {
      if (!py::isinstance<py::str>(kv.first))
        throw py::type_error(fmt::format("System.build: {}: table keys must be strings", key));
      const auto k = kv.first.cast<std::string>();
      t[k] = to_toml(kv.second, key + "." + k);
    }
    return toml::value(std::move(t));
  }
  if (py::isinstance<py::list>(o) || py::isinstance<py::tuple>(o)) {
    toml::array a;
    std::size_t k = 0;
    for (auto item : o) a.push_back(to_toml(item, fmt::format("{}[{}]", key, k++)));
    return toml::value(std::move(a));
  }
  throw py::type_error(fmt::format("System.build: {}: a value of type {} cannot be written to a scene "
                                   "(numbers, strings, bools, lists and dicts can)", key, py::str(py::type::handle_of(o).attr("__name__"))
                                   .cast<std::string>()));
}

// A list of dicts as an array of TOML tables (the scene's [[material]], [[wall]], ...).
toml::array tables_of(const py::list& l, const std::string& key) {
  toml::array a;
  std::size_t k = 0;
  for (auto item : l) {
    const std::string where = fmt::format("{}[{}]", key, k++);
    if (!py::isinstance<py::dict>(item)) throw py::type_error(fmt::format("System.build: {} must be a dict", where));
    a.push_back(to_toml(item, where));
  }
  return a;
}

// The particles of System.build, {key: values} with the keys of a scene's [[particle]],
// as [[particle]] tables: position, velocity, angular_velocity of shape (N, 3); any
// other key one value per particle or one value for all.
toml::array particle_tables(const py::dict& d) {
  const py::module_ np = py::module_::import("numpy");
  if (!d.contains("position")) throw py::value_error("System.build: particles needs 'position', an (N, 3) array");
  const py::ssize_t n = py::array(np.attr("asarray")(d["position"])).shape(0);
  std::vector<toml::table> rows(static_cast<std::size_t>(n));
  for (auto kv : d) {
    const auto k = kv.first.cast<std::string>();
    const py::array a = np.attr("asarray")(kv.second);
    const bool vector = k == "position" || k == "velocity" || k == "angular_velocity";
    if (vector ? (a.ndim() != 2 || a.shape(0) != n || a.shape(1) != 3) : (a.ndim() > 1 || (a.ndim() == 1 && a.shape(0) != n)))
      throw py::value_error(fmt::format("System.build: particles['{}'] must be {} (N = {}, from 'position')", k,
                                        vector ? "of shape (N, 3)" : "one value or N values", n));
    const toml::value v = to_toml(a, "particles." + k);
    for (py::ssize_t i = 0; i < n; ++i)
      rows[static_cast<std::size_t>(i)][k] = a.ndim() == 0 ? v : v.as_array()[static_cast<std::size_t>(i)];
  }
  toml::array out;
  for (auto& r : rows) out.push_back(toml::value(std::move(r)));
  return out;
}

// The System of a running protocol as its callback sees it: read-only, and valid only
// during the call (the protocol goes on changing it afterwards).
class PyState {
 public:
  explicit PyState(const qs::System* s) : s_(s) {}
  const qs::System& sys() const {
    if (!s_) throw qs::Error("quicksand.State: used after its callback returned (copy what you need during the call)");
    return *s_;
  }
  const qs::System& observed() const { return sys(); }
  void invalidate() { s_ = nullptr; }

 private:
  const qs::System* s_;
};

// A callback every `every` steps (at the protocol's control points: every servo.interval
// steps of a preparation, record_interval of a shear test) as a ControlHook.
qs::ControlHook python_hook(py::object callback, std::int64_t every) {
  if (callback.is_none()) return {};
  if (!PyCallable_Check(callback.ptr())) throw py::value_error("callback must be callable");
  if (every < 0) throw py::value_error(fmt::format("every must be >= 0, got {}", every));
  auto last = std::make_shared<std::int64_t>(std::numeric_limits<std::int64_t>::min());
  return [callback, every, last](const qs::System& s) {
    if (every > 0 && *last != std::numeric_limits<std::int64_t>::min() && s.step - *last < every) return;
    *last = s.step;
    py::object state = py::cast(PyState(&s));
    struct Invalidate {
      py::object& o;
      ~Invalidate() { o.cast<PyState&>().invalidate(); }
    } guard{state};
    callback(state);
  };
}

// Quiet console output for the length of a protocol call.
struct QuietScope {
  explicit QuietScope(bool q) { qs::console::set_quiet(q); }
  ~QuietScope() { qs::console::set_quiet(false); }
};

// The observers a System and a protocol's State share (copies: walls, box, stresses,
// measures, the contact table, counters). T has sys() -> const qs::System&.
template <class T>
void add_observers(py::class_<T>& cls) {
  cls.def_property_readonly("step", [](T& h) { return h.observed().step; })
      .def_property_readonly("time", [](T& h) { return h.observed().time; }, "s")
      .def_property_readonly("count", [](T& h) { return h.observed().particles.size(); })
      .def("__len__", [](T& h) { return h.observed().particles.size(); })
      // Walls: copies of their state, by name.
      .def_property_readonly("walls", [](T& h) {
        return dict_list(h.observed().walls, [](py::dict& d, const qs::Wall& w) {
          d["name"] = w.name;
          d["axis"] = std::string(1, "xyz"[w.axis]);
          d["upper"] = w.upper;
          d["position"] = w.position;
          d["velocity"] = py::make_tuple(w.velocity.x, w.velocity.y, w.velocity.z);
          d["force"] = py::make_tuple(w.force.x, w.force.y, w.force.z);
        });
      }, "Each wall's name, axis, side, position (m), velocity (m/s) and the force on it (N): copies.")
      .def_property_readonly("box", [](T& h) {
        const qs::Domain& d = h.observed().domain;
        py::dict out;
        out["lo"] = py::make_tuple(d.lo[0], d.lo[1], d.lo[2]);
        out["hi"] = py::make_tuple(d.hi[0], d.hi[1], d.hi[2]);
        out["periodic"] = py::make_tuple(d.periodic[0], d.periodic[1], d.periodic[2]);
        return out;
      }, "The box bounds (m) and periodic flags: copies.")
      // Observers: copies.
      .def("stress", [](T& h, double volume, bool walls) {
        const qs::System& s = h.observed();
        return mat3(s.contact_stress(volume > 0 ? volume : an::specimen_volume(s), walls));
      }, py::arg("volume") = 0.0, py::arg("include_walls") = true,
         "sigma = (1/V) sum l (x) f, Pa, compression positive; V the specimen volume unless given.")
      .def("measures", [](T& h, double e_max, double e_min) {
        return sample_dict(an::summarize_sample(h.observed(), e_max, e_min));
      }, py::arg("e_max") = an::kEMax, py::arg("e_min") = an::kEMin,
         "The measures of `quicksand analyze` (p, q, tau, sigma, e, D_r, z_m, z, a_c, fabric, the core's).")
      .def("contacts", [](T& h) {
        const an::ContactTable t = an::touching_contacts(h.observed());
        py::dict d;
        d["i"] = copy(t.i);
        d["j"] = copy(t.j);
        d["id_i"] = copy(t.id_i);
        d["id_j"] = copy(t.id_j);
        d["branch"] = vec3s(t.branch);
        d["normal_force"] = vec3s(t.normal_force);
        d["tangential_force"] = vec3s(t.tangential_force);
        d["overlap"] = copy(t.overlap);
        return d;
      }, "The touching particle-particle contacts (copies): memory indices i, j, ids, branch x_i - x_j (m), "
         "the force on i split into normal and tangential parts (N), the overlap (m).")
      .def_property_readonly("kinetic_energy", [](T& h) { return h.observed().kinetic_energy(); }, "J")
      .def_property_readonly("contact_count", [](T& h) { return h.observed().contact_count(); });
}

// The scene text of System.build: its arguments are the scene file's tables.
std::string build_scene_text(const py::dict& run, const py::object& domain, const py::list& materials,
                             const py::object& contact, const py::list& walls, const py::object& particles,
                             const py::list& generate, const py::list& glued_layers, const py::object& output) {
  toml::table top;
  toml::value r = to_toml(run, "run");
  if (r.as_table().count("steps") == 0) r.as_table()["steps"] = toml::value(std::int64_t{0});
  top["run"] = std::move(r);
  if (!domain.is_none()) top["domain"] = to_toml(domain, "domain");
  top["material"] = tables_of(materials, "materials");
  if (!contact.is_none()) top["contact"] = to_toml(contact, "contact");
  if (!walls.empty()) top["wall"] = tables_of(walls, "walls");
  if (!particles.is_none()) {
    if (!py::isinstance<py::dict>(particles))
      throw py::type_error("System.build: particles must be a dict of arrays ({'position': ..., 'radius': ...})");
    top["particle"] = particle_tables(particles.cast<py::dict>());
  }
  if (!generate.empty()) top["generate"] = tables_of(generate, "generate");
  if (!glued_layers.empty()) top["glued_layer"] = tables_of(glued_layers, "glued_layers");
  if (!output.is_none()) top["output"] = to_toml(output, "output");
  return "# A scene written by quicksand.System.build (docs/scene-format.md)\n" +
         toml::format(toml::value(std::move(top)));
}

std::string material_names(const qs::MaterialTable& t) {
  std::string out;
  for (const auto& mat : t.materials()) out += (out.empty() ? "" : ", ") + mat.name;
  return out;
}

// Changes the contact coefficients of one material pair (two names) or of every pair
// (None), keeping the others; all values checked before any is applied.
void set_contact(qs::System& s, const py::object& materials, std::optional<double> friction,
                 std::optional<double> rolling_friction, std::optional<double> restitution,
                 std::optional<double> rolling_damping, const char* who) {
  qs::MaterialTable table = s.materials();
  const int n = table.ntypes();
  int a0 = 0, a1 = n - 1, only_b = -1;
  if (!materials.is_none()) {
    const auto names = materials.cast<std::vector<std::string>>();
    if (names.size() != 2) throw py::value_error(fmt::format("{}: materials must be two names, got {}", who, names.size()));
    int t[2];
    for (int k = 0; k < 2; ++k) {
      t[k] = table.find(names[static_cast<std::size_t>(k)]);
      if (t[k] < 0) {
        throw py::value_error(fmt::format("{}: no material named '{}' (the materials: {})", who,
                                          names[static_cast<std::size_t>(k)], material_names(table)));
      }
    }
    a0 = a1 = t[0];
    only_b = t[1];
  }
  for (int a = a0; a <= a1; ++a)
    for (int b = (only_b >= 0 ? only_b : a); b <= (only_b >= 0 ? only_b : n - 1); ++b) {
      qs::PairCoefficients c = table.pair(a, b);
      if (friction) c.friction = *friction;
      if (rolling_friction) c.rolling_friction = *rolling_friction;
      if (restitution) c.restitution = *restitution;
      if (rolling_damping) c.rolling_damping = *rolling_damping;
      table.set_pair(a, b, c);
    }
  try {
    table.validate();
  } catch (const qs::Error& e) {
    throw py::value_error(fmt::format("{}: {}", who, e.what()));
  }
  s.set_materials(std::move(table));
}

}  // namespace

PYBIND11_MODULE(quicksand, m) {
  m.doc() = "quicksand: a DEM engine for granular geomechanics (docs/python.md)";
  m.attr("__version__") = qs::engine_version();

  // qs::Error and its subclasses as Python exceptions, with the engine's messages.
  static py::exception<qs::Error> error(m, "Error");
  static py::exception<qs::InstabilityError> instability(m, "InstabilityError", error.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const qs::InstabilityError& e) {
      PyErr_SetString(instability.ptr(), e.what());
    } catch (const qs::Error& e) {
      PyErr_SetString(error.ptr(), e.what());
    } catch (const py::builtin_exception&) {
      throw;  // pybind11's own (ValueError, ...): its translator
    } catch (const py::error_already_set&) {
      throw;
    } catch (const std::bad_alloc&) {
      throw;  // MemoryError
    } catch (const std::exception& e) {
      // Anything else the engine's libraries throw (toml, filesystem, out_of_range): the
      // command line reports it as an error too (exit 3).
      PyErr_SetString(error.ptr(), e.what());
    }
  });

  m.def("set_threads", [](int n) {
        if (n < 1) throw py::value_error(fmt::format("set_threads: n must be >= 1, got {}", n));
        omp_set_num_threads(n);
      }, py::arg("n"), "OpenMP threads for the next steps (the results are the same bits for any count).");
  m.def("threads", [] { return omp_get_max_threads(); }, "OpenMP threads the next steps use.");

  py::class_<PySystem> system_cls(m, "System", "A simulation: particles, walls, box, materials, contact lists and the clock.");
  system_cls
      .def_static("from_scene", &PySystem::from_scene, py::arg("path"), py::arg("from_checkpoint") = "",
                  "Reads a scene file (as `quicksand run` does; `[run] from` or from_checkpoint starts it on a "
                  "checkpoint's state).")
      .def_static("from_scene_text", &PySystem::from_scene_text, py::arg("text"), py::arg("name") = "<python>",
                  py::arg("from_checkpoint") = "", "The same from TOML text (name: for messages).")
      .def_static("build", [](const py::dict& run, const py::object& domain, const py::list& materials,
                              const py::object& contact, const py::list& walls, const py::object& particles,
                              const py::list& generate, const py::list& glued_layers, const py::object& output) {
        return PySystem::from_scene_text(build_scene_text(run, domain, materials, contact, walls, particles, generate,
                                                          glued_layers, output), "System.build", "");
      }, py::kw_only(), py::arg("run"), py::arg("domain") = py::none(), py::arg("materials") = py::list(),
         py::arg("contact") = py::none(), py::arg("walls") = py::list(), py::arg("particles") = py::none(),
         py::arg("generate") = py::list(), py::arg("glued_layers") = py::list(), py::arg("output") = py::none(),
         "A System from Python values: the tables of a scene file (docs/scene-format.md) as dicts (run, domain, "
         "contact, output) and lists of dicts (materials, walls with their 'motion' segments, generate, "
         "glued_layers); particles as {key: array} with the keys of [[particle]] (position and radius required). "
         "Checked as a scene file is; run.steps defaults to 0.")
      .def_static("from_checkpoint", &PySystem::from_checkpoint, py::arg("path"),
                  "Reads a checkpoint of any command: advance() continues it exactly.")
      .def("setup", &PySystem::setup,
           "Validates the state and evaluates the forces at it; advance() calls it when it is due.")
      .def("advance", &PySystem::advance, py::arg("n") = 1,
           "n time steps (wall motion programs applied before each, as `quicksand run` does).")
      .def("run", &PySystem::advance, py::arg("n"), "The same as advance(n).")
      .def("write_checkpoint", &PySystem::write_checkpoint, py::arg("path"), py::arg("stage") = "python",
           "Writes the state atomically; System.from_checkpoint(path).advance(n) continues it bit for bit.")
      .def_property_readonly("stage", &PySystem::stage, "The stage of the checkpoint it was read from ('' else).")
      .def_property(
          "dt", [](const PySystem& h) { return h.sys().settings.dt; },
          [](PySystem& h, double dt) {
            if (!(dt > 0) || !std::isfinite(dt)) throw py::value_error(fmt::format("dt must be > 0, got {}", dt));
            h.sys().settings.dt = dt;
            h.require_setup();  // the time-step check runs in the set-up
          },
          "Time step, s. Setting it re-runs the set-up checks (the stable limit) before the next step.")
      .def_property(
          "skin", [](const PySystem& h) { return h.sys().settings.skin; },
          [](PySystem& h, double skin) {
            if (!(skin >= 0) || !std::isfinite(skin))
              throw py::value_error(fmt::format("skin must be >= 0 (0 = adaptive), got {}", skin));
            h.sys().settings.skin = skin;
            h.sys().settings.skin_auto = skin == 0.0;
            h.require_setup();  // new lists, and the wall-speed check at the new skin
          },
          "Verlet skin, m: that of the current lists. Setting a positive value fixes it, 0 makes it adaptive "
          "(chosen at every build from the motion, between 0.02 and 0.5 r_min); either re-runs the set-up (new "
          "lists) before the next step. The physics does not change, the rebuild cadence and the listed pairs do.")
      .def_property_readonly(
          "skin_auto", [](const PySystem& h) { return h.sys().settings.skin_auto; },
          "True when the skin is adaptive (the default of scene files and System.build).")
      .def_property(
          "parallel_min", [](const PySystem& h) { return h.sys().settings.parallel_min; },
          [](PySystem& h, std::int64_t n) {
            if (n < 0) throw py::value_error(fmt::format("parallel_min must be >= 0, got {}", n));
            h.sys().settings.parallel_min = n;
          },
          "Loops shorter than this stay on one thread (default 8192; 0: every loop threaded, for tests). "
          "No effect on the values.")
      // Views (no copy, read-only, memory order: a neighbour rebuild may reorder the
      // particles, so read ids together with the other arrays).
      .def_property_readonly("ids", [](py::object self) {
        return view<std::int64_t>(self.cast<PySystem&>().sys().particles.id, self); })
      .def_property_readonly("types", [](py::object self) {
        return view<std::int32_t>(self.cast<PySystem&>().sys().particles.type, self); })
      .def_property_readonly("radii", [](py::object self) {
        return view<double>(self.cast<PySystem&>().sys().particles.radius, self); })
      .def_property_readonly("masses", [](py::object self) {
        return view<double>(self.cast<PySystem&>().sys().particles.mass, self); })
      .def_property_readonly("glue", [](py::object self) {
        return view<std::int8_t>(self.cast<PySystem&>().sys().particles.glue, self); },
        "-1 free, -2 frozen, else the index of the wall the particle is glued to.")
      .def_property_readonly("positions", [](py::object self) {
        return view3(self.cast<PySystem&>().sys().particles.x, self); }, "(x, y, z) views, m")
      .def_property_readonly("velocities", [](py::object self) {
        return view3(self.cast<PySystem&>().sys().particles.v, self); }, "(vx, vy, vz) views, m/s")
      .def_property_readonly("spins", [](py::object self) {
        return view3(self.cast<PySystem&>().sys().particles.omega, self); }, "(wx, wy, wz) views, rad/s")
      .def_property_readonly("forces", [](py::object self) {
        return view3(self.cast<PySystem&>().sys().particles.force, self); }, "(fx, fy, fz) views, N")
      .def_property_readonly("torques", [](py::object self) {
        return view3(self.cast<PySystem&>().sys().particles.torque, self); }, "(tx, ty, tz) views, N m")
      .def("set_positions", [](PySystem& h, const py::array_t<double, py::array::c_style | py::array::forcecast>& a) {
        set_rows(h.sys().particles.x, a, "set_positions");
        h.require_setup();
      }, py::arg("xyz"), "(N, 3), memory order. The next step re-runs the set-up (checks, lists, forces).")
      .def("set_velocities", [](PySystem& h, const py::array_t<double, py::array::c_style | py::array::forcecast>& a) {
        set_rows(h.sys().particles.v, a, "set_velocities");
      }, py::arg("v"), "(N, 3), memory order, m/s.")
      .def("set_spins", [](PySystem& h, const py::array_t<double, py::array::c_style | py::array::forcecast>& a) {
        set_rows(h.sys().particles.omega, a, "set_spins");
      }, py::arg("w"), "(N, 3), memory order, rad/s.")
      .def("set_wall", [](PySystem& h, const std::string& name, std::optional<double> position,
                          std::optional<std::array<double, 3>> velocity) {
        qs::System& s = h.sys();
        const std::size_t wi = wall_index(s, name);
        qs::Wall& w = s.walls[wi];
        if (position) {
          if (!std::isfinite(*position)) throw py::value_error("set_wall: position must be finite");
          for (std::int8_t g : s.particles.glue)
            if (g == static_cast<std::int8_t>(wi))
              throw py::value_error(fmt::format("set_wall: '{}' carries glued particles, which would stay behind; "
                                                "move it by a velocity instead", name));
          w.position = *position;
          h.require_setup();
        }
        if (velocity) {
          const auto& v = *velocity;
          for (double c : v)
            if (!std::isfinite(c)) throw py::value_error("set_wall: velocity must be finite");
          // Before the first set-up the skin may still be 0 (resolved at set-up): the
          // set-up checks the wall speeds then.
          const double skin = s.skin_limit();
          const double limit = skin > 0 ? skin / (2.0 * s.settings.dt) : INFINITY;
          const double vn = v[static_cast<std::size_t>(w.axis)];
          if (std::fabs(vn) > limit)
            throw py::value_error(fmt::format("set_wall: '{}' would move {} m/s along its normal, above skin/(2 dt) "
                                              "= {} m/s (half the skin per step)", name, vn, limit));
          w.velocity = {v[0], v[1], v[2]};
        }
      }, py::arg("name"), py::arg("position") = py::none(), py::arg("velocity") = py::none(),
         "Moves a wall (the next step re-runs the set-up; refused for a wall with glued particles) and/or sets "
         "its velocity (m/s, a 3-vector). A wall with a motion program gets the program's velocity at every step.")
      .def("set_periodic_length", [](PySystem& h, const std::string& axis, double length) {
        const int a = axis_of(axis);
        h.setup();  // the skin and lists the checks below use
        qs::System& s = h.sys();
        const auto ua = static_cast<std::size_t>(a);
        if (!s.domain.periodic[ua])
          throw py::value_error(fmt::format("set_periodic_length: axis {} is not periodic", axis));
        if (!(length > 0) || !std::isfinite(length))
          throw py::value_error(fmt::format("set_periodic_length: length must be > 0, got {}", length));
        const double rmax = *std::max_element(s.particles.radius.begin(), s.particles.radius.end());
        const double skin = s.skin_limit();
        const double cut = 2.0 * (2.0 * rmax + skin);
        if (length <= cut)
          throw py::value_error(fmt::format("set_periodic_length: {} m along {} is not above twice the largest "
                                            "cut-off 2(2 r_max + skin) = {} m", length, axis, cut));
        const double change = std::fabs(length - s.domain.length(a));
        if (change > 0.5 * skin)
          throw py::value_error(fmt::format("set_periodic_length: a change of {} m along {} in one call is above "
                                            "half the skin ({} m): the affine remap would move particles past "
                                            "what the lists cover; change it in smaller steps", change, axis,
                                            0.5 * skin));
        s.set_periodic_length(a, length);
      }, py::arg("axis"), py::arg("length"),
         "Changes a periodic length, m, remapping the positions affinely (as the stress-controlled axes do); "
         "by at most half the skin per call.")
      .def("set_friction", [](PySystem& h, double mu, std::optional<double> rolling) {
        set_contact(h.sys(), py::none(), mu, rolling, std::nullopt, std::nullopt, "set_friction");
      }, py::arg("mu"), py::arg("rolling") = py::none(),
         "Sets the sliding (and, if given, rolling) friction of every material pair, as the protocols' stages do.")
      .def("set_contact", [](PySystem& h, py::object materials, std::optional<double> friction,
                             std::optional<double> rolling_friction, std::optional<double> restitution,
                             std::optional<double> rolling_damping) {
        set_contact(h.sys(), materials, friction, rolling_friction, restitution, rolling_damping, "set_contact");
      }, py::arg("materials") = py::none(), py::kw_only(), py::arg("friction") = py::none(),
         py::arg("rolling_friction") = py::none(), py::arg("restitution") = py::none(),
         py::arg("rolling_damping") = py::none(),
         "Sets the contact coefficients given (the keys of the scene's [contact]) of one material pair "
         "(materials=(a, b)) or of every pair (None); the others keep theirs.")
      .def("set_material", [](PySystem& h, const std::string& name, std::optional<double> density,
                              std::optional<double> youngs_modulus, std::optional<double> poisson_ratio) {
        qs::System& s = h.sys();
        const qs::MaterialTable& old = s.materials();
        const int t = old.find(name);
        if (t < 0) {
          throw py::value_error(fmt::format("set_material: no material named '{}' (the materials: {})", name,
                                            material_names(old)));
        }
        std::vector<qs::Material> mats = old.materials();
        qs::Material& mat = mats[static_cast<std::size_t>(t)];
        if (density) mat.density = *density;
        if (youngs_modulus) mat.youngs_modulus = *youngs_modulus;
        if (poisson_ratio) mat.poisson_ratio = *poisson_ratio;
        qs::MaterialTable table(mats, {});
        for (int a = 0; a < table.ntypes(); ++a)
          for (int b = 0; b < table.ntypes(); ++b) table.set_pair(a, b, old.pair(a, b));
        try {
          table.validate();
        } catch (const qs::Error& e) {
          throw py::value_error(fmt::format("set_material: {}", e.what()));
        }
        s.set_materials(std::move(table));
        if (density) {
          qs::Particles& p = s.particles;
          for (std::size_t i = 0; i < p.size(); ++i)
            if (p.type[i] == t) p.mass[i] = qs::sphere_mass(p.radius[i], *density);
        }
        h.require_setup();  // the stable time step depends on the moduli and the masses
      }, py::arg("name"), py::kw_only(), py::arg("density") = py::none(), py::arg("youngs_modulus") = py::none(),
         py::arg("poisson_ratio") = py::none(),
         "Changes a material's density (kg/m^3: its particles' masses follow), Young's modulus (Pa) or Poisson "
         "ratio; the next step re-runs the set-up (the time-step check).")
      .def_property_readonly("materials", [](const PySystem& h) {
        return dict_list(h.sys().materials().materials(), [](py::dict& d, const qs::Material& mat) {
          d["name"] = mat.name;
          d["density"] = mat.density;
          d["youngs_modulus"] = mat.youngs_modulus;
          d["poisson_ratio"] = mat.poisson_ratio;
        });
      }, "Each material's name, density (kg/m^3), Young's modulus (Pa) and Poisson ratio: copies, in type order.")
      .def("contact_coefficients", [](const PySystem& h, const std::string& a, const std::string& b) {
        const qs::MaterialTable& t = h.sys().materials();
        const int ta = t.find(a), tb = t.find(b);
        if (ta < 0 || tb < 0)
          throw py::value_error(fmt::format("contact_coefficients: no material named '{}' (the materials: {})",
                                            ta < 0 ? a : b, material_names(t)));
        const qs::PairCoefficients& c = t.pair(ta, tb);
        py::dict d;
        d["friction"] = c.friction;
        d["rolling_friction"] = c.rolling_friction;
        d["restitution"] = c.restitution;
        d["rolling_damping"] = c.rolling_damping;
        return d;
      }, py::arg("a"), py::arg("b"), "The contact coefficients of a material pair (a copy).")
      .def("memory_use", [](PySystem& h) {
        return dict_list(h.observed().memory_use(), [](py::dict& d, const qs::System::MemoryPart& part) {
          d["part"] = part.name;
          d["bytes"] = part.bytes;
          d["count"] = part.per;
          d["item"] = part.item;
        });
      }, "The bytes the System holds, by part (allocated capacity), with the count of what each part holds "
         "(particles, pairs, wall contacts).")
      .def_property_readonly("scene_text", &PySystem::scene_text,
                             "The scene (or case) text it was built or read from: the text its checkpoints keep. "
                             "For a System.build, a scene file `quicksand run` runs to the same bits.");
  add_observers(system_cls);

  py::class_<PyState> state_cls(m, "State",
                                "The System of a running preparation or shear test, as its callback sees it: "
                                "read-only copies, valid only during the call.");
  state_cls
      .def_property_readonly("positions", [](const PyState& h) {
        const auto& x = h.sys().particles.x;
        return py::make_tuple(copy(x[0]), copy(x[1]), copy(x[2])); }, "(x, y, z) copies, m")
      .def_property_readonly("velocities", [](const PyState& h) {
        const auto& v = h.sys().particles.v;
        return py::make_tuple(copy(v[0]), copy(v[1]), copy(v[2])); }, "(vx, vy, vz) copies, m/s")
      .def_property_readonly("ids", [](const PyState& h) { return copy(h.sys().particles.id); })
      .def_property_readonly("radii", [](const PyState& h) { return copy(h.sys().particles.radius); });
  add_observers(state_cls);

  m.def("prepare", [](const std::string& case_path, const std::string& out, int threads, bool overwrite, bool quiet,
                      py::object callback, std::int64_t every) {
        if (threads < 0) throw py::value_error(fmt::format("threads must be >= 0, got {}", threads));
        const qs::ControlHook hook = python_hook(callback, every);
        qs::protocols::CaseConfig c = qs::load_case(case_path);
        const std::string dir = out.empty() ? c.output : out;
        const QuietScope q(quiet);
        qs::run_prepare(std::move(c), out, threads, false, overwrite, hook);
        return (std::filesystem::path(dir) / "prepared.h5").string();
      }, py::arg("case"), py::arg("out") = "", py::arg("threads") = 0, py::arg("overwrite") = false,
      py::arg("quiet") = false, py::arg("callback") = py::none(), py::arg("every") = 0,
      "`quicksand prepare CASE`: the case's preparation (PA, PB or PC) with its checkpoints, sample.h5 and log; "
      "callback(state) at the control points, at most every `every` steps. Returns the path of prepared.h5.");
  m.def("shear", [](const std::string& case_path, const std::string& sample, double csr, const std::string& out,
                    int threads, bool overwrite, bool quiet, double cycles_after, py::object callback,
                    std::int64_t every) {
        if (threads < 0) throw py::value_error(fmt::format("threads must be >= 0, got {}", threads));
        if (csr != 0 && !(csr >= 1e-9 && csr <= 2.0)) throw py::value_error(fmt::format("csr must be in [1e-9, 2], got {}", csr));
        const qs::ControlHook hook = python_hook(callback, every);
        qs::protocols::CaseConfig c = qs::load_case(case_path);
        if (csr > 0) c.shear.csr = csr;
        if (cycles_after >= 0) c.shear.cycles_after_liquefaction = cycles_after;
        const std::string dir = out.empty() ? (std::filesystem::path(c.output) / fmt::format("csr-{:g}", c.shear.csr)).string() : out;
        const QuietScope q(quiet);
        qs::run_shear(std::move(c), sample, out, threads, overwrite, hook);
        return dir;
      }, py::arg("case"), py::arg("sample"), py::arg("csr") = 0.0, py::arg("out") = "", py::arg("threads") = 0,
      py::arg("overwrite") = false, py::arg("quiet") = false, py::arg("cycles_after_liquefaction") = -1.0,
      py::arg("callback") = py::none(), py::arg("every") = 0,
      "`quicksand shear CASE --from SAMPLE`: one constant-volume cyclic simple shear test (csr 0: the case's); "
      "callback(state) at the record points, at most every `every` steps. Returns the output folder "
      "(series.h5, series.csv, shear_end.h5).");

}
