// scrubplan/surface/normals.hpp — surface normals: the paper's dual triangulation (§3.2.2, eq. 7–9)
// over the scan-line grid and over a whole organized cloud, and a PCA baseline.
//
// Dual triangulation. For the sample P(i,j) (line i, index j) take its neighbours on its own
// line, R = P(i,j+1) and L = P(i,j−1), and the nearest samples on the adjacent lines,
// U on line i−1 and D on line i+1. They span up to four triangles around P, taken in one cyclic
// order so that their right-hand normals agree: (P,R,U), (P,U,L), (P,L,D), (P,D,R). The normal
// of a triangle (a, b, c) is eq. 7, n = (b − a) × (c − b), normalized by eq. 8–9; the normal at
// P is the average of its triangles' unit normals weighted by their areas. Since |n| = 2·area,
// the area-weighted sum of unit normals is ½ Σ (b − a) × (c − b): the triangles' cross products
// are summed and the sum normalized once. Points on the first and last line have only the two
// triangles toward their one neighbour line, as in the paper; line ends have fewer. Every normal
// is finally oriented toward the viewpoint (the camera: the origin of camera-frame data).
//
// The nearest sample on an adjacent line is found by a linear merge: lines are sampled in a
// consistent direction (a line sampled the other way is walked backwards), so while P moves
// along its line the nearest index on the neighbour line moves monotonically; a pointer advances
// while the next sample is closer. O(n) per line pair, no search tree.
//
// Dense variant: the same four-triangle estimator at every pixel of an organized cloud, the
// neighbours being the pixels `radius` away left, right, up and down (skipped when invalid or
// across a depth discontinuity), optionally on a box-smoothed copy of the cloud (separable box
// sums streamed over rows in single precision, O(smoothing) per pixel). PCA baseline: the
// eigenvector of the smallest eigenvalue of the neighbourhood covariance (a (2r+1)² window via
// integral images — PCL's COVARIANCE mode — or the grid neighbourhood for scan lines).
//
// Results never hold NaN: a point without a normal has the zero vector and `count` 0.
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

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

#include "scrubplan/error.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace scrubplan {

/// Options of the scan-line grid estimators.
template <typename Scalar>
struct GridNormalOptions {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  /// Normals are turned toward this point (the camera centre in the frame of the data).
  Point viewpoint = Point::Zero();
  /// A neighbour on an adjacent line farther than this (m) is not used.
  Scalar max_neighbour_distance = Scalar(0.05);
  /// Dual triangulation: R and L are the samples `along_line_stride` away on the own line
  /// (fewer near the line ends, symmetric about P). 1 is the paper's P(i,j±1); 0 (the default)
  /// picks, per line, the stride whose along-line distance matches the median distance to the
  /// adjacent lines, so the four triangles are about equilateral rather than slivers one step wide
  /// — with samples every 2 mm and lines 15 mm apart the literal stride 1 takes the along-line
  /// direction from a 2 mm chord, which depth noise tilts most.
  int along_line_stride = 0;
  /// PCA on the grid: samples j−m..j+m of the own line and around the nearest on each
  /// adjacent line.
  int pca_half_window = 2;
};

/// Normals of a scan-line grid: one column per sample, as the input lines.
template <typename Scalar>
struct GridNormals {
  using Points = Eigen::Matrix<Scalar, 3, Eigen::Dynamic>;
  std::vector<Points> normals;                   ///< unit, toward the viewpoint; 0 if none
  std::vector<std::vector<std::uint8_t>> count;  ///< triangles (or PCA neighbours) used; 0 = none
  std::size_t missing = 0;                       ///< samples without a normal
};

namespace detail {

// For each sample of `line`, the index of the nearest sample of `other` (linear merge).
// `other` walked backwards when it runs the other way. Returns -1 where `other` is empty.
template <typename Scalar>
std::vector<Eigen::Index> nearest_by_merge(const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& line,
                                           const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& other) {
  const Eigen::Index n = line.cols();
  const Eigen::Index m = other.cols();
  std::vector<Eigen::Index> out(static_cast<std::size_t>(n), -1);
  if (n == 0 || m == 0) return out;
  bool reversed = false;
  if (n > 1 && m > 1) {
    reversed = (line.col(n - 1) - line.col(0)).dot(other.col(m - 1) - other.col(0)) < Scalar(0);
  }
  const auto at = [&](Eigen::Index k) { return other.col(reversed ? m - 1 - k : k); };
  Eigen::Index k = 0;
  for (Eigen::Index j = 0; j < n; ++j) {
    const auto P = line.col(j);
    Scalar best = (at(k) - P).squaredNorm();
    while (k + 1 < m) {
      const Scalar next = (at(k + 1) - P).squaredNorm();
      if (next > best) break;
      best = next;
      ++k;
    }
    out[static_cast<std::size_t>(j)] = reversed ? m - 1 - k : k;
  }
  return out;
}

// Σ of the cross products of the triangles (P, n_k, n_{k+1}) over consecutive available
// neighbours in the cyclic order R, U, L, D. `have[k]` says whether neighbour k exists.
template <typename Scalar>
int four_triangles(const Eigen::Matrix<Scalar, 3, 1>& P, const Eigen::Matrix<Scalar, 3, 1> (&nb)[4],
                   const bool (&have)[4], Eigen::Matrix<Scalar, 3, 1>& sum) {
  if (have[0] && have[1] && have[2] && have[3]) {
    // All four triangles: Σ_k (n_k − P) × (n_{k+1} − P) telescopes to (R − L) × (U − D), the
    // same sum with one cross product instead of four.
    sum = (nb[0] - nb[2]).cross(nb[1] - nb[3]);
    return 4;
  }
  sum.setZero();
  int used = 0;
  for (int k = 0; k < 4; ++k) {
    const int k1 = (k + 1) & 3;
    if (!have[k] || !have[k1]) continue;
    // eq. 7 with a = P, b = nb[k], c = nb[k1]: (b − a) × (c − b).
    sum += (nb[k] - P).cross(nb[k1] - nb[k]);
    ++used;
  }
  return used;
}

template <typename Scalar>
bool orient_and_normalize(Eigen::Matrix<Scalar, 3, 1>& n, const Eigen::Matrix<Scalar, 3, 1>& P,
                          const Eigen::Matrix<Scalar, 3, 1>& viewpoint) {
  const Scalar len = n.norm();
  if (!(len > Scalar(0)) || !std::isfinite(len)) {
    n.setZero();
    return false;
  }
  n /= len;  // eq. 8–9
  if (n.dot(viewpoint - P) < Scalar(0)) n = -n;
  return true;
}

// The along-line stride whose distance matches the median distance from line i's samples to
// their nearest samples on the adjacent lines (at least 1).
template <typename Scalar>
Eigen::Index matched_stride(const std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>>& lines,
                            std::size_t i, const std::vector<Eigen::Index>& up,
                            const std::vector<Eigen::Index>& down) {
  const auto& line = lines[i];
  const Eigen::Index n = line.cols();
  if (n < 2) return 1;
  std::vector<Scalar> across;
  across.reserve(static_cast<std::size_t>(2 * n));
  for (Eigen::Index j = 0; j < n; ++j) {
    const auto js = static_cast<std::size_t>(j);
    if (!up.empty() && up[js] >= 0)
      across.push_back((lines[i - 1].col(up[js]) - line.col(j)).norm());
    if (!down.empty() && down[js] >= 0) {
      across.push_back((lines[i + 1].col(down[js]) - line.col(j)).norm());
    }
  }
  if (across.empty()) return 1;
  std::nth_element(across.begin(), across.begin() + static_cast<std::ptrdiff_t>(across.size() / 2),
                   across.end());
  const Scalar gap = across[across.size() / 2];
  // The mean step along the line: its polygon length over n − 1.
  Scalar length = 0;
  for (Eigen::Index j = 1; j < n; ++j) length += (line.col(j) - line.col(j - 1)).norm();
  const Scalar step = length / Scalar(n - 1);
  if (!(step > Scalar(0))) return 1;
  const auto m = static_cast<Eigen::Index>(std::lround(double(gap / step)));
  return std::clamp<Eigen::Index>(m, 1, std::max<Eigen::Index>(1, (n - 1) / 2));
}

template <typename Scalar>
Eigen::Matrix<Scalar, 3, 1> smallest_eigenvector(const Eigen::Matrix<Scalar, 3, 3>& cov) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<Scalar, 3, 3>> es;
  es.computeDirect(cov);
  return es.eigenvectors().col(0);
}

}  // namespace detail

/// The paper's dual-triangulation normals on a scan-line grid (see the file comment).
/// `lines[i]` holds the samples of line i as columns, lines in order across the surface.
/// @throws scrubplan::Error if a sample is not finite.
template <typename Scalar>
GridNormals<Scalar> dual_triangulation_normals(
    const std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>>& lines,
    const GridNormalOptions<Scalar>& options = {}) {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    detail::require(lines[i].allFinite(), "dual_triangulation_normals: line ", i,
                    " holds a non-finite sample");
  }
  const Scalar max_d2 = options.max_neighbour_distance * options.max_neighbour_distance;
  GridNormals<Scalar> out;
  out.normals.resize(lines.size());
  out.count.resize(lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto& line = lines[i];
    const Eigen::Index n = line.cols();
    out.normals[i].setZero(3, n);
    out.count[i].assign(static_cast<std::size_t>(n), 0);
    std::vector<Eigen::Index> up, down;
    if (i > 0) up = detail::nearest_by_merge(line, lines[i - 1]);
    if (i + 1 < lines.size()) down = detail::nearest_by_merge(line, lines[i + 1]);
    const Eigen::Index stride = options.along_line_stride > 0
                                    ? Eigen::Index(options.along_line_stride)
                                    : detail::matched_stride(lines, i, up, down);
    for (Eigen::Index j = 0; j < n; ++j) {
      const Point P = line.col(j);
      Point nb[4] = {Point::Zero(), Point::Zero(), Point::Zero(), Point::Zero()};
      bool have[4] = {false, false, false, false};
      // Symmetric about P: the stride shrinks toward the line ends (1 at the ends themselves,
      // where the estimate is one-sided and a short chord errs least).
      const Eigen::Index m = std::max<Eigen::Index>(1, std::min({stride, j, n - 1 - j}));
      if (j + 1 < n) {
        nb[0] = line.col(std::min(j + m, n - 1));
        have[0] = true;
      }
      if (j > 0) {
        nb[2] = line.col(std::max(j - m, Eigen::Index(0)));
        have[2] = true;
      }
      const auto js = static_cast<std::size_t>(j);
      if (!up.empty() && up[js] >= 0) {
        nb[1] = lines[i - 1].col(up[js]);
        have[1] = (nb[1] - P).squaredNorm() <= max_d2;
      }
      if (!down.empty() && down[js] >= 0) {
        nb[3] = lines[i + 1].col(down[js]);
        have[3] = (nb[3] - P).squaredNorm() <= max_d2;
      }
      Point sum;
      const int used = detail::four_triangles(P, nb, have, sum);
      if (used > 0 && detail::orient_and_normalize(sum, P, options.viewpoint)) {
        out.normals[i].col(j) = sum;
        out.count[i][js] = static_cast<std::uint8_t>(used);
      } else {
        ++out.missing;
      }
    }
  }
  return out;
}

/// PCA normals on a scan-line grid: the neighbourhood of P(i,j) is samples j−m..j+m of its own
/// line and m samples either side of the nearest sample on each adjacent line (m =
/// options.pca_half_window). Needs at least 3 non-collinear neighbours.
template <typename Scalar>
GridNormals<Scalar> pca_grid_normals(
    const std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>>& lines,
    const GridNormalOptions<Scalar>& options = {}) {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  detail::require(options.pca_half_window >= 1, "pca_grid_normals: pca_half_window must be >= 1");
  for (std::size_t i = 0; i < lines.size(); ++i) {
    detail::require(lines[i].allFinite(), "pca_grid_normals: line ", i,
                    " holds a non-finite sample");
  }
  const Eigen::Index m = options.pca_half_window;
  const Scalar max_d2 = options.max_neighbour_distance * options.max_neighbour_distance;
  GridNormals<Scalar> out;
  out.normals.resize(lines.size());
  out.count.resize(lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto& line = lines[i];
    const Eigen::Index n = line.cols();
    out.normals[i].setZero(3, n);
    out.count[i].assign(static_cast<std::size_t>(n), 0);
    std::vector<Eigen::Index> up, down;
    if (i > 0) up = detail::nearest_by_merge(line, lines[i - 1]);
    if (i + 1 < lines.size()) down = detail::nearest_by_merge(line, lines[i + 1]);
    for (Eigen::Index j = 0; j < n; ++j) {
      const Point P = line.col(j);
      Point mean = Point::Zero();
      Eigen::Matrix<Scalar, 3, 3> second = Eigen::Matrix<Scalar, 3, 3>::Zero();
      int k = 0;
      const auto add_range = [&](const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& l,
                                 Eigen::Index centre) {
        const Eigen::Index lo = std::max<Eigen::Index>(0, centre - m);
        const Eigen::Index hi = std::min<Eigen::Index>(l.cols() - 1, centre + m);
        for (Eigen::Index q = lo; q <= hi; ++q) {
          const Point d = l.col(q) - P;  // centred on P for conditioning
          if (d.squaredNorm() > max_d2) continue;
          mean += d;
          second += d * d.transpose();
          ++k;
        }
      };
      add_range(line, j);
      const auto js = static_cast<std::size_t>(j);
      if (!up.empty() && up[js] >= 0) add_range(lines[i - 1], up[js]);
      if (!down.empty() && down[js] >= 0) add_range(lines[i + 1], down[js]);
      if (k >= 3) {
        mean /= Scalar(k);
        const Eigen::Matrix<Scalar, 3, 3> cov = second / Scalar(k) - mean * mean.transpose();
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix<Scalar, 3, 3>> es;
        es.computeDirect(cov);
        // Collinear neighbourhoods (one line only) have two vanishing eigenvalues: no normal.
        const auto ev = es.eigenvalues();
        Point nrm = es.eigenvectors().col(0);
        if (ev(1) > Scalar(1e-6) * ev(2) &&
            detail::orient_and_normalize(nrm, P, options.viewpoint)) {
          out.normals[i].col(j) = nrm;
          out.count[i][js] = static_cast<std::uint8_t>(std::min(k, 255));
          continue;
        }
      }
      ++out.missing;
    }
  }
  return out;
}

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

}  // namespace detail

namespace detail {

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

/// Angular error statistics of estimated against true normals (degrees).
struct NormalErrorStats {
  std::size_t compared = 0;  ///< pairs where both normals exist
  double mean_deg = 0, median_deg = 0, p95_deg = 0, max_deg = 0;
};

/// Compares unit normals pairwise (zero vectors, i.e. missing, are skipped). The angle is
/// atan2(|a × b|, a · b), accurate at small angles. `unsigned_axis` compares up to sign.
template <typename Scalar>
NormalErrorStats compare_normals(const std::vector<Eigen::Matrix<Scalar, 3, 1>>& estimated,
                                 const std::vector<Eigen::Matrix<Scalar, 3, 1>>& truth,
                                 bool unsigned_axis = false) {
  detail::require(estimated.size() == truth.size(), "compare_normals: ", estimated.size(),
                  " estimates for ", truth.size(), " true normals");
  std::vector<double> deg;
  deg.reserve(estimated.size());
  for (std::size_t i = 0; i < estimated.size(); ++i) {
    const Eigen::Vector3d a = estimated[i].template cast<double>();
    const Eigen::Vector3d b = truth[i].template cast<double>();
    if (!(a.squaredNorm() > 0) || !(b.squaredNorm() > 0) || !a.allFinite() || !b.allFinite()) {
      continue;
    }
    double d = a.dot(b);
    if (unsigned_axis) d = std::abs(d);
    deg.push_back(std::atan2(a.cross(b).norm(), d) * 180.0 / 3.14159265358979323846);
  }
  NormalErrorStats s;
  s.compared = deg.size();
  if (deg.empty()) return s;
  double sum = 0;
  for (double d : deg) sum += d;
  s.mean_deg = sum / double(deg.size());
  std::sort(deg.begin(), deg.end());
  const auto q = [&](double f) {
    const auto at = static_cast<std::size_t>(std::ceil(f * double(deg.size()))) - 1;
    return deg[std::min(at, deg.size() - 1)];
  };
  s.median_deg = q(0.5);
  s.p95_deg = q(0.95);
  s.max_deg = deg.back();
  return s;
}

}  // namespace scrubplan
