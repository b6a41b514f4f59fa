// Configuration identity for checkpoints: a stable hash of a scene/case TOML text
// (insensitive to comments, key order, whitespace and number spelling) and the list
// of settings in which two configurations differ.
#pragma once
#include <string>
#include <vector>

namespace qs {

// Arrays and inline tables nest at most this deep in any configuration text. toml11
// parses them recursively: 10000 nested arrays (20 KB) overflow the stack.
inline constexpr int kMaxTomlDepth = 64;

// Throws qs::Error("<name>:<line>: ...") when arrays and inline tables nest deeper
// than kMaxTomlDepth (brackets in strings and comments do not count). Every TOML
// text is checked with it before it is parsed.
void check_toml_nesting(const std::string& toml_text, const std::string& name);

// One line per leaf value, "key.path = value", sorted by path: tables nest with '.',
// array elements as path[i], strings quoted, floats in shortest round-trip form (an
// integral float prints like the integer: 2650.0 and 2650 are the same setting).
// Throws qs::Error if the text is not TOML (`name` is used in the message).
std::string normalized_config(const std::string& toml_text, const std::string& name = "configuration");

// "fnv1a64:<16 hex>" of normalized_config(toml_text). A text that is not TOML is
// hashed as it is (prefixed "raw:"), so any text can be stored.
std::string scene_hash(const std::string& toml_text);

// The settings in which `requested` differs from `stored`, each entry starting with
// its key path: "run.dt changed (checkpoint 1e-06, requested 2e-06)",
// "output.x added (requested 3)", "wall[1].name removed (checkpoint \"lid\")".
// Paths equal to or below an entry of allowed_overrides ("shear" covers "shear.rate"
// and "shear[0].x") are not listed. Sorted by path. Old key names compare as their
// new ones ([engine] as [run], output.checkpoint_interval as output.checkpoint_every),
// in both texts and in allowed_overrides' terms. Throws qs::Error naming which text
// is not TOML.
std::vector<std::string> config_differences(const std::string& stored_toml, const std::string& requested_toml,
                                            const std::vector<std::string>& allowed_overrides = {});

}  // namespace qs
