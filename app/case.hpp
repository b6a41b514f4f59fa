// Case files (TOML, read by toml11): one sample's material, gradation, preparation
// protocol and shear test. Every key is validated before anything runs; unknown keys,
// wrong types and out-of-range values are refused with the file, line and key path.
// docs/user-guide.md lists every key with its unit, default and range.
#pragma once
#include <string>

#include "protocols/config.hpp"

namespace qs {

protocols::CaseConfig parse_case(const std::string& text, const std::string& name);
protocols::CaseConfig load_case(const std::string& path);
// Whether a TOML file is a case file rather than a scene file: no [run] table, and one
// of [case], [sample], [preparation], [shear], [engine]. Throws on unreadable TOML.
bool is_case_file(const std::string& path);

}  // namespace qs
