// Campaigns: the sample x CSR matrix of a liquefaction study from one file.
// `quicksand campaign FILE` prepares every sample once, runs every shear case from its
// shared prepared checkpoint, keeps <root>/manifest.toml (case, status, checkpoint
// hashes, start/end, N_IL, folder) and writes the report (Table 2, Figs. 4-7) at the
// end. Interrupted, the same command continues: finished cases are skipped, started
// ones resume from their checkpoint.h5, failed ones are reported (and retried with
// --retry-failed). Cases run as child processes over the local cores, or, under
// `mpirun -n K`, over K ranks (rank 0 keeps the manifest and assigns cases as ranks
// become free). docs/user-guide.md ("Campaigns") documents the file and the layout.
#pragma once
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace qs::campaign {

struct SampleSpec {
  std::string name;        // folder under the root
  std::string case_file;   // absolute; "" when only a checkpoint is given
  std::string checkpoint;  // absolute prepared checkpoint, or "" (prepare from case_file)
  std::vector<double> csr;
  // CSRs (a subset of csr) whose tests run on past initial liquefaction for
  // past_liquefaction_cycles cycles, as the paper's Fig. 4 shows them; the others
  // stop as their case file says.
  std::vector<double> past_liquefaction;
  double past_liquefaction_cycles = 2.0;
};

struct Spec {
  std::string file;  // the campaign file (absolute)
  std::string name;
  std::string root;    // output root (absolute)
  int jobs = 0;        // cases at once per machine (0: cores / threads locally, 1 per rank with MPI)
  int threads = 0;     // OpenMP threads per case (0: cores / jobs)
  bool report = true;  // figures and Table 2 at the end
  std::vector<SampleSpec> samples;
};

// Reads and validates a campaign file (TOML); paths in it are relative to its folder.
// Errors name the file, line and key.
Spec load_spec(const std::string& path);

struct Options {
  std::string out;            // overrides [campaign] output
  int jobs = 0, threads = 0;  // override the file's
  bool retry_failed = false;
  bool no_report = false;
  bool dry_run = false;
  bool quiet = false;
};

// Runs (or continues) a campaign; returns the exit code (0: every case done).
int run(const std::string& file, const Options& opt);

void add_commands(CLI::App& app, int& exit_code);

}  // namespace qs::campaign
