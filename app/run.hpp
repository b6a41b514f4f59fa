// Runs a loaded scene: set-up, the time loop, the thermo table, the final state and
// (on request) the LIGGGHTS twin of the scene.
#pragma once
#include <cstdio>
#include <string>

#include "app/scene.hpp"

namespace qs {

struct RunOptions {
  bool quiet = false;      // no progress lines
  bool progress = true;    // progress line on a terminal
  int threads = 0;         // OpenMP threads; 0 = OpenMP's default (OMP_NUM_THREADS or all cores)
};

// Returns 0 on success. Writes into scene.output.directory:
//   thermo.csv  step, time, kinetic and rotational energy, contacts, stress tensor,
//               wall forces (one row every thermo_every steps, plus the first and last)
//   final_particles.csv  id, type, radius, glue, position, velocity, angular velocity
//   profile.csv  wall-clock time per phase (also printed as a table)
//   liggghts/   data.lmp + in.lmp (output.liggghts = true)
int run_scene(Scene& scene, const RunOptions& opt);

// Writes the thermo header / one row (shared by `run` and tests).
void write_thermo_header(std::FILE* f, const System& s);
void write_thermo_row(std::FILE* f, const System& s);

}  // namespace qs
