// Plain configuration of the study's protocols (no file parsing here: app/case.cpp
// reads case files into these). Defaults are the documented open choices
// (docs/user-guide.md lists every one with its unit and range).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "state/materials.hpp"

namespace qs::protocols {

struct MaterialConfig {
  double density = 2650;         // kg/m^3
  double youngs_modulus = 70e9;  // Pa
  double poisson_ratio = 0.25;
  double restitution = 0.8;
  double friction = 0.5;                                // mu of the final stages and of shearing
  double rolling_friction = 0.1;                        // mu_r
  double rolling_damping = 0.3;                         // eta_r (EPSD3 dashpot; not given by the paper)
  double rolling_stiffness = kDefaultRollingStiffness;  // K_r (not given by the paper)
  double wall_friction = 0.0;                           // particle-wall mu (not given; frictionless walls)
  double wall_rolling_friction = 0.0;
};

struct SampleConfig {
  std::int64_t count = 15625;
  std::string gradation = "F65";            // "F65" or "classes"
  double d_min = 0.11e-3, d_max = 0.44e-3;  // m (F65)
  int classes = 10;
  std::vector<double> class_diameters;  // m ("classes")
  std::vector<double> class_values;     // volume fractions or counts ("classes")
  bool class_counts = false;
  double lattice_spacing = 1.05;  // x d_max between lattice sites
  std::uint64_t seed = 1;
};

struct EngineConfig {
  double dt = 2e-9;   // s
  double skin = 0.0;  // m; 0 = the adaptive skin (Settings::skin_auto), else fixed
  double dt_fraction = 0.2;
  int threads = 0;              // 0 = OpenMP default
  bool allow_large_dt = false;  // run with dt above the stable limit (loudly reported)
};

// Servo law (the same for walls and periodic lengths): every `interval` steps the
// stress sigma_a on each controlled axis is measured and the axis is strained at the
// compressive rate
//   rate_a = free_rate                                         if sigma_a < free_below * target_a
//   rate_a = max_strain_rate                                   if sigma_a < fast_below * target_a
//   rate_a = clamp(gain * (target_a - sigma_a) / target_a, -max_strain_rate, max_strain_rate) otherwise;
// a wall pair moves each wall at rate_a L_a / 2 towards the other, a periodic length
// changes by -rate_a L_a per unit time. Near the target the stress relaxes with the
// time constant target / (M gain) (M the packing's constrained modulus); it must stay
// several times longer than the time a wave needs to cross the sample, L / sqrt(M/rho),
// or the servo rings: gain ~ 1 /s suits samples of a few mm at 10-100 kPa.
struct ServoConfig {
  double max_strain_rate = 10.0;  // 1/s
  // While an axis carries almost no stress (a granular gas, before the packing jams)
  // it may close faster: nothing that forms the packing happens there. 0 = max_strain_rate.
  double free_rate = 0.0;    // 1/s
  double free_below = 0.01;  // fraction of the target below which the rate is free_rate
  double gain = 1.0;         // 1/s
  // Gain of stages 3-5, where the packing is formed and only brought to its targets
  // (0 = gain): stage 2's gain decides how the packing settles after it jams.
  double loaded_gain = 0.0;             // 1/s
  double fast_below = 0.5;              // fraction of the target below which the rate is max_strain_rate
  std::int64_t interval = 10;           // steps between stress evaluations
  double tolerance = 0.01;              // |sigma - target| / target for every axis
  double quiet_ratio = 1e-4;            // kinetic / elastic energy below this ...
  std::int64_t hold_steps = 10000;      // ... with the stresses in tolerance, for this many steps in a row
  std::int64_t max_steps = 50'000'000;  // per stage; beyond: checkpoint and a clear error
};

struct PreparationConfig {
  std::string protocol = "PA";  // PA, PB, PC
  double p0 = 100e3;            // Pa
  double mu_1 = 0.1;            // friction of stages 1-3
  double mu_r_1 = -1.0;         // rolling friction of stages 1-3; < 0: the material's (mu_r in every stage)
  double stage1_void_ratio = 1.2;
  double stage1_wall_velocity = 0.25;                    // m/s, each wall, towards the centre
  double stage2_ratio = 0.1, stage3_ratio = 0.2;         // p / p0
  double vertical_ratio = 1.5, horizontal_ratio = 0.75;  // stage 4 (K_c = 0.5)
  double density_scale = 1.0;                            // mass scaling during preparation (restored at the end)
  // PB stage 5
  double lambda = 1.0005;
  double pb_v1 = 0.02;  // m/s
  // PC stage 2
  double pc_v1 = 0.13;               // m/s
  std::int64_t pc_n_stage = 100000;  // steps between injections (case files: default 0.2 ms, the paper's
                                     // 1e5 steps of 2e-9 s, in steps of the case's dt)
  std::int64_t pc_kicks = 100;       // velocity injections before stage 2 may end (docs/reproduction.md)
  ServoConfig servo;
};

struct ShearConfig {
  double csr = 0.2;                   // tau_amp / p0
  double gamma_dot = 1.0;             // 1/s
  double glue_thickness = 1.0;        // x d_max: particles whose centre is this close to a wall are glued
  std::string p0_source = "nominal";  // "nominal" (preparation p0, the paper's CSR = tau_amp / p0) or
                                      // "measured" (the specimen's p at the start of shear)
  // Volume of the specimen's stress (paper eq. 5): "between_layers" = Lx Ly h_eff, h_eff
  // the distance between the glued layers' planes of action (each layer's centre heights
  // weighted by the normal force it exerts on free particles at the start), so the sum
  // over the free particles' contacts is the free specimen's mean stress; "wall_gap" =
  // Lx Ly h (it holds the glued layers, whose contacts are not in the sum: p reads low).
  std::string stress_volume = "between_layers";
  double density_scale = 1.0;
  double dt = 0.0;                      // s; 0 = [engine] dt (preparation may run a larger one with mass scaling)
  double skin = 0.0;                    // m; neighbour-list skin of the shear test, 0 = adaptive
  std::int64_t control_interval = 10;   // steps between stress evaluations (reversal check)
  std::int64_t record_interval = 1000;  // steps between recorded rows
  double ru_threshold = 0.99, p_threshold = 1e3;  // initial liquefaction: r_u >= or p < (Pa)
  double cycles_after_liquefaction = 1.0;         // stop this many cycles after initial liquefaction
  double max_cycles = 100;
  double strain_limit = 0.05;  // |gamma| at which the wall reverses even without tau_amp
  std::int64_t max_steps = 2'000'000'000;
  std::int64_t checkpoint_interval = 0;  // steps; 0 = only at the end
  double checkpoint_minutes = 30;        // wall-clock; 0 = off
};

struct CaseConfig {
  std::string name = "case";
  std::string preset = "reference";  // named accelerations ([case] preset), applied before the other keys
  MaterialConfig material;
  SampleConfig sample;
  EngineConfig engine;
  PreparationConfig preparation;
  ShearConfig shear;
  std::string output = "out";
  std::int64_t dump_every = 0;  // [output] dump_every: steps between trajectory frames, 0 = off
  bool dump_contacts = false;   // [output] dump_contacts
  std::vector<std::string> deprecations;  // old key names used, one message each (the commands warn)
  std::string text;    // the case file text, stored in checkpoints
  std::string source;  // file name, for messages
};

}  // namespace qs::protocols
