#include "app/console.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>

#include "state/error.hpp"
#include "qs_revision.hpp"  // QS_GIT_REVISION, generated at build time

namespace qs::console {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct State {
  std::string command_line;
  bool quiet = false;
  double line_seconds = 60.0;
  std::FILE* log = nullptr;
  std::string log_path;
  bool progress_shown = false;  // a rewritten line is on the terminal
  bool first_line = true;
  Clock::time_point last_line{};
  ~State() {
    if (log) std::fclose(log);
  }
};

State& state() {
  static State s;
  return s;
}

bool stderr_tty() { return ::isatty(STDERR_FILENO) == 1; }
bool stdout_tty() { return ::isatty(STDOUT_FILENO) == 1; }

// Clears a progress line from the terminal before other output.
void clear_progress() {
  State& s = state();
  if (!s.progress_shown) return;
  std::fputs("\r\033[K", stderr);
  s.progress_shown = false;
}

void to_log(const std::string& text) {
  State& s = state();
  if (!s.log) return;
  std::fputs(text.c_str(), s.log);
  if (!text.empty() && text.back() != '\n') std::fputc('\n', s.log);
}

// Whether fd 1 is the file at path (a parent sent our output there).
bool stdout_is(const std::string& path) {
  struct stat a {}, b {};
  if (::fstat(STDOUT_FILENO, &a) != 0 || ::stat(path.c_str(), &b) != 0) return false;
  return a.st_dev == b.st_dev && a.st_ino == b.st_ino;
}

}  // namespace

std::string now_utc() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string host_name() {
  char buf[256] = {};
  ::gethostname(buf, sizeof buf - 1);
  return buf;
}

void set_command_line(int argc, char** argv) {
  std::string line;
  for (int k = 0; k < argc; ++k) {
    if (k) line.push_back(' ');
    line.append(argv[k]);
  }
  state().command_line = line;
}

void set_quiet(bool quiet) { state().quiet = quiet; }
bool quiet() { return state().quiet; }

void set_line_seconds(double seconds) {
  if (!(seconds > 0)) throw Error(fmt::format("progress interval must be > 0 s, got {}", seconds));
  state().line_seconds = seconds;
}

double tick_seconds() { return stderr_tty() && !state().quiet ? std::min(1.0, state().line_seconds) : state().line_seconds; }

void open_log(const std::string& dir) {
  State& s = state();
  const std::string path = (fs::path(dir) / "log.txt").string();
  if (s.log && s.log_path == path) return;
  close_log();
  if (stdout_is(path)) return;  // what we print reaches it already
  s.log = std::fopen(path.c_str(), "ae");  // e: O_CLOEXEC, so cases a campaign spawns do not inherit it
  if (!s.log) throw Error("cannot open the log '" + path + "' for appending");
  std::setvbuf(s.log, nullptr, _IOLBF, 0);
  s.log_path = path;
  fmt::print(s.log, "# quicksand {} (rev {}) {} on {}: {}\n", QS_VERSION, QS_GIT_REVISION, now_utc(), host_name(),
             s.command_line);
}

void close_log() {
  State& s = state();
  if (s.log) std::fclose(s.log);
  s.log = nullptr;
  s.log_path.clear();
}

void say(const std::string& text) {
  State& s = state();
  if (!s.quiet) {
    clear_progress();
    std::fputs(text.c_str(), stdout);
  }
  to_log(text);
}

void warn(const std::string& line) {
  clear_progress();
  std::fflush(stdout);
  fmt::print(stderr, "{}\n", line);
  to_log(line);
}

void error(const std::string& line) { warn(line); }

void progress(const std::string& line) {
  State& s = state();
  const auto now = Clock::now();
  const bool line_due =
      s.first_line || std::chrono::duration<double>(now - s.last_line).count() >= s.line_seconds * 0.999;
  if (line_due) {
    s.first_line = false;
    s.last_line = now;
    to_log(line);
  }
  if (s.quiet) return;
  if (stderr_tty()) {
    fmt::print(stderr, "\r\033[K{}", line);
    std::fflush(stderr);
    s.progress_shown = true;
    if (line_due && !stdout_tty()) fmt::print("{}\n", line);
  } else if (line_due && !stdout_tty()) {
    fmt::print("{}\n", line);
  } else if (line_due && !stderr_tty()) {
    fmt::print(stderr, "{}\n", line);
  }
}

void end_progress() {
  State& s = state();
  if (!s.progress_shown) return;
  std::fputs("\n", stderr);
  s.progress_shown = false;
}

std::string duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const auto t = static_cast<long long>(std::llround(seconds));
  if (t >= 86400) return fmt::format("{} d {} h", t / 86400, (t % 86400) / 3600);
  if (t >= 3600) return fmt::format("{} h {} min", t / 3600, (t % 3600) / 60);
  if (t >= 60) return fmt::format("{} min {} s", t / 60, t % 60);
  return fmt::format("{} s", t);
}

}  // namespace qs::console
