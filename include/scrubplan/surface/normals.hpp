// scrubplan/surface/normals.hpp — surface normals on the scan-line grid: the paper's dual
// triangulation (§3.2.2, eq. 7–9) and a PCA baseline. The same estimators over a whole organized
// cloud are in surface/dense_normals.hpp, their error statistics in surface/normal_error.hpp.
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
// PCA baseline: the eigenvector of the smallest eigenvalue of the covariance of the grid
// neighbourhood (samples around P on its own line and around the nearest on the adjacent lines).
//
// Results never hold NaN: a point without a normal has the zero vector and `count` 0.
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/surface/detail/dual_triangles.hpp"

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

}  // namespace scrubplan
