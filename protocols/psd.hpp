// Particle size distributions for sample generation: the Ottawa F65 gradation of the
// study (docs/user-guide.md, "Sample") discretized into classes, or classes given by
// the user, turned into integer counts that sum to the requested number of particles.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace qs::protocols {

struct SizeClass {
  double diameter = 0;         // m
  double volume_fraction = 0;  // of the solid volume, sums to 1 over the classes
  std::int64_t count = 0;
};

struct Gradation {
  std::vector<SizeClass> classes;  // increasing diameter
  // Characteristic diameters of the discrete gradation (by volume), m, and Cu = D60/D10.
  double d10 = 0, d30 = 0, d50 = 0, d60 = 0, cu = 0;
  std::string describe() const;  // one line per class plus the characteristic sizes
};

// Cumulative volume distribution of the study's F65 fit: CVD(d) = I_x(2, 4), the
// regularized incomplete beta function, x = (d - d_min) / (d_max - d_min) in [0, 1].
double f65_cvd(double x);

// The F65 CVD between d_min and d_max cut into `nclasses` equal-width diameter bins;
// each class takes the bin's midpoint diameter and the CVD increase over the bin as its
// volume fraction. Counts are proportional to fraction / d^3, rounded to `total` by
// largest remainder (ties to the smaller class). Throws qs::Error on bad arguments.
Gradation f65_gradation(std::int64_t total, double d_min, double d_max, int nclasses);

// User classes: diameters (m, increasing) with volume fractions (normalized here), or
// with explicit counts if `counts_given` (then fractions are derived and the counts
// must sum to > 0).
Gradation user_gradation(std::int64_t total, const std::vector<double>& diameters,
                         const std::vector<double>& fractions_or_counts, bool counts_given);

// Fills d10..cu of g from its classes: the volume fraction passing at a class diameter
// is that of the smaller classes plus half its own, linearly interpolated between class
// diameters (and clamped to the smallest / largest diameter outside).
void characterize(Gradation& g);

}  // namespace qs::protocols
