// A campaign's cases and its manifest (<root>/manifest.toml): what each case is, where
// it runs, its status, and what its outputs say once it is done. Rank 0 rewrites the
// manifest after every change; the next run of the same campaign reads it back.
#pragma once
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "app/campaign.hpp"

namespace qs::campaign {

enum class Kind { Prepare, Checkpoint, Shear };
const char* kind_name(Kind k);

// Pending: to run (or resume). Running: handed out. Done: outputs complete. Failed: its
// process failed (run again with --retry-failed). Blocked: its sample failed.
// Interrupted: stopped by a signal; the next run resumes it.
enum class Status { Pending, Running, Done, Failed, Blocked, Interrupted };
const char* status_name(Status s);
Status parse_status(const std::string& s);  // an unknown name reads as Pending

struct Case {
  std::string id;  // "<sample>/prepare" or "<sample>/csr-<CSR>"
  std::string sample;
  Kind kind = Kind::Shear;
  double csr = 0;
  double cycles_after = -1;  // shear: cycles past initial liquefaction (-1: the case file's)
  std::string dir;           // absolute
  std::string rel;           // relative to the root
  std::string case_file, from;
  int depends = -1;  // the case that makes `from` (-1: none)
  // Manifest fields.
  Status status = Status::Pending;
  std::string started, ended, host, error, checkpoint_hash, result_hash;
  int attempts = 0;
  // User + system time of the case's processes, summed over the attempts this campaign
  // reaped, or the case's own account (cpu.toml) when that is larger.
  double cpu_seconds = 0;
  bool liquefied = false;
  double n_il = std::nan(""), cycles = std::nan("");
};

std::string manifest_path(const Spec& s);

// Written atomically (tmp + rename) after every change, by rank 0 only.
void write_manifest(const Spec& s, const std::vector<Case>& cases);
// The previous run's records, by case id (empty without a manifest).
std::map<std::string, Case> read_manifest(const Spec& s);

// The cases of a campaign, in file order: each sample's preparation (or given
// checkpoint), then its shear tests, which depend on it.
std::vector<Case> make_cases(const Spec& s);
// Whether a case's outputs are all there.
bool finished_outputs(const Case& c);
// The case text stored in a checkpoint (for folders left by another case).
std::string stored_case_text(const std::string& path);
// Fills the manifest's result fields of a finished case from its outputs.
void record_results(Case& c);
// The last line of a case's log that says what went wrong, with its exit status.
std::string log_error(const std::string& dir, int status);
// A sample given as a checkpoint: its case text (unless a case file is given) and its
// measures are written into the sample's folder once.
void adopt_checkpoint(const Case& c, const SampleSpec& x);

}  // namespace qs::campaign
