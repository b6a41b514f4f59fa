#include "run.hpp"

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <fmt/format.h>
#include <omp.h>
#include <unistd.h>

#include "kernels/kernels.hpp"

#include "app/console.hpp"
#include "app/liggghts_bridge.hpp"
#include "app/spawn.hpp"
#include "app/text_file.hpp"
#include "checkpoint/checkpoint.hpp"
#include "checkpoint/dump.hpp"
#include "protocols/runner.hpp"
#include "state/error.hpp"
#include "qs_revision.hpp"  // QS_GIT_REVISION, generated at build time

namespace qs {

namespace fs = std::filesystem;

void write_thermo_header(std::FILE* f, const System& s) {
  fmt::print(f, "step,time,ke,ke_rot,contacts,wall_contacts");
  const char* ax = "xyz";
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) fmt::print(f, ",sigma_{}{}", ax[a], ax[b]);
  for (const auto& w : s.walls) fmt::print(f, ",{0}_fx,{0}_fy,{0}_fz,{0}_pos", w.name);
  fmt::print(f, "\n");
}

void write_thermo_row(std::FILE* f, const System& s) {
  fmt::print(f, "{},{:.17g},{:.17g},{:.17g},{},{}", s.step, s.time, s.kinetic_energy(), s.rotational_energy(),
             s.contact_count(), s.wall_contact_count());
  const Mat3 sig = s.contact_stress();
  for (const auto& row : sig)
    for (double v : row) fmt::print(f, ",{:.17g}", v);
  for (const auto& w : s.walls)
    fmt::print(f, ",{:.17g},{:.17g},{:.17g},{:.17g}", w.force.x, w.force.y, w.force.z, w.position);
  fmt::print(f, "\n");
}

namespace {

// The per-phase timing table: printed at the end of every run and stored beside the
// other outputs, so users see where time goes without a profiler.
void write_profile(const System& s, double wall_seconds, double io_seconds, std::int64_t steps, int threads,
                   const std::string& path) {
  const PhaseTimes& t = s.times;
  const double other = std::max(0.0, wall_seconds - t.total() - io_seconds);
  const std::pair<const char*, double> rows[] = {{"neighbour build and sort", t.neighbor},
                                                 {"pair kernel", t.pair},
                                                 {"wall kernel", t.wall},
                                                 {"gather + second kick", t.gather},
                                                 {"integration", t.integrate},
                                                 {"stability guards", t.guards},
                                                 {"output (I/O)", io_seconds},
                                                 {"other", other}};
  const double ps =
      wall_seconds > 0 ? static_cast<double>(s.particles.size()) * static_cast<double>(steps) / wall_seconds : 0.0;
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw Error("cannot write '" + path + "'");
  fmt::print(f, "phase,seconds,percent\n");
  for (const auto& [name, sec] : rows)
    fmt::print(f, "{},{:.6f},{:.2f}\n", name, sec, wall_seconds > 0 ? 100 * sec / wall_seconds : 0.0);
  fmt::print(f, "total,{:.6f},100\n", wall_seconds);
  fmt::print(f, "# particles {} steps {} threads {} kernel {} particle_steps_per_s {:.6g}\n", s.particles.size(), steps,
             threads, s.settings.kernel == KernelFlavour::Simd ? simd_arch_name() : "scalar", ps);
  std::fclose(f);
  console::print("{:<26}{:>10}{:>8}\n", "phase", "seconds", "%");
  for (const auto& [name, sec] : rows)
    console::print("{:<26}{:>10.3f}{:>8.1f}\n", name, sec, wall_seconds > 0 ? 100 * sec / wall_seconds : 0.0);
  console::print("{:<26}{:>10.3f}{:>8.1f}\n", "total", wall_seconds, 100.0);
  console::print("{:.3g} particle-steps/s on {} thread(s), kernel {}\n", ps, threads,
             s.settings.kernel == KernelFlavour::Simd ? simd_arch_name() : "scalar");
}

std::string thermo_header(const System& s) {
  char* buf = nullptr;
  std::size_t len = 0;
  std::FILE* f = open_memstream(&buf, &len);
  if (!f) throw Error("out of memory");
  write_thermo_header(f, s);
  std::fclose(f);
  std::string h(buf, len);
  std::free(buf);
  return h;
}

// Written beside the final outputs: tmp + rename, so that a kill never leaves half a file.
void write_final_particles(const System& s, const std::string& path) {
  const std::string tmp = path + ".tmp";
  std::FILE* fp = std::fopen(tmp.c_str(), "w");
  if (!fp) throw Error("cannot write '" + tmp + "'");
  fmt::print(fp, "id,type,radius,glue,x,y,z,vx,vy,vz,wx,wy,wz\n");
  const Particles& p = s.particles;
  // %.17g: every double reads back to the same bits, so files compare bitwise.
  for (std::size_t i = 0; i < p.size(); ++i)
    fmt::print(fp, "{},{},{:.17g},{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n",
               p.id[i], p.type[i], p.radius[i], static_cast<int>(p.glue[i]), p.x[0][i], p.x[1][i], p.x[2][i], p.v[0][i],
               p.v[1][i], p.v[2][i], p.omega[0][i], p.omega[1][i], p.omega[2][i]);
  if (std::fclose(fp) != 0) throw Error("cannot write '" + tmp + "'");
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw Error("cannot rename '" + tmp + "' to '" + path + "': " + ec.message());
}

// What a run carries besides the System: where it goes and what it stores.
struct RunContext {
  std::string dir;
  std::int64_t target = 0;  // the step to reach
  std::string scene_text;
  std::string parent_hash;
  std::string from;  // the checkpoint the run started from ("" = the scene's own particles)
  bool resumed = false;
  std::int64_t start = 0;  // the run's first step: wall programs count from it
  ResolvedPrograms programs;
};

DumpSeries dump_series(const Scene& sc, const RunContext& ctx) {
  return DumpSeries(ctx.dir, {sc.output.dump_every, sc.output.dump_contacts}, !ctx.resumed, sc.system.step);
}

// Makes thermo.csv durable up to now and checkpoints the run there.
void checkpoint_run(const System& s, const Scene& sc, const RunContext& ctx, std::FILE* th,
                    const std::string& thermo_path) {
  if (std::fflush(th) != 0 || ::fsync(fileno(th)) != 0) throw Error("cannot flush '" + thermo_path + "'");
  const long bytes = std::ftell(th);
  if (bytes < 0) throw Error("cannot tell the length of '" + thermo_path + "'");
  CheckpointInfo info;
  info.stage = "run";
  info.engine_version = engine_version();
  info.scene_text = ctx.scene_text;
  info.parent_hash = ctx.parent_hash;
  info.protocol = {{"command", "run"},
                   {"steps", std::to_string(ctx.target)},
                   {"thermo_bytes", std::to_string(bytes)},
                   {"scene_source", sc.source}};
  if (!ctx.from.empty()) info.protocol["from"] = ctx.from;
  info.protocol["start_step"] = std::to_string(ctx.start);
  WriteOptions wo;
  wo.compress = sc.output.checkpoint_compress;
  write_checkpoint(s, run_checkpoint_path(ctx.dir), info, wo);
}

// The time loop from the current step to ctx.target, with thermo rows, periodic
// checkpoints, the profile, the final particles and the final checkpoint. `th` is
// open for appending, the rows up to the current step already in it.
int run_loop(Scene& scene, const RunContext& ctx, std::FILE* th,
             const std::string& thermo_path) {
  System& s = scene.system;
  const auto& out = scene.output;
  const int threads = omp_get_max_threads();
  s.times = {};
  double io = 0.0;
  const std::int64_t first = s.step, nsteps = ctx.target - s.step;
  const double tick = console::tick_seconds();
  const auto t0 = std::chrono::steady_clock::now();
  auto last = t0, last_ckpt = t0;
  std::int64_t checkpoints = 0;
  const StopSignals graceful(protocols::request_stop);
  DumpSeries dumps = dump_series(scene, ctx);
  dumps.maybe_write(s);  // the first frame of a fresh run (a resume has it)
  while (s.step < ctx.target) {
    apply_programs(s, ctx.programs, ctx.start);
    s.advance();
    if (dumps.enabled() && s.step % out.dump_every == 0) {
      const auto t_io = std::chrono::steady_clock::now();
      dumps.write(s);
      io += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_io).count();
    }
    const bool end = s.step == ctx.target;
    if ((out.thermo_every > 0 && s.step % out.thermo_every == 0) || end) {
      const auto t_io = std::chrono::steady_clock::now();
      write_thermo_row(th, s);
      io += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_io).count();
    }
    if (!end && (out.checkpoint_every > 0 || out.checkpoint_minutes > 0)) {
      const auto now = std::chrono::steady_clock::now();
      const bool by_steps = out.checkpoint_every > 0 && s.step % out.checkpoint_every == 0;
      const bool by_time = out.checkpoint_minutes > 0 &&
                           std::chrono::duration<double>(now - last_ckpt).count() >= 60.0 * out.checkpoint_minutes;
      if (by_steps || by_time) {
        checkpoint_run(s, scene, ctx, th, thermo_path);
        ++checkpoints;
        last_ckpt = std::chrono::steady_clock::now();
        io += std::chrono::duration<double>(last_ckpt - now).count();
      }
    }
    if (!end) {
      if (const int sig = protocols::stop_requested()) {
        // SIGTERM (a batch limit, `kill`) or Ctrl-C: checkpoint here, so resume continues exactly.
        checkpoint_run(s, scene, ctx, th, thermo_path);
        console::end_progress();
        throw Interrupted(fmt::format("stopped by signal {} at step {} of {}; {} written (`quicksand resume {}` "
                                      "continues)",
                                      sig, s.step, ctx.target, run_checkpoint_path(ctx.dir), ctx.dir),
                          sig);
      }
    }
    if ((s.step & 63) == 0) {
      const auto now = std::chrono::steady_clock::now();
      if (std::chrono::duration<double>(now - last).count() >= tick) {
        last = now;
        const double el = std::chrono::duration<double>(now - t0).count();
        const double sps = static_cast<double>(s.step - first) / el;
        console::progress(fmt::format(
            "run | step {}/{} ({:.1f}%) | t {:.4g} s | KE {:.4g} J | {} contacts | {:.0f} steps/s | ETA {}", s.step,
            ctx.target, 100.0 * static_cast<double>(s.step) / static_cast<double>(ctx.target), s.time,
            s.kinetic_energy(), s.contact_count(), sps,
            console::duration(static_cast<double>(ctx.target - s.step) / sps)));
      }
    }
  }
  if (std::fflush(th) != 0) throw Error("cannot write '" + thermo_path + "'");
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  console::end_progress();
  write_profile(s, el, io, nsteps, threads, (fs::path(ctx.dir) / "profile.csv").string());
  write_final_particles(s, (fs::path(ctx.dir) / "final_particles.csv").string());
  // Last: a run killed before this point resumes from its previous checkpoint and
  // writes the same final files again.
  checkpoint_run(s, scene, ctx, th, thermo_path);
  std::fclose(th);

  {
    const double ps = el > 0 ? static_cast<double>(s.particles.size()) * static_cast<double>(nsteps) / el : 0.0;
    if (ctx.resumed)
      console::print("done: resumed at step {}, {} steps to step {} in {:.3f} s ({:.3g} particle-steps/s), ", first, nsteps,
                 ctx.target, el, ps);
    else
      console::print("done: {} steps in {:.3f} s ({:.3g} particle-steps/s), ", nsteps, el, ps);
    console::print("{} neighbour builds, {} contacts, KE = {:.6g} J\n", s.neighbor_stats.builds, s.contact_count(),
               s.kinetic_energy());
    console::print("outputs in {}/ (thermo.csv, final_particles.csv, profile.csv, checkpoint.h5{}{}{})\n", ctx.dir,
               checkpoints ? fmt::format(" written {} times before the end", checkpoints) : "",
               dumps.enabled() ? fmt::format(", dump.xdmf with {} frames in dump/", dumps.frames()) : "",
               out.liggghts && !ctx.resumed ? ", liggghts/" : "");
  }
  return 0;
}

}  // namespace

std::int64_t protocol_int(const CheckpointInfo& info, const std::string& key, const std::string& path) {
  const auto it = info.protocol.find(key);
  if (it == info.protocol.end()) throw Error("checkpoint '" + path + "': protocol key '" + key + "' is missing");
  try {
    std::size_t used = 0;
    const long long v = std::stoll(it->second, &used);
    if (used != it->second.size() || v < 0) throw std::invalid_argument("");
    return v;
  } catch (const std::exception&) {
    throw Error("checkpoint '" + path + "': protocol key '" + key + "' is not a count: '" + it->second + "'");
  }
}

std::string engine_version() { return fmt::format("quicksand {} (rev {})", QS_VERSION, QS_GIT_REVISION); }

ResolvedPrograms resolve_programs(const Scene& sc) {
  const System& s = sc.system;
  ResolvedPrograms out;
  for (const WallProgram& p : sc.programs) {
    std::size_t w = 0;
    while (w < s.walls.size() && s.walls[w].name != p.wall) ++w;
    if (w == s.walls.size()) throw Error(sc.source + ": a motion program names no wall of the run: '" + p.wall + "'");
    p.lengths(s.settings.dt);  // throws on a segment of no step
    const int a = s.walls[w].axis;
    const double limit = s.skin_limit() / (2.0 * s.settings.dt), v = p.max_speed(a);
    if (v > limit)
      throw Error(fmt::format("{}: wall '{}': its motion program reaches {} m/s along its normal, above the limit "
                              "skin/(2 dt) = {} m/s (a wall may move at most half the skin per step); slow it, or "
                              "reduce dt, or enlarge skin",
                              sc.source, p.wall, v, limit));
    out.emplace_back(w, &p);
  }
  return out;
}

void apply_programs(System& s, const ResolvedPrograms& programs, std::int64_t start) {
  for (const auto& [w, p] : programs) s.walls[w].velocity = p->velocity(s.step - start, s.settings.dt);
}

std::string run_checkpoint_path(const std::string& dir) { return (fs::path(dir) / "checkpoint.h5").string(); }

int run_scene(Scene& scene, const RunOptions& opt) {
  System& s = scene.system;
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
  const auto& out = scene.output;
  RunContext ctx;
  ctx.dir = out.directory;
  ctx.scene_text = opt.scene_text.empty() ? cfg::read_text_file(scene.source, "scene file") : opt.scene_text;
  fs::create_directories(out.directory);
  console::open_log(out.directory);
  if (opt.start) {
    const StartState& st = *opt.start;
    ctx.from = fs::absolute(st.path).lexically_normal().string();  // resume reads the scene the same way
    ctx.parent_hash = st.hash;
    console::print("starting from {} (stage '{}', step {}, t = {:.6g} s, {} particles, {} contacts; written by {})\n",
                   st.path, st.info.stage, s.step, s.time, s.particles.size(), s.contact_count(),
                   st.info.engine_version);
    for (const auto& k : st.kept) console::print("  kept from the checkpoint: {}\n", k);
    for (const auto& c : st.changed) console::print("  changed: {}\n", c);
    for (const auto& g : st.glued) console::print("  {}\n", g);
    if (st.continues())
      console::print("  the scene keeps the checkpoint's settings: the state continues exactly, without a set-up "
                     "pass\n");
    else
      console::print("  a set-up pass evaluates the forces at the state under the scene's settings\n");
    if (out.liggghts)
      console::warn("WARNING: output.liggghts exports the particles of the state, not its contact histories: the "
                    "LIGGGHTS twin of a run from a checkpoint starts with fresh contacts");
  }
  if (!opt.start || !opt.start->continues()) s.setup();  // else restored as set up; programmed walls rest at set-up
  ctx.start = s.step;
  ctx.target = s.step + scene.steps;
  ctx.programs = resolve_programs(scene);
  for (const WallProgram& p : scene.programs) console::print("wall '{}' moves by its program: {}\n", p.wall, p.describe());
  if (!s.dt_warning().empty()) console::warn(s.dt_warning());
  const TimeStepEstimate e = s.estimate_time_step();
  console::print(
        "quicksand {}: {} particles, {} walls, dt = {:.4g} s ({:.1f}% of Rayleigh {:.4g} s, {:.1f}% of Hertz "
        "{:.4g} s), skin = {:.4g} m{}, {} steps\n",
        QS_VERSION, s.particles.size(), s.walls.size(), s.settings.dt, 100 * s.settings.dt / e.rayleigh, e.rayleigh,
        100 * s.settings.dt / e.hertz, e.hertz, s.settings.skin,
        s.settings.skin_auto ? " (adaptive)" : "", scene.steps);

  if (out.liggghts) {
    LiggghtsExport le;
    le.steps = scene.steps;
    le.thermo_every = out.thermo_every > 0 ? out.thermo_every : std::max<std::int64_t>(1, scene.steps);
    le.dump_every = out.liggghts_dump_every > 0 ? out.liggghts_dump_every : le.thermo_every;
    le.programs = scene.programs;
    write_liggghts(s, (fs::path(out.directory) / "liggghts").string(), le);
  }

  const std::string thermo_path = (fs::path(out.directory) / "thermo.csv").string();
  std::FILE* th = std::fopen(thermo_path.c_str(), "w");
  if (!th) throw Error("cannot write '" + thermo_path + "'");
  write_thermo_header(th, s);
  write_thermo_row(th, s);
  try {
    return run_loop(scene, ctx, th, thermo_path);
  } catch (...) {
    std::fclose(th);
    throw;
  }
}

int resume_run(const std::string& dir, const RunOptions& opt) {
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
  const std::string path = run_checkpoint_path(dir);
  System sys;
  CheckpointInfo info;
  read_checkpoint(path, sys, &info);
  CheckpointExpectation want;
  want.stage_prefix = "run";
  want.command = "run";
  expect_checkpoint(path, info, want);
  const std::int64_t target = protocol_int(info, "steps", path);
  const std::int64_t bytes = protocol_int(info, "thermo_bytes", path);
  if (sys.step > target)
    throw Error("checkpoint '" + path + "': step " + std::to_string(sys.step) + " is beyond the run's last step " +
                std::to_string(target));
  Scene scene;
  const auto from = info.protocol.find("from");
  try {
    // A run from a checkpoint: its scene gives no particles and reads on a base state.
    scene = parse_scene(info.scene_text, path + ":/scene", from != info.protocol.end() ? &sys : nullptr);
  } catch (const Error& e) {
    throw Error("checkpoint '" + path + "': the stored scene does not load: " + e.what());
  }
  auto it = info.protocol.find("scene_source");
  if (it != info.protocol.end()) scene.source = it->second;
  scene.system = std::move(sys);
  scene.output.directory = dir;
  scene.glued_layers.clear();  // applied when the run started; the state has them

  // thermo.csv back to its state at the checkpoint.
  const std::string thermo_path = (fs::path(dir) / "thermo.csv").string();
  std::error_code ec;
  const auto size = fs::file_size(thermo_path, ec);
  if (ec) throw Error("cannot resume in '" + dir + "': " + thermo_path + " is missing (" + ec.message() + ")");
  if (size < static_cast<std::uintmax_t>(bytes))
    throw Error("cannot resume in '" + dir + "': " + thermo_path + " has " + std::to_string(size) +
                " bytes, fewer than the " + std::to_string(bytes) + " it had at the checkpoint");
  const std::string header = thermo_header(scene.system);
  {
    std::ifstream in(thermo_path, std::ios::binary);
    std::string first(header.size(), '\0');
    in.read(first.data(), static_cast<std::streamsize>(first.size()));
    if (!in || first != header)
      throw Error("cannot resume in '" + dir + "': " + thermo_path + " does not start with the header of this run");
  }
  fs::resize_file(thermo_path, static_cast<std::uintmax_t>(bytes), ec);
  if (ec) throw Error("cannot cut " + thermo_path + " back to its checkpoint length: " + ec.message());
  std::FILE* th = std::fopen(thermo_path.c_str(), "a");
  if (!th) throw Error("cannot append to '" + thermo_path + "'");

  RunContext ctx;
  ctx.dir = dir;
  ctx.target = target;
  ctx.scene_text = info.scene_text;
  ctx.parent_hash = info.parent_hash;  // the same run: its origin stays the lineage
  if (from != info.protocol.end()) ctx.from = from->second;
  ctx.start = info.protocol.count("start_step") ? protocol_int(info, "start_step", path) : 0;
  ctx.programs = resolve_programs(scene);
  ctx.resumed = true;
  console::print("quicksand {}: resuming {} at step {} of {} ({} particles, stage '{}', written by {})\n", QS_VERSION,
               path, scene.system.step, target, scene.system.particles.size(), info.stage, info.engine_version);
  try {
    return run_loop(scene, ctx, th, thermo_path);
  } catch (...) {
    std::fclose(th);
    throw;
  }
}

}  // namespace qs
