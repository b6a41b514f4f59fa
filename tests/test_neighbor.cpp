// Neighbour search tests: the Verlet pair list and the wall candidate list against
// brute force, over static configurations (random, polydisperse, boundary-placed)
// and over dynamic runs (rebuild criterion with moving particles, a changing
// periodic length and a moving wall), plus the cost of polydispersity and the
// refusal of periodic lengths too short for the cut-off.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <numbers>
#include <random>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "state/error.hpp"
#include "engine/neighbor.hpp"
#include "engine/system.hpp"
#include "scenes.hpp"
#include "test_util.hpp"

namespace {

using qs::Vec3;
using qs_test::min_image;
using qs_test::Rng;

double min_image_dsq(const qs::Particles& p, const qs::Domain& dom, std::size_t i, std::size_t j) {
  double s = 0.0;
  for (int a = 0; a < 3; ++a) {
    const double d = min_image(dom, a, p.x[a][i] - p.x[a][j]);
    s += d * d;
  }
  return s;
}

std::string fmt_g(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

using Key = std::pair<std::int64_t, std::int64_t>;
Key key(std::int64_t a, std::int64_t b) { return a < b ? Key{a, b} : Key{b, a}; }

// Collects failure messages and reports the first few (a broken list would
// otherwise print thousands of lines).
struct Failures {
  std::vector<std::string> msgs;
  std::size_t count = 0;
  void add(const std::string& m) {
    ++count;
    if (msgs.size() < 12) msgs.push_back(m);
  }
  void report(const std::string& label) const {
    if (count == 0) return;
    std::string all;
    for (const auto& m : msgs) all += "  " + m + "\n";
    ADD_FAILURE() << label << ": " << count << " failure(s), first ones:\n" << all;
  }
};

struct PairCheckSummary {
  std::size_t listed = 0, required = 0, borderline = 0;
};

// Checks a pair list against brute force over all pairs (minimum image):
//  - every pair with |d| <= r_i + r_j + skin appears exactly once, as (i,j) or (j,i);
//  - no listed pair lies beyond the cut-off, and no pair of two non-free particles
//    (glued or frozen) is listed;
//  - the listed image gives the minimum-image separation (each component within half
//    a box length), and images are zero on bounded axes.
// `rel_tol` is the relative band on d^2 around the cut-off in which either answer is
// accepted (rounding of the two ways of forming d); 0 for exactly representable
// (dyadic) configurations, where the answer is unambiguous.
PairCheckSummary check_pair_list(const qs::Particles& p, const qs::Domain& dom, double skin, const qs::PairList& pl,
                                 double rel_tol, const std::string& label) {
  Failures fail;
  PairCheckSummary sum;
  const std::size_t n = p.size();
  std::map<Key, int> seen;
  for (std::size_t k = 0; k < pl.size(); ++k) {
    const std::size_t i = pl.i[k], j = pl.j[k];
    if (i >= n || j >= n || i == j) {
      fail.add("entry " + std::to_string(k) + " has bad indices");
      continue;
    }
    ++seen[key(p.id[i], p.id[j])];
    double dsq = 0.0;
    for (int a = 0; a < 3; ++a) {
      const int im = pl.image[static_cast<std::size_t>(a)][k];
      if (im < -1 || im > 1 || (!dom.periodic[static_cast<std::size_t>(a)] && im != 0))
        fail.add("pair ids " + std::to_string(p.id[i]) + "," + std::to_string(p.id[j]) + ": image " +
                 std::to_string(im) + " on axis " + std::to_string(a));
      const double da = p.x[a][i] - (p.x[a][j] + im * dom.length(a));
      dsq += da * da;
      // The listed image must reproduce the minimum-image component up to the rounding
      // of the two ways of forming it (a few ulps of the coordinates).
      const double dm = min_image(dom, a, p.x[a][i] - p.x[a][j]);
      const double ulps =
          8.0 * std::numeric_limits<double>::epsilon() * (std::abs(p.x[a][i]) + std::abs(p.x[a][j]) + dom.length(a));
      if (std::abs(da - dm) > ulps)
        fail.add("pair ids " + std::to_string(p.id[i]) + "," + std::to_string(p.id[j]) + ": axis " + std::to_string(a) +
                 " image " + std::to_string(im) + " gives " + fmt_g(da) + ", minimum image " + fmt_g(dm));
    }
    const double cut = p.radius[i] + p.radius[j] + skin;
    if (dsq > cut * cut * (1.0 + rel_tol))
      fail.add("pair ids " + std::to_string(p.id[i]) + "," + std::to_string(p.id[j]) +
               " listed beyond the cut-off: d = " + fmt_g(std::sqrt(dsq)) + ", cut = " + fmt_g(cut));
  }
  sum.listed = pl.size();
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      const double dsq = min_image_dsq(p, dom, i, j);
      const double cut = p.radius[i] + p.radius[j] + skin;
      const double c2 = cut * cut;
      auto it = seen.find(key(p.id[i], p.id[j]));
      const int times = it == seen.end() ? 0 : it->second;
      if (!p.integrates(i) && !p.integrates(j)) {
        // Both move rigidly (glued or frozen): no contact work, not listed (docs/engine.md).
        if (times)
          fail.add("pair ids " + std::to_string(p.id[i]) + "," + std::to_string(p.id[j]) +
                   " of two non-free particles is listed");
      } else if (dsq <= c2 * (1.0 - rel_tol)) {
        ++sum.required;
        if (times != 1)
          fail.add("pair ids " + std::to_string(p.id[i]) + "," + std::to_string(p.id[j]) +
                   " (d = " + fmt_g(std::sqrt(dsq)) + ", cut = " + fmt_g(cut) + ", r = " + std::to_string(p.radius[i]) +
                   "/" + std::to_string(p.radius[j]) + ") listed " + std::to_string(times) + " times");
      } else if (dsq <= c2 * (1.0 + rel_tol)) {
        ++sum.borderline;
        if (times > 1) fail.add("borderline pair listed twice");
      }
    }
  fail.report(label);
  return sum;
}

// Radii log-uniform in [rmin, rmin * ratio], with the extremes present and ~10% ties
// at rmin (equal radii: the pair owner is chosen by id). Ids are sparse and shuffled.
// Positions: uniform in [lo, hi) on periodic axes, in [lo - 5% L, hi + 5% L] on
// bounded ones (particles outside a bounded box are legal when there are no walls).
qs::Particles random_particles(Rng& rng, const qs::Domain& dom, int n, double rmin, double ratio) {
  qs::Particles p;
  std::vector<std::int64_t> ids(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) ids[static_cast<std::size_t>(k)] = 3 + 7 * static_cast<std::int64_t>(k);
  for (int k = n - 1; k > 0; --k)
    std::swap(ids[static_cast<std::size_t>(k)], ids[static_cast<std::size_t>(rng.integer(k + 1))]);
  for (int k = 0; k < n; ++k) {
    double r = rmin * std::pow(ratio, rng.uniform());
    if (k == 0 || rng.uniform() < 0.1) r = rmin;
    if (k == 1) r = rmin * ratio;
    Vec3 x;
    for (int a = 0; a < 3; ++a) {
      const double L = dom.length(a);
      x[a] = dom.periodic[static_cast<std::size_t>(a)] ? dom.lo[a] + L * rng.uniform()
                                                       : rng.uniform(dom.lo[a] - 0.05 * L, dom.hi[a] + 0.05 * L);
      if (dom.periodic[static_cast<std::size_t>(a)] && x[a] >= dom.hi[a]) x[a] = dom.lo[a];
    }
    p.add(ids[static_cast<std::size_t>(k)], 0, r, 2500.0, x);
  }
  return p;
}

qs::Domain make_domain(std::array<double, 3> lo, std::array<double, 3> hi, std::array<bool, 3> per) {
  qs::Domain d;
  d.lo = lo;
  d.hi = hi;
  d.periodic = per;
  return d;
}

// A resting wall of material 0 on `axis` at `position`, lower (normal +e_axis) or upper.
qs::Wall plane(int axis, bool upper, double position) {
  qs::Wall w;
  w.axis = axis;
  w.upper = upper;
  w.position = position;
  return w;
}

// A System of one material holding p in dom, with the given skin and dt = 1e-7: the
// lists as the engine builds them (set-up, rebuilds).
qs::System lists_system(const qs::Domain& dom, const qs::Particles& p, double skin) {
  qs::System s;
  s.domain = dom;
  s.set_materials(qs::MaterialTable({qs::Material{"m", 2500, 1e7, 0.25}}, qs::PairCoefficients{}));
  s.particles = p;
  s.settings.skin = skin;
  s.settings.dt = 1e-7;
  return s;
}

struct BuildResult {
  qs::PairList pairs;
  qs::WallContactList walls;
  qs::NeighborStats stats;
};

BuildResult build(qs::Particles& p, const qs::Domain& dom, double skin, const std::vector<qs::Wall>& walls = {}) {
  BuildResult r;
  qs::NeighborBuilder b;
  b.build(p, dom, walls, skin, r.pairs, r.walls, r.stats);
  return r;
}

std::string per_name(std::array<bool, 3> per) {
  std::string s;
  for (int a = 0; a < 3; ++a) s += per[static_cast<std::size_t>(a)] ? 'p' : 'f';
  return s;
}

// Moves particles onto cell boundaries (exactly lo + k h as computed in double, and
// one ulp either side), onto x = lo and onto x just below hi, on periodic axes. The
// cell layout is unchanged (it depends on r_min, skin, the count and the extents of
// the bounded axes only), so `cells` from a previous build applies.
void snap_to_boundaries(Rng& rng, qs::Particles& p, const qs::Domain& dom, std::array<int, 3> cells) {
  for (std::size_t i = 0; i < p.size(); ++i)
    for (int a = 0; a < 3; ++a) {
      if (!dom.periodic[static_cast<std::size_t>(a)]) continue;
      const double u = rng.uniform();
      const double lo = dom.lo[a], hi = dom.hi[a];
      const int nc = cells[static_cast<std::size_t>(a)];
      const double h = dom.length(a) / nc;
      double x = p.x[a][i];
      if (u < 0.25) {
        x = lo + rng.integer(nc) * h;
        const int side = rng.integer(3);
        if (side == 1) x = std::nextafter(x, hi);
        if (side == 2 && x > lo) x = std::nextafter(x, lo);
      } else if (u < 0.35) {
        x = lo;
      } else if (u < 0.45) {
        x = std::nextafter(hi, lo);
      }
      p.x[a][i] = x;
    }
}

// ---------------------------------------------------------------------------------
// 1. Pair list against brute force on static configurations.

TEST(NeighborPairList, MatchesBruteForceRandomPolydisperse) {
  const std::array<std::array<bool, 3>, 4> periodicities{
      {{true, true, true}, {true, true, false}, {true, false, false}, {false, false, false}}};
  std::size_t total_required = 0;
  int configs = 0;
  for (std::uint64_t seed : {11u, 23u, 47u})
    for (double ratio : {1.0, 4.0, 10.0})
      for (const auto& per : periodicities)
        for (double skin_factor : {0.5, 3.0}) {
          Rng rng(seed * 1000 + static_cast<std::uint64_t>(ratio) * 10 + static_cast<std::uint64_t>(skin_factor * 2));
          const qs::Domain dom = make_domain({-0.2, 0.1, 0.0}, {0.8, 1.0, 0.75}, per);
          const double rmax = 0.05;
          const double rmin = rmax / ratio;
          const double skin = skin_factor * rmin;
          // Number chosen for a solid fraction of roughly 0.3-0.5 (overlaps allowed).
          const int n = ratio == 1.0 ? 500 : (ratio == 4.0 ? 900 : 1500);
          qs::Particles p = random_particles(rng, dom, n, rmin, ratio);
          const std::string label = "seed " + std::to_string(seed) + " ratio " + std::to_string(ratio) + " " +
                                    per_name(per) + " skin " + std::to_string(skin_factor) + " r_min";
          qs::Particles q = p;
          BuildResult r = build(q, dom, skin);
          const PairCheckSummary s = check_pair_list(q, dom, skin, r.pairs, 1e-12, label);
          EXPECT_GT(s.required, static_cast<std::size_t>(n / 4)) << label;  // the test has teeth
          total_required += s.required;
          ++configs;

          // Same configuration with particles snapped to cell and periodic boundaries.
          qs::Particles b = p;
          snap_to_boundaries(rng, b, dom, r.stats.cells);
          BuildResult rb = build(b, dom, skin);
          EXPECT_EQ(rb.stats.cells, r.stats.cells) << label;
          check_pair_list(b, dom, skin, rb.pairs, 1e-12, label + " (boundaries)");
          ++configs;
        }
  std::printf("[pair list] %d configurations, %zu required pairs checked against brute force\n", configs,
              total_required);
}

// Boxes barely longer than twice the largest cut-off: every cell is searched along
// those axes (the wrapped search range would otherwise cover a cell twice).
TEST(NeighborPairList, MatchesBruteForceSmallPeriodicBox) {
  for (std::uint64_t seed : {5u, 6u, 7u})
    for (double ratio : {1.0, 4.0}) {
      Rng rng(seed);
      const double rmax = 0.05, rmin = rmax / ratio, skin = 0.5 * rmin;
      const double cut_max = 2 * rmax + skin;
      for (double f : {1.0001, 1.3, 1.6, 2.2, 3.1}) {
        const double L = 2.0 * cut_max * f;
        const qs::Domain dom = make_domain({0.3, -L, 0.0}, {0.3 + L, 0.0, 1.5 * L}, {true, true, true});
        qs::Particles p = random_particles(rng, dom, 60, rmin, ratio);
        BuildResult r = build(p, dom, skin);
        check_pair_list(p, dom, skin, r.pairs, 1e-12,
                        "small box L = " + std::to_string(f) + " x 2 cut_max, ratio " + std::to_string(ratio));
      }
    }
}

// Exactly representable (dyadic) configuration: box [0, 1)^3, radii 1/64, 1/32, 1/16,
// skin 1/128, positions on a 1/1024 grid. Pairs are placed at exactly the cut-off
// (must be listed), one grid step inside (listed) and one outside (not listed), along
// axes and along 3-4-5 directions, across periodic boundaries and cell boundaries,
// with particles at x = lo and x = hi - 1/1024. No rounding is involved, so the check
// is strict.
TEST(NeighborPairList, ExactCutoffDyadic) {
  for (std::array<bool, 3> per : {std::array<bool, 3>{true, true, true}, std::array<bool, 3>{true, false, true}}) {
    const qs::Domain dom = make_domain({0, 0, 0}, {1, 1, 1}, per);
    const double g = 1.0 / 1024;
    const double skin = 8 * g;
    const std::array<int, 3> radii_units{16, 32, 64};
    Rng rng(99);
    qs::Particles p;
    std::vector<std::pair<Key, bool>> designed;  // pair, must be listed
    std::int64_t next_id = 1;
    auto wrapped = [&](int a, int u) {
      return dom.periodic[static_cast<std::size_t>(a)] ? ((u % 1024) + 1024) % 1024 : u;
    };
    for (int m = 0; m < 150; ++m) {
      const int ri = radii_units[static_cast<std::size_t>(rng.integer(3))];
      const int rj = radii_units[static_cast<std::size_t>(rng.integer(3))];
      const int c = ri + rj + 8;  // cut-off in grid units
      int xi[3];
      for (int a = 0; a < 3; ++a) {
        const int pick = rng.integer(4);
        xi[a] = pick == 0 ? 0 : (pick == 1 ? 1023 : rng.integer(1024));
        if (!per[static_cast<std::size_t>(a)]) xi[a] = 200 + rng.integer(600);
      }
      const int shift = rng.integer(3) - 1;  // -1: one step inside, 0: exact, +1: outside
      int dx[3] = {0, 0, 0};
      const int dir = rng.integer(4);
      const int sgn = rng.integer(2) ? 1 : -1;
      if (dir < 3) {
        dx[dir] = sgn * (c + shift);
      } else if (c % 5 == 0 && shift == 0) {  // (3,4,0)/5 direction, exact
        dx[0] = sgn * 3 * (c / 5);
        dx[1] = 4 * (c / 5);
      } else {
        dx[0] = sgn * (c + shift);
      }
      Vec3 a_pos, b_pos;
      for (int a = 0; a < 3; ++a) {
        a_pos[a] = wrapped(a, xi[a]) * g;
        b_pos[a] = wrapped(a, xi[a] + dx[a]) * g;
      }
      const std::int64_t ia = next_id++, ib = next_id++;
      p.add(ia, 0, ri * g, 2500, a_pos);
      p.add(ib, 0, rj * g, 2500, b_pos);
      designed.push_back({key(ia, ib), shift <= 0});
    }
    BuildResult r = build(p, dom, skin);
    const PairCheckSummary s = check_pair_list(p, dom, skin, r.pairs, 0.0, "dyadic " + per_name(per));
    std::set<Key> listed;
    for (std::size_t k = 0; k < r.pairs.size(); ++k) listed.insert(key(p.id[r.pairs.i[k]], p.id[r.pairs.j[k]]));
    int exact = 0;
    for (const auto& [kk, must] : designed) {
      EXPECT_EQ(listed.count(kk), must ? 1u : 0u) << "designed pair " << kk.first << "," << kk.second;
      exact += must;
    }
    std::printf("[dyadic %s] %zu pairs required, %d designed at or inside the exact cut-off\n", per_name(per).c_str(),
                s.required, exact);
  }
}

// Positions at x = hi (and one ulp below lo) are remapped into [lo, hi) by the wrap
// that precedes every build; then the list is complete. Also through System::setup.
TEST(NeighborPairList, PeriodicBoundaryRemap) {
  for (auto [lo, hi] : {std::pair{0.0, 1.0}, std::pair{0.1, 1.3}, std::pair{-0.35, 0.45}}) {
    const qs::Domain dom = make_domain({lo, lo, lo}, {hi, hi, hi}, {true, true, true});
    const double L = hi - lo;
    const double r = 0.02 * L, skin = 0.01 * L;
    qs::Particles p;
    // Rows of touching particles straddling the boundary on every axis.
    // (Shifted in y per x so that no two particles coincide after the wrap.)
    const std::array<double, 6> coords{hi,           lo,          std::nextafter(hi, lo), std::nextafter(lo, lo - 1.0),
                                       hi - 1.5 * r, lo + 1.5 * r};
    std::int64_t id = 1;
    for (std::size_t ix = 0; ix < coords.size(); ++ix)
      for (double cy : {hi - 2.5 * r * static_cast<double>(ix), lo + 0.5 * L + 2.5 * r * static_cast<double>(ix)})
        for (double cz : {lo + 1.2 * r, hi, lo + 0.25 * L}) p.add(id++, 0, r, 2500, {coords[ix], cy, cz});
    qs::Particles q = p;
    dom.wrap(q);
    for (std::size_t i = 0; i < q.size(); ++i)
      for (int a = 0; a < 3; ++a) {
        EXPECT_GE(q.x[a][i], lo) << "id " << q.id[i] << " axis " << a;
        EXPECT_LT(q.x[a][i], hi) << "id " << q.id[i] << " axis " << a;
      }
    BuildResult res = build(q, dom, skin);
    const PairCheckSummary s = check_pair_list(q, dom, skin, res.pairs, 1e-12, "remap lo " + std::to_string(lo));
    EXPECT_GT(s.required, 10u);

    qs::System sys = lists_system(dom, p, skin);
    // x = hi and x just below lo both wrap to lo: coincident particles, which the
    // set-up overlap guard refuses. This tests the lists only: guard off.
    sys.settings.max_overlap_fraction = 0.0;
    sys.setup();
    for (std::size_t i = 0; i < sys.particles.size(); ++i)
      for (int a = 0; a < 3; ++a) {
        EXPECT_GE(sys.particles.x[a][i], lo);
        EXPECT_LT(sys.particles.x[a][i], hi);
      }
    check_pair_list(sys.particles, sys.domain, skin, sys.pairs, 1e-12, "System remap lo " + std::to_string(lo));
  }
}

// ---------------------------------------------------------------------------------
// 2. Dynamic runs: at every step, the touching pairs (and wall contacts) are exactly
// the overlapping ones found by brute force. A pair missing from the list (rebuild
// criterion too lax) would show up as an overlapping pair not marked touching.

struct DynamicOptions {
  std::uint64_t seed = 1;
  int steps = 300;
  bool walls = false;          // z bounded by two walls (else fully periodic)
  double wall_speed = 0.0;     // m/s, the upper wall moving down
  bool change_length = false;  // x length changed every step, with jumps
  double speed = 1.0;          // m/s, particle speed
  double top_gap = 0.0;        // m, particles placed below Lz - top_gap
  double up_bias = 0.0;        // added to the random direction's z before normalising
  bool skin_auto = false;      // the adaptive skin instead of 0.25 mm
  std::size_t min_contacts = 20;  // the largest number of pair contacts at one step must exceed it
};

qs::Particles rsa_particles(Rng& rng, const qs::Domain& dom, int n, double rmin, double rmax, double zlo, double zhi,
                            double speed, double up_bias) {
  qs::Particles p;
  int placed = 0;
  for (int tries = 0; placed < n && tries < 200000; ++tries) {
    const double r = rng.uniform(rmin, rmax);
    Vec3 x{dom.lo[0] + dom.length(0) * rng.uniform(), dom.lo[1] + dom.length(1) * rng.uniform(),
           dom.periodic[2] ? dom.lo[2] + dom.length(2) * rng.uniform() : rng.uniform(zlo + r, zhi - r)};
    if (!qs_test::overlaps_none(p, dom, x, r)) continue;
    // Speed 1 m/s in a random direction: every particle then moves nearly as far as
    // the fastest one between rebuilds, which makes a too-lax rebuild criterion miss
    // pairs (a test sized on a few fast particles would rarely notice).
    Vec3 v{rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
    while (norm(v) < 0.1 || norm(v) > 1.0) v = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
    v.z += up_bias;
    v = (speed / norm(v)) * v;
    Vec3 w{rng.uniform(-500, 500), rng.uniform(-500, 500), rng.uniform(-500, 500)};
    p.add(100 + 3 * placed, 0, r, 2500, x, v, w);
    ++placed;
  }
  return p;
}

void run_dynamic(const DynamicOptions& o) {
  auto short_g = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.3g", v);
    return std::string(b);
  };
  const std::string label = "seed " + std::to_string(o.seed) + (o.walls ? " walls" : "") +
                            (o.wall_speed != 0 ? " moving at " + short_g(o.wall_speed) + " m/s" : "") +
                            (o.change_length ? " changing L" : "") + ", particles at " + short_g(o.speed) + " m/s";
  qs::System s;
  const double Lx = 0.022, Ly = 0.02, Lz = 0.024;
  s.domain.lo = {0, 0, 0};
  s.domain.hi = {Lx, Ly, Lz};
  s.domain.periodic = {true, true, !o.walls};
  s.set_materials(qs::MaterialTable({qs::Material{"soft", 2500, 1e7, 0.25}}, qs::PairCoefficients{0.7, 0.4, 0.1, 0.3}));
  s.settings.dt = 8e-6;
  s.settings.skin = 0.25e-3;
  s.settings.skin_auto = o.skin_auto;
  if (o.walls) {
    qs::Wall lower = plane(2, false, 0.0);
    lower.name = "bottom";
    qs::Wall upper = plane(2, true, Lz);
    upper.velocity = {0.1, 0.0, -o.wall_speed};  // tangential part does not move it
    upper.name = "top";
    s.walls = {lower, upper};
  }
  Rng rng(o.seed);
  s.particles = rsa_particles(rng, s.domain, 260, 0.5e-3, 2.0e-3, 0.0, Lz - o.top_gap, o.speed, o.up_bias);
  ASSERT_GT(s.particles.size(), 200u);
  s.setup();

  const std::int64_t builds0 = s.neighbor_stats.builds;
  Failures fail;
  std::size_t max_touch = 0, sum_touch = 0, wall_touch = 0;
  double L = Lx;
  double skin_lo = s.settings.skin, skin_hi = s.settings.skin;
  for (int step = 0; step < o.steps; ++step) {
    if (o.change_length) {
      // Slow compression of x, with occasional jumps (0.3 skin, 1.2 skin, and an
      // expansion of 0.6 skin) that eat or exceed the rebuild budget at once.
      double dL = -1.5e-6;
      if (step == 60) dL = -0.3 * s.settings.skin;
      if (step == 130) dL = -1.2 * s.settings.skin;
      if (step == 200) dL = +0.6 * s.settings.skin;
      L += dL;
      s.set_periodic_length(0, L);
    }
    s.advance();
    skin_lo = std::min(skin_lo, s.settings.skin);
    skin_hi = std::max(skin_hi, s.settings.skin);
    const qs::Particles& p = s.particles;
    const std::size_t n = p.size();
    std::set<Key> touching;
    for (std::size_t k = 0; k < s.pairs.size(); ++k)
      if (s.pairs.touching[k]) touching.insert(key(p.id[s.pairs.i[k]], p.id[s.pairs.j[k]]));
    std::size_t brute = 0;
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = i + 1; j < n; ++j) {
        const double dsq = min_image_dsq(p, s.domain, i, j);
        const double rs = p.radius[i] + p.radius[j];
        const bool overl = dsq < rs * rs;
        if (std::abs(dsq - rs * rs) <= 1e-12 * rs * rs) continue;  // rounding band: either answer
        const bool listed = touching.count(key(p.id[i], p.id[j])) > 0;
        brute += overl;
        if (overl != listed)
          fail.add(
              "step " + std::to_string(step) + ": pair ids " + std::to_string(p.id[i]) + "," + std::to_string(p.id[j]) +
              (overl ? " overlaps but is not touching in the list" : " is touching in the list but does not overlap"));
      }
    if (touching.size() != brute && fail.count == 0)
      fail.add("step " + std::to_string(step) + ": " + std::to_string(touching.size()) + " touching vs " +
               std::to_string(brute) + " overlapping");
    max_touch = std::max(max_touch, brute);
    sum_touch += brute;

    // Wall contacts: free particles with distance <= r touch (LIGGGHTS' wall rule).
    std::set<std::pair<int, std::int64_t>> wt;
    for (std::size_t k = 0; k < s.wall_contacts.size(); ++k)
      if (s.wall_contacts.touching[k]) wt.insert({s.wall_contacts.wall[k], p.id[s.wall_contacts.i[k]]});
    for (std::size_t w = 0; w < s.walls.size(); ++w)
      for (std::size_t i = 0; i < n; ++i) {
        const double dist = s.walls[w].distance(p.x[2][i]);
        if (std::abs(dist - p.radius[i]) <= 1e-12 * p.radius[i]) continue;
        const bool t = dist <= p.radius[i];
        wall_touch += t;
        if (t != (wt.count({static_cast<int>(w), p.id[i]}) > 0))
          fail.add("step " + std::to_string(step) + ": wall " + std::to_string(w) + " particle id " +
                   std::to_string(p.id[i]) +
                   (t ? " touches but is not listed touching" : " listed touching but apart"));
      }
  }
  fail.report(label);
  const std::int64_t rebuilds = s.neighbor_stats.builds - builds0;
  EXPECT_GE(rebuilds, 10) << label << ": the run must exercise the rebuild criterion";
  EXPECT_GT(max_touch, o.min_contacts) << label << ": the run must have contacts";
  if (o.walls) {
    EXPECT_GT(wall_touch, 50u) << label;
  }
  if (o.skin_auto) {
    const double rmin = *std::min_element(s.particles.radius.begin(), s.particles.radius.end());
    EXPECT_GE(skin_lo, qs::kAutoSkinFloor * rmin) << label;
    EXPECT_LE(skin_hi, qs::kAutoSkinCeiling * rmin) << label;
    EXPECT_LT(skin_lo, skin_hi) << label << ": the adaptive skin never changed";
  }
  std::printf("[dynamic %s] %d steps, %lld rebuilds, mean %.1f / max %zu pair contacts, %zu wall contact-steps, "
              "skin %.3g..%.3g m\n",
              label.c_str(), o.steps, static_cast<long long>(rebuilds), static_cast<double>(sum_touch) / o.steps,
              max_touch, wall_touch, skin_lo, skin_hi);
}

TEST(NeighborDynamic, TouchingPairsMatchBruteForcePeriodic) { run_dynamic({.seed = 3, .steps = 300}); }

TEST(NeighborDynamic, TouchingPairsMatchBruteForceChangingPeriodicLength) {
  run_dynamic({.seed = 4, .steps = 300, .walls = false, .wall_speed = 0.0, .change_length = true});
}

TEST(NeighborDynamic, TouchingPairsMatchBruteForceAdaptiveSkin) {
  // Slower particles (the skin then stays inside its bounds instead of at the
  // ceiling): the skin changes at every build and the lists stay exact, with a
  // changing periodic length and with a moving wall.
  // (Slow particles touch less at a time: 12 and 16 pair contacts at most.)
  run_dynamic({.seed = 9, .steps = 1500, .change_length = true, .speed = 0.1, .skin_auto = true, .min_contacts = 8});
  run_dynamic({.seed = 10, .steps = 1500, .walls = true, .wall_speed = 0.2, .speed = 0.1, .up_bias = 1.0,
               .skin_auto = true, .min_contacts = 8});
}

TEST(NeighborDynamic, TouchingPairsMatchBruteForceMovingWall) {
  // Wall and particles both fast and approaching each other (particles thrown up at
  // the descending wall): their displacements add up in the wall criterion.
  run_dynamic({.seed = 5, .steps = 300, .walls = true, .wall_speed = 1.5, .change_length = false, .up_bias = 2.0});
  run_dynamic({.seed = 6, .steps = 300, .walls = true, .wall_speed = 0.6, .change_length = true});
  // A wall faster than the particles, starting 2 mm above them: until it hits them,
  // its own displacement must trigger the rebuilds (the slow particles alone would
  // rebuild ~7x less often, and the first wall contacts would be missed).
  run_dynamic({.seed = 8,
               .steps = 350,
               .walls = true,
               .wall_speed = 1.5,
               .change_length = false,
               .speed = 0.2,
               .top_gap = 2e-3});
}

// ---------------------------------------------------------------------------------
// 3. Wall candidates: every free particle within r + skin of a wall is listed once;
// glued and frozen particles and particles farther away are not.

void check_wall_list(const qs::Particles& p, const std::vector<qs::Wall>& walls, double skin,
                     const qs::WallContactList& wl, double rel_tol, const std::string& label,
                     std::size_t* required_out = nullptr) {
  Failures fail;
  std::map<std::pair<int, std::int64_t>, int> seen;
  for (std::size_t k = 0; k < wl.size(); ++k) {
    if (wl.wall[k] >= walls.size() || wl.i[k] >= p.size()) {
      fail.add("bad wall entry");
      continue;
    }
    ++seen[{wl.wall[k], p.id[wl.i[k]]}];
  }
  std::size_t required = 0;
  for (std::size_t w = 0; w < walls.size(); ++w)
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double dist = walls[w].distance(p.x[static_cast<std::size_t>(walls[w].axis)][i]);
      const double cut = p.radius[i] + skin;
      auto it = seen.find({static_cast<int>(w), p.id[i]});
      const int times = it == seen.end() ? 0 : it->second;
      const std::string who = "wall " + std::to_string(w) + " particle id " + std::to_string(p.id[i]);
      if (!p.integrates(i)) {
        if (times) fail.add(who + " is not free but listed");
      } else if (dist <= cut - rel_tol * cut) {
        ++required;
        if (times != 1)
          fail.add(who + " at distance " + std::to_string(dist) + " (r + skin = " + std::to_string(cut) + ") listed " +
                   std::to_string(times) + " times");
      } else if (dist > cut + rel_tol * cut) {
        if (times) fail.add(who + " beyond r + skin but listed");
      } else if (times > 1) {
        fail.add(who + " listed twice");
      }
    }
  fail.report(label);
  if (required_out) *required_out = required;
}

TEST(NeighborWalls, CandidatesMatchBruteForce) {
  // Periodic x; walls on y and z (two on z, one on y, one upper y).
  const qs::Domain dom = make_domain({0, 0, 0}, {1, 1, 1}, {true, false, false});
  const std::vector<qs::Wall> walls = {plane(2, false, 0.0), plane(2, true, 0.9), plane(1, false, 0.05),
                                       plane(1, true, 1.0)};
  std::size_t total = 0;
  for (std::uint64_t seed : {1u, 2u, 3u})
    for (double ratio : {1.0, 4.0, 10.0}) {
      Rng rng(seed);
      const double rmax = 0.05, rmin = rmax / ratio;
      for (double skin : {0.5 * rmin, 2.0 * rmax}) {
        qs::Particles p;
        for (int k = 0; k < 800; ++k) {
          double r = rmin * std::pow(ratio, rng.uniform());
          Vec3 x{rng.uniform(), rng.uniform(0.05, 1.0), rng.uniform(0.0, 0.9)};
          // A third of them hug a wall: distance in [0, 1.5 (r + skin)].
          if (k % 3 == 0) {
            const qs::Wall& w = walls[static_cast<std::size_t>(rng.integer(4))];
            const double dist = rng.uniform(0.0, 1.5 * (r + skin));
            x[w.axis] = w.upper ? w.position - dist : w.position + dist;
          }
          std::int8_t glue = qs::kFree;
          if (k % 17 == 5) glue = qs::kFrozen;
          if (k % 19 == 7) glue = static_cast<std::int8_t>(rng.integer(4));
          p.add(k * 2 + 1, 0, r, 2500, x, {}, {}, glue);
        }
        BuildResult res = build(p, dom, skin, walls);
        std::size_t req = 0;
        check_wall_list(p, walls, skin, res.walls, 1e-12,
                        "seed " + std::to_string(seed) + " ratio " + std::to_string(ratio), &req);
        EXPECT_GT(req, 100u);
        total += req;
        check_pair_list(p, dom, skin, res.pairs, 1e-12, "pairs with walls, ratio " + std::to_string(ratio));
      }
    }
  std::printf("[walls] %zu required wall candidates checked\n", total);
}

TEST(NeighborWalls, ExactDistanceDyadic) {
  // Distances exactly r + skin (listed), one grid step beyond (not listed).
  const qs::Domain dom = make_domain({0, 0, 0}, {1, 1, 1}, {true, true, false});
  const double g = 1.0 / 1024, skin = 8 * g;
  const std::vector<qs::Wall> walls = {plane(2, false, 128 * g), plane(2, true, 896 * g)};
  qs::Particles p;
  std::int64_t id = 1;
  for (int ru : {16, 32, 64})
    for (int extra : {-1, 0, 1})
      for (int w = 0; w < 2; ++w) {
        const double r = ru * g;
        const double dist = (ru + 8 + extra) * g;
        const double z = w == 0 ? walls[0].position + dist : walls[1].position - dist;
        const std::int64_t this_id = id++;  // x spaced by 100 grid steps per id
        p.add(this_id, 0, r, 2500, {(100.0 * static_cast<double>(this_id)) * g, 500 * g, z});
      }
  BuildResult res = build(p, dom, skin, walls);
  std::size_t req = 0;
  check_wall_list(p, walls, skin, res.walls, 0.0, "dyadic walls", &req);
  EXPECT_EQ(req, 12u);  // 3 radii x (exact, inside) x 2 walls
  EXPECT_EQ(res.walls.size(), 12u);
}

// ---------------------------------------------------------------------------------
// 4. Cost of polydispersity: distance tests per particle for a size ratio 4 (and 10)
// random packing against the monodisperse packing at the same solid fraction.

struct CostResult {
  double candidates_per_particle, pairs_per_particle, ms;
  std::array<int, 3> cells;
};

// Radii uniform by number in [r_min, ratio r_min], or (bimodal) half r_min, half
// ratio r_min by number (the small ones then dominate the big ones' search volume).
CostResult cost_of(double ratio, int n, double phi, std::uint64_t seed, bool bimodal = false) {
  Rng rng(seed);
  const double rmin = 1e-3, skin = 0.5 * rmin;
  std::vector<double> radii(static_cast<std::size_t>(n));
  double vs = 0;
  for (std::size_t k = 0; k < radii.size(); ++k) {
    double& r = radii[k];
    r = bimodal ? (k % 2 ? ratio * rmin : rmin) : rng.uniform(rmin, ratio * rmin);
    vs += 4.0 / 3.0 * std::numbers::pi * r * r * r;
  }
  const double L = std::cbrt(vs / phi);
  const qs::Domain dom = make_domain({0, 0, 0}, {L, L, L}, {true, true, true});
  qs::Particles p;
  for (int k = 0; k < n; ++k)
    p.add(k, 0, radii[static_cast<std::size_t>(k)], 2500, {L * rng.uniform(), L * rng.uniform(), L * rng.uniform()});
  qs::NeighborBuilder b;
  qs::PairList pl;
  qs::WallContactList wl;
  qs::NeighborStats st;
  b.build(p, dom, {}, skin, pl, wl, st);  // warm-up (allocations)
  const auto t0 = std::chrono::steady_clock::now();
  b.build(p, dom, {}, skin, pl, wl, st);
  const auto t1 = std::chrono::steady_clock::now();
  return {static_cast<double>(st.candidates_checked) / n, static_cast<double>(pl.size()) / n,
          std::chrono::duration<double, std::milli>(t1 - t0).count(), st.cells};
}

TEST(NeighborCost, PolydisperseCandidatesPerParticle) {
  const int n = 8000;
  const double phi = 0.55;  // dense-ish (random centres, overlaps allowed: the search cost
                            // depends on the number density and the radii only)
  const CostResult mono = cost_of(1.0, n, phi, 1);
  const CostResult poly4 = cost_of(4.0, n, phi, 2);
  const CostResult poly10 = cost_of(10.0, n, phi, 3);
  const CostResult bi4 = cost_of(4.0, n, phi, 4, true);
  auto show = [](const char* name, const CostResult& c) {
    std::printf(
        "[cost] %-10s candidates/particle %7.1f  listed pairs/particle %6.2f  candidates/pair %5.2f  "
        "cells %dx%dx%d  build %.2f ms\n",
        name, c.candidates_per_particle, c.pairs_per_particle, c.candidates_per_particle / c.pairs_per_particle,
        c.cells[0], c.cells[1], c.cells[2], c.ms);
  };
  show("mono", mono);
  show("ratio 4", poly4);
  show("ratio 10", poly10);
  show("bimodal 4", bi4);
  auto per_particle = [&](const CostResult& c) { return c.candidates_per_particle / mono.candidates_per_particle; };
  auto per_pair = [&](const CostResult& c) {
    return (c.candidates_per_particle / c.pairs_per_particle) /
           (mono.candidates_per_particle / mono.pairs_per_particle);
  };
  std::printf(
      "[cost] relative to mono, per particle / per listed pair: ratio 4 %.2f / %.2f, bimodal 4 %.2f / %.2f, "
      "ratio 10 %.2f / %.2f (bounds 1.5 / 3.0 for ratio 4)\n",
      per_particle(poly4), per_pair(poly4), per_particle(bi4), per_pair(bi4), per_particle(poly10), per_pair(poly10));
  // Bounds (size ratio 4, same solid fraction): at most 1.5x the monodisperse distance
  // tests per particle, at most 3x per listed pair. A search sized by r_max for every
  // particle would cost ~ (2 * 8.5 / 2.5)^3 / 27 ~ 10x per particle.
  EXPECT_LT(per_particle(poly4), 1.5);
  EXPECT_LT(per_pair(poly4), 3.0);
  EXPECT_LT(per_particle(bi4), 1.5);
  EXPECT_LT(per_pair(bi4), 3.0);
}

// ---------------------------------------------------------------------------------
// 5. A periodic length too short for the cut-off is refused, naming the axis.

TEST(NeighborErrors, PeriodicLengthTooShortNamesAxis) {
  const double r = 0.01, skin = 0.005;
  const double cut_max = 2 * r + skin;  // 0.025: L must exceed 0.05
  for (int axis = 0; axis < 3; ++axis) {
    const std::string axis_name(1, "xyz"[axis]);
    for (double L : {2.0 * cut_max, 0.9 * 2.0 * cut_max, 0.3 * cut_max}) {
      std::array<double, 3> hi{1, 1, 1};
      hi[static_cast<std::size_t>(axis)] = L;
      const qs::Domain dom = make_domain({0, 0, 0}, hi, {true, true, true});
      qs::Particles p;
      p.add(1, 0, r, 2500, {0.5 * hi[0], 0.5 * hi[1], 0.5 * hi[2]});
      p.add(2, 0, 0.5 * r, 2500, {0.1 * hi[0], 0.2 * hi[1], 0.3 * hi[2]});
      qs::NeighborBuilder b;
      qs::PairList pl;
      qs::WallContactList wl;
      qs::NeighborStats st;
      EXPECT_THROW(b.build(p, dom, {}, skin, pl, wl, st), qs::Error) << "axis " << axis << " L " << L;
      try {
        b.build(p, dom, {}, skin, pl, wl, st);
      } catch (const qs::Error& e) {
        EXPECT_NE(std::string(e.what()).find("along " + axis_name), std::string::npos) << e.what();
      }
      qs::System s = lists_system(dom, p, skin);
      EXPECT_THROW(s.setup(), qs::Error);
    }
    // Just long enough: accepted.
    std::array<double, 3> hi{1, 1, 1};
    hi[static_cast<std::size_t>(axis)] = 2.0 * cut_max * (1 + 1e-9);
    const qs::Domain dom = make_domain({0, 0, 0}, hi, {true, true, true});
    qs::Particles p;
    p.add(1, 0, r, 2500, {0.5 * hi[0], 0.5 * hi[1], 0.5 * hi[2]});
    BuildResult res;
    EXPECT_NO_THROW(res = build(p, dom, skin));

    // Shrinking the length during a run: refused at the next rebuild, naming the axis.
    qs::Particles two;
    two.add(1, 0, r, 2500, {0.05, 0.05, 0.05});
    two.add(2, 0, r, 2500, {0.15, 0.15, 0.15});
    qs::System s = lists_system(make_domain({0, 0, 0}, {0.2, 0.2, 0.2}, {true, true, true}), two, skin);
    s.setup();
    s.advance();
    s.set_periodic_length(axis, 0.04);
    try {
      s.advance();
      ADD_FAILURE() << "shrinking axis " << axis_name << " below the cut-off was accepted";
    } catch (const qs::Error& e) {
      EXPECT_NE(std::string(e.what()).find("along " + axis_name), std::string::npos) << e.what();
    }
  }
}

}  // namespace

// ---------------------------------------------------------------------------------
// 6. Memory: System::memory_use counts the lists' capacity, and a list that shrinks
// (a smaller skin) gives its memory back at the next build.

TEST(NeighborMemory, PairMemoryFollowsTheListedPairs) {
  qs::System s;
  s.set_materials(qs::MaterialTable({{"grain", 2650, 5e8, 0.25}}, qs::PairCoefficients{}));
  s.settings.dt = 1e-7;
  s.settings.skin = 1e-3;  // twice the largest radius: many open pairs listed
  std::mt19937_64 rng(3);
  qs_test::Lattice l;  // 1000 spheres, the nearest neighbours touching or nearly
  l.rmin = 0.75e-3;
  l.rmax = 0.9e-3;
  l.spacing = 1.6e-3;
  l.vmax = 0.0;
  qs_test::fill_lattice(s, l, rng);
  qs_test::add_z_walls(s, 0, {}, {});
  auto pair_bytes = [&] {
    std::size_t b = 0, items = 0;
    for (const auto& part : s.memory_use())
      if (std::string(part.item) == "pair") b += part.bytes, items = part.per;
    EXPECT_EQ(items, s.pairs.size());
    return b;
  };
  s.setup();
  const std::size_t wide = s.pairs.size(), wide_bytes = pair_bytes();
  // i, j 4 B; image 3, touching 1; shear, roll, force, torque_i, torque_j 120; jadj 4:
  // 136 B per listed pair, up to a quarter more for growth (and 64 items per array).
  EXPECT_GE(wide_bytes, 136 * wide);
  EXPECT_LE(wide_bytes, 136 * wide + 136 * wide / 4 + 22 * 64 * 8);
  s.settings.skin = 2e-5;
  s.setup();  // a new build at the small skin
  const std::size_t tight = s.pairs.size(), tight_bytes = pair_bytes();
  EXPECT_LT(3 * tight, wide) << "the small skin lists far fewer pairs";
  EXPECT_GT(tight, s.particles.size()) << "the test has teeth";
  EXPECT_GE(tight_bytes, 136 * tight);
  EXPECT_LE(tight_bytes, 136 * tight + 136 * tight / 4 + 22 * 64 * 8) << "the wide list's capacity was kept";
  std::size_t total = 0;
  for (const auto& part : s.memory_use()) total += part.bytes;
  EXPECT_GE(total, tight_bytes + 149 * s.particles.size());  // the particle arrays at least
}
