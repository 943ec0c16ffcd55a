// scrubplan/normals.hpp — surface normals: the paper's dual triangulation (§3.2.2, eq. 7–9)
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

#include "scrubplan/cloud.hpp"
#include "scrubplan/error.hpp"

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

// Rows of a cloud as a structure of arrays in `Work` precision: x, y, z and a validity mask m
// (1 = valid; an invalid entry has m = 0 and coordinates 0). `rows` rows of `stride` entries.
template <typename Work>
struct SoaRows {
  std::size_t rows = 0, stride = 0;
  std::vector<Work> x, y, z, m;
  void resize(std::size_t n_rows, std::size_t n_stride) {
    rows = n_rows;
    stride = n_stride;
    const std::size_t n = n_rows * n_stride;
    for (auto* v : {&x, &y, &z, &m}) {
      if (v->size() < n) v->resize(n);
    }
  }
  void clear_row(std::size_t k) {
    for (auto* v : {&x, &y, &z, &m}) {
      std::fill(v->begin() + static_cast<std::ptrdiff_t>(k * stride),
                v->begin() + static_cast<std::ptrdiff_t>((k + 1) * stride), Work(0));
    }
  }
};

// The buffers of the smoothed dense path: a ring of 2·smoothing + 1 input rows, one row of
// column sums (padded by `smoothing` zeros each side), a ring of 2·radius + 1 smoothed rows
// (padded by `radius` invalid entries each side) plus one all-invalid row for the rows outside
// the image, and one row of results.
template <typename Work>
struct DenseSmoothBuffers {
  SoaRows<Work> stage, column, smoothed, result;
  std::vector<const Work*> row_pointers;  // the stage rows of one vertical sum, per channel
};

}  // namespace detail

/// Reusable buffers of the dense estimators: keep one per camera stream so that repeated frames
/// allocate nothing (fresh multi-megabyte buffers cost a page fault per 4 KiB page, more than the
/// arithmetic; docs/PERFORMANCE.md). The smoothed dual triangulation needs only a few rows of
/// buffers (a few hundred KiB at 640 px); reusing the output `DenseNormals` as well matters more.
template <typename Scalar>
struct DenseNormalWorkspace {
  detail::DenseSmoothBuffers<float> rows;  ///< the smoothed path's row buffers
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

// dst[j] = Σ_q rows[q][j], q < nq (nq ≥ 1), j < n.
inline void sum_rows(float* __restrict dst, const float* const* rows, std::size_t nq,
                     std::size_t n) {
  std::size_t j = 0;
#if defined(__SSE2__)
  for (; j + 4 <= n; j += 4) {
    __m128 acc = _mm_loadu_ps(rows[0] + j);
    for (std::size_t q = 1; q < nq; ++q) acc = _mm_add_ps(acc, _mm_loadu_ps(rows[q] + j));
    _mm_storeu_ps(dst + j, acc);
  }
#endif
  for (; j < n; ++j) {
    float acc = rows[0][j];
    for (std::size_t q = 1; q < nq; ++q) acc += rows[q][j];
    dst[j] = acc;
  }
}

// The horizontal box of k taps over the column sums b* (entry j sums b[j .. j + k)) and the
// mean at the entries whose centre mask is set; the others become invalid: x = y = 0, m = 0 and
// z = NaN, so that every depth comparison with them fails (the normal kernel needs no mask).
inline void box_row(float* __restrict x, float* __restrict y, float* __restrict z,
                    float* __restrict m, const float* bx, const float* by, const float* bz,
                    const float* bm, std::size_t k, const float* __restrict centre, std::size_t n) {
  std::size_t j = 0;
#if defined(__SSE2__)
  const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
  const __m128 nan = _mm_set1_ps(std::numeric_limits<float>::quiet_NaN());
  const auto taps = [k](const float* b) {
    __m128 acc = _mm_loadu_ps(b);
    for (std::size_t d = 1; d < k; ++d) acc = _mm_add_ps(acc, _mm_loadu_ps(b + d));
    return acc;
  };
  for (; j + 4 <= n; j += 4) {
    const __m128 ok = _mm_cmpgt_ps(_mm_loadu_ps(centre + j), zero);
    const __m128 cnt = _mm_or_ps(_mm_and_ps(ok, taps(bm + j)), _mm_andnot_ps(ok, one));
    const __m128 inv = _mm_and_ps(ok, _mm_div_ps(one, cnt));
    _mm_storeu_ps(x + j, _mm_mul_ps(taps(bx + j), inv));
    _mm_storeu_ps(y + j, _mm_mul_ps(taps(by + j), inv));
    _mm_storeu_ps(z + j,
                  _mm_or_ps(_mm_and_ps(ok, _mm_mul_ps(taps(bz + j), inv)), _mm_andnot_ps(ok, nan)));
    _mm_storeu_ps(m + j, _mm_and_ps(ok, one));
  }
#endif
  for (; j < n; ++j) {
    float sx = 0, sy = 0, sz = 0, sm = 0;
    for (std::size_t d = 0; d < k; ++d) {
      sx += bx[j + d];
      sy += by[j + d];
      sz += bz[j + d];
      sm += bm[j + d];
    }
    const bool ok = centre[j] > 0.0f;
    const float inv = ok ? 1.0f / sm : 0.0f;
    x[j] = sx * inv;
    y[j] = sy * inv;
    z[j] = ok ? sz * inv : std::numeric_limits<float>::quiet_NaN();
    m[j] = ok ? 1.0f : 0.0f;
  }
}

// Points p[0..n) into SoA float rows: coordinates (0 where invalid) and the mask (1 = valid).
// Validity is tested after the conversion (a NaN or an infinity makes (x−x)+(y−y)+(z−z) NaN),
// so a double beyond the float range is invalid too.
template <typename Scalar>
void convert_row(const Eigen::Matrix<Scalar, 3, 1>* __restrict p, std::size_t n,
                 float* __restrict x, float* __restrict y, float* __restrict z,
                 float* __restrict m) {
  std::size_t j = 0;
#if defined(__SSE2__)
  if constexpr (std::is_same_v<Scalar, double>) {
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
    for (; j + 4 <= n; j += 4) {
      const double* d = p[j].data();  // 12 packed doubles: x0 y0 z0 x1 y1 z1 …
      const __m128d a = _mm_loadu_pd(d), b = _mm_loadu_pd(d + 2), c = _mm_loadu_pd(d + 4);
      const __m128d e = _mm_loadu_pd(d + 6), f = _mm_loadu_pd(d + 8), g = _mm_loadu_pd(d + 10);
      const auto pair = [](__m128d lo, __m128d hi) {
        return _mm_movelh_ps(_mm_cvtpd_ps(lo), _mm_cvtpd_ps(hi));
      };
      const __m128 X = pair(_mm_shuffle_pd(a, b, 2), _mm_shuffle_pd(e, f, 2));
      const __m128 Y = pair(_mm_shuffle_pd(a, c, 1), _mm_shuffle_pd(e, g, 1));
      const __m128 Z = pair(_mm_shuffle_pd(b, c, 2), _mm_shuffle_pd(f, g, 2));
      const __m128 t = _mm_add_ps(_mm_add_ps(_mm_sub_ps(X, X), _mm_sub_ps(Y, Y)), _mm_sub_ps(Z, Z));
      const __m128 ok = _mm_cmpeq_ps(t, zero);
      _mm_storeu_ps(x + j, _mm_and_ps(ok, X));
      _mm_storeu_ps(y + j, _mm_and_ps(ok, Y));
      _mm_storeu_ps(z + j, _mm_and_ps(ok, Z));
      _mm_storeu_ps(m + j, _mm_and_ps(ok, one));
    }
  }
#endif
  for (; j < n; ++j) {
    const float X = static_cast<float>(p[j].x()), Y = static_cast<float>(p[j].y()),
                Z = static_cast<float>(p[j].z());
    const bool ok = (X - X) + (Y - Y) + (Z - Z) == 0.0f;
    x[j] = ok ? X : 0.0f;
    y[j] = ok ? Y : 0.0f;
    z[j] = ok ? Z : 0.0f;
    m[j] = ok ? 1.0f : 0.0f;
  }
}

// Whether the smoothed path writes its output rows with non-temporal (streaming) stores, which
// skip the read-for-ownership of the output lines (3.7 MB in float, 7.4 MB in double at
// 640 × 480) but leave them out of the cache for the caller. Off: on the bench machine the
// difference was within the run-to-run noise (docs/PERFORMANCE.md).
#ifndef SCRUBPLAN_DENSE_STREAM_STORES
#define SCRUBPLAN_DENSE_STREAM_STORES 0
#endif

// One result row (SoA floats nx, ny, nz and the count nc) into the output's points and count
// bytes; returns how many pixels with pm > 0 got no normal.
template <typename Out>
std::size_t write_row(const float* __restrict nx, const float* __restrict ny,
                      const float* __restrict nz, const float* __restrict nc,
                      const float* __restrict pm, std::size_t n,
                      Eigen::Matrix<Out, 3, 1>* __restrict normals,
                      std::uint8_t* __restrict count) {
  std::size_t j = 0, missing = 0;
#if defined(__SSE2__)
  const __m128 zero = _mm_setzero_ps();
  static constexpr std::uint8_t bits[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
  // Scalar head up to a 16-byte aligned group of 4 (float) or 2 (double) points.
  const auto aligned = [&](std::size_t i) {
    return (reinterpret_cast<std::uintptr_t>(normals[i].data()) & 15U) == 0;
  };
  constexpr std::size_t head_max = std::is_same_v<Out, float> ? 4 : 2;
  for (std::size_t h = 0; h < head_max && j < n && !aligned(j); ++h, ++j) {
    normals[j] = Eigen::Matrix<Out, 3, 1>(Out(nx[j]), Out(ny[j]), Out(nz[j]));
    count[j] = static_cast<std::uint8_t>(nc[j]);
    missing += (pm[j] > 0.0f && !(nc[j] > 0.0f)) ? 1U : 0U;
  }
  if (j < n && aligned(j)) {
    for (; j + 4 <= n; j += 4) {
      const __m128 x = _mm_loadu_ps(nx + j), y = _mm_loadu_ps(ny + j), z = _mm_loadu_ps(nz + j);
      const __m128 c = _mm_loadu_ps(nc + j);
      Out* dst = normals[j].data();
      if constexpr (std::is_same_v<Out, float>) {
        // SoA → AoS: x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3.
        const __m128 xy01 = _mm_unpacklo_ps(x, y), xy23 = _mm_unpackhi_ps(x, y);
        const __m128 t = _mm_shuffle_ps(z, xy01, _MM_SHUFFLE(3, 2, 1, 0));  // z0 z1 x1 y1
        const __m128 o0 = _mm_shuffle_ps(xy01, t, _MM_SHUFFLE(2, 0, 1, 0));
        const __m128 o1 = _mm_shuffle_ps(t, xy23, _MM_SHUFFLE(1, 0, 1, 3));
        const __m128 w = _mm_shuffle_ps(z, xy23, _MM_SHUFFLE(3, 2, 3, 2));  // z2 z3 x3 y3
        const __m128 o2 = _mm_shuffle_ps(w, w, _MM_SHUFFLE(1, 3, 2, 0));
#if SCRUBPLAN_DENSE_STREAM_STORES
        _mm_stream_ps(dst, o0);
        _mm_stream_ps(dst + 4, o1);
        _mm_stream_ps(dst + 8, o2);
#else
        _mm_store_ps(dst, o0);
        _mm_store_ps(dst + 4, o1);
        _mm_store_ps(dst + 8, o2);
#endif
      } else {
        const __m128d X0 = _mm_cvtps_pd(x), X1 = _mm_cvtps_pd(_mm_movehl_ps(x, x));
        const __m128d Y0 = _mm_cvtps_pd(y), Y1 = _mm_cvtps_pd(_mm_movehl_ps(y, y));
        const __m128d Z0 = _mm_cvtps_pd(z), Z1 = _mm_cvtps_pd(_mm_movehl_ps(z, z));
        const __m128d o[6] = {_mm_unpacklo_pd(X0, Y0),   _mm_shuffle_pd(Z0, X0, 2),
                              _mm_unpackhi_pd(Y0, Z0),   _mm_unpacklo_pd(X1, Y1),
                              _mm_shuffle_pd(Z1, X1, 2), _mm_unpackhi_pd(Y1, Z1)};
        for (int k = 0; k < 6; ++k) {
#if SCRUBPLAN_DENSE_STREAM_STORES
          _mm_stream_pd(dst + 2 * k, o[k]);
#else
          _mm_store_pd(dst + 2 * k, o[k]);
#endif
        }
      }
      const __m128i ci = _mm_cvttps_epi32(c);
      const __m128i c8 = _mm_packus_epi16(_mm_packs_epi32(ci, ci), _mm_setzero_si128());
      const auto c32 = static_cast<std::uint32_t>(_mm_cvtsi128_si32(c8));
      std::memcpy(count + j, &c32, 4);
      const __m128 lost =
          _mm_andnot_ps(_mm_cmpgt_ps(c, zero), _mm_cmpgt_ps(_mm_loadu_ps(pm + j), zero));
      missing += bits[_mm_movemask_ps(lost)];
    }
  }
#endif
  for (; j < n; ++j) {
    normals[j] = Eigen::Matrix<Out, 3, 1>(Out(nx[j]), Out(ny[j]), Out(nz[j]));
    count[j] = static_cast<std::uint8_t>(nc[j]);
    missing += (pm[j] > 0.0f && !(nc[j] > 0.0f)) ? 1U : 0U;
  }
  return missing;
}

// One row of the smoothed four-triangle normals. p*, u*, d*: the smoothed centre row and the
// rows `r` up and down, each entry j the window's pixel j (a padded row: p[j ± r] exist); m = 1
// where valid (not read here: invalid entries have z = NaN, see box_row). Writes the unit normal
// toward (vx, vy, vz) or 0, and the triangle count or 0.
struct DualRow {
  const float *px, *py, *pz, *pm, *ux, *uy, *uz, *um, *dx, *dy, *dz, *dm;
  std::size_t r, n;
  float jump_abs, jump_rel, vx, vy, vz;
  float *nx, *ny, *nz, *nc;

  // Entry j by the scalar path (the vector path's tail and its reference).
  void scalar(std::size_t j) const {
    const float Px = px[j], Py = py[j], Pz = pz[j];
    const float bound = jump_abs + jump_rel * Pz;
    float o[4][3];
    float h[4];
    const float* qx[4] = {px + r, ux, px - r, dx};  // R, U, L, D
    const float* qy[4] = {py + r, uy, py - r, dy};
    const float* qz[4] = {pz + r, uz, pz - r, dz};
    for (int k = 0; k < 4; ++k) {
      const bool use = std::abs(Pz - qz[k][j]) <= bound;  // false when either z is NaN
      h[k] = use ? 1.0f : 0.0f;
      o[k][0] = use ? qx[k][j] - Px : 0.0f;
      o[k][1] = use ? qy[k][j] - Py : 0.0f;
      o[k][2] = use ? qz[k][j] - Pz : 0.0f;
    }
    // Σ o_k × o_{k+1} (cyclic) = (o_R − o_L) × (o_U − o_D), as the vector path.
    const float hx = o[0][0] - o[2][0], hy = o[0][1] - o[2][1], hz = o[0][2] - o[2][2];
    const float gx = o[1][0] - o[3][0], gy = o[1][1] - o[3][1], gz = o[1][2] - o[3][2];
    const float sx = hy * gz - hz * gy, sy = hz * gx - hx * gz, sz = hx * gy - hy * gx;
    const float used = (h[0] + h[2]) * (h[1] + h[3]);
    const float len2 = sx * sx + sy * sy + sz * sz;
    const bool ok = used > 0.0f && len2 > 0.0f && len2 <= std::numeric_limits<float>::max();
    const float inv = ok ? 1.0f / std::sqrt(len2) : 0.0f;
    const float toward = sx * (vx - Px) + sy * (vy - Py) + sz * (vz - Pz);
    const float k = toward < 0.0f ? -inv : inv;
    nx[j] = sx * k;
    ny[j] = sy * k;
    nz[j] = sz * k;
    nc[j] = ok ? used : 0.0f;
  }

  void run() const {
    std::size_t j = 0;
#if defined(__SSE2__)
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
    const __m128 abs_mask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    const __m128 sign_mask = _mm_castsi128_ps(_mm_set1_epi32(std::int32_t(0x80000000U)));
    const __m128 big = _mm_set1_ps(std::numeric_limits<float>::max());
    const __m128 ja = _mm_set1_ps(jump_abs), jr = _mm_set1_ps(jump_rel);
    const __m128 Vx = _mm_set1_ps(vx), Vy = _mm_set1_ps(vy), Vz = _mm_set1_ps(vz);
    for (; j + 4 <= n; j += 4) {
      const __m128 Px = _mm_loadu_ps(px + j), Py = _mm_loadu_ps(py + j), Pz = _mm_loadu_ps(pz + j);
      const __m128 bound = _mm_add_ps(ja, _mm_mul_ps(jr, Pz));
      // Neighbour offsets from P, zero where the neighbour is invalid or across a depth jump.
      const auto take = [&](const float* qx, const float* qy, const float* qz, __m128& ox,
                            __m128& oy, __m128& oz) {
        const __m128 Qz = _mm_loadu_ps(qz + j);
        // Invalid entries (and an invalid P) have z = NaN: the comparison fails, no mask needed.
        const __m128 h = _mm_cmple_ps(_mm_and_ps(_mm_sub_ps(Pz, Qz), abs_mask), bound);
        ox = _mm_and_ps(h, _mm_sub_ps(_mm_loadu_ps(qx + j), Px));
        oy = _mm_and_ps(h, _mm_sub_ps(_mm_loadu_ps(qy + j), Py));
        oz = _mm_and_ps(h, _mm_sub_ps(Qz, Pz));
        return _mm_and_ps(h, one);
      };
      __m128 ax, ay, az, bx, by, bz, cx, cy, cz, ex, ey, ez;
      const __m128 h0 = take(px + r, py + r, pz + r, ax, ay, az);
      const __m128 h1 = take(ux, uy, uz, bx, by, bz);
      const __m128 h2 = take(px - r, py - r, pz - r, cx, cy, cz);
      const __m128 h3 = take(dx, dy, dz, ex, ey, ez);
      const auto mul = [](__m128 a, __m128 b) { return _mm_mul_ps(a, b); };
      const auto crs = [&](__m128 a1, __m128 a2, __m128 b1, __m128 b2) {
        return _mm_sub_ps(mul(a1, b2), mul(a2, b1));
      };
      // Σ d_k × d_{k+1} over R, U, L, D (cyclic) = (d_R − d_L) × (d_U − d_D), an identity of
      // the cross product that holds whichever offsets are zero.
      const __m128 hx = _mm_sub_ps(ax, cx), hy = _mm_sub_ps(ay, cy), hz = _mm_sub_ps(az, cz);
      const __m128 gx = _mm_sub_ps(bx, ex), gy = _mm_sub_ps(by, ey), gz = _mm_sub_ps(bz, ez);
      const __m128 sx = crs(hy, hz, gy, gz);
      const __m128 sy = crs(hz, hx, gz, gx);
      const __m128 sz = crs(hx, hy, gx, gy);
      // Consecutive used pairs: h0h1 + h1h2 + h2h3 + h3h0 = (h0 + h2)(h1 + h3).
      const __m128 used = mul(_mm_add_ps(h0, h2), _mm_add_ps(h1, h3));
      const __m128 len2 = _mm_add_ps(_mm_add_ps(mul(sx, sx), mul(sy, sy)), mul(sz, sz));
      const __m128 ok = _mm_and_ps(_mm_cmpgt_ps(used, zero),
                                   _mm_and_ps(_mm_cmpgt_ps(len2, zero), _mm_cmple_ps(len2, big)));
      const __m128 safe = _mm_or_ps(_mm_and_ps(ok, len2), _mm_andnot_ps(ok, one));
      const __m128 inv = _mm_and_ps(ok, _mm_div_ps(one, _mm_sqrt_ps(safe)));
      const __m128 toward =
          _mm_add_ps(_mm_add_ps(mul(sx, _mm_sub_ps(Vx, Px)), mul(sy, _mm_sub_ps(Vy, Py))),
                     mul(sz, _mm_sub_ps(Vz, Pz)));
      const __m128 k = _mm_xor_ps(inv, _mm_and_ps(_mm_cmplt_ps(toward, zero), sign_mask));
      _mm_storeu_ps(nx + j, mul(sx, k));
      _mm_storeu_ps(ny + j, mul(sy, k));
      _mm_storeu_ps(nz + j, mul(sz, k));
      _mm_storeu_ps(nc + j, _mm_and_ps(ok, used));
    }
#endif
    for (; j < n; ++j) scalar(j);
  }
};

// The smoothed dense dual triangulation in single precision, streamed over rows: each input row
// is converted once into a ring of 2s + 1 rows, the (2s + 1)² box mean of the valid points is a
// vertical then a horizontal sum of those rows, and the four-triangle normal of row w is
// computed as soon as the smoothed row w + radius exists — a working set of a few hundred KiB
// instead of whole-image tables. The per-pixel loops have no branches (the neighbours are
// selected by masks, the triangles summed as Σ d_k × d_{k+1} over the neighbour offsets
// d_k = n_k − P, zero when neighbour k is not used, which equals Σ (n_k − P) × (n_{k+1} − n_k)
// over the used consecutive pairs and, over the whole cycle, (d_R − d_L) × (d_U − d_D): one cross
// product per pixel).
template <typename Scalar, typename Out>
void dense_dual_smoothed(const PointCloud<Scalar>& cloud, const DenseNormalOptions<Scalar>& options,
                         DenseSmoothBuffers<float>& buf, DenseNormals<Out>& out) {
  using F = float;
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  const std::size_t W = cloud.width, H = cloud.height;
  const std::size_t ub = std::min(options.u_begin, W), ue = std::min(options.u_end, W);
  const std::size_t vb = std::min(options.v_begin, H), ve = std::min(options.v_end, H);
  if (ub >= ue || vb >= ve) {
    zero_dense_range(out, 0, W * H);
    return;
  }
  const auto r = static_cast<std::size_t>(options.radius);
  const auto s = static_cast<std::size_t>(options.smoothing);
  // Smoothed points are needed in the window and `r` around it; input `s` around that.
  const std::size_t su0 = ub > r ? ub - r : 0, su1 = std::min(W, ue + r);
  const std::size_t sv0 = vb > r ? vb - r : 0, sv1 = std::min(H, ve + r);
  const std::size_t iu0 = su0 > s ? su0 - s : 0, iu1 = std::min(W, su1 + s);
  const std::size_t K1 = 2 * s + 1, K2 = 2 * r + 1;
  const std::size_t in_w = iu1 - iu0;            // stage row: columns iu0..iu1
  const std::size_t col_w = in_w + 2 * s;        // column sums, padded by s zeros each side
  const std::size_t sm_w = (su1 - su0) + 2 * r;  // smoothed row, padded by r invalid each side
  buf.stage.resize(K1, in_w);
  buf.column.resize(1, col_w);
  buf.column.clear_row(0);
  buf.smoothed.resize(K2 + 1, sm_w);  // the last row: all invalid
  for (std::size_t k = 0; k <= K2; ++k) buf.smoothed.clear_row(k);
  std::fill(buf.smoothed.z.begin(),
            buf.smoothed.z.begin() + static_cast<std::ptrdiff_t>((K2 + 1) * sm_w),
            std::numeric_limits<F>::quiet_NaN());  // invalid entries: see box_row
  buf.result.resize(1, ue - ub);
  if (buf.row_pointers.size() < 4 * K1) buf.row_pointers.resize(4 * K1);

  const Point* pts = cloud.points.data();
  const auto stage_row = [&](std::size_t q) {  // input row q → stage slot q mod K1
    const std::size_t o = (q % K1) * in_w;
    convert_row(pts + q * W + iu0, in_w, buf.stage.x.data() + o, buf.stage.y.data() + o,
                buf.stage.z.data() + o, buf.stage.m.data() + o);
  };
  const auto smooth_row = [&](std::size_t t) {  // smoothed row t → smoothed slot t mod K2
    const std::size_t q0 = t >= s ? t - s : 0, q1 = std::min(H, t + s + 1);
    // Vertical sums of the stage rows q0..q1 into the padded column row.
    const std::size_t nq = q1 - q0;
    const F** rows = buf.row_pointers.data();  // 4 groups of K1: x, y, z, m
    for (std::size_t q = q0; q < q1; ++q) {
      const std::size_t o = (q % K1) * in_w;
      rows[q - q0] = buf.stage.x.data() + o;
      rows[K1 + q - q0] = buf.stage.y.data() + o;
      rows[2 * K1 + q - q0] = buf.stage.z.data() + o;
      rows[3 * K1 + q - q0] = buf.stage.m.data() + o;
    }
    sum_rows(buf.column.x.data() + s, rows, nq, in_w);
    sum_rows(buf.column.y.data() + s, rows + K1, nq, in_w);
    sum_rows(buf.column.z.data() + s, rows + 2 * K1, nq, in_w);
    sum_rows(buf.column.m.data() + s, rows + 3 * K1, nq, in_w);
    // Horizontal sums over 2s + 1 columns and the means: smoothed column u (su0 ≤ u < su1)
    // is the window whose first tap is column sum u − iu0 (padded by s), at the valid pixels
    // only (the centre's own mask, from its stage row).
    const std::size_t n = su1 - su0, first = su0 - iu0;
    const std::size_t o = (t % K2) * sm_w + r;
    box_row(buf.smoothed.x.data() + o, buf.smoothed.y.data() + o, buf.smoothed.z.data() + o,
            buf.smoothed.m.data() + o, buf.column.x.data() + first, buf.column.y.data() + first,
            buf.column.z.data() + first, buf.column.m.data() + first, K1,
            buf.stage.m.data() + (t % K1) * in_w + first, n);
  };
  const F jump_abs = static_cast<F>(options.max_depth_jump_abs);
  const F jump_rel = static_cast<F>(options.max_depth_jump_rel);
  const F vx = static_cast<F>(options.viewpoint.x()), vy = static_cast<F>(options.viewpoint.y()),
          vz = static_cast<F>(options.viewpoint.z());
  std::size_t missing = 0;
  const auto slot = [&](std::ptrdiff_t w) -> std::size_t {  // smoothed slot of row w
    return (w < 0 || w >= std::ptrdiff_t(H)) ? K2 : std::size_t(w) % K2;
  };
  const auto dual_row = [&](std::size_t w) {
    const std::ptrdiff_t iw = std::ptrdiff_t(w), ir = std::ptrdiff_t(r);
    // Pixel u of the window is entry u − su0 + r of a padded smoothed row.
    const std::size_t oc = slot(iw) * sm_w + r + (ub - su0);
    const std::size_t ou = slot(iw - ir) * sm_w + r + (ub - su0);
    const std::size_t od = slot(iw + ir) * sm_w + r + (ub - su0);
    const F* __restrict px = buf.smoothed.x.data() + oc;
    const F* __restrict py = buf.smoothed.y.data() + oc;
    const F* __restrict pz = buf.smoothed.z.data() + oc;
    const F* __restrict pm = buf.smoothed.m.data() + oc;
    const F* __restrict ux = buf.smoothed.x.data() + ou;
    const F* __restrict uy = buf.smoothed.y.data() + ou;
    const F* __restrict uz = buf.smoothed.z.data() + ou;
    const F* __restrict um = buf.smoothed.m.data() + ou;
    const F* __restrict dx = buf.smoothed.x.data() + od;
    const F* __restrict dy = buf.smoothed.y.data() + od;
    const F* __restrict dz = buf.smoothed.z.data() + od;
    const F* __restrict dm = buf.smoothed.m.data() + od;
    const std::size_t n = ue - ub;
    const DualRow kernel{px,
                         py,
                         pz,
                         pm,
                         ux,
                         uy,
                         uz,
                         um,
                         dx,
                         dy,
                         dz,
                         dm,
                         r,
                         n,
                         jump_abs,
                         jump_rel,
                         vx,
                         vy,
                         vz,
                         buf.result.x.data(),
                         buf.result.y.data(),
                         buf.result.z.data(),
                         buf.result.m.data()};
    kernel.run();
    const std::size_t row = w * W;
    missing += write_row(buf.result.x.data(), buf.result.y.data(), buf.result.z.data(),
                         buf.result.m.data(), pm, n, out.normals.data() + row + ub,
                         out.count.data() + row + ub);
    zero_dense_range(out, row, row + ub);
    zero_dense_range(out, row + ue, row + W);
  };

  zero_dense_range(out, 0, vb * W);
  // Stage rows up to q_next − 1 are converted; smoothed row t needs rows up to t + s.
  std::size_t q_next = sv0 > s ? sv0 - s : 0;
  for (std::size_t t = sv0; t < sv1; ++t) {
    for (; q_next < std::min(H, t + s + 1); ++q_next) stage_row(q_next);
    smooth_row(t);
    if (t >= vb + r && t - r < ve) dual_row(t - r);
  }
  // The last window rows, whose lower neighbour row is outside the image.
  for (std::size_t w = std::max(vb, sv1 > r ? sv1 - r : 0); w < ve; ++w) dual_row(w);
  zero_dense_range(out, ve * W, H * W);
#if defined(__SSE2__) && SCRUBPLAN_DENSE_STREAM_STORES
  _mm_sfence();  // the streamed rows are visible before the result is used
#endif
  out.missing = missing;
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
/// and the four triangles are computed in single precision (a vectorized row stream; within
/// 1e-4 rad of a double-precision evaluation, 2.5–6.7e-5 in tests/test_normals.cpp).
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
