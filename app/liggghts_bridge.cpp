#include "liggghts_bridge.hpp"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fmt/format.h>
#include <fmt/os.h>
#include <charconv>
#include <cmath>
#include <numbers>
#include <fstream>
#include <sstream>

#include "app/text_file.hpp"
#include "state/error.hpp"
#include "state/models.hpp"
#include "qs_revision.hpp"  // QS_GIT_REVISION, generated at build time

namespace qs {

namespace fs = std::filesystem;

namespace {

const WallProgram* program_of(const LiggghtsExport& opt, const Wall& w) {
  for (const WallProgram& p : opt.programs)
    if (p.wall == w.name) return &p;
  return nullptr;
}

// The equal-style expression of component a of a program's velocity as a function of
// LIGGGHTS' `step`: the step from n to n + 1 of the program is LIGGGHTS step n + 1 (its
// counter is advanced before fix move/mesh moves the mesh). The same arithmetic as
// WallProgram::velocity, in the same order.
std::string velocity_expression(const WallProgram& p, int a, double dt) {
  const auto len = p.lengths(dt);
  std::string e;
  std::int64_t start = 0;
  for (std::size_t k = 0; k < p.segments.size(); ++k) {
    const WallSegment& g = p.segments[k];
    std::string window = fmt::format("(step>{})", start);
    if (len[k] >= 0) window += fmt::format("*(step<={})", start + len[k]);
    std::string v;
    if (!g.sinusoid) {
      if (g.velocity[a] != 0.0) v = fmt::format("{:.17g}", g.velocity[a]);
    } else if (g.amplitude[a] != 0.0) {
      const double w = 2.0 * std::numbers::pi / g.period;
      v = fmt::format("{0:.17g}*(sin({1:.17g}*(step-{2})*{3:.17g}+{4:.17g})-sin({1:.17g}*(step-{5})*{3:.17g}+{4:.17g}))/"
                      "{3:.17g}",
                      g.amplitude[a], w, start, dt, g.phase, start + 1);
    }
    if (!v.empty()) e += (e.empty() ? "" : "+") + window + "*(" + v + ")";
    if (len[k] < 0) break;
    start += len[k];
  }
  return e.empty() ? "0" : e;
}

// One quad (two triangles) over the box across the wall's axis, at its position.
void write_wall_stl(const System& s, const Wall& w, const std::string& path) {
  const int a = w.axis, b = (a + 1) % 3, c = (a + 2) % 3;
  auto vertex = [&](double u, double v) {
    double x[3];
    x[a] = w.position;
    x[b] = u;
    x[c] = v;
    return fmt::format("      vertex {:.17g} {:.17g} {:.17g}\n", x[0], x[1], x[2]);
  };
  const double b0 = s.domain.lo[b], b1 = s.domain.hi[b], c0 = s.domain.lo[c], c1 = s.domain.hi[c];
  auto out = fmt::output_file(path);
  out.print("solid {}\n", w.name);
  const double n = w.normal_sign();
  const double corners[2][3][2] = {{{b0, c0}, {b1, c0}, {b1, c1}}, {{b0, c0}, {b1, c1}, {b0, c1}}};
  for (const auto& tri : corners) {
    double nx[3] = {0, 0, 0};
    nx[a] = n;
    out.print("  facet normal {} {} {}\n    outer loop\n", nx[0], nx[1], nx[2]);
    for (const auto& q : tri) out.print("{}", vertex(q[0], q[1]));
    out.print("    endloop\n  endfacet\n");
  }
  out.print("endsolid {}\n", w.name);
}

}  // namespace

void write_liggghts(const System& s, const std::string& dir, const LiggghtsExport& opt) {
  fs::create_directories(dir);
  const Particles& p = s.particles;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.glue[i] != kFree)
      throw Error("LIGGGHTS export: particle id " + std::to_string(p.id[i]) +
                  " is glued or frozen; the bridge does not export glued particles yet");
  for (const auto& w : s.walls)
    if (w.velocity[w.axis] != 0.0 && !program_of(opt, w))
      throw Error("LIGGGHTS export: wall '" + w.name +
                  "' moves along its normal; LIGGGHTS primitive walls cannot move (only 'shear'): give it a motion "
                  "program ([[wall.motion]]) to export it as a moving mesh");
  for (const WallProgram& prog : opt.programs)
    if (std::none_of(s.walls.begin(), s.walls.end(), [&](const Wall& w) { return w.name == prog.wall; }))
      throw Error("LIGGGHTS export: a motion program names no wall: '" + prog.wall + "'");
  const int nt = s.materials().ntypes();
  const char* ax = "xyz";

  {  // data file: all materials are atom types 1..nt (walls use theirs too)
    auto out = fmt::output_file((fs::path(dir) / opt.data_file).string());
    out.print("LIGGGHTS data file written by quicksand {} ({} particles)\n\n", QS_VERSION, p.size());
    out.print("{} atoms\n{} atom types\n\n", p.size(), nt);
    for (int a = 0; a < 3; ++a) out.print("{:.17g} {:.17g} {}lo {}hi\n", s.domain.lo[a], s.domain.hi[a], ax[a], ax[a]);
    // Rows in id order: LIGGGHTS then sums energies in the same order as we do.
    std::vector<std::size_t> order(p.size());
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::sort(order.begin(), order.end(), [&](auto a, auto b) { return p.id[a] < p.id[b]; });
    out.print("\nAtoms\n\n");
    for (auto i : order)
      out.print("{} {} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}\n", p.id[i], p.type[i] + 1, 2.0 * p.radius[i],
                s.materials().material(p.type[i]).density, p.x[0][i], p.x[1][i], p.x[2][i]);
    out.print("\nVelocities\n\n");
    for (auto i : order)
      out.print("{} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}\n", p.id[i], p.v[0][i], p.v[1][i], p.v[2][i],
                p.omega[0][i], p.omega[1][i], p.omega[2][i]);
  }

  auto out = fmt::output_file((fs::path(dir) / opt.input_file).string());
  const auto& st = s.settings;
  out.print("# LIGGGHTS 3.8.0 input written by quicksand {} (rev {}) -- the same scene as the engine's.\n", QS_VERSION,
            QS_GIT_REVISION);
  out.print("units si\natom_style granular\n");
  out.print("atom_modify map array sort 0 0.0\n");  // no spatial re-sorting: same summation order
  out.print("boundary {} {} {}\n", s.domain.periodic[0] ? "p" : "f", s.domain.periodic[1] ? "p" : "f",
            s.domain.periodic[2] ? "p" : "f");
  out.print("newton off\ncommunicate single vel yes\nprocessors {}\n", opt.processors);
  out.print("read_data {}\n", opt.data_file);
  // LIGGGHTS has a fixed skin only: an adaptive one's ceiling, the largest the run may use.
  if (st.skin_auto)
    out.print("# quicksand's skin is adaptive (now {:.6g} m); LIGGGHTS gets its ceiling, 0.5 r_min\n", st.skin);
  out.print("neighbor {:.17g} bin\nneigh_modify delay 0 every 1 check yes\n", s.skin_limit());
  out.print("hard_particles yes\n");
  auto per_type = [&](auto get) {
    std::string r;
    for (int t = 0; t < nt; ++t) r += fmt::format(" {:.17g}", get(s.materials().material(t)));
    return r;
  };
  auto per_pair = [&](auto get) {
    std::string r = fmt::format(" {}", nt);
    for (int a = 0; a < nt; ++a)
      for (int b = 0; b < nt; ++b) r += fmt::format(" {:.17g}", get(s.materials().pair(a, b)));
    return r;
  };
  out.print("fix m1 all property/global youngsModulus peratomtype{}\n",
            per_type([](const Material& m) { return m.youngs_modulus; }));
  out.print("fix m2 all property/global poissonsRatio peratomtype{}\n",
            per_type([](const Material& m) { return m.poisson_ratio; }));
  out.print("fix m3 all property/global coefficientRestitution peratomtypepair{}\n",
            per_pair([](const PairCoefficients& c) { return c.restitution; }));
  out.print("fix m4 all property/global coefficientFriction peratomtypepair{}\n",
            per_pair([](const PairCoefficients& c) { return c.friction; }));
  std::string model = "model hertz tangential history";
  const RollingModelInfo& rolling = describe(st.rolling);
  if (st.rolling != RollingModel::None) {
    model += std::string(" rolling_friction ") + rolling.liggghts;
    out.print("fix m5 all property/global coefficientRollingFriction peratomtypepair{}\n",
              per_pair([](const PairCoefficients& c) { return c.rolling_friction; }));
    if (rolling.damping)
      out.print("fix m6 all property/global coefficientRollingViscousDamping peratomtypepair{}\n",
                per_pair([](const PairCoefficients& c) { return c.rolling_damping; }));
    if (rolling.stiffness)
      out.print("fix m7 all property/global rollingStiffness scalar {:.17g}\n", st.rolling_stiffness);
  }
  out.print("pair_style gran {}\npair_coeff * *\n", model);
  out.print("timestep {:.17g}\n", st.dt);
  for (std::size_t w = 0; w < s.walls.size(); ++w) {
    const Wall& wl = s.walls[w];
    if (const WallProgram* prog = program_of(opt, wl)) {
      // A moving mesh: at rest at set-up, then the program's velocity from step 1 on.
      const std::string stl = "wall_" + wl.name + ".stl";
      write_wall_stl(s, wl, (fs::path(dir) / stl).string());
      for (int a = 0; a < 3; ++a)
        out.print("variable wall{}_v{} equal \"{}\"\n", w, ax[a], velocity_expression(*prog, a, st.dt));
      out.print("fix mesh{0} all mesh/surface file {1} type {2}\n", w, stl, wl.type + 1);
      out.print("fix wall{0} all wall/gran {1} mesh n_meshes 1 meshes mesh{0}\n", w, model);
      out.print("fix move{0} all move/mesh mesh mesh{0} linear/variable v_wall{0}_vx v_wall{0}_vy v_wall{0}_vz\n", w);
      continue;
    }
    std::string shear;
    for (int a = 0; a < 3; ++a) {
      if (a == wl.axis || wl.velocity[a] == 0.0) continue;
      if (!shear.empty())
        throw Error("LIGGGHTS export: wall '" + wl.name + "' moves along two tangential axes; 'shear' takes one");
      shear = fmt::format(" shear {} {:.17g}", ax[a], wl.velocity[a]);
    }
    out.print("fix wall{} all wall/gran {} primitive type {} {}plane {:.17g}{}\n", w, model, wl.type + 1, ax[wl.axis],
              wl.position, shear);
  }
  out.print("fix integr all nve/sphere\n");
  const Vec3 g = st.gravity;
  const double gmag = norm(g);
  if (gmag > 0.0)
    out.print("fix grav all gravity {:.17g} vector {:.17g} {:.17g} {:.17g}\n", gmag, g.x / gmag, g.y / gmag,
              g.z / gmag);
  out.print("compute erot all erotate/sphere\ncompute pv all pressure thermo_temp virial\n");
  out.print("thermo_style custom step atoms ke c_erot c_pv[1] c_pv[2] c_pv[3] c_pv[4] c_pv[5] c_pv[6] vol\n");
  out.print("thermo_modify format float %.17g norm no lost error\n");
  out.print("thermo {}\n", std::max<std::int64_t>(1, opt.thermo_every));
  if (opt.dump_every > 0) {
    out.print("dump d1 all custom {} {} id type x y z vx vy vz omegax omegay omegaz fx fy fz tqx tqy tqz radius\n",
              opt.dump_every, opt.dump_file);
    std::string f = "%d %d";
    for (int k = 0; k < 16; ++k) f += " %.17g";
    out.print("dump_modify d1 sort id format \"{}\"\n", f);
  }
  out.print("run {}\n", opt.steps);
}

void read_liggghts_data(const std::string& path, System& s) {
  cfg::check_regular_file(path, "LIGGGHTS data file", std::uintmax_t{1} << 30);
  std::ifstream in(path);
  if (!in) throw Error("cannot open LIGGGHTS data file '" + path + "'");
  std::string line;
  std::size_t lineno = 0;
  auto fail = [&](const std::string& why) -> void { throw Error(path + ":" + std::to_string(lineno) + ": " + why); };
  // Every token must be a number as a whole: "0.0014abc", "1.9" as a type and "1e3"
  // as a count are refused, not read as 0.0014, 1 and 1.
  auto integer = [&](const std::string& t) -> std::int64_t {
    std::int64_t v = 0;
    const char* begin = t.data() + (t.size() > 1 && t[0] == '+');  // stod's leading '+'
    const auto [end, ec] = std::from_chars(begin, t.data() + t.size(), v);
    if (ec != std::errc() || end != t.data() + t.size()) fail("'" + t + "' is not an integer");
    return v;
  };
  auto real = [&](const std::string& t) -> double {
    double v = 0;
    const char* begin = t.data() + (t.size() > 1 && t[0] == '+');
    const auto [end, ec] = std::from_chars(begin, t.data() + t.size(), v);
    if (ec != std::errc() || end != t.data() + t.size() || !std::isfinite(v))
      fail("'" + t + "' is not a finite number");
    return v;
  };
  std::int64_t natoms = -1;
  std::map<std::int64_t, std::size_t> row_of;
  const std::size_t first = s.particles.size();
  std::string section;
  std::getline(in, line);  // title
  ++lineno;
  while (std::getline(in, line)) {
    ++lineno;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::vector<std::string> w;
    for (std::string t; ls >> t;) w.push_back(t);
    if (w.empty()) continue;
    try {
      if (w.size() == 1 && (w[0] == "Atoms" || w[0] == "Velocities")) {
        section = w[0];
        continue;
      }
      if (section.empty()) {
        if (w.size() >= 2 && w[1] == "atoms")
          natoms = integer(w[0]);
        else if (w.size() >= 4 && w[2].size() == 3 && w[2][1] == 'l' && w[2][2] == 'o') {
          const int a = w[2][0] - 'x';
          if (a < 0 || a > 2) fail("unknown box line");
          s.domain.lo[static_cast<std::size_t>(a)] = real(w[0]);
          s.domain.hi[static_cast<std::size_t>(a)] = real(w[1]);
        }
        continue;
      }
      if (section == "Atoms") {
        if (w.size() < 7) fail("an Atoms line needs: id type diameter density x y z");
        const std::int64_t id = integer(w[0]);
        const std::int64_t type = integer(w[1]) - 1;
        if (type < 0 || type >= s.materials().ntypes())
          fail("atom type " + w[1] + " has no material (the scene defines " + std::to_string(s.materials().ntypes()) +
               ")");
        const double d = real(w[2]), rho = real(w[3]);
        if (!(d > 0)) fail("diameter must be > 0");
        if (!(rho > 0)) fail("density must be > 0");
        row_of[id] = s.particles.size();
        s.particles.add(id, static_cast<int>(type), 0.5 * d, rho, {real(w[4]), real(w[5]), real(w[6])});
      } else {
        if (w.size() < 7) fail("a Velocities line needs: id vx vy vz wx wy wz");
        auto it = row_of.find(integer(w[0]));
        if (it == row_of.end()) fail("velocity for unknown atom id " + w[0]);
        for (int a = 0; a < 3; ++a) {
          s.particles.v[a][it->second] = real(w[static_cast<std::size_t>(1 + a)]);
          s.particles.omega[a][it->second] = real(w[static_cast<std::size_t>(4 + a)]);
        }
      }
    } catch (const std::invalid_argument&) {
      fail("cannot read a number");
    } catch (const std::out_of_range&) {
      fail("number out of range");
    }
  }
  if (natoms >= 0 && static_cast<std::int64_t>(s.particles.size() - first) != natoms)
    throw Error(path + ": header says " + std::to_string(natoms) + " atoms, found " +
                std::to_string(s.particles.size() - first));
}

std::vector<DumpFrame> read_liggghts_dump(const std::string& path) {
  cfg::check_regular_file(path, "LIGGGHTS dump", std::uintmax_t{1} << 34);
  std::ifstream in(path);
  if (!in) throw Error("cannot open LIGGGHTS dump '" + path + "'");
  std::vector<DumpFrame> frames;
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("ITEM: TIMESTEP", 0) != 0) continue;
    DumpFrame f;
    std::getline(in, line);
    f.step = std::stoll(line);
    std::getline(in, line);  // ITEM: NUMBER OF ATOMS
    std::getline(in, line);
    const std::size_t n = std::stoul(line);
    for (int k = 0; k < 4; ++k) std::getline(in, line);  // box bounds
    std::getline(in, line);
    std::istringstream hdr(line.substr(std::string("ITEM: ATOMS").size()));
    std::vector<std::string> names;
    for (std::string w; hdr >> w;) names.push_back(w);
    for (const auto& nm : names) f.col[nm].reserve(n);
    for (std::size_t r = 0; r < n; ++r) {
      if (!std::getline(in, line)) throw Error("LIGGGHTS dump '" + path + "' is truncated");
      std::istringstream row(line);
      for (const auto& nm : names) {
        double v;
        row >> v;
        f.col[nm].push_back(v);
      }
    }
    frames.push_back(std::move(f));
  }
  return frames;
}

std::map<std::string, std::vector<double>> read_liggghts_thermo(const std::string& log_path) {
  std::ifstream in(log_path);
  if (!in) throw Error("cannot open LIGGGHTS log '" + log_path + "'");
  std::map<std::string, std::vector<double>> out;
  std::vector<std::string> names;
  std::string line;
  bool inside = false;
  while (std::getline(in, line)) {
    if (!inside) {
      const auto first = line.find_first_not_of(' ');
      if (first != std::string::npos && line.compare(first, 5, "Step ") == 0) {
        std::istringstream h(line);
        names.clear();
        for (std::string w; h >> w;) names.push_back(w);
        inside = true;
      }
      continue;
    }
    if (line.rfind("Loop time", 0) == 0) break;
    if (line.rfind("WARNING", 0) == 0) continue;
    std::istringstream row(line);
    std::vector<double> vals;
    for (double v; row >> v;) vals.push_back(v);
    if (vals.size() != names.size()) continue;
    for (std::size_t k = 0; k < names.size(); ++k) out[names[k]].push_back(vals[k]);
  }
  return out;
}

bool liggghts_available() { return std::system("command -v liggghts > /dev/null 2>&1") == 0; }

int run_liggghts(const std::string& dir, const std::string& input, const std::string& log) {
  const std::string cmd = "cd '" + dir + "' && liggghts -in '" + input + "' -log '" + log + "' > screen.txt 2>&1";
  const int rc = std::system(cmd.c_str());
  return rc;
}

}  // namespace qs
