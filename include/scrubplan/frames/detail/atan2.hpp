// scrubplan/frames/detail/atan2.hpp — atan2 for the planner's hot paths (closed-form IK, RPY).
//
// glibc's atan2 costs ≈ 20 ns a call on the development machines (≈ 33 ns when each call waits
// for the previous one; it saves and restores the rounding mode), and the frame → joints path
// makes about nine calls per sample (six in the IK, three in the RPY): 12–14 % of its time in a
// profile. This one takes ≈ 11 ns (≈ 29 ns chained; 2¹⁴ random directions, interleaved with glibc,
// min of 400 rounds) and stays within 2 ulp of the exact value for finite arguments (worst seen
// 1.9 ulp; tests/test_atan2.cpp measures it against long double on ≈ 3 million inputs).
//
// Method. With a = |x|, b = |y|, m = min(a, b), M = max(a, b), t = m / M ∈ [0, 1]:
//   atan t = P(t)                        for t < 1/2,
//   atan t = π/4 + P((m − M) / (m + M))  above (the argument stays in [−1/3, 0], and m − M is
//                                        exact there, so only two roundings reach P's argument),
// P(w) = w + w·z·Q(z), z = w², Q of degree 12: the Chebyshev fit of (atan √z − √z)/z^{3/2} on
// [0, 1/4] (scripts/fit_atan2.py, mpmath; its error 3.8e-18 in Q, 1e-18 relative in P).
// Then π/2 − r when b > a, π − r when x < 0, and the sign of y. π/4, π/2 and π are added as a
// double plus its remainder, so that the sums lose no more than their last rounding.
// Zeros, infinities and NaN (and |x| + |y| beyond the largest double) go to std::atan2, so the
// special cases are exactly the standard's.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

// (Nested namespaces spelled out: pmccabe, the function-size check, does not parse
// `namespace a::b {` and would skip every function in the file.)
namespace scrubplan {
namespace detail {

inline double atan_kernel(double w) {
  // Q's coefficients, constant term first (scripts/fit_atan2.py).
  constexpr double c0 = -0.33333333333333332955, c1 = 0.19999999999999487945,
                   c2 = -0.14285714285599187982, c3 = 0.11111111100917375127,
                   c4 = -0.090909086203225222475, c5 = 0.076922947125402844808,
                   c6 = -0.066664356772359478186, c7 = 0.058795784295824248582,
                   c8 = -0.052400995079947131128, c9 = 0.046280248685701532364,
                   c10 = -0.038066536720573659072, c11 = 0.025006503566489507529,
                   c12 = -0.0092157920470898591016;
  // Estrin's scheme: a short dependency chain.
  const double z = w * w, z2 = z * z, z4 = z2 * z2, z8 = z4 * z4;
  const double q0 = (c0 + c1 * z) + (c2 + c3 * z) * z2;
  const double q1 = (c4 + c5 * z) + (c6 + c7 * z) * z2;
  const double q2 = (c8 + c9 * z) + (c10 + c11 * z) * z2;
  const double q = (q0 + q1 * z4) + (q2 + c12 * z4) * z8;
  return w + w * (z * q);
}

// An all-ones or all-zeros 64-bit mask from a comparison, without a branch.
#if defined(__SSE2__)
struct Mask {
  __m128d k;
  double and_(double v) const { return _mm_cvtsd_f64(_mm_and_pd(k, _mm_set_sd(v))); }
  // −v where the mask is set, v elsewhere.
  double negate(double v) const {
    return _mm_cvtsd_f64(_mm_xor_pd(_mm_and_pd(k, _mm_set_sd(-0.0)), _mm_set_sd(v)));
  }
};
inline Mask mask_ge(double a, double b) {
  return {_mm_cmpge_sd(_mm_set_sd(a), _mm_set_sd(b))};
}
inline Mask mask_gt(double a, double b) {
  return {_mm_cmpgt_sd(_mm_set_sd(a), _mm_set_sd(b))};
}
#else
struct Mask {
  std::uint64_t k;
  double and_(double v) const {
    std::uint64_t u;
    std::memcpy(&u, &v, sizeof u);
    u &= k;
    std::memcpy(&v, &u, sizeof u);
    return v;
  }
  double negate(double v) const {
    std::uint64_t u;
    std::memcpy(&u, &v, sizeof u);
    u ^= k & (std::uint64_t(1) << 63);
    std::memcpy(&v, &u, sizeof u);
    return v;
  }
};
inline Mask mask_ge(double a, double b) {
  return {std::uint64_t(0) - std::uint64_t(a >= b)};
}
inline Mask mask_gt(double a, double b) {
  return {std::uint64_t(0) - std::uint64_t(a > b)};
}
#endif

/// atan2(y, x) in (−π, π], within 2 ulp (see the file comment); the standard's special cases.
inline double atan2(double y, double x) {
  constexpr double pi_4_hi = 0.7853981633974483, pi_4_lo = 3.061616997868383e-17;
  constexpr double pi_2_hi = 1.5707963267948966, pi_2_lo = 6.123233995736766e-17;
  constexpr double pi_hi = 3.141592653589793, pi_lo = 1.2246467991473532e-16;
  const double a = std::abs(x), b = std::abs(y);
  const double sum = a + b;
  // Not (finite and not both zero): NaN fails both comparisons.
  if (!(sum > 0) || !(sum <= std::numeric_limits<double>::max())) return std::atan2(y, x);
  // Branch-free (the octant of a random direction is unpredictable, and compilers turn
  // selects of constants back into branches): each condition is a bit mask k, and each step
  // r ← (k & h) + ±(r − (k & l)) is exact where it does not apply.
  const double m = std::min(a, b), M = std::max(a, b);
  // Above t = 1/2, m − M is exact (Sterbenz: M/2 ≤ m ≤ M), and m + M is the sum.
  const Mask high = mask_ge(m, 0.5 * M);
  double r = atan_kernel((m - high.and_(M)) / (M + high.and_(m)));
  r = high.and_(pi_4_hi) + (r + high.and_(pi_4_lo));
  const Mask swap = mask_gt(b, a);
  r = swap.and_(pi_2_hi) + swap.negate(r - swap.and_(pi_2_lo));
  const Mask left = mask_gt(0.0, x);
  r = left.and_(pi_hi) + left.negate(r - left.and_(pi_lo));
  return std::copysign(r, y);
}

#if defined(__SSE2__)
// atan_kernel on two lanes: the same operations in the same order, so each lane is bit for bit
// the scalar kernel's.
inline __m128d atan_kernel_pd(__m128d w) {
  const auto c = [](double v) { return _mm_set1_pd(v); };
  const __m128d z = _mm_mul_pd(w, w), z2 = _mm_mul_pd(z, z), z4 = _mm_mul_pd(z2, z2),
                z8 = _mm_mul_pd(z4, z4);
  const auto lin = [&](double a, double b) { return _mm_add_pd(c(a), _mm_mul_pd(c(b), z)); };
  const __m128d q0 =
      _mm_add_pd(lin(-0.33333333333333332955, 0.19999999999999487945),
                 _mm_mul_pd(lin(-0.14285714285599187982, 0.11111111100917375127), z2));
  const __m128d q1 =
      _mm_add_pd(lin(-0.090909086203225222475, 0.076922947125402844808),
                 _mm_mul_pd(lin(-0.066664356772359478186, 0.058795784295824248582), z2));
  const __m128d q2 =
      _mm_add_pd(lin(-0.052400995079947131128, 0.046280248685701532364),
                 _mm_mul_pd(lin(-0.038066536720573659072, 0.025006503566489507529), z2));
  const __m128d q =
      _mm_add_pd(_mm_add_pd(q0, _mm_mul_pd(q1, z4)),
                 _mm_mul_pd(_mm_add_pd(q2, _mm_mul_pd(c(-0.0092157920470898591016), z4)), z8));
  return _mm_add_pd(w, _mm_mul_pd(w, _mm_mul_pd(z, q)));
}
#endif

/// atan2 of two independent pairs at once, (y0, x0) → r0 and (y1, x1) → r1: each bit for bit
/// atan2() above (its operations on two SSE2 lanes; the standard's special cases by the scalar
/// function), at about the cost of one call.
inline void atan2_pair(double y0, double x0, double y1, double x1, double& r0, double& r1) {
#if defined(__SSE2__)
  const __m128d y = _mm_set_pd(y1, y0), x = _mm_set_pd(x1, x0);
  const __m128d sign = _mm_set1_pd(-0.0);
  const __m128d a = _mm_andnot_pd(sign, x), b = _mm_andnot_pd(sign, y);
  const __m128d sum = _mm_add_pd(a, b);
  // Both lanes finite and not both zero (NaN fails both comparisons), else the scalar path.
  const __m128d fine =
      _mm_and_pd(_mm_cmpgt_pd(sum, _mm_setzero_pd()),
                 _mm_cmple_pd(sum, _mm_set1_pd(std::numeric_limits<double>::max())));
  if (_mm_movemask_pd(fine) != 3) {
    r0 = atan2(y0, x0);
    r1 = atan2(y1, x1);
    return;
  }
  const auto c = [](double v) { return _mm_set1_pd(v); };
  const auto negate = [&](__m128d k, __m128d v) { return _mm_xor_pd(_mm_and_pd(k, sign), v); };
  const __m128d m = _mm_min_pd(a, b), M = _mm_max_pd(a, b);
  const __m128d high = _mm_cmpge_pd(m, _mm_mul_pd(c(0.5), M));
  __m128d r = atan_kernel_pd(
      _mm_div_pd(_mm_sub_pd(m, _mm_and_pd(high, M)), _mm_add_pd(M, _mm_and_pd(high, m))));
  r = _mm_add_pd(_mm_and_pd(high, c(0.7853981633974483)),
                 _mm_add_pd(r, _mm_and_pd(high, c(3.061616997868383e-17))));
  const __m128d swap = _mm_cmpgt_pd(b, a);
  r = _mm_add_pd(_mm_and_pd(swap, c(1.5707963267948966)),
                 negate(swap, _mm_sub_pd(r, _mm_and_pd(swap, c(6.123233995736766e-17)))));
  const __m128d left = _mm_cmpgt_pd(_mm_setzero_pd(), x);
  r = _mm_add_pd(_mm_and_pd(left, c(3.141592653589793)),
                 negate(left, _mm_sub_pd(r, _mm_and_pd(left, c(1.2246467991473532e-16)))));
  r = _mm_or_pd(_mm_andnot_pd(sign, r), _mm_and_pd(sign, y));  // copysign(r, y)
  r0 = _mm_cvtsd_f64(r);
  r1 = _mm_cvtsd_f64(_mm_unpackhi_pd(r, r));
#else
  r0 = atan2(y0, x0);
  r1 = atan2(y1, x1);
#endif
}

/// The same for any scalar: double by the kernel above, others by std::atan2.
template <typename Scalar>
Scalar atan2(Scalar y, Scalar x) {
  return std::atan2(y, x);
}
template <>
inline double atan2<double>(double y, double x) {
  return atan2(y, x);
}
template <typename Scalar>
void atan2_pair(Scalar y0, Scalar x0, Scalar y1, Scalar x1, Scalar& r0, Scalar& r1) {
  r0 = std::atan2(y0, x0);
  r1 = std::atan2(y1, x1);
}
template <>
inline void atan2_pair<double>(double y0, double x0, double y1, double x1, double& r0, double& r1) {
  atan2_pair(y0, x0, y1, x1, r0, r1);
}

}  // namespace detail
}  // namespace scrubplan
