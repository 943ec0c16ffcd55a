// scrubplan/plan/tracking.hpp — how far an executed motion strayed from the planned one, two ways.
// path_deviation: the distance of every executed point (e.g. the TCP of each simulator tick) to
// the polyline through the planned points (the TCP of each setpoint). Both sequences are in time
// order, so the search for the nearest planned segment walks forward with the execution (a window
// around the last match; holds and lags are fine, a path that crosses itself is not confused).
// O(n · window). time_aligned_deviation: the distance of every executed point to the planned
// point of the same instant (setpoint k at k · period), the lag included, with the lag estimated
// beside it: a motion that runs late on the right path is 0 by the first and not by the second.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <optional>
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

/// How an executed motion kept to the planned one in time (time_aligned_deviation()).
template <typename Scalar>
struct TimeAlignedDeviation {
  Scalar max = 0;              ///< m: the largest |executed(t) − planned(t)|, the lag included
  Scalar mean = 0;             ///< m
  Scalar p99 = 0;              ///< m: nearest-rank 99th percentile
  std::size_t compared = 0;    ///< executed samples measured
  std::size_t max_at = 0;      ///< index of the executed sample of the max
  double clock_offset = 0;     ///< s: executed time − planned time (given, or estimated)
  double lag = 0;              ///< s: the delay τ fitting executed(t) ≈ planned(t − τ) best
  Scalar max_lag_removed = 0;  ///< m: the largest |executed(t) − planned(t − lag)|
};

struct TimeAlignOptions {
  /// s: the executed clock minus the planned one (planned t = 0 at the first setpoint). Unset:
  /// the first executed sample (e.g. the simulator's first pass-through tick) is taken as the
  /// instant of the first setpoint: the transport delay before it is not seen, and the lag then
  /// reads up to one executed tick short.
  std::optional<double> clock_offset;
  double max_lag = 0.5;  ///< s: lags searched in [−max_lag, max_lag]
  double lag_step = 0;   ///< s: the search's scan step (0: a quarter of the period)
};

/// The error of each executed sample against the planned motion at the same instant, the lag
/// included: the planned points are setpoints at t = k · period (k from 0, the first send), the
/// planned position between two is their straight line, before the first the first and after
/// the last the last; executed sample i was at executed_t[i] − clock_offset on the planned clock.
/// path_deviation() forgives a motion that runs late along the path; this does not. The lag is
/// estimated beside it: the τ in [−max_lag, max_lag] minimizing Σ |executed_i − planned(t_i − τ)|²
/// (a scan at lag_step, ties to the smallest |τ|, then a golden-section search between the scan's
/// neighbours; 0 when the planned points never move). O(n · max_lag / lag_step).
/// @throws scrubplan::Error if `planned` is empty, the period or max_lag is not positive (max_lag
/// may be 0), the sizes of executed_t and executed differ, a time or point is not finite, or the
/// executed times decrease.
template <typename Scalar>
TimeAlignedDeviation<Scalar> time_aligned_deviation(
    const std::vector<Eigen::Matrix<Scalar, 3, 1>>& planned, double period,
    const std::vector<double>& executed_t, const std::vector<Eigen::Matrix<Scalar, 3, 1>>& executed,
    const TimeAlignOptions& o = {}) {
  using Vec = Eigen::Matrix<Scalar, 3, 1>;
  detail::require(!planned.empty(), "time_aligned_deviation: no planned point");
  detail::require(std::isfinite(period) && period > 0,
                  "time_aligned_deviation: the period must be positive, got ", period);
  detail::require(std::isfinite(o.max_lag) && o.max_lag >= 0,
                  "time_aligned_deviation: max_lag must be >= 0, got ", o.max_lag);
  detail::require(o.lag_step >= 0 && std::isfinite(o.lag_step),
                  "time_aligned_deviation: lag_step must be >= 0, got ", o.lag_step);
  detail::require(executed_t.size() == executed.size(),
                  "time_aligned_deviation: ", executed_t.size(), " times for ", executed.size(),
                  " executed points");
  bool moves = false;
  for (std::size_t k = 0; k < planned.size(); ++k) {
    detail::require(planned[k].allFinite(), "time_aligned_deviation: planned point ", k,
                    " is not finite");
    moves = moves || planned[k] != planned[0];
  }
  for (std::size_t i = 0; i < executed.size(); ++i) {
    detail::require(executed[i].allFinite() && std::isfinite(executed_t[i]),
                    "time_aligned_deviation: executed sample ", i, " is not finite");
    detail::require(i == 0 || executed_t[i] >= executed_t[i - 1],
                    "time_aligned_deviation: executed time ", i, " goes back");
  }
  TimeAlignedDeviation<Scalar> out;
  if (executed.empty()) return out;
  out.clock_offset = o.clock_offset ? *o.clock_offset : executed_t.front();
  detail::require(std::isfinite(out.clock_offset),
                  "time_aligned_deviation: the clock offset is not finite");
  const std::size_t last = planned.size() - 1;
  const auto planned_at = [&](double t) -> Vec {  // t on the planned clock
    const double x = t / period;
    if (!(x > 0)) return planned.front();
    if (x >= double(last)) return planned.back();
    const auto k = static_cast<std::size_t>(x);
    const Scalar u = Scalar(x - double(k));
    return planned[k] + u * (planned[k + 1] - planned[k]);
  };
  const auto error = [&](std::size_t i, double lag) {
    return (executed[i] - planned_at(executed_t[i] - out.clock_offset - lag)).norm();
  };
  const auto cost = [&](double lag) {
    double s = 0;
    for (std::size_t i = 0; i < executed.size(); ++i) {
      const double e = double(error(i, lag));
      s += e * e;
    }
    return s;
  };
  if (moves && o.max_lag > 0) {
    const double step = std::min(o.lag_step > 0 ? o.lag_step : period / 4, o.max_lag);
    const auto n = static_cast<long>(std::floor(o.max_lag / step));
    double best_lag = 0, best = cost(0);
    for (long j = 1; j <= n; ++j) {  // ±j · step, the smaller |τ| first
      for (const double lag : {double(j) * step, -double(j) * step}) {
        const double c = cost(lag);
        if (c < best) {
          best = c;
          best_lag = lag;
        }
      }
    }
    double a = std::max(-o.max_lag, best_lag - step), b = std::min(o.max_lag, best_lag + step);
    const double g = 0.5 * (std::sqrt(5.0) - 1);
    double x1 = b - g * (b - a), x2 = a + g * (b - a), f1 = cost(x1), f2 = cost(x2);
    for (int it = 0; it < 60 && b - a > 1e-12 * period; ++it) {
      if (f1 <= f2) {
        b = x2;
        x2 = x1;
        f2 = f1;
        x1 = b - g * (b - a);
        f1 = cost(x1);
      } else {
        a = x1;
        x1 = x2;
        f1 = f2;
        x2 = a + g * (b - a);
        f2 = cost(x2);
      }
    }
    const double refined = f1 <= f2 ? x1 : x2;
    out.lag = std::min(f1, f2) < best ? refined : best_lag;
  }
  std::vector<Scalar> errors(executed.size());
  double sum = 0;
  for (std::size_t i = 0; i < executed.size(); ++i) {
    errors[i] = error(i, 0);
    sum += double(errors[i]);
    if (errors[i] > out.max) {
      out.max = errors[i];
      out.max_at = i;
    }
    out.max_lag_removed = std::max(out.max_lag_removed, error(i, out.lag));
  }
  out.compared = executed.size();
  out.mean = Scalar(sum / double(out.compared));
  std::sort(errors.begin(), errors.end());
  const auto rank = static_cast<std::size_t>(std::ceil(0.99 * double(errors.size())));
  out.p99 = errors[std::min(errors.size() - 1, rank > 0 ? rank - 1 : 0)];
  return out;
}

/// time_aligned_deviation() of an executed joint motion against the planned setpoints, each
/// joint vector through `base_T_flange_of(q)` and `flange_T_tool` to the tool centre point (the
/// planned TCP between setpoints is their straight line: the joint-space step's bend, under a
/// micrometre at the streaming steps, is not modelled). `executed_t`: the executed samples'
/// times, e.g. the ExecRecord::t of the simulator log's pass-through ticks.
/// @throws scrubplan::Error as time_aligned_deviation().
template <typename Scalar, typename Forward, typename PlannedQ, typename ExecutedQ>
TimeAlignedDeviation<Scalar> tcp_time_aligned_deviation(
    const Forward& base_T_flange_of,
    const Eigen::Transform<Scalar, 3, Eigen::Isometry>& flange_T_tool, const PlannedQ& planned_q,
    double period, const std::vector<double>& executed_t, const ExecutedQ& executed_q,
    const TimeAlignOptions& o = {}) {
  const auto tcp = [&](const auto& qs) {
    std::vector<Eigen::Matrix<Scalar, 3, 1>> out;
    out.reserve(qs.size());
    for (const auto& q : qs) out.push_back((base_T_flange_of(q) * flange_T_tool).translation());
    return out;
  };
  return time_aligned_deviation(tcp(planned_q), period, executed_t, tcp(executed_q), o);
}

}  // namespace scrubplan
