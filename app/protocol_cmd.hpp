// The study's commands: prepare, shear, sweep (and the resume handlers of their
// checkpoints). Registered on the command line by main.
#pragma once
#include <CLI/CLI.hpp>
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
