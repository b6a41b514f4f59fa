#include "preparation.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <numbers>

#include "measures/measures.hpp"
#include "checkpoint/checkpoint.hpp"
#include "state/error.hpp"
#include "measure.hpp"
#include "sample.hpp"

namespace qs::protocols {

namespace {}  // namespace

void random_velocities(System& s, std::mt19937_64& rng, double v1) {
  std::vector<std::uint32_t> order(s.particles.size());
  for (std::uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return s.particles.id[a] < s.particles.id[b]; });
  for (std::uint32_t i : order) {
    if (s.particles.glue[i] != kFree) continue;
    for (int a = 0; a < 3; ++a) s.particles.v[a][i] = uniform(rng, -v1, v1);
  }
}

void expand(System& s, double lambda) {
  for (int a = 0; a < 3; ++a) {
    for (double& x : s.particles.x[a]) x *= lambda;
    s.domain.lo[static_cast<std::size_t>(a)] *= lambda;
    s.domain.hi[static_cast<std::size_t>(a)] *= lambda;
  }
  for (auto& w : s.walls) w.position *= lambda;
}

void lateral_walls_to_periodic(System& s) {
  std::vector<Wall> keep;
  for (const auto& w : s.walls) {
    if (w.axis == 2) {
      keep.push_back(w);
      continue;
    }
    auto& b = w.upper ? s.domain.hi : s.domain.lo;
    b[static_cast<std::size_t>(w.axis)] = w.position;
    s.domain.periodic[static_cast<std::size_t>(w.axis)] = true;
  }
  for (std::size_t w = 0; w < keep.size(); ++w)
    if (s.walls[w].axis != 2) throw Error("internal: the z walls must come first");
  s.walls = keep;
  // Contacts with the removed walls end here; the z walls keep their indices (0, 1).
  WallContactList kept;
  for (std::size_t k = 0; k < s.wall_contacts.size(); ++k)
    if (s.wall_contacts.wall[k] < keep.size()) {
      kept.wall.push_back(s.wall_contacts.wall[k]);
      kept.i.push_back(s.wall_contacts.i[k]);
      for (int a = 0; a < 3; ++a) {
        kept.shear[a].push_back(s.wall_contacts.shear[a][k]);
        kept.roll[a].push_back(s.wall_contacts.roll[a][k]);
        kept.force[a].push_back(s.wall_contacts.force[a][k]);
        kept.torque[a].push_back(s.wall_contacts.torque[a][k]);
      }
      kept.touching.push_back(s.wall_contacts.touching[k]);
    }
  s.wall_contacts = kept;
}

Preparation::Preparation(const CaseConfig& c) : c_(c), rng_(c.sample.seed ^ 0x9e3779b97f4a7c15ull) {
  const auto& p = c_.preparation;
  if (p.protocol != "PA" && p.protocol != "PB" && p.protocol != "PC")
    throw Error("preparation.protocol must be PA, PB or PC, got '" + p.protocol + "'");
  if (p.protocol == "PC" && p.pc_n_stage % p.servo.interval != 0)
    throw Error(
        fmt::format("pc.n_stage ({}) must be a multiple of servo.interval ({})", p.pc_n_stage, p.servo.interval));
}

int Preparation::stage_count() const { return c_.preparation.protocol == "PB" ? 5 : 4; }

std::string Preparation::stage_description(int k) const {
  const auto& p = c_.preparation;
  switch (k) {
    case 1:
      return fmt::format("stage 1: walls in at {} m/s to e = {}", p.stage1_wall_velocity, p.stage1_void_ratio);
    case 2:
      return fmt::format(
          "stage 2: isotropic servo to {:g} kPa{}", p.stage2_ratio * p.p0 / 1e3,
          p.protocol == "PC" ? fmt::format(", velocities +-{} m/s every {} steps", p.pc_v1, p.pc_n_stage) : "");
    case 3:
      return fmt::format("stage 3: periodic x, y; isotropic {:g} kPa", p.stage3_ratio * p.p0 / 1e3);
    case 4:
      return fmt::format("stage 4: mu = {}, sigma_v = {:g} kPa, sigma_h = {:g} kPa", c_.material.friction,
                         p.vertical_ratio * p.p0 / 1e3, p.horizontal_ratio * p.p0 / 1e3);
    case 5:
      return fmt::format("stage 5: expansion x {}, velocities +-{} m/s, servo back", p.lambda, p.pb_v1);
  }
  return "done";
}

std::array<double, 3> Preparation::targets(int k) const {
  const auto& p = c_.preparation;
  if (k == 2) return {p.stage2_ratio * p.p0, p.stage2_ratio * p.p0, p.stage2_ratio * p.p0};
  if (k == 3) return {p.stage3_ratio * p.p0, p.stage3_ratio * p.p0, p.stage3_ratio * p.p0};
  if (k >= 4) return {p.horizontal_ratio * p.p0, p.horizontal_ratio * p.p0, p.vertical_ratio * p.p0};
  return {0, 0, 0};
}

System Preparation::initial_state() const {
  return build_sample(c_, case_gradation(c_.sample), c_.preparation.mu_1, c_.preparation.density_scale);
}

void Preparation::begin_stage(System& s) {
  const auto& p = c_.preparation;
  for (auto& w : s.walls) w.velocity = Vec3{};
  if (stage_ == 1) {
    if (s.walls.size() != 6) throw Error("preparation stage 1 needs the six walls of the initial state");
    set_grain_friction(s, p.mu_1, p.mu_r_1 >= 0.0 ? p.mu_r_1 : c_.material.rolling_friction);
    for (auto& w : s.walls) w.velocity[w.axis] = w.upper ? -p.stage1_wall_velocity : p.stage1_wall_velocity;
  } else if (stage_ == 3) {
    lateral_walls_to_periodic(s);
  } else if (stage_ == 4) {
    set_grain_friction(s, c_.material.friction, c_.material.rolling_friction);
  } else if (stage_ == 5) {
    expand(s, p.lambda);
    random_velocities(s, rng_, p.pb_v1);
  }
  // Structure, friction or positions changed: rebuild lists and kernel choice.
  if (stage_ != 2) s.setup();
  stage_start_ = s.step;
  hold_start_ = -1;
  kicks_ = 0;
  started_ = true;
  stage_clock_ = std::chrono::steady_clock::now();
  stage_resumed_ = false;
}

bool Preparation::control(System& s, Progress& pr) {
  const auto& p = c_.preparation;
  const auto& sv = p.servo;
  const std::int64_t rel = s.step - stage_start_;
  pr.stage = fmt::format("{} {}", p.protocol, stage_description(stage_));
  pr.step = s.step;
  pr.time = s.time;
  if (stage_ == 2 && p.protocol == "PC" && rel > 0 && rel % p.pc_n_stage == 0 && kicks_ < p.pc_kicks) {
    random_velocities(s, rng_, p.pc_v1);
    ++kicks_;
    hold_start_ = -1;
  }
  pr.stress = axis_stresses(s);
  if (stage_ == 1) {
    const double e = analysis::void_ratio(s);
    pr.note = fmt::format("e = {:.4f}", e);
    if (e <= p.stage1_void_ratio) return true;
  } else {
    const auto tg = targets(stage_);
    pr.target = tg;
    const double gain = stage_ >= 3 && sv.loaded_gain > 0.0 ? sv.loaded_gain : sv.gain;
    bool in_tol = true;
    for (int a = 0; a < 3; ++a) {
      const double t = tg[static_cast<std::size_t>(a)], sig = pr.stress[static_cast<std::size_t>(a)];
      const double err = (t - sig) / t;
      in_tol = in_tol && std::abs(err) <= sv.tolerance;
      const double rate = sig < sv.free_below * t && sv.free_rate > 0.0 ? sv.free_rate
                          : sig < sv.fast_below * t                     ? sv.max_strain_rate
                                                    : std::clamp(gain * err, -sv.max_strain_rate, sv.max_strain_rate);
      const double L = specimen_length(s, a);
      const int lo = find_wall(s, a, false), hi = find_wall(s, a, true);
      if (lo >= 0 && hi >= 0) {
        s.walls[static_cast<std::size_t>(lo)].velocity[a] = 0.5 * rate * L;
        s.walls[static_cast<std::size_t>(hi)].velocity[a] = -0.5 * rate * L;
      } else if (s.domain.periodic[static_cast<std::size_t>(a)]) {
        s.set_periodic_length(a, L * (1.0 - rate * s.settings.dt * static_cast<double>(sv.interval)));
      }
    }
    const double ratio = energy_ratio(s);
    pr.extra = ratio;
    const bool kicks_done = !(stage_ == 2 && p.protocol == "PC") || kicks_ >= p.pc_kicks;
    const bool quiet = ratio < sv.quiet_ratio;
    if (in_tol && quiet && kicks_done) {
      if (hold_start_ < 0) hold_start_ = s.step;
    } else {
      hold_start_ = -1;
    }
    // What the stage waits for: stresses within the tolerance, Ek/Ee below quiet_ratio
    // (and PC's kicks done), then held for hold_steps.
    pr.note = fmt::format("{} | Ek/Ee {:.2e} ({} {:.0e}){}{}", in_tol ? "in tolerance" : fmt::format("tolerance {:g}%", 100 * sv.tolerance), ratio,
                          quiet ? "quiet, <" : "not quiet, >=", sv.quiet_ratio,
                          p.protocol == "PC" && stage_ == 2 ? fmt::format(" | kicks {}/{}", kicks_, p.pc_kicks) : "",
                          hold_start_ >= 0 ? fmt::format(" | hold {}/{} steps", s.step - hold_start_, sv.hold_steps)
                                           : "");
    if (hold_start_ >= 0 && s.step - hold_start_ >= sv.hold_steps) return true;
  }
  if (rel >= sv.max_steps) {
    throw Error(
        fmt::format("{} {} did not converge within servo.max_steps = {} steps: stresses {:.4g}, {:.4g}, "
                    "{:.4g} Pa (targets {:.4g}, {:.4g}, {:.4g}); {}. The state is in checkpoint.h5; raise "
                    "max_steps, the tolerance or quiet_ratio, or check the rates",
                    p.protocol, stage_description(stage_), sv.max_steps, pr.stress[0], pr.stress[1], pr.stress[2],
                    pr.target[0], pr.target[1], pr.target[2], pr.note));
  }
  return false;
}

void Preparation::write(const System& s, const RunControl& rc, const std::string& file,
                        const std::string& stage) const {
  write_protocol_checkpoint(s, rc, file, stage, c_.text, save_state());
}

void Preparation::end_stage(System& s, const RunControl& rc) {
  if (rc.stage_done) {
    StageReport r;
    r.stage = fmt::format("{} {}", c_.preparation.protocol, stage_description(stage_));
    r.steps = s.step - stage_start_;
    r.simulated = static_cast<double>(r.steps) * s.settings.dt;
    r.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - stage_clock_).count();
    r.resumed = stage_resumed_;
    r.stress = axis_stresses(s);
    r.target = targets(stage_);
    r.void_ratio = analysis::void_ratio(s);
    const auto z = analysis::coordination(s);
    r.z = z.z;
    r.z_m = z.z_m;
    rc.stage_done(r);
  }
  for (auto& w : s.walls) w.velocity = Vec3{};
  const int done = stage_;
  ++stage_;
  started_ = false;
  const std::string name = fmt::format("{}_stage{}", c_.preparation.protocol, done);
  if (finished() && c_.preparation.density_scale != 1.0) set_density_scale(s, c_.material, 1.0);
  write(s, rc, name + ".h5", name);
  if (finished()) write(s, rc, "prepared.h5", "prepared");
  write(s, rc, "checkpoint.h5", name);
}

std::string Preparation::run(System& s, const RunControl& rc) {
  std::filesystem::create_directories(rc.directory);
  Cadence cad(rc, s.step);
  if (started_) {  // resumed within a stage
    stage_clock_ = std::chrono::steady_clock::now();
    stage_resumed_ = true;
  }
  while (!finished()) {
    if (!started_) begin_stage(s);
    if (const int sig = stop_requested()) {
      write(s, rc, "checkpoint.h5", fmt::format("{}_stage{}_running", c_.preparation.protocol, stage_));
      throw Interrupted(fmt::format("stopped by signal {} at step {}; {}/checkpoint.h5 written (`quicksand resume {}` "
                                    "continues)",
                                    sig, s.step, rc.directory, rc.directory),
                        sig);
    }
    if (cad.checkpoint_due(s.step))
      write(s, rc, "checkpoint.h5", fmt::format("{}_stage{}_running", c_.preparation.protocol, stage_));
    Progress pr;
    bool done;
    try {
      done = control(s, pr);
    } catch (const Error&) {
      write(s, rc, "checkpoint.h5", fmt::format("{}_stage{}_failed", c_.preparation.protocol, stage_));
      throw;
    }
    if (cad.progress_due()) {
      pr.steps_per_second = cad.steps_per_second(s.step);
      rc.progress(pr);
    }
    if (rc.after_control) rc.after_control(s);
    if (rc.stop_after && rc.stop_after(s.step)) return "";
    if (done) {
      end_stage(s, rc);
      continue;
    }
    s.run(c_.preparation.servo.interval);
  }
  return (std::filesystem::path(rc.directory) / "prepared.h5").string();
}

StateMap Preparation::save_state() const {
  StateMap m;
  put(m, "command", std::string("prepare"));
  put(m, "protocol", c_.preparation.protocol);
  put(m, "prep.stage", std::int64_t{stage_});
  put(m, "prep.started", std::int64_t{started_ ? 1 : 0});
  put(m, "prep.stage_start", stage_start_);
  put(m, "prep.hold_start", hold_start_);
  put(m, "prep.kicks", kicks_);
  put(m, "prep.rng", rng_);
  put(m, "status", std::string(finished() ? "done" : "running"));
  return m;
}

void Preparation::load_state(const StateMap& m) {
  if (get_string(m, "command") != "prepare")
    throw Error("not a preparation checkpoint (command '" + get_string(m, "command") + "')");
  if (get_string(m, "protocol") != c_.preparation.protocol)
    throw Error("the checkpoint is of protocol " + get_string(m, "protocol") + ", the case asks for " +
                c_.preparation.protocol);
  stage_ = static_cast<int>(get_int(m, "prep.stage"));
  if (stage_ < 1 || stage_ > stage_count() + 1) throw Error("protocol state: stage out of range");
  started_ = get_int(m, "prep.started") != 0;
  stage_start_ = get_int(m, "prep.stage_start");
  hold_start_ = get_int(m, "prep.hold_start");
  kicks_ = get_int(m, "prep.kicks");
  get_rng(m, "prep.rng", rng_);
}

}  // namespace qs::protocols
