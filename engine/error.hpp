// One exception type for every user-facing error: bad scene, bad parameter,
// unstable time step. The message names the offending item; the app prints it and
// exits non-zero.
#pragma once
#include <stdexcept>
#include <string>

namespace qs {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace qs
