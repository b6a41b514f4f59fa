// What every long protocol run shares: where checkpoints go, how often they are
// written, and the progress report.
#pragma once
#include <sys/resource.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>

#include "engine/system.hpp"
#include "state.hpp"

namespace qs::protocols {

struct Progress {
  std::string stage;  // e.g. "PA stage 2 (isotropic servo, 0.1 p0)"
  std::int64_t step = 0;
  double time = 0;                 // simulated s
  std::array<double, 3> stress{};  // Pa, the measured axis stresses (or p, tau, gamma for shear)
  std::array<double, 3> target{};
  double extra = 0;  // protocol-specific (energy ratio, r_u)
  std::string note;  // free text, e.g. "e = 1.84"
  double steps_per_second = 0;
  double fraction = -1;   // of the run's longest possible course done, for an ETA; < 0: unknown
  std::string eta_basis;  // what the ETA assumes, e.g. "max_cycles = 50"
};

// The end of a preparation stage, for its summary line.
struct StageReport {
  std::string stage;        // e.g. "PA stage 2: isotropic servo to 10 kPa"
  std::int64_t steps = 0;   // in the stage
  double simulated = 0;     // s of simulated time in the stage
  double wall = 0;          // s of wall time in this process (since the resume, if resumed within the stage)
  bool resumed = false;     // the stage began before this process started
  std::array<double, 3> stress{}, target{};  // Pa; target 0: none (stage 1)
  double void_ratio = 0;                     // e (box volume between the walls)
  double z = 0, z_m = 0;                     // coordination 2 N_c / N_p and the mechanical z_m
};

// User + system CPU seconds of this process so far (all threads), and of a rusage
// record (getrusage, wait4).
double process_cpu_seconds();
double rusage_cpu_seconds(const struct ::rusage& ru);

struct RunControl {
  std::string directory;                          // output folder (created)
  std::int64_t checkpoint_interval = 0;           // steps between resume checkpoints, 0 = off
  double checkpoint_minutes = 30;                 // wall-clock minutes between them, 0 = off
  std::function<void(const Progress&)> progress;  // called every progress_seconds (may be empty)
  double progress_seconds = 1.0;
  std::function<void(const StageReport&)> stage_done;  // after every preparation stage (may be empty)
  std::function<void(const System&)> after_control;   // at every control point (trajectory dumps; may be empty)
  std::string engine_version;
  std::string parent_hash;
  // CPU seconds the case's earlier attempts spent up to the checkpoint this run resumed
  // from (read_cpu_account); 0 for a fresh start. See write_protocol_checkpoint.
  double cpu_before = 0;
  // This process's CPU seconds when the run's control was made: the run's own time is
  // counted from here (a Python session may have run other cases before it).
  double cpu_start = process_cpu_seconds();
  // Test hook: called after every control point with the step; returning true stops the
  // run there as if killed (nothing more is written).
  std::function<bool(std::int64_t)> stop_after;
};

// Stopping on request: a signal handler (app/protocol_cmd.cpp) calls request_stop; the
// running protocol writes checkpoint.h5 at its next control point and throws
// qs::Interrupted. Both are async-signal-safe.
void request_stop(int signal) noexcept;
int stop_requested() noexcept;  // the signal number, 0 if none

// Writes `file` in rc.directory: the system, the case text and the protocol's state, with
// the run's lineage (engine version, parent hash) and the stage name. Then it writes the
// case's CPU account beside it (write_cpu_account), so that the CPU time of an attempt
// killed without a checkpoint of its own is lost only back to the last checkpoint.
void write_protocol_checkpoint(const System& s, const RunControl& rc, const std::string& file, const std::string& stage,
                               const std::string& case_text, const StateMap& protocol);

// The case's CPU account, <dir>/cpu.toml: user + system seconds of every attempt up to
// its last checkpoint (rc.cpu_before + this run's own since rc.cpu_start), written
// atomically and durably. It is kept out of the checkpoints, whose bits must not depend
// on the machine's load. A failure to write it is a warning, not the run's end.
inline constexpr const char* kCpuAccountFile = "cpu.toml";
void write_cpu_account(const std::string& dir, const RunControl& rc);
// The account's seconds; 0 if the folder has none. Throws qs::Error for a malformed file.
double read_cpu_account(const std::string& dir);
// The same for a resume: a malformed account is warned about (on stderr) and counts 0,
// so a damaged accounting file never stops a case from continuing.
double resume_cpu_account(const std::string& dir);

// Decides when the next resume checkpoint is due, and rate-limits progress reports.
class Cadence {
 public:
  explicit Cadence(const RunControl& rc, std::int64_t step);
  bool checkpoint_due(std::int64_t step);  // resets itself when it says yes
  bool progress_due();
  double steps_per_second(std::int64_t step);

 private:
  const RunControl& rc_;
  std::int64_t last_ck_step_;
  std::chrono::steady_clock::time_point last_ck_, last_progress_, t0_;
  std::int64_t step0_;
};

}  // namespace qs::protocols
