// The study's measures, each implemented once (docs/analysis.md; the paper's
// eqs. 1-5): stress invariants, void ratio and relative density, mechanical
// coordination number, fabric, cycle counting, initial liquefaction, cyclic
// instability, and the strength-curve fits. The System overloads work on a live
// simulation and on a checkpoint read back with qs::read_checkpoint. SI units.
#pragma once
#include <array>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "engine/system.hpp"

namespace qs::analysis {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// e_max, e_min of the study's DEM material (the paper: from PA samples with mu_1 = 0, 0.5).
inline constexpr double kEMax = 0.669, kEMin = 0.510;

// ---- stress (paper eq. 5: sigma = (1/V) sum l (x) f; compression positive) ----------

struct StressSummary {
  double p = 0;  // tr(sigma) / 3
  double q = 0;  // sqrt(3/2 s:s), s the deviator of the symmetric part of sigma
  // Shear stress in the sense of the top wall's motion: -sigma_xz (row x, column z; not
  // symmetrised). With compression positive, sigma_xz < 0 while the top wall drags the
  // specimen in +x (contact normals align with the compressive (1, 0, -1) direction),
  // so tau > 0 then, and the shear test reverses at tau = +tau_amp while moving in +x.
  double tau = 0;
};
StressSummary stress_summary(const Mat3& sigma);
// Pore-pressure ratio of a constant-volume test: r_u = 1 - p / p0 (p0 > 0).
double pore_pressure_ratio(double p, double p0);

// sigma split by force component: for each touching contact with unit normal n
// (branch direction, the wall normal for wall contacts), f = (f.n) n + f_t. Rolling
// resistance acts through torques only and adds nothing to l (x) f.
// normal + tangential == System::contact_stress(volume) (up to rounding).
struct StressParts {
  Mat3 total{}, normal{}, tangential{};
  double volume = 0;  // m^3 used
};
// volume <= 0: specimen_volume(sys).
StressParts stress_parts(const System& sys, double volume = 0.0, bool include_walls = true);
// The total stress over the specimen volume (System::contact_stress with specimen_volume).
Mat3 specimen_stress(const System& sys);

// ---- density --------------------------------------------------------------------------

// The box volume with each non-periodic axis measured between its walls where there
// are walls (the wall gap), between the box bounds otherwise.
double specimen_volume(const System& sys);
// sum 4/3 pi r^3; glued and frozen particles count by default (they lie inside the
// wall gap of a simple shear specimen and fill it like the free ones).
double solid_volume(const Particles& p, bool include_glued = true);
// e = V / V_solid - 1; volume <= 0: specimen_volume(sys).
double void_ratio(const System& sys, double volume = 0.0);
// D_r = (e_max - e) / (e_max - e_min), as a fraction (not percent).
double relative_density(double e, double e_max = kEMax, double e_min = kEMin);

// ---- the core of a wall-bounded specimen ---------------------------------------------
//
// The layers next to a flat wall are looser than the bulk (spheres cannot fill the
// space against it). The core leaves `margin` mean diameters (number mean of all
// particles) at each z wall: the slab [z_lo + m d, z_hi - m d] over the whole
// periodic cross-section. Its void ratio uses exact sphere-slab volumes (spheres cut
// by the slab's planes count with their part inside); z_m counts the free particles
// whose centre lies in the slab, each with all its counted contacts (with any free
// particle); a_c the counted contacts whose branch midpoint lies in the slab.
// Defined for specimens whose z axis has two walls and whose x and y are periodic;
// otherwise `defined` is false and the values are NaN.
inline constexpr double kCoreMargin = 2.0;  // mean diameters at each wall
struct CoreMeasures {
  bool defined = false;
  double margin = kNaN;         // mean diameters
  double lo = kNaN, hi = kNaN;  // z bounds of the slab (m)
  double volume = kNaN, solid_volume = kNaN, e = kNaN;
  std::size_t n_particles = 0;  // counted particles with their centre in the slab
  std::size_t n_p0 = 0, n_p1 = 0;
  double z_m = kNaN;
  double a_c = kNaN;
};
CoreMeasures core_measures(const System& sys, double margin = kCoreMargin);
// Volume of the part of a sphere (centre height z, radius r) between heights a <= b.
double sphere_slab_volume(double z, double r, double a, double b);

// ---- coordination (Thornton; paper eq. 1) ----------------------------------------

// Counted: free particles (glue == kFree) and the touching particle-particle contacts
// between two free particles. Glued and frozen particles are left out of N_p, and a
// free particle's contacts with them are left out of its count (so a free particle
// touching only the glued layer is a rattler). Wall contacts are not counted.
struct Coordination {
  std::size_t n_particles = 0;     // N_p
  std::size_t n_contacts = 0;      // N_c
  std::size_t n_p0 = 0, n_p1 = 0;  // counted particles with 0 and 1 counted contacts
  std::size_t n_excluded = 0;      // glued and frozen particles left out
  double z_m = kNaN;               // (2 N_c - N_p1) / (N_p - N_p0 - N_p1); NaN if no denominator
  double z = kNaN;                 // 2 N_c / N_p
  std::size_t rattlers() const { return n_p0 + n_p1; }
};
// From the number of counted contacts of each counted particle (N_c = sum / 2).
Coordination coordination_from_counts(const std::vector<int>& contacts_per_particle);
Coordination coordination(const System& sys);

// ---- fabric (paper eqs. 2-4) -------------------------------------------------------

struct Fabric {
  std::size_t n_contacts = 0;
  Mat3 phi{};         // (1/N_c) sum n (x) n
  Mat3 a{};           // (15/2) (phi - I/3)
  double a_c = kNaN;  // sqrt(3/2 a:a)
  // Principal values of a, descending, and their unit directions (directions[k] belongs
  // to principal[k]; phi has the same directions, values 2/15 a_k + 1/3). Eigen.
  std::array<double, 3> principal{kNaN, kNaN, kNaN};
  std::array<Vec3, 3> directions{};
};
// Normals need not be unit length (each is normalised); a zero vector is an error.
Fabric fabric(const std::vector<Vec3>& normals);
// Unit branch vectors of the contacts coordination() counts.
std::vector<Vec3> contact_normals(const System& sys);
Fabric fabric(const System& sys);

// ---- the contact network ------------------------------------------------------------
// The touching particle-particle contacts of the last force evaluation, every one
// (glued and free alike), in list order: the memory indices and ids of i and j (the
// indices hold until the next neighbour rebuild may reorder), the branch vector
// x_i - image(x_j) (System::pair_branch), the force on i split along the unit branch
// direction into its normal and tangential parts, and the overlap r_i + r_j - |l|.
// Trajectory dumps and the Python interface read the network through it.
struct ContactTable {
  std::vector<std::uint32_t> i, j;
  std::vector<std::int64_t> id_i, id_j;
  std::vector<Vec3> branch, normal_force, tangential_force;
  std::vector<double> overlap;
  std::size_t size() const { return id_i.size(); }
};
ContactTable touching_contacts(const System& sys);

// ---- cycles (the paper's cycle count N) ---------------------------------------------
//
// A cycle starts at gamma = 0 with the wall moving in +x; it is a quarter at the
// positive amplitude (the reversal point), a half back at gamma = 0, three quarters at
// the negative amplitude, one at gamma = 0 again. Between two such events N is
// interpolated linearly in gamma (the wall moves at constant speed, so this is also
// linear in time). Events:
//   * a reversal is a change of `direction` between two rows; it is placed at whichever
//     of the two rows has the extreme gamma (protocols should write a row at every
//     reversal, and then the event is exact);
//   * a zero crossing is a sign change of gamma between two rows while heading back
//     from an amplitude, placed at gamma = 0 between them;
//   * a reversal that arrives before the strain came back to zero (strain drift after
//     liquefaction) still counts as the next amplitude: the missed zero event is skipped
//     and N goes from the quarter to the three-quarter mark (or on to the next quarter)
//     linearly in gamma between the two reversal points.
// A series whose first moving direction is -x is mirrored (gamma -> -gamma), so the
// first amplitude is always the quarter.
struct CycleEvent {
  enum class Kind { Start, PositiveAmplitude, Zero, NegativeAmplitude };
  Kind kind = Kind::Start;
  double position = 0;  // row index, fractional for zero crossings between rows
  double gamma = 0;     // strain at the event (0 for zero crossings), not mirrored
  double mark = 0;      // cycle count at the event: 0, 0.25, 0.5, ...
};

// Streaming counter for a running protocol: feed every row in order; add() returns the
// live cycle count at that row. Within a quarter that heads back to gamma = 0 the next
// event is known (gamma = 0) and the value is the exact one. Within a quarter that
// heads out to an amplitude the amplitude is not yet known: the value is interpolated
// against the previous amplitude of the same sign (the other sign's if none yet;
// `first_amplitude` in the first quarter if > 0, else the count holds at the quarter's
// start) and clamped at the next mark. Completed quarters agree with
// count_cycles(); only rows in a quarter heading out to an amplitude may differ.
class CycleCounter {
 public:
  explicit CycleCounter(double first_amplitude = 0.0) : first_amplitude_(first_amplitude) {}
  double add(double gamma, int direction);
  double count() const { return live_; }  // value returned by the last add()
  std::size_t rows() const { return rows_; }
  const std::vector<CycleEvent>& events() const { return events_; }
  // Every field as text key/value pairs (numbers round-trip exactly), for checkpoints.
  std::map<std::string, std::string> save() const;
  static CycleCounter load(const std::map<std::string, std::string>& state);  // qs::Error if malformed

 private:
  void push_event(CycleEvent::Kind k, double position, double gamma);
  double first_amplitude_ = 0;
  std::size_t rows_ = 0;
  int sign_ = 0;                                // +1, or -1 when mirrored; fixed by the first nonzero direction
  int quarter_ = 0;                             // events passed: the current segment starts at mark quarter_/4
  double prev_gamma_ = 0;                       // mirrored
  int prev_dir_ = 0;                            // mirrored
  double seg_gamma_ = 0;                        // mirrored strain at the segment's start event
  double last_pos_amp_ = 0, last_neg_amp_ = 0;  // mirrored, 0 if none yet
  double live_ = 0;
  std::vector<CycleEvent> events_;  // gamma not mirrored
};

// All events of a series (the first is Start at row 0). direction: +1/-1 per row
// (0 = not moving, treated as the previous direction).
std::vector<CycleEvent> cycle_events(const std::vector<double>& gamma, const std::vector<std::int8_t>& direction);
// Exact cycle count at every row: interpolation between the known events; rows after
// the last event as CycleCounter estimates them. Throws qs::Error if sizes differ.
std::vector<double> count_cycles(const std::vector<double>& gamma, const std::vector<std::int8_t>& direction);

// Extreme strains of each whole cycle k (rows with k <= N < k+1).
struct CyclePeak {
  int cycle = 0;
  double gamma_max = 0, gamma_min = 0;
};
std::vector<CyclePeak> cycle_peaks(const std::vector<double>& gamma, const std::vector<double>& cycles);

// ---- initial liquefaction and cyclic instability ------------------------------------

struct LiquefactionCriteria {
  double ru_threshold = 0.99;  // r_u >= this
  double p_threshold = 1e3;    // or p < this (Pa)
};
struct InitialLiquefaction {
  bool reached = false;
  std::size_t row = 0;    // first row meeting a criterion
  double fraction = 0;    // crossing at row - 1 + fraction (linear in r_u or p between rows)
  double n_il = kNaN;     // cycle count at the crossing (linear between the two rows)
  double time = kNaN;     // s, at the crossing
  std::string criterion;  // "r_u" or "p" (the one crossed first)
};
InitialLiquefaction initial_liquefaction(const std::vector<double>& r_u, const std::vector<double>& p,
                                         const std::vector<double>& cycles, const std::vector<double>& time,
                                         const LiquefactionCriteria& c = {});

// A loading half-cycle (from one reversal, or the start, to the next reversal) whose
// shear stress, in the direction of loading, peaks below (1 - tolerance) tau_amp: the
// wall was reversed by something else (a strain limit: StrainReversal), or the run
// liquefied inside its loading quarter, i.e. after the return to gamma = 0, and ended
// there (RunEnded). A run that stops before that quarter (e.g. at a whole cycle), or in
// it for another reason (max_cycles, a step budget: liquefied_row before that half-cycle
// or none), is not flagged: it says nothing of what the quarter would have reached.
// liquefied_row: the row of initial liquefaction, or kNotLiquefied.
struct Instability {
  bool found = false;
  enum class Kind { None, StrainReversal, RunEnded } kind = Kind::None;
  double cycle = kNaN;  // cycle count at the start of that half-cycle
  std::size_t row_start = 0, row_end = 0;
  double tau_peak_ratio = kNaN;  // peak tau (signed with the loading) / tau_amp
};
inline constexpr std::size_t kNotLiquefied = static_cast<std::size_t>(-1);
Instability cyclic_instability(const std::vector<double>& tau, const std::vector<std::int8_t>& direction,
                               const std::vector<double>& cycles, double tau_amp, std::size_t liquefied_row,
                               double tolerance = 0.01);

// ---- sample summary (Table 2 row, written as sample.h5) -------------------------------

struct SampleSummary {
  std::string sample, protocol;  // "PA-D", "PA"
  double mu_1 = kNaN;            // preparation friction, if the protocol reports it
  std::int64_t step = 0;
  double time = 0;
  double volume = 0, solid_volume = 0, e = kNaN, d_r = kNaN, e_max = kEMax, e_min = kEMin;
  std::int64_t n_particles = 0, n_contacts = 0, n_rattlers = 0, n_excluded = 0;  // as Coordination
  double z_m = kNaN, z = kNaN;
  double a_c = kNaN;
  std::array<double, 3> fabric_principal{kNaN, kNaN, kNaN};
  Mat3 fabric_directions{};  // row k = direction of principal value k
  double p = kNaN, q = kNaN, tau = kNaN;
  Mat3 sigma{};
  // The core away from the z walls (CoreMeasures; NaN where not defined). Files written
  // before these existed read back as NaN.
  double core_margin = kNaN, e_core = kNaN, d_r_core = kNaN, z_m_core = kNaN, a_c_core = kNaN;
};
// stress_volume > 0: the stress over that volume (a shear test's, protocols::Shear),
// else over specimen_volume. e is always over specimen_volume.
SampleSummary summarize_sample(const System& sys, double e_max = kEMax, double e_min = kEMin,
                               double stress_volume = 0.0);
// The void ratio and relative density Table 2 and Fig. 6 use: the core's where it is
// defined (docs/reproduction.md: the paper's e_max and e_min behave like a bulk value),
// else the box's.
double table2_void_ratio(const SampleSummary& s);
double table2_relative_density(const SampleSummary& s);

}  // namespace qs::analysis
