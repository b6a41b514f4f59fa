// Whole-test and whole-campaign analysis: the C++ side of `quicksand analyze` on a
// series and of `quicksand figures`. Every number the figure script plots (cycle
// counts, N_IL, instability, fits, CRR) is computed here and written to
// campaign_summary.h5 (docs/analysis.md); the script only draws.
#pragma once
#include <string>
#include <vector>

#include "analysis/fits.hpp"
#include "measures/measures.hpp"
#include "measures/series.hpp"

namespace qs::analysis {

struct SeriesAnalysis {
  std::vector<double> cycles;  // exact count per row (count_cycles)
  InitialLiquefaction il;
  Instability instability;
  std::vector<CyclePeak> peaks;
  double cycles_run = 0;  // count at the last row
};
SeriesAnalysis analyze_series(const ShearSeries& s, const LiquefactionCriteria& c = {}, double tau_tolerance = 0.01);

struct CampaignOptions {
  LiquefactionCriteria criteria;
  double n_ref = 20.0;          // CRR = CSR at N_IL = n_ref
  double tau_tolerance = 0.01;  // relative shortfall of tau that flags instability
};

struct CampaignCase {
  std::string name;         // folder name under the sample
  std::string series_path;  // relative to the campaign folder
  double csr = kNaN;
  SeriesAnalysis result;
};

struct CampaignSample {
  std::string folder;  // relative to the campaign folder
  SampleSummary summary;
  std::vector<CampaignCase> cases;
  PowerLawFit fit;       // CSR = a N_IL^-b over the cases that reached N_IL
  std::string fit_note;  // why there is no fit ("" if fitted)
  double crr = kNaN, se_log_crr = kNaN;
};

struct CampaignProtocol {
  std::string name;    // "PA", "PB", "PC"
  ExponentialFit fit;  // CRR = c exp(m D_r), D_r as a fraction
  std::string fit_note;
  std::vector<std::string> samples;
};

struct Campaign {
  std::string folder;  // absolute
  CampaignOptions options;
  std::vector<CampaignSample> samples;
  std::vector<CampaignProtocol> protocols;
};

// Reads DIR/<sample>/sample.h5 and DIR/<sample>/<case>/series.h5 (folders sorted by
// name; folders with neither are ignored). Throws qs::Error naming the file at fault.
Campaign analyze_campaign(const std::string& dir, const CampaignOptions& opt = {});
void write_campaign_summary(const std::string& path, const Campaign& c);

struct FiguresOptions {
  std::string campaign;  // DIR
  std::string out;       // "" = DIR
  std::string python = "/usr/bin/python3";
  std::string script;  // "" = QS_SOURCE_DIR/analysis/figures.py
  CampaignOptions analysis;
  bool quiet = false;
};
// "" if `python` can import matplotlib, h5py and numpy, else what is missing.
std::string figures_python_problem(const std::string& python);
// Writes OUT/campaign_summary.h5, then runs the figure script on it. Throws qs::Error
// (python or its packages missing, script failure naming its exit status).
void make_figures(const FiguresOptions& opt);
std::string default_figures_script();

}  // namespace qs::analysis
