// Scene files: the DEM equivalent of a LIGGGHTS input script, in TOML (read by
// toml11). A scene gives the box, materials, contact model, walls, particles
// (explicit or generated), glued layers, time step, number of steps and outputs.
// Every key is checked before anything runs: unknown keys, wrong types and
// out-of-range values are refused with the file, line and key path.
// docs/scene-format.md lists every key with its unit, default and range.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "engine/system.hpp"
#include "engine/wall_program.hpp"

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

// A [[glued_layer]] of a scene that starts from a checkpoint: applied to the state's
// free particles once it is loaded (app/from_checkpoint.hpp).
struct GluedLayer {
  std::string wall;
  double thickness = 0;
  std::string where;  // "file:line [glued_layer[k]]", for messages
};

struct Scene {
  System system;
  std::int64_t steps = 0;
  OutputSettings output;
  std::string source;  // file name, for messages

  // A scene that starts from a checkpoint (`[run] from`, read by scene_from_key, or
  // `quicksand run --from`) gives no particles, and the tables it omits come from the
  // checkpoint: which of [domain] and [[wall]] it gave.
  struct Given {
    bool domain = false, walls = false;
  } given;
  std::vector<GluedLayer> glued_layers;  // read on a base state: applied once it is loaded
  // [[wall.motion]] programs, by wall name: the run sets those walls' velocities
  // before every step; they are at rest at set-up.
  std::vector<WallProgram> programs;
};

// Reads and validates a scene file; throws qs::Error with file:line and key path.
Scene load_scene(const std::string& path);
// The same from TOML text (name used in messages). With a base state (the System of
// the checkpoint a run starts from), the scene must not give particles, and the
// tables it omits ([domain], [[material]], [contact], [[wall]]) are the base's; its
// [[glued_layer]] tables are kept in glued_layers rather than applied.
Scene parse_scene(const std::string& text, const std::string& name, const System* base = nullptr);
// The value of `[run] from` in a scene text, resolved against the folder of `name`
// ("" when the key is absent or the text does not parse: parse_scene reports that).
std::string scene_from_key(const std::string& text, const std::string& name);

// Glues the free particles whose centre lies within `thickness` of wall w; returns
// how many it glued.
std::size_t glue_layer(System& s, std::size_t w, double thickness);

}  // namespace qs
