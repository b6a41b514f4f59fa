#include "guards.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "state/error.hpp"
#include "system.hpp"

namespace qs::guards {

namespace {

const auto num = msg_num;

std::string pid(const System& s, std::size_t i) { return std::to_string(s.particles.id[i]); }

// The worst pair overlap as a fraction of the smaller radius (k = -1: no pair listed).
struct WorstPair {
  std::ptrdiff_t k = -1;
  double overlap = 0, fraction = -INFINITY;
};

WorstPair worst_pair(const System& s) {
  WorstPair w;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    const auto i = s.pairs.i[k], j = s.pairs.j[k];
    const double ri = s.particles.radius[i], rj = s.particles.radius[j];
    const double ov = ri + rj - norm(s.pair_branch(k));
    const double fr = ov / std::min(ri, rj);
    if (fr > w.fraction) w = {static_cast<std::ptrdiff_t>(k), ov, fr};
  }
  return w;
}

// Counts the pairs whose overlap exceeds `fraction` of the smaller radius, without a
// square root: r < r_i + r_j - f min(r_i, r_j) <=> r^2 < (r_i + r_j - f min)^2 (f < 1).
std::int64_t count_pair_overlaps(const System& s, double fraction) {
  const PairList& pl = s.pairs;
  const Particles& p = s.particles;
  const std::int64_t np = static_cast<std::int64_t>(pl.size());
  const double L[3] = {s.domain.length(0), s.domain.length(1), s.domain.length(2)};
  const double *x0 = p.x[0].data(), *x1 = p.x[1].data(), *x2 = p.x[2].data(), *rad = p.radius.data();
  const std::uint32_t *pi = pl.i.data(), *pj = pl.j.data();
  const std::int8_t *g0 = pl.image[0].data(), *g1 = pl.image[1].data(), *g2 = pl.image[2].data();
  std::int64_t bad = 0;
#pragma omp parallel for schedule(static) reduction(+ : bad) if (np > s.settings.parallel_min)
  for (std::int64_t k = 0; k < np; ++k) {
    const std::uint32_t i = pi[k], j = pj[k];
    const double dx = x0[i] - (x0[j] + g0[k] * L[0]);
    const double dy = x1[i] - (x1[j] + g1[k] * L[1]);
    const double dz = x2[i] - (x2[j] + g2[k] * L[2]);
    const double rsq = dx * dx + dy * dy + dz * dz;
    const double ri = rad[i], rj = rad[j];
    const double t = ri + rj - fraction * std::min(ri, rj);
    bad += rsq < t * t;
  }
  return bad;
}

// The worst particle-wall overlap (k = -1: none).
struct WorstWall {
  std::ptrdiff_t k = -1;
  double overlap = 0, fraction = -INFINITY;
};

WorstWall worst_wall(const System& s) {
  WorstWall w;
  const WallContactList& wc = s.wall_contacts;
  for (std::size_t k = 0; k < wc.size(); ++k) {
    const Wall& wl = s.walls[wc.wall[k]];
    const auto i = wc.i[k];
    const double r = s.particles.radius[i];
    const double ov = r - wl.distance(s.particles.x[static_cast<std::size_t>(wl.axis)][i]);
    if (ov / r > w.fraction) w = {static_cast<std::ptrdiff_t>(k), ov, ov / r};
  }
  return w;
}

std::string pair_text(const System& s, const WorstPair& w) {
  const auto i = s.pairs.i[static_cast<std::size_t>(w.k)], j = s.pairs.j[static_cast<std::size_t>(w.k)];
  return "particles " + pid(s, i) + " and " + pid(s, j) + " (radii " + num(s.particles.radius[i]) + " and " +
         num(s.particles.radius[j]) + " m) overlap by " + num(w.overlap) + " m = " + num(100 * w.fraction) +
         "% of the smaller radius, beyond max_overlap_fraction = " + num(s.settings.max_overlap_fraction);
}

std::string wall_text(const System& s, const WorstWall& w) {
  const auto k = static_cast<std::size_t>(w.k);
  const auto i = s.wall_contacts.i[k];
  return "particle " + pid(s, i) + " (radius " + num(s.particles.radius[i]) + " m) overlaps wall '" +
         s.walls[s.wall_contacts.wall[k]].name + "' by " + num(w.overlap) + " m = " + num(100 * w.fraction) +
         "% of its radius, beyond max_overlap_fraction = " + num(s.settings.max_overlap_fraction);
}

std::string at_step(const System& s) { return "instability at step " + std::to_string(s.step) + ": "; }

}  // namespace

std::string likely_cause(const System& s) {
  const Settings& st = s.settings;
  const TimeStepEstimate e = s.estimate_time_step();
  const double lim = e.limit(st.dt_fraction);
  std::string m = "dt = " + num(st.dt) + " s is " + num(100 * st.dt / e.rayleigh) + "% of the Rayleigh time " +
                  num(e.rayleigh) + " s and " + num(100 * st.dt / e.hertz) + "% of the Hertz time " + num(e.hertz) +
                  " s at " + num(e.speed) + " m/s (the largest of impact_velocity " + num(st.impact_velocity) +
                  " m/s and the current speeds)";
  if (st.dt > lim) {
    m += "; likely cause: the time step is too large for this stiffness and these speeds (the limit is dt_fraction " +
         num(st.dt_fraction) + " x min = " + num(lim) + " s)";
    m += st.allow_large_dt ? "; allow_large_dt = true let it through: reduce dt below the limit"
                           : "; reduce dt, or raise impact_velocity to the largest expected speed so that the "
                             "set-up check sizes dt for it";
  } else {
    m += ", within dt_fraction " + num(st.dt_fraction) + " x min = " + num(lim) +
         " s; likely cause: energy injected by the set-up or the boundaries (overlapping initial positions, a wall "
         "or servo driving particles too fast, an impact much faster than impact_velocity) or a material too stiff "
         "for this dt: check them, or reduce dt";
  }
  return m;
}

void check_setup_overlaps(const System& s) {
  const double f = s.settings.max_overlap_fraction;
  if (f <= 0.0) return;
  if (count_pair_overlaps(s, f) > 0) {
    const WorstPair w = worst_pair(s);
    throw Error("at set-up: " + pair_text(s, w) +
                " (near-coincident centres?); Hertz contacts stay far below this: move the particles apart");
  }
  const WorstWall ww = worst_wall(s);
  if (ww.k >= 0 && ww.fraction > f)
    throw Error("at set-up: " + wall_text(s, ww) + "; move the particle away from the wall");
}

void check_wall_speeds(const System& s, bool setup) {
  const double skin = s.skin_limit();
  const double limit = skin / (2.0 * s.settings.dt);
  for (const Wall& w : s.walls) {
    const double v = std::abs(w.velocity[w.axis]);
    if (v > limit || !std::isfinite(v)) {
      const std::string msg = "wall '" + w.name + "' moves at " + num(v) + " m/s along its normal, above the limit " +
                              "skin/(2 dt) = " + num(skin) + " m / (2 x " + num(s.settings.dt) +
                              " s) = " + num(limit) +
                              " m/s (a wall may move at most half the skin per step); reduce the wall speed (a "
                              "servo's max_strain_rate) or dt, or enlarge skin";
      if (setup) throw Error("at set-up: " + msg);
      throw InstabilityError("at step " + std::to_string(s.step + 1) + ": " + msg);
    }
  }
}

void check_step(const System& s, double& prev_ke) {
  const Particles& p = s.particles;
  const Settings& st = s.settings;
  const std::int64_t n = static_cast<std::int64_t>(p.size());
  // One pass over the particles, reading only v, omega, mass and glue: the largest free
  // speed, the free kinetic energy and mass, and a non-finite check of v and omega (t - t
  // != 0 for t = inf or NaN). That covers the forces, torques and positions too: the
  // second half kick has just added (dt/2m) f and (dt/2I) tau to v and omega (for a
  // glued particle the factor is 0, and 0 x NaN is NaN), and a position only turns
  // non-finite through a velocity that was. (The sums' rounding depends on the thread
  // count; they only feed the factor-of-energy_growth_limit test, never the trajectory.)
  const double *v0 = p.v[0].data(), *v1 = p.v[1].data(), *v2 = p.v[2].data();
  const double *w0 = p.omega[0].data(), *w1 = p.omega[1].data(), *w2 = p.omega[2].data();
  const double* mass = p.mass.data();
  const std::int8_t* glue = p.glue.data();
  double vmax2 = 0.0, ke2 = 0.0, msum = 0.0;
  int bad = 0;
#pragma omp parallel for simd schedule(static) reduction(max : vmax2) reduction(+ : ke2, msum) \
    reduction(| : bad) if (n > st.parallel_min)
  for (std::int64_t i = 0; i < n; ++i) {
    const double t = v0[i] + v1[i] + v2[i] + w0[i] + w1[i] + w2[i];
    bad |= (t - t != 0.0);
    const double fr = glue[i] == kFree ? 1.0 : 0.0;
    const double s2 = fr * (v0[i] * v0[i] + v1[i] * v1[i] + v2[i] * v2[i]);
    vmax2 = std::max(vmax2, s2);
    ke2 += mass[i] * s2;
    msum += fr * mass[i];
  }

  // (a) non-finite values: name the first particle (memory order) and the quantity.
  if (bad) {
    for (std::size_t i = 0; i < p.size(); ++i) {
      const std::pair<const char*, const std::array<std::vector<double>, 3>*> q[] = {{"position", &p.x},
                                                                                     {"velocity", &p.v},
                                                                                     {"angular velocity", &p.omega},
                                                                                     {"force", &p.force},
                                                                                     {"torque", &p.torque}};
      for (const auto& [name, arr] : q)
        for (int a = 0; a < 3; ++a)
          if (!std::isfinite((*arr)[a][i]))
            throw InstabilityError(at_step(s) + "particle " + pid(s, i) + " has a non-finite " + name + " (" +
                                   std::string(1, "xyz"[a]) + " = " + num((*arr)[a][i]) + "); " + likely_cause(s));
    }
    throw InstabilityError(at_step(s) + "a non-finite value (sum overflow) in the particle velocities; " +
                           likely_cause(s));
  }

  // (c1) a particle moving more than the skin in one step.
  const double skin = s.skin_limit();
  const double vlim = skin / st.dt;
  if (vmax2 > vlim * vlim) {
    std::size_t im = 0;
    double best = -1.0;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (p.glue[i] == kFree && dot(p.vel(i), p.vel(i)) > best) best = dot(p.vel(i), p.vel(i)), im = i;
    throw InstabilityError(at_step(s) + "particle " + pid(s, im) + " moves at " + num(std::sqrt(best)) +
                           " m/s, more than the skin per step (skin/dt = " + num(skin) + " m / " + num(st.dt) +
                           " s = " + num(vlim) + " m/s): contacts are no longer resolved; " + likely_cause(s));
  }

  // (b) overlaps beyond the bound.
  const double f = st.max_overlap_fraction;
  if (f > 0.0) {
    if (count_pair_overlaps(s, f) > 0)
      throw InstabilityError(at_step(s) + pair_text(s, worst_pair(s)) + "; " + likely_cause(s));
    const WallContactList& wc = s.wall_contacts;
    bool wall_bad = false;
    for (std::size_t k = 0; k < wc.size() && !wall_bad; ++k) {
      const Wall& wl = s.walls[wc.wall[k]];
      const auto i = wc.i[k];
      wall_bad = wl.distance(p.x[static_cast<std::size_t>(wl.axis)][i]) < (1.0 - f) * p.radius[i];
    }
    if (wall_bad) throw InstabilityError(at_step(s) + wall_text(s, worst_wall(s)) + "; " + likely_cause(s));
  }

  // (c2) kinetic energy exploding between two checks.
  const double ke = 0.5 * ke2;
  const double floor = 0.5 * msum * st.impact_velocity * st.impact_velocity;
  const double g = st.energy_growth_limit;
  if (g > 0.0 && prev_ke > 0.0 && ke > g * prev_ke && ke > floor) {
    const double before = prev_ke;
    prev_ke = ke;
    throw InstabilityError(at_step(s) + "the kinetic energy grew from " + num(before) + " J to " + num(ke) + " J (x" +
                           num(ke / before) + ") since the previous check " + std::to_string(st.guard_every) +
                           " step(s) ago, beyond energy_growth_limit = " + num(g) +
                           ", and exceeds 0.5 M impact_velocity^2 = " + num(floor) + " J; " + likely_cause(s));
  }
  prev_ke = ke;
}

}  // namespace qs::guards
