// One exception type for every user-facing error: bad scene, bad parameter,
// unstable time step. The message names the offending item; the app prints it and
// exits non-zero.
#pragma once
#include <cstdio>
#include <stdexcept>
#include <string>

namespace qs {

// A number as the engine's messages print it (4 significant digits).
inline std::string msg_num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// A stability guard tripped during a run (engine/guards.hpp): a non-finite value, an
// overlap or a speed beyond its bound, exploding kinetic energy, or a wall set to move
// too fast. Thrown from System::advance before the step returns, so nothing of the
// bad state has been written by a caller that writes after each step. The message
// names the step, the particle id(s) or wall, the value and the likely cause.
class InstabilityError : public Error {
 public:
  explicit InstabilityError(const std::string& what) : Error(what) {}
};

// A run stopped on request (SIGTERM or SIGINT): the protocol wrote checkpoint.h5
// first, so `quicksand resume` continues it exactly. The front end exits with
// 128 + the signal number.
class Interrupted : public Error {
 public:
  Interrupted(const std::string& what, int signal) : Error(what), signal_(signal) {}
  int signal() const { return signal_; }

 private:
  int signal_;
};

}  // namespace qs
