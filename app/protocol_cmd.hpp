// The study's commands: prepare, shear, sweep (and the resume handlers of their
// checkpoints). Registered on the command line by main.
#pragma once
#include <CLI/CLI.hpp>
#include <string>

#include "checkpoint/checkpoint.hpp"

namespace qs {

void add_protocol_commands(CLI::App& app, int& exit_code);

// Continue a preparation or shear run from <dir>/checkpoint.h5 (info read from it).
int resume_prepare(const std::string& dir, const CheckpointInfo& info, int threads, bool quiet);
int resume_shear(const std::string& dir, const CheckpointInfo& info, int threads, bool quiet);

}  // namespace qs
