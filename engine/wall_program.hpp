// Wall motion programs: a wall's velocity as a schedule of segments instead of one
// constant, e.g. "down at 0.01 m/s for 1500 steps, then at rest", or a load-unload
// sinusoid. A segment moves the wall at a constant velocity, or along a sinusoid
// d(t) = A (sin(2 pi t / T + phase) - sin(phase)), t counted from the segment's start,
// for a number of steps (a duration in seconds is rounded to whole steps); the last
// segment may be open-ended. After a last segment with a length the wall rests.
//
// The program gives the velocity of the step from step n to n + 1 of the run (n from
// 0 at the program's start) as a pure function of n and dt, so a run stopped and
// resumed moves its walls in the same bits. A sinusoid's velocity is the difference of
// displacements (d(t_{n+1}) - d(t_n)) / dt: the position follows d at the steps, to
// rounding, whatever dt. The run applies it before every step (app/run.cpp); the set-up
// pass sees the wall at rest, as LIGGGHTS' fix move/mesh does.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "state/vec3.hpp"

namespace qs {

struct WallSegment {
  bool sinusoid = false;
  Vec3 velocity{};   // m/s (constant segments)
  Vec3 amplitude{};  // m (sinusoids)
  double period = 0;  // s (sinusoids)
  double phase = 0;   // rad (sinusoids)
  std::int64_t steps = -1;  // length in steps; -1 = use duration, or open-ended if that is < 0 too
  double duration = -1;     // length in s (rounded to whole steps); -1 = none
};

struct WallProgram {
  std::string wall;  // the wall's name
  std::vector<WallSegment> segments;

  // Segment lengths in steps at time step dt (-1 for an open-ended last segment).
  // Throws qs::Error if a duration rounds to zero steps.
  std::vector<std::int64_t> lengths(double dt) const;
  // The velocity of step n -> n + 1 (n >= 0 from the program's start).
  Vec3 velocity(std::int64_t n, double dt) const;
  // The largest |velocity component along axis a| over the program (a sinusoid's
  // bound A 2 pi / T; its steps move at most that).
  double max_speed(int axis) const;
  // "2 segments: [0, 0, -0.01] m/s for 1500 steps; at rest" style summary.
  std::string describe() const;
};

}  // namespace qs
