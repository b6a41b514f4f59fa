// Reading a whole input file (scene, case, campaign) as text.
#pragma once
#include <fstream>
#include <sstream>
#include <string>

#include "state/error.hpp"

namespace qs::cfg {

// The whole text of a file; `what` names it in the error ("case file", "scene file").
inline std::string read_text_file(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open " + what + " '" + path + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace qs::cfg
