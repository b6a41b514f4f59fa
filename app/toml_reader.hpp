// Validating access to a TOML table (toml11): every lookup is recorded so that keys
// never looked up are refused as unknown; errors name the file, line and key path.
// Shared by scene files (app/scene.cpp) and case files (app/case.cpp).
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <toml.hpp>
#include <vector>

#include "app/text_file.hpp"
#include "checkpoint/config.hpp"
#include "state/error.hpp"
#include "state/limits.hpp"
#include "state/vec3.hpp"

namespace qs::cfg {

// The tables that make a TOML file a case file rather than a scene file (both kinds
// may have [run] and [output]; [engine] is the old name of a case's [run]).
inline constexpr const char* kCaseTables[] = {"case", "sample", "preparation", "shear", "engine"};

// TOML text parsed as the file `name` (for locations in messages).
inline toml::value parse_toml(const std::string& text, const std::string& name) {
  check_toml_nesting(text, name);
  try {
    std::istringstream in(text);
    return toml::parse(in, name);
  } catch (const std::exception& e) {
    throw Error("cannot parse " + name + ": " + e.what());
  }
}

inline std::string where(const toml::value& v) {
  const auto loc = v.location();
  return loc.file_name() + ":" + std::to_string(loc.line());
}

class Reader {
 public:
  Reader(const toml::value& v, std::string path) : v_(v), path_(std::move(path)) {
    if (!v_.is_table()) throw Error(where(v_) + ": '" + path_ + "' must be a table");
  }

  bool has(const std::string& k) const { return v_.as_table().count(k) != 0; }
  const toml::value& raw(const std::string& k) {
    used_.insert(k);
    return v_.as_table().at(k);
  }
  std::string key(const std::string& k) const { return path_.empty() ? k : path_ + "." + k; }

  double number(const std::string& k, std::optional<double> def = std::nullopt) {
    if (!has(k)) return required(k, def);
    const auto& x = raw(k);
    // nan and inf are TOML numbers but no quicksand setting (a wall at inf lets every
    // particle through, an infinite box lists no pair): refused here, for every key.
    if (x.is_floating()) {
      if (!std::isfinite(x.as_floating()))
        throw Error(where(x) + ": key '" + key(k) + "' must be a finite number, got " +
                    (std::isnan(x.as_floating()) ? "nan"
                     : x.as_floating() > 0       ? "inf"
                                                 : "-inf"));
      return x.as_floating();
    }
    if (x.is_integer()) return static_cast<double>(x.as_integer());
    throw Error(where(x) + ": key '" + key(k) + "' must be a number");
  }
  double positive(const std::string& k, std::optional<double> def = std::nullopt) { return in(k, kPositive, def); }
  // A number in one of the ranges of state/limits.hpp.
  double in(const std::string& k, const Range& range, std::optional<double> def = std::nullopt) {
    const double x = number(k, def);
    if (const std::string p = range.problem(x); !p.empty()) fail(k, p);
    return x;
  }
  double nonnegative(const std::string& k, std::optional<double> def = std::nullopt) {
    return in(k, kNonnegative, def);
  }
  std::int64_t integer(const std::string& k, std::optional<std::int64_t> def = std::nullopt) {
    if (!has(k)) return required(k, def);
    const auto& x = raw(k);
    if (!x.is_integer()) throw Error(where(x) + ": key '" + key(k) + "' must be an integer");
    return x.as_integer();
  }
  bool boolean(const std::string& k, bool def) {
    if (!has(k)) return def;
    const auto& x = raw(k);
    if (!x.is_boolean()) throw Error(where(x) + ": key '" + key(k) + "' must be true or false");
    return x.as_boolean();
  }
  std::string string(const std::string& k, std::optional<std::string> def = std::nullopt) {
    if (!has(k)) return required(k, def);
    const auto& x = raw(k);
    if (!x.is_string()) throw Error(where(x) + ": key '" + key(k) + "' must be a string");
    return x.as_string().str;
  }
  std::string choice(const std::string& k, const std::vector<std::string>& allowed, const std::string& def) {
    const std::string s = string(k, def);
    if (std::find(allowed.begin(), allowed.end(), s) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + ("'" + a + "'");
      fail(k, "must be one of " + list + ", got '" + s + "'");
    }
    return s;
  }
  Vec3 vec3(const std::string& k, std::optional<Vec3> def = std::nullopt) {
    if (!has(k)) return required(k, def);
    const auto& x = raw(k);
    if (!x.is_array() || x.as_array().size() != 3)
      throw Error(where(x) + ": key '" + key(k) + "' must be an array of 3 numbers");
    Vec3 out;
    for (int a = 0; a < 3; ++a) {
      const auto& e = x.as_array()[static_cast<std::size_t>(a)];
      if (e.is_floating())
        out[a] = e.as_floating();
      else if (e.is_integer())
        out[a] = static_cast<double>(e.as_integer());
      else
        throw Error(where(e) + ": key '" + key(k) + "' must be an array of 3 numbers");
      if (!std::isfinite(out[a])) fail(k, "must be finite");
    }
    return out;
  }
  std::array<bool, 3> bool3(const std::string& k, std::array<bool, 3> def) {
    if (!has(k)) return def;
    const auto& x = raw(k);
    if (!x.is_array() || x.as_array().size() != 3)
      throw Error(where(x) + ": key '" + key(k) + "' must be an array of 3 booleans");
    std::array<bool, 3> out{};
    for (std::size_t a = 0; a < 3; ++a) {
      const auto& e = x.as_array()[a];
      if (!e.is_boolean()) throw Error(where(e) + ": key '" + key(k) + "' must be an array of 3 booleans");
      out[a] = e.as_boolean();
    }
    return out;
  }
  // Array of tables (or absent).
  std::vector<Reader> tables(const std::string& k) {
    std::vector<Reader> out;
    if (!has(k)) return out;
    const auto& x = raw(k);
    if (!x.is_array()) throw Error(where(x) + ": '" + key(k) + "' must be an array of tables ([[" + key(k) + "]])");
    const auto& arr = x.as_array();
    for (std::size_t i = 0; i < arr.size(); ++i) out.emplace_back(arr[i], key(k) + "[" + std::to_string(i) + "]");
    return out;
  }
  std::optional<Reader> table(const std::string& k) {
    if (!has(k)) return std::nullopt;
    return Reader(raw(k), key(k));
  }
  // Refuses keys that were never looked up.
  void finish() const {
    for (const auto& [k, x] : v_.as_table())
      if (!used_.count(k)) throw Error(where(x) + ": unknown key '" + key(k) + "'");
  }
  [[noreturn]] void fail(const std::string& k, const std::string& why) {
    const auto& x = v_.as_table().count(k) ? v_.as_table().at(k) : v_;
    throw Error(where(x) + ": key '" + key(k) + "' " + why);
  }
  std::string context() const { return where(v_) + (path_.empty() ? "" : " [" + path_ + "]"); }
  const std::string& path() const { return path_; }

 private:
  // The default of an absent key; an absent key without one is an error.
  template <class T>
  T required(const std::string& k, const std::optional<T>& def) const {
    if (!def) throw Error(context() + ": missing key '" + key(k) + "'");
    return *def;
  }
  const toml::value& v_;
  std::string path_;
  std::set<std::string> used_;
};

}  // namespace qs::cfg
