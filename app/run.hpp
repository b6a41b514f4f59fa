// Runs a loaded scene: set-up, the time loop, the thermo table, the final state and
// (on request) the LIGGGHTS twin of the scene.
#pragma once
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "app/from_checkpoint.hpp"
#include "app/scene.hpp"

namespace qs {

struct RunOptions {
  int threads = 0;       // OpenMP threads; 0 = OpenMP's default (OMP_NUM_THREADS or all cores)
  // The scene text stored in checkpoints (resume re-reads the scene from it); empty:
  // the file scene.source is read.
  std::string scene_text;
  // The checkpoint the run starts from (app/from_checkpoint.hpp), or null: the scene's
  // System is then that state already, and the run records the checkpoint's path and
  // hash (protocol key "from", parent_hash) so that resume reads the scene the same way.
  const StartState* start = nullptr;
};

// Returns 0 on success; what it prints (and log.txt) follows app/console.hpp. SIGTERM
// and SIGINT checkpoint the run at the next step and throw qs::Interrupted. Writes into scene.output.directory:
// A run from a checkpoint starts at the checkpoint's step and time and runs
// scene.steps steps from there.
//   thermo.csv  step, time, kinetic and rotational energy, contacts, stress tensor,
//               wall forces (one row every thermo_every steps, plus the first and last)
//   final_particles.csv  id, type, radius, glue, position, velocity, angular velocity
//   profile.csv  wall-clock time per phase (also printed as a table)
//   liggghts/   data.lmp + in.lmp (output.liggghts = true)
//   checkpoint.h5 (+ checkpoint.xdmf)  every output.checkpoint_every steps and
//               output.checkpoint_minutes minutes, and at the end (stage "run",
//               protocol: command = run, steps = the target step, thermo_bytes =
//               the length of thermo.csv at that step)
int run_scene(Scene& scene, const RunOptions& opt);

// Continues a run from DIR/checkpoint.h5 (written by run_scene) to its target step,
// in DIR: thermo.csv is cut back to its length at the checkpoint and continued, so
// that thermo.csv, final_particles.csv and the checkpoint end as if the run had
// never stopped. Throws qs::Error naming the file on a bad checkpoint or outputs.
int resume_run(const std::string& dir, const RunOptions& opt);

// A scene's [[wall.motion]] programs resolved against its walls: (wall index, program),
// checked at the run's dt and skin, so after set-up (which resolves a skin of 0): whole
// segments, speeds within half the skin per step. Throws qs::Error naming the wall.
// The programs point into sc.programs.
using ResolvedPrograms = std::vector<std::pair<std::size_t, const WallProgram*>>;
ResolvedPrograms resolve_programs(const Scene& sc);
// Sets every programmed wall's velocity for the step that starts at s.step; the
// programs count their steps from `start`, the run's first step. The time loop calls it
// before every step.
void apply_programs(System& s, const ResolvedPrograms& programs, std::int64_t start);

// A strict non-negative integer of a checkpoint's protocol keys; throws qs::Error naming
// the checkpoint and the key when it is missing or not a count.
std::int64_t protocol_int(const CheckpointInfo& info, const std::string& key, const std::string& path);

// "quicksand VERSION (rev REVISION)": the writer named in run checkpoints.
std::string engine_version();

// The checkpoint of a run in DIR.
std::string run_checkpoint_path(const std::string& dir);

// Writes the thermo header / one row (shared by `run` and tests).
void write_thermo_header(std::FILE* f, const System& s);
void write_thermo_row(std::FILE* f, const System& s);

}  // namespace qs
