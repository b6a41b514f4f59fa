// Kernel micro-benchmarks (Google Benchmark): ns per contact of the scalar reference
// and the SIMD pair kernel, one thread, on the contact list of the dense benchmark
// sample (perf/results/dense15625.lmp, made by perf/vs-liggghts.sh or
// `qs_bench prepare 15625 perf/results/dense15625.lmp`), in three mixes:
//   sticking  the sample as it is (at rest, zero history: every contact sticks)
//   sliding   every spring preloaded beyond the Coulomb limit
//   capped    every rolling torque preloaded beyond its cap
// Counters: ns per listed pair and per touching contact, and flop/s from the flop
// count of the reference kernel (kFlopsPerContact, counted in contact_model.hpp and
// pair_kernel.cpp comments), so the fraction of peak is a computed number.
#include <benchmark/benchmark.h>
#include <omp.h>

#include <cstdlib>
#include <string>

#include "app/liggghts_bridge.hpp"
#include "engine/system.hpp"
#include "kernels/kernels.hpp"

namespace {

// Flops of one touching contact through the full reference path (EPSD3, friction,
// damping, sticking, rolling uncapped) as compiled: 113 multiplies + 75 adds (no FMA:
// -ffp-contract=off), besides 7 square roots and 4 divisions. By part, as written:
// geometry 32, Hertz normal 16, tangential velocity 34, history + Coulomb 33,
// rolling 49, force and torque assembly 27 (191; the compiler shares three).
constexpr double kFlopsPerContact = 188;

const char* sample_path() {
  const char* p = std::getenv("QS_BENCH_SAMPLE");
  return p ? p : "perf/results/dense15625.lmp";
}

qs::System& sample() {
  static qs::System s = [] {
    qs::System x;
    x.set_materials(
        qs::MaterialTable({qs::Material{"sand", 2650, 7e10, 0.25}}, qs::PairCoefficients{0.8, 0.5, 0.1, 0.3}));
    x.settings.dt = 2e-9;
    x.settings.skin = 0.11e-3 * 0.25;
    qs::read_liggghts_data(sample_path(), x);
    x.domain.periodic = {true, true, true};
    x.setup();
    return x;
  }();
  return s;
}

enum Mix { Sticking = 0, Sliding = 1, Capped = 2 };

void run_kernel(benchmark::State& state, bool simd) {
  const char* th = std::getenv("QS_BENCH_THREADS");  // default: one thread
  omp_set_num_threads(th ? std::atoi(th) : 1);
  qs::System& s = sample();
  qs::PairList pl = s.pairs;
  const Mix mix = static_cast<Mix>(state.range(0));
  for (std::size_t k = 0; k < pl.size(); ++k) {
    if (mix == Sliding) pl.shear[0][k] = pl.shear[1][k] = 1e-3;
    if (mix == Capped) pl.roll[0][k] = pl.roll[1][k] = 1.0;
  }
  qs::KernelParams kp;
  kp.dt = s.settings.dt;
  kp.rolling = qs::RollingModel::Epsd3;
  // Keep the mix: the history is not stored, the rest of the work is the same.
  kp.update_history = mix == Sticking;
  for (auto _ : state) {
    if (simd)
      qs::pair_forces_simd(s.particles, s.domain, s.materials(), kp, pl);
    else
      qs::pair_forces(s.particles, s.domain, s.materials(), kp, pl);
    benchmark::ClobberMemory();
  }
  const double touching = static_cast<double>(s.contact_count());
  const double listed = static_cast<double>(pl.size());
  state.counters["ns_per_pair"] =
      benchmark::Counter(listed, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["ns_per_contact"] =
      benchmark::Counter(touching, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["flops"] =
      benchmark::Counter(touching * kFlopsPerContact, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["listed_pairs"] = listed;
  state.counters["touching"] = touching;
  state.counters["simd_width"] = simd ? static_cast<double>(qs::simd_width()) : 1.0;
  state.SetLabel(simd ? qs::simd_arch_name() : "scalar");
}

void BM_PairScalar(benchmark::State& st) { run_kernel(st, false); }
void BM_PairSimd(benchmark::State& st) { run_kernel(st, true); }

}  // namespace

BENCHMARK(BM_PairScalar)->Arg(Sticking)->Arg(Sliding)->Arg(Capped)->Unit(benchmark::kMicrosecond)->MinTime(0.5);
BENCHMARK(BM_PairSimd)->Arg(Sticking)->Arg(Sliding)->Arg(Capped)->Unit(benchmark::kMicrosecond)->MinTime(0.5);
BENCHMARK_MAIN();
