// The machine's two ceilings, measured here rather than quoted: memory bandwidth
// (STREAM-like copy, read and triad over arrays far larger than the caches) and the
// double-precision FMA peak (independent chains of vector FMAs at the widest width the
// CPU has: AVX-512, else AVX2, else SSE2 without FMA), each at 1 and at T threads.
//   roofline [THREADS] [MB]      THREADS default 2, MB per array default 256
// Prints a table and one JSON line (perf/results/roofline.json is that line).
#include <fmt/format.h>
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <string>
#include <vector>

namespace {

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// Chains of dependent FMAs, kChains of them independent so that the FMA units, not
// their latency, set the pace (2 units x 4-cycle latency needs 8; 12 leaves slack).
constexpr int kChains = 12;

__attribute__((target("avx512f"))) double fma_avx512(long iters) {
  __m512d acc[kChains];
  for (int k = 0; k < kChains; ++k) acc[k] = _mm512_set1_pd(1.0 + 1e-3 * k);
  const __m512d m = _mm512_set1_pd(0.999999), a = _mm512_set1_pd(1e-7);
  for (long i = 0; i < iters; ++i)
    for (int k = 0; k < kChains; ++k) acc[k] = _mm512_fmadd_pd(acc[k], m, a);
  alignas(64) double out[8];
  double s = 0;
  for (int k = 0; k < kChains; ++k) {
    _mm512_store_pd(out, acc[k]);
    for (double x : out) s += x;
  }
  return s;
}

__attribute__((target("avx2,fma"))) double fma_avx2(long iters) {
  __m256d acc[kChains];
  for (int k = 0; k < kChains; ++k) acc[k] = _mm256_set1_pd(1.0 + 1e-3 * k);
  const __m256d m = _mm256_set1_pd(0.999999), a = _mm256_set1_pd(1e-7);
  for (long i = 0; i < iters; ++i)
    for (int k = 0; k < kChains; ++k) acc[k] = _mm256_fmadd_pd(acc[k], m, a);
  alignas(32) double out[4];
  double s = 0;
  for (int k = 0; k < kChains; ++k) {
    _mm256_store_pd(out, acc[k]);
    s += out[0] + out[1] + out[2] + out[3];
  }
  return s;
}

// SSE2 has no FMA: a multiply and an add per step (2 flops, as an FMA counts).
double fma_sse2(long iters) {
  __m128d acc[kChains];
  for (int k = 0; k < kChains; ++k) acc[k] = _mm_set1_pd(1.0 + 1e-3 * k);
  const __m128d m = _mm_set1_pd(0.999999), a = _mm_set1_pd(1e-7);
  for (long i = 0; i < iters; ++i)
    for (int k = 0; k < kChains; ++k) acc[k] = _mm_add_pd(_mm_mul_pd(acc[k], m), a);
  alignas(16) double out[2];
  double s = 0;
  for (int k = 0; k < kChains; ++k) {
    _mm_store_pd(out, acc[k]);
    s += out[0] + out[1];
  }
  return s;
}

struct Isa {
  const char* name;
  int lanes;
  double (*fn)(long);
};

Isa widest() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f")) return {"avx512f", 8, fma_avx512};
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return {"avx2+fma", 4, fma_avx2};
  return {"sse2 (mul+add)", 2, fma_sse2};
}

// GFLOP/s of `threads` threads each running the chains; best of 5.
double fma_peak(const Isa& isa, int threads) {
  const long iters = 20'000'000;
  double best = 0, sink = 0;
  for (int r = 0; r < 5; ++r) {
    const double t0 = now();
#pragma omp parallel num_threads(threads) reduction(+ : sink)
    sink += isa.fn(iters);
    const double t = now() - t0;
    best = std::max(best, 2.0 * isa.lanes * kChains * static_cast<double>(iters) * threads / t / 1e9);
  }
  if (sink == 12345.678) fmt::print("");  // keeps the chains' results alive
  return best;
}

struct Bandwidth {
  double copy, read, triad;  // GB/s (STREAM's counting: bytes named in the loop, no write-allocate)
};

Bandwidth stream(std::size_t n, int threads) {
  std::vector<double> a(n), b(n), c(n);
  const long N = static_cast<long>(n);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (long i = 0; i < N; ++i) a[i] = 1.0, b[i] = 2.0, c[i] = 0.5;  // first touch by the thread that uses it
  Bandwidth best{0, 0, 0};
  double sink = 0;
  for (int r = 0; r < 8; ++r) {
    double t0 = now();
#pragma omp parallel for num_threads(threads) schedule(static)
    for (long i = 0; i < N; ++i) c[i] = a[i];
    best.copy = std::max(best.copy, 16.0 * static_cast<double>(N) / (now() - t0) / 1e9);
    t0 = now();
    double s = 0;
    // Eight partial sums, so that the adds' latency does not hide the bandwidth.
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : s)
    for (long i = 0; i < N / 8; ++i) {
      const double* p = a.data() + 8 * i;
      const double* q = b.data() + 8 * i;
      double u[8];
      for (int k = 0; k < 8; ++k) u[k] = p[k] * q[k];
      s += ((u[0] + u[1]) + (u[2] + u[3])) + ((u[4] + u[5]) + (u[6] + u[7]));
    }
    best.read = std::max(best.read, 16.0 * static_cast<double>(N) / (now() - t0) / 1e9);
    sink += s;
    t0 = now();
#pragma omp parallel for num_threads(threads) schedule(static)
    for (long i = 0; i < N; ++i) a[i] = b[i] + 0.3 * c[i];
    best.triad = std::max(best.triad, 24.0 * static_cast<double>(N) / (now() - t0) / 1e9);
  }
  if (sink == 12345.678) fmt::print("");
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  const int threads = argc > 1 ? std::atoi(argv[1]) : 2;
  const double mb = argc > 2 ? std::atof(argv[2]) : 256;
  if (threads < 1 || !(mb >= 1)) {
    fmt::print(stderr, "usage: roofline [THREADS >= 1] [MB per array >= 1]\n");
    return 2;
  }
  const std::size_t n = static_cast<std::size_t>(mb * 1024 * 1024 / sizeof(double));
  const Isa isa = widest();
  std::vector<int> teams{1};
  if (threads > 1) teams.push_back(threads);
  fmt::print("| threads | FMA peak GFLOP/s ({}) | copy GB/s | read GB/s | triad GB/s |\n|---|---|---|---|---|\n",
             isa.name);
  std::string json = fmt::format("{{\"isa\": \"{}\", \"lanes\": {}, \"mb_per_array\": {}, \"rows\": [", isa.name,
                                 isa.lanes, mb);
  for (int t : teams) {
    const double peak = fma_peak(isa, t);
    const Bandwidth bw = stream(n, t);
    fmt::print("| {} | {:.1f} | {:.1f} | {:.1f} | {:.1f} |\n", t, peak, bw.copy, bw.read, bw.triad);
    json += fmt::format("{}{{\"threads\": {}, \"fma_gflops\": {:.2f}, \"copy_gbs\": {:.2f}, \"read_gbs\": {:.2f}, "
                        "\"triad_gbs\": {:.2f}}}",
                        t == 1 ? "" : ", ", t, peak, bw.copy, bw.read, bw.triad);
  }
  fmt::print("JSON {}]}}\n", json);
  return 0;
}
