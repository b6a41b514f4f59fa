#include "run.hpp"

#include <chrono>
#include <filesystem>
#include <fmt/format.h>
#include <omp.h>
#include <unistd.h>

#include "kernels/kernels.hpp"

#include "app/liggghts_bridge.hpp"
#include "engine/error.hpp"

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
  for (const auto& w : s.walls) fmt::print(f, ",{:.17g},{:.17g},{:.17g},{:.17g}", w.force.x, w.force.y, w.force.z, w.position);
  fmt::print(f, "\n");
}

namespace {

// The per-phase timing table: printed at the end of every run and stored beside the
// other outputs, so users see where time goes without a profiler.
void write_profile(const System& s, double wall_seconds, double io_seconds, std::int64_t steps, int threads,
                   const std::string& path, bool print) {
  const PhaseTimes& t = s.times;
  const double other = std::max(0.0, wall_seconds - t.total() - io_seconds);
  const std::pair<const char*, double> rows[] = {{"neighbour build and sort", t.neighbor},
                                                 {"pair kernel", t.pair},
                                                 {"wall kernel", t.wall},
                                                 {"force gather", t.gather},
                                                 {"integration", t.integrate},
                                                 {"output (I/O)", io_seconds},
                                                 {"other", other}};
  const double ps = wall_seconds > 0 ? static_cast<double>(s.particles.size()) * static_cast<double>(steps) / wall_seconds : 0.0;
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw Error("cannot write '" + path + "'");
  fmt::print(f, "phase,seconds,percent\n");
  for (const auto& [name, sec] : rows) fmt::print(f, "{},{:.6f},{:.2f}\n", name, sec, wall_seconds > 0 ? 100 * sec / wall_seconds : 0.0);
  fmt::print(f, "total,{:.6f},100\n", wall_seconds);
  fmt::print(f, "# particles {} steps {} threads {} kernel {} particle_steps_per_s {:.6g}\n", s.particles.size(), steps,
             threads, s.settings.kernel == KernelFlavour::Simd ? simd_arch_name() : "scalar", ps);
  std::fclose(f);
  if (!print) return;
  fmt::print("{:<26}{:>10}{:>8}\n", "phase", "seconds", "%");
  for (const auto& [name, sec] : rows)
    fmt::print("{:<26}{:>10.3f}{:>8.1f}\n", name, sec, wall_seconds > 0 ? 100 * sec / wall_seconds : 0.0);
  fmt::print("{:<26}{:>10.3f}{:>8.1f}\n", "total", wall_seconds, 100.0);
  fmt::print("{:.3g} particle-steps/s on {} thread(s), kernel {}\n", ps, threads,
             s.settings.kernel == KernelFlavour::Simd ? simd_arch_name() : "scalar");
}

}  // namespace

int run_scene(Scene& scene, const RunOptions& opt) {
  System& s = scene.system;
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
  const int threads = omp_get_max_threads();
  const auto& out = scene.output;
  fs::create_directories(out.directory);
  s.setup();
  if (!s.dt_warning().empty()) fmt::print(stderr, "{}\n", s.dt_warning());
  const TimeStepEstimate e = s.estimate_time_step();
  if (!opt.quiet)
    fmt::print("quicksand {}: {} particles, {} walls, dt = {:.4g} s ({:.1f}% of Rayleigh {:.4g} s, {:.1f}% of Hertz "
               "{:.4g} s), skin = {:.4g} m, {} steps\n",
               QS_VERSION, s.particles.size(), s.walls.size(), s.settings.dt, 100 * s.settings.dt / e.rayleigh,
               e.rayleigh, 100 * s.settings.dt / e.hertz, e.hertz, s.settings.skin, scene.steps);

  if (out.liggghts) {
    LiggghtsExport le;
    le.steps = scene.steps;
    le.thermo_every = out.thermo_every > 0 ? out.thermo_every : std::max<std::int64_t>(1, scene.steps);
    le.dump_every = out.liggghts_dump_every > 0 ? out.liggghts_dump_every : le.thermo_every;
    write_liggghts(s, (fs::path(out.directory) / "liggghts").string(), le);
  }

  const std::string thermo_path = (fs::path(out.directory) / "thermo.csv").string();
  std::FILE* th = std::fopen(thermo_path.c_str(), "w");
  if (!th) throw Error("cannot write '" + thermo_path + "'");
  write_thermo_header(th, s);
  write_thermo_row(th, s);
  s.times = {};
  double io = 0.0;

  const bool tty = opt.progress && !opt.quiet && isatty(STDOUT_FILENO);
  const auto t0 = std::chrono::steady_clock::now();
  auto last = t0;
  for (std::int64_t k = 0; k < scene.steps; ++k) {
    s.advance();
    if ((out.thermo_every > 0 && s.step % out.thermo_every == 0) || k + 1 == scene.steps) {
      const auto t_io = std::chrono::steady_clock::now();
      write_thermo_row(th, s);
      io += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_io).count();
    }
    if (tty && (k & 255) == 0) {
      const auto now = std::chrono::steady_clock::now();
      if (now - last > std::chrono::milliseconds(500)) {
        last = now;
        const double el = std::chrono::duration<double>(now - t0).count();
        const double sps = (k + 1) / el;
        fmt::print("\rstep {}/{}  t = {:.4g} s  {:.0f} steps/s  ETA {:.0f} s   ", s.step, scene.steps, s.time, sps,
                   (scene.steps - k - 1) / sps);
        std::fflush(stdout);
      }
    }
  }
  std::fclose(th);
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (tty) fmt::print("\n");
  write_profile(s, el, io, scene.steps, threads, (fs::path(out.directory) / "profile.csv").string(), !opt.quiet);

  const std::string fin = (fs::path(out.directory) / "final_particles.csv").string();
  std::FILE* fp = std::fopen(fin.c_str(), "w");
  if (!fp) throw Error("cannot write '" + fin + "'");
  fmt::print(fp, "id,type,radius,glue,x,y,z,vx,vy,vz,wx,wy,wz\n");
  const Particles& p = s.particles;
  for (std::size_t i = 0; i < p.size(); ++i)
    fmt::print(fp, "{},{},{:.17g},{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n", p.id[i],
               p.type[i], p.radius[i], static_cast<int>(p.glue[i]), p.x[0][i], p.x[1][i], p.x[2][i], p.v[0][i],
               p.v[1][i], p.v[2][i], p.omega[0][i], p.omega[1][i], p.omega[2][i]);
  std::fclose(fp);

  if (!opt.quiet) {
    const double ps = el > 0 ? static_cast<double>(p.size()) * static_cast<double>(scene.steps) / el : 0.0;
    fmt::print("done: {} steps in {:.3f} s ({:.3g} particle-steps/s), {} neighbour builds, {} contacts, "
               "KE = {:.6g} J\n",
               scene.steps, el, ps, s.neighbor_stats.builds, s.contact_count(), s.kinetic_energy());
    fmt::print("outputs in {}/ (thermo.csv, final_particles.csv, profile.csv{})\n", out.directory,
               out.liggghts ? ", liggghts/" : "");
  }
  return 0;
}

}  // namespace qs
