#include "state.hpp"

#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "state/error.hpp"

namespace qs::protocols {

void put(StateMap& m, const std::string& key, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%a", v);
  m[key] = buf;
}
void put(StateMap& m, const std::string& key, std::int64_t v) { m[key] = std::to_string(v); }
void put(StateMap& m, const std::string& key, const std::string& v) { m[key] = v; }
void put(StateMap& m, const std::string& key, const std::mt19937_64& rng) {
  std::ostringstream s;
  s << rng;
  m[key] = s.str();
}

const std::string& get_string(const StateMap& m, const std::string& key) {
  auto it = m.find(key);
  if (it == m.end()) throw Error("protocol state: missing key '" + key + "'");
  return it->second;
}

double get_double(const StateMap& m, const std::string& key) {
  const std::string& s = get_string(m, key);
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0') throw Error("protocol state: key '" + key + "' is not a number: '" + s + "'");
  return v;
}

std::int64_t get_int(const StateMap& m, const std::string& key) {
  const std::string& s = get_string(m, key);
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0') throw Error("protocol state: key '" + key + "' is not an integer: '" + s + "'");
  return v;
}

void get_rng(const StateMap& m, const std::string& key, std::mt19937_64& rng) {
  std::istringstream s(get_string(m, key));
  s >> rng;
  if (s.fail()) throw Error("protocol state: key '" + key + "' is not a generator state");
}

}  // namespace qs::protocols
