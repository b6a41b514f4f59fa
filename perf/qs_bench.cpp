// Benchmark driver for perf/vs-liggghts.sh and the scaling table.
//   qs_bench prepare N OUT.lmp     dense periodic sample at p ~ 100 kPa, paper materials
//   qs_bench time STATE.lmp STEPS THREADS REPS [scalar] [skin=M|skin=auto] [adapt]   median
//                                                        steps/s (JSON line; skin: a fixed one
//                                                        instead of 27.5 um, or the adaptive skin;
//                                                        adapt: the adaptive team size, as the
//                                                        command line runs)
//   qs_bench memory STATE.lmp STEPS [SKIN|auto...]        bytes per particle by part (markdown)
//   qs_bench export STATE.lmp DIR STEPS [K]               LIGGGHTS (in.lmp) and LAMMPS (in.lammps)
//                                                        inputs for the same run, one data file
//                                                        (of K x K x K periodic copies, as in scale)
//   qs_bench scale STATE.lmp THREADS [K...] [skin=M|skin=auto]   cost per particle-step and
//                                                        memory per particle, N = n K^3 (periodic
//                                                        copies; K = 1 2 3 4 6 8 unless given),
//                                                        and the resident memory's growth per
//                                                        particle from the first size to the last
//   qs_bench features STATE.lmp STEPS THREADS             what skipping model parts buys
// Materials and time step are the paper's (Table 1): rho 2650, E 70 GPa, nu 0.25,
// e 0.8, mu 0.5, mu_r 0.1, dt 2e-9 s; EPSD3 with K_r 2.25, eta_r 0.3.
#include <fmt/format.h>
#include <fmt/os.h>
#include <malloc.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <memory>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "app/liggghts_bridge.hpp"
#include "state/error.hpp"
#include "engine/system.hpp"
#include "kernels/kernels.hpp"

namespace {

constexpr double kDt = 2e-9;

qs::System paper_system(double density_scale) {
  qs::System s;
  s.set_materials(qs::MaterialTable({qs::Material{"sand", 2650 * density_scale, 7e10, 0.25}},
                                    qs::PairCoefficients{0.8, 0.5, 0.1, 0.3}));
  s.domain.periodic = {true, true, true};
  s.settings.rolling = qs::RollingModel::Epsd3;
  s.settings.rolling_stiffness = 2.25;
  s.settings.lifetime = qs::HistoryLifetime::Liggghts;  // same as the LIGGGHTS twin
  s.settings.dt = kDt;
  s.settings.skin = 0.11e-3 * 0.25;
  return s;
}

// Ottawa F65 gradation (docs/reproduction.md): CVD(d) = I_x(2,4), x = (d - 0.11)/(0.44 - 0.11) mm.
double cvd(double x) { return 1.0 - std::pow(1 - x, 5) - 5 * x * std::pow(1 - x, 4); }

std::vector<double> f65_diameters(std::size_t n) {
  const int classes = 10;
  const double dmin = 0.11e-3, dmax = 0.44e-3, w = (dmax - dmin) / classes;
  std::vector<double> num(classes), dc(classes);
  double tot = 0;
  for (int c = 0; c < classes; ++c) {
    dc[static_cast<std::size_t>(c)] = dmin + (c + 0.5) * w;
    const double vf = cvd((c + 1.0) / classes) - cvd(static_cast<double>(c) / classes);
    num[static_cast<std::size_t>(c)] = vf / std::pow(dc[static_cast<std::size_t>(c)], 3);
    tot += num[static_cast<std::size_t>(c)];
  }
  std::vector<double> d;
  double acc = 0;
  for (int c = 0; c < classes; ++c) {
    acc += num[static_cast<std::size_t>(c)] / tot;
    const std::size_t upto =
        (c == classes - 1) ? n : static_cast<std::size_t>(std::llround(acc * static_cast<double>(n)));
    while (d.size() < upto) d.push_back(dc[static_cast<std::size_t>(c)]);
  }
  return d;
}

double pressure(const qs::System& s) {
  const qs::Mat3 sig = s.contact_stress(s.domain.volume(), false);
  return (sig[0][0] + sig[1][1] + sig[2][2]) / 3.0;
}

int prepare(std::size_t n, const std::string& out) {
  // Mass scaling by 1e4 during preparation (dt x 100); the real density is restored.
  const double mscale = 1e4;
  qs::System s = paper_system(mscale);
  s.settings.dt = kDt * 100;
  const std::vector<double> d = f65_diameters(n);
  const int side = static_cast<int>(std::ceil(std::cbrt(static_cast<double>(n))));
  const double spacing = 1.02 * 0.44e-3;
  for (int a = 0; a < 3; ++a) s.domain.hi[static_cast<std::size_t>(a)] = side * spacing;
  std::mt19937_64 rng(12345);
  std::vector<std::size_t> sites(static_cast<std::size_t>(side) * side * side);
  for (std::size_t k = 0; k < sites.size(); ++k) sites[k] = k;
  std::shuffle(sites.begin(), sites.end(), rng);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t c = sites[k];
    const qs::Vec3 x{(static_cast<double>(c % side) + 0.5) * spacing,
                     (static_cast<double>((c / side) % side) + 0.5) * spacing,
                     (static_cast<double>(c / (side * side)) + 0.5) * spacing};
    s.particles.add(static_cast<std::int64_t>(k + 1), 0, 0.5 * d[k], 2650 * mscale, x);
  }
  // Preparation friction mu_1 = 0.1 (as PA-D), then the paper's 0.5 in the result.
  s.set_pair_coefficients(0, 0, qs::PairCoefficients{0.8, 0.1, 0.1, 0.3});
  s.setup();
  const double target = 1e5;
  // Strain-rate servo on the periodic cell: fast while the packing is a gas (mean
  // coordination below 2), then proportional to the pressure error with a cap that
  // keeps the inertial number near 1e-2; a light viscous damping settles it.
  for (int it = 0; it < 600000; ++it) {
    const double p = pressure(s);
    const double err = (target - p) / target;
    const double z = 2.0 * static_cast<double>(s.contact_count()) / static_cast<double>(n);
    const double rate = z < 2.0 ? 2e-5 : std::clamp(3e-6 * err, -1e-6, 3e-6);
    const double L = s.domain.length(0) * (1.0 - rate);
    for (int a = 0; a < 3; ++a) s.set_periodic_length(a, L);
    for (int a = 0; a < 3; ++a)
      for (std::size_t i = 0; i < s.particles.size(); ++i) {
        s.particles.v[a][i] *= 0.9995;
        s.particles.omega[a][i] *= 0.9995;
      }
    s.advance();
    if (it % 5000 == 0) {
      fmt::print(stderr, "prepare: step {} p = {:.4g} Pa, L = {:.5g} m, z = {:.3f}\n", it, p, L, z);
      if (std::abs(err) < 0.02 && z > 3.5) break;
    }
  }
  // Back to the real density, at rest.
  qs::System r = paper_system(1.0);
  r.domain = s.domain;
  std::vector<std::size_t> order(s.particles.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return s.particles.id[a] < s.particles.id[b]; });
  for (auto i : order) r.particles.add(s.particles.id[i], 0, s.particles.radius[i], 2650, s.particles.pos(i));
  qs::LiggghtsExport e;
  e.data_file = std::filesystem::path(out).filename().string();
  e.input_file = e.data_file + ".in";
  qs::write_liggghts(r, std::filesystem::path(out).parent_path().string(), e);
  fmt::print("prepared {} particles, p = {:.4g} Pa, box {:.6g} m, solid fraction {:.4f}\n", n, pressure(s),
             s.domain.length(0), [&] {
               double v = 0;
               for (double rr : s.particles.radius) v += 4.0 / 3.0 * M_PI * rr * rr * rr;
               return v / s.domain.volume();
             }());
  return 0;
}

qs::System load(const std::string& state) {
  qs::System s = paper_system(1.0);
  qs::read_liggghts_data(state, s);
  s.domain.periodic = {true, true, true};
  return s;
}

std::size_t total_bytes(const std::vector<qs::System::MemoryPart>& parts) {
  std::size_t b = 0;
  for (const auto& part : parts) b += part.bytes;
  return b;
}

int time_run(const std::string& state, std::int64_t steps, int threads, int reps, bool scalar, double skin) {
  omp_set_num_threads(threads);
  std::vector<double> sps;
  double p_end = 0, contacts = 0, pair_ns = 0, listed = 0, bytes = 0, used_skin = 0;
  std::int64_t builds = 0, switches = 0, probes = 0;
  int team = threads;
  qs::PhaseTimes phases;
  std::size_t n = 0;
  for (int r = 0; r < reps; ++r) {
    qs::System s = load(state);
    if (scalar) s.settings.kernel = qs::KernelFlavour::Scalar;
    if (skin > 0) s.settings.skin = skin;
    s.settings.skin_auto = skin < 0;  // skin=auto
    s.setup();
    s.times = {};
    const std::int64_t builds0 = s.neighbor_stats.builds;
    const auto t0 = std::chrono::steady_clock::now();
    s.run(steps);
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    sps.push_back(static_cast<double>(steps) / el);
    p_end = pressure(s);
    contacts = static_cast<double>(s.contact_count()) / static_cast<double>(s.particles.size());
    n = s.particles.size();
    pair_ns = 1e9 * s.times.pair / (static_cast<double>(steps) * static_cast<double>(s.contact_count()));
    phases = s.times;
    listed = static_cast<double>(s.pairs.size()) / static_cast<double>(n);
    builds = s.neighbor_stats.builds - builds0;
    bytes = static_cast<double>(total_bytes(s.memory_use())) / static_cast<double>(n);
    used_skin = s.settings.skin;  // the state's 27.5 um when none was given
    switches = s.thread_governor().switches();
    probes = s.thread_governor().probes();
    team = s.thread_governor().team() > 0 ? s.thread_governor().team() : threads;
  }
  std::sort(sps.begin(), sps.end());
  const double med = sps[sps.size() / 2];
  fmt::print(
      "{{\"particles\": {}, \"steps\": {}, \"threads\": {}, \"kernel\": \"{}\", \"steps_per_s\": {:.6g}, "
      "\"particle_steps_per_s\": {:.6g}, \"contacts_per_particle\": {:.4f}, \"ns_per_contact\": {:.4g}, "
      "\"pair_kernel_ns_per_contact\": {:.4g}, \"p_end\": {:.17g}, \"phase_seconds\": {{\"neighbor\": {:.4g}, "
      "\"pair\": {:.4g}, \"wall\": {:.4g}, \"gather\": {:.4g}, \"integrate\": {:.4g}}}, \"runs\": [{}], "
      "\"skin\": {:.6g}, \"skin_auto\": {}, \"listed_pairs_per_particle\": {:.4f}, \"builds\": {}, "
      "\"bytes_per_particle\": {:.0f}, \"adaptive_threads\": {}, \"team_switches\": {}, \"team_probes\": {}, "
      "\"team_at_end\": {}}}\n",
      n, steps, threads, scalar ? "scalar" : qs::simd_arch_name(), med, med * static_cast<double>(n), contacts,
      1e9 / (med * contacts * static_cast<double>(n)) * threads, pair_ns, p_end, phases.neighbor, phases.pair,
      phases.wall, phases.gather, phases.integrate, fmt::join(sps, ", "), used_skin, skin < 0, listed, builds,
      bytes, qs::adaptive_threads(), switches, probes, team);
  return 0;
}

// Resident memory of this process in bytes (VmRSS).
double rss_bytes() {
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (!f) return 0;
  char line[256];
  double kb = 0;
  while (std::fgets(line, sizeof line, f))
    if (std::strncmp(line, "VmRSS:", 6) == 0) kb = std::atof(line + 6);
  std::fclose(f);
  return kb * 1024.0;
}

// k x k x k periodic copies of a periodic sample: a dense packing of N = n k^3.
qs::System replicate(const qs::System& base, int k) {
  qs::System s = paper_system(1.0);
  s.domain = base.domain;
  const double L[3] = {base.domain.length(0), base.domain.length(1), base.domain.length(2)};
  for (int a = 0; a < 3; ++a)
    s.domain.hi[static_cast<std::size_t>(a)] = s.domain.lo[static_cast<std::size_t>(a)] + k * L[a];
  const auto& p = base.particles;
  std::int64_t id = 1;
  for (int cz = 0; cz < k; ++cz)
    for (int cy = 0; cy < k; ++cy)
      for (int cx = 0; cx < k; ++cx)
        for (std::size_t i = 0; i < p.size(); ++i) {
          s.particles.add(id++, 0, p.radius[i], 2650,
                          {p.x[0][i] + cx * L[0], p.x[1][i] + cy * L[1], p.x[2][i] + cz * L[2]});
          const std::size_t q = s.particles.size() - 1;
          for (int a = 0; a < 3; ++a) {
            s.particles.v[static_cast<std::size_t>(a)][q] = p.v[static_cast<std::size_t>(a)][i];
            s.particles.omega[static_cast<std::size_t>(a)][q] = p.omega[static_cast<std::size_t>(a)][i];
          }
        }
  return s;
}

int scale(const std::string& state, int threads, std::vector<int> copies, double skin) {
  if (copies.empty()) copies = {1, 2, 3, 4, 6, 8};
  omp_set_num_threads(threads);
  const qs::System base = load(state);
  // Every size times the same window -- steps 3 to 2 + kWindow of its replicated
  // sample, from a copy of the same state each repetition -- so each size measures
  // the same contact state per particle (periodic copies of one sample move alike).
  // Timing the small sizes over many more steps instead lets them relax away from the
  // loaded state (fewer contacts) while the large ones do not.
  constexpr std::int64_t kWindow = 20;
  fmt::print(
      "| N | timed steps | ns per particle-step | relative to the first row | memory per particle (bytes) | "
      "contacts per particle | pair / gather / integrate / neighbour ns |\n");
  fmt::print("|---|---|---|---|---|---|---|\n");
  std::string json = "[";
  double first = 0;
  struct Size {
    double n, bytes, skin;
  };
  std::vector<Size> sizes;
  for (int k : copies) {
    if (k < 1) throw qs::Error(fmt::format("scale: K = {} copies per axis (must be >= 1)", k));
    // What the previous size freed back to the heap is given back to the system first,
    // so that this size's growth is its own (glibc keeps freed blocks otherwise; a
    // fresh process per size is the clean measure: docs/performance.md).
    ::malloc_trim(0);
    const double rss0 = rss_bytes();
    qs::System warm = replicate(base, k);
    if (skin != 0) {
      warm.settings.skin_auto = skin < 0;  // skin=auto
      if (skin > 0) warm.settings.skin = skin;
    }
    warm.setup();
    warm.run(2);
    // The resident growth of the running state (its lists built at its own skin).
    const double grown = rss_bytes() - rss0;
    const double mem = grown / static_cast<double>(warm.particles.size());
    const double n = static_cast<double>(warm.particles.size());
    sizes.push_back({n, grown, warm.settings.skin});
    // Repetitions of the window: at least 3, and at least 2e7 particle-steps in all.
    const int reps = std::max(3, static_cast<int>(std::ceil(2e7 / (n * kWindow))));
    std::vector<double> ns;
    qs::PhaseTimes sum;
    double z = 0;
    for (int r = 0; r < reps; ++r) {
      qs::System s = warm;
      s.times = {};
      const auto t0 = std::chrono::steady_clock::now();
      s.run(kWindow);
      ns.push_back(1e9 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
                   (n * static_cast<double>(kWindow)));
      sum.pair += s.times.pair, sum.gather += s.times.gather, sum.integrate += s.times.integrate,
          sum.neighbor += s.times.neighbor;
      z = static_cast<double>(s.contact_count()) / n;
    }
    std::sort(ns.begin(), ns.end());
    const double med = ns[ns.size() / 2];
    if (first == 0) first = med;
    const double per =
        1e9 / (static_cast<double>(reps) * n * static_cast<double>(kWindow));  // s -> ns per particle-step
    fmt::print("| {} | {} x {} | {:.2f} | {:.2f} | {:.0f} | {:.3f} | {:.1f} / {:.1f} / {:.1f} / {:.1f} |\n",
               warm.particles.size(), reps, kWindow, med, med / first, mem, z, sum.pair * per, sum.gather * per,
               sum.integrate * per, sum.neighbor * per);
    json += fmt::format(
        "{}{{\"particles\": {}, \"steps\": {}, \"repetitions\": {}, \"ns_per_particle_step\": {:.4g}, "
        "\"relative\": {:.4g}, \"bytes_per_particle\": {:.0f}, \"contacts_per_particle\": {:.4f}, "
        "\"pair_ns\": {:.4g}, \"gather_ns\": {:.4g}, \"integrate_ns\": {:.4g}, \"neighbor_ns\": {:.4g}}}",
        json.size() > 1 ? ", " : "", warm.particles.size(), kWindow, reps, med, med / first, mem, z, sum.pair * per,
        sum.gather * per, sum.integrate * per, sum.neighbor * per);
  }
  json += "]";
  if (sizes.size() >= 2 && sizes.back().n > sizes.front().n) {
    const Size &a = sizes.front(), &b = sizes.back();
    const double growth = (b.bytes - a.bytes) / (b.n - a.n);
    fmt::print("resident memory growth from {:.0f} to {:.0f} particles: {:.0f} B per particle (skin {} at the largest: "
               "{:.3g} um)\n",
               a.n, b.n, growth, skin < 0 ? "adaptive" : "fixed", 1e6 * b.skin);
    json = fmt::format("{{\"sizes\": {}, \"rss_growth_bytes_per_particle\": {:.1f}, \"from\": {:.0f}, \"to\": {:.0f}, "
                       "\"skin_auto\": {}}}",
                       json, growth, a.n, b.n, skin < 0);
  }
  fmt::print("JSON {}\n", json);
  return 0;
}

// Where the bytes go: System::memory_use per part, per particle, at each skin (after
// the set-up and `steps` steps). The System's own arrays only: `scale` measures the
// process's resident memory (which also holds the heap's slack and the libraries).
int memory(const std::string& state, std::int64_t steps, std::vector<double> skins) {
  omp_set_num_threads(1);
  if (skins.empty()) skins = {0.0};
  std::vector<std::vector<qs::System::MemoryPart>> tables;
  std::vector<double> listed, used;
  for (double skin : skins) {
    auto s = std::make_unique<qs::System>(load(state));
    if (skin > 0) s->settings.skin = skin;
    s->settings.skin_auto = skin < 0;  // auto
    s->setup();
    s->run(steps);
    const double n = static_cast<double>(s->particles.size());
    listed.push_back(static_cast<double>(s->pairs.size()) / n);
    used.push_back(s->settings.skin);
    tables.push_back(s->memory_use());
  }
  fmt::print("| part | item |");
  for (double sk : used) fmt::print(" skin {:.3g} um: B/particle (B/item) |", sk * 1e6);
  fmt::print("\n|---|---|");
  for (std::size_t c = 0; c < used.size(); ++c) fmt::print("---|");
  fmt::print("\n");
  for (std::size_t r = 0; r < tables[0].size(); ++r) {
    fmt::print("| {} | {} |", tables[0][r].name, tables[0][r].item);
    for (const auto& t : tables) {
      const double n = static_cast<double>(t[0].per);  // particles
      fmt::print(" {:.1f} ({:.1f}) |", static_cast<double>(t[r].bytes) / n,
                 t[r].per ? static_cast<double>(t[r].bytes) / static_cast<double>(t[r].per) : 0.0);
    }
    fmt::print("\n");
  }
  fmt::print("| **total** | |");
  for (const auto& t : tables)
    fmt::print(" **{:.0f}** |", static_cast<double>(total_bytes(t)) / static_cast<double>(t[0].per));
  fmt::print("\n| listed pairs per particle | |");
  for (double l : listed) fmt::print(" {:.3f} |", l);
  fmt::print("\n");
  return 0;
}

int features(const std::string& state, std::int64_t steps, int threads) {
  omp_set_num_threads(threads);
  struct Case {
    const char* name;
    qs::PairCoefficients c;
    bool light;
  };
  const Case cases[] = {{"full model (mu 0.5, mu_r 0.1, e 0.8)", {0.8, 0.5, 0.1, 0.3}, true},
                        {"mu_r = 0, light kernel (no rolling work)", {0.8, 0.5, 0.0, 0.3}, true},
                        {"mu_r = 0, full kernel forced", {0.8, 0.5, 0.0, 0.3}, false},
                        {"mu = 0, light kernel (no tangential history)", {0.8, 0.0, 0.1, 0.3}, true},
                        {"e = 1, light kernel (no dashpots)", {1.0, 0.5, 0.1, 0.3}, true},
                        {"mu = mu_r = 0, e = 1 (Hertz only)", {1.0, 0.0, 0.0, 0.3}, true}};
  fmt::print(
      "| scene | steps/s (median of 3) | pair kernel ns per listed pair | relative to full |\n|---|---|---|---|\n");
  double full = 0;
  for (const auto& c : cases) {
    std::vector<double> sps;
    double pair_ns = 0;
    for (int r = 0; r < 3; ++r) {
      qs::System s = load(state);
      s.set_pair_coefficients(0, 0, c.c);
      s.settings.light_kernels = c.light;
      s.setup();
      s.times = {};
      const auto t0 = std::chrono::steady_clock::now();
      s.run(steps);
      sps.push_back(static_cast<double>(steps) /
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      pair_ns = 1e9 * s.times.pair / (static_cast<double>(steps) * static_cast<double>(s.pairs.size()));
    }
    std::sort(sps.begin(), sps.end());
    if (full == 0) full = sps[1];
    fmt::print("| {} | {:.1f} | {:.2f} | {:.2f} |\n", c.name, sps[1], pair_ns, sps[1] / full);
  }
  return 0;
}

// Tsuji's fit of the Hertz dashpot factor alpha(e) (eta_n = alpha sqrt(m* k_n)), as
// LAMMPS' pair granular documents it for `damping tsuji`.
double tsuji_alpha(double e) {
  return 1.2728 - 4.2783 * e + 11.087 * e * e - 22.348 * std::pow(e, 3) + 27.467 * std::pow(e, 4) -
         18.022 * std::pow(e, 5) + 4.8218 * std::pow(e, 6);
}

// The e to give LAMMPS' `damping tsuji` so that its normal dashpot equals LIGGGHTS':
// gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*) with S_n = 2 Y* a = (3/2) k_n is
// sqrt(5) |beta| sqrt(k_n m*), so alpha(e_L) = sqrt(5) |beta(e)|. alpha falls
// monotonically on (0, 1]; bisection.
double tsuji_equivalent_restitution(double e) {
  const double target = std::sqrt(5.0) * -qs::damping_beta(e);
  double lo = 1e-3, hi = 1.0;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (tsuji_alpha(mid) > target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double median(std::vector<double> v) {
  if (v.empty()) throw qs::Error("median of no values");
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// LAMMPS (Debian 29 Sep 2021) input for the same run as write_liggghts' in.lmp, on the
// same data file (LIGGGHTS' atom_style granular rows are LAMMPS' atom_style sphere rows:
// id type diameter density x y z; velocities id vx vy vz wx wy wz). The model is
// pair granular hertz/material + damping tsuji + tangential mindlin + rolling sds, mapped
// to the LIGGGHTS parameters as follows (docs/performance.md, "LAMMPS"):
// - hertz/material E, nu: the same Y* = E / (2 (1 - nu^2)) and k_n = 4/3 Y* a, a = sqrt(R* delta).
// - damping tsuji with e_L such that alpha(e_L) = sqrt(5) |beta(e)|: the same normal dashpot.
// - tangential mindlin NULL (k_t a = 8 G* a, LIGGGHTS' k_t), x_gamma_t = sqrt(k_t / S_n) =
//   sqrt(4 G* / Y*): the same tangential dashpot; mu the same.
// - rolling sds k_roll gamma_roll mu_r: constants per type pair, where EPSD3's stiffness
//   K_r k_n mu_r^2 R*^2 and dashpot 2 eta_r sqrt(I_r k_r) vary per contact; LAMMPS' torque
//   is R* x pseudo-force with v_roll = R* w, so the per-contact equivalents are
//   k_roll = K_r mu_r^2 k_n and gamma_roll = 2 eta_r sqrt(I_r k_roll) / R*; the medians over
//   the touching contacts of the exported state are used. The cap mu_r |F_n| R* is the same.
// The restitution is a variable (e_tsuji) so a run can override it (-var e_tsuji 0.8).
void write_lammps(const qs::System& s, const std::string& dir, std::int64_t steps, const std::string& data_file) {
  if (s.materials().ntypes() != 1) throw qs::Error("LAMMPS export: the bench writes one material only");
  if (!s.walls.empty()) throw qs::Error("LAMMPS export: the bench writes no walls");
  if (s.settings.rolling != qs::RollingModel::Epsd3) throw qs::Error("LAMMPS export: the bench maps EPSD3 only");
  const qs::Material& m = s.materials().material(0);
  const qs::PairCoefficients& c = s.materials().pair(0, 0);
  const double Y = qs::effective_youngs(m, m), G = qs::effective_shear(m, m);
  const double e_l = tsuji_equivalent_restitution(c.restitution);
  const double x_gamma_t = std::sqrt(4.0 * G / Y);
  const double Kr = s.settings.rolling_stiffness;
  const auto& p = s.particles;
  std::vector<double> k_roll, gamma_roll, k_n_all;
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    const std::size_t i = s.pairs.i[k], j = s.pairs.j[k];
    double r2 = 0;
    for (int a = 0; a < 3; ++a) {
      const double d = p.x[a][i] - (p.x[a][j] + s.pairs.image[a][k] * s.domain.length(a));
      r2 += d * d;
    }
    const double delta = p.radius[i] + p.radius[j] - std::sqrt(r2);
    if (delta <= 0) continue;
    const double R = p.radius[i] * p.radius[j] / (p.radius[i] + p.radius[j]);
    const double kn = 4.0 / 3.0 * Y * std::sqrt(R * delta);
    const double ii = p.mass[i] * p.radius[i] * p.radius[i], ij = p.mass[j] * p.radius[j] * p.radius[j];
    const double Ir = 1.4 * ii * ij / (ii + ij);
    const double kr = Kr * c.rolling_friction * c.rolling_friction * kn;
    k_roll.push_back(kr);
    gamma_roll.push_back(2.0 * c.rolling_damping * std::sqrt(Ir * kr) / R);
    k_n_all.push_back(kn);
  }
  const double kroll = median(k_roll), groll = median(gamma_roll);
  auto out = fmt::output_file((std::filesystem::path(dir) / "in.lammps").string());
  out.print("# LAMMPS input written by qs_bench export: the same state ({}), dt, skin and steps as in.lmp.\n",
            data_file);
  out.print(
      "# Model mapping (perf/qs_bench.cpp, write_lammps): LIGGGHTS e = {} -> tsuji e_L = {:.10g} (same normal\n"
      "# dashpot); x_gamma_t = {:.10g} (same tangential dashpot); EPSD3 K_r = {}, mu_r = {}, eta_r = {} ->\n"
      "# sds k_roll = {:.6g} N/m, gamma_roll = {:.6g} kg/s, the medians of the per-contact equivalents over\n"
      "# {} touching contacts (k_roll from {:.4g} to {:.4g} N/m).\n",
      c.restitution, e_l, x_gamma_t, Kr, c.rolling_friction, c.rolling_damping, kroll, groll, k_roll.size(),
      *std::min_element(k_roll.begin(), k_roll.end()), *std::max_element(k_roll.begin(), k_roll.end()));
  out.print("units si\natom_style sphere\n");
  out.print("boundary {} {} {}\n", s.domain.periodic[0] ? "p" : "f", s.domain.periodic[1] ? "p" : "f",
            s.domain.periodic[2] ? "p" : "f");
  out.print("comm_modify vel yes\nprocessors * * *\n");
  out.print("read_data {}\n", data_file);
  out.print("neighbor {:.17g} bin\nneigh_modify delay 0 every 1 check yes\n", s.settings.skin);
  out.print("variable e_tsuji index {:.17g}\n", e_l);
  out.print("pair_style granular\n");
  out.print(
      "pair_coeff * * hertz/material {:.17g} ${{e_tsuji}} {:.17g} damping tsuji tangential mindlin NULL {:.17g} "
      "{:.17g} "
      "rolling sds {:.17g} {:.17g} {:.17g}\n",
      m.youngs_modulus, m.poisson_ratio, x_gamma_t, c.friction, kroll, groll, c.rolling_friction);
  out.print("timestep {:.17g}\n", s.settings.dt);
  out.print("fix integr all nve/sphere\n");
  out.print("compute pv all pressure NULL virial\n");
  out.print("thermo_style custom step atoms ke c_pv[1] c_pv[2] c_pv[3] c_pv[4] c_pv[5] c_pv[6] vol\n");
  out.print("thermo_modify format float %.17g norm no lost error\n");
  out.print("thermo {}\n", std::max<std::int64_t>(1, steps));
  out.print("run {}\n", steps);
  fmt::print("LAMMPS: e_L {:.10g}, x_gamma_t {:.10g}, k_roll {:.6g} N/m, gamma_roll {:.6g} kg/s ({} contacts)\n", e_l,
             x_gamma_t, kroll, groll, k_roll.size());
}

int export_run(const std::string& state, const std::string& dir, std::int64_t steps, int copies) {
  if (copies < 1) throw qs::Error(fmt::format("export: K = {} copies per axis (must be >= 1)", copies));
  qs::System s = copies == 1 ? load(state) : replicate(load(state), copies);
  s.setup();
  qs::LiggghtsExport e;
  e.steps = steps;
  e.thermo_every = steps;
  e.dump_every = 0;
  e.processors = "* * *";
  qs::write_liggghts(s, dir, e);
  write_lammps(s, dir, steps, e.data_file);
  fmt::print("wrote {}/in.lmp, in.lammps and data.lmp ({} steps)\n", dir, steps);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::vector<std::string> a(argv + 1, argv + argc);
    if (a.size() >= 3 && a[0] == "prepare") return prepare(std::stoul(a[1]), a[2]);
    if (a.size() >= 5 && a[0] == "time") {
      bool scalar = false;
      double skin = 0;
      for (std::size_t q = 5; q < a.size(); ++q) {
        if (a[q] == "scalar")
          scalar = true;
        else if (a[q] == "skin=auto")
          skin = -1;
        else if (a[q] == "adapt")
          qs::set_adaptive_threads(true);
        else if (a[q].rfind("skin=", 0) == 0)
          skin = std::stod(a[q].substr(5));
        else
          throw qs::Error("time: unknown option '" + a[q] + "' (scalar, skin=M, skin=auto, adapt)");
      }
      return time_run(a[1], std::stoll(a[2]), std::stoi(a[3]), std::stoi(a[4]), scalar, skin);
    }
    if (a.size() >= 3 && a[0] == "memory") {
      std::vector<double> skins;
      for (std::size_t q = 3; q < a.size(); ++q) skins.push_back(a[q] == "auto" ? -1.0 : std::stod(a[q]));
      return memory(a[1], std::stoll(a[2]), skins);
    }
    if (a.size() >= 4 && a[0] == "export")
      return export_run(a[1], a[2], std::stoll(a[3]), a.size() > 4 ? std::stoi(a[4]) : 1);
    if (a.size() >= 3 && a[0] == "scale") {
      std::vector<int> copies;
      double skin = 0;  // 0: the benchmark's fixed 27.5 um
      for (std::size_t q = 3; q < a.size(); ++q) {
        if (a[q] == "skin=auto")
          skin = -1;
        else if (a[q].rfind("skin=", 0) == 0) {
          skin = std::stod(a[q].substr(5));
          if (!(skin > 0)) throw qs::Error("scale: skin=" + a[q].substr(5) + " (give a skin > 0 in m, or skin=auto)");
        } else {
          copies.push_back(std::stoi(a[q]));
        }
      }
      return scale(a[1], std::stoi(a[2]), copies, skin);
    }
    if (a.size() >= 4 && a[0] == "features") return features(a[1], std::stoll(a[2]), std::stoi(a[3]));
    fmt::print(
        stderr,
        "usage: qs_bench prepare N OUT.lmp | time STATE STEPS THREADS REPS [scalar] [skin=M] | export STATE DIR STEPS "
        "[K] | scale STATE THREADS [K...] [skin=M|skin=auto] | memory STATE STEPS [SKIN...] | features STATE STEPS THREADS\n");
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "qs_bench: {}\n", e.what());
    return 1;
  }
}
