// Checkpoint subcommands of the quicksand binary:
//   quicksand info CHECKPOINT.h5                      describe a checkpoint
//   quicksand import DATA.lmp --scene S.toml --out CK.h5   a LIGGGHTS data file as a starting state
//   quicksand resume DIR [--threads N]                continue DIR/checkpoint.h5
// Callbacks throw qs::Error on bad input (main prints it and exits 2) and set
// exit_code otherwise.
#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <string>

#include "checkpoint/checkpoint.hpp"

namespace qs {

void add_checkpoint_commands(CLI::App& app, int& exit_code);

// `quicksand resume DIR` reads DIR/checkpoint.h5 and hands it to the handler of the
// command that wrote it (protocol key "command"); "run" is built in. A handler
// continues the work in DIR and returns the exit code. Registering a command again
// replaces its handler.
using ResumeHandler = std::function<int(const std::string& dir, const CheckpointInfo& info, int threads)>;
void register_resume_handler(const std::string& command, ResumeHandler handler);

// The dispatch behind `quicksand resume` (threads 0 = OpenMP's default). Throws
// qs::Error for a checkpoint without a command or with one no handler is registered for.
int resume(const std::string& dir, int threads);

// The text of `quicksand info` for a checkpoint file.
std::string describe_checkpoint(const std::string& path, bool exact = false);

}  // namespace qs
