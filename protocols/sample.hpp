// The starting state of the preparation protocols: particles of a gradation at random
// sites of a sparse cubic lattice in a box of six rigid walls.
#pragma once
#include <cstdint>
#include <random>
#include <vector>

#include "config.hpp"
#include "engine/system.hpp"
#include "psd.hpp"

namespace qs::protocols {

// Material indices of the systems built here.
inline constexpr int kGrain = 0, kWallMaterial = 1;

// Draws `count` distinct sites out of `sites` (partial Fisher-Yates with rng() % bound,
// which, unlike std::uniform_int_distribution, gives the same sites on every standard
// library). Throws qs::Error if count > sites.
std::vector<std::int64_t> draw_sites(std::mt19937_64& rng, std::int64_t sites, std::int64_t count);

// The materials of a case: grain (type 0) and wall (type 1, same elastic constants),
// grain-grain friction `mu`, wall pairs with the wall friction.
MaterialTable case_materials(const MaterialConfig& m, double mu, double density_scale);
// Sets the grain-grain friction and rolling friction (other coefficients unchanged).
void set_grain_friction(System& s, double mu, double mu_r);
// Rescales the grain density (mass scaling) to base * factor and recomputes the masses
// with the same expression as Particles::add.
void set_density_scale(System& s, const MaterialConfig& m, double factor);

// The gradation the case asks for.
Gradation case_gradation(const SampleConfig& c);

// n^3 >= count lattice sites spaced by lattice_spacing * d_max, the box [0, n s]^3
// bounded by six walls in the order z-lower, z-upper, x-lower, x-upper, y-lower,
// y-upper (so that removing the lateral four keeps the z walls' indices), particles at
// rest. Particle ids are 1..count in class order (small to large).
System build_sample(const CaseConfig& c, const Gradation& g, double friction, double density_scale);

}  // namespace qs::protocols
