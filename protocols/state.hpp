// The protocols' own state as text key/value pairs (stored in a checkpoint's
// /protocol group). Doubles are written as hex floats so they read back exactly;
// the generator state as the standard library's text form of std::mt19937_64.
#pragma once
#include <cstdint>
#include <map>
#include <random>
#include <string>

namespace qs::protocols {

using StateMap = std::map<std::string, std::string>;

void put(StateMap& m, const std::string& key, double v);
void put(StateMap& m, const std::string& key, std::int64_t v);
void put(StateMap& m, const std::string& key, const std::string& v);
void put(StateMap& m, const std::string& key, const std::mt19937_64& rng);

// Throw qs::Error naming the key when it is missing or malformed.
double get_double(const StateMap& m, const std::string& key);
std::int64_t get_int(const StateMap& m, const std::string& key);
const std::string& get_string(const StateMap& m, const std::string& key);
void get_rng(const StateMap& m, const std::string& key, std::mt19937_64& rng);

// The same, by the type of the value, for lists of fields shared by save and load.
inline void put(StateMap& m, const std::string& key, int v) { put(m, key, std::int64_t{v}); }
inline void get(const StateMap& m, const std::string& key, double& v) { v = get_double(m, key); }
inline void get(const StateMap& m, const std::string& key, std::int64_t& v) { v = get_int(m, key); }
inline void get(const StateMap& m, const std::string& key, int& v) { v = static_cast<int>(get_int(m, key)); }
inline void get(const StateMap& m, const std::string& key, std::string& v) { v = get_string(m, key); }

// Uniform in [a, b] from the top 53 bits of one draw (the same on every standard
// library, unlike std::uniform_real_distribution).
inline double uniform(std::mt19937_64& rng, double a, double b) {
  return a + (b - a) * (static_cast<double>(rng() >> 11) * 0x1.0p-53);
}

}  // namespace qs::protocols
