// What a command prints, and its log. A command with an output folder opens
// <folder>/log.txt (appended to, line-buffered, as LAMMPS writes log.lammps); from then
// on everything it prints, warns, reports as progress or fails with is written there as
// well as to the terminal, line by line, so a `kill -9` loses nothing already said.
//
// Progress: on a terminal (stderr) one line rewritten in place at every call; as lines,
// one every line_seconds (60 by default), in the log and on stdout when stdout is a file
// or a pipe (`quicksand prepare case.toml > out.txt` shows its progress as it goes).
#pragma once
#include <fmt/format.h>

#include <string>

namespace qs::console {

// The command line, for the log's header ("# quicksand ... on HOST: ARGS").
void set_command_line(int argc, char** argv);
// --quiet: stdout and the progress line get nothing (errors still go to stderr); the log
// still gets everything.
void set_quiet(bool quiet);
bool quiet();
// Seconds between progress lines (--progress-every).
void set_line_seconds(double seconds);
// How often a command should call progress(): 1 s with a terminal on stderr, else the
// line interval.
double tick_seconds();

// Opens <dir>/log.txt for appending and writes the header line. Nothing is opened when
// stdout already is that file (a campaign or sweep case, whose output the parent sends
// there). A second call for another folder switches to it.
void open_log(const std::string& dir);
void close_log();

// Text with its own newlines: to stdout (unless quiet) and to the log.
void say(const std::string& text);
template <class... A>
void print(fmt::format_string<A...> f, A&&... a) {
  say(fmt::format(f, std::forward<A>(a)...));
}
// One line (newline added) to stderr and the log; shown even when quiet.
void warn(const std::string& line);
void error(const std::string& line);

// The live progress line (no newline).
void progress(const std::string& line);
// Ends a progress line shown on the terminal (a newline), so what follows starts clean.
void end_progress();

std::string now_utc();    // "2026-12-20T23:19:27Z"
std::string host_name();  // this machine's name

// "1 h 12 min", "3 min 20 s", "42 s": a duration for ETAs and stage summaries.
std::string duration(double seconds);

}  // namespace qs::console
