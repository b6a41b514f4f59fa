// SIMD kernels against the scalar reference: the same bits for every rolling model
// and kernel flag (R, friction, damping, update_history, history lifetime), on random
// contact lists that cover open, sticking, sliding, capped-rolling, glued, attractive
// (F_n < 0), zero-overlap, periodic-image and all-open-batch cases, plus the scalar
// tail (list sizes that are not a multiple of the SIMD width). Also times both
// kernels on one thread (a printout, not an assertion).
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "engine/neighbor.hpp"
#include "kernels/contact_model.hpp"
#include "kernels/kernels.hpp"

namespace qs {
namespace {

constexpr RollingModel kModels[] = {RollingModel::None, RollingModel::Epsd, RollingModel::Epsd2, RollingModel::Epsd3};
constexpr double kDt = 2e-9;  // s (the paper's step)

// Four materials and type pairs that include mu = 0, e = 1 and mu_r = 0.
MaterialTable test_materials() {
  std::vector<Material> mats = {{"glass", 2500, 6.3e10, 0.24},
                                {"quartz", 2650, 7e10, 0.25},
                                {"steel", 7800, 2.1e11, 0.29},
                                {"rubber", 1100, 5e7, 0.45}};
  MaterialTable mt(mats, PairCoefficients{0.8, 0.5, 0.1, 0.3});
  mt.set_pair(0, 1, {1.0, 0.3, 0.1, 0.3});  // e = 1 (beta = 0)
  mt.set_pair(1, 1, {0.6, 0.0, 0.2, 0.5});  // mu = 0
  mt.set_pair(1, 2, {0.9, 0.7, 0.0, 0.3});  // mu_r = 0
  mt.set_pair(2, 2, {0.1, 1.0, 0.3, 0.0});  // eta_r = 0
  mt.set_pair(0, 2, {1.0, 0.0, 0.0, 0.0});  // frictionless, elastic, no rolling
  mt.set_pair(3, 3, {0.3, 0.9, 0.05, 1.0});
  return mt;
}

double log_uniform(std::mt19937_64& g, double lo, double hi) {
  std::uniform_real_distribution<double> u(std::log(lo), std::log(hi));
  return std::exp(u(g));
}
Vec3 unit_vector(std::mt19937_64& g) {
  std::normal_distribution<double> n(0.0, 1.0);
  for (;;) {
    const Vec3 v{n(g), n(g), n(g)};
    const double m = norm(v);
    if (m > 1e-3) return (1.0 / m) * v;
  }
}
Vec3 normal_vector(std::mt19937_64& g, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  return {n(g), n(g), n(g)};
}
std::int8_t random_glue(std::mt19937_64& g) {
  const int c = std::uniform_int_distribution<int>(0, 99)(g);
  if (c < 5) return kFrozen;
  if (c < 10) return static_cast<std::int8_t>(c - 5);  // glued to wall 0..4
  return kFree;
}

// Spring and rolling histories around the Coulomb / rolling caps of a contact with
// overlap delta: from 1% to ~30x the cap, a few exactly zero, random directions
// (not tangent: the kernels project them).
void random_histories(std::mt19937_64& g, const PairConstants& c, double reff, double delta, Vec3& s, Vec3& M) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double d = std::max(delta, 1e-12);
  const double s_cap = std::max(c.mu, 0.05) * c.Yeff / (6.0 * c.Geff) * d;
  s = u(g) < 0.05 ? Vec3{} : log_uniform(g, 1e-2, 30.0) * s_cap * unit_vector(g);
  const double Fn = 4.0 / 3.0 * c.Yeff * std::sqrt(reff * d) * d;
  const double M_cap = Fn * reff * std::max(c.mu_r, 0.05);
  M = u(g) < 0.05 ? Vec3{} : log_uniform(g, 1e-2, 30.0) * M_cap * unit_vector(g);
}

// 0..n-1 shuffled within blocks of 512: gathers hit scattered but cache-resident
// particles (a fully random order over 2e5 particles is DRAM-bound and slows the
// test down without testing anything more).
std::vector<std::uint32_t> local_shuffle(std::size_t n, std::mt19937_64& g) {
  std::vector<std::uint32_t> perm(n);
  std::iota(perm.begin(), perm.end(), 0u);
  for (std::size_t b = 0; b < n; b += 512) std::shuffle(perm.begin() + b, perm.begin() + std::min(n, b + 512), g);
  return perm;
}

struct PairScene {
  MaterialTable mt = test_materials();
  Domain dom;
  Particles p;
  PairList pl;
};

// n contacts, each between two particles of its own, in a locally shuffled memory order.
// About 20% are open, plus an all-open block (whole SIMD batches of open pairs); about
// 10% sit across a periodic boundary (x and y periodic).
PairScene make_pair_scene(std::size_t n, std::uint64_t seed) {
  PairScene sc;
  sc.dom.lo = {0, 0, 0};
  sc.dom.hi = {0.2, 0.15, 0.1};
  sc.dom.periodic = {true, true, false};
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int nt = sc.mt.ntypes();

  struct Slot {
    std::int32_t type;
    double r;
    Vec3 x, v, w;
    std::int8_t glue;
  };
  std::vector<Slot> slot(2 * n);
  const std::vector<std::uint32_t> perm = local_shuffle(2 * n, g);
  struct Entry {
    std::uint32_t i, j;
    std::array<std::int8_t, 3> img;
    Vec3 s, M;
  };
  std::vector<Entry> entries(n);
  const std::size_t open_block = n / 2;
  for (std::size_t k = 0; k < n; ++k) {
    Slot& a = slot[perm[2 * k]];
    Slot& b = slot[perm[2 * k + 1]];
    for (Slot* s : {&a, &b}) {
      s->type = std::uniform_int_distribution<int>(0, nt - 1)(g);
      s->r = log_uniform(g, 0.5e-3, 2e-3);  // size ratio up to 4
      s->v = normal_vector(g, 0.5);
      s->w = (1.0 / s->r) * normal_vector(g, 0.3);
      s->glue = random_glue(g);
    }
    const double radsum = a.r + b.r;
    const double reff = a.r * b.r / radsum;
    const bool open = (k >= open_block && k < open_block + 2000) || u(g) < 0.2;
    double delta;
    const double c = u(g);
    if (open)
      delta = c < 0.05 ? 0.0 : -radsum * log_uniform(g, 1e-6, 0.2);
    else
      delta = c < 0.02 ? 0.0 : std::min(a.r, b.r) * log_uniform(g, 1e-9, 0.05);
    const Vec3 en = unit_vector(g);
    Vec3 xi{u(g) * sc.dom.length(0), u(g) * sc.dom.length(1), u(g) * sc.dom.length(2)};
    if (u(g) < 0.1) xi.x = u(g) * radsum;  // near the periodic boundary
    if (u(g) < 0.05) xi.y = sc.dom.hi[1] - u(g) * radsum;
    Vec3 xj = xi - (radsum - delta) * en;
    std::array<std::int8_t, 3> img{0, 0, 0};
    for (int ax = 0; ax < 2; ++ax) {  // periodic axes: store x_j in the box, remember the image
      const double L = sc.dom.length(ax);
      if (xj[ax] < sc.dom.lo[ax]) {
        xj[ax] += L;
        img[static_cast<std::size_t>(ax)] = -1;
      } else if (xj[ax] >= sc.dom.hi[ax]) {
        xj[ax] -= L;
        img[static_cast<std::size_t>(ax)] = 1;
      }
    }
    a.x = xi;
    b.x = xj;
    Entry& e = entries[k];
    e.i = perm[2 * k];
    e.j = perm[2 * k + 1];
    e.img = img;
    random_histories(g, sc.mt.constants(a.type, b.type), reff, std::max(delta, 1e-9 * a.r), e.s, e.M);
  }
  for (std::size_t q = 0; q < slot.size(); ++q) {
    const Slot& s = slot[q];
    sc.p.add(static_cast<std::int64_t>(q), s.type, s.r, sc.mt.material(s.type).density, s.x, s.v, s.w, s.glue);
  }
  for (const Entry& e : entries) {
    sc.pl.push(e.i, e.j, e.img);
    const std::size_t k = sc.pl.size() - 1;
    for (int ax = 0; ax < 3; ++ax) {
      sc.pl.shear[ax][k] = e.s[ax];
      sc.pl.roll[ax][k] = e.M[ax];
    }
  }
  return sc;
}

struct WallScene {
  MaterialTable mt = test_materials();
  Particles p;
  std::vector<Wall> walls;
  WallContactList wl;
};

// Six moving walls (every axis, both sides, several materials); each contact has its
// own particle at a controlled distance from its wall; ~20% open, a few at zero overlap.
WallScene make_wall_scene(std::size_t n, std::uint64_t seed) {
  WallScene sc;
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int nt = sc.mt.ntypes();
  const double hi[3] = {0.2, 0.15, 0.1};
  for (int ax = 0; ax < 3; ++ax)
    for (bool upper : {false, true}) {
      Wall w;
      w.axis = ax;
      w.upper = upper;
      w.position = upper ? hi[ax] : 0.0;
      w.velocity = normal_vector(g, 0.2);
      w.type = static_cast<std::int32_t>(sc.walls.size()) % nt;
      sc.walls.push_back(w);
    }
  const std::vector<std::uint32_t> perm = local_shuffle(n, g);
  struct Slot {
    std::int32_t type;
    double r;
    Vec3 x, v, w;
    std::int8_t glue;
  };
  std::vector<Slot> slot(n);
  std::vector<Vec3> s(n), M(n);
  std::vector<std::uint8_t> wall_of(n);
  for (std::size_t k = 0; k < n; ++k) {
    Slot& a = slot[perm[k]];
    const std::uint8_t wi = static_cast<std::uint8_t>(std::uniform_int_distribution<int>(0, 5)(g));
    const Wall& w = sc.walls[wi];
    a.type = std::uniform_int_distribution<int>(0, nt - 1)(g);
    a.r = log_uniform(g, 0.5e-3, 2e-3);
    a.v = normal_vector(g, 0.5);
    a.w = (1.0 / a.r) * normal_vector(g, 0.3);
    a.glue = random_glue(g);
    const bool open = (k >= n / 2 && k < n / 2 + 2000) || u(g) < 0.2;
    const double c = u(g);
    double delta;
    if (open)
      delta = -a.r * log_uniform(g, 1e-6, 0.2);
    else
      delta = c < 0.02 ? 0.0 : a.r * log_uniform(g, 1e-9, 0.05);
    const double dist = a.r - delta;
    a.x = {u(g) * hi[0], u(g) * hi[1], u(g) * hi[2]};
    a.x[w.axis] = w.upper ? w.position - dist : w.position + dist;
    wall_of[k] = wi;
    random_histories(g, sc.mt.constants(a.type, w.type), a.r, std::max(delta, 1e-9 * a.r), s[k], M[k]);
  }
  for (std::size_t q = 0; q < n; ++q) {
    const Slot& a = slot[q];
    sc.p.add(static_cast<std::int64_t>(q), a.type, a.r, sc.mt.material(a.type).density, a.x, a.v, a.w, a.glue);
  }
  for (std::size_t k = 0; k < n; ++k) {
    sc.wl.push(wall_of[k], perm[k]);
    for (int ax = 0; ax < 3; ++ax) {
      sc.wl.shear[ax][k] = s[k][ax];
      sc.wl.roll[ax][k] = M[k][ax];
    }
  }
  return sc;
}

// ---------------------------------------------------------------------------------
// Bitwise comparison
// ---------------------------------------------------------------------------------

struct Diff {
  std::size_t values = 0, mismatches = 0, signed_zeros = 0;
  std::uint64_t max_ulp = 0;
  void add(const Diff& o) {
    values += o.values;
    mismatches += o.mismatches;
    signed_zeros += o.signed_zeros;
    max_ulp = std::max(max_ulp, o.max_ulp);
  }
};

// Position of x on the line of doubles ordered by value (adjacent doubles differ by 1).
std::uint64_t ordered(double x) {
  const std::uint64_t u = std::bit_cast<std::uint64_t>(x);
  return (u >> 63) ? ~u : (u | (1ull << 63));
}

template <class A>
void compare(const std::vector<double, A>& ref, const std::vector<double, A>& got, Diff& d) {
  d.values += ref.size();
  for (std::size_t k = 0; k < ref.size(); ++k) {
    if (std::bit_cast<std::uint64_t>(ref[k]) == std::bit_cast<std::uint64_t>(got[k])) continue;
    if (ref[k] == 0.0 && got[k] == 0.0) {
      ++d.signed_zeros;
      continue;
    }
    ++d.mismatches;
    const std::uint64_t a = ordered(ref[k]), b = ordered(got[k]);
    d.max_ulp = std::max(d.max_ulp, a > b ? a - b : b - a);
  }
}
void compare(const std::array<std::vector<double>, 3>& ref, const std::array<std::vector<double>, 3>& got, Diff& d) {
  for (int a = 0; a < 3; ++a) compare(ref[a], got[a], d);
}
std::size_t touching_mismatches(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  std::size_t m = 0;
  for (std::size_t k = 0; k < a.size(); ++k) m += a[k] != b[k];
  return m;
}

Diff compare_pairs(const PairList& ref, const PairList& got, std::size_t& touch) {
  Diff d;
  compare(ref.force, got.force, d);
  compare(ref.torque_i, got.torque_i, d);
  compare(ref.torque_j, got.torque_j, d);
  compare(ref.shear, got.shear, d);
  compare(ref.roll, got.roll, d);
  touch = touching_mismatches(ref.touching, got.touching);
  return d;
}
Diff compare_walls(const WallContactList& ref, const WallContactList& got, std::size_t& touch) {
  Diff d;
  compare(ref.force, got.force, d);
  compare(ref.torque, got.torque, d);
  compare(ref.shear, got.shear, d);
  compare(ref.roll, got.roll, d);
  touch = touching_mismatches(ref.touching, got.touching);
  return d;
}

// ---------------------------------------------------------------------------------
// Coverage: which branch each contact takes (the reference's geometry and model,
// re-evaluated here only to count; it does not decide pass or fail)
// ---------------------------------------------------------------------------------

struct Coverage {
  std::size_t open = 0, sticking = 0, sliding = 0, rolling_free = 0, capped = 0, attractive = 0, glued = 0;
};

// Counts the branches of one closed contact (spring s and stored torque Mh as read).
void count_branches(Coverage& cov, const KernelParams& kp, const PairConstants& c, double reff, double meff,
                    double deltan, double vn, Vec3 vtr, Vec3 wr, Vec3 en, Vec3 s, Vec3 Mh) {
  const model::Normal nm =
      kp.damping ? model::hertz<true>(c, reff, meff, deltan, vn) : model::hertz<false>(c, reff, meff, deltan, vn);
  cov.attractive += nm.Fn < 0.0;
  if (kp.friction) {
    if (kp.update_history) {
      s = s + kp.dt * vtr;
      s = s - dot(s, en) * en;
    }
    const bool slide = nm.kt * norm(s) > c.mu * std::fabs(nm.Fn);
    (slide ? cov.sliding : cov.sticking)++;
  }
  if (kp.rolling != RollingModel::None) {
    const Vec3 wt = wr - dot(wr, en) * en;
    const double K_r = kp.rolling == RollingModel::Epsd ? 2.25 : kp.rolling_stiffness;
    const double kr =
        kp.rolling == RollingModel::Epsd2 ? nm.kt * reff * reff : K_r * nm.kn * c.mu_r * c.mu_r * reff * reff;
    const Vec3 M = Mh + (kp.dt * kr) * wt;
    (norm(M) > std::fabs(nm.Fn) * reff * c.mu_r ? cov.capped : cov.rolling_free)++;
  }
}

Coverage pair_coverage(const PairScene& sc, const KernelParams& kp) {
  Coverage cov;
  const Particles& p = sc.p;
  const PairList& pl = sc.pl;
  for (std::size_t k = 0; k < pl.size(); ++k) {
    const std::uint32_t i = pl.i[k], j = pl.j[k];
    Vec3 xj = p.pos(j);
    for (int a = 0; a < 3; ++a) xj[a] += pl.image[a][k] * sc.dom.length(a);
    const Vec3 d = p.pos(i) - xj;
    const double radsum = p.radius[i] + p.radius[j];
    if (dot(d, d) >= radsum * radsum) {
      ++cov.open;
      continue;
    }
    const double r = norm(d), deltan = radsum - r;
    const Vec3 en = (1.0 / r) * d;
    const double mi = p.mass[i], mj = p.mass[j];
    double meff = mi * mj / (mi + mj);
    if (p.glue[i] != kFree) meff = mj;
    if (p.glue[j] != kFree) meff = mi;
    cov.glued += p.glue[i] != kFree || p.glue[j] != kFree;
    const double reff = p.radius[i] * p.radius[j] / radsum;
    const Vec3 vr = p.vel(i) - p.vel(j);
    const double vn = dot(vr, en);
    const double cri = p.radius[i] - 0.5 * deltan, crj = p.radius[j] - 0.5 * deltan;
    const Vec3 wc = (1.0 / r) * (cri * p.ang(i) + crj * p.ang(j));
    const Vec3 vtr = vr - vn * en - cross(wc, d);
    const Vec3 s{pl.shear[0][k], pl.shear[1][k], pl.shear[2][k]};
    const Vec3 Mh{pl.roll[0][k], pl.roll[1][k], pl.roll[2][k]};
    count_branches(cov, kp, sc.mt.constants(p.type[i], p.type[j]), reff, meff, deltan, vn, vtr, p.ang(i) - p.ang(j), en,
                   s, Mh);
  }
  return cov;
}

Coverage wall_coverage(const WallScene& sc, const KernelParams& kp) {
  Coverage cov;
  const Particles& p = sc.p;
  const WallContactList& wl = sc.wl;
  for (std::size_t k = 0; k < wl.size(); ++k) {
    const Wall& w = sc.walls[wl.wall[k]];
    const std::uint32_t i = wl.i[k];
    const double radi = p.radius[i];
    const double dist = w.distance(p.x[static_cast<std::size_t>(w.axis)][i]);
    if (dist > radi) {
      ++cov.open;
      continue;
    }
    cov.glued += p.glue[i] != kFree;
    Vec3 d{};
    d[w.axis] = w.normal_sign() * dist;
    const Vec3 en = (1.0 / dist) * d;
    const double deltan = radi - dist;
    const Vec3 vr = p.vel(i) - w.velocity;
    const double vn = dot(vr, en);
    const Vec3 wr = ((radi - 0.5 * deltan) / dist) * p.ang(i);
    const Vec3 vtr = vr - vn * en - cross(wr, d);
    const Vec3 s{wl.shear[0][k], wl.shear[1][k], wl.shear[2][k]};
    const Vec3 Mh{wl.roll[0][k], wl.roll[1][k], wl.roll[2][k]};
    count_branches(cov, kp, sc.mt.constants(p.type[i], w.type), radi, p.mass[i], deltan, vn, vtr, wr, en, s, Mh);
  }
  return cov;
}

std::string describe(const KernelParams& kp) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%-5s fric=%d damp=%d update=%d %-8s", to_string(kp.rolling), kp.friction, kp.damping,
                kp.update_history, kp.lifetime == HistoryLifetime::Contact ? "contact" : "liggghts");
  return buf;
}

std::vector<KernelParams> all_flag_combinations() {
  std::vector<KernelParams> out;
  for (RollingModel R : kModels)
    for (bool friction : {true, false})
      for (bool damping : {true, false})
        for (bool update : {true, false})
          for (HistoryLifetime life : {HistoryLifetime::Contact, HistoryLifetime::Liggghts}) {
            KernelParams kp;
            kp.dt = kDt;
            kp.rolling = R;
            kp.rolling_stiffness = 3.7;
            kp.friction = friction;
            kp.damping = damping;
            kp.update_history = update;
            kp.lifetime = life;
            out.push_back(kp);
          }
  return out;
}

void print_line(const char* what, const KernelParams& kp, const Coverage& c, const Diff& d, std::size_t touch) {
  std::printf(
      "  %s %s open=%zu stick=%zu slide=%zu roll_free=%zu roll_capped=%zu Fn<0=%zu glued=%zu | "
      "mismatch=%zu (+-0: %zu) max_ulp=%llu touching_mismatch=%zu\n",
      what, describe(kp).c_str(), c.open, c.sticking, c.sliding, c.rolling_free, c.capped, c.attractive, c.glued,
      d.mismatches, d.signed_zeros, static_cast<unsigned long long>(d.max_ulp), touch);
}

// 100003 contacts: not a multiple of any SIMD width, so the scalar tail runs too.
constexpr std::size_t kContacts = 100003;

// The scalar reference and the SIMD kernel on copies of a scene's list, compared
// bitwise (touch: the entries whose touching flags differ).
template <class Scene>  // PairScene, DenseScene
Diff pair_kernels_diff(const Scene& sc, const KernelParams& kp, std::size_t& touch) {
  PairList ref = sc.pl, got = sc.pl;
  pair_forces(sc.p, sc.dom, sc.mt, kp, ref);
  pair_forces_simd(sc.p, sc.dom, sc.mt, kp, got);
  return compare_pairs(ref, got, touch);
}
Diff wall_kernels_diff(const WallScene& sc, const KernelParams& kp, std::size_t& touch) {
  WallContactList ref = sc.wl, got = sc.wl;
  wall_forces(sc.p, sc.walls, sc.mt, kp, ref);
  wall_forces_simd(sc.p, sc.walls, sc.mt, kp, got);
  return compare_walls(ref, got, touch);
}

void expect_bitwise(const KernelParams& kp, const Diff& d, std::size_t touch) {
  EXPECT_EQ(d.mismatches, 0u) << describe(kp) << ", max ulp " << d.max_ulp;
  EXPECT_EQ(touch, 0u) << describe(kp);
}

// Every flag combination on a scene of kContacts contacts: the same bits from both
// kernels, and a scene that reaches every branch it is meant to test (glued contacts
// counted only where expect_glued).
template <class Scene, class KernelsDiff, class CoverageOf>
void expect_bitwise_for_all_flags(const char* what, const Scene& sc, KernelsDiff kernels_diff, CoverageOf coverage_of,
                                  bool expect_glued) {
  Diff total;
  for (const KernelParams& kp : all_flag_combinations()) {
    std::size_t touch = 0;
    const Diff d = kernels_diff(sc, kp, touch);
    const Coverage cov = coverage_of(sc, kp);
    print_line(what, kp, cov, d, touch);
    expect_bitwise(kp, d, touch);
    // The scene must reach every branch it is meant to test.
    EXPECT_GT(cov.open, kContacts / 10);
    if (kp.damping) {
      EXPECT_GT(cov.attractive, 0u);
    }
    if (expect_glued) {
      EXPECT_GT(cov.glued, 0u);
    }
    if (kp.friction) {
      EXPECT_GT(cov.sliding, kContacts / 10) << describe(kp);
      EXPECT_GT(cov.sticking, kContacts / 10) << describe(kp);
    }
    if (kp.rolling != RollingModel::None) {
      EXPECT_GT(cov.capped, kContacts / 10) << describe(kp);
      EXPECT_GT(cov.rolling_free, kContacts / 20) << describe(kp);
    }
    total.add(d);
  }
  std::printf("  %ss: %zu values compared, %zu mismatches, %zu differ only in the sign of zero\n", what, total.values,
              total.mismatches, total.signed_zeros);
}

TEST(SimdKernel, PairsBitwiseIdenticalToScalar) {
  const PairScene sc = make_pair_scene(kContacts, 20240611);
  std::printf("  arch %s, width %zu, %zu pair contacts\n", simd_arch_name(), simd_width(), sc.pl.size());
  expect_bitwise_for_all_flags("pair", sc, pair_kernels_diff<PairScene>, pair_coverage, true);
}

TEST(SimdKernel, WallsBitwiseIdenticalToScalar) {
  const WallScene sc = make_wall_scene(kContacts, 777);
  expect_bitwise_for_all_flags("wall", sc, wall_kernels_diff, wall_coverage, false);
}

// Short lists (all in the scalar tail, or one batch plus a tail) and the thread count.
TEST(SimdKernel, ShortListsAndThreadCount) {
  KernelParams kp;
  kp.dt = kDt;
  for (std::size_t n : {1, 3, 7, 8, 9, 17, 33}) {
    std::size_t touch = 0;
    EXPECT_EQ(pair_kernels_diff(make_pair_scene(n, 99 + n), kp, touch).mismatches, 0u) << n;
    EXPECT_EQ(touch, 0u);
    EXPECT_EQ(wall_kernels_diff(make_wall_scene(n, 5 + n), kp, touch).mismatches, 0u) << n;
    EXPECT_EQ(touch, 0u);
  }
  const PairScene sc = make_pair_scene(20001, 4242);
  const int threads = omp_get_max_threads();
  PairList one = sc.pl, many = sc.pl;
  omp_set_num_threads(1);
  pair_forces_simd(sc.p, sc.dom, sc.mt, kp, one);
  omp_set_num_threads(std::max(threads, 3));
  pair_forces_simd(sc.p, sc.dom, sc.mt, kp, many);
  omp_set_num_threads(threads);
  std::size_t touch = 0;
  const Diff d = compare_pairs(one, many, touch);
  EXPECT_EQ(d.mismatches + d.signed_zeros, 0u);
  EXPECT_EQ(touch, 0u);
}

// ---------------------------------------------------------------------------------
// Timing (printed, not asserted): one thread, median of several runs
// ---------------------------------------------------------------------------------

// CPU time of the calling thread: with one OpenMP thread the kernels run on it, and
// unlike wall-clock time it does not count the time the thread waits for a core
// (build machines are often shared).
double thread_seconds() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

struct Timing {
  double min = 0, median = 0;  // s
};
template <class F>
Timing time_runs(F&& f, int runs) {
  std::vector<double> t;
  f();  // warm-up
  for (int r = 0; r < runs; ++r) {
    const double t0 = thread_seconds();
    f();
    t.push_back(thread_seconds() - t0);
  }
  std::sort(t.begin(), t.end());
  return {t.front(), t[t.size() / 2]};
}

void print_timing(const char* what, const char* unit, double n, Timing scalar, Timing simd) {
  std::printf("    %-38s scalar %6.2f ns/%s  simd %6.2f ns/%s  speed-up %.2fx   (min: %.2f / %.2f)\n", what,
              1e9 * scalar.median / n, unit, 1e9 * simd.median / n, unit, scalar.median / simd.median,
              1e9 * scalar.min / n, 1e9 * simd.min / n);
}

// A dense, cell-sorted packing: jittered FCC lattice of slightly overlapping,
// slightly polydisperse spheres in a periodic box, listed by the engine's
// neighbour builder (skin 0.5 r), with random velocities and spins, one set-up
// evaluation to fill the histories.
struct DenseScene {
  MaterialTable mt = test_materials();
  Domain dom;
  Particles p;
  std::vector<Wall> walls;
  PairList pl;
  WallContactList wl;
};
DenseScene make_dense_scene(int cells, std::uint64_t seed, int types) {
  DenseScene sc;
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double r = 1e-3, a = 2.0 * r * std::sqrt(2.0) * 0.999;  // FCC: nearest distance a / sqrt 2
  sc.dom.hi = {cells * a, cells * a, cells * a};
  sc.dom.periodic = {true, true, true};
  const Vec3 basis[4] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  std::int64_t id = 0;
  for (int x = 0; x < cells; ++x)
    for (int y = 0; y < cells; ++y)
      for (int z = 0; z < cells; ++z)
        for (const Vec3& b : basis) {
          const Vec3 pos{(x + b.x) * a + 0.004 * r * u(g), (y + b.y) * a + 0.004 * r * u(g),
                         (z + b.z) * a + 0.004 * r * u(g)};
          const int t = std::uniform_int_distribution<int>(0, types - 1)(g);
          sc.p.add(id++, t, r * (1.0 + 0.002 * u(g)), sc.mt.material(t).density, pos, normal_vector(g, 0.1),
                   (1.0 / r) * normal_vector(g, 0.1));
        }
  NeighborBuilder nb;
  NeighborStats stats;
  nb.build(sc.p, sc.dom, sc.walls, 0.5 * r, sc.pl, sc.wl, stats);
  for (std::size_t k = 0; k < sc.pl.size(); ++k)
    for (int ax = 0; ax < 3; ++ax) sc.pl.shear[ax][k] = 1e-7 * u(g);
  return sc;
}

// The engine's own lists on a cell-sorted packing, with one material (every batch
// takes the broadcast path for the pair constants) and with four.
TEST(SimdKernel, DensePackingBitwiseIdenticalToScalar) {
  for (int types : {1, 4}) {
    const DenseScene sc = make_dense_scene(10, 21 + types, types);
    Diff total;
    std::size_t touch_total = 0;
    for (const KernelParams& kp : all_flag_combinations()) {
      std::size_t touch = 0;
      const Diff d = pair_kernels_diff(sc, kp, touch);
      expect_bitwise(kp, d, touch);
      total.add(d);
      touch_total += touch;
    }
    std::printf(
        "  dense packing, %d material(s): %zu pairs, %zu values compared, %zu mismatches, %zu differ only in "
        "the sign of zero\n",
        types, sc.pl.size(), total.values, total.mismatches, total.signed_zeros);
  }
}

// A timing printout, not a check: disabled in ctest (benchmarks live in perf/); run it with
// qs_tests --gtest_also_run_disabled_tests --gtest_filter=SimdKernel.DISABLED_TimingOneThread
TEST(SimdKernel, DISABLED_TimingOneThread) {
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  KernelParams kp;
  kp.dt = kDt;
  kp.lifetime = HistoryLifetime::Liggghts;  // keeps the histories of the timing scenes
  constexpr int kRuns = 9;
  std::printf("  timing: 1 thread, %s (%zu doubles per batch), thread CPU time, median of %d runs\n", simd_arch_name(),
              simd_width(), kRuns);
  for (int types : {1, 4}) {
    DenseScene sc = make_dense_scene(26, 3, types);  // 70304 particles
    pair_forces(sc.p, sc.dom, sc.mt, kp, sc.pl);
    std::size_t touching = 0;
    for (auto t : sc.pl.touching) touching += t;
    const double n = static_cast<double>(sc.pl.size());
    const Timing ts = time_runs([&] { pair_forces(sc.p, sc.dom, sc.mt, kp, sc.pl); }, kRuns);
    const Timing tv = time_runs([&] { pair_forces_simd(sc.p, sc.dom, sc.mt, kp, sc.pl); }, kRuns);
    if (types == 1)
      std::printf("    dense cell-sorted packing: %zu particles, %zu listed pairs, %.0f%% touching\n", sc.p.size(),
                  sc.pl.size(), 100.0 * static_cast<double>(touching) / n);
    print_timing(types == 1 ? "pairs, dense packing, 1 material" : "pairs, dense packing, 4 materials", "pair", n, ts,
                 tv);
  }
  {
    PairScene sc = make_pair_scene(kContacts, 11);
    const double n = static_cast<double>(sc.pl.size());
    const Timing ts = time_runs([&] { pair_forces(sc.p, sc.dom, sc.mt, kp, sc.pl); }, kRuns);
    const Timing tv = time_runs([&] { pair_forces_simd(sc.p, sc.dom, sc.mt, kp, sc.pl); }, kRuns);
    print_timing("pairs, random test scene", "pair", n, ts, tv);
  }
  {
    WallScene sc = make_wall_scene(kContacts, 12);
    const double n = static_cast<double>(sc.wl.size());
    const Timing ts = time_runs([&] { wall_forces(sc.p, sc.walls, sc.mt, kp, sc.wl); }, kRuns);
    const Timing tv = time_runs([&] { wall_forces_simd(sc.p, sc.walls, sc.mt, kp, sc.wl); }, kRuns);
    print_timing("walls, random test scene", "contact", n, ts, tv);
  }
  omp_set_num_threads(threads);
}

}  // namespace
}  // namespace qs
