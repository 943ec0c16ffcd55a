// scrubplan/surface/detail/dense_row_kernels.hpp — the row kernels of the smoothed dense dual
// triangulation (surface/dense_normals.hpp), generic over the vector layer of
// surface/detail/dense_simd.hpp: the conversion of a cloud row and its horizontal box sums
// (hbox_row), the vertical sums and means (vmean_row), the four-triangle normals of a smoothed
// row (dual_row), and the three bundled per instruction set (DenseRowKernels,
// DenseRowKernelsAvx2).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "scrubplan/surface/detail/dense_simd.hpp"

namespace scrubplan {
namespace detail {

// The kernel templates below are instantiated for SimdAvx2 without the target attribute, which
// GCC warns about (-Wpsabi: a 256-bit value passed to or returned from such a function uses
// another ABI); they are only ever inlined into the SCRUBPLAN_AVX2_ENTRY functions, where no
// such call remains (tests/test_normals.cpp compares the paths bit for bit).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

#if defined(__GNUC__) || defined(__clang__)
#define SCRUBPLAN_DENSE_INLINE inline __attribute__((always_inline))
#else
#define SCRUBPLAN_DENSE_INLINE inline
#endif

// How far ahead (bytes) the row conversion prefetches the cloud (0 = off): ≈ 10 % on the
// bench machine, whose hardware prefetch alone left the conversion waiting on the cloud's loads.
#ifndef SCRUBPLAN_DENSE_PREFETCH
#define SCRUBPLAN_DENSE_PREFETCH 4096
#endif

inline unsigned popcount8(unsigned v) {
  static constexpr std::uint8_t bits[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
  return bits[v & 15U] + bits[(v >> 4) & 15U];
}

// Converts points p[0..V::N) into the padded input row (x, y, z, then the mask: 1 = valid;
// invalid points have coordinates 0). Validity is tested after the conversion (a NaN or an
// infinity makes (x−x)+(y−y)+(z−z) NaN), so a double beyond the float range is invalid too.
template <typename V, typename Scalar>
SCRUBPLAN_DENSE_INLINE void convert_points(const Eigen::Matrix<Scalar, 3, 1>* p, float* ix,
                                           float* iy, float* iz, float* im) {
  typename V::R x, y, z;
  V::load_points(p, x, y, z);
  const auto t = V::add(V::add(V::sub(x, x), V::sub(y, y)), V::sub(z, z));
  const auto ok = V::cmpeq(t, V::set1(0.0f));
  V::store(ix, V::and_(ok, x));
  V::store(iy, V::and_(ok, y));
  V::store(iz, V::and_(ok, z));
  V::store(im, V::and_(ok, V::set1(1.0f)));
}

// The horizontal sums of hbox_row over `k` taps (K: the same known at compile time, or 0).
template <typename V, std::size_t K>
SCRUBPLAN_DENSE_INLINE void hbox_sums(const float* in, std::size_t is, std::size_t s,
                                      std::size_t first, std::size_t k, std::size_t np,
                                      float* const (&h)[5]) {
  const std::size_t taps = K > 0 ? K : k;
  for (std::size_t j = 0; j < np; j += V::N) {
    for (std::size_t c = 0; c < 4; ++c) {
      const float* b = in + c * is + first + j;
      auto acc = V::load(b);
      for (std::size_t d = 1; d < taps; ++d) acc = V::add(acc, V::load(b + d));
      V::store(h[c] + j, acc);
    }
    V::store(h[4] + j, V::load(in + 3 * is + first + j + s));
  }
}

// One input row into horizontal box sums. `p`: the row's in_w points from the first input
// column; `in`: the padded input row, 4 channels `is` apart, the points at entry s + j (the other
// entries stay 0). Box sum j (j < n, rounded up to whole vectors) is Σ entries first + j ..
// first + j + 2s (the window of smoothed column j); h[4] gets the centre's mask (0 past n).
template <typename V, typename Scalar>
void hbox_row(const Eigen::Matrix<Scalar, 3, 1>* p, std::size_t in_w, float* in, std::size_t is,
              std::size_t s, std::size_t first, std::size_t n, float* const (&h)[5]) {
  constexpr std::size_t N = V::N;
  float *ix = in + s, *iy = ix + is, *iz = iy + is, *im = iz + is;
  std::size_t j = 0;
  for (; j + N <= in_w; j += N) {
#if SCRUBPLAN_DENSE_PREFETCH > 0 && (defined(__GNUC__) || defined(__clang__))
    const char* ahead = reinterpret_cast<const char*>(p + j) + SCRUBPLAN_DENSE_PREFETCH;
    for (std::size_t b = 0; b < N * sizeof(*p); b += 64) __builtin_prefetch(ahead + b);
#endif
    convert_points<V>(p + j, ix + j, iy + j, iz + j, im + j);
  }
  for (; j < in_w; ++j) convert_points<SimdScalar>(p + j, ix + j, iy + j, iz + j, im + j);
  const std::size_t k = 2 * s + 1, np = (n + N - 1) / N * N;
  switch (k) {  // the common window widths with the taps unrolled
    case 3:
      hbox_sums<V, 3>(in, is, s, first, k, np, h);
      break;
    case 5:
      hbox_sums<V, 5>(in, is, s, first, k, np, h);
      break;
    case 9:
      hbox_sums<V, 9>(in, is, s, first, k, np, h);
      break;
    default:
      hbox_sums<V, 0>(in, is, s, first, k, np, h);
  }
  for (j = n; j < np; ++j) h[4][j] = 0.0f;
}

// The vertical sums and means of vmean_row over nq rows (NQ: the same known, or 0).
template <typename V, std::size_t NQ>
SCRUBPLAN_DENSE_INLINE void vmean_rows(const float* const* rows, std::size_t K1, std::size_t nq,
                                       const float* centre, std::size_t n, float* sx, float* sy,
                                       float* sz) {
  constexpr std::size_t N = V::N;
  const std::size_t m = NQ > 0 ? NQ : nq;
  const auto zero = V::set1(0.0f), one = V::set1(1.0f);
  const auto nan = V::set1(std::numeric_limits<float>::quiet_NaN());
  for (std::size_t j = 0; j < n; j += N) {
    typename V::R acc[4];
    for (std::size_t c = 0; c < 4; ++c) {
      const float* const* rc = rows + c * K1;
      acc[c] = V::load(rc[0] + j);
      for (std::size_t q = 1; q < m; ++q) acc[c] = V::add(acc[c], V::load(rc[q] + j));
    }
    const auto ok = V::cmpgt(V::load(centre + j), zero);
    const auto cnt = V::or_(V::and_(ok, acc[3]), V::andnot(ok, one));
    const auto inv = V::and_(ok, V::div(one, cnt));
    V::store(sx + j, V::mul(acc[0], inv));
    V::store(sy + j, V::mul(acc[1], inv));
    V::store(sz + j, V::or_(V::and_(ok, V::mul(acc[2], inv)), V::andnot(ok, nan)));
  }
}

// The vertical sums of nq box-sum rows (rows[c·K1 + q]: channel c of row q) and the means at the
// entries whose centre mask is set; the others become invalid: x = y = 0 and z = NaN, so that
// every depth comparison with them fails (the normal kernel needs no mask).
template <typename V>
void vmean_row(const float* const* rows, std::size_t K1, std::size_t nq, const float* centre,
               std::size_t n, float* sx, float* sy, float* sz) {
  switch (nq) {  // the common window heights with the rows unrolled
    case 3:
      vmean_rows<V, 3>(rows, K1, nq, centre, n, sx, sy, sz);
      break;
    case 5:
      vmean_rows<V, 5>(rows, K1, nq, centre, n, sx, sy, sz);
      break;
    case 9:
      vmean_rows<V, 9>(rows, K1, nq, centre, n, sx, sy, sz);
      break;
    default:
      vmean_rows<V, 0>(rows, K1, nq, centre, n, sx, sy, sz);
  }
}

// One row of the smoothed four-triangle normals. p*, u*, d*: the smoothed centre row and the
// rows `r` up and down, entry j the window's pixel j (padded rows: p[j ± r] exist, and whole
// vectors past n). Invalid entries have z = NaN (see vmean_row).
struct DualRowArgs {
  const float *px, *py, *pz, *ux, *uy, *uz, *dx, *dy, *dz;
  std::size_t r, n;
  float jump_abs, jump_rel, vx, vy, vz;
};

// The unit normal toward the viewpoint (0 where none), the triangle count (0 where none) and
// the lanes of valid pixels without a normal, for entries j .. j + V::N.
template <typename V>
SCRUBPLAN_DENSE_INLINE void dual_group(const DualRowArgs& a, std::size_t j, typename V::R (&nrm)[3],
                                       typename V::R& used_ok, typename V::R& lost) {
  using R = typename V::R;
  const std::size_t r = a.r;
  const R zero = V::set1(0.0f), one = V::set1(1.0f);
  const R Px = V::load(a.px + j), Py = V::load(a.py + j), Pz = V::load(a.pz + j);
  const R bound = V::add(V::set1(a.jump_abs), V::mul(V::set1(a.jump_rel), Pz));
  const R abs_mask = V::set1(SimdScalar::from_bits(0x7fffffffU));
  // Neighbour offsets from P, zero where the neighbour is invalid or across a depth jump.
  const auto take = [&](const float* qx, const float* qy, const float* qz, R& ox, R& oy, R& oz,
                        R& hk) {
    const R Qz = V::load(qz + j);
    // Invalid entries (and an invalid P) have z = NaN: the comparison fails, no mask needed.
    const R h = V::cmple(V::and_(V::sub(Pz, Qz), abs_mask), bound);
    ox = V::and_(h, V::sub(V::load(qx + j), Px));
    oy = V::and_(h, V::sub(V::load(qy + j), Py));
    oz = V::and_(h, V::sub(Qz, Pz));
    hk = V::and_(h, one);
  };
  R ax, ay, az, bx, by, bz, cx, cy, cz, ex, ey, ez, h0, h1, h2, h3;
  take(a.px + r, a.py + r, a.pz + r, ax, ay, az, h0);
  take(a.ux, a.uy, a.uz, bx, by, bz, h1);
  take(a.px - r, a.py - r, a.pz - r, cx, cy, cz, h2);
  take(a.dx, a.dy, a.dz, ex, ey, ez, h3);
  // Σ d_k × d_{k+1} over R, U, L, D (cyclic) = (d_R − d_L) × (d_U − d_D), an identity of the
  // cross product that holds whichever offsets are zero.
  const R hx = V::sub(ax, cx), hy = V::sub(ay, cy), hz = V::sub(az, cz);
  const R gx = V::sub(bx, ex), gy = V::sub(by, ey), gz = V::sub(bz, ez);
  const R sx = V::sub(V::mul(hy, gz), V::mul(hz, gy));
  const R sy = V::sub(V::mul(hz, gx), V::mul(hx, gz));
  const R sz = V::sub(V::mul(hx, gy), V::mul(hy, gx));
  // Consecutive used pairs: h0h1 + h1h2 + h2h3 + h3h0 = (h0 + h2)(h1 + h3).
  const R used = V::mul(V::add(h0, h2), V::add(h1, h3));
  const R len2 = V::add(V::add(V::mul(sx, sx), V::mul(sy, sy)), V::mul(sz, sz));
  const R ok = V::and_(
      V::cmpgt(used, zero),
      V::and_(V::cmpgt(len2, zero), V::cmple(len2, V::set1(std::numeric_limits<float>::max()))));
  const R safe = V::or_(V::and_(ok, len2), V::andnot(ok, one));
  const R inv = V::div(one, V::sqrt(safe));
  const R toward =
      V::add(V::add(V::mul(sx, V::sub(V::set1(a.vx), Px)), V::mul(sy, V::sub(V::set1(a.vy), Py))),
             V::mul(sz, V::sub(V::set1(a.vz), Pz)));
  const R sign = V::set1(SimdScalar::from_bits(0x80000000U));
  const R k = V::xor_(inv, V::and_(V::cmplt(toward, zero), sign));
  nrm[0] = V::and_(ok, V::mul(sx, k));
  nrm[1] = V::and_(ok, V::mul(sy, k));
  nrm[2] = V::and_(ok, V::mul(sz, k));
  used_ok = V::and_(ok, used);
  lost = V::andnot(ok, V::cmpord(Pz, Pz));
}

// dual_group over the row, written straight into the output points and count bytes; returns
// how many valid pixels got no normal.
template <typename V, typename Out>
std::size_t dual_row(const DualRowArgs& a, Eigen::Matrix<Out, 3, 1>* normals, std::uint8_t* count) {
  constexpr std::size_t N = V::N;
  using R = typename V::R;
  std::size_t j = 0, missing = 0;
  R nrm[3], c, lost;
  for (; j + N <= a.n; j += N) {
    dual_group<V>(a, j, nrm, c, lost);
    V::store_points(normals + j, nrm[0], nrm[1], nrm[2]);
    V::store_counts(count + j, c);
    missing += popcount8(V::movemask(lost));
  }
  if (j < a.n) {  // the last, partial vector (the rows are padded): lane by lane
    dual_group<V>(a, j, nrm, c, lost);
    float t[4][N];
    V::store(t[0], nrm[0]);
    V::store(t[1], nrm[1]);
    V::store(t[2], nrm[2]);
    V::store(t[3], c);
    const unsigned lost_bits = V::movemask(lost);
    for (std::size_t i = 0; j + i < a.n; ++i) {
      normals[j + i] = Eigen::Matrix<Out, 3, 1>(Out(t[0][i]), Out(t[1][i]), Out(t[2][i]));
      count[j + i] = static_cast<std::uint8_t>(t[3][i]);
      missing += (lost_bits >> i) & 1U;
    }
  }
  return missing;
}

// The three row kernels of one instruction set.
template <typename V>
struct DenseRowKernels {
  template <typename Scalar>
  static void hbox(const Eigen::Matrix<Scalar, 3, 1>* p, std::size_t in_w, float* in,
                   std::size_t is, std::size_t s, std::size_t first, std::size_t n,
                   float* const (&h)[5]) {
    hbox_row<V>(p, in_w, in, is, s, first, n, h);
  }
  static void vmean(const float* const* rows, std::size_t K1, std::size_t nq, const float* centre,
                    std::size_t n, float* sx, float* sy, float* sz) {
    vmean_row<V>(rows, K1, nq, centre, n, sx, sy, sz);
  }
  template <typename Out>
  static std::size_t dual(const DualRowArgs& a, Eigen::Matrix<Out, 3, 1>* normals,
                          std::uint8_t* count) {
    return dual_row<V>(a, normals, count);
  }
};

#if SCRUBPLAN_DENSE_AVX2
struct DenseRowKernelsAvx2 {
  template <typename Scalar>
  SCRUBPLAN_AVX2_ENTRY static void hbox(const Eigen::Matrix<Scalar, 3, 1>* p, std::size_t in_w,
                                        float* in, std::size_t is, std::size_t s, std::size_t first,
                                        std::size_t n, float* const (&h)[5]) {
    hbox_row<SimdAvx2>(p, in_w, in, is, s, first, n, h);
  }
  SCRUBPLAN_AVX2_ENTRY static void vmean(const float* const* rows, std::size_t K1, std::size_t nq,
                                         const float* centre, std::size_t n, float* sx, float* sy,
                                         float* sz) {
    vmean_row<SimdAvx2>(rows, K1, nq, centre, n, sx, sy, sz);
  }
  template <typename Out>
  SCRUBPLAN_AVX2_ENTRY static std::size_t dual(const DualRowArgs& a,
                                               Eigen::Matrix<Out, 3, 1>* normals,
                                               std::uint8_t* count) {
    return dual_row<SimdAvx2>(a, normals, count);
  }
};
#endif

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

}  // namespace detail
}  // namespace scrubplan
