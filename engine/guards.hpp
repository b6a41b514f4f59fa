// Stability guards: cheap checks that stop a run with a clear message when the
// integration has gone wrong, instead of letting NaNs or exploded particles reach the
// outputs. See docs/engine.md ("Stability guards") for the thresholds and their cost.
//
// At set-up (System::setup, qs::Error):
//   - a pair or particle-wall overlap beyond Settings::max_overlap_fraction of the
//     smaller radius (e.g. near-coincident centres), naming both ids;
//   - a wall whose normal speed exceeds skin / (2 dt).
// During the run, every Settings::guard_every steps at the end of System::advance
// (qs::InstabilityError), in this order:
//   (a) a non-finite velocity or angular velocity (forces, torques and positions
//       reach them: see guards.cpp);
//   (c1) a free particle moving more than the skin in one step (|v| dt > skin);
//   (b) an overlap beyond max_overlap_fraction of the smaller radius (pair or wall);
//   (c2) kinetic energy growing by more than Settings::energy_growth_limit between two
//        checks while above 0.5 M impact_velocity^2 (M the free mass);
//   (d) at the start of every step: a wall whose normal speed exceeds skin / (2 dt)
//       (a servo may change wall velocities during a run).
// "skin" is System::skin_limit(): the fixed skin, or the adaptive skin's ceiling.
#pragma once
#include <string>

namespace qs {

class System;

namespace guards {

// Set-up checks; throw qs::Error. Need the neighbour lists (call after a rebuild).
void check_setup_overlaps(const System& s);
void check_wall_speeds(const System& s, bool setup);

// The run-time checks (a), (c1), (b), (c2); throw qs::InstabilityError. prev_ke is the
// kinetic energy at the previous check (< 0: none yet) and is updated.
void check_step(const System& s, double& prev_ke);

// "dt = ... is ...% of min(Rayleigh, Hertz at the current speeds) ..." plus a suggestion.
std::string likely_cause(const System& s);

}  // namespace guards
}  // namespace qs
