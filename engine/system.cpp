#include "system.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>

#include "kernels/kernels.hpp"
#include "state/error.hpp"
#include "state/limits.hpp"
#include "guards.hpp"

namespace qs {

namespace {

const auto num = msg_num;

std::uint64_t pair_key(std::int64_t a, std::int64_t b) {
  return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint64_t>(b);
}

struct SavedHistory {
  std::uint64_t key;
  double s[3], m[3];
  bool operator<(const SavedHistory& o) const { return key < o.key; }
};

}  // namespace

double TimeStepEstimate::limit(double fraction) const { return fraction * std::min(rayleigh, hertz); }

TimeStepEstimate System::estimate_time_step() const {
  TimeStepEstimate e;
  e.rayleigh = e.hertz = INFINITY;
  double vmax = 0.0, wmax = 0.0;
  for (std::size_t i = 0; i < particles.size(); ++i) vmax = std::max(vmax, norm(particles.vel(i)));
  for (const auto& w : walls) wmax = std::max(wmax, norm(w.velocity));
  e.speed = std::max({settings.impact_velocity, 2.0 * vmax, vmax + wmax});
  for (std::size_t i = 0; i < particles.size(); ++i) {
    const Material& m = materials_.material(particles.type[i]);
    const double r = particles.radius[i];
    const double G = m.youngs_modulus / (2.0 * (1.0 + m.poisson_ratio));
    const double tr = std::numbers::pi * r * std::sqrt(m.density / G) / (0.1631 * m.poisson_ratio + 0.8766);
    const double ys = materials_.constants(particles.type[i], particles.type[i]).Yeff;
    const double mass = particles.mass[i];
    const double th = 2.87 * std::pow(mass * mass / (0.5 * r * ys * ys * e.speed), 0.2);
    e.rayleigh = std::min(e.rayleigh, tr);
    e.hertz = std::min(e.hertz, th);
  }
  return e;
}

void System::set_materials(MaterialTable table) {
  materials_ = std::move(table);
  features_ = kernel_features(materials_);
}

void System::set_pair_coefficients(int a, int b, const PairCoefficients& c) {
  materials_.set_pair(a, b, c);
  features_ = kernel_features(materials_);
}

void System::validate(bool layout) const {
  materials_.validate();
  if (!(settings.dt > 0.0) || !std::isfinite(settings.dt)) throw Error("dt must be > 0, got " + num(settings.dt));
  if (!(settings.skin >= 0.0) || !std::isfinite(settings.skin))
    throw Error("skin must be >= 0 (0 = chosen at set-up), got " + num(settings.skin));
  if (settings.rolling == RollingModel::Epsd3)
    check("rolling_stiffness", kRollingStiffnessRange, settings.rolling_stiffness);
  check("dt_fraction", kDtFractionRange, settings.dt_fraction);
  if (!(settings.impact_velocity >= 0.0) || !std::isfinite(settings.impact_velocity))
    throw Error("impact_velocity must be >= 0, got " + num(settings.impact_velocity));
  if (walls.size() > kMaxWalls) throw Error("at most 6 walls");
  if (settings.guard_every < 0) throw Error("guard_every must be >= 0 (0 = off)");
  if (!(settings.max_overlap_fraction >= 0.0 && settings.max_overlap_fraction < 1.0))
    throw Error("max_overlap_fraction must be in [0, 1) (0 = off), got " + num(settings.max_overlap_fraction));
  if (!(settings.energy_growth_limit >= 0.0)) throw Error("energy_growth_limit must be >= 0 (0 = off)");
  for (int a = 0; a < 3; ++a)
    if (!std::isfinite(domain.lo[a]) || !std::isfinite(domain.hi[a]) || !std::isfinite(domain.length(a)) ||
        !(domain.hi[a] > domain.lo[a]))
      throw Error(std::string("domain: hi must exceed lo, both finite, on axis ") + "xyz"[a]);
  for (std::size_t w = 0; w < walls.size(); ++w) {
    const Wall& wl = walls[w];
    if (wl.axis < 0 || wl.axis > 2) throw Error("wall " + std::to_string(w) + ": axis must be x, y or z");
    if (domain.periodic[static_cast<std::size_t>(wl.axis)])
      throw Error("wall '" + wl.name + "' lies on periodic axis " + std::string(1, "xyz"[wl.axis]));
    if (wl.type < 0 || wl.type >= materials_.ntypes()) throw Error("wall '" + wl.name + "': unknown material");
    if (!std::isfinite(wl.position) || !std::isfinite(wl.velocity.x) || !std::isfinite(wl.velocity.y) ||
        !std::isfinite(wl.velocity.z))
      throw Error("wall '" + wl.name + "': non-finite position or velocity");
  }
  const std::size_t n = particles.size();
  for (std::size_t i = 0; i < n; ++i) {
    const std::string who = "particle id " + std::to_string(particles.id[i]) + ": ";
    if (particles.id[i] < 0 || particles.id[i] >= (std::int64_t{1} << 31)) throw Error(who + "id out of range");
    if (!(particles.radius[i] > 0.0) || !std::isfinite(particles.radius[i])) throw Error(who + "radius must be > 0");
    if (!(particles.mass[i] > 0.0) || !std::isfinite(particles.mass[i])) throw Error(who + "mass must be > 0");
    if (particles.type[i] < 0 || particles.type[i] >= materials_.ntypes()) throw Error(who + "unknown material");
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(particles.x[a][i]) || !std::isfinite(particles.v[a][i]) ||
          !std::isfinite(particles.omega[a][i]))
        throw Error(who + "non-finite position or velocity");
    const int g = particles.glue[i];
    if (g != kFree && g != kFrozen && (g < 0 || g >= static_cast<int>(walls.size())))
      throw Error(who + "glued to a wall that does not exist");
    for (std::size_t w = 0; w < walls.size() && layout; ++w) {
      const double dist = walls[w].distance(particles.x[static_cast<std::size_t>(walls[w].axis)][i]);
      if (dist < 0.0) throw Error(who + "centre lies outside wall '" + walls[w].name + "'");
      // Glued particles have no wall contacts: touching their own wall is harmless (a
      // glued layer pressed onto its wall), cutting into another one is not.
      if (g != kFree && g != static_cast<int>(w) && dist < particles.radius[i])
        throw Error(who + "glued particle overlaps wall '" + walls[w].name + "'");
    }
  }
  {  // ids must be unique
    std::vector<std::int64_t> ids = particles.id;
    std::sort(ids.begin(), ids.end());
    auto dup = std::adjacent_find(ids.begin(), ids.end());
    if (dup != ids.end()) throw Error("particle id " + std::to_string(*dup) + " appears twice");
  }
}

void System::setup() {
  validate();
  features_ = kernel_features(materials_);
  const std::size_t n = particles.size();
  cache_smallest_radius();  // the radii may have changed since the last set-up
  if (settings.skin_auto) {
    // The first lists' skin from the current velocities (a packing at rest gets the
    // floor; the motion measured at the next builds takes over from there).
    double vmax = 0.0, wmax = 0.0;
    for (std::size_t i = 0; i < n; ++i) vmax = std::max(vmax, std::sqrt(dot(particles.vel(i), particles.vel(i))));
    for (const Wall& w : walls) wmax = std::max(wmax, std::abs(w.velocity[w.axis]));
    settings.skin = n ? auto_skin(std::max(2.0 * vmax, vmax + wmax) * settings.dt, 1.0) : 1e-3;
  } else if (settings.skin <= 0.0) {
    settings.skin = n ? 0.5 * rmin_ : 1e-3;
  }
  guards::check_wall_speeds(*this, true);

  dt_warning_.clear();
  if (n > 0) {
    const TimeStepEstimate e = estimate_time_step();
    const double lim = e.limit(settings.dt_fraction);
    if (settings.dt > lim) {
      const std::string msg = "time step dt = " + num(settings.dt) + " s exceeds " + num(settings.dt_fraction) +
                              " x min(Rayleigh " + num(e.rayleigh) + " s, Hertz " + num(e.hertz) + " s at " +
                              num(e.speed) + " m/s) = " + num(lim) + " s";
      if (!settings.allow_large_dt) throw Error(msg + "; reduce dt (or set allow_large_dt = true to override)");
      dt_warning_ = "WARNING: " + msg + " -- allowed only because allow_large_dt = true; results may be unstable";
    }
  }

  refresh_integration_factors();
  impose_glued_motion();
  rebuild();
  build_step_ = step;
  check_glued_layout();
  guards::check_setup_overlaps(*this);
  compute_forces(true);
  guard_prev_ke_ = -1.0;
  is_setup_ = true;
}

void System::check_glued_layout() const {
  // Glued particles of two different walls (or a wall and the frozen set) that
  // overlap would be pressed together by imposed motion: refuse the layout.
  std::vector<std::size_t> glued;
  for (std::size_t i = 0; i < particles.size(); ++i)
    if (particles.glue[i] != kFree) glued.push_back(i);
  for (std::size_t a = 0; a < glued.size(); ++a)
    for (std::size_t b = a + 1; b < glued.size(); ++b) {
      const std::size_t i = glued[a], j = glued[b];
      if (particles.glue[i] == particles.glue[j]) continue;
      double dsq = 0.0;
      for (int c = 0; c < 3; ++c) {
        const double d = particles.x[c][i] -
                         (particles.x[c][j] + domain.image(c, particles.x[c][i], particles.x[c][j]) * domain.length(c));
        dsq += d * d;
      }
      const double rs = particles.radius[i] + particles.radius[j];
      if (dsq < rs * rs)
        throw Error("overlapping glued layout: particles " + std::to_string(particles.id[i]) + " and " +
                    std::to_string(particles.id[j]) + " are glued to different walls and overlap");
    }
}

void System::refresh_integration_factors() {
  // Same expressions as fix nve/sphere: dtf = dt/2, dtfrotate = dtf / 0.4.
  const double dtf = 0.5 * settings.dt;
  const double dtfrotate = dtf / 0.4;
  const std::size_t n = particles.size();
  dtfm_.resize(n);
  dtirot_.resize(n);
  glued_.clear();
  for (std::size_t i = 0; i < n; ++i) {
    // Glued and frozen particles get zero factors: the kicks leave their imposed
    // velocity untouched and the drift moves them with it, so the time loop needs no
    // per-particle branch.
    const bool free = particles.glue[i] == kFree;
    dtfm_[i] = free ? dtf / particles.mass[i] : 0.0;
    dtirot_[i] = free ? dtfrotate / (particles.radius[i] * particles.radius[i] * particles.mass[i]) : 0.0;
    if (!free) glued_.push_back(static_cast<std::uint32_t>(i));
  }
  factors_dt_ = settings.dt;
}

void System::rebuild() {
  // Save contact history by particle id. A pair's history survives the rebuild only
  // if the pair overlaps at the rebuild positions (LIGGGHTS 3.8.0 rule; with the
  // clean lifetime the history of an open contact is already zero, so the same rule
  // serves both). Wall history is kept while the particle touches the wall.
  std::vector<SavedHistory> saved;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    SavedHistory h{pair_key(particles.id[pairs.i[k]], particles.id[pairs.j[k]]), {}, {}};
    bool any = false;
    for (int a = 0; a < 3; ++a) {
      h.s[a] = pairs.shear[a][k];
      h.m[a] = pairs.roll[a][k];
      any = any || h.s[a] != 0.0 || h.m[a] != 0.0;
    }
    if (any) saved.push_back(h);
  }
  std::vector<SavedHistory> wsaved;
  for (std::size_t k = 0; k < wall_contacts.size(); ++k) {
    if (!wall_contacts.touching[k]) continue;
    SavedHistory h{pair_key(wall_contacts.wall[k], particles.id[wall_contacts.i[k]]), {}, {}};
    for (int a = 0; a < 3; ++a) {
      h.s[a] = wall_contacts.shear[a][k];
      h.m[a] = wall_contacts.roll[a][k];
    }
    wsaved.push_back(h);
  }
  std::sort(saved.begin(), saved.end());
  std::sort(wsaved.begin(), wsaved.end());

  domain.wrap(particles);
  builder_.build(particles, domain, walls, settings.skin, pairs, wall_contacts, neighbor_stats);
  pairs.release_slack();
  wall_contacts.release_slack();
  refresh_integration_factors();  // the per-particle factors follow the new order

  auto find = [](const std::vector<SavedHistory>& s, std::uint64_t key) -> const SavedHistory* {
    auto it = std::lower_bound(s.begin(), s.end(), SavedHistory{key, {}, {}});
    return (it == s.end() || it->key != key) ? nullptr : &*it;
  };
  for (std::size_t k = 0; k < pairs.size() && !saved.empty(); ++k) {
    const auto i = pairs.i[k], j = pairs.j[k];
    const SavedHistory* h = find(saved, pair_key(particles.id[i], particles.id[j]));
    if (!h) continue;
    const Vec3 d = pair_branch(k);
    const double rsq = d.x * d.x + d.y * d.y + d.z * d.z;
    const double radsum = particles.radius[i] + particles.radius[j];
    if (!(rsq < radsum * radsum)) continue;
    for (int a = 0; a < 3; ++a) {
      pairs.shear[a][k] = h->s[a];
      pairs.roll[a][k] = h->m[a];
    }
  }
  for (std::size_t k = 0; k < wall_contacts.size() && !wsaved.empty(); ++k) {
    const SavedHistory* h = find(wsaved, pair_key(wall_contacts.wall[k], particles.id[wall_contacts.i[k]]));
    if (!h) continue;
    for (int a = 0; a < 3; ++a) {
      wall_contacts.shear[a][k] = h->s[a];
      wall_contacts.roll[a][k] = h->m[a];
    }
  }

  build_adjacency();
  for (int a = 0; a < 3; ++a) x_at_build_[a] = particles.x[a];
  wall_at_build_.resize(walls.size());
  for (std::size_t w = 0; w < walls.size(); ++w) wall_at_build_[w] = walls[w].position;
  periodic_change_ = 0.0;
}

bool System::needs_rebuild(double maxd2) const {
  const double skin = settings.skin;
  // Pairs: each member may have moved sqrt(maxd2), a periodic image by the change of L.
  const double budget = skin - periodic_change_;
  if (budget <= 0.0 || maxd2 > 0.25 * budget * budget) return true;
  // Walls: a particle and a wall approach by at most sqrt(maxd2) + wall displacement.
  // A wall added since the last build needs a build of its own.
  if (walls.size() != wall_at_build_.size()) return true;
  double wd = 0.0;
  for (std::size_t w = 0; w < walls.size(); ++w) wd = std::max(wd, std::abs(walls[w].position - wall_at_build_[w]));
  return wd > 0.0 && std::sqrt(maxd2) + wd > skin;
}

void System::adapt_skin(double maxd2) {
  // The skin the motion used since the last build, per step: pairs approach by twice
  // the largest displacement plus the periodic length's change, particles and walls by
  // the displacement plus the wall's (the quantities needs_rebuild compares with the
  // skin). The next skin balances open pairs against builds (kAutoSkinBalance).
  const double d = std::sqrt(maxd2);
  double wd = 0.0;
  for (std::size_t w = 0; w < walls.size() && w < wall_at_build_.size(); ++w)
    wd = std::max(wd, std::abs(walls[w].position - wall_at_build_[w]));
  const double used = std::max(2.0 * d + periodic_change_, wd > 0.0 ? d + wd : 0.0);
  const double steps = static_cast<double>(std::max<std::int64_t>(1, step + 1 - build_step_));
  settings.skin = auto_skin(used, steps);
}

// The adaptive skin for `used` metres of skin used over `steps` steps (kAutoSkinBalance).
double System::auto_skin(double used, double steps) const {
  const double rmin = smallest_radius();
  const double s = std::sqrt(kAutoSkinBalance * rmin * used / steps);
  return std::isfinite(s) ? std::clamp(s, kAutoSkinFloor * rmin, kAutoSkinCeiling * rmin) : kAutoSkinCeiling * rmin;
}

void System::cache_smallest_radius() {
  rmin_count_ = 0;  // scan the radii, not the cache
  rmin_ = smallest_radius();
  rmin_count_ = particles.size();
}

double System::smallest_radius() const {
  if (rmin_count_ > 0 && rmin_count_ == particles.size()) return rmin_;
  double rmin = INFINITY;
  for (double r : particles.radius) rmin = std::min(rmin, r);
  return rmin;
}

double System::skin_limit() const {
  if (!settings.skin_auto) return settings.skin;
  return particles.size() ? kAutoSkinCeiling * smallest_radius() : settings.skin;
}

void System::set_periodic_length(int axis, double length) {
  const double old = domain.length(axis);
  domain.set_length(axis, length, particles);
  periodic_change_ += std::abs(length - old);
}

System::RestartState System::restart_state() const {
  return RestartState{x_at_build_, wall_at_build_, periodic_change_, time_origin_, step_origin_, build_step_};
}

void System::restore_from_checkpoint(RestartState state) {
  const std::size_t n = particles.size();
  auto bad = [](const std::string& what) { throw Error("checkpoint restore: " + what); };
  for (int a = 0; a < 3; ++a)
    if (state.x_at_build[a].size() != n)
      bad("x_at_build has " + std::to_string(state.x_at_build[a].size()) + " rows for " + std::to_string(n) +
          " particles");
  if (state.wall_at_build.size() != walls.size()) bad("wall_at_build does not match the walls");
  for (std::size_t k = 0; k < pairs.size(); ++k)
    if (pairs.i[k] >= n || pairs.j[k] >= n) bad("pair " + std::to_string(k) + " refers to a missing particle");
  for (std::size_t k = 0; k < wall_contacts.size(); ++k)
    if (wall_contacts.i[k] >= n || wall_contacts.wall[k] >= walls.size())
      bad("wall contact " + std::to_string(k) + " refers to a missing particle or wall");
  if (particles.glue.size() != n || particles.mass.size() != n || particles.radius.size() != n ||
      particles.type.size() != n || particles.id.size() != n)
    bad("particle arrays of different lengths");
  try {
    validate(false);  // a run may legitimately have moved a wall past glued particles
  } catch (const Error& e) {
    bad(e.what());
  }
  if (!(settings.skin > 0.0)) bad("skin must be > 0, got " + num(settings.skin));
  if (!(state.periodic_change >= 0.0) || !std::isfinite(state.periodic_change))
    bad("periodic_change must be finite and >= 0, got " + num(state.periodic_change));
  if (!std::isfinite(state.time_origin)) bad("time_origin is not finite");
  for (int a = 0; a < 3; ++a)
    for (double x : state.x_at_build[a])
      if (!std::isfinite(x)) bad("x_at_build holds a non-finite position");
  for (double x : state.wall_at_build)
    if (!std::isfinite(x)) bad("wall_at_build holds a non-finite position");
  features_ = kernel_features(materials_);
  x_at_build_ = std::move(state.x_at_build);
  wall_at_build_ = std::move(state.wall_at_build);
  periodic_change_ = state.periodic_change;
  time_origin_ = state.time_origin;
  step_origin_ = state.step_origin;
  build_step_ = state.build_step >= 0 ? state.build_step : step;
  cache_smallest_radius();
  clock_dt_ = settings.dt;
  refresh_integration_factors();
  build_adjacency();
  dt_warning_.clear();
  guard_prev_ke_ = -1.0;
  is_setup_ = true;
}

KernelParams System::kernel_params(bool setup_pass) const {
  KernelParams kp;
  kp.dt = settings.dt;
  kp.update_history = !setup_pass;
  kp.lifetime = settings.lifetime;
  const bool light = settings.light_kernels;
  kp.rolling = (features_.rolling || !light) ? settings.rolling : RollingModel::None;
  kp.rolling_stiffness = settings.rolling_stiffness;
  kp.friction = features_.friction || !light;
  kp.damping = features_.damping || !light;
  kp.parallel_min = settings.parallel_min;
  return kp;
}

void System::build_adjacency() {
  // Per-particle ranges for the force sums. Pairs are listed by their first member in
  // memory order, so particle i's pairs as "i" are the contiguous range
  // [istart_[i], istart_[i+1]). Its pairs as "j" are jadj_[jstart_[i] .. jstart_[i+1]),
  // in increasing pair index; the kernels write both sides' outputs at the pair index.
  // Wall contacts by particle: wadj_[wstart_[i] .. wstart_[i+1]).
  const std::size_t n = particles.size(), np = pairs.size(), nw = wall_contacts.size();
  istart_.assign(n + 1, 0);
  jstart_.assign(n + 1, 0);
  wstart_.assign(n + 1, 0);
  for (std::size_t k = 0; k < np; ++k) {
    if (k > 0 && pairs.i[k] < pairs.i[k - 1]) throw Error("internal: pair list not ordered by first member");
    ++istart_[pairs.i[k] + 1];
    ++jstart_[pairs.j[k] + 1];
  }
  for (std::size_t k = 0; k < nw; ++k) ++wstart_[wall_contacts.i[k] + 1];
  for (std::size_t i = 0; i < n; ++i) {
    istart_[i + 1] += istart_[i];
    jstart_[i + 1] += jstart_[i];
    wstart_[i + 1] += wstart_[i];
  }
  std::vector<std::uint32_t> fill(jstart_.begin(), jstart_.end() - 1);
  jadj_.resize(np);
  release_slack(jadj_);
  for (std::size_t k = 0; k < np; ++k) jadj_[fill[pairs.j[k]]++] = static_cast<std::uint32_t>(k);
  fill.assign(wstart_.begin(), wstart_.end() - 1);
  wadj_.resize(nw);
  release_slack(wadj_);
  for (std::size_t k = 0; k < nw; ++k) wadj_[fill[wall_contacts.i[k]]++] = static_cast<std::uint32_t>(k);
}

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
}  // namespace

void System::compute_forces(bool setup_pass, bool then_kick) {
  const KernelParams kp = kernel_params(setup_pass);
  auto t0 = Clock::now();
  if (settings.kernel == KernelFlavour::Simd)
    pair_forces_simd(particles, domain, materials_, kp, pairs);
  else
    pair_forces(particles, domain, materials_, kp, pairs);
  times.pair += since(t0);
  t0 = Clock::now();
  if (!walls.empty()) {
    if (settings.kernel == KernelFlavour::Simd)
      wall_forces_simd(particles, walls, materials_, kp, wall_contacts);
    else
      wall_forces(particles, walls, materials_, kp, wall_contacts);
  }
  times.wall += since(t0);
  t0 = Clock::now();

  // Per-particle sums in a fixed order -- pairs as i (by index), pairs as j (by
  // index), walls, gravity -- the same bits for any thread count. The i-side outputs
  // stream through memory; the j-side ones are read through jadj_ (pairs of nearby
  // particles, near in memory). Open contacts carry zeros, which leave a sum unchanged.
  auto& f = particles.force;
  auto& t = particles.torque;
  const Vec3 g = settings.gravity;
  const std::int64_t n = static_cast<std::int64_t>(particles.size());
  const double *Fx = pairs.force[0].data(), *Fy = pairs.force[1].data(), *Fz = pairs.force[2].data();
  const double *Tx = pairs.torque_i[0].data(), *Ty = pairs.torque_i[1].data(), *Tz = pairs.torque_i[2].data();
  const double *Jx = pairs.torque_j[0].data(), *Jy = pairs.torque_j[1].data(), *Jz = pairs.torque_j[2].data();
  const std::size_t nj = jadj_.size();
  // Prefetch distance of the j-side reads, in index entries (15625 spheres, adaptive
  // skin, 2 threads: 8 -> 16 -> 32 -> 64 gave force sums of 0.41, 0.35, 0.30, 0.31 s per
  // 2000 steps; 1 thread the same at all four). No effect on values.
  constexpr std::size_t kPrefetch = 32;
  const double *Wfx = wall_contacts.force[0].data(), *Wfy = wall_contacts.force[1].data(),
               *Wfz = wall_contacts.force[2].data();
  const double *Wtx = wall_contacts.torque[0].data(), *Wty = wall_contacts.torque[1].data(),
               *Wtz = wall_contacts.torque[2].data();
  // Zero gravity adds m * 0 = 0 to sums that are never -0 (they start at +0): skipping
  // it gives the same bits.
  const bool gravity = g.x != 0.0 || g.y != 0.0 || g.z != 0.0;
  const std::int8_t* glue = particles.glue.data();
  const double* mass = particles.mass.data();
  // With then_kick, the second half kick of advance() follows each particle's sum:
  // v += dt/2 f/m, w += dt/2 tau / (0.4 m r^2), as in kick_and_drift.
  const double* dtfm = dtfm_.data();
  const double* dtir = dtirot_.data();
  double *vx = particles.v[0].data(), *vy = particles.v[1].data(), *vz = particles.v[2].data();
  double *wx = particles.omega[0].data(), *wy = particles.omega[1].data(), *wz = particles.omega[2].data();
#pragma omp parallel for schedule(static) if (n > settings.parallel_min)
  for (std::int64_t ii = 0; ii < n; ++ii) {
    const std::size_t i = static_cast<std::size_t>(ii);
    double fx = 0, fy = 0, fz = 0, tx = 0, ty = 0, tz = 0;
    for (std::uint32_t k = istart_[i]; k < istart_[i + 1]; ++k) {
      fx += Fx[k];
      fy += Fy[k];
      fz += Fz[k];
      tx += Tx[k];
      ty += Ty[k];
      tz += Tz[k];
    }
    for (std::uint32_t e = jstart_[i]; e < jstart_[i + 1]; ++e) {
      // The force on j is -F: x - F is x + (-F) exactly (any non-NaN F), as when -F was
      // stored.
      const std::uint32_t k = jadj_[e];
      if (e + kPrefetch < nj) {
        const std::uint32_t q = jadj_[e + kPrefetch];
        __builtin_prefetch(Fx + q), __builtin_prefetch(Fy + q), __builtin_prefetch(Fz + q);
        __builtin_prefetch(Jx + q), __builtin_prefetch(Jy + q), __builtin_prefetch(Jz + q);
      }
      fx -= Fx[k];
      fy -= Fy[k];
      fz -= Fz[k];
      tx += Jx[k];
      ty += Jy[k];
      tz += Jz[k];
    }
    for (std::uint32_t e = wstart_[i]; e < wstart_[i + 1]; ++e) {
      const std::uint32_t k = wadj_[e];
      fx += Wfx[k];
      fy += Wfy[k];
      fz += Wfz[k];
      tx += Wtx[k];
      ty += Wty[k];
      tz += Wtz[k];
    }
    if (gravity && glue[i] == kFree) {
      const double m = mass[i];
      fx += m * g.x;
      fy += m * g.y;
      fz += m * g.z;
    }
    f[0][i] = fx;
    f[1][i] = fy;
    f[2][i] = fz;
    t[0][i] = tx;
    t[1][i] = ty;
    t[2][i] = tz;
    if (then_kick) {
      vx[i] += dtfm[i] * fx;
      vy[i] += dtfm[i] * fy;
      vz[i] += dtfm[i] * fz;
      wx[i] += dtir[i] * tx;
      wy[i] += dtir[i] * ty;
      wz[i] += dtir[i] * tz;
    }
  }
  // Wall forces: minus the wall contact forces, plus the contact force on the glued
  // layer (part of the wall), summed in a fixed order.
  for (auto& w : walls) w.force = {};
  for (std::size_t k = 0; k < wall_contacts.size(); ++k) {
    if (!wall_contacts.touching[k]) continue;
    Wall& w = walls[wall_contacts.wall[k]];
    for (int a = 0; a < 3; ++a) w.force[a] -= wall_contacts.force[a][k];
  }
  for (std::size_t i = 0; i < particles.size(); ++i) {
    const int gw = particles.glue[i];
    if (gw >= 0) walls[static_cast<std::size_t>(gw)].force = walls[static_cast<std::size_t>(gw)].force + particles.f(i);
  }
  times.gather += since(t0);
}

void System::impose_glued_motion() {
  // Glued particles carry their wall's current velocity (a protocol may change it),
  // frozen ones stay at rest.
  for (std::uint32_t i : glued_) {
    const int g = particles.glue[i];
    const Vec3 vw = g >= 0 ? walls[static_cast<std::size_t>(g)].velocity : Vec3{};
    for (int a = 0; a < 3; ++a) {
      particles.v[a][i] = vw[a];
      particles.omega[a][i] = 0.0;
    }
  }
}

double System::kick_and_drift() {
  // v += dt/2 f/m, x += dt v; w += dt/2 tau / (0.4 m r^2): element-wise the same
  // operations as nve/sphere, over contiguous arrays, in one parallel region. Returns
  // the largest squared displacement since the last neighbour build (for
  // needs_rebuild). The second half kick is done in compute_forces.
  const double dt = settings.dt;
  const std::int64_t n = static_cast<std::int64_t>(particles.size());
  const double* dtfm = dtfm_.data();
  const double* dtir = dtirot_.data();
  double *vx = particles.v[0].data(), *vy = particles.v[1].data(), *vz = particles.v[2].data();
  double *xx = particles.x[0].data(), *xy = particles.x[1].data(), *xz = particles.x[2].data();
  double *wx = particles.omega[0].data(), *wy = particles.omega[1].data(), *wz = particles.omega[2].data();
  const double *fx = particles.force[0].data(), *fy = particles.force[1].data(), *fz = particles.force[2].data();
  const double *tx = particles.torque[0].data(), *ty = particles.torque[1].data(), *tz = particles.torque[2].data();
  const double *bx = x_at_build_[0].data(), *by = x_at_build_[1].data(), *bz = x_at_build_[2].data();
  double maxd2 = 0.0;
  int nonfinite = 0;  // a max drops NaN: counted apart, so a NaN position forces a build
#pragma omp parallel for simd schedule(static) reduction(max      \
                                                         : maxd2) \
    reduction(|                                                   \
              : nonfinite) if (n > settings.parallel_min)
  for (std::int64_t i = 0; i < n; ++i) {
    vx[i] += dtfm[i] * fx[i];
    vy[i] += dtfm[i] * fy[i];
    vz[i] += dtfm[i] * fz[i];
    xx[i] += dt * vx[i];
    xy[i] += dt * vy[i];
    xz[i] += dt * vz[i];
    wx[i] += dtir[i] * tx[i];
    wy[i] += dtir[i] * ty[i];
    wz[i] += dtir[i] * tz[i];
    const double dx = xx[i] - bx[i], dy = xy[i] - by[i], dz = xz[i] - bz[i];
    const double d2 = dx * dx + dy * dy + dz * dz;
    maxd2 = std::max(maxd2, d2);
    nonfinite |= !(d2 <= std::numeric_limits<double>::max());
  }
  return nonfinite ? std::numeric_limits<double>::infinity() : maxd2;
}

void System::check_stability() const {
  double no_previous = -1.0;
  guards::check_step(*this, no_previous);
}

void System::advance() {
  if (!is_setup_) setup();
  governor_.before_step(adaptive_threads() && static_cast<std::int64_t>(particles.size()) > settings.parallel_min);
  if (factors_dt_ != settings.dt) refresh_integration_factors();
  const double dt = settings.dt;
  auto t0 = Clock::now();
  guards::check_wall_speeds(*this, false);  // a servo may have changed them
  impose_glued_motion();
  // (1) first half kick and drift; (2) walls move, glued particles with them (drift)
  const double maxd2 = kick_and_drift();
  for (auto& w : walls) w.position += dt * w.velocity[w.axis];
  times.integrate += since(t0);
  // (3) neighbour lists
  t0 = Clock::now();
  if (needs_rebuild(maxd2)) {
    if (settings.skin_auto) adapt_skin(maxd2);
    rebuild();
    build_step_ = step + 1;  // the lists are of x(n+1)
  }
  times.neighbor += since(t0);
  // (4) forces at x(n+1), v(n+1/2), and (5) the second half kick, particle by
  // particle right after its sum (timed as the gather)
  compute_forces(false, true);
  if (dt != clock_dt_) {
    if (clock_dt_ > 0.0) {
      time_origin_ = time;
      step_origin_ = step;
    }
    clock_dt_ = dt;
  }
  ++step;
  time = time_origin_ + static_cast<double>(step - step_origin_) * dt;
  if (settings.guard_every > 0 && step % settings.guard_every == 0) {
    t0 = Clock::now();
    guards::check_step(*this, guard_prev_ke_);
    times.guards += since(t0);
  }
}

void System::run(std::int64_t nsteps) {
  if (!is_setup_) setup();
  for (std::int64_t s = 0; s < nsteps; ++s) advance();
}

Vec3 System::pair_branch(std::size_t k) const {
  const auto i = pairs.i[k], j = pairs.j[k];
  Vec3 d;
  for (int a = 0; a < 3; ++a) d[a] = particles.x[a][i] - (particles.x[a][j] + pairs.image[a][k] * domain.length(a));
  return d;
}

Mat3 System::contact_stress(double volume, bool include_walls) const {
  if (volume <= 0.0) {
    // Default: the box, with bounded axes measured between their walls.
    volume = 1.0;
    for (int a = 0; a < 3; ++a) {
      double lo = domain.lo[a], hi = domain.hi[a];
      for (const auto& w : walls)
        if (w.axis == a) (w.upper ? hi : lo) = w.position;
      volume *= hi - lo;
    }
  }
  Mat3 s{};
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (!pairs.touching[k]) continue;
    const Vec3 l = pair_branch(k);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) s[a][b] += l[a] * pairs.force[b][k];
  }
  for (std::size_t k = 0; include_walls && k < wall_contacts.size(); ++k) {
    if (!wall_contacts.touching[k]) continue;
    const Wall& w = walls[wall_contacts.wall[k]];
    const auto i = wall_contacts.i[k];
    double l[3] = {0, 0, 0};
    l[w.axis] = w.normal_sign() * w.distance(particles.x[static_cast<std::size_t>(w.axis)][i]);
    for (int b = 0; b < 3; ++b) s[w.axis][b] += l[w.axis] * wall_contacts.force[b][k];
  }
  for (auto& row : s)
    for (auto& v : row) v /= volume;
  return s;
}

namespace {
// The sum of f(i) over the free particles, in index order.
template <class F>
double sum_free(const Particles& p, F f) {
  double e = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.glue[i] == kFree) e += f(i);
  return e;
}
}  // namespace

double System::kinetic_energy() const {
  return sum_free(particles, [&](std::size_t i) {
    const Vec3 v = particles.vel(i);
    return 0.5 * particles.mass[i] * dot(v, v);
  });
}

double System::rotational_energy() const {
  return sum_free(particles, [&](std::size_t i) {
    const Vec3 w = particles.ang(i);
    const double I = 0.4 * particles.mass[i] * particles.radius[i] * particles.radius[i];
    return 0.5 * I * dot(w, w);
  });
}

std::size_t System::contact_count() const {
  return static_cast<std::size_t>(std::count(pairs.touching.begin(), pairs.touching.end(), 1));
}

std::size_t System::wall_contact_count() const {
  return static_cast<std::size_t>(std::count(wall_contacts.touching.begin(), wall_contacts.touching.end(), 1));
}

Vec3 System::total_momentum() const {
  Vec3 m{};
  for (std::size_t i = 0; i < particles.size(); ++i)
    if (particles.glue[i] == kFree) m = m + particles.mass[i] * particles.vel(i);
  return m;
}

namespace {
template <class V>
std::size_t cap_bytes(const V& v) {
  return v.capacity() * sizeof(typename V::value_type);
}
template <class V>
std::size_t cap_bytes3(const std::array<V, 3>& v) {
  return cap_bytes(v[0]) + cap_bytes(v[1]) + cap_bytes(v[2]);
}
}  // namespace

std::vector<System::MemoryPart> System::memory_use() const {
  const Particles& p = particles;
  const std::size_t n = p.size(), np = pairs.size(), nw = wall_contacts.size();
  std::vector<MemoryPart> out;
  out.push_back({"particles: id, type, radius, mass, glue",
                 cap_bytes(p.id) + cap_bytes(p.type) + cap_bytes(p.radius) + cap_bytes(p.mass) + cap_bytes(p.glue), n});
  out.push_back({"particles: x, v, omega, force, torque",
                 cap_bytes3(p.x) + cap_bytes3(p.v) + cap_bytes3(p.omega) + cap_bytes3(p.force) + cap_bytes3(p.torque),
                 n});
  out.push_back({"integration factors, positions at the last build",
                 cap_bytes(dtfm_) + cap_bytes(dtirot_) + cap_bytes3(x_at_build_) + cap_bytes(glued_), n});
  out.push_back(
      {"per-particle contact ranges (force sums)", cap_bytes(istart_) + cap_bytes(jstart_) + cap_bytes(wstart_), n});
  out.push_back({"neighbour search work arrays", builder_.bytes(), n});
  // The kernel keeps one such buffer per calling thread, shared by every System that
  // thread steps and sized to the largest of them: counted here as this System's.
  out.push_back({"SIMD kernel's packed particle copy",
                 settings.kernel == KernelFlavour::Simd ? n * kSimdPackedBytesPerParticle : 0, n});
  out.push_back({"pairs: i, j, periodic image, touching",
                 cap_bytes(pairs.i) + cap_bytes(pairs.j) + cap_bytes3(pairs.image) + cap_bytes(pairs.touching), np,
                 "pair"});
  out.push_back(
      {"pairs: tangential and rolling history", cap_bytes3(pairs.shear) + cap_bytes3(pairs.roll), np, "pair"});
  out.push_back({"pairs: force, torque on i and on j",
                 cap_bytes3(pairs.force) + cap_bytes3(pairs.torque_i) + cap_bytes3(pairs.torque_j), np, "pair"});
  out.push_back({"pairs: index of the pairs by second member", cap_bytes(jadj_), np, "pair"});
  out.push_back({"wall contacts",
                 cap_bytes(wall_contacts.wall) + cap_bytes(wall_contacts.i) + cap_bytes3(wall_contacts.shear) +
                     cap_bytes3(wall_contacts.roll) + cap_bytes3(wall_contacts.force) +
                     cap_bytes3(wall_contacts.torque) + cap_bytes(wall_contacts.touching) + cap_bytes(wadj_),
                 nw, "wall contact"});
  return out;
}

}  // namespace qs
