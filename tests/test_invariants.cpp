// Physical and numerical invariants of the engine: swap symmetry of the pair kernel,
// conservation of linear momentum, O(dt^2) energy behaviour of the velocity Verlet
// scheme for elastic frictionless Hertz contacts, and bitwise determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "engine/system.hpp"
#include "state/error.hpp"
#include "kernels/kernels.hpp"
#include "test_util.hpp"

namespace {

using qs::Vec3;
using qs_test::min_image;
using qs_test::Rng;

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
// Exact equality of values ("bitwise" except that +0 and -0 are equal: the negation
// of an unset zero history is -0).
bool exact(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

// A System in the box [lo, hi] (periodic where asked) of one material (rho 2500, E 1e7,
// nu 0.25) with the pair coefficients pc, the time step dt and the skin.
qs::System one_material_system(std::array<double, 3> lo, std::array<double, 3> hi, std::array<bool, 3> periodic,
                               qs::PairCoefficients pc, double dt, double skin) {
  qs::System s;
  s.domain.lo = lo;
  s.domain.hi = hi;
  s.domain.periodic = periodic;
  s.set_materials(qs::MaterialTable({qs::Material{"m", 2500, 1e7, 0.25}}, pc));
  s.settings.dt = dt;
  s.settings.skin = skin;
  return s;
}

// Random sequential addition of non-overlapping spheres (minimum image) with random
// velocities and spins.
void rsa_fill(Rng& rng, qs::Particles& p, const qs::Domain& dom, int n, double rmin, double rmax, double vmax,
              double wmax, Vec3 vmean = {}) {
  int placed = 0;
  for (int tries = 0; placed < n && tries < 500000; ++tries) {
    const double r = rng.uniform(rmin, rmax);
    Vec3 x;
    for (int a = 0; a < 3; ++a)
      x[a] = dom.periodic[static_cast<std::size_t>(a)] ? dom.lo[a] + dom.length(a) * rng.uniform()
                                                       : rng.uniform(dom.lo[a] + r, dom.hi[a] - r);
    if (!qs_test::overlaps_none(p, dom, x, r)) continue;
    p.add(10 + placed, 0, r, 2500, x, vmean + rng.vec(vmax), rng.vec(wmax));
    ++placed;
  }
}

// ---------------------------------------------------------------------------------
// 1. Swap symmetry of the pair kernel.
//
// Exchanging the roles of i and j flips d, n, v_r, v_t and v_tr exactly (IEEE
// subtraction is antisymmetric: a - b == -(b - a) bitwise), and every symmetric
// quantity (r^2, R*, m*, Y*, G*, v_n, the rotational part (c_i w_i + c_j w_j)/r, k_r)
// is formed with commutative single operations, so F_ji = -F_ij, s_ji = -s_ij and
// M_h,ji = -M_h,ij hold exactly (bitwise, except that +0 and -0 count as equal), and
// torque_i of one orientation equals torque_j of the other. One exception: the rolling dashpot's I_r = 1.4 I_i I_j /
// (I_i + I_j) is evaluated left to right, (1.4 I_i) I_j vs (1.4 I_j) I_i, which may differ by an ulp when I_i != I_j;
// the torques are therefore compared to 1e-14 relative (the dashpot term carries a relative error of ~1e-16) and the
// number of bitwise matches is printed. With equal particles, or a model without that dashpot (None, EPSD2), the
// torques must match bitwise too. Across a periodic boundary the image is added to the other particle in each
// orientation, which is not antisymmetric in rounding: there the bound is ~ eps L / delta (printed, ~1e-12 here). These
// are kernel-level trials (two orientations of one PairList entry): through the engine the orientation is fixed by the
// radii (larger member first), so arbitrary radii cannot be flipped by ids; SystemOrientationFlip below covers the
// engine with equal radii.

struct SwapStats {
  int evaluations = 0, touching = 0, sliding_seen = 0, torque_bitwise = 0;
  double max_torque_rel = 0, max_force_rel = 0;
};

void swap_trials(qs::RollingModel model, bool periodic, SwapStats& st, bool expect_bitwise_torque) {
  qs::MaterialTable mt({qs::Material{"glass", 2500, 1e7, 0.25}, qs::Material{"steel", 7800, 5e7, 0.3}},
                       qs::PairCoefficients{0.6, 0.5, 0.1, 0.3});
  qs::Domain dom;
  const double L = 0.012;
  dom.lo = {-0.004, 0.0, 0.001};
  dom.hi = {dom.lo[0] + L, dom.lo[1] + L, dom.lo[2] + L};
  dom.periodic = {periodic, periodic, periodic};
  Rng rng(static_cast<std::uint64_t>(model) * 10 + periodic);
  for (int trial = 0; trial < 300; ++trial) {
    const int ta = trial % 2, tb = (trial / 2) % 2;
    const double ra = rng.uniform(0.3e-3, 2.5e-3), rb = rng.uniform(0.3e-3, 2.5e-3);
    const Vec3 n = rng.unit();
    const double gap = (ra + rb) * (1.0 - rng.uniform(1e-4, 0.03));
    // Near the lower corner, so that with periodic axes b often lies across a boundary.
    Vec3 xa;
    for (int a = 0; a < 3; ++a) xa[a] = dom.lo[a] + rng.uniform(0.0, 1.5 * (ra + rb));
    Vec3 xb = xa - gap * n;
    std::array<std::int8_t, 3> img_ab{0, 0, 0}, img_ba{0, 0, 0};
    if (periodic) {
      // Put b on the other side of the box: the pair then needs an image.
      for (int a = 0; a < 3; ++a)
        if (xb[a] < dom.lo[a]) {
          xb[a] += L;
          img_ab[static_cast<std::size_t>(a)] = -1;  // x_b - L is near x_a
          img_ba[static_cast<std::size_t>(a)] = 1;
        } else if (xb[a] >= dom.hi[a]) {
          xb[a] -= L;
          img_ab[static_cast<std::size_t>(a)] = 1;
          img_ba[static_cast<std::size_t>(a)] = -1;
        }
    }
    Vec3 xb_img = xb;  // b's image next to a
    for (int a = 0; a < 3; ++a) xb_img[a] += img_ab[static_cast<std::size_t>(a)] * L;
    // Speeds over three decades: slow pairs stick for the whole series of calls,
    // fast ones reach the Coulomb and rolling limits.
    const double vs = std::pow(10.0, rng.uniform(-3.5, 0.0));
    const Vec3 va = rng.vec(vs), vb = rng.vec(vs), wa = rng.vec(1500 * vs), wb = rng.vec(1500 * vs);
    qs::Particles p1, p2;
    p1.add(1, ta, ra, mt.material(ta).density, xa, va, wa);
    p1.add(2, tb, rb, mt.material(tb).density, xb, vb, wb);
    p2.add(2, tb, rb, mt.material(tb).density, xb, vb, wb);
    p2.add(1, ta, ra, mt.material(ta).density, xa, va, wa);
    qs::PairList l1, l2;
    l1.push(0, 1, img_ab);  // i = a, j = b
    l2.push(0, 1, img_ba);  // i = b, j = a
    qs::KernelParams kp;
    kp.dt = rng.uniform(2e-6, 2e-5);
    kp.rolling = model;
    kp.rolling_stiffness = 2.25;
    const double delta = ra + rb - gap;
    bool slid = false;
    for (int call = 0; call < 40; ++call) {
      kp.update_history = call != 0;  // the first one like a set-up evaluation
      qs::pair_forces(p1, dom, mt, kp, l1);
      qs::pair_forces(p2, dom, mt, kp, l2);
      ++st.evaluations;
      ASSERT_TRUE(l1.touching[0]) << "trial " << trial;  // positions are fixed, overlapping
      ASSERT_TRUE(l2.touching[0]) << "trial " << trial;
      ++st.touching;
      const Vec3 f1{l1.force[0][0], l1.force[1][0], l1.force[2][0]};
      const Vec3 f2{l2.force[0][0], l2.force[1][0], l2.force[2][0]};
      const Vec3 ti1{l1.torque_i[0][0], l1.torque_i[1][0], l1.torque_i[2][0]};
      const Vec3 tj1{l1.torque_j[0][0], l1.torque_j[1][0], l1.torque_j[2][0]};
      const Vec3 ti2{l2.torque_i[0][0], l2.torque_i[1][0], l2.torque_i[2][0]};
      const Vec3 tj2{l2.torque_j[0][0], l2.torque_j[1][0], l2.torque_j[2][0]};
      const double tscale = norm(ti1) + norm(tj1);
      bool torque_bits = true;
      for (int a = 0; a < 3; ++a) {
        if (!periodic) {
          EXPECT_TRUE(exact(f2[a], -f1[a]))
              << "trial " << trial << " call " << call << " axis " << a << ": " << f1[a] << " vs " << f2[a];
          EXPECT_TRUE(exact(l2.shear[a][0], -l1.shear[a][0])) << "trial " << trial << " shear";
          EXPECT_TRUE(exact(l2.roll[a][0], -l1.roll[a][0])) << "trial " << trial << " rolling history";
        }
        torque_bits = torque_bits && exact(ti2[a], tj1[a]) && exact(tj2[a], ti1[a]);
      }
      const double frel = norm(f1 + f2) / norm(f1);
      const double trel = std::max(norm(ti2 - tj1), norm(tj2 - ti1)) / tscale;
      st.max_force_rel = std::max(st.max_force_rel, frel);
      st.max_torque_rel = std::max(st.max_torque_rel, trel);
      st.torque_bitwise += torque_bits;
      if (periodic) {
        // The image is formed on the other particle in each orientation:
        // x_a - (x_b + i L) vs x_b - (x_a - i L) differ by a few ulps of L, which
        // changes the overlap by ~ eps L: a relative force change of ~ eps L / delta.
        const double bound = 64.0 * std::numeric_limits<double>::epsilon() * L / delta;
        EXPECT_LE(frel, bound) << "trial " << trial;
        EXPECT_LE(trel, bound) << "trial " << trial;
      } else {
        EXPECT_LE(trel, 1e-14) << "trial " << trial << " call " << call;
        if (expect_bitwise_torque) {
          EXPECT_TRUE(torque_bits) << "trial " << trial << " call " << call;
        }
      }
      // Sliding: the tangential force is at the Coulomb limit mu |F_n| (mu = 0.5).
      const Vec3 nrm = (1.0 / gap) * (xa - xb_img);
      const double fn = dot(f1, nrm);
      const double ft = norm(f1 - fn * nrm);
      slid = slid || std::abs(ft - 0.5 * std::abs(fn)) <= 1e-6 * std::abs(fn);
    }
    st.sliding_seen += slid;
  }
}

TEST(InvariantSwap, PairKernelAntisymmetric) {
  for (auto model :
       {qs::RollingModel::Epsd3, qs::RollingModel::Epsd, qs::RollingModel::Epsd2, qs::RollingModel::None}) {
    const bool bitwise_torque = model == qs::RollingModel::None || model == qs::RollingModel::Epsd2;
    SwapStats st;
    swap_trials(model, false, st, bitwise_torque);
    EXPECT_GT(st.sliding_seen, 30) << "trials must reach the Coulomb limit";
    EXPECT_LT(st.sliding_seen, 290) << "and some must stick";
    std::printf(
        "[swap %s] %d evaluations (%d of 300 pairs reached sliding): forces and histories bitwise "
        "antisymmetric; torques bitwise in %d (%.1f%%), max relative torque difference %.2e\n",
        qs::to_string(model), st.touching, st.sliding_seen, st.torque_bitwise, 100.0 * st.torque_bitwise / st.touching,
        st.max_torque_rel);
    SwapStats sp;
    swap_trials(model, true, sp, false);
    std::printf("[swap %s, periodic image] max relative force difference %.2e, torque %.2e\n", qs::to_string(model),
                sp.max_force_rel, sp.max_torque_rel);
  }
}

// The same through the engine: two equal spheres (equal radius and material, so the
// orientation of the pair is set by the ids), colliding obliquely with spins,
// friction and EPSD3 rolling. System A holds (a id 1, b id 2), system B (b id 1,
// a id 2): the pair is (a, b) in A and (b, a) in B. Every state must then agree
// bitwise at every step (equal masses and radii make even I_r symmetric), and the
// pair force in B is bitwise minus the one in A.
TEST(InvariantSwap, SystemOrientationFlip) {
  auto make = [](bool flip) {
    qs::System s = one_material_system({-0.01, -0.01, -0.01}, {0.01, 0.01, 0.01}, {false, false, false},
                                       {0.5, 0.4, 0.15, 0.3}, 5e-6, 0.4e-3);
    const double r = 1e-3;
    const Vec3 xa{-1.1e-3, 0.3e-3, -0.2e-3}, xb{1.05e-3, -0.35e-3, 0.25e-3};
    const Vec3 va{0.6, -0.1, 0.2}, vb{-0.5, 0.15, -0.1};
    const Vec3 wa{300, -800, 1200}, wb{-900, 400, 100};
    if (!flip) {
      s.particles.add(1, 0, r, 2500, xa, va, wa);
      s.particles.add(2, 0, r, 2500, xb, vb, wb);
    } else {
      s.particles.add(1, 0, r, 2500, xb, vb, wb);
      s.particles.add(2, 0, r, 2500, xa, va, wa);
    }
    s.setup();
    return s;
  };
  qs::System A = make(false), B = make(true);
  const std::int64_t a_in_A = 1, a_in_B = 2, b_in_A = 2, b_in_B = 1;
  int touching_steps = 0;
  for (int step = 0; step < 400; ++step) {
    A.advance();
    B.advance();
    const auto ia = A.particles.index_of_ids(), ib = B.particles.index_of_ids();
    auto cmp = [&](std::int64_t idA, std::int64_t idB, const char* who) {
      const auto i = static_cast<std::size_t>(ia[static_cast<std::size_t>(idA)]);
      const auto j = static_cast<std::size_t>(ib[static_cast<std::size_t>(idB)]);
      for (int c = 0; c < 3; ++c) {
        ASSERT_TRUE(same_bits(A.particles.x[c][i], B.particles.x[c][j])) << who << " x step " << step;
        ASSERT_TRUE(same_bits(A.particles.v[c][i], B.particles.v[c][j])) << who << " v step " << step;
        ASSERT_TRUE(same_bits(A.particles.omega[c][i], B.particles.omega[c][j])) << who << " w step " << step;
        ASSERT_TRUE(same_bits(A.particles.force[c][i], B.particles.force[c][j])) << who << " f step " << step;
        ASSERT_TRUE(same_bits(A.particles.torque[c][i], B.particles.torque[c][j])) << who << " tau step " << step;
      }
    };
    cmp(a_in_A, a_in_B, "a");
    cmp(b_in_A, b_in_B, "b");
    ASSERT_EQ(A.pairs.size(), B.pairs.size());
    if (A.pairs.size() == 0) continue;  // apart beyond the cut-off after a rebuild
    ASSERT_EQ(A.pairs.size(), 1u);
    // Orientation really is flipped: i of A's pair is a, i of B's pair is b.
    ASSERT_EQ(A.particles.id[A.pairs.i[0]], a_in_A);
    ASSERT_EQ(B.particles.id[B.pairs.i[0]], b_in_B);
    for (int c = 0; c < 3; ++c) {
      ASSERT_TRUE(exact(B.pairs.force[c][0], -A.pairs.force[c][0])) << "step " << step;
      ASSERT_TRUE(exact(B.pairs.torque_i[c][0], A.pairs.torque_j[c][0])) << "step " << step;
      ASSERT_TRUE(exact(B.pairs.torque_j[c][0], A.pairs.torque_i[c][0])) << "step " << step;
    }
    touching_steps += A.pairs.touching[0];
  }
  EXPECT_GT(touching_steps, 20);
  std::printf("[swap system] 400 steps, %d in contact: bitwise identical states and antisymmetric pair force\n",
              touching_steps);
}

// ---------------------------------------------------------------------------------
// 2. Linear momentum in a fully periodic box with many collisions (friction and
// EPSD3 rolling on, no walls, no gravity). Pair forces are applied as +F on i and -F
// on j, so the sum of forces vanishes up to the rounding of the per-particle sums
// and of v += (dt / 2m) f; the total momentum must stay at its initial value within
// 1e-12 of sum |m v| (the rounding accumulated over 2000 steps is ~1e-15).

TEST(InvariantMomentum, ConservedInPeriodicBox) {
  qs::System s =
      one_material_system({0, 0, 0}, {0.016, 0.016, 0.016}, {true, true, true}, {0.5, 0.5, 0.1, 0.3}, 1e-5, 0.3e-3);
  s.settings.rolling = qs::RollingModel::Epsd3;
  Rng rng(2024);
  rsa_fill(rng, s.particles, s.domain, 400, 0.6e-3, 1.2e-3, 1.0, 1000.0, Vec3{0.3, -0.2, 0.1});
  ASSERT_GT(s.particles.size(), 350u);
  s.setup();
  const Vec3 p0 = s.total_momentum();
  double scale = 0;
  for (std::size_t i = 0; i < s.particles.size(); ++i) scale += s.particles.mass[i] * norm(s.particles.vel(i));
  const double ke0 = s.kinetic_energy();
  double max_dev = 0;
  std::size_t contact_steps = 0;
  for (int step = 0; step < 2000; ++step) {
    s.advance();
    const Vec3 p = s.total_momentum();
    max_dev = std::max(max_dev, norm(p - p0) / scale);
    contact_steps += s.contact_count();
  }
  const double bound = 1e-12;
  std::printf(
      "[momentum] %zu particles, 2000 steps, %zu contact-steps, kinetic energy %.3g -> %.3g J; "
      "max |P - P0| / sum|m v| = %.2e (bound %.0e)\n",
      s.particles.size(), contact_steps, ke0, s.kinetic_energy(), max_dev, bound);
  EXPECT_LT(max_dev, bound);
  EXPECT_GT(contact_steps, 20000u);          // many collisions
  EXPECT_LT(s.kinetic_energy(), 0.8 * ke0);  // and dissipative ones
}

// ---------------------------------------------------------------------------------
// 3. Energy with e = 1, mu = 0, no rolling resistance: the contact is a pure Hertz
// spring, F = k_n delta with k_n = 4/3 Y* sqrt(R* delta), whose energy is
// U = 8/15 Y* sqrt(R*) delta^(5/2). Velocity Verlet conserves E = K + K_rot + U up
// to an O(dt^2) error, so the largest |E - E0| over the run falls by ~4 per halving
// of dt.

double total_energy(const qs::System& s) {
  const qs::Particles& p = s.particles;
  double u = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i + 1; j < p.size(); ++j) {
      double dsq = 0;
      for (int a = 0; a < 3; ++a) {
        const double d = min_image(s.domain, a, p.x[a][i] - p.x[a][j]);
        dsq += d * d;
      }
      const double rs = p.radius[i] + p.radius[j];
      if (dsq >= rs * rs) continue;
      const double delta = rs - std::sqrt(dsq);
      const double reff = p.radius[i] * p.radius[j] / rs;
      const double Y = s.materials().constants(p.type[i], p.type[j]).Yeff;
      u += 8.0 / 15.0 * Y * std::sqrt(reff) * std::pow(delta, 2.5);
    }
  return s.kinetic_energy() + s.rotational_energy() + u;
}

struct EnergyRun {
  double max_err = 0, e0 = 0, final_err = 0;
  int contact_steps = 0, collisions = 0;
};

EnergyRun energy_run(double dt, double t_end) {
  qs::System s = one_material_system({-0.05, -0.05, -0.05}, {0.05, 0.05, 0.05}, {false, false, false},
                                     {1.0, 0.0, 0.0, 0.0}, dt, 0.4e-3);
  s.settings.rolling = qs::RollingModel::None;
  // Twelve spheres (radii 0.8-1.2 mm) on a shell of radius ~6 mm, converging on the
  // centre at ~0.5 m/s: several (multi-body) collisions around t = 10 ms, then they
  // fly apart. Spins are carried along (no torques act).
  Rng rng(7);
  int placed = 0;
  while (placed < 12) {
    const double r = rng.uniform(0.8e-3, 1.2e-3);
    const Vec3 dir = rng.unit();
    const Vec3 x = rng.uniform(5e-3, 7e-3) * dir;
    bool ok = true;
    for (std::size_t j = 0; j < s.particles.size() && ok; ++j)
      ok = norm(x - s.particles.pos(j)) > r + s.particles.radius[j] + 0.5e-3;
    if (!ok) continue;
    const Vec3 v = -rng.uniform(0.4, 0.6) * dir + rng.vec(0.05);
    s.particles.add(placed + 1, 0, r, 2500, x, v, rng.vec(200));
    ++placed;
  }
  s.setup();
  EnergyRun out;
  out.e0 = total_energy(s);
  const int steps = static_cast<int>(std::lround(t_end / dt));
  std::size_t prev = 0;
  for (int k = 0; k < steps; ++k) {
    s.advance();
    const double e = total_energy(s);
    out.max_err = std::max(out.max_err, std::abs(e - out.e0));
    const std::size_t c = s.contact_count();
    out.contact_steps += c > 0;
    if (c > prev) out.collisions += static_cast<int>(c - prev);
    prev = c;
  }
  out.final_err = std::abs(total_energy(s) - out.e0);
  EXPECT_EQ(s.contact_count(), 0u) << "dt " << dt << ": all collisions must end within the run";
  return out;
}

// Contacts last ~3e-4 s. The coarsest step of the table (1.2e-5 s, ~25 steps per
// contact) is still pre-asymptotic (order ~1.8); the order is asserted on
// dt = 1.5e-6, 7.5e-7, 3.75e-7 s (~200-800 steps per contact).
TEST(InvariantEnergy, ElasticFrictionlessSecondOrder) {
  const double t_end = 0.03;
  std::vector<EnergyRun> runs;
  std::vector<double> dts;
  for (int k = 0; k < 6; ++k) {
    dts.push_back(1.2e-5 / (1 << k));
    runs.push_back(energy_run(dts.back(), t_end));
  }
  std::printf("[energy] E0 = %.4e J, 12 spheres, %d contact onsets, %d of %d steps with contacts at dt = %.2e\n",
              runs[0].e0, runs[0].collisions, runs[0].contact_steps, static_cast<int>(std::lround(t_end / dts[0])),
              dts[0]);
  for (std::size_t k = 0; k < runs.size(); ++k) {
    std::printf("[energy] dt %.3e s: %d onsets, max |E - E0| / E0 = %.3e, final %.3e", dts[k], runs[k].collisions,
                runs[k].max_err / runs[k].e0, runs[k].final_err / runs[k].e0);
    if (k)
      std::printf(", ratio to previous %.2f, order %.3f", runs[k - 1].max_err / runs[k].max_err,
                  std::log2(runs[k - 1].max_err / runs[k].max_err));
    std::printf("\n");
  }
  const EnergyRun &r1 = runs[3], &r2 = runs[4], &r4 = runs[5];
  const double o12 = std::log2(r1.max_err / r2.max_err), o24 = std::log2(r2.max_err / r4.max_err);
  std::printf("[energy] asserted: dt %.2e, dt/2, dt/4: ratios %.2f, %.2f; observed order %.3f, %.3f (bounds 1.7-2.3)\n",
              dts[3], r1.max_err / r2.max_err, r2.max_err / r4.max_err, o12, o24);
  for (const auto& r : runs) EXPECT_EQ(r.e0, runs[0].e0);
  // The same collisions at the asserted steps (the coarsest ones may see one fewer
  // onset, e.g. a grazing contact).
  EXPECT_EQ(r1.collisions, r4.collisions);
  EXPECT_EQ(r2.collisions, r4.collisions);
  EXPECT_GE(r4.collisions, 8);
  EXPECT_LT(runs[0].max_err, 0.01 * runs[0].e0);
  EXPECT_GT(r4.max_err, 1e6 * std::numeric_limits<double>::epsilon() * r4.e0);  // far above round-off
  EXPECT_GE(o12, 1.7);
  EXPECT_LE(o12, 2.3);
  EXPECT_GE(o24, 1.7);
  EXPECT_LE(o24, 2.3);
}

// ---------------------------------------------------------------------------------
// 4. Determinism: the same scene run twice gives bitwise identical states. The scene
// exercises everything with an order: rebuilds (particles permuted), history carried
// by id, walls (one moving), a periodic length changed during the run.

qs::System determinism_scene() {
  qs::System s =
      one_material_system({0, 0, 0}, {0.014, 0.014, 0.02}, {true, true, false}, {0.5, 0.5, 0.1, 0.3}, 1e-5, 0.3e-3);
  s.settings.gravity = {0, 0, -9.81};
  qs::Wall lo, hi;
  lo.axis = hi.axis = 2;
  lo.position = 0.0;
  hi.upper = true;
  hi.position = 0.02;
  hi.velocity = {0.05, 0, -0.3};
  lo.name = "bottom";
  hi.name = "top";
  s.walls = {lo, hi};
  Rng rng(31);
  rsa_fill(rng, s.particles, s.domain, 250, 0.6e-3, 1.2e-3, 0.8, 800.0);
  return s;
}

TEST(InvariantDeterminism, SameSceneTwiceBitwise) {
  qs::System a = determinism_scene(), b = determinism_scene();
  a.setup();
  b.setup();
  const int steps = 1500;
  for (int k = 0; k < steps; ++k) {
    if (k % 100 == 50) {
      a.set_periodic_length(0, a.domain.length(0) * (1 - 2e-3));
      b.set_periodic_length(0, b.domain.length(0) * (1 - 2e-3));
    }
    a.advance();
    b.advance();
  }
  ASSERT_EQ(a.particles.size(), b.particles.size());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < a.particles.size(); ++i) {
    ASSERT_EQ(a.particles.id[i], b.particles.id[i]) << "memory order differs at " << i;
    for (int c = 0; c < 3; ++c) {
      differing += !same_bits(a.particles.x[c][i], b.particles.x[c][i]);
      differing += !same_bits(a.particles.v[c][i], b.particles.v[c][i]);
      differing += !same_bits(a.particles.omega[c][i], b.particles.omega[c][i]);
    }
  }
  EXPECT_EQ(differing, 0u);
  for (std::size_t w = 0; w < a.walls.size(); ++w)
    for (int c = 0; c < 3; ++c) EXPECT_TRUE(same_bits(a.walls[w].force[c], b.walls[w].force[c]));
  EXPECT_GT(a.neighbor_stats.builds, 10);
  EXPECT_GT(a.contact_count(), 10u);
  std::printf("[determinism] %d steps, %lld builds, %zu contacts, %zu wall contacts at the end: bitwise identical\n",
              steps, static_cast<long long>(a.neighbor_stats.builds), a.contact_count(), a.wall_contact_count());
}

// System guards its derived state: friction and rolling resistance switched on after
// set-up, without another setup(), reach the light kernels at once. The run must equal
// one that forces the full kernels throughout (they give the same bits when a part is
// used), and differ from one that keeps the frictionless coefficients.
TEST(InvariantGuards, CoefficientsChangedAfterSetupReachTheLightKernels) {
  auto frictionless = [] {
    qs::System s = determinism_scene();
    s.set_pair_coefficients(0, 0, qs::PairCoefficients{0.5, 0.0, 0.0, 0.0});
    return s;
  };
  qs::System light = frictionless(), full = frictionless(), unchanged = frictionless();
  full.settings.light_kernels = false;
  for (qs::System* s : {&light, &full, &unchanged}) s->setup();
  light.set_pair_coefficients(0, 0, qs::PairCoefficients{0.5, 0.5, 0.1, 0.3});
  full.set_pair_coefficients(0, 0, qs::PairCoefficients{0.5, 0.5, 0.1, 0.3});
  for (int k = 0; k < 600; ++k)
    for (qs::System* s : {&light, &full, &unchanged}) s->advance();
  std::size_t differ_full = 0, differ_unchanged = 0;
  for (std::size_t i = 0; i < light.particles.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      differ_full += !same_bits(light.particles.omega[c][i], full.particles.omega[c][i]);
      differ_unchanged += !same_bits(light.particles.omega[c][i], unchanged.particles.omega[c][i]);
    }
  EXPECT_EQ(differ_full, 0u);
  EXPECT_GT(differ_unchanged, 0u);
  EXPECT_GT(light.contact_count(), 0u);
}
// A run gone non-finite with the guards off stops at the next step's neighbour build
// with an InstabilityError naming a particle: a NaN displacement forces the build, and
// the build refuses to cast NaN to a cell index (undefined behaviour, flagged by UBSan
// before; the run went on with NaN in the kernels).
TEST(InvariantGuards, NonFinitePositionStopsAtTheNeighbourBuild) {
  qs::System s = determinism_scene();
  s.settings.guard_every = 0;
  s.setup();
  s.particles.v[2][3] = std::numeric_limits<double>::quiet_NaN();
  try {
    s.advance();
    ADD_FAILURE() << "a step with a NaN velocity ran on";
  } catch (const qs::InstabilityError& e) {
    EXPECT_NE(std::string(e.what()).find("non-finite position of particle id"), std::string::npos) << e.what();
  }
}

}  // namespace
