// Constant-volume cyclic simple shear from a prepared sample (docs/user-guide.md):
// the periodic lengths and the wall gap h are frozen, particles whose centre lies
// within glue_thickness * d_max of the z walls are glued to them, the top wall moves
// in x at dir * gamma_dot * h and dir reverses when tau reaches +-tau_amp
// (tau_amp = CSR p0), or when |gamma| reaches the strain limit (flagged).
// Every control_interval steps: sigma, p, tau, r_u, gamma; quarter-cycle events
// (a reversal or a zero crossing of gamma) are counted for the stop criteria; the
// reported fractional cycle counts come from the analysis of the recorded series.
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "measures/series.hpp"
#include "config.hpp"
#include "engine/system.hpp"
#include "runner.hpp"
#include "state.hpp"

namespace qs::protocols {

struct ShearRow {
  std::int64_t step = 0;
  double time = 0, gamma = 0, tau = 0, p = 0, q = 0, r_u = 0;
  std::array<double, 9> sigma{};  // row-major, compression positive
  int direction = 1;
  std::int64_t quarters = 0;  // quarter-cycle events so far
  double coordination = 0;    // z_m (analysis::coordination)
};

// The stress is sum l (x) f over the listed contacts (the engine lists no glued-glued
// pair and no glued-wall contact, so these are the contacts of the free particles) over
// the specimen volume: shear.stress_volume "between_layers" (Lx Ly h_eff, see
// between_layers_height) or "wall_gap" (Lx Ly h); p, q and tau (> 0 while the top wall
// drags the specimen in +x) from analysis::stress_summary.

// Distance between the planes on which the glued layers act on the free particles: for
// each layer the mean centre height of its particles in touching contacts with free
// particles, weighted by the normal (z) force that contact exerts on the free particle.
// In equilibrium sum l_z f_z over the free particles' contacts is exactly F (z_top -
// z_bottom), F the force the layers carry, so sigma_zz over Lx Ly h_eff is F / (Lx Ly).
// Needs the glued state with its contacts listed (after setup()); throws qs::Error if a
// layer exerts no compressive force.
double between_layers_height(const System& s);

class Shear {
 public:
  explicit Shear(const CaseConfig& c);
  // Turns a prepared state into the shear test's initial state.
  void begin(System& s, double nominal_p0);
  // Runs to a stop criterion; writes <dir>/series.csv and checkpoint.h5 at checkpoints and
  // <dir>/shear_end.h5 at the end. Returns false if rc.stop_after stopped it.
  bool run(System& s, const RunControl& rc);

  StateMap save_state() const;
  void load_state(const StateMap& m);
  // The recorded rows as the analysis' series (cycle column from analysis::count_cycles).
  // Provenance from rc (engine version, the sample's hash) and dt.
  analysis::ShearSeries series(const RunControl& rc, double dt) const;
  // Reads <dir>/series.csv, keeping the rows up to `step` (for a resume).
  void load_rows(const std::string& dir, std::int64_t step);
  void write_rows(const RunControl& rc, double dt) const;  // series.csv and series.h5 in rc.directory

  const std::vector<ShearRow>& rows() const { return rows_; }
  double p0() const { return p0_; }
  double tau_amp() const { return tau_amp_; }
  double height() const { return h_; }
  double stress_volume() const { return volume_; }
  double p_start() const { return p_start_; }  // the specimen's p when begin() glued it (not restored by load_state)
  bool liquefied() const { return liq_step_ >= 0; }
  std::int64_t liquefaction_step() const { return liq_step_; }
  const std::string& stop_reason() const { return stop_reason_; }
  std::int64_t limit_reversals() const { return limit_reversals_; }

 private:
  ShearRow measure(const System& s) const;
  void write_checkpoint_files(const System& s, const RunControl& rc, const std::string& file,
                              const std::string& stage) const;
  // Calls f(key, member) for every member a checkpoint keeps (save_state, load_state).
  template <class Self, class F>
  static void state_fields(Self& self, F&& f);

  CaseConfig c_;
  double p0_ = 0, tau_amp_ = 0, h_ = 0, x_wall_ = 0, prev_gamma_ = 0;
  double volume_ = 0;  // of the stress, fixed at the start (the test keeps its volume)
  double p_start_ = 0;
  int dir_ = 1;
  std::int64_t start_ = 0, quarters_ = 0, liq_step_ = -1, liq_quarters_ = 0, limit_reversals_ = 0;
  std::string stop_reason_;
  std::vector<ShearRow> rows_;
};

}  // namespace qs::protocols
