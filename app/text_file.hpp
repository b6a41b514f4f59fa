// Reading a whole input file (scene, case, campaign) as text.
#pragma once
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "state/error.hpp"

namespace qs::cfg {

// The whole text of a file; `what` names it in the error ("case file", "scene file").
// Only regular files: a FIFO would block the read and /dev/zero never end it.
// Configuration files are small: one above kMaxTextFileBytes is refused, not read.
inline constexpr std::uintmax_t kMaxTextFileBytes = std::uintmax_t{16} << 20;

inline void check_regular_file(const std::string& path, const std::string& what, std::uintmax_t max_bytes) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st)) throw Error("cannot open " + what + " '" + path + "': no such file");
  if (!std::filesystem::is_regular_file(st))
    throw Error(what + " '" + path + "' is not a regular file (a folder, a FIFO or a device)");
  const auto size = std::filesystem::file_size(path, ec);
  if (!ec && size > max_bytes)
    throw Error(what + " '" + path + "' is " + std::to_string(size >> 20) + " MiB, more than the " +
                std::to_string(max_bytes >> 20) + " MiB a " + what + " may have");
}

inline std::string read_text_file(const std::string& path, const std::string& what) {
  check_regular_file(path, what, kMaxTextFileBytes);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open " + what + " '" + path + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace qs::cfg
