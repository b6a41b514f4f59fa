// The study's commands: prepare, shear, sweep (and the resume handlers of their
// checkpoints). Registered on the command line by main.
#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <string>

#include "checkpoint/checkpoint.hpp"
#include "engine/system.hpp"
#include "protocols/config.hpp"

namespace qs {

void add_protocol_commands(CLI::App& app, int& exit_code);
// --progress and --progress-every of the commands that run a protocol (prepare, shear, resume).
void add_progress_options(CLI::App* cmd);

// Case keys a shear test may change from those its prepared sample was made with (the
// preparation does not read them).
inline const std::vector<std::string> kShearOverrides = {"shear", "output", "run.threads"};

// The prepare and shear commands as functions (the Python interface calls them too).
// `on_control`, when set, is called with the System at every control point of the
// protocol (every servo.interval or record_interval steps), after the trajectory dump;
// it must not change the System. Return 0; throw qs::Error on bad input.
using ControlHook = std::function<void(const System&)>;
int run_prepare(protocols::CaseConfig c, const std::string& out, int threads, bool dry_run, bool overwrite,
                const ControlHook& on_control = {});
int run_shear(protocols::CaseConfig c, const std::string& from, const std::string& out, int threads, bool overwrite,
              const ControlHook& on_control = {});

// `quicksand check` of a case file: `prepare --dry-run` (validate, build the initial
// sample, check the time step, list the stages).
int check_case(const std::string& path);

// Continue a preparation or shear run from <dir>/checkpoint.h5 (info read from it);
// what they print follows app/console.hpp (quiet, log.txt).
int resume_prepare(const std::string& dir, const CheckpointInfo& info, int threads);
int resume_shear(const std::string& dir, const CheckpointInfo& info, int threads);

// Writes <dir>/sample.h5: the measures of a prepared sample (e, D_r, z_m, fabric, ...)
// with the case's name, protocol and mu_1, for `figures` and Table 2.
void write_sample_measures(const System& s, const protocols::CaseConfig& c, const std::string& dir);

}  // namespace qs
