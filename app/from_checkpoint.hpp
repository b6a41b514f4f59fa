// A run from any state: a scene read on the state of a checkpoint (a run's, a
// preparation stage's, a shear test's, or an imported LIGGGHTS data file's).
//
// The checkpoint gives the state: particles (ids, materials, radii, masses, glue,
// positions, velocities, spins), the contact lists with their histories, the step and
// the time, the box and the wall positions. The scene gives the settings: [run] (dt,
// steps, skin, gravity, guards, history lifetime), and, where it has them, [domain]
// (only its periodic flags must agree), [[material]], [contact] and [[wall]]
// velocities and materials; a table it omits is the checkpoint's. The scene's
// [[glued_layer]] tables glue free particles of the state.
//
// Refused, with a message naming the item: [[particle]] / [[generate]] in the scene,
// other material names or order (particle types refer to them), other walls (names,
// axes, sides: glue refers to them), other periodic axes. Everything else may change
// and is listed; a change of density re-derives the masses of that material's
// particles. A scene that changes nothing continues the state bit for bit (see
// StartState::continues). docs/scene-format.md, "Runs from a checkpoint", documents this.
#pragma once
#include <string>
#include <vector>

#include "app/scene.hpp"
#include "checkpoint/checkpoint.hpp"

namespace qs {

struct StartState {
  std::string path;  // the checkpoint
  std::string hash;  // its whole-file hash (the run's lineage)
  CheckpointInfo info;
  std::vector<std::string> kept;     // what the scene states but the checkpoint's state overrides
  std::vector<std::string> changed;  // the scene's settings that differ from the checkpoint's
  std::vector<std::string> glued;    // one line per applied [[glued_layer]]
  // Nothing changed: the state continues exactly, without a set-up pass, so a run
  // from a run's checkpoint under the same settings is bitwise the uninterrupted run.
  // Otherwise System::setup() re-evaluates the forces at the state under the new
  // settings (as LIGGGHTS' `run` does after changed settings).
  bool continues() const { return changed.empty() && glued.empty(); }
};

// Reads the scene text `text` (named `name` in messages) on the checkpoint at `from`:
// the returned scene's System is the checkpoint's state with the scene's settings,
// ready for setup(). Throws qs::Error naming the file and the item.
Scene scene_on_checkpoint(const std::string& text, const std::string& name, const std::string& from,
                          StartState* report);

}  // namespace qs
