// scrubplan/surface/dense_normals.hpp — surface normals at every pixel of an organized cloud:
// the paper's dual triangulation (§3.2.2, eq. 7–9; the scan-line version and the method are in
// surface/normals.hpp) and a PCA baseline.
//
// Dual triangulation: the same four-triangle estimator at every pixel, the neighbours being the
// pixels `radius` away left, right, up and down (skipped when invalid or across a depth
// discontinuity), optionally on a box-smoothed copy of the cloud (separable box sums streamed over
// rows in single precision, O(smoothing) per pixel; the row kernels in
// surface/detail/dense_row_kernels.hpp, their vector layer in surface/detail/dense_simd.hpp).
// PCA baseline: the eigenvector of the smallest eigenvalue of the covariance of a (2r+1)² window
// via integral images (PCL's COVARIANCE mode).
//
// Results never hold NaN: a point without a normal has the zero vector and `count` 0.
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/surface/cloud.hpp"
#include "scrubplan/surface/detail/dense_row_kernels.hpp"
#include "scrubplan/surface/detail/dense_simd.hpp"
#include "scrubplan/surface/detail/dual_triangles.hpp"

namespace scrubplan {

/// Options of the dense (organized-cloud) estimators.
template <typename Scalar>
struct DenseNormalOptions {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  Point viewpoint = Point::Zero();
  /// Dual triangulation: neighbours `radius` pixels away. PCA: the window half-size.
  int radius = 4;
  /// Dual triangulation on a box-smoothed cloud: the mean of the valid points in the
  /// (2·smoothing+1)² window (0 = off). Pixels across a discontinuity still take part in the
  /// mean, so keep it small against the region.
  int smoothing = 0;
  /// A neighbour whose depth differs from the centre's by more than
  /// max_depth_jump_abs + max_depth_jump_rel · z is across a discontinuity and not used.
  Scalar max_depth_jump_abs = Scalar(0.01);
  Scalar max_depth_jump_rel = Scalar(0.02);
  /// Only pixels with u_begin ≤ u < u_end and v_begin ≤ v < v_end get a normal (a region's
  /// bounding box; the default is the whole image). Neighbours outside are still used.
  std::size_t u_begin = 0, u_end = static_cast<std::size_t>(-1);
  std::size_t v_begin = 0, v_end = static_cast<std::size_t>(-1);
};

/// Normals of an organized cloud: one per pixel, zero where none.
template <typename Scalar>
struct DenseNormals {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  std::size_t width = 0, height = 0;
  std::vector<Point> normals;       ///< unit, toward the viewpoint; zero where none
  std::vector<std::uint8_t> count;  ///< triangles used (dual), or 1 (PCA); 0 = none
  std::size_t missing = 0;          ///< valid points without a normal
};

namespace detail {

// Summed-area tables of the valid points of an organized cloud: count, Σp and (optionally) the
// six distinct entries of Σ p pᵀ, each (W+1) × (H+1), accumulated in double.
struct IntegralImages {
  std::size_t W = 0, H = 0;
  std::vector<double> n, s[3], ss[6];
  template <typename Scalar>
  void build(const PointCloud<Scalar>& cloud, bool second_moments) {
    W = cloud.width;
    H = cloud.height;
    const std::size_t N = (W + 1) * (H + 1);
    n.assign(N, 0.0);
    for (auto& v : s) v.assign(N, 0.0);
    for (auto& v : ss) v.assign(second_moments ? N : 0, 0.0);
    for (std::size_t v = 0; v < H; ++v) {
      double rn = 0, rs[3] = {0, 0, 0}, rss[6] = {0, 0, 0, 0, 0, 0};
      for (std::size_t u = 0; u < W; ++u) {
        const auto& p = cloud.points[v * W + u];
        if (PointCloud<Scalar>::is_valid(p)) {
          const double x = double(p.x()), y = double(p.y()), z = double(p.z());
          rn += 1;
          rs[0] += x;
          rs[1] += y;
          rs[2] += z;
          if (second_moments) {
            rss[0] += x * x;
            rss[1] += x * y;
            rss[2] += x * z;
            rss[3] += y * y;
            rss[4] += y * z;
            rss[5] += z * z;
          }
        }
        const std::size_t at = (v + 1) * (W + 1) + (u + 1);
        const std::size_t above = v * (W + 1) + (u + 1);
        n[at] = n[above] + rn;
        for (int c = 0; c < 3; ++c) s[c][at] = s[c][above] + rs[c];
        if (second_moments) {
          for (int c = 0; c < 6; ++c) ss[c][at] = ss[c][above] + rss[c];
        }
      }
    }
  }
  // Sum over the pixel rectangle [u0, u1) × [v0, v1) of table t.
  double box(const std::vector<double>& t, std::size_t u0, std::size_t v0, std::size_t u1,
             std::size_t v1) const {
    const std::size_t w = W + 1;
    return t[v1 * w + u1] - t[v0 * w + u1] - t[v1 * w + u0] + t[v0 * w + u0];
  }
};

template <typename Scalar>
bool depth_continuous(const Eigen::Matrix<Scalar, 3, 1>& a, const Eigen::Matrix<Scalar, 3, 1>& b,
                      const DenseNormalOptions<Scalar>& o) {
  return std::abs(a.z() - b.z()) <= o.max_depth_jump_abs + o.max_depth_jump_rel * a.z();
}

// The dense dual-triangulation sum at valid pixel (u, v) of a W × H grid of points: Σ of the
// triangles' cross products (twice the area-weighted normal, unoriented) from the pixels r away
// (R, U = image up, L, D: the grid estimator's cyclic order), skipping invalid neighbours and
// neighbours across a depth discontinuity. Returns the triangles used (0: none, sum = 0).
template <typename Scalar>
int dual_sum_at_pixel(const std::vector<Eigen::Matrix<Scalar, 3, 1>>& pts, std::size_t W,
                      std::size_t H, std::size_t u, std::size_t v, std::size_t r,
                      const DenseNormalOptions<Scalar>& options, Eigen::Matrix<Scalar, 3, 1>& sum) {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  const std::size_t idx = v * W + u;
  const Point& P = pts[idx];
  Point nb[4] = {Point::Zero(), Point::Zero(), Point::Zero(), Point::Zero()};
  bool have[4] = {false, false, false, false};
  const auto take = [&](int k, bool inside, std::size_t at) {
    if (!inside) return;
    const Point& q = pts[at];
    if (PointCloud<Scalar>::is_valid(q) && depth_continuous(P, q, options)) {
      nb[k] = q;
      have[k] = true;
    }
  };
  take(0, u + r < W, idx + r);
  take(1, v >= r, idx - r * W);
  take(2, u >= r, idx - r);
  take(3, v + r < H, idx + r * W);
  return four_triangles(P, nb, have, sum);
}

// The same sum over any organized source with point(u, v) (a PointCloud, a DepthView): the
// same points, the same arithmetic.
template <typename Source, typename Scalar>
int dual_sum_at(const Source& src, std::size_t u, std::size_t v, std::size_t r,
                const DenseNormalOptions<Scalar>& options, Eigen::Matrix<Scalar, 3, 1>& sum) {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  const std::size_t W = src.width, H = src.height;
  const Point P = src.point(u, v);
  Point nb[4] = {Point::Zero(), Point::Zero(), Point::Zero(), Point::Zero()};
  bool have[4] = {false, false, false, false};
  const auto take = [&](int k, bool inside, std::size_t uu, std::size_t vv) {
    if (!inside) return;
    const Point q = src.point(uu, vv);
    if (PointCloud<Scalar>::is_valid(q) && depth_continuous(P, q, options)) {
      nb[k] = q;
      have[k] = true;
    }
  };
  take(0, u + r < W, u + r, v);
  take(1, v >= r, u, v - r);
  take(2, u >= r, u - r, v);
  take(3, v + r < H, u, v + r);
  return four_triangles(P, nb, have, sum);
}

// dual_at_pixel over any organized source with point(u, v): the same arithmetic.
template <typename Source, typename Scalar>
int dual_at(const Source& src, std::size_t u, std::size_t v, std::size_t r,
            const DenseNormalOptions<Scalar>& options, Eigen::Matrix<Scalar, 3, 1>& n) {
  Eigen::Matrix<Scalar, 3, 1> sum;
  const int used = dual_sum_at(src, u, v, r, options, sum);
  if (used == 0 || !orient_and_normalize(sum, src.point(u, v), options.viewpoint)) return 0;
  n = sum;
  return used;
}

// The dense dual-triangulation normal at valid pixel (u, v): the sum above, unit and oriented
// toward options.viewpoint. Returns the triangles used (0: no normal, n untouched).
template <typename Scalar>
int dual_at_pixel(const std::vector<Eigen::Matrix<Scalar, 3, 1>>& pts, std::size_t W, std::size_t H,
                  std::size_t u, std::size_t v, std::size_t r,
                  const DenseNormalOptions<Scalar>& options, Eigen::Matrix<Scalar, 3, 1>& n) {
  Eigen::Matrix<Scalar, 3, 1> sum;
  const int used = dual_sum_at_pixel(pts, W, H, u, v, r, options, sum);
  if (used == 0 || !orient_and_normalize(sum, pts[v * W + u], options.viewpoint)) return 0;
  n = sum;
  return used;
}

}  // namespace detail

namespace detail {

// The buffers of the smoothed dense path, single precision, each a structure of arrays whose
// rows are padded to whole vectors: one converted input row (x, y, z, mask; `smoothing` zeros
// each side), a ring of 2·smoothing + 1 rows of horizontal box sums (x, y, z, count and the
// centre's mask), and a ring of 2·radius + 1 smoothed rows (x, y, z; `radius` invalid entries
// each side) plus one all-invalid row for the rows outside the image.
struct DenseSmoothBuffers {
  std::vector<float> input, hsum, smoothed;
  std::vector<const float*> row_pointers;  // the box-sum rows of one vertical sum, per channel
};

}  // namespace detail

/// Reusable buffers of the dense estimators: keep one per camera stream so that repeated frames
/// allocate nothing (fresh multi-megabyte buffers cost a page fault per 4 KiB page, more than the
/// arithmetic; docs/PERFORMANCE.md). The smoothed dual triangulation needs only a few rows of
/// buffers (a few hundred KiB at 640 px); reusing the output `DenseNormals` as well matters more.
template <typename Scalar>
struct DenseNormalWorkspace {
  detail::DenseSmoothBuffers rows;  ///< the smoothed path's row buffers
};

namespace detail {

// Sizes `out` for a W × H cloud, reusing its storage (no value is kept: every pixel is written).
template <typename Scalar>
void prepare_dense_output(DenseNormals<Scalar>& out, std::size_t W, std::size_t H) {
  out.width = W;
  out.height = H;
  out.missing = 0;
  out.normals.resize(W * H);
  out.count.resize(W * H);
}

template <typename Scalar>
void zero_dense_range(DenseNormals<Scalar>& out, std::size_t begin, std::size_t end) {
  if (end <= begin) return;
  std::fill(out.normals.begin() + static_cast<std::ptrdiff_t>(begin),
            out.normals.begin() + static_cast<std::ptrdiff_t>(end),
            Eigen::Matrix<Scalar, 3, 1>::Zero());
  std::fill(out.count.begin() + static_cast<std::ptrdiff_t>(begin),
            out.count.begin() + static_cast<std::ptrdiff_t>(end), std::uint8_t(0));
}

// The unsmoothed dense dual triangulation: one pass over the image, every pixel of `out`
// written, results bit-identical to dual_at_pixel (the same expressions; the interior pixels
// skip the image-border tests).
template <typename Scalar, typename Out>
void dense_dual_unsmoothed(const PointCloud<Scalar>& cloud,
                           const DenseNormalOptions<Scalar>& options, DenseNormals<Out>& out) {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  using OutPoint = Eigen::Matrix<Out, 3, 1>;
  const std::size_t W = cloud.width, H = cloud.height;
  const std::size_t ub = std::min(options.u_begin, W), ue = std::min(options.u_end, W);
  const std::size_t vb = std::min(options.v_begin, H), ve = std::min(options.v_end, H);
  const auto r = static_cast<std::size_t>(options.radius);
  const Point* pts = cloud.points.data();
  OutPoint* normals = out.normals.data();
  std::uint8_t* count = out.count.data();
  std::size_t missing = 0;
  if (ub >= ue || vb >= ve) {
    zero_dense_range(out, 0, W * H);
    return;
  }
  zero_dense_range(out, 0, vb * W);
  for (std::size_t v = vb; v < ve; ++v) {
    const std::size_t row = v * W;
    zero_dense_range(out, row, row + ub);
    zero_dense_range(out, row + ue, row + W);
    const bool rows_inside = v >= r && v + r < H;
    for (std::size_t u = ub; u < ue; ++u) {
      const std::size_t idx = row + u;
      const Point& P = pts[idx];
      normals[idx].setZero();
      count[idx] = 0;
      if (!PointCloud<Scalar>::is_valid(P)) continue;
      Point sum;
      int used = 0;
      if (rows_inside && u >= r && u + r < W) {
        // The same test as depth_continuous, its bound computed once.
        const Scalar bound = options.max_depth_jump_abs + options.max_depth_jump_rel * P.z();
        const auto ok = [&](const Point& q) {
          return PointCloud<Scalar>::is_valid(q) && std::abs(P.z() - q.z()) <= bound;
        };
        const Point &R = pts[idx + r], &U = pts[idx - r * W], &L = pts[idx - r],
                    &D = pts[idx + r * W];
        const bool have[4] = {ok(R), ok(U), ok(L), ok(D)};
        if (have[0] && have[1] && have[2] && have[3]) {
          sum = (R - L).cross(U - D);  // four_triangles' all-four case
          used = 4;
        } else {
          const Point nb[4] = {R, U, L, D};
          used = four_triangles(P, nb, have, sum);
        }
      } else {
        used = dual_sum_at_pixel(cloud.points, W, H, u, v, r, options, sum);
      }
      if (used > 0 && orient_and_normalize(sum, P, options.viewpoint)) {
        normals[idx] = sum.template cast<Out>();
        count[idx] = static_cast<std::uint8_t>(used);
      } else {
        ++missing;
      }
    }
  }
  zero_dense_range(out, ve * W, H * W);
  out.missing = missing;
}

// The smoothed dense dual triangulation in single precision, streamed over rows: each input row
// is converted and summed horizontally over 2s + 1 columns once, into a ring of 2s + 1 rows; the
// (2s + 1)² box mean of the valid points is the vertical sum of those rows, and the
// four-triangle normal of row w is computed as soon as the smoothed row w + radius exists and
// written straight into the output — a working set of a few hundred KiB instead of whole-image
// tables. The per-pixel loops have no branches (the neighbours are selected by masks, the
// triangles summed as Σ d_k × d_{k+1} over the neighbour offsets d_k = n_k − P, zero when
// neighbour k is not used, which equals Σ (n_k − P) × (n_{k+1} − n_k) over the used consecutive
// pairs and, over the whole cycle, (d_R − d_L) × (d_U − d_D): one cross product per pixel).
template <typename K, typename Scalar, typename Out>
void dense_dual_smoothed_with(const PointCloud<Scalar>& cloud,
                              const DenseNormalOptions<Scalar>& options, DenseSmoothBuffers& buf,
                              DenseNormals<Out>& out) {
  using F = float;
  const std::size_t W = cloud.width, H = cloud.height;
  const std::size_t ub = std::min(options.u_begin, W), ue = std::min(options.u_end, W);
  const std::size_t vb = std::min(options.v_begin, H), ve = std::min(options.v_end, H);
  if (ub >= ue || vb >= ve) {
    zero_dense_range(out, 0, W * H);
    out.missing = 0;
    return;
  }
  const auto r = static_cast<std::size_t>(options.radius);
  const auto s = static_cast<std::size_t>(options.smoothing);
  // Smoothed points are needed in the window and `r` around it; input `s` around that.
  const std::size_t su0 = ub > r ? ub - r : 0, su1 = std::min(W, ue + r);
  const std::size_t sv0 = vb > r ? vb - r : 0, sv1 = std::min(H, ve + r);
  const std::size_t iu0 = su0 > s ? su0 - s : 0, iu1 = std::min(W, su1 + s);
  const std::size_t K1 = 2 * s + 1, K2 = 2 * r + 1;
  // Row strides in whole vectors of the widest instruction set, with a vector to spare.
  constexpr std::size_t A = 16;
  const auto whole = [](std::size_t v) { return (v + 2 * A - 1) / A * A; };
  const std::size_t in_w = iu1 - iu0, ns = su1 - su0, nw = ue - ub;
  const std::size_t is = whole(in_w + 2 * s), hs = whole(ns), ss = whole(ns + 2 * r);
  buf.input.assign(4 * is, F(0));
  buf.hsum.resize(5 * K1 * hs);
  buf.smoothed.assign(3 * (K2 + 1) * ss, F(0));  // x, y = 0; z = NaN: invalid (see vmean_row)
  std::fill(buf.smoothed.begin() + static_cast<std::ptrdiff_t>(2 * (K2 + 1) * ss),
            buf.smoothed.end(), std::numeric_limits<F>::quiet_NaN());
  buf.row_pointers.resize(4 * K1);
  F* const hsum = buf.hsum.data();
  const auto hrow = [&](std::size_t c, std::size_t q) { return hsum + (c * K1 + q % K1) * hs; };
  const std::size_t sc = (K2 + 1) * ss;  // channel stride of the smoothed ring

  const Eigen::Matrix<Scalar, 3, 1>* pts = cloud.points.data();
  const auto stage_row = [&](std::size_t q) {  // input row q → box-sum slot q mod K1
    F* const h[5] = {hrow(0, q), hrow(1, q), hrow(2, q), hrow(3, q), hrow(4, q)};
    K::hbox(pts + q * W + iu0, in_w, buf.input.data(), is, s, su0 - iu0, ns, h);
  };
  const auto smooth_row = [&](std::size_t t) {  // smoothed row t → smoothed slot t mod K2
    const std::size_t q0 = t >= s ? t - s : 0, q1 = std::min(H, t + s + 1);
    const F** rows = buf.row_pointers.data();
    for (std::size_t c = 0; c < 4; ++c) {
      for (std::size_t q = q0; q < q1; ++q) rows[c * K1 + q - q0] = hrow(c, q);
    }
    F* const o = buf.smoothed.data() + (t % K2) * ss + r;
    K::vmean(rows, K1, q1 - q0, hrow(4, t), ns, o, o + sc, o + 2 * sc);
  };
  DualRowArgs args{};
  args.r = r;
  args.n = nw;
  args.jump_abs = static_cast<F>(options.max_depth_jump_abs);
  args.jump_rel = static_cast<F>(options.max_depth_jump_rel);
  args.vx = static_cast<F>(options.viewpoint.x());
  args.vy = static_cast<F>(options.viewpoint.y());
  args.vz = static_cast<F>(options.viewpoint.z());
  std::size_t missing = 0;
  const auto slot = [&](std::ptrdiff_t w) -> std::size_t {  // smoothed slot of row w
    return (w < 0 || w >= std::ptrdiff_t(H)) ? K2 : std::size_t(w) % K2;
  };
  const F* const sm = buf.smoothed.data();
  const auto dual_row_at = [&](std::size_t w) {
    const std::ptrdiff_t iw = std::ptrdiff_t(w), ir = std::ptrdiff_t(r);
    // Pixel u of the window is entry u − su0 + r of a padded smoothed row.
    const std::size_t oc = slot(iw) * ss + r + (ub - su0);
    const std::size_t ou = slot(iw - ir) * ss + r + (ub - su0);
    const std::size_t od = slot(iw + ir) * ss + r + (ub - su0);
    args.px = sm + oc;
    args.py = sm + sc + oc;
    args.pz = sm + 2 * sc + oc;
    args.ux = sm + ou;
    args.uy = sm + sc + ou;
    args.uz = sm + 2 * sc + ou;
    args.dx = sm + od;
    args.dy = sm + sc + od;
    args.dz = sm + 2 * sc + od;
    const std::size_t row = w * W;
    missing += K::dual(args, out.normals.data() + row + ub, out.count.data() + row + ub);
    zero_dense_range(out, row, row + ub);
    zero_dense_range(out, row + ue, row + W);
  };

  zero_dense_range(out, 0, vb * W);
  // Input rows up to q_next − 1 are summed; smoothed row t needs rows up to t + s.
  std::size_t q_next = sv0 > s ? sv0 - s : 0;
  for (std::size_t t = sv0; t < sv1; ++t) {
    for (; q_next < std::min(H, t + s + 1); ++q_next) stage_row(q_next);
    smooth_row(t);
    if (t >= vb + r && t - r < ve) dual_row_at(t - r);
  }
  // The last window rows, whose lower neighbour row is outside the image.
  for (std::size_t w = std::max(vb, sv1 > r ? sv1 - r : 0); w < ve; ++w) dual_row_at(w);
  zero_dense_range(out, ve * W, H * W);
  out.missing = missing;
}

template <typename Scalar, typename Out>
void dense_dual_smoothed(const PointCloud<Scalar>& cloud, const DenseNormalOptions<Scalar>& options,
                         DenseSmoothBuffers& buf, DenseNormals<Out>& out,
                         DenseSimd simd = dense_simd_best()) {
  require(dense_simd_available(simd), "dense_dual_smoothed: instruction set not available");
  switch (simd) {
#if SCRUBPLAN_DENSE_AVX2
    case DenseSimd::avx2:
      dense_dual_smoothed_with<DenseRowKernelsAvx2>(cloud, options, buf, out);
      return;
#endif
#if defined(__SSE2__)
    case DenseSimd::sse2:
      dense_dual_smoothed_with<DenseRowKernels<SimdSse2>>(cloud, options, buf, out);
      return;
#endif
    default:
      dense_dual_smoothed_with<DenseRowKernels<SimdScalar>>(cloud, options, buf, out);
      return;
  }
}

template <typename Scalar, typename Out>
void dense_dual_into(const PointCloud<Scalar>& cloud, const DenseNormalOptions<Scalar>& options,
                     DenseNormalWorkspace<Scalar>& ws, DenseNormals<Out>& out) {
  cloud.check();
  require(cloud.organized(), "dense_dual_triangulation_normals: the cloud is not organized");
  require(options.radius >= 1 && options.smoothing >= 0,
          "dense_dual_triangulation_normals: radius must be >= 1 and smoothing >= 0, got ",
          options.radius, ", ", options.smoothing);
  prepare_dense_output(out, cloud.width, cloud.height);
  if (options.smoothing > 0) {
    dense_dual_smoothed(cloud, options, ws.rows, out);
  } else {
    dense_dual_unsmoothed(cloud, options, out);
  }
}

}  // namespace detail

/// Dual-triangulation normals at every valid pixel of an organized cloud (see the file comment),
/// into `out`, reusing `ws` and out's storage (nothing is allocated once both have been used
/// on a cloud of the same size). Without smoothing the results are those of the per-pixel
/// estimator (bit-identical, double precision when Scalar is double). With smoothing the box mean
/// and the four triangles are computed in single precision (a vectorized row stream, AVX2 where
/// the CPU has it and SSE2 otherwise, chosen at run time, with identical results; within 1e-4 rad
/// of a double-precision evaluation, 2.4–6.9e-5 in tests/test_normals.cpp; a point beyond the
/// float range counts as invalid there).
/// @throws scrubplan::Error if the cloud is not organized or radius < 1, smoothing < 0.
template <typename Scalar>
void dense_dual_triangulation_normals(const PointCloud<Scalar>& cloud,
                                      const DenseNormalOptions<Scalar>& options,
                                      DenseNormalWorkspace<Scalar>& ws, DenseNormals<Scalar>& out) {
  detail::dense_dual_into(cloud, options, ws, out);
}

/// The same from a double cloud into single-precision normals (half the output of the double
/// overload: 12 B a pixel instead of 24). With smoothing the values are exactly those of the
/// double overload (computed in single precision either way); without, they are the per-pixel
/// estimator's double normals rounded to float.
/// @throws scrubplan::Error if the cloud is not organized or radius < 1, smoothing < 0.
inline void dense_dual_triangulation_normals(const PointCloud<double>& cloud,
                                             const DenseNormalOptions<double>& options,
                                             DenseNormalWorkspace<double>& ws,
                                             DenseNormals<float>& out) {
  detail::dense_dual_into(cloud, options, ws, out);
}

/// Dual-triangulation normals at every valid pixel of an organized cloud (see the file comment).
/// @throws scrubplan::Error if the cloud is not organized or radius < 1, smoothing < 0.
template <typename Scalar>
DenseNormals<Scalar> dense_dual_triangulation_normals(
    const PointCloud<Scalar>& cloud, const DenseNormalOptions<Scalar>& options = {}) {
  DenseNormalWorkspace<Scalar> ws;
  DenseNormals<Scalar> out;
  dense_dual_triangulation_normals(cloud, options, ws, out);
  return out;
}

/// PCA normals at every valid pixel from the covariance of the valid points in the
/// (2·radius+1)² window, by integral images (O(1) per pixel; PCL's COVARIANCE mode does the
/// same). Pixels across a depth discontinuity are not excluded — the window mixes surfaces
/// there, which is the known weakness of this baseline.
template <typename Scalar>
DenseNormals<Scalar> dense_pca_normals(const PointCloud<Scalar>& cloud,
                                       const DenseNormalOptions<Scalar>& options = {}) {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  cloud.check();
  detail::require(cloud.organized(), "dense_pca_normals: the cloud is not organized");
  detail::require(options.radius >= 1, "dense_pca_normals: radius must be >= 1, got ",
                  options.radius);
  const std::size_t W = cloud.width, H = cloud.height;
  detail::IntegralImages ii;
  ii.build(cloud, true);
  DenseNormals<Scalar> out;
  out.width = W;
  out.height = H;
  out.normals.assign(cloud.points.size(), Point::Zero());
  out.count.assign(cloud.points.size(), 0);
  const auto r = static_cast<std::size_t>(options.radius);
  for (std::size_t v = options.v_begin; v < std::min(H, options.v_end); ++v) {
    const std::size_t v0 = v >= r ? v - r : 0, v1 = std::min(H, v + r + 1);
    for (std::size_t u = options.u_begin; u < std::min(W, options.u_end); ++u) {
      const std::size_t idx = v * W + u;
      const Point& P = cloud.points[idx];
      if (!PointCloud<Scalar>::is_valid(P)) continue;
      const std::size_t u0 = u >= r ? u - r : 0, u1 = std::min(W, u + r + 1);
      const double k = ii.box(ii.n, u0, v0, u1, v1);
      if (k >= 3) {
        const double mx = ii.box(ii.s[0], u0, v0, u1, v1) / k;
        const double my = ii.box(ii.s[1], u0, v0, u1, v1) / k;
        const double mz = ii.box(ii.s[2], u0, v0, u1, v1) / k;
        Eigen::Matrix3d cov;
        cov(0, 0) = ii.box(ii.ss[0], u0, v0, u1, v1) / k - mx * mx;
        cov(0, 1) = ii.box(ii.ss[1], u0, v0, u1, v1) / k - mx * my;
        cov(0, 2) = ii.box(ii.ss[2], u0, v0, u1, v1) / k - mx * mz;
        cov(1, 1) = ii.box(ii.ss[3], u0, v0, u1, v1) / k - my * my;
        cov(1, 2) = ii.box(ii.ss[4], u0, v0, u1, v1) / k - my * mz;
        cov(2, 2) = ii.box(ii.ss[5], u0, v0, u1, v1) / k - mz * mz;
        cov(1, 0) = cov(0, 1);
        cov(2, 0) = cov(0, 2);
        cov(2, 1) = cov(1, 2);
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
        es.computeDirect(cov);
        const auto ev = es.eigenvalues();
        Point nrm = es.eigenvectors().col(0).template cast<Scalar>();
        if (ev(1) > 1e-6 * ev(2) && detail::orient_and_normalize(nrm, P, options.viewpoint)) {
          out.normals[idx] = nrm;
          out.count[idx] = 1;
          continue;
        }
      }
      ++out.missing;
    }
  }
  return out;
}

}  // namespace scrubplan
