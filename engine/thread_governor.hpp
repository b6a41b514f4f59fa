// The adaptive team size: on a shared machine, a team of OpenMP threads can be far
// slower than one thread (a descheduled thread holds every barrier of the step: with
// the scheduler's autogroups, one busy process in another session made two threads 27x
// slower than one, docs/performance.md "Two threads on a shared machine"). The results
// are bitwise the same for any team size (the force sums' order is per particle), so
// the team may change at any step without changing the physics.
//
// The governor times windows of steps with the team asked for (omp_get_max_threads at
// its first step) and, now and then, a probe window with one thread, and keeps the
// faster. A probe that confirms the choice multiplies the interval to the next by the
// ratio of the two speeds, at least 2 (up to kMaxInterval windows: ~0.4% of the steps
// on a quiet machine); one that changes it resets the interval. Windows end after
// kWindow steps or kWindowSeconds, and a probe window once it has taken as long as
// kProbeBudget steps of the current choice, so probing a collapsed team costs little.
// Off by default in the engine (tests and benchmarks time the team they ask for); the
// command line turns it on (QS_FIXED_THREADS=1 keeps the team fixed).
#pragma once
#include <chrono>
#include <cstdint>

namespace qs {

// Process-wide switch for the Systems' governors (default off).
void set_adaptive_threads(bool on);
bool adaptive_threads();

class ThreadGovernor {
 public:
  static constexpr std::int64_t kWindow = 100;      // steps per timed window at most
  static constexpr double kWindowSeconds = 0.05;    // a window of at least kMinSteps ends after this
  static constexpr std::int64_t kMinSteps = 5;      // steps before a window may end early
  static constexpr double kProbeBudget = 20.0;      // a probe ends after this many choice-steps of time
  static constexpr std::int64_t kMaxInterval = 128; // windows between probes at most

  // Before each step: times the windows and sets the team (omp_set_num_threads) when it
  // changes. `active` false (the governor off, or loops too short to thread) leaves
  // the team alone.
  void before_step(bool active);
  int team() const { return team_; }
  std::int64_t switches() const { return switches_; }
  std::int64_t probes() const { return probes_; }

 private:
  using Clock = std::chrono::steady_clock;
  void end_window(double per_step);
  void set_team(int n);

  int asked_ = 0;  // the team asked for (0: not yet seen)
  int team_ = 0;   // the team now
  int choice_ = 0; // the faster team so far
  bool probing_ = false;
  std::int64_t steps_ = -1;  // steps in the current window (-1: none started)
  Clock::time_point start_{};
  double per_step_[2] = {0.0, 0.0};  // s per step: [0] one thread, [1] the team asked for
  std::int64_t windows_ = 0, interval_ = 1;
  std::int64_t switches_ = 0, probes_ = 0;
};

}  // namespace qs
