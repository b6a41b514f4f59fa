#include "checkpoint_cmd.hpp"

#include <algorithm>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <map>
#include <memory>
#include <omp.h>
#include <sstream>
#include <toml.hpp>

#include "app/console.hpp"
#include "app/liggghts_bridge.hpp"
#include "app/output_folder.hpp"
#include "app/protocol_cmd.hpp"
#include "app/run.hpp"
#include "app/scene.hpp"
#include "app/toml_reader.hpp"
#include "checkpoint/config.hpp"
#include "state/error.hpp"
#include "qs_revision.hpp"  // QS_GIT_REVISION, generated at build time

namespace qs {

namespace fs = std::filesystem;

namespace {

std::map<std::string, ResumeHandler>& handlers() {
  static std::map<std::string, ResumeHandler> h = {
      {"run", [](const std::string& dir, const CheckpointInfo&, int threads) {
         RunOptions opt;
         opt.threads = threads;
         return resume_run(dir, opt);
       }}};
  return h;
}

const char* axis_name(int a) { return a == 0 ? "x" : (a == 1 ? "y" : "z"); }

// ---- import ---------------------------------------------------------------------------

double number_or(const toml::value& t, const std::string& table, const std::string& key, std::size_t k, double def) {
  if (!t.contains(table) || !t.at(table).is_table() || !t.at(table).contains(key)) return def;
  const auto& a = t.at(table).at(key);
  if (!a.is_array() || a.as_array().size() <= k) return def;
  const auto& x = a.as_array()[k];
  return x.is_floating() ? x.as_floating() : (x.is_integer() ? static_cast<double>(x.as_integer()) : def);
}

// The scene file's text, made loadable without particles of its own: the scene
// loader insists on at least one particle, so a scene that only gives materials,
// contact model, run settings and walls gets one placeholder (discarded on import).
std::string scene_for_import(const std::string& text, const std::string& path) {
  toml::value root = cfg::parse_toml(text, path);
  if (!root.is_table()) return text;
  if (root.contains("glued_layer"))
    throw Error(path + ": [[glued_layer]] is not supported by import (the data file's particles are imported free)");
  if (root.contains("particle") || root.contains("generate")) return text;
  std::string material;
  if (root.contains("material") && root.at("material").is_array() && !root.at("material").as_array().empty()) {
    const auto& m = root.at("material").as_array()[0];
    if (m.is_table() && m.contains("name") && m.at("name").is_string()) material = m.at("name").as_string().str;
  }
  double c[3];
  for (std::size_t a = 0; a < 3; ++a)
    c[a] = 0.5 * (number_or(root, "domain", "lo", a, 0.0) + number_or(root, "domain", "hi", a, 1.0));
  return text + fmt::format(
                    "\n# placeholder added by quicksand import\n[[particle]]\nradius = 1e-9\nposition = [{:.17g}, "
                    "{:.17g}, {:.17g}]\n{}",
                    c[0], c[1], c[2], material.empty() ? "" : "material = \"" + material + "\"\n");
}

struct ImportOptions {
  std::string data, out, scene, stage = "imported";
  bool compress = false;
};

int import_data(const ImportOptions& o) {
  const std::string text = cfg::read_text_file(o.scene, "scene file");
  Scene sc = parse_scene(scene_for_import(text, o.scene), o.scene);
  System& s = sc.system;
  s.particles = Particles{};
  read_liggghts_data(o.data, s);
  if (s.particles.size() == 0) throw Error(o.data + ": no atoms to import");
  for (const Wall& w : s.walls) {
    const auto a = static_cast<std::size_t>(w.axis);
    if (w.position < s.domain.lo[a] || w.position > s.domain.hi[a])
      throw Error(o.scene + ": wall '" + w.name + "' at " + axis_name(w.axis) + " = " +
                  fmt::format("{:.6g}", w.position) + " m lies outside the data file's box [" +
                  fmt::format("{:.6g}, {:.6g}", s.domain.lo[a], s.domain.hi[a]) + "]");
  }
  try {
    s.setup();  // validates (overlaps with walls, time step, periodic lengths) and evaluates the forces
  } catch (const Error& e) {
    throw Error("importing " + o.data + " with " + o.scene + ": " + e.what());
  }
  if (!s.dt_warning().empty()) fmt::print(stderr, "{}\n", s.dt_warning());
  CheckpointInfo info;
  info.stage = o.stage;
  info.engine_version = fmt::format("quicksand {} (rev {})", QS_VERSION, QS_GIT_REVISION);
  info.scene_text = text;
  info.protocol = {{"command", "import"}, {"data_file", o.data}, {"scene_source", o.scene}};
  WriteOptions wo;
  wo.compress = o.compress;
  write_checkpoint(s, o.out, info, wo);
  double rmin = s.particles.radius[0], rmax = rmin;
  for (const double r : s.particles.radius) {
    rmin = std::min(rmin, r);
    rmax = std::max(rmax, r);
  }
  fmt::print(
      "{}: {} particles (radius {:.6g} .. {:.6g} m), {} contacts, from {} with materials and settings of {}; "
      "{} written\n",
      o.out, s.particles.size(), rmin, rmax, s.contact_count(), o.data, o.scene, xdmf_path(o.out));
  return 0;
}

}  // namespace

void register_resume_handler(const std::string& command, ResumeHandler handler) {
  handlers()[command] = std::move(handler);
}

int resume(const std::string& dir_or_file, int threads) {
  std::string dir = dir_or_file;
  std::error_code ec;
  if (fs::is_regular_file(dir_or_file, ec)) {
    if (fs::path(dir_or_file).filename() != "checkpoint.h5")
      throw Error("resume takes an output directory (holding checkpoint.h5), not the file '" + dir_or_file + "'");
    dir = fs::path(dir_or_file).parent_path().string();
    if (dir.empty()) dir = ".";
  } else if (!fs::is_directory(dir_or_file, ec)) {
    throw Error("cannot resume '" + dir_or_file + "': no such directory");
  }
  const FolderLock lock(dir);  // two resumes of one folder would write over each other
  console::open_log(dir);
  const std::string path = run_checkpoint_path(dir);
  if (!fs::exists(path, ec))
    throw Error("cannot resume '" + dir + "': there is no " + path +
                " (the work stopped before its first checkpoint, or never wrote one: start it again)");
  System sys;
  CheckpointInfo info;
  read_checkpoint(path, sys, &info);
  const auto it = info.protocol.find("command");
  if (it == info.protocol.end() || it->second.empty())
    throw Error("checkpoint '" + path + "': no protocol key 'command'; it was not written by a resumable command");
  const auto h = handlers().find(it->second);
  if (h == handlers().end()) throw Error("resume of '" + it->second + "' checkpoints is not supported by this build");
  return h->second(dir, info, threads);
}

std::string describe_checkpoint(const std::string& path, bool exact) {
  System s;
  CheckpointInfo info;
  read_checkpoint(path, s, &info);
  const std::string hash = checkpoint_hash(path);
  std::string out;
  auto line = [&](const std::string& l) { out += l + "\n"; };
  line(fmt::format("{}: quicksand checkpoint, format {}, written by {}", path, info.format_version,
                   info.engine_version.empty() ? "(unknown)" : info.engine_version));
  line(fmt::format("  stage '{}', step {}, time {:.9g} s, dt {:.6g} s", info.stage, s.step, s.time, s.settings.dt));
  line(fmt::format("  hash {}, parent {}", hash, info.parent_hash.empty() ? "(none)" : info.parent_hash));
  line(fmt::format("  scene {} ({} bytes)", scene_hash(info.scene_text), info.scene_text.size()));
  std::string box = "  box";
  for (int a = 0; a < 3; ++a)
    box += fmt::format("{} {} [{:.9g}, {:.9g}]", a ? "," : "", axis_name(a), s.domain.lo[static_cast<std::size_t>(a)],
                       s.domain.hi[static_cast<std::size_t>(a)]);
  std::string per;
  for (int a = 0; a < 3; ++a)
    if (s.domain.periodic[static_cast<std::size_t>(a)]) per += std::string(per.empty() ? "" : " ") + axis_name(a);
  line(box + " m; periodic: " + (per.empty() ? "none" : per));
  for (const Wall& w : s.walls)
    line(fmt::format(
        "  wall '{}': {} {}, position {:.9g} m, velocity ({:.6g}, {:.6g}, {:.6g}) m/s, force ({:.6g}, "
        "{:.6g}, {:.6g}) N, material {}",
        w.name, axis_name(w.axis), w.upper ? "upper" : "lower", w.position, w.velocity.x, w.velocity.y, w.velocity.z,
        w.force.x, w.force.y, w.force.z, w.type < s.materials().ntypes() ? s.materials().material(w.type).name : "?"));
  const Particles& p = s.particles;
  std::size_t glued = 0, frozen = 0;
  double rmin = p.size() ? p.radius[0] : 0.0, rmax = rmin;
  for (std::size_t i = 0; i < p.size(); ++i) {
    glued += p.glue[i] >= 0;
    frozen += p.glue[i] == kFrozen;
    rmin = std::min(rmin, p.radius[i]);
    rmax = std::max(rmax, p.radius[i]);
  }
  std::string mats;
  for (const auto& m : s.materials().materials()) mats += (mats.empty() ? "" : ", ") + m.name;
  line(fmt::format("  particles {} ({} free, {} glued, {} frozen), radius {:.6g} .. {:.6g} m; materials: {}", p.size(),
                   p.size() - glued - frozen, glued, frozen, rmin, rmax, mats));
  line(fmt::format("  contacts {} touching of {} listed pairs, wall contacts {} of {}; history lifetime {}, rolling {}",
                   s.contact_count(), s.pairs.i.size(), s.wall_contact_count(), s.wall_contacts.wall.size(),
                   s.settings.lifetime == HistoryLifetime::Contact ? "contact" : "liggghts",
                   to_string(s.settings.rolling)));
  std::string proto;
  for (const auto& [k, v] : info.protocol) {
    std::string shown = v;
    // The protocol state keeps doubles as exact hex floats ("0x1.86ap+16"); shown as
    // decimals unless --exact.
    if (!exact && v.size() > 2 && (v.rfind("0x", 0) == 0 || v.rfind("-0x", 0) == 0) && v.find('p') != std::string::npos) {
      char* end = nullptr;
      const double d = std::strtod(v.c_str(), &end);
      if (end && *end == '\0') shown = fmt::format("{:.10g}", d);
    }
    if (!exact && shown.size() > 60) shown = shown.substr(0, 57) + "...";
    proto += (proto.empty() ? "" : ", ") + k + "=" + shown;
  }
  line("  protocol: " + (proto.empty() ? std::string("(none)") : proto));
  return out;
}

void add_checkpoint_commands(CLI::App& app, int& exit_code) {
  auto info_path = std::make_shared<std::string>();
  auto* info = app.add_subcommand("info",
                                  "Describe a checkpoint (format, stage, lineage, step, box, walls, particles, "
                                  "contacts, protocol state); refuses a damaged file");
  info->add_option("checkpoint", *info_path, "Checkpoint file (.h5)")->required();
  auto exact = std::make_shared<bool>(false);
  info->add_flag("--exact", *exact,
                 "Show the protocol state as stored: doubles as exact hex floats, long values in full (default: "
                 "decimals to 10 digits, long values cut at 60 characters)");
  info->callback([info_path, exact, &exit_code] {
    fmt::print("{}", describe_checkpoint(*info_path, *exact));
    exit_code = 0;
  });

  auto io = std::make_shared<ImportOptions>();
  auto* imp = app.add_subcommand("import",
                                 "Make a starting-state checkpoint from a LIGGGHTS data file (needs a "
                                 "scene file for materials and settings)");
  imp->footer(
      "The data file (atom_style granular: 'id type diameter density x y z' Atoms, optional Velocities) gives the "
      "particles and the box. It has no elastic constants, contact coefficients, time step or walls: the scene file "
      "gives those: materials (atom type t = the scene's t-th [[material]]), [contact], [run] settings (dt is checked "
      "against the imported radii), periodic flags and walls. The scene's own [[particle]]/[[generate]] are ignored "
      "(it may have none); [[glued_layer]] is refused (imported particles are free). Masses come from the data "
      "file's densities. The checkpoint has stage 'imported' (--stage), the scene text, and is set up (forces "
      "evaluated), ready for a protocol to start from.");
  imp->add_option("data", io->data, "LIGGGHTS data file")->required();
  imp->add_option("--scene", io->scene, "Scene file (TOML) with the materials and settings")->required();
  imp->add_option("--out", io->out, "Checkpoint to write (an .xdmf is written beside it)")->required();
  imp->add_option("--stage", io->stage, "Stage name stored in the checkpoint")->capture_default_str();
  imp->add_flag("--compress", io->compress, "Shuffle + deflate the datasets");
  imp->callback([io, &exit_code] {
    std::error_code ec;
    if (!fs::exists(io->data, ec)) throw Error("LIGGGHTS data file '" + io->data + "' does not exist");
    if (!fs::exists(io->scene, ec)) throw Error("scene file '" + io->scene + "' does not exist");
    exit_code = import_data(*io);
  });

  auto dir = std::make_shared<std::string>();
  auto threads = std::make_shared<int>(0);
  auto* res = app.add_subcommand("resume",
                                 "Continue the work in an output directory from its checkpoint.h5 to the end; "
                                 "the outputs end as if never interrupted, bit for bit");
  res->footer(
      "Folders it resumes (the checkpoint's protocol key 'command' says which):\n"
      "  run      a `quicksand run` folder: checkpoint.h5 written every [output] checkpoint_every steps or "
      "checkpoint_minutes, at SIGTERM/SIGINT and at the end; thermo.csv is cut back to the checkpoint and "
      "continued.\n"
      "  prepare  a `quicksand prepare` folder: checkpoint.h5 written at every stage end, every [output] "
      "checkpoint_every steps or checkpoint_minutes (default 30), at SIGTERM/SIGINT and when a stage fails "
      "to converge; the preparation continues in its stage.\n"
      "  shear    a `quicksand shear` (or sweep or campaign case) folder: checkpoint.h5 written likewise; "
      "series.h5/.csv are cut back to the checkpoint and continued.\n"
      "A finished run, preparation or test is left as it is. The folder is locked while it runs; what it prints "
      "is appended to DIR/log.txt.");
  res->add_option("dir", *dir, "Output directory of the interrupted run")->required();
  res->add_option("--threads,-t", *threads,
                  "OpenMP threads (default: OMP_NUM_THREADS or all cores); results are "
                  "bitwise the same for any count")
      ->check(CLI::PositiveNumber);
  add_progress_options(res);  // a preparation's or shear test's progress
  res->callback([dir, threads, &exit_code] { exit_code = resume(*dir, *threads); });
}

}  // namespace qs
