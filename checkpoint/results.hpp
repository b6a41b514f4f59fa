// The result files of the study besides checkpoints, in HDF5: a shear test's series
// (series.h5) and a sample's Table 2 row (sample.h5). Layouts in docs/analysis.md,
// readable by h5py alone; written atomically.
#pragma once
#include <cstdint>
#include <string>

#include "measures/measures.hpp"
#include "measures/series.hpp"

namespace qs::analysis {

inline constexpr const char* kSeriesKind = "quicksand-shear-series";
inline constexpr std::int64_t kSeriesFormatVersion = 1;

// Writes atomically (path + ".tmp", synced, renamed). Throws qs::Error naming the file.
void write_series(const std::string& path, const ShearSeries& s);
// Throws qs::Error naming the file and the problem (missing, not HDF5, another kind,
// newer format, missing or mis-sized column, checksum mismatch).
ShearSeries read_series(const std::string& path);

// The root attribute "kind" of an HDF5 file ("quicksand-checkpoint",
// "quicksand-shear-series", ...), "" if it is not HDF5 or has none.
std::string hdf5_file_kind(const std::string& path);

// HDF5, attributes on the root only (docs/analysis.md), atomic.
void write_sample_summary(const std::string& path, const SampleSummary& s);
SampleSummary read_sample_summary(const std::string& path);

}  // namespace qs::analysis
