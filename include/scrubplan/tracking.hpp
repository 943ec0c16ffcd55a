// scrubplan/tracking.hpp — how far an executed motion strayed from the planned path: the
// distance of every executed point (e.g. the TCP of each simulator tick) to the polyline through
// the planned points (the TCP of each setpoint). Both sequences are in time order, so the search
// for the nearest planned segment walks forward with the execution (a window around the last
// match; holds and lags are fine, a path that crosses itself is not confused). O(n · window).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cstddef>
#include <limits>
#include <vector>

#include "scrubplan/error.hpp"

namespace scrubplan {

template <typename Scalar>
struct PathDeviation {
  Scalar max = 0;            ///< m
  Scalar mean = 0;           ///< m
  std::size_t compared = 0;  ///< executed points measured
  std::size_t max_at = 0;    ///< index of the executed point of the max
};

/// Distance of each executed point to the planned polyline (see the file comment). `window`:
/// planned segments searched on either side of the last match.
/// @throws scrubplan::Error if `planned` is empty or a point is not finite.
template <typename Scalar>
PathDeviation<Scalar> path_deviation(const std::vector<Eigen::Matrix<Scalar, 3, 1>>& planned,
                                     const std::vector<Eigen::Matrix<Scalar, 3, 1>>& executed,
                                     std::size_t window = 64) {
  detail::require(!planned.empty(), "path_deviation: no planned point");
  PathDeviation<Scalar> out;
  const auto segment_distance = [&](std::size_t k, const Eigen::Matrix<Scalar, 3, 1>& p) {
    const auto& a = planned[k];
    if (k + 1 >= planned.size()) return (p - a).norm();
    const Eigen::Matrix<Scalar, 3, 1> ab = planned[k + 1] - a;
    const Scalar len2 = ab.squaredNorm();
    const Scalar t =
        len2 > 0 ? std::clamp((p - a).dot(ab) / len2, Scalar(0), Scalar(1)) : Scalar(0);
    return (p - (a + t * ab)).norm();
  };
  std::size_t at = 0;
  double sum = 0;
  for (std::size_t i = 0; i < executed.size(); ++i) {
    const auto& p = executed[i];
    detail::require(p.allFinite(), "path_deviation: executed point ", i, " is not finite");
    const std::size_t lo = at > window ? at - window : 0;
    const std::size_t hi = std::min(planned.size(), at + window + 1);
    Scalar best = std::numeric_limits<Scalar>::infinity();
    std::size_t best_k = at;
    for (std::size_t k = lo; k < hi; ++k) {
      const Scalar d = segment_distance(k, p);
      if (d < best) {
        best = d;
        best_k = k;
      }
    }
    at = best_k;
    sum += double(best);
    if (best > out.max) {
      out.max = best;
      out.max_at = i;
    }
    ++out.compared;
  }
  out.mean = out.compared ? Scalar(sum / double(out.compared)) : Scalar(0);
  return out;
}

/// The TCP path deviation of an executed joint motion from a planned one: every joint vector of
/// both through `base_T_flange_of(q)` (the arm's forward kinematics) and `flange_T_tool` to the
/// tool centre point, then path_deviation() (m). E.g. the streamed setpoints against the joints
/// of a controller's executed log (robot::streamed_joints()).
/// @throws scrubplan::Error if `planned_q` is empty or a point is not finite.
template <typename Scalar, typename Forward, typename PlannedQ, typename ExecutedQ>
PathDeviation<Scalar> tcp_path_deviation(
    const Forward& base_T_flange_of,
    const Eigen::Transform<Scalar, 3, Eigen::Isometry>& flange_T_tool, const PlannedQ& planned_q,
    const ExecutedQ& executed_q, std::size_t window = 64) {
  const auto tcp = [&](const auto& qs) {
    std::vector<Eigen::Matrix<Scalar, 3, 1>> out;
    out.reserve(qs.size());
    for (const auto& q : qs) out.push_back((base_T_flange_of(q) * flange_T_tool).translation());
    return out;
  };
  return path_deviation(tcp(planned_q), tcp(executed_q), window);
}

}  // namespace scrubplan
