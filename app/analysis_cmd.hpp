// The `analyze` and `figures` subcommands (docs/analysis.md):
//   quicksand analyze CHECKPOINT.h5 [--e-max X --e-min X] [--json] [--write sample.h5 --sample NAME --protocol PA]
//   quicksand analyze SERIES.h5 | CASE_FOLDER [--ru-threshold X --p-threshold X] [--json]
//   quicksand figures CAMPAIGN_FOLDER [--out DIR] [--python PATH] [--script PATH]
#pragma once
#include <CLI/CLI.hpp>

namespace qs {

// Registers both subcommands on app. Their callbacks run during app.parse() and set
// exit_code (0 on success). A qs::Error from bad input is printed as
// "quicksand: error: ..." and gives exit_code 2 (3 for any other exception), so the
// caller only has to return exit_code after parsing.
void add_analysis_commands(CLI::App& app, int& exit_code);

}  // namespace qs
