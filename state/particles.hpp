// Particle store: structure of arrays, one std::vector per component, so kernels
// stream contiguous doubles (and later SIMD batches). Ids are stable; the memory
// order changes at every neighbour rebuild (particles are sorted by cell).
#pragma once
#include <array>
#include <cstdint>
#include <numbers>
#include <vector>

#include "vec3.hpp"

namespace qs {

// Motion constraint of a particle.
//   kFree:     integrated by the velocity Verlet scheme;
//   kFrozen:   never moves (infinite mass);
//   0..5:      glued to that wall: moves with the wall's velocity, never integrates.
inline constexpr std::int8_t kFree = -1;
inline constexpr std::int8_t kFrozen = -2;

// The mass of a sphere, in the expression order of LIGGGHTS' atom_vec_sphere
// (4 pi / 3 r r r rho), so that both engines derive the same bits.
inline double sphere_mass(double r, double density) { return 4.0 * std::numbers::pi / 3.0 * r * r * r * density; }

struct Particles {
  std::vector<std::int64_t> id;
  std::vector<std::int32_t> type;  // material index
  std::vector<double> radius, mass;
  std::array<std::vector<double>, 3> x, v, omega, force, torque;
  std::vector<std::int8_t> glue;  // kFree, kFrozen or a wall index

  std::size_t size() const { return id.size(); }

  // Appends one particle; mass = 4/3 pi r^3 rho evaluated as LIGGGHTS does.
  void add(std::int64_t pid, std::int32_t ptype, double r, double density, Vec3 pos, Vec3 vel = {}, Vec3 w = {},
           std::int8_t glued = kFree);

  Vec3 pos(std::size_t i) const { return {x[0][i], x[1][i], x[2][i]}; }
  Vec3 vel(std::size_t i) const { return {v[0][i], v[1][i], v[2][i]}; }
  Vec3 ang(std::size_t i) const { return {omega[0][i], omega[1][i], omega[2][i]}; }
  Vec3 f(std::size_t i) const { return {force[0][i], force[1][i], force[2][i]}; }
  Vec3 tq(std::size_t i) const { return {torque[0][i], torque[1][i], torque[2][i]}; }
  bool integrates(std::size_t i) const { return glue[i] == kFree; }

  // Reorders every array so that new position k holds old particle order[k], in place:
  // each array keeps its buffer (views over it stay valid).
  void permute(const std::vector<std::uint32_t>& order);

  // Memory index of each id (ids need not be dense; built on demand).
  std::vector<std::int64_t> index_of_ids() const;
};

}  // namespace qs
