// scrubplan/surface/detail/dense_simd.hpp — the vector layer of the smoothed dense normals
// (surface/dense_normals.hpp): one struct of lane-wise float operations per instruction set
// (SimdScalar, SimdSse2, SimdAvx2) and the choice among them at run time (DenseSimd).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
// The smoothed dense path also has AVX2 kernels, chosen at run time when the CPU has AVX2
// (target attributes: the build needs no -m flags). GCC only, and only when optimizing: the
// kernel templates are shared with the baseline instruction sets and reach AVX2 code by being
// inlined into AVX2 entry points, which Clang rejects (256-bit values in baseline functions) and
// GCC does not do without optimization (it then passes them between functions of different
// targets incompatibly). Off where SCRUBPLAN_DENSE_AVX2 is defined to 0.
#ifndef SCRUBPLAN_DENSE_AVX2
#if defined(__SSE2__) && defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && \
    defined(__OPTIMIZE__)
#define SCRUBPLAN_DENSE_AVX2 1
#else
#define SCRUBPLAN_DENSE_AVX2 0
#endif
#endif
#if SCRUBPLAN_DENSE_AVX2
#include <immintrin.h>
#endif

namespace scrubplan {
namespace detail {

// The smoothed path's vector operations, one struct per instruction set with the same members:
// R (a register of N floats; comparisons return lane masks, all bits set or clear), the lane-wise
// IEEE arithmetic, loads of N points into x, y, z registers and stores of N normals and counts.
// Only correctly rounded operations (no fused multiply-add, no approximate reciprocals), so the
// three give bit-identical results: SimdScalar on any target (and for the row tails), SimdSse2 on
// x86-64, SimdAvx2 where the CPU has AVX2 (selected at run time; the build needs no -m flags).
struct SimdScalar {
  using R = float;
  static constexpr std::size_t N = 1;
  static std::uint32_t bits(float a) {
    std::uint32_t u;
    std::memcpy(&u, &a, sizeof u);
    return u;
  }
  static float from_bits(std::uint32_t u) {
    float a;
    std::memcpy(&a, &u, sizeof a);
    return a;
  }
  static R lanes(bool b) { return from_bits(b ? 0xffffffffU : 0U); }
  static R load(const float* p) { return *p; }
  static void store(float* p, R a) { *p = a; }
  static R set1(float a) { return a; }
  static R add(R a, R b) { return a + b; }
  static R sub(R a, R b) { return a - b; }
  static R mul(R a, R b) { return a * b; }
  static R div(R a, R b) { return a / b; }
  static R sqrt(R a) { return std::sqrt(a); }
  static R and_(R a, R b) { return from_bits(bits(a) & bits(b)); }
  static R andnot(R a, R b) { return from_bits(~bits(a) & bits(b)); }  // ~a & b
  static R or_(R a, R b) { return from_bits(bits(a) | bits(b)); }
  static R xor_(R a, R b) { return from_bits(bits(a) ^ bits(b)); }
  static R cmple(R a, R b) { return lanes(a <= b); }
  static R cmplt(R a, R b) { return lanes(a < b); }
  static R cmpgt(R a, R b) { return lanes(a > b); }
  static R cmpeq(R a, R b) { return lanes(a == b); }
  static R cmpord(R a, R b) { return lanes(!std::isnan(a) && !std::isnan(b)); }
  static unsigned movemask(R a) { return bits(a) >> 31; }
  template <typename Scalar>
  static void load_points(const Eigen::Matrix<Scalar, 3, 1>* p, R& x, R& y, R& z) {
    x = static_cast<float>(p->x());
    y = static_cast<float>(p->y());
    z = static_cast<float>(p->z());
  }
  template <typename Out>
  static void store_points(Eigen::Matrix<Out, 3, 1>* dst, R x, R y, R z) {
    *dst = Eigen::Matrix<Out, 3, 1>(Out(x), Out(y), Out(z));
  }
  static void store_counts(std::uint8_t* dst, R c) { *dst = static_cast<std::uint8_t>(c); }
};

#if defined(__SSE2__)
// Four points x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3 (f0, f1, f2) into x, y, z registers.
inline void soa_from_aos(__m128 f0, __m128 f1, __m128 f2, __m128& x, __m128& y, __m128& z) {
  const __m128 x23 = _mm_shuffle_ps(f1, f2, _MM_SHUFFLE(0, 1, 0, 2));  // x2 _ x3 _
  x = _mm_shuffle_ps(f0, x23, _MM_SHUFFLE(2, 0, 3, 0));
  const __m128 y01 = _mm_shuffle_ps(f0, f1, _MM_SHUFFLE(0, 0, 0, 1));  // y0 _ y1 _
  const __m128 y23 = _mm_shuffle_ps(f1, f2, _MM_SHUFFLE(0, 2, 0, 3));  // y2 _ y3 _
  y = _mm_shuffle_ps(y01, y23, _MM_SHUFFLE(2, 0, 2, 0));
  const __m128 z01 = _mm_shuffle_ps(f0, f1, _MM_SHUFFLE(0, 1, 0, 2));  // z0 _ z1 _
  const __m128 z23 = _mm_shuffle_ps(f2, f2, _MM_SHUFFLE(0, 3, 0, 0));  // z2 _ z3 _
  z = _mm_shuffle_ps(z01, z23, _MM_SHUFFLE(2, 0, 2, 0));
}

// The inverse: x, y, z registers of four points into x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3.
inline void aos_from_soa(__m128 x, __m128 y, __m128 z, __m128& o0, __m128& o1, __m128& o2) {
  const __m128 xy01 = _mm_unpacklo_ps(x, y), xy23 = _mm_unpackhi_ps(x, y);
  const __m128 t = _mm_shuffle_ps(z, xy01, _MM_SHUFFLE(3, 2, 1, 0));  // z0 z1 x1 y1
  o0 = _mm_shuffle_ps(xy01, t, _MM_SHUFFLE(2, 0, 1, 0));
  o1 = _mm_shuffle_ps(t, xy23, _MM_SHUFFLE(1, 0, 1, 3));
  const __m128 w = _mm_shuffle_ps(z, xy23, _MM_SHUFFLE(3, 2, 3, 2));  // z2 z3 x3 y3
  o2 = _mm_shuffle_ps(w, w, _MM_SHUFFLE(1, 3, 2, 0));
}

struct SimdSse2 {
  using R = __m128;
  static constexpr std::size_t N = 4;
  static R load(const float* p) { return _mm_loadu_ps(p); }
  static void store(float* p, R a) { _mm_storeu_ps(p, a); }
  static R set1(float a) { return _mm_set1_ps(a); }
  static R add(R a, R b) { return _mm_add_ps(a, b); }
  static R sub(R a, R b) { return _mm_sub_ps(a, b); }
  static R mul(R a, R b) { return _mm_mul_ps(a, b); }
  static R div(R a, R b) { return _mm_div_ps(a, b); }
  static R sqrt(R a) { return _mm_sqrt_ps(a); }
  static R and_(R a, R b) { return _mm_and_ps(a, b); }
  static R andnot(R a, R b) { return _mm_andnot_ps(a, b); }
  static R or_(R a, R b) { return _mm_or_ps(a, b); }
  static R xor_(R a, R b) { return _mm_xor_ps(a, b); }
  static R cmple(R a, R b) { return _mm_cmple_ps(a, b); }
  static R cmplt(R a, R b) { return _mm_cmplt_ps(a, b); }
  static R cmpgt(R a, R b) { return _mm_cmpgt_ps(a, b); }
  static R cmpeq(R a, R b) { return _mm_cmpeq_ps(a, b); }
  static R cmpord(R a, R b) { return _mm_cmpord_ps(a, b); }
  static unsigned movemask(R a) { return static_cast<unsigned>(_mm_movemask_ps(a)); }
  template <typename Scalar>
  static void load_points(const Eigen::Matrix<Scalar, 3, 1>* p, R& x, R& y, R& z) {
    if constexpr (std::is_same_v<Scalar, double>) {
      const double* d = p->data();  // 12 packed doubles
      const auto f = [d](int k) {
        return _mm_movelh_ps(_mm_cvtpd_ps(_mm_loadu_pd(d + 4 * k)),
                             _mm_cvtpd_ps(_mm_loadu_pd(d + 4 * k + 2)));
      };
      soa_from_aos(f(0), f(1), f(2), x, y, z);
    } else {
      const float* f = p->data();
      soa_from_aos(_mm_loadu_ps(f), _mm_loadu_ps(f + 4), _mm_loadu_ps(f + 8), x, y, z);
    }
  }
  template <typename Out>
  static void store_points(Eigen::Matrix<Out, 3, 1>* dst, R x, R y, R z) {
    __m128 o[3];
    aos_from_soa(x, y, z, o[0], o[1], o[2]);
    Out* d = dst->data();
    for (int k = 0; k < 3; ++k) {
      if constexpr (std::is_same_v<Out, float>) {
        _mm_storeu_ps(d + 4 * k, o[k]);
      } else {
        _mm_storeu_pd(d + 4 * k, _mm_cvtps_pd(o[k]));
        _mm_storeu_pd(d + 4 * k + 2, _mm_cvtps_pd(_mm_movehl_ps(o[k], o[k])));
      }
    }
  }
  static void store_counts(std::uint8_t* dst, R c) {
    const __m128i ci = _mm_cvttps_epi32(c);
    const __m128i c8 = _mm_packus_epi16(_mm_packs_epi32(ci, ci), _mm_setzero_si128());
    const auto c32 = static_cast<std::uint32_t>(_mm_cvtsi128_si32(c8));
    std::memcpy(dst, &c32, 4);
  }
};
#endif

#if SCRUBPLAN_DENSE_AVX2
#define SCRUBPLAN_AVX2_FN __attribute__((target("avx2")))
// The AVX2 entry points inline everything they call (flatten), so that no 256-bit value crosses
// a call between code compiled for AVX2 and baseline code.
#define SCRUBPLAN_AVX2_ENTRY __attribute__((target("avx2"), flatten))
struct SimdAvx2 {
  using R = __m256;
  static constexpr std::size_t N = 8;
  SCRUBPLAN_AVX2_FN static R load(const float* p) { return _mm256_loadu_ps(p); }
  SCRUBPLAN_AVX2_FN static void store(float* p, R a) { _mm256_storeu_ps(p, a); }
  SCRUBPLAN_AVX2_FN static R set1(float a) { return _mm256_set1_ps(a); }
  SCRUBPLAN_AVX2_FN static R add(R a, R b) { return _mm256_add_ps(a, b); }
  SCRUBPLAN_AVX2_FN static R sub(R a, R b) { return _mm256_sub_ps(a, b); }
  SCRUBPLAN_AVX2_FN static R mul(R a, R b) { return _mm256_mul_ps(a, b); }
  SCRUBPLAN_AVX2_FN static R div(R a, R b) { return _mm256_div_ps(a, b); }
  SCRUBPLAN_AVX2_FN static R sqrt(R a) { return _mm256_sqrt_ps(a); }
  SCRUBPLAN_AVX2_FN static R and_(R a, R b) { return _mm256_and_ps(a, b); }
  SCRUBPLAN_AVX2_FN static R andnot(R a, R b) { return _mm256_andnot_ps(a, b); }
  SCRUBPLAN_AVX2_FN static R or_(R a, R b) { return _mm256_or_ps(a, b); }
  SCRUBPLAN_AVX2_FN static R xor_(R a, R b) { return _mm256_xor_ps(a, b); }
  SCRUBPLAN_AVX2_FN static R cmple(R a, R b) { return _mm256_cmp_ps(a, b, _CMP_LE_OS); }
  SCRUBPLAN_AVX2_FN static R cmplt(R a, R b) { return _mm256_cmp_ps(a, b, _CMP_LT_OS); }
  SCRUBPLAN_AVX2_FN static R cmpgt(R a, R b) { return _mm256_cmp_ps(a, b, _CMP_GT_OS); }
  SCRUBPLAN_AVX2_FN static R cmpeq(R a, R b) { return _mm256_cmp_ps(a, b, _CMP_EQ_OQ); }
  SCRUBPLAN_AVX2_FN static R cmpord(R a, R b) { return _mm256_cmp_ps(a, b, _CMP_ORD_Q); }
  SCRUBPLAN_AVX2_FN static unsigned movemask(R a) {
    return static_cast<unsigned>(_mm256_movemask_ps(a));
  }
  template <typename Scalar>
  SCRUBPLAN_AVX2_FN static void load_points(const Eigen::Matrix<Scalar, 3, 1>* p, R& x, R& y,
                                            R& z) {
    __m128 f[6];  // points 0–3 in f[0..2], 4–7 in f[3..5], as soa_from_aos takes them
    if constexpr (std::is_same_v<Scalar, double>) {
      const double* d = p->data();
      for (int k = 0; k < 6; ++k) f[k] = _mm256_cvtpd_ps(_mm256_loadu_pd(d + 4 * k));
    } else {
      const float* s = p->data();
      for (int k = 0; k < 6; ++k) f[k] = _mm_loadu_ps(s + 4 * k);
    }
    // soa_from_aos on both halves at once: its shuffles act within 128-bit lanes.
    const __m256 f0 = _mm256_set_m128(f[3], f[0]), f1 = _mm256_set_m128(f[4], f[1]);
    const __m256 f2 = _mm256_set_m128(f[5], f[2]);
    const __m256 x23 = _mm256_shuffle_ps(f1, f2, _MM_SHUFFLE(0, 1, 0, 2));
    x = _mm256_shuffle_ps(f0, x23, _MM_SHUFFLE(2, 0, 3, 0));
    const __m256 y01 = _mm256_shuffle_ps(f0, f1, _MM_SHUFFLE(0, 0, 0, 1));
    const __m256 y23 = _mm256_shuffle_ps(f1, f2, _MM_SHUFFLE(0, 2, 0, 3));
    y = _mm256_shuffle_ps(y01, y23, _MM_SHUFFLE(2, 0, 2, 0));
    const __m256 z01 = _mm256_shuffle_ps(f0, f1, _MM_SHUFFLE(0, 1, 0, 2));
    const __m256 z23 = _mm256_shuffle_ps(f2, f2, _MM_SHUFFLE(0, 3, 0, 0));
    z = _mm256_shuffle_ps(z01, z23, _MM_SHUFFLE(2, 0, 2, 0));
  }
  template <typename Out>
  SCRUBPLAN_AVX2_FN static void store_points(Eigen::Matrix<Out, 3, 1>* dst, R x, R y, R z) {
    __m128 o[6];
    aos_from_soa(_mm256_castps256_ps128(x), _mm256_castps256_ps128(y), _mm256_castps256_ps128(z),
                 o[0], o[1], o[2]);
    aos_from_soa(_mm256_extractf128_ps(x, 1), _mm256_extractf128_ps(y, 1),
                 _mm256_extractf128_ps(z, 1), o[3], o[4], o[5]);
    Out* d = dst->data();
    for (int k = 0; k < 6; ++k) {
      if constexpr (std::is_same_v<Out, float>) {
        _mm_storeu_ps(d + 4 * k, o[k]);
      } else {
        _mm256_storeu_pd(d + 4 * k, _mm256_cvtps_pd(o[k]));
      }
    }
  }
  SCRUBPLAN_AVX2_FN static void store_counts(std::uint8_t* dst, R c) {
    const __m256i ci = _mm256_cvttps_epi32(c);
    const __m128i c16 =
        _mm_packs_epi32(_mm256_castsi256_si128(ci), _mm256_extracti128_si256(ci, 1));
    const __m128i c8 = _mm_packus_epi16(c16, c16);
    const auto c64 = static_cast<std::uint64_t>(_mm_cvtsi128_si64(c8));
    std::memcpy(dst, &c64, 8);
  }
};
#endif

/// The instruction sets of the smoothed dense path (identical results).
enum class DenseSimd { scalar, sse2, avx2 };

inline bool dense_simd_available(DenseSimd k) {
  switch (k) {
    case DenseSimd::scalar:
      return true;
    case DenseSimd::sse2:
#if defined(__SSE2__)
      return true;
#else
      return false;
#endif
    case DenseSimd::avx2:
#if SCRUBPLAN_DENSE_AVX2
    {
      static const bool have = [] {
        __builtin_cpu_init();  // in case this runs before the constructors (a static initializer)
        return __builtin_cpu_supports("avx2") != 0;
      }();
      return have;
    }
#else
      return false;
#endif
  }
  return false;
}

inline DenseSimd dense_simd_best() {
  if (dense_simd_available(DenseSimd::avx2)) return DenseSimd::avx2;
  if (dense_simd_available(DenseSimd::sse2)) return DenseSimd::sse2;
  return DenseSimd::scalar;
}

}  // namespace detail
}  // namespace scrubplan
