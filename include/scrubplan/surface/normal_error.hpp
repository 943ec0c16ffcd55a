// scrubplan/surface/normal_error.hpp — angular error statistics of estimated normals against
// true ones (the accuracy studies of the normal estimators: surface/normals.hpp,
// surface/dense_normals.hpp).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/math.hpp"

namespace scrubplan {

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
    deg.push_back(std::atan2(a.cross(b).norm(), d) * 180.0 / kPi);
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
