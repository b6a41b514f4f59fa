// Scene files: the DEM equivalent of a LIGGGHTS input script, in TOML (read by
// toml11). A scene gives the box, materials, contact model, walls, particles
// (explicit or generated), glued layers, time step, number of steps and outputs.
// Every key is checked before anything runs: unknown keys, wrong types and
// out-of-range values are refused with the file, line and key path.
// docs/scene-format.md lists every key with its unit, default and range.
#pragma once
#include <cstdint>
#include <string>

#include "engine/system.hpp"

namespace qs {

struct OutputSettings {
  std::string directory = "out";
  std::int64_t thermo_every = 100;       // steps between thermo rows; 0 = only first/last
  bool liggghts = false;                 // also write a LIGGGHTS data file + input script
  std::int64_t liggghts_dump_every = 0;  // 0 = thermo_every
  // Checkpoints of `run` (OUTDIR/checkpoint.h5, also always at the end):
  std::int64_t checkpoint_every = 0;  // steps between checkpoints; 0 = off
  double checkpoint_minutes = 30.0;   // wall-clock minutes between checkpoints (as case files); 0 = off
  bool checkpoint_compress = false;   // shuffle + deflate on the datasets
  std::int64_t dump_every = 0;        // steps between trajectory frames (checkpoint/dump.hpp); 0 = off
  bool dump_contacts = false;         // frames also hold the touching contacts
};

struct Scene {
  System system;
  std::int64_t steps = 0;
  OutputSettings output;
  std::string source;  // file name, for messages
};

// Reads and validates a scene file; throws qs::Error with file:line and key path.
Scene load_scene(const std::string& path);
// The same from TOML text (name used in messages).
Scene parse_scene(const std::string& text, const std::string& name);

}  // namespace qs
