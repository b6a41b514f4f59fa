// Child processes and stop signals of the front end (sweep and campaign run every case as its own
// `quicksand` process, so a crashing case cannot take the others down and each case
// is bitwise the same as the command run by hand).
#pragma once
#include <csignal>
#include <string>
#include <sys/types.h>
#include <vector>

namespace qs {

// The running executable (/proc/self/exe).
std::string self_executable();

// Starts args[0] with args, stdout and stderr into log_path (truncated, or appended
// to with append). Returns the pid; throws qs::Error if the process cannot start.
pid_t spawn_logged(const std::vector<std::string>& args, const std::string& log_path, bool append);

// Exit status of a waited-for child: its exit code, or 128 + signal number.
int exit_status(int wait_status);

// CPUs this process may run on (sched_getaffinity; at least 1).
int usable_cores();

// Sends SIGTERM and SIGINT to handler while it lives; the previous handlers return
// at its end.
class StopSignals {
 public:
  explicit StopSignals(void (*handler)(int));
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

 private:
  struct sigaction old_term_ {
  }, old_int_{};
};

}  // namespace qs
