// The study's preparation protocols (docs/user-guide.md):
//   PA: (1) walls move in at constant speed until e = 1.2, mu = mu_1
//       (2) servo walls, isotropic p = 0.1 p0, mu_1
//       (3) lateral walls -> periodic x, y (stress through the cell lengths), 0.2 p0, mu_1
//       (4) mu = 0.5 (material friction), sigma_v = 1.5 p0, sigma_h = 0.75 p0
//   PB: PA + (5) coordinates and cell x lambda, random velocities in [-v1, v1], servo back
//   PC: PA with random velocities in [-v1, v1] every n_stage steps of stage 2
// A checkpoint <dir>/<protocol>_stage<k>.h5 is written after every stage, the last one
// also as <dir>/prepared.h5; <dir>/checkpoint.h5 holds the latest state for `resume`.
#pragma once
#include <chrono>
#include <random>

#include "config.hpp"
#include "engine/system.hpp"
#include "runner.hpp"
#include "state.hpp"

namespace qs::protocols {

class Preparation {
 public:
  explicit Preparation(const CaseConfig& c);

  int stage_count() const;  // 4 (PA, PC) or 5 (PB)
  std::string stage_description(int k) const;

  // The starting state (sample on the lattice in six walls), ready for run().
  System initial_state() const;
  // Runs from the current state to the end of the protocol, writing checkpoints.
  // Returns the path of prepared.h5. A stage that does not converge within
  // servo.max_steps writes checkpoint.h5 and throws qs::Error naming the stage and the
  // stresses reached. Returns "" if rc.stop_after stopped it.
  std::string run(System& s, const RunControl& rc);

  StateMap save_state() const;
  void load_state(const StateMap& m);  // throws qs::Error on missing/foreign state
  int current_stage() const { return stage_; }
  bool finished() const { return stage_ > stage_count(); }

  // Targets of stage k (Pa, per axis; stage 1 has none).
  std::array<double, 3> targets(int k) const;

 private:
  void begin_stage(System& s);
  void end_stage(System& s, const RunControl& rc);
  void write(const System& s, const RunControl& rc, const std::string& file, const std::string& stage) const;
  // One control point; true when the stage is complete.
  bool control(System& s, Progress& p);

  CaseConfig c_;
  int stage_ = 1;
  bool started_ = false;
  std::int64_t stage_start_ = 0;
  std::int64_t hold_start_ = -1;  // step since which the stage has been in tolerance and quiet
  std::int64_t kicks_ = 0;
  std::mt19937_64 rng_;
  // Wall time of the current stage in this process, for its summary (not saved).
  std::chrono::steady_clock::time_point stage_clock_{};
  bool stage_resumed_ = false;
};

// Gives every free particle, in id order, velocity components uniform in [-v1, v1].
void random_velocities(System& s, std::mt19937_64& rng, double v1);
// Multiplies every particle coordinate, the box bounds and the wall positions by lambda.
void expand(System& s, double lambda);
// Replaces the x and y walls by periodic boundaries at the walls' positions.
void lateral_walls_to_periodic(System& s);

}  // namespace qs::protocols
