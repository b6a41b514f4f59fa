// HDF5 checkpoints of a System (layout: docs/checkpoint-format.md). A checkpoint
// holds everything advance() needs to continue bit for bit: particles and contact
// lists in memory order, wall state, settings, materials and the neighbour-list
// bookkeeping. Every dataset carries HDF5's Fletcher32 checksum, verified on read.
#pragma once
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "checkpoint/xdmf.hpp"
#include "engine/system.hpp"

namespace qs {

// 2: root attribute scene_hash (version 1 files, without it, are still read).
inline constexpr int kCheckpointFormatVersion = 2;
inline constexpr const char* kCheckpointKind = "quicksand-checkpoint";

struct CheckpointInfo {
  int format_version = kCheckpointFormatVersion;  // on write: always the current one
  std::string stage;                              // e.g. "prepared", "shear"
  std::string engine_version;                     // version and git revision of the writer
  std::string scene_text;                         // the full scene/case configuration (may be empty)
  std::string parent_hash;                        // lineage: hash of the checkpoint this run started from
  // The protocol's own state (stage, counters, servo integrators, RNG state, ...) as
  // text key/value pairs, stored as the string datasets /protocol/keys and
  // /protocol/values. Numbers are written so that they read back exactly.
  std::map<std::string, std::string> protocol;
  // (The root attribute scene_hash is written as scene_hash(scene_text), see
  // checkpoint/config.hpp, and verified against the scene text on read.)
};

struct WriteOptions {
  bool compress = false;  // shuffle + deflate on every dataset (Fletcher32 stays)
  int gzip_level = 4;     // deflate level, 1..9
  bool xdmf = true;       // also write the XDMF description beside the file
};

// Writes atomically: to path + ".tmp", flushed and closed, then renamed over path.
// On any error the tmp file is removed and an existing file at path is untouched.
// Throws qs::Error naming the file. With opt.xdmf, xdmf_path(path) is then written
// the same way (tmp + rename) for ParaView.
void write_checkpoint(const System& sys, const std::string& path, const CheckpointInfo& info,
                      const WriteOptions& opt = {});

// Reads a checkpoint into out (replaced only on success), restored so that
// out.advance() continues exactly. Refuses, with qs::Error naming the file and the
// problem: a missing, truncated or non-HDF5 file, another kind, a newer format
// version, a missing dataset, a checksum mismatch, a scene_hash that does not match
// the stored scene text.
void read_checkpoint(const std::string& path, System& out, CheckpointInfo* info = nullptr);

// The whole-file hash stamped in a checkpoint's user block ("fnv1a64:<16 hex>"), for
// lineage records; throws qs::Error if the file has none or does not match it.
std::string checkpoint_hash(const std::string& path);

// Stamps the whole-file hash anew after the file was edited in place: for tests and
// fuzzing, which need files whose hash is valid but whose content is forged. Nothing
// else may call it: an edited checkpoint is exactly what the hash exists to refuse.
void restamp_checkpoint_hash(const std::string& path);

// What a command requires of a checkpoint it starts from.
struct CheckpointExpectation {
  std::string stage_prefix;  // info.stage must start with this ("" = any stage)
  std::string command;       // info.protocol["command"] must equal this ("" = any)
  bool check_scene = false;  // compare the stored scene text with scene_text below
  std::string scene_text;    // the configuration the command asks for (TOML)
  // Key-path prefixes allowed to differ (e.g. "shear", "output", "run.steps").
  std::vector<std::string> allowed_overrides;
};

// Throws qs::Error("checkpoint '<path>': ...") naming the mismatch: the stage, the
// command that wrote it, or every differing setting (config_differences).
void expect_checkpoint(const std::string& path, const CheckpointInfo& info, const CheckpointExpectation& want);

// Test hook: called after each group is written (with the group name); a throwing
// hook simulates an interrupted write. Empty by default.
extern std::function<void(const std::string&)> checkpoint_write_hook;

}  // namespace qs
