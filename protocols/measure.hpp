// What the protocols measure while they run: specimen lengths and volume (walls on
// bounded axes, the periodic cell otherwise), the stress acting on each controlled
// axis, and the kinetic / elastic energy ratio of the quiet criterion.
#pragma once
#include <array>

#include "engine/system.hpp"

namespace qs::protocols {

// Specimen extent along axis a: the gap between its two walls if it has both, the box
// length otherwise.
double specimen_length(const System& s, int a);
// (The specimen volume, stress, void ratio and coordination are analysis/measures.hpp's.)
// Index of the wall on `axis` (lower or upper side), -1 if none.
int find_wall(const System& s, int axis, bool upper);

// Normal stress on each axis, compression positive: on an axis with two walls the mean
// of the two wall forces along the normal over the cross-section; on other axes the
// diagonal of the contact stress (paper eq. 5, particle-particle and wall contacts)
// over the specimen volume.
std::array<double, 3> axis_stresses(const System& s);

// Elastic energy stored in the normal Hertz springs, sum 2/5 F_n delta over touching
// particle-particle and particle-wall contacts (J).
double normal_elastic_energy(const System& s);
// Translational kinetic energy of the free particles with at least two
// touching contacts (rattlers left out) / normal elastic energy; +inf when nothing is
// loaded.
double energy_ratio(const System& s);

}  // namespace qs::protocols
