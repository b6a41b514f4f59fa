#include "runner.hpp"

#include <algorithm>
#include <csignal>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <system_error>

#include "checkpoint/checkpoint.hpp"
#include "checkpoint/h5io.hpp"
#include "state/error.hpp"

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
  try {
    write_cpu_account(rc.directory, rc);
  } catch (const std::exception& e) {
    fmt::print(stderr, "WARNING: {} (the case's CPU account is not updated)\n", e.what());
  }
}

double process_cpu_seconds() {
  struct rusage ru {};
  return ::getrusage(RUSAGE_SELF, &ru) == 0 ? rusage_cpu_seconds(ru) : 0.0;
}

double rusage_cpu_seconds(const struct ::rusage& ru) {
  return static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

void write_cpu_account(const std::string& dir, const RunControl& rc) {
  namespace fs = std::filesystem;
  const fs::path path = fs::path(dir) / kCpuAccountFile, tmp = fs::path(dir) / (std::string(kCpuAccountFile) + ".tmp");
  {
    std::ofstream o(tmp, std::ios::trunc);
    o << "# CPU seconds (user + system, all threads) of this case's attempts up to its last checkpoint\n"
      << fmt::format("cpu_seconds = {:.3f}\n", rc.cpu_before + std::max(0.0, process_cpu_seconds() - rc.cpu_start));
    if (!o) throw Error("cannot write " + tmp.string());
  }
  h5::commit_file(tmp.string(), path.string(), "CPU account", true);
}

double read_cpu_account(const std::string& dir) {
  const std::string path = (std::filesystem::path(dir) / kCpuAccountFile).string();
  std::ifstream in(path);
  if (!in) return 0.0;
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("cpu_seconds = ", 0) != 0) continue;
    try {
      std::size_t used = 0;
      const std::string v = line.substr(14);
      const double x = std::stod(v, &used);
      if (used == v.size() && x >= 0) return x;
    } catch (const std::exception&) {
    }
    break;
  }
  throw Error(path + ": no line 'cpu_seconds = <seconds>' (the case's CPU account; delete the file to start it at 0)");
}

double resume_cpu_account(const std::string& dir) {
  try {
    return read_cpu_account(dir);
  } catch (const std::exception& e) {
    fmt::print(stderr, "WARNING: {}; the account restarts at 0 s\n", e.what());
    return 0.0;
  }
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
