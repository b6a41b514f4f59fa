#include "thread_governor.hpp"

#include <omp.h>

#include <algorithm>
#include <atomic>

namespace qs {

namespace {
std::atomic<bool> g_adaptive{false};
// The team the process asked for, and the team a governor set last: a team size that
// differs from the latter was set by someone else (--threads, Python) and is the new
// one asked for. Shared, so that a System made after another's governor fell back to
// one thread still knows the team asked for.
std::atomic<int> g_asked{0};
std::atomic<int> g_last_set{0};
}

void set_adaptive_threads(bool on) { g_adaptive = on; }
bool adaptive_threads() { return g_adaptive; }

void ThreadGovernor::set_team(int n) {
  if (n != team_) {
    omp_set_num_threads(n);
    team_ = n;
  }
  g_last_set = n;
}

void ThreadGovernor::before_step(bool active) {
  if (!active) {
    if (asked_ > 0 && team_ != asked_) set_team(asked_);  // switched off: give back the team asked for
    asked_ = 0;
    steps_ = -1;
    return;
  }
  const int omp_team = omp_get_max_threads();
  if (omp_team != g_last_set) {  // a team set from outside: the one asked for from now on
    g_asked = omp_team;
    g_last_set = omp_team;
  }
  if (asked_ != g_asked) {
    asked_ = g_asked;
    team_ = omp_team;
    per_step_[0] = per_step_[1] = 0.0;
    choice_ = asked_;
    set_team(asked_);
    probing_ = false;
    windows_ = 0;
    interval_ = 1;
    steps_ = -1;
  }
  if (asked_ < 2) return;
  const auto now = Clock::now();
  if (steps_ < 0) {  // first step: open a window
    steps_ = 0;
    start_ = now;
    return;
  }
  ++steps_;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double choice_time = per_step_[choice_ == 1 ? 0 : 1];
  const bool probe_spent = probing_ && choice_time > 0.0 && elapsed > kProbeBudget * choice_time;
  const bool early = steps_ >= kMinSteps && (elapsed > kWindowSeconds || probe_spent);
  if (steps_ >= kWindow || early) {
    end_window(elapsed / static_cast<double>(steps_));
    steps_ = 0;
    start_ = Clock::now();
  }
}

void ThreadGovernor::end_window(double per_step) {
  per_step_[team_ == 1 ? 0 : 1] = per_step;
  if (probing_) {
    probing_ = false;
    const int faster = per_step_[0] < per_step_[1] ? 1 : asked_;
    if (faster == choice_) {
      const double ratio = std::max(per_step_[0], per_step_[1]) / std::min(per_step_[0], per_step_[1]);
      const double grown = static_cast<double>(interval_) * std::max(2.0, ratio);
      interval_ = grown < static_cast<double>(kMaxInterval) ? static_cast<std::int64_t>(grown) : kMaxInterval;
    } else {
      choice_ = faster;
      interval_ = 1;
      ++switches_;
    }
    windows_ = 0;
    set_team(choice_);
    return;
  }
  if (++windows_ >= interval_) {  // probe the other team for one window
    probing_ = true;
    ++probes_;
    set_team(choice_ == 1 ? asked_ : 1);
  }
}

}  // namespace qs
