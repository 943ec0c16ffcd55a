// scrubplan/surface/detail/dual_triangles.hpp — the four-triangle sum of the dual triangulation
// (paper §3.2.2, eq. 7–9) around one point, and the normalization and orientation of its normal:
// the kernel shared by the scan-line grid estimator (surface/normals.hpp) and the dense one
// (surface/dense_normals.hpp).
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace scrubplan {
namespace detail {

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

// n normalized (eq. 8–9) and turned toward `viewpoint` (n·(viewpoint − P) ≥ 0); false, and
// n = 0, when |n| is 0 or not finite.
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

}  // namespace detail
}  // namespace scrubplan
