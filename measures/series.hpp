// The time series of one constant-volume cyclic simple shear test, and its HDF5 file
// (series.h5; layout in docs/analysis.md, readable by h5py alone). SI units; stresses
// compression positive.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/system.hpp"

namespace qs::analysis {

struct ShearSeries {
  std::string sample;                                     // e.g. "PA-D"
  double p0 = 0, tau_amp = 0, gamma_dot = 0, height = 0;  // Pa, Pa, 1/s, m (h = wall gap)
  double stress_volume = 0;                               // m^3 of the stress rows (0: not recorded; older series)
  std::vector<std::int64_t> step;
  std::vector<double> time, gamma, tau, p, q, r_u, cycle, z_m;  // s, -, Pa, Pa, Pa, -, cycles, -
  std::vector<std::array<double, 9>> sigma;                     // full stress tensor, row-major, Pa
  std::vector<std::int8_t> direction;                           // +1 / -1: top-wall direction at the row
  std::vector<std::int64_t> quarters;  // the controller's reversals so far (series.csv's column); may be empty
  // Provenance (empty/0 when not known, e.g. series written before they were stored).
  std::string engine_version, sample_hash, case_text;  // the sample_hash: the prepared checkpoint's
  double dt = 0;                                       // s

  double csr() const { return p0 > 0 ? tau_amp / p0 : 0.0; }
  std::size_t size() const { return step.size(); }

  // Appends one row; tau, p, q come from stress_summary(sigma) and r_u from
  // pore_pressure_ratio(p, p0) (so p0 must be set first). cycle: the live count of a
  // CycleCounter fed with (gamma, direction); z_m: NaN if not measured at this row.
  void append_row(std::int64_t step, double time, double gamma, const Mat3& sigma, int direction, double cycle,
                  double z_m);

  // Throws qs::Error naming the first column whose length differs from step's, or a
  // direction that is not +1/-1 (0 allowed: not moving).
  void check() const;
};

}  // namespace qs::analysis
