#include "config.hpp"

#include <charconv>
#include <cstdint>
#include <cstdio>
#include <map>
#include <sstream>
#include <toml.hpp>

#include "state/error.hpp"

namespace qs {

namespace {

using Flat = std::map<std::string, std::string>;  // key path -> value text

toml::value parse(const std::string& text, const std::string& name) {
  check_toml_nesting(text, name);
  try {
    std::istringstream in(text);
    return toml::parse(in, name);
  } catch (const std::exception& e) {
    throw Error("the " + name + " is not valid TOML: " + e.what());
  }
}

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

// Bare keys as they are; anything else quoted, so that paths stay unambiguous.
std::string key_text(const std::string& k) {
  bool bare = !k.empty();
  for (const char c : k)
    bare = bare && ((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-');
  return bare ? k : quoted(k);
}

std::string number_text(double x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

template <class T>
std::string streamed(const T& x) {
  std::ostringstream s;
  s << x;
  return s.str();
}

void flatten(const toml::value& v, const std::string& path, Flat& out) {
  switch (v.type()) {
    case toml::value_t::table: {
      const auto& t = v.as_table();
      if (t.empty()) out[path] = "{}";
      for (const auto& [k, x] : t) flatten(x, path.empty() ? key_text(k) : path + "." + key_text(k), out);
      return;
    }
    case toml::value_t::array: {
      const auto& a = v.as_array();
      if (a.empty()) out[path] = "[]";
      for (std::size_t i = 0; i < a.size(); ++i) flatten(a[i], path + "[" + std::to_string(i) + "]", out);
      return;
    }
    case toml::value_t::boolean:
      out[path] = v.as_boolean() ? "true" : "false";
      return;
    case toml::value_t::integer:
      out[path] = std::to_string(v.as_integer());
      return;
    case toml::value_t::floating:
      out[path] = number_text(v.as_floating());
      return;
    case toml::value_t::string:
      out[path] = quoted(v.as_string().str);
      return;
    case toml::value_t::offset_datetime:
      out[path] = streamed(v.as_offset_datetime());
      return;
    case toml::value_t::local_datetime:
      out[path] = streamed(v.as_local_datetime());
      return;
    case toml::value_t::local_date:
      out[path] = streamed(v.as_local_date());
      return;
    case toml::value_t::local_time:
      out[path] = streamed(v.as_local_time());
      return;
    default:
      out[path] = "?";
      return;
  }
}

Flat flat_of(const std::string& text, const std::string& name) {
  Flat f;
  flatten(parse(text, name), "", f);
  return f;
}

bool allowed(const std::string& path, const std::vector<std::string>& prefixes) {
  for (const auto& p : prefixes) {
    if (p.empty()) continue;
    if (path.compare(0, p.size(), p) != 0) continue;
    if (path.size() == p.size() || path[p.size()] == '.' || path[p.size()] == '[') return true;
  }
  return false;
}

std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const char c : s) h = (h ^ static_cast<unsigned char>(c)) * 0x100000001b3ull;
  return h;
}

}  // namespace

void check_toml_nesting(const std::string& t, const std::string& name) {
  int depth = 0, line = 1;
  const std::size_t n = t.size();
  auto starts = [&](std::size_t i, const char* q) { return t.compare(i, 3, q) == 0; };
  for (std::size_t i = 0; i < n; ++i) {
    const char c = t[i];
    if (c == '\n') {
      ++line;
    } else if (c == '#') {  // a comment runs to the end of the line
      while (i + 1 < n && t[i + 1] != '\n') ++i;
    } else if (c == '"' || c == '\'') {
      const bool multi = starts(i, c == '"' ? "\"\"\"" : "'''");
      const bool escapes = c == '"';
      i += multi ? 3 : 1;
      for (; i < n; ++i) {
        if (t[i] == '\n') {
          ++line;
          if (!multi) break;  // an unterminated string: the parser says so
        }
        if (escapes && t[i] == '\\') {
          ++i;
          if (i < n && t[i] == '\n') ++line;
          continue;
        }
        if (t[i] == c && (!multi || starts(i, c == '"' ? "\"\"\"" : "'''"))) {
          // A multi-line string may end in up to 5 quotes (up to 2 of them content).
          if (multi) {
            std::size_t end = i;
            while (end < n && end - i < 5 && t[end] == c) ++end;
            i = end - 1;
          }
          break;
        }
      }
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxTomlDepth)
        throw Error(name + ":" + std::to_string(line) + ": arrays and inline tables nest deeper than " +
                    std::to_string(kMaxTomlDepth) + " levels; no quicksand file needs that");
    } else if (c == ']' || c == '}') {
      if (depth > 0) --depth;
    }
  }
}

std::string normalized_config(const std::string& toml_text, const std::string& name) {
  std::string out;
  for (const auto& [k, v] : flat_of(toml_text, name)) out += k + " = " + v + "\n";
  return out;
}

std::string scene_hash(const std::string& toml_text) {
  std::string norm;
  try {
    norm = normalized_config(toml_text);
  } catch (const Error&) {
    norm = "raw:" + toml_text;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx", static_cast<unsigned long long>(fnv1a(norm)));
  return buf;
}

namespace {

// Old names of keys, compared as their new ones: a case file renamed to the current
// vocabulary is the same case as the one a checkpoint stores.
constexpr std::pair<const char*, const char*> kAliases[] = {{"engine", "run"},
                                                            {"output.checkpoint_interval", "output.checkpoint_every"}};

Flat canonical(const Flat& f) {
  Flat out;
  for (const auto& [k, v] : f) {
    std::string key = k;
    for (const auto& [old_name, new_name] : kAliases) {
      const std::size_t n = std::char_traits<char>::length(old_name);
      if (key.compare(0, n, old_name) == 0 && (key.size() == n || key[n] == '.' || key[n] == '['))
        key = new_name + key.substr(n);
    }
    out[key] = v;
  }
  return out;
}

}  // namespace

std::vector<std::string> config_differences(const std::string& stored_toml, const std::string& requested_toml,
                                            const std::vector<std::string>& allowed_overrides) {
  const Flat a = canonical(flat_of(stored_toml, "stored configuration"));
  const Flat b = canonical(flat_of(requested_toml, "requested configuration"));
  std::vector<std::string> out;
  auto ia = a.begin();
  auto ib = b.begin();
  // Merge of the two sorted maps.
  while (ia != a.end() || ib != b.end()) {
    if (ib == b.end() || (ia != a.end() && ia->first < ib->first)) {
      if (!allowed(ia->first, allowed_overrides)) out.push_back(ia->first + " removed (checkpoint " + ia->second + ")");
      ++ia;
    } else if (ia == a.end() || ib->first < ia->first) {
      if (!allowed(ib->first, allowed_overrides)) out.push_back(ib->first + " added (requested " + ib->second + ")");
      ++ib;
    } else {
      if (ia->second != ib->second && !allowed(ia->first, allowed_overrides))
        out.push_back(ia->first + " changed (checkpoint " + ia->second + ", requested " + ib->second + ")");
      ++ia;
      ++ib;
    }
  }
  return out;
}

}  // namespace qs
