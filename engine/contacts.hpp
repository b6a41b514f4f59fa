// Contact lists in structure-of-arrays form. Built at neighbour rebuilds; entries
// are candidate pairs (within cutoff + skin), touching or not. History lives in the
// same arrays, contiguous, and is carried across rebuilds by particle id.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

namespace qs {

// When pair history is forgotten.
//   Contact:  as soon as a contact opens (physically clean; default).
//   Liggghts: kept after opening until the next rebuild, where it survives only for
//             pairs touching at the last force evaluation (LIGGGHTS 3.8.0 behaviour).
enum class HistoryLifetime { Contact, Liggghts };

struct PairList {
  std::vector<std::uint32_t> i, j;                 // memory indices
  std::array<std::vector<std::int8_t>, 3> image;   // x_j image: x_j + image * L
  std::array<std::vector<double>, 3> shear;        // tangential spring s (relative to i)
  std::array<std::vector<double>, 3> roll;         // rolling torque history M_h
  std::array<std::vector<double>, 3> force;        // force on i, at index k
  std::array<std::vector<double>, 3> torque_i;     // torque on i, at index k
  // The j-side outputs (force_j = -force, torque_j) of pair k, at slot jslot[k]. The
  // engine keeps jslot the identity (System::build_adjacency): the kernels write both
  // sides at k, contiguously, and the per-particle sums read a particle's j-side
  // entries through an index. (Scattering them into per-particle groups cost more,
  // at every step, than the indexed reads save: docs/performance.md "Scaling".)
  std::vector<std::uint32_t> jslot;
  std::array<std::vector<double>, 3> force_j, torque_j;
  std::vector<std::uint8_t> touching;              // in contact at the last evaluation

  std::size_t size() const { return i.size(); }
  void clear();
  void push(std::uint32_t a, std::uint32_t b, std::array<std::int8_t, 3> img);
};

// Particle-wall candidates, one entry per (wall, particle).
struct WallContactList {
  std::vector<std::uint8_t> wall;
  std::vector<std::uint32_t> i;
  std::array<std::vector<double>, 3> shear, roll, force, torque;
  std::vector<std::uint8_t> touching;

  std::size_t size() const { return i.size(); }
  void clear();
  void push(std::uint8_t w, std::uint32_t p);
};

}  // namespace qs
