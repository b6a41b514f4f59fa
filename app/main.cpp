// quicksand: command-line front end. `quicksand --help` lists the commands; each is
// registered by its own file: run, check (here and app/run.hpp); info, import, resume
// (app/checkpoint_cmd.hpp); prepare, shear, sweep (app/protocol_cmd.hpp); analyze,
// figures (app/analysis_cmd.hpp); campaign (app/campaign.hpp).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <fmt/format.h>

#include "app/analysis_cmd.hpp"
#include "app/campaign.hpp"
#include "app/case.hpp"
#include "app/checkpoint_cmd.hpp"
#include "app/console.hpp"
#include "app/protocol_cmd.hpp"
#include "app/run.hpp"
#include "app/scene.hpp"
#include "app/text_file.hpp"
#include "engine/thread_governor.hpp"
#include "kernels/kernels.hpp"
#include "state/error.hpp"
#include "qs_revision.hpp"  // QS_GIT_REVISION, generated at build time

int main(int argc, char** argv) {
  // Progress and campaign lines reach a log file (a batch job's output, `> log`) as they
  // are printed, not when a block buffer fills or the process ends.
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  qs::console::set_command_line(argc, argv);
  // The adaptive team size (engine/thread_governor.hpp): a team that a busy machine
  // makes slower than one thread falls back to one; QS_FIXED_THREADS=1 keeps it fixed.
  {
    const char* fixed = std::getenv("QS_FIXED_THREADS");
    qs::set_adaptive_threads(!(fixed && std::string(fixed) == "1"));
  }
  CLI::App app{
      "quicksand: a DEM engine for granular geomechanics (Hertz, history tangential, EPSD3 rolling "
      "resistance, as LIGGGHTS 3.8.0). Units are SI."};
  // The SIMD kernels' level: QS_SIMD if set (a bad value stops here, before any work),
  // else the best this CPU supports.
  std::string kernels;
  try {
    qs::select_simd_from_environment();
    kernels = fmt::format("{} ({} doubles per batch)", qs::simd_arch_name(), qs::simd_width());
  } catch (const qs::Error& e) {
    fmt::print(stderr, "quicksand: error: {}\n", e.what());
    return 2;
  }
  std::string levels;
  for (const qs::SimdKernels& k : qs::simd_levels()) levels += (levels.empty() ? "" : ", ") + std::string(k.name);
  app.set_version_flag("--version", fmt::format("{} (rev {})\nkernels: {}; levels this CPU can run: {} (QS_SIMD "
                                                "forces one: sse2, avx2, avx512)",
                                                QS_VERSION, QS_GIT_REVISION, kernels, levels));
  app.require_subcommand(1);

  std::string scene_path, out_dir, from;
  std::int64_t steps = -1;
  bool liggghts = false, quiet = false, scalar = false;
  int threads = 0;
  auto* run = app.add_subcommand(
      "run",
      "Run a scene file (TOML; see docs/scene-format.md): thermo.csv, final_particles.csv, profile.csv and "
      "checkpoint.h5 in the output folder; with [output] dump_every, trajectory dumps (dump/frame_<step>.h5 and "
      "dump.xdmf, which ParaView opens as an animation). What it prints also goes to <out>/log.txt; SIGTERM or "
      "Ctrl-C checkpoints it for `quicksand resume`. With --from (or the scene's [run] from) the run starts from "
      "a checkpoint's state: its particles, contacts and histories, step, box and wall positions, under the "
      "scene's settings (the changes are listed)");
  run->add_option("scene", scene_path, "Scene file")->required()->check(CLI::ExistingFile);
  run->add_option("--out", out_dir, "Output directory (overrides [output] directory)");
  run->add_option("--from", from,
                  "Start from this checkpoint (a run's, a preparation stage's, a shear test's, or `quicksand "
                  "import`'s): the scene then gives no particles, and the tables it omits are the checkpoint's "
                  "(overrides [run] from)")
      ->check(CLI::ExistingFile);
  run->add_option("--steps", steps, "Number of steps (overrides [run] steps)")->check(CLI::NonNegativeNumber);
  run->add_flag("--liggghts", liggghts, "Also write the LIGGGHTS data file and input script of the scene");
  run->add_flag("--quiet,-q", quiet, "Print nothing but errors");
  run->add_option("--threads,-t", threads,
                  "OpenMP threads (default: OMP_NUM_THREADS or all cores); results are "
                  "bitwise the same for any count. A team that a busy machine makes slower than one thread "
                  "runs on one until it is faster again (QS_FIXED_THREADS=1: never)")
      ->check(CLI::PositiveNumber);
  qs::add_progress_options(run);
  run->add_flag("--scalar", scalar, "Use the scalar reference kernels instead of the SIMD ones (same bits, slower)");

  std::string check_path;
  auto* check = app.add_subcommand("check",
                                   "Validate a scene file (and print its time-step estimates) or a case file (as "
                                   "`prepare --dry-run`: the initial sample, the time step, the stages)");
  check->add_option("file", check_path, "Scene file or case file")->required()->check(CLI::ExistingFile);

  int exit_code = 0;
  qs::add_checkpoint_commands(app, exit_code);
  qs::add_protocol_commands(app, exit_code);
  qs::add_analysis_commands(app, exit_code);
  qs::campaign::add_commands(app, exit_code);

  try {
    try {
      app.parse(argc, argv);  // runs the checkpoint, protocol and analysis commands' callbacks
    } catch (const CLI::ParseError& e) {
      return app.exit(e);
    }
    if (*run) {
      const std::string text = qs::cfg::read_text_file(scene_path, "scene file");
      if (from.empty()) from = qs::scene_from_key(text, scene_path);
      qs::StartState start;
      qs::Scene sc =
          from.empty() ? qs::parse_scene(text, scene_path) : qs::scene_on_checkpoint(text, scene_path, from, &start);
      if (!out_dir.empty()) sc.output.directory = out_dir;
      if (steps >= 0) sc.steps = steps;
      if (liggghts) sc.output.liggghts = true;
      if (scalar) sc.system.settings.kernel = qs::KernelFlavour::Scalar;
      qs::RunOptions opt;
      qs::console::set_quiet(quiet);
      opt.threads = threads;
      opt.scene_text = text;
      if (!from.empty()) opt.start = &start;
      return qs::run_scene(sc, opt);
    }
    if (*check) {
      if (qs::is_case_file(check_path)) return qs::check_case(check_path);
      const std::string text = qs::cfg::read_text_file(check_path, "scene file");
      const std::string ck = qs::scene_from_key(text, check_path);
      qs::Scene sc = ck.empty() ? qs::parse_scene(text, check_path) : qs::scene_on_checkpoint(text, check_path, ck, nullptr);
      sc.system.setup();
      const auto e = sc.system.estimate_time_step();
      fmt::print("{}: valid; {} particles, {} walls, {} materials\n", check_path, sc.system.particles.size(),
                 sc.system.walls.size(), sc.system.materials().ntypes());
      fmt::print(
          "Rayleigh time {:.6g} s, Hertz time {:.6g} s (at {:.4g} m/s); dt = {:.6g} s = {:.2f}% of the smaller; "
          "limit {:.6g} s (dt_fraction {})\n",
          e.rayleigh, e.hertz, e.speed, sc.system.settings.dt,
          100 * sc.system.settings.dt / std::min(e.rayleigh, e.hertz), e.limit(sc.system.settings.dt_fraction),
          sc.system.settings.dt_fraction);
      for (const qs::WallProgram& p : sc.programs) fmt::print("wall '{}' moves by its program: {}\n", p.wall, p.describe());
      if (!sc.system.dt_warning().empty()) fmt::print(stderr, "{}\n", sc.system.dt_warning());
      return 0;
    }
  } catch (const qs::Interrupted& e) {
    qs::console::error(fmt::format("quicksand: interrupted: {}", e.what()));
    return 128 + e.signal();
  } catch (const qs::Error& e) {
    qs::console::error(fmt::format("quicksand: error: {}", e.what()));
    return 2;
  } catch (const std::exception& e) {
    qs::console::error(fmt::format("quicksand: error: {}", e.what()));
    return 3;
  }
  return exit_code;
}
