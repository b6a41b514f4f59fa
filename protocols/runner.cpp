#include "runner.hpp"

#include <csignal>
#include <filesystem>

#include "checkpoint/checkpoint.hpp"

namespace qs::protocols {

namespace {
volatile std::sig_atomic_t g_stop_signal = 0;
}

void request_stop(int signal) noexcept { g_stop_signal = signal; }
int stop_requested() noexcept { return g_stop_signal; }

void write_protocol_checkpoint(const System& s, const RunControl& rc, const std::string& file, const std::string& stage,
                               const std::string& case_text, const StateMap& protocol) {
  CheckpointInfo info;
  info.stage = stage;
  info.engine_version = rc.engine_version;
  info.scene_text = case_text;
  info.parent_hash = rc.parent_hash;
  info.protocol = protocol;
  write_checkpoint(s, (std::filesystem::path(rc.directory) / file).string(), info);
}

Cadence::Cadence(const RunControl& rc, std::int64_t step)
    : rc_(rc),
      last_ck_step_(step),
      last_ck_(std::chrono::steady_clock::now()),
      last_progress_(last_ck_),
      t0_(last_ck_),
      step0_(step) {}

bool Cadence::checkpoint_due(std::int64_t step) {
  const auto now = std::chrono::steady_clock::now();
  bool due = rc_.checkpoint_interval > 0 && step - last_ck_step_ >= rc_.checkpoint_interval;
  if (rc_.checkpoint_minutes > 0 &&
      std::chrono::duration<double>(now - last_ck_).count() >= 60.0 * rc_.checkpoint_minutes)
    due = true;
  if (due) {
    last_ck_step_ = step;
    last_ck_ = now;
  }
  return due;
}

bool Cadence::progress_due() {
  if (!rc_.progress) return false;
  const auto now = std::chrono::steady_clock::now();
  if (std::chrono::duration<double>(now - last_progress_).count() < rc_.progress_seconds) return false;
  last_progress_ = now;
  return true;
}

double Cadence::steps_per_second(std::int64_t step) {
  const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  return t > 0 ? static_cast<double>(step - step0_) / t : 0.0;
}

}  // namespace qs::protocols
