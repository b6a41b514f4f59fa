// Contact lists in structure-of-arrays form. Built at neighbour rebuilds; entries
// are candidate pairs (within cutoff + skin), touching or not. History lives in the
// same arrays, contiguous, and is carried across rebuilds by particle id.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace qs {

// Gives back what a vector holds beyond a quarter over its size and 64 items (the
// slack of growth by doubling, or of a list that shrank): a list's memory follows its
// length. No effect on the values.
template <class V>
void release_slack(V& v) {
  if (v.capacity() > v.size() + v.size() / 4 + 64) v.shrink_to_fit();
}

// When pair history is forgotten.
//   Contact:  as soon as a contact opens (physically clean; default).
//   Liggghts: kept after opening until the next rebuild, where it survives only for
//             pairs touching at the last force evaluation (LIGGGHTS 3.8.0 behaviour).
enum class HistoryLifetime { Contact, Liggghts };

struct PairList {
  std::vector<std::uint32_t> i, j;                // memory indices
  std::array<std::vector<std::int8_t>, 3> image;  // x_j image: x_j + image * L
  std::array<std::vector<double>, 3> shear;       // tangential spring s (relative to i)
  std::array<std::vector<double>, 3> roll;        // rolling torque history M_h
  std::array<std::vector<double>, 3> force;       // force on i, at index k
  std::array<std::vector<double>, 3> torque_i;    // torque on i, at index k
  std::array<std::vector<double>, 3> torque_j;    // torque on j, at index k
  // The force on j is -force exactly (the force sums subtract force), so it is not
  // stored: each pair's outputs are nine doubles at its index k.
  double force_j(int a, std::size_t k) const { return -force[static_cast<std::size_t>(a)][k]; }
  std::vector<std::uint8_t> touching;  // in contact at the last evaluation

  std::size_t size() const { return i.size(); }
  void clear();
  void push(std::uint32_t a, std::uint32_t b, std::array<std::int8_t, 3> img);
  // Frees capacity well beyond the size (after a build; no effect on the values).
  void release_slack();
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
  void release_slack();  // as PairList's
};

}  // namespace qs
