// xsimd flavour of the particle-pair and particle-wall kernels (pair_kernel.cpp,
// wall_kernel.cpp), for the architecture the build targets (xsimd::default_arch).
//
// One lane per contact, W = batch<double>::size contacts per step: the lane's indices
// are loaded, particle state read from a packed per-particle copy (pack_particles,
// refreshed once per pair evaluation; 96-byte records loaded whole and transposed
// on AVX-512) and pair constants gathered, the model evaluated with
// masks instead of branches (contact_model_simd.hpp), and forces and torques of both
// sides, history and touching flag written back contiguously at offset k. The last
// n % W contacts go through a scalar tail that is the reference per-contact code
// (contact_scalar.hpp, shared with pair_kernel.cpp, calling the same contact_model.hpp
// functions). Each lane performs the scalar kernel's IEEE operations in its order, so
// results agree bit for bit (tests/test_simd_kernels.cpp).
#include "contact_model_simd.hpp"  // first: it includes xsimd (see there)

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <new>
#include <type_traits>
#include <vector>

#include "contact_scalar.hpp"
#include "dispatch.hpp"
#include "kernels.hpp"

// This unit is compiled once per level (kernels/CMakeLists.txt); its entry point is
// qs::simd_level::<level>::kernels(), which simd_dispatch.cpp picks at run time.
namespace qs::simd_level::QS_KERNEL_ARCH_NS {

namespace {

using B = xsimd::batch<double>;
using BB = xsimd::batch_bool<double>;
using V3 = model::simd::Vec3B<B>;
using model::simd::flip_sign;  // never unary minus on batches (see contact_model_simd.hpp)
constexpr std::size_t W = B::size;
constexpr std::size_t kAlign = xsimd::default_arch::alignment() > 0 ? xsimd::default_arch::alignment() : 16;

// Lane indices of one batch, widened for the hardware gather.
using BI = xsimd::batch<std::int64_t>;
static_assert(BI::size == W, "index and value batches must have the same lane count");
struct Lanes {
  alignas(kAlign) std::int64_t idx[W];
  BI b;
  void load() { b = BI::load_aligned(idx); }
};

// One double per lane from base[idx]. xsimd 8.1's batch::gather never reaches the
// AVX2 / AVX-512 gather instructions for doubles (its call passes two explicit
// template arguments to their one-parameter overloads, so the generic element-wise
// version wins); the intrinsics are used directly where available.
inline B gather(const double* base, const Lanes& l) {
// (The masked forms with a zero source avoid GCC 12's false -Wuninitialized on the
// unmasked ones, whose pass-through operand is _mm*_undefined_pd().)
#if XSIMD_WITH_AVX512F
  static_assert(W == 8);
  return _mm512_mask_i64gather_pd(_mm512_setzero_pd(), 0xFF, l.b, base, sizeof(double));
#elif XSIMD_WITH_AVX2
  static_assert(W == 4);
  return _mm256_mask_i64gather_pd(_mm256_setzero_pd(), base, l.b, _mm256_castsi256_pd(_mm256_set1_epi64x(-1)),
                                  sizeof(double));
#else
  alignas(kAlign) double buf[W];
  for (std::size_t q = 0; q < W; ++q) buf[q] = base[l.idx[q]];
  return B::load_aligned(buf);
#endif
}
inline B gather(const std::vector<double>& a, const Lanes& l) { return gather(a.data(), l); }

// Packed particle state (one 96-byte record per particle, refreshed once per pair
// evaluation): the pair kernel reads i and j from 2 cache lines each instead of 13
// arrays. The last field holds the type (low 32 bits) and 1 << 32 when the particle is
// glued or frozen, as an int64.
constexpr std::int64_t kPackStride = 12;
static_assert(kPackStride * sizeof(double) == kSimdPackedBytesPerParticle);
enum PackField : int { kPx = 0, kPy, kPz, kPr, kPvx, kPvy, kPvz, kPm, kPwx, kPwy, kPwz, kPtag };
constexpr std::int64_t kGluedTag = std::int64_t{1} << 32;
// Lane l reads pk[l.idx[l] + field]: idx holds particle index * kPackStride (the
// hardware gather's scale is at most 8 bytes).
using PackedLanes = Lanes;
inline B gatherp(const double* pk, const PackedLanes& l, int field) {
#if XSIMD_WITH_AVX512F
  return _mm512_mask_i64gather_pd(_mm512_setzero_pd(), 0xFF, l.b, pk + field, sizeof(double));
#elif XSIMD_WITH_AVX2
  return _mm256_mask_i64gather_pd(_mm256_setzero_pd(), pk + field, l.b, _mm256_castsi256_pd(_mm256_set1_epi64x(-1)),
                                  sizeof(double));
#else
  alignas(kAlign) double buf[W];
  for (std::size_t q = 0; q < W; ++q) buf[q] = pk[l.idx[q] + field];
  return B::load_aligned(buf);
#endif
}

// W consecutive int8 (periodic image offsets) as doubles, exactly as the scalar
// int-to-double conversion.
inline B load_int8(const std::int8_t* src) {
#if XSIMD_WITH_AVX512F
  std::int64_t raw;
  std::memcpy(&raw, src, sizeof raw);
  return _mm512_maskz_cvtepi32_pd(0xFF, _mm256_cvtepi8_epi32(_mm_cvtsi64_si128(raw)));
#elif XSIMD_WITH_AVX2
  std::int32_t raw;
  std::memcpy(&raw, src, sizeof raw);
  return _mm256_cvtepi32_pd(_mm_cvtepi8_epi32(_mm_cvtsi32_si128(raw)));
#else
  alignas(kAlign) double buf[W];
  for (std::size_t q = 0; q < W; ++q) buf[q] = src[q];
  return B::load_aligned(buf);
#endif
}

// Lane mask from bit l of `bits` (lane l set when the bit is).
inline BB mask_from_bits(unsigned bits) {
  static_assert(W <= 8 * sizeof(unsigned));
#if XSIMD_WITH_AVX512F
  return BB(static_cast<__mmask8>(bits));
#else
  alignas(kAlign) bool buf[W];
  for (std::size_t q = 0; q < W; ++q) buf[q] = (bits >> q) & 1u;
  return BB::load_aligned(buf);
#endif
}

inline V3 gather3(const std::array<std::vector<double>, 3>& a, const Lanes& l) {
  return {gather(a[0], l), gather(a[1], l), gather(a[2], l)};
}
inline B load(const std::vector<double>& a, std::size_t k) { return B::load_unaligned(a.data() + k); }
inline V3 load3(const std::array<std::vector<double>, 3>& a, std::size_t k) {
  return {load(a[0], k), load(a[1], k), load(a[2], k)};
}
inline void store3(std::array<std::vector<double>, 3>& a, std::size_t k, const V3& v) {
  v.x.store_unaligned(a[0].data() + k);
  v.y.store_unaligned(a[1].data() + k);
  v.z.store_unaligned(a[2].data() + k);
}
// Lane-wise: closed ? v : open_value.
inline V3 select3(const BB& closed, const V3& v, const V3& open_value) {
  return {xsimd::select(closed, v.x, open_value.x), xsimd::select(closed, v.y, open_value.y),
          xsimd::select(closed, v.z, open_value.z)};
}
inline void store_touching(std::uint8_t* dst, const BB& closed) {
  alignas(kAlign) bool t[W];
  closed.store_aligned(t);
  for (std::size_t l = 0; l < W; ++l) dst[l] = t[l] ? 1 : 0;
}

// Pair constants straight from the material table (an array of PairConstants, six
// doubles each): lane index = 6 * pair index, one gather per field.
static_assert(std::is_standard_layout_v<PairConstants> && sizeof(PairConstants) == 6 * sizeof(double),
              "PairConstants must stay six contiguous doubles for the constant gathers");
constexpr std::int64_t kConstantsStride = 6;
// When every lane has the same type pair (always, in single-material scenes) the
// constants are broadcast instead.
inline model::simd::PairConstantsB<B> gather_constants(const PairConstants* pc, const Lanes& l) {
  bool uniform = true;
  for (std::size_t q = 1; q < W; ++q) uniform = uniform && l.idx[q] == l.idx[0];
  if (uniform) {
    const PairConstants& c = pc[l.idx[0] / kConstantsStride];
    return {B(c.Yeff), B(c.Geff), B(c.beta), B(c.mu), B(c.mu_r), B(c.eta_r)};
  }
  const double* base = reinterpret_cast<const double*>(pc);
  constexpr std::size_t d = sizeof(double);
  return {gather(base + offsetof(PairConstants, Yeff) / d, l), gather(base + offsetof(PairConstants, Geff) / d, l),
          gather(base + offsetof(PairConstants, beta) / d, l), gather(base + offsetof(PairConstants, mu) / d, l),
          gather(base + offsetof(PairConstants, mu_r) / d, l), gather(base + offsetof(PairConstants, eta_r) / d, l)};
}

// ---------------------------------------------------------------------------------
// Particle pairs
// ---------------------------------------------------------------------------------

// The packed fields of the W lanes' records, loaded as whole records and transposed
// (AVX-512: two 64-byte loads per lane, fields 0-7 and 4-11, and 8x8 transposes
// instead of one hardware gather per field; the bits are only moved). Elsewhere:
// gathers.
struct PackedState {
  B x, y, z, r, vx, vy, vz, m;  // fields 0-7
  B wx, wy, wz;                 // fields 8-10 (when Omega)
};
#if XSIMD_WITH_AVX512F
// (Masked forms for the same reason as in gather.)
inline void transpose8(const __m512d (&row)[8], __m512d (&col)[8]) {
  __m512d t[8], u[8];
  for (int q = 0; q < 4; ++q) {
    t[2 * q] = _mm512_maskz_unpacklo_pd(0xFF, row[2 * q], row[2 * q + 1]);      // c0 c2 c4 c6 of rows 2q, 2q+1
    t[2 * q + 1] = _mm512_maskz_unpackhi_pd(0xFF, row[2 * q], row[2 * q + 1]);  // c1 c3 c5 c7
  }
  const __m512i lo = _mm512_set_epi64(13, 12, 5, 4, 9, 8, 1, 0);
  const __m512i hi = _mm512_set_epi64(15, 14, 7, 6, 11, 10, 3, 2);
  for (int h = 0; h < 2; ++h) {                                                         // rows 0-3, rows 4-7
    u[4 * h + 0] = _mm512_maskz_permutex2var_pd(0xFF, t[4 * h + 0], lo, t[4 * h + 2]);  // c0 | c4
    u[4 * h + 1] = _mm512_maskz_permutex2var_pd(0xFF, t[4 * h + 0], hi, t[4 * h + 2]);  // c2 | c6
    u[4 * h + 2] = _mm512_maskz_permutex2var_pd(0xFF, t[4 * h + 1], lo, t[4 * h + 3]);  // c1 | c5
    u[4 * h + 3] = _mm512_maskz_permutex2var_pd(0xFF, t[4 * h + 1], hi, t[4 * h + 3]);  // c3 | c7
  }
  col[0] = _mm512_maskz_shuffle_f64x2(0xFF, u[0], u[4], 0x44);
  col[4] = _mm512_maskz_shuffle_f64x2(0xFF, u[0], u[4], 0xEE);
  col[2] = _mm512_maskz_shuffle_f64x2(0xFF, u[1], u[5], 0x44);
  col[6] = _mm512_maskz_shuffle_f64x2(0xFF, u[1], u[5], 0xEE);
  col[1] = _mm512_maskz_shuffle_f64x2(0xFF, u[2], u[6], 0x44);
  col[5] = _mm512_maskz_shuffle_f64x2(0xFF, u[2], u[6], 0xEE);
  col[3] = _mm512_maskz_shuffle_f64x2(0xFF, u[3], u[7], 0x44);
  col[7] = _mm512_maskz_shuffle_f64x2(0xFF, u[3], u[7], 0xEE);
}
#endif
template <bool Omega>
inline PackedState load_state(const double* pk, const Lanes& l) {
  PackedState s;
#if XSIMD_WITH_AVX512F
  static_assert(W == 8 && kPackStride == 12 && kPwx == 8 && kPtag == 11);
  __m512d row[8], col[8];
  for (std::size_t q = 0; q < 8; ++q) row[q] = _mm512_loadu_pd(pk + l.idx[q]);
  transpose8(row, col);
  s.x = col[0], s.y = col[1], s.z = col[2], s.r = col[3];
  s.vx = col[4], s.vy = col[5], s.vz = col[6], s.m = col[7];
  if constexpr (Omega) {
    for (std::size_t q = 0; q < 8; ++q) row[q] = _mm512_loadu_pd(pk + l.idx[q] + 4);  // within the record
    transpose8(row, col);
    s.wx = col[4], s.wy = col[5], s.wz = col[6];
  }
#else
  s.x = gatherp(pk, l, kPx), s.y = gatherp(pk, l, kPy), s.z = gatherp(pk, l, kPz), s.r = gatherp(pk, l, kPr);
  s.vx = gatherp(pk, l, kPvx), s.vy = gatherp(pk, l, kPvy), s.vz = gatherp(pk, l, kPvz);
  s.m = gatherp(pk, l, kPm);
  if constexpr (Omega) s.wx = gatherp(pk, l, kPwx), s.wy = gatherp(pk, l, kPwy), s.wz = gatherp(pk, l, kPwz);
#endif
  return s;
}

// Copies the particle state into the packed records (per calling thread, so separate
// Systems may evaluate concurrently; grown only when N does, never shrunk).
struct PackBuffer {
  double* data = nullptr;
  std::size_t capacity = 0;  // particles
  ~PackBuffer() { ::operator delete[](data, std::align_val_t{64}); }
};
const double* pack_particles(const Particles& p, std::int64_t parallel_min) {
  thread_local PackBuffer buf;
  const std::size_t n = p.size();
  if (n > buf.capacity) {
    ::operator delete[](buf.data, std::align_val_t{64});
    buf.data = static_cast<double*>(::operator new[](n* kPackStride * sizeof(double), std::align_val_t{64}));
    buf.capacity = n;
  }
  double* pk = buf.data;
  const std::int64_t nn = static_cast<std::int64_t>(n);
#pragma omp parallel for schedule(static) if (nn > parallel_min)
  for (std::int64_t q = 0; q < nn; ++q) {
    const std::size_t i = static_cast<std::size_t>(q);
    double* r = pk + i * kPackStride;
    r[kPx] = p.x[0][i];
    r[kPy] = p.x[1][i];
    r[kPz] = p.x[2][i];
    r[kPr] = p.radius[i];
    r[kPvx] = p.v[0][i];
    r[kPvy] = p.v[1][i];
    r[kPvz] = p.v[2][i];
    r[kPm] = p.mass[i];
    r[kPwx] = p.omega[0][i];
    r[kPwy] = p.omega[1][i];
    r[kPwz] = p.omega[2][i];
    const std::int64_t tag = static_cast<std::int64_t>(static_cast<std::uint32_t>(p.type[i])) |
                             (p.glue[i] != kFree ? kGluedTag : 0);
    std::memcpy(r + kPtag, &tag, sizeof tag);
  }
  return pk;
}

// Contacts k .. k+W-1: pair_contact lane-wise. Per lane ~ 200 flops, 7 sqrt and 9
// divisions (5 of them skipped in batches where no lane slides or caps its rolling).
template <RollingModel R, bool Friction, bool Damping>
inline void pair_batch(const double* pk, const double (&L)[3], const PairConstants* pc, std::size_t nt,
                       const KernelParams& kp, double K_r, PairList& pl, std::size_t k) {
  const double dt = kp.dt;
  const B zero(0.0);
  const V3 zero3{zero, zero, zero};
  const bool clear_open = kp.lifetime == HistoryLifetime::Contact;

  PackedLanes li, lj;
  for (std::size_t l = 0; l < W; ++l) {
    li.idx[l] = kPackStride * static_cast<std::int64_t>(pl.i[k + l]);
    lj.idx[l] = kPackStride * static_cast<std::int64_t>(pl.j[k + l]);
  }
  li.load();
  lj.load();

  // Form the partner's image first, then subtract (LIGGGHTS' rounding).
  constexpr bool kOmega = Friction || R != RollingModel::None;
  const PackedState si = load_state<kOmega>(pk, li), sj = load_state<kOmega>(pk, lj);
  const V3 xi{si.x, si.y, si.z}, xjr{sj.x, sj.y, sj.z};
  const B xj = xjr.x + load_int8(pl.image[0].data() + k) * B(L[0]);
  const B yj = xjr.y + load_int8(pl.image[1].data() + k) * B(L[1]);
  const B zj = xjr.z + load_int8(pl.image[2].data() + k) * B(L[2]);
  const V3 d{xi.x - xj, xi.y - yj, xi.z - zj};
  const B rsq = d.x * d.x + d.y * d.y + d.z * d.z;
  const B radi = si.r, radj = sj.r;
  const B radsum = radi + radj;
  const BB closed = !(rsq >= radsum * radsum);

  if (!xsimd::any(closed)) {  // all open: zeros, history per lifetime
    for (std::size_t l = 0; l < W; ++l) pl.touching[k + l] = 0;
    if (clear_open) {
      store3(pl.shear, k, zero3);
      store3(pl.roll, k, zero3);
    }
    store3(pl.force, k, zero3);
    store3(pl.torque_i, k, zero3);
    store3(pl.torque_j, k, zero3);
    return;
  }

  Lanes lc;
  unsigned glued_i = 0, glued_j = 0;
  for (std::size_t l = 0; l < W; ++l) {
    const double* ri = pk + li.idx[l];
    const double* rj = pk + lj.idx[l];
    std::int64_t tagi, tagj;
    std::memcpy(&tagi, ri + kPtag, sizeof tagi);
    std::memcpy(&tagj, rj + kPtag, sizeof tagj);
    const std::int64_t ti = tagi & 0xffffffff, tj = tagj & 0xffffffff;
    lc.idx[l] =
        kConstantsStride * static_cast<std::int64_t>(static_cast<std::size_t>(ti) * nt + static_cast<std::size_t>(tj));
    glued_i |= static_cast<unsigned>((tagi & kGluedTag) != 0) << l;
    glued_j |= static_cast<unsigned>((tagj & kGluedTag) != 0) << l;
  }
  lc.load();
  const model::simd::PairConstantsB<B> c = gather_constants(pc, lc);

  const B r = xsimd::sqrt(rsq);
  const B rinv = B(1.0) / r;
  const V3 en{d.x * rinv, d.y * rinv, d.z * rinv};
  const B deltan = radsum - r;
  const B mi = si.m, mj = sj.m;
  // A frozen or glued partner has infinite mass: m* is the other one's mass.
  B meff = mi * mj / (mi + mj);
  if (glued_i | glued_j) {
    meff = xsimd::select(mask_from_bits(glued_i), mj, meff);
    meff = xsimd::select(mask_from_bits(glued_j), mi, meff);
  }
  const B reff = radi * radj / (radi + radj);

  const V3 vi{si.vx, si.vy, si.vz}, vj{sj.vx, sj.vy, sj.vz};
  const V3 vr{vi.x - vj.x, vi.y - vj.y, vi.z - vj.z};
  const B vn = vr.x * en.x + vr.y * en.y + vr.z * en.z;
  const model::simd::NormalB<B> nm = model::simd::hertz<Damping>(c, reff, meff, deltan, vn);
  V3 F{nm.Fn * en.x, nm.Fn * en.y, nm.Fn * en.z};
  V3 ti = zero3, tj = zero3;
  V3 wi = zero3, wj = zero3;
  if constexpr (Friction || R != RollingModel::None) {
    wi = {si.wx, si.wy, si.wz};
    wj = {sj.wx, sj.wy, sj.wz};
  }
  const V3 s_old = load3(pl.shear, k);
  const V3 shear_open = clear_open ? zero3 : s_old;
  if constexpr (Friction) {
    const V3 vt{vr.x - vn * en.x, vr.y - vn * en.y, vr.z - vn * en.z};
    const B cri = radi - B(0.5) * deltan, crj = radj - B(0.5) * deltan;
    const V3 wr{(cri * wi.x + crj * wj.x) * rinv, (cri * wi.y + crj * wj.y) * rinv, (cri * wi.z + crj * wj.z) * rinv};
    const V3 vtr{vt.x - (d.z * wr.y - d.y * wr.z), vt.y - (d.x * wr.z - d.z * wr.x), vt.z - (d.y * wr.x - d.x * wr.y)};
    V3 s = s_old;
    const V3 Ft = model::simd::tangential<Damping>(s, vtr, en, dt, nm.kt, nm.gammat, c.mu, nm.Fn, kp.update_history);
    store3(pl.shear, k, select3(closed, s, shear_open));
    F.x = F.x + Ft.x;
    F.y = F.y + Ft.y;
    F.z = F.z + Ft.z;
    const V3 tor{en.y * Ft.z - en.z * Ft.y, en.z * Ft.x - en.x * Ft.z, en.x * Ft.y - en.y * Ft.x};
    ti = {flip_sign(cri) * tor.x, flip_sign(cri) * tor.y, flip_sign(cri) * tor.z};
    tj = {flip_sign(crj) * tor.x, flip_sign(crj) * tor.y, flip_sign(crj) * tor.z};
  } else if (clear_open) {
    store3(pl.shear, k, select3(closed, s_old, zero3));
  }
  const V3 M_old = load3(pl.roll, k);
  const V3 roll_open = clear_open ? zero3 : M_old;
  if constexpr (R != RollingModel::None) {
    const B Ii = mi * radi * radi, Ij = mj * radj * radj;
    const B I_r = B(kRollingInertiaFactor) * Ii * Ij / (Ii + Ij);
    const V3 wrel{wi.x - wj.x, wi.y - wj.y, wi.z - wj.z};
    V3 Mh = M_old;
    const V3 M = model::simd::rolling<R>(Mh, wrel, en, dt, K_r,
                                         model::RollingInput<B>{nm.kn, nm.kt, reff, nm.Fn, I_r, c.mu_r, c.eta_r});
    store3(pl.roll, k, select3(closed, kp.update_history ? Mh : M_old, roll_open));
    ti = {ti.x - M.x, ti.y - M.y, ti.z - M.z};
    tj = {tj.x + M.x, tj.y + M.y, tj.z + M.z};
  } else if (clear_open) {
    store3(pl.roll, k, select3(closed, M_old, zero3));
  }
  store3(pl.force, k, select3(closed, F, zero3));
  store3(pl.torque_i, k, select3(closed, ti, zero3));
  store3(pl.torque_j, k, select3(closed, tj, zero3));
  store_touching(pl.touching.data() + k, closed);
}

constexpr std::int64_t kRecordPrefetch = 2;  // batches ahead

template <RollingModel R, bool Friction, bool Damping>
void pair_loop(const Particles& p, const Domain& dom, const MaterialTable& mt, const KernelParams& kp, PairList& pl) {
  const double L[3] = {dom.length(0), dom.length(1), dom.length(2)};
  const double K_r = kp.rolling_stiffness_for(R);
  const std::size_t nt = static_cast<std::size_t>(mt.ntypes());
  const PairConstants* pc = mt.constants_data();
  const std::size_t n = pl.size();
  const std::int64_t nb = static_cast<std::int64_t>(n / W);
  const double* pk = pack_particles(p, kp.parallel_min);
  // Contacts are independent: any thread count gives the same bits.
#pragma omp parallel if (nb * static_cast <std::int64_t>(W) > kp.parallel_min)
  {
#pragma omp for schedule(static) nowait
    for (std::int64_t b = 0; b < nb; ++b) {
      // The partners' records are scattered (neighbours in space, near but not next in
      // memory): fetch those of the batch after next now, so that their loads do not
      // stall. (-17% of the run time at N = 59319, none at 2197 where they are cached;
      // the i records stream and the hardware prefetches them.) No effect on values.
      if (b + kRecordPrefetch < nb) {
        const std::uint32_t* jn = pl.j.data() + static_cast<std::size_t>(b + kRecordPrefetch) * W;
        for (std::size_t l = 0; l < W; ++l) {
          const double* r = pk + kPackStride * static_cast<std::size_t>(jn[l]);
          __builtin_prefetch(r);
          __builtin_prefetch(r + kPackStride - 1);
        }
      }
      pair_batch<R, Friction, Damping>(pk, L, pc, nt, kp, K_r, pl, static_cast<std::size_t>(b) * W);
    }
  }
  for (std::size_t k = static_cast<std::size_t>(nb) * W; k < n; ++k)
    detail::pair_contact<R, Friction, Damping>(p, L, pc, nt, kp, K_r, pl, k);
}

// ---------------------------------------------------------------------------------
// Particle-wall contacts
// ---------------------------------------------------------------------------------

// Contacts k .. k+W-1: wall_contact lane-wise. The wall's data (axis, side, position,
// velocity, material) are per lane, read in a scalar pass; particle state is gathered.
template <RollingModel R, bool Friction, bool Damping>
inline void wall_batch(const Particles& p, const std::vector<Wall>& walls, const PairConstants* pc, std::size_t nt,
                       const KernelParams& kp, double K_r, WallContactList& wl, std::size_t k) {
  const double dt = kp.dt;
  const B zero(0.0);
  const V3 zero3{zero, zero, zero};

  Lanes li, lc;
  alignas(kAlign) double xa[W], pos[W], sign[W], wv[3][W];
  unsigned upper = 0, on_axis[3] = {0, 0, 0};
  for (std::size_t l = 0; l < W; ++l) {
    const Wall& w = walls[wl.wall[k + l]];
    const std::uint32_t i = wl.i[k + l];
    li.idx[l] = i;
    lc.idx[l] = kConstantsStride *
                static_cast<std::int64_t>(static_cast<std::size_t>(p.type[i]) * nt + static_cast<std::size_t>(w.type));
    xa[l] = p.x[static_cast<std::size_t>(w.axis)][i];
    pos[l] = w.position;
    sign[l] = w.normal_sign();
    upper |= static_cast<unsigned>(w.upper) << l;
    on_axis[w.axis] |= 1u << l;
    for (int a = 0; a < 3; ++a) wv[a][l] = w.velocity[a];
  }
  li.load();
  lc.load();

  const B radi = gather(p.radius, li);
  const B bxa = B::load_aligned(xa), bpos = B::load_aligned(pos);
  const B dist = xsimd::select(mask_from_bits(upper), bpos - bxa, bxa - bpos);
  const BB closed = !(dist > radi);  // walls touch at zero overlap already
  if (!xsimd::any(closed)) {         // wall history is always reset when open
    for (std::size_t l = 0; l < W; ++l) wl.touching[k + l] = 0;
    store3(wl.shear, k, zero3);
    store3(wl.roll, k, zero3);
    store3(wl.force, k, zero3);
    store3(wl.torque, k, zero3);
    return;
  }
  const model::simd::PairConstantsB<B> c = gather_constants(pc, lc);
  const B dn = B::load_aligned(sign) * dist;  // from the contact point to the centre
  const V3 d{xsimd::select(mask_from_bits(on_axis[0]), dn, zero), xsimd::select(mask_from_bits(on_axis[1]), dn, zero),
             xsimd::select(mask_from_bits(on_axis[2]), dn, zero)};
  const B r = dist;
  const B rinv = B(1.0) / r;
  const V3 en{d.x * rinv, d.y * rinv, d.z * rinv};
  const B deltan = radi - r;
  const B mi = gather(p.mass, li);
  const B reff = radi;

  const V3 vi = gather3(p.v, li);
  const V3 vr{vi.x - B::load_aligned(wv[0]), vi.y - B::load_aligned(wv[1]), vi.z - B::load_aligned(wv[2])};
  const B vn = vr.x * en.x + vr.y * en.y + vr.z * en.z;
  const B cr = radi - B(0.5) * deltan;
  V3 wr = zero3;
  if constexpr (Friction || R != RollingModel::None) {
    const V3 wi = gather3(p.omega, li);
    wr = {cr * wi.x * rinv, cr * wi.y * rinv, cr * wi.z * rinv};
  }
  const model::simd::NormalB<B> nm = model::simd::hertz<Damping>(c, reff, mi, deltan, vn);
  V3 F{nm.Fn * en.x, nm.Fn * en.y, nm.Fn * en.z};
  V3 ti = zero3;
  if constexpr (Friction) {
    const V3 vt{vr.x - vn * en.x, vr.y - vn * en.y, vr.z - vn * en.z};
    const V3 vtr{vt.x - (d.z * wr.y - d.y * wr.z), vt.y - (d.x * wr.z - d.z * wr.x), vt.z - (d.y * wr.x - d.x * wr.y)};
    V3 s = load3(wl.shear, k);
    const V3 Ft = model::simd::tangential<Damping>(s, vtr, en, dt, nm.kt, nm.gammat, c.mu, nm.Fn, kp.update_history);
    store3(wl.shear, k, select3(closed, s, zero3));
    F = {F.x + Ft.x, F.y + Ft.y, F.z + Ft.z};
    const V3 tor{en.y * Ft.z - en.z * Ft.y, en.z * Ft.x - en.x * Ft.z, en.x * Ft.y - en.y * Ft.x};
    ti = {flip_sign(cr) * tor.x, flip_sign(cr) * tor.y, flip_sign(cr) * tor.z};
  } else {
    store3(wl.shear, k, select3(closed, load3(wl.shear, k), zero3));
  }
  const V3 M_old = load3(wl.roll, k);
  if constexpr (R != RollingModel::None) {
    // Rolling against a wall sees w_i (r_i - delta/2) / (r_i - delta) (LIGGGHTS quirk).
    const B I_r = B(kRollingInertiaFactor) * mi * radi * radi;
    V3 Mh = M_old;
    const V3 M = model::simd::rolling<R>(Mh, wr, en, dt, K_r,
                                         model::RollingInput<B>{nm.kn, nm.kt, reff, nm.Fn, I_r, c.mu_r, c.eta_r});
    store3(wl.roll, k, select3(closed, kp.update_history ? Mh : M_old, zero3));
    ti = {ti.x - M.x, ti.y - M.y, ti.z - M.z};
  } else {
    store3(wl.roll, k, select3(closed, M_old, zero3));
  }
  store3(wl.force, k, select3(closed, F, zero3));
  store3(wl.torque, k, select3(closed, ti, zero3));
  store_touching(wl.touching.data() + k, closed);
}

template <RollingModel R, bool Friction, bool Damping>
void wall_loop(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt, const KernelParams& kp,
               WallContactList& wl) {
  const double K_r = kp.rolling_stiffness_for(R);
  const std::size_t nt = static_cast<std::size_t>(mt.ntypes());
  const PairConstants* pc = mt.constants_data();
  const std::size_t n = wl.size();
  const std::int64_t nb = static_cast<std::int64_t>(n / W);
#pragma omp parallel for schedule(static) if (nb * static_cast <std::int64_t>(W) > kp.parallel_min)
  for (std::int64_t b = 0; b < nb; ++b)
    wall_batch<R, Friction, Damping>(p, walls, pc, nt, kp, K_r, wl, static_cast<std::size_t>(b) * W);
  for (std::size_t k = static_cast<std::size_t>(nb) * W; k < n; ++k)
    detail::wall_contact<R, Friction, Damping>(p, walls, mt, kp, K_r, wl, k);
}

void pair_forces(const Particles& p, const Domain& dom, const MaterialTable& mt, const KernelParams& kp, PairList& pl) {
  detail::dispatch_model(kp, [&]<RollingModel R, bool Fr, bool Da>() { pair_loop<R, Fr, Da>(p, dom, mt, kp, pl); });
}

void wall_forces(const Particles& p, const std::vector<Wall>& walls, const MaterialTable& mt, const KernelParams& kp,
                 WallContactList& wl) {
  detail::dispatch_model(kp, [&]<RollingModel R, bool Fr, bool Da>() { wall_loop<R, Fr, Da>(p, walls, mt, kp, wl); });
}

}  // namespace

SimdKernels kernels() {
  return SimdKernels{xsimd::default_arch::name(), xsimd::batch<double>::size, &pair_forces, &wall_forces};
}

}  // namespace qs::simd_level::QS_KERNEL_ARCH_NS
