// The simulation state and its time loop: particles, box, walls, materials, contact
// lists, and the velocity Verlet integrator in the order of LIGGGHTS' fix
// nve/sphere:
//   (1) v += dt/2 f/m;  x += dt v;  w += dt/2 tau / (0.4 m r^2)
//   (2) move walls (and glued particles with them)
//   (3) rebuild the neighbour lists if anything moved more than the skin allows
//   (4) forces from x(n+1) and the half-step velocities
//   (5) v += dt/2 f/m;  w += dt/2 tau / (0.4 m r^2)
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "kernels/kernels.hpp"
#include "state/contacts.hpp"
#include "state/domain.hpp"
#include "state/materials.hpp"
#include "neighbor.hpp"
#include "state/particles.hpp"
#include "state/walls.hpp"
#include "thread_governor.hpp"

namespace qs {

enum class KernelFlavour { Scalar, Simd };

// Wall-clock seconds spent per phase of the time loop (summed over the run).
struct PhaseTimes {
  double neighbor = 0;   // rebuild checks, sorting, list building, history transfer
  double pair = 0;       // particle-pair kernel
  double wall = 0;       // particle-wall kernel
  double gather = 0;     // per-particle sums of contact forces, gravity, and the second half kick
  double integrate = 0;  // first half kick and drift (with the displacement check), wall and glued motion
  double guards = 0;     // stability guards (engine/guards.hpp)
  double total() const { return neighbor + pair + wall + gather + integrate + guards; }
};

struct Settings {
  double dt = 1e-6;   // s
  // Verlet skin, m. Fixed (skin_auto = false): this skin throughout, 0 picks 0.5 r_min
  // at set-up. Adaptive (skin_auto = true): the engine sets it at every build from the
  // motion since the last one (System::adapt_skin), between kAutoSkinFloor and
  // kAutoSkinCeiling times r_min, and it reads back as the skin of the current lists.
  // The rebuild check is the same exact one in both modes.
  double skin = 0.0;
  bool skin_auto = false;
  Vec3 gravity{};     // m/s^2
  HistoryLifetime lifetime = HistoryLifetime::Contact;
  RollingModel rolling = RollingModel::Epsd3;
  double rolling_stiffness = kDefaultRollingStiffness;  // K_r of EPSD3 (LIGGGHTS requires >= 1)
  // Time-step check: dt must not exceed dt_fraction * min(Rayleigh, Hertz).
  double dt_fraction = 0.2;
  double impact_velocity = 1.0;  // m/s, lower bound of the speed in the Hertz estimate
  bool allow_large_dt = false;   // override of the check (loudly reported)
  // Stability guards (engine/guards.hpp, docs/engine.md). Steps between run-time
  // checks (0 = off; the set-up checks always run). Every 100 steps costs ~0.2% of a
  // run (every step: 16%, docs/engine.md); checkpoint writes check the state first
  // (System::check_stability), so a bad state between checks never reaches one.
  std::int64_t guard_every = 100;
  // Largest pair or particle-wall overlap, as a fraction of the smaller radius, at
  // set-up and during the run (0 = off). Hertz DEM contacts stay below ~1%; stable but
  // aggressive soft-material compressions reach ~30%: 0.5 flags penetration only.
  double max_overlap_fraction = 0.5;
  // Trip when the kinetic energy grows by more than this factor between two checks
  // while above 0.5 M impact_velocity^2 (0 = off).
  double energy_growth_limit = 1e3;
  KernelFlavour kernel = KernelFlavour::Simd;  // the scalar reference gives the same bits
  // Skip model parts no material pair uses (rolling when every mu_r = 0, friction
  // when every mu = 0, dashpots when every e = 1). false forces the full kernels:
  // for tests and benchmarks, the bits are the same.
  bool light_kernels = true;
  // Loops shorter than this stay on one thread (see KernelParams::parallel_min).
  std::int64_t parallel_min = 8192;
};

// The adaptive skin (Settings::skin_auto), in units of the smallest radius: each
// build picks s = sqrt(kAutoSkinBalance r_min u), u the skin the motion used per step
// since the last build, which balances the cost of the open pairs a wider skin lists
// against that of the builds a narrower one makes more frequent (docs/engine.md), and
// clamps it to [kAutoSkinFloor, kAutoSkinCeiling] r_min. The ceiling is the fixed
// default, 0.5 r_min; the limits that bound motion per step (the wall-speed and
// particle-speed guards, a periodic length's change) use the ceiling, so switching the
// adaptive skin on refuses nothing that the fixed default allowed.
inline constexpr double kAutoSkinFloor = 0.02;
inline constexpr double kAutoSkinCeiling = 0.5;
inline constexpr double kAutoSkinBalance = 25.0;

using Mat3 = std::array<std::array<double, 3>, 3>;

struct TimeStepEstimate {
  double rayleigh = 0;  // s, min over particles
  double hertz = 0;     // s, min over particles, at speed `speed`
  double speed = 0;     // m/s used in the Hertz estimate
  double limit(double fraction) const;
};

class System {
 public:
  Particles particles;
  Domain domain;
  std::vector<Wall> walls;
  Settings settings;

  PairList pairs;
  WallContactList wall_contacts;
  NeighborStats neighbor_stats;
  std::int64_t step = 0;
  double time = 0.0;
  PhaseTimes times;

  // The materials are read through materials() and changed only through these two,
  // which re-derive the kernel features (which model parts the kernels may skip) at
  // once: a change of friction between set-ups cannot leave a light kernel that drops
  // it. Ranges are checked by validate() (at setup() and restore), not here.
  const MaterialTable& materials() const { return materials_; }
  void set_materials(MaterialTable table);
  void set_pair_coefficients(int a, int b, const PairCoefficients& c);

  // Every check of the state that does not need the neighbour lists, in one place:
  // settings ranges, walls (count, axis, periodic axis, material, finite position and
  // velocity), the box, and each particle (id, radius, mass, material, glue, finite
  // state, inside the walls), unique ids. setup() and restore_from_checkpoint() both
  // call it, so a checkpoint is held to what a scene is. Throws qs::Error naming the
  // item. `layout` adds the checks of a starting layout only (every centre inside the
  // walls, glued particles clear of the other walls): restore leaves them out, since
  // glued and frozen particles have no wall contacts and a moving wall may pass them.
  void validate(bool layout = true) const;

  // Validates the state (validate()), checks the time step, the wall speeds and the overlaps
  // (engine/guards.hpp), builds the lists and evaluates the forces at the current
  // positions (a set-up evaluation, which does not advance the tangential history).
  // Throws qs::Error naming what is wrong.
  void setup();
  void run(std::int64_t nsteps);
  // One time step. Throws qs::InstabilityError when a stability guard trips (checked
  // every settings.guard_every steps, before the step returns).
  void advance();
  // The run-time guards now, whatever the cadence (no energy-growth check: it needs
  // the previous check). Throws qs::InstabilityError. Writers call it before writing.
  void check_stability() const;

  TimeStepEstimate estimate_time_step() const;

  // The largest skin this run may use: the fixed skin, or with skin_auto the ceiling
  // kAutoSkinCeiling r_min (0 before the first set-up of an adaptive run). The limits
  // on motion per step are stated against it.
  double skin_limit() const;
  // The step of the last neighbour build (the adaptive skin measures motion from it).
  std::int64_t build_step() const { return build_step_; }
  // The adaptive team size (engine/thread_governor.hpp; on when set_adaptive_threads).
  const ThreadGovernor& thread_governor() const { return governor_; }

  // The bytes the System holds, by part (allocated capacity, so the slack of grown
  // arrays counts): what a run of this size needs beside the code and the libraries.
  struct MemoryPart {
    std::string name;
    std::size_t bytes = 0;
    std::size_t per = 0;  // how many items it holds (particles, pairs, cells), for a per-item figure
    const char* item = "particle";
  };
  std::vector<MemoryPart> memory_use() const;
  // The warning printed when allow_large_dt let an over-large step through ("" if none).
  const std::string& dt_warning() const { return dt_warning_; }

  // Observers (SI). Stress: sigma = (1/V) sum l (x) f over particle-particle and
  // particle-wall contacts (paper eq. 5), l the branch vector (centre to centre,
  // minimum image; centre to contact point for walls), f the force on the particle at
  // the head of l. Compression positive. V = box volume unless given.
  Mat3 contact_stress(double volume = 0.0, bool include_walls = true) const;
  // Branch vector x_i - image(x_j) of listed pair k, formed as the kernels form it.
  Vec3 pair_branch(std::size_t k) const;
  double kinetic_energy() const;      // translational, free particles
  double rotational_energy() const;   // free particles
  std::size_t contact_count() const;  // particle-particle contacts touching now
  std::size_t wall_contact_count() const;
  Vec3 total_momentum() const;

  // Changes a periodic length, remapping positions affinely (for stress control).
  void set_periodic_length(int axis, double length);

  // The private state an exact restart needs beyond the public members: the
  // positions and wall positions at the last neighbour build and the periodic length
  // change since then (they decide when the next rebuild happens), and the origin of
  // the clock (time = time_origin + (step - step_origin) dt; it moves to the current
  // step when dt changes, so the time of a run whose dt changed stays the sum of its
  // steps), and the step of the last build (the adaptive skin's rate of motion).
  struct RestartState {
    std::array<std::vector<double>, 3> x_at_build;
    std::vector<double> wall_at_build;
    double periodic_change = 0.0;
    double time_origin = 0.0;
    std::int64_t step_origin = 0;
    std::int64_t build_step = -1;  // step of the last build (< 0: unknown, taken as the current step)
  };
  RestartState restart_state() const;
  // Restores a checkpointed state: the public members (particles, lists in memory
  // order, walls, settings, ...) must already hold the saved values. Sets the
  // private state, recomputes only what is derived from it (integration factors,
  // adjacency, kernel features) and marks the system set up, with no set-up force
  // evaluation, so advance() continues exactly. Throws qs::Error on an inconsistent
  // state: what validate() refuses, list indices out of range, a skin that is not
  // positive and finite, a non-finite restart state.
  void restore_from_checkpoint(RestartState state);

 private:
  void compute_forces(bool setup_pass, bool then_kick = false);
  void rebuild();
  bool needs_rebuild(double maxd2) const;
  void adapt_skin(double maxd2);
  double auto_skin(double used, double steps) const;
  double smallest_radius() const;
  void cache_smallest_radius();  // rmin_ and rmin_count_ from the current radii
  void refresh_integration_factors();
  double kick_and_drift();
  void impose_glued_motion();
  void check_glued_layout() const;
  void build_adjacency();
  KernelParams kernel_params(bool setup_pass) const;

  MaterialTable materials_;
  NeighborBuilder builder_;
  std::array<std::vector<double>, 3> x_at_build_;
  std::vector<double> wall_at_build_;
  double periodic_change_ = 0.0;  // sum |dL| since the last build
  std::int64_t build_step_ = 0;   // step of the last build
  // The smallest radius at the last set-up or restore, and the particle count it is of
  // (the adaptive skin's bounds, read every step by the wall-speed guard).
  double rmin_ = 0.0;
  std::size_t rmin_count_ = 0;
  ThreadGovernor governor_;       // no state of the physics: not checkpointed
  double time_origin_ = 0.0;      // the clock (RestartState)
  std::int64_t step_origin_ = 0;
  double clock_dt_ = -1.0;             // dt of the last step (< 0: none since construction or restore)
  std::vector<double> dtfm_, dtirot_;  // zero for glued and frozen particles
  std::vector<std::uint32_t> glued_;   // indices of glued and frozen particles
  // Per-particle contact ranges for the fixed-order force sums (build_adjacency).
  std::vector<std::uint32_t> istart_, jstart_, jadj_, wstart_, wadj_;
  KernelFeatures features_;
  double factors_dt_ = -1.0;
  bool is_setup_ = false;
  std::string dt_warning_;
  double guard_prev_ke_ = -1.0;  // kinetic energy at the last guard check (< 0: none)
};

}  // namespace qs
