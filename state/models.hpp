// The contact model's choices, one descriptor table per choice: the name a scene file, a
// case file and a checkpoint use, the name LIGGGHTS 3.8.0 gives it, and which
// coefficients it reads. Every place that maps a name to a model (the scene parser, the
// checkpoint, the LIGGGHTS bridge) goes through these tables, so a new model is one row.
#pragma once
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "state/contacts.hpp"
#include "state/materials.hpp"

namespace qs {

struct RollingModelInfo {
  RollingModel value;
  const char* name;      // ours: scene `[contact] rolling`, checkpoint /settings rolling
  const char* liggghts;  // `pair_style gran ... rolling_friction <liggghts>` ("" = none)
  bool damping;          // reads eta_r (LIGGGHTS coefficientRollingViscousDamping)
  bool stiffness;        // reads K_r (LIGGGHTS rollingStiffness); else K_r is fixed
};
inline constexpr RollingModelInfo kRollingModels[] = {
    {RollingModel::None, "none", "", false, false},
    {RollingModel::Epsd, "epsd", "epsd", true, false},
    {RollingModel::Epsd2, "epsd2", "epsd2", false, false},
    {RollingModel::Epsd3, "epsd3", "epsd3", true, true},
};

struct HistoryLifetimeInfo {
  HistoryLifetime value;
  const char* name;  // scene `[run] history_lifetime`, checkpoint /settings lifetime
};
inline constexpr HistoryLifetimeInfo kHistoryLifetimes[] = {
    {HistoryLifetime::Contact, "contact"},
    {HistoryLifetime::Liggghts, "liggghts"},
};

// The row of a value (every enum value has one: tests/test_contact_model.cpp checks).
template <class Table, class E>
const auto& describe(const Table& table, E value) {
  for (const auto& row : table)
    if (row.value == value) return row;
  return table[0];
}
inline const RollingModelInfo& describe(RollingModel m) { return describe(kRollingModels, m); }

// The value named `name`, if any.
template <class Table>
auto value_named(const Table& table, std::string_view name) -> std::optional<decltype(table[0].value)> {
  for (const auto& row : table)
    if (name == row.name) return row.value;
  return std::nullopt;
}

// Every name of a table, in its order (for "must be one of" messages).
template <class Table>
std::vector<std::string> names_of(const Table& table) {
  std::vector<std::string> out;
  for (const auto& row : table) out.emplace_back(row.name);
  return out;
}

}  // namespace qs
