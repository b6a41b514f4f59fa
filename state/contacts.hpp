// Contact lists in structure-of-arrays form. Built at neighbour rebuilds; entries
// are candidate pairs (within cutoff + skin), touching or not. History lives in the
// same arrays, contiguous, and is carried across rebuilds by particle id.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <new>
#include <vector>

namespace qs {

// Allocator of cache-line-aligned storage (for arrays of 64-byte records).
template <class T>
struct LineAllocator {
  using value_type = T;
  static constexpr std::size_t kLine = 64;
  LineAllocator() = default;
  template <class U>
  LineAllocator(const LineAllocator<U>&) {}
  T* allocate(std::size_t n) { return static_cast<T*>(::operator new (n * sizeof(T), std::align_val_t{kLine})); }
  void deallocate(T* p, std::size_t) { ::operator delete (p, std::align_val_t{kLine}); }
  template <class U>
  bool operator==(const LineAllocator<U>&) const {
    return true;
  }
};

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
  // The j-side outputs of pair k (force_j = -force, torque_j) as one 64-byte record at
  // jside[kJside * jslot[k]]: fx fy fz tx ty tz 0 0. The engine keeps jslot the
  // identity (System::build_adjacency): the kernels write both sides at k, and the
  // per-particle sums read a particle's j-side records through an index, one cache
  // line per pair. (Scattering them into per-particle groups cost more, at every step,
  // than the indexed reads save: docs/performance.md "Scaling".)
  static constexpr std::size_t kJside = 8;
  std::vector<std::uint32_t> jslot;
  std::vector<double, LineAllocator<double>> jside;
  double force_j(int a, std::size_t k) const { return jside[kJside * k + static_cast<std::size_t>(a)]; }
  double torque_j(int a, std::size_t k) const { return jside[kJside * k + 3 + static_cast<std::size_t>(a)]; }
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
