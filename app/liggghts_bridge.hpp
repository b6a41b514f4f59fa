// The LIGGGHTS bridge: writes a System as a LIGGGHTS 3.8.0 data file plus a matching
// input script (same materials, contact model, dt, walls, skin, gravity), so the
// same scene runs in both; and reads back what that script writes (dump frames and
// thermo rows) for side-by-side comparison. Formats were verified against the
// Debian liggghts 3.8.0 binary (see docs/liggghts-bridge.md).
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "engine/system.hpp"
#include "engine/wall_program.hpp"

namespace qs {

struct LiggghtsExport {
  std::int64_t steps = 0;
  std::int64_t thermo_every = 100;
  std::int64_t dump_every = 100;
  std::string data_file = "data.lmp";
  std::string input_file = "in.lmp";
  std::string dump_file = "dump.liggghts";
  std::string processors = "1 1 1";  // "* * *" lets mpirun -np K decompose the box
  // Walls with a motion program become mesh walls (dir/<wall>.stl, one quad over the
  // box) moved by `fix move/mesh linear/variable` with equal-style velocity variables
  // of the step: LIGGGHTS' step 0 is the program's start.
  std::vector<WallProgram> programs;
};

// Writes dir/data_file and dir/input_file (and the mesh files of programmed walls).
// Throws qs::Error for what LIGGGHTS' primitive walls cannot express (a wall without
// a program moving along its normal) and for glued particles.
void write_liggghts(const System& s, const std::string& dir, const LiggghtsExport& opt);

// Reads particles (id, type, diameter, density, position; velocities and angular
// velocities if present) from a LIGGGHTS data file written by write_liggghts or
// LIGGGHTS' write_data, into s.particles (appending) and s.domain's box. Atom type t
// becomes material t-1, which must exist in s.materials(). Throws qs::Error naming the
// file and line on anything it cannot read.
void read_liggghts_data(const std::string& path, System& s);

// One dump frame: per-atom columns by name ("id", "x", "fx", ...), rows sorted by id.
struct DumpFrame {
  std::int64_t step = 0;
  std::map<std::string, std::vector<double>> col;
  std::size_t size() const { return col.empty() ? 0 : col.begin()->second.size(); }
};
std::vector<DumpFrame> read_liggghts_dump(const std::string& path);

// Thermo rows from a LIGGGHTS log: column name -> values, one per printed step.
std::map<std::string, std::vector<double>> read_liggghts_thermo(const std::string& log_path);

// Runs `liggghts -in input -log log` in dir (screen output to dir/screen.txt);
// returns the exit status. liggghts is looked up on PATH.
int run_liggghts(const std::string& dir, const std::string& input, const std::string& log);
bool liggghts_available();

}  // namespace qs
