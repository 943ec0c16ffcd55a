// scrubplan/curve/interpolation.hpp — global B-spline interpolation through data points
// (the paper's 型值点, §3.2.1): the scan-line points P_i become a clamped non-uniform cubic
// p(u) with p(ū_i) = P_i.
//
// Steps (Piegl & Tiller, The NURBS Book, §9.2.1–9.2.2):
//  1. screen the points: non-finite coordinates are an error; consecutive points closer than
//     `duplicate_tolerance` are merged (the later one is dropped and reported) or rejected;
//  2. parameters ū_i: chord length (default), centripetal (√chord) or uniform, on [0, 1];
//  3. knots by averaging, u_{j+k} = (1/k) Σ_{i=j}^{j+k−1} ū_i (with end tangents: eq. 9.21);
//  4. the collocation system Σ_j N_{j,k}(ū_i) d_j = P_i, banded with bandwidth ≤ k, solved by
//     a banded LU in O(n) time and memory — no dense matrix is formed.
//
// Expected failures (too few points, a NaN from the camera, duplicates under the strict policy)
// come back as a FitStatus in the result; misuse (a bad option) throws scrubplan::Error.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "scrubplan/curve/bspline.hpp"
#include "scrubplan/curve/detail/banded.hpp"
#include "scrubplan/error.hpp"

namespace scrubplan {

/// How the data points are given parameters ū_i ∈ [0, 1].
enum class Parametrization {
  chord_length,  ///< ū_i − ū_{i−1} ∝ |P_i − P_{i−1}| (default; the paper's choice)
  centripetal,   ///< ū_i − ū_{i−1} ∝ |P_i − P_{i−1}|^½ (Lee 1989)
  uniform,       ///< ū_i = i / (n − 1)
};

/// What to do with consecutive points closer than the duplicate tolerance.
enum class DuplicatePolicy {
  merge,   ///< keep the first of each run, drop the others and report them (default)
  reject,  ///< fail with FitStatus::duplicate_points
};

/// The outcome of an interpolation.
enum class FitStatus {
  ok,
  too_few_points,    ///< fewer than 2 distinct points
  non_finite_point,  ///< a coordinate is NaN or infinite
  duplicate_points,  ///< duplicates found under DuplicatePolicy::reject
  singular_system,   ///< the collocation matrix is singular (parameters/knots violate
                     ///< Schoenberg–Whitney; only possible with caller-supplied knots)
};

inline const char* to_string(FitStatus s) {
  switch (s) {
    case FitStatus::ok:
      return "ok";
    case FitStatus::too_few_points:
      return "too few points";
    case FitStatus::non_finite_point:
      return "non-finite point";
    case FitStatus::duplicate_points:
      return "duplicate points";
    case FitStatus::singular_system:
      return "singular collocation system";
  }
  return "unknown";
}

inline const char* to_string(Parametrization p) {
  switch (p) {
    case Parametrization::chord_length:
      return "chord";
    case Parametrization::centripetal:
      return "centripetal";
    case Parametrization::uniform:
      return "uniform";
  }
  return "unknown";
}

template <typename Scalar, int Dim = 3>
struct InterpolationOptions {
  using Point = Eigen::Matrix<Scalar, Dim, 1>;
  /// Requested degree k ≥ 1 (cubic by default). With fewer points than k + 1 the degree is
  /// lowered to n − 1 (n + 1 with both end tangents); the spline reports the degree used.
  int degree = 3;
  Parametrization parametrization = Parametrization::chord_length;
  DuplicatePolicy duplicates = DuplicatePolicy::merge;
  /// Consecutive points at a distance ≤ this (metres) are duplicates. Must be ≥ 0; 0 merges
  /// only exact repeats. The default, 1 µm, is far below any depth camera's resolution.
  Scalar duplicate_tolerance = Scalar(1e-6);
  /// Optional end tangent directions (any non-zero length; normalized). The derivative imposed
  /// is t̂ · L, with L the length of the data polygon, the magnitude |p′| has under the chord
  /// parametrization on [0, 1]. Both or either may be given.
  std::optional<Point> start_tangent;
  std::optional<Point> end_tangent;
};

/// One dropped duplicate: input index `dropped` was within `distance` of kept input index `kept`.
template <typename Scalar>
struct MergedPoint {
  Eigen::Index dropped;
  Eigen::Index kept;
  Scalar distance;
};

/// The result of interpolate(): the spline and the bookkeeping that explains it.
template <typename Scalar, int Dim = 3>
struct Interpolation {
  using Spline = BSpline<Scalar, Dim>;
  FitStatus status = FitStatus::ok;
  std::string message;                      ///< empty when ok, else one line naming the problem
  std::optional<Spline> spline;             ///< set iff status == ok
  std::vector<Scalar> params;               ///< ū_i of the kept points, ū_0 = 0, ū_{n−1} = 1
  std::vector<Eigen::Index> kept;           ///< input index of each kept point
  std::vector<MergedPoint<Scalar>> merged;  ///< the dropped duplicates
  Eigen::Matrix<Scalar, Dim, Eigen::Dynamic> points;  ///< the kept data points (columns)

  bool ok() const { return status == FitStatus::ok; }
  explicit operator bool() const { return ok(); }
};

namespace detail {

// Turns gaps g_i = |P_i − P_{i−1}| (g_0 ignored) into parameters ū_i ∈ [0, 1], in place.
template <typename Scalar>
void parameters_from_gaps(std::vector<Scalar>& u, Parametrization method) {
  const auto n = static_cast<Eigen::Index>(u.size());
  Scalar total = Scalar(0);
  u[0] = Scalar(0);
  for (Eigen::Index i = 1; i < n; ++i) {
    auto& v = u[static_cast<std::size_t>(i)];
    switch (method) {
      case Parametrization::chord_length:
        total += v;
        break;
      case Parametrization::centripetal:
        total += std::sqrt(v);
        break;
      case Parametrization::uniform:
        total = Scalar(i);
        break;
    }
    v = total;
  }
  require(total > Scalar(0), "parameters: all points coincide");
  for (Eigen::Index i = 1; i + 1 < n; ++i) {
    u[static_cast<std::size_t>(i)] /= total;
  }
  u.back() = Scalar(1);
}

}  // namespace detail

/// Parameters ū_i ∈ [0, 1] for distinct consecutive points (columns of `points`).
/// @pre at least 2 columns, consecutive points distinct (see interpolate()).
template <typename Derived>
std::vector<typename Derived::Scalar> parameters(const Eigen::MatrixBase<Derived>& points,
                                                 Parametrization method) {
  using Scalar = typename Derived::Scalar;
  const Eigen::Index n = points.cols();
  detail::require(n >= 2, "parameters: need at least 2 points, got ", n);
  std::vector<Scalar> u(static_cast<std::size_t>(n), Scalar(0));
  for (Eigen::Index i = 1; i < n; ++i) {
    u[static_cast<std::size_t>(i)] = (points.col(i) - points.col(i - 1)).norm();
  }
  detail::parameters_from_gaps(u, method);
  return u;
}

namespace detail {

// Averaged knots (eq. 9.8 / 9.21) into knots[0 .. ncp + degree], ncp = params + start + end:
// the parameter sequence with each imposed end's parameter counted twice, without copying it.
template <typename Scalar>
void average_knots_into(const Scalar* params, Eigen::Index np, int degree, bool start_derivative,
                        bool end_derivative, Scalar* knots) {
  const Eigen::Index lead = start_derivative ? 1 : 0;
  const Eigen::Index ncp = np + lead + (end_derivative ? 1 : 0);
  // seq(i) = params[i − lead] clamped to the ends: the doubled end parameters.
  const auto seq = [&](Eigen::Index i) {
    return params[std::clamp<Eigen::Index>(i - lead, 0, np - 1)];
  };
  for (int i = 0; i <= degree; ++i) {
    knots[i] = Scalar(0);
    knots[ncp + degree - i] = Scalar(1);
  }
  // u_{t+k+1} = (1/k) Σ_{i=t+1}^{t+k} seq_i, t = 0 … ncp−k−2 (O(n·k), no running-sum drift).
  const Eigen::Index interior = ncp - degree - 1;
  if (lead == 0 && degree == 3) {  // the default: no index mapping, unrolled
    for (Eigen::Index t = 0; t < interior; ++t) {
      knots[4 + t] = ((params[t + 1] + params[t + 2]) + params[t + 3]) / Scalar(3);
    }
  } else {
    for (Eigen::Index t = 0; t < interior; ++t) {
      Scalar sum = Scalar(0);
      for (Eigen::Index i = t + 1; i <= t + degree; ++i) {
        sum += seq(i);
      }
      knots[degree + 1 + t] = sum / Scalar(degree);
    }
  }
  // Round-off can break the order of nearly equal averages: keep them sorted inside [0, 1].
  for (Eigen::Index t = 0; t < interior; ++t) {
    Scalar& v = knots[degree + 1 + t];
    v = std::clamp(v, knots[degree + t], Scalar(1));
  }
}

}  // namespace detail

/// Clamped knots by averaging the parameters (Piegl & Tiller eq. 9.8). With an end derivative
/// imposed, that end's parameter is counted twice before averaging, which for both ends gives
/// exactly eq. 9.21. Returns n + (start) + (end) + k + 1 knots on [0, 1].
/// @throws scrubplan::Error if there are fewer than k + 1 conditions.
template <typename Scalar>
std::vector<Scalar> average_knots(const std::vector<Scalar>& params, int degree,
                                  bool start_derivative = false, bool end_derivative = false) {
  const auto np = static_cast<Eigen::Index>(params.size());
  const Eigen::Index ncp =
      np + (start_derivative && np > 0 ? 1 : 0) + (end_derivative && np > 0 ? 1 : 0);
  detail::require(degree >= 1 && ncp >= degree + 1, "average_knots: degree ", degree,
                  " needs at least ", degree + 1, " conditions, got ", ncp);
  std::vector<Scalar> knots(static_cast<std::size_t>(ncp + degree + 1));
  detail::average_knots_into(params.data(), np, degree, start_derivative, end_derivative,
                             knots.data());
  return knots;
}

template <typename Scalar, int Dim>
class InterpolationWorkspace;

namespace detail {
struct FitAccess;
}  // namespace detail

/// The reusable buffers of interpolate(points, options, workspace, result): with one workspace
/// and one result object kept across calls (e.g. every scan line of every frame), a fit
/// allocates nothing once the buffers have grown to the largest line (the result's kept points
/// and control points are Eigen matrices, which reallocate when the number of kept points
/// changes; everything else only grows). Not thread-safe: one workspace per thread.
template <typename Scalar, int Dim = 3>
class InterpolationWorkspace {
 public:
  InterpolationWorkspace() = default;

 private:
  friend struct detail::FitAccess;
  struct Row {
    Eigen::Index span;
    Scalar u;
    int order;  // 0: data point, 1: first derivative
    int which;  // derivative: 0 start, 1 end
  };
  std::vector<Scalar> factors_;                   // U of the totally positive elimination
  std::vector<Row> rows_;                         // the general path's row table
  std::vector<Scalar> rhs_;                       // the general path's right-hand sides
  detail::BandedLU<Scalar> lu_;                   // the general path's factorization
  typename BSpline<Scalar, Dim>::Storage spare_;  // spline storage kept across failed fits
};

namespace detail {

struct FitAccess {
  // The fast path for plain interpolation (no derivative rows) at a compile-time degree P: the
  // collocation matrix is totally positive, so it is eliminated without pivoting in one
  // streaming sweep — each row's basis values are computed, reduced by the previous rows' U
  // factors, and the right-hand side forward-substituted on the fly — then back-substituted.
  // O(n·P²) time, (P + 1)·n scalars of workspace; one division per row besides the basis (the
  // reciprocal pivot is stored), no data-dependent branch in the steady state. Returns false if
  // a pivot is tiny or the elements grow, so that the caller can take the pivoting path.
  // pts: Dim × n column-major; x: Dim × n column-major output.
  template <int P, typename Scalar, int Dim>
  static bool solve_tp(const Scalar* pts, Eigen::Index n, const Scalar* params, const Scalar* k,
                       std::vector<Scalar>& factors, Scalar* x) {
    constexpr int W = P + 1;
    // factors row r: [1 / U(r, r), U(r, r + 1), …, U(r, r + P)]. Written before read.
    factors.resize(static_cast<std::size_t>(n) * W);
    Scalar* f = factors.data();
    // Reciprocal knot differences R_w(i) = 1 / (k[i + w] − k[i]), w = 1..P, for a window of
    // indices: the basis of span s needs R_w(s − w + 1 … s), and spans only move forward, so
    // each is computed once, in a loop without dependencies (which the compiler vectorizes),
    // instead of P(P + 1)/2 divisions per row on the divider.
    constexpr Eigen::Index kWindow = 256;
    std::array<Scalar, P * kWindow> recip;
    Eigen::Index win = 0;  // recip[(w − 1)·kWindow + (i − win)] = R_w(i)
    Eigen::Index win_end = 0;
    const auto refill = [&](Eigen::Index from) {
      win = from;
      win_end = std::min<Eigen::Index>(from + kWindow, n);
      for (int w = 1; w <= P; ++w) {
        Scalar* rw = recip.data() + (w - 1) * kWindow;
        const Scalar* lo = k + win;
        const Scalar* hi = k + win + w;
        // Zero differences (clamped ends, repeated knots) give inf: never read, since every
        // denominator of a non-empty span is positive.
        for (Eigen::Index i = 0; i < win_end - win; ++i) {
          rw[i] = Scalar(1) / (hi[i] - lo[i]);
        }
      }
    };
    Eigen::Index span = P;
    refill(1);
    for (Eigen::Index r = 0; r < n; ++r) {
      const Scalar ur = params[r];
      if (ur >= k[n]) {
        span = n - 1;
      } else {  // one span per row on average: two branch-free steps, then the rare rest
        span += k[span + 1] <= ur ? 1 : 0;
        span += k[span + 1] <= ur ? 1 : 0;
        while (k[span + 1] <= ur) {
          ++span;
        }
      }
      // a[t] = A(r, r − P + t), t = 0..2P: the basis lands at offset o = span − r.
      const Eigen::Index o = span - r;
      if (o < 0 || o > P) {
        return false;  // Schoenberg–Whitney violated: the diagonal is outside the row
      }
      if (span >= win_end) {
        refill(span - P + 1);
      }
      // Cox–de Boor (Piegl & Tiller A2.2) into N[0..P], with the denominators
      // k[s+q+1] − k[s+1−j+q] read from the reciprocal window.
      std::array<Scalar, P + 1> N;
      {
        std::array<Scalar, P + 1> left;
        std::array<Scalar, P + 1> right;
        N[0] = Scalar(1);
        for (int j = 1; j <= P; ++j) {
          left[static_cast<std::size_t>(j)] = ur - k[span + 1 - j];
          right[static_cast<std::size_t>(j)] = k[span + j] - ur;
          const Scalar* rj = recip.data() + (j - 1) * kWindow + (span + 1 - j - win);
          Scalar saved = Scalar(0);
          for (int q = 0; q < j; ++q) {
            const Scalar tmp = N[static_cast<std::size_t>(q)] * rj[q];
            N[static_cast<std::size_t>(q)] = saved + right[static_cast<std::size_t>(q + 1)] * tmp;
            saved = left[static_cast<std::size_t>(j - q)] * tmp;
          }
          N[static_cast<std::size_t>(j)] = saved;
        }
      }
      // The only variable-offset step: place the basis at o through memory, then work on a
      // copy with constant indices only (which the compiler keeps in registers).
      std::array<Scalar, 2 * P + 1> placed{};
      for (int j = 0; j <= P; ++j) {
        placed[static_cast<std::size_t>(o + j)] = N[static_cast<std::size_t>(j)];
      }
      std::array<Scalar, 2 * P + 1> a = placed;
      std::array<Scalar, Dim> rhs;
      for (int d = 0; d < Dim; ++d) {
        rhs[static_cast<std::size_t>(d)] = pts[r * Dim + d];
      }
      for (int t = 0; t < P; ++t) {
        const Eigen::Index j = r - P + t;
        if (j < 0) {
          continue;
        }
        const Scalar* fj = f + j * W;
        const Scalar l = a[static_cast<std::size_t>(t)] * fj[0];
        for (int q = 1; q <= P; ++q) {
          a[static_cast<std::size_t>(t + q)] -= l * fj[q];
        }
        for (int d = 0; d < Dim; ++d) {
          rhs[static_cast<std::size_t>(d)] -= l * x[j * Dim + d];
        }
      }
      // Basis values are in [0, 1]: a pivot below 1e-10 or 1e8-fold growth means trouble.
      const Scalar piv = a[P];
      if (!(std::abs(piv) > Scalar(1e-10)) || std::abs(a[2 * P]) > Scalar(1e8)) {
        return false;
      }
      Scalar* fr = f + r * W;
      fr[0] = Scalar(1) / piv;
      for (int q = 1; q <= P; ++q) {
        fr[q] = a[static_cast<std::size_t>(P + q)];
      }
      for (int d = 0; d < Dim; ++d) {
        x[r * Dim + d] = rhs[static_cast<std::size_t>(d)];
      }
    }
    // Back substitution: the last P rows (fewer terms) first, then the rest without bounds
    // checks; x_{r+1} enters last (the shortest dependency chain).
    const auto back = [&](Eigen::Index r, int terms) {
      const Scalar* fr = f + r * W;
      std::array<Scalar, Dim> v;
      for (int d = 0; d < Dim; ++d) {
        v[static_cast<std::size_t>(d)] = x[r * Dim + d];
      }
      for (int q = terms; q >= 1; --q) {
        for (int d = 0; d < Dim; ++d) {
          v[static_cast<std::size_t>(d)] -= fr[q] * x[(r + q) * Dim + d];
        }
      }
      for (int d = 0; d < Dim; ++d) {
        x[r * Dim + d] = v[static_cast<std::size_t>(d)] * fr[0];
      }
    };
    Eigen::Index r = n - 1;
    for (; r >= 0 && r + P >= n; --r) {
      back(r, static_cast<int>(n - 1 - r));
    }
    for (; r >= 0; --r) {
      back(r, P);
    }
    return Eigen::Map<const Eigen::Matrix<Scalar, Dim, Eigen::Dynamic>>(x, Dim, n).allFinite();
  }

  // The general path: banded LU (without pivoting first, then with) of the collocation system
  // with optional derivative rows after the first data point and before the last one
  // (Piegl & Tiller §9.2.2). Writes the Dim × ncp control points into x.
  template <typename Scalar, int Dim>
  static bool solve_banded(const Eigen::Matrix<Scalar, Dim, Eigen::Dynamic>& points,
                           const Scalar* params, const Scalar* k, int degree,
                           const std::optional<Eigen::Matrix<Scalar, Dim, 1>>& d0,
                           const std::optional<Eigen::Matrix<Scalar, Dim, 1>>& d1,
                           InterpolationWorkspace<Scalar, Dim>& ws, Scalar* x) {
    using Spline = BSpline<Scalar, Dim>;
    const Eigen::Index n = points.cols();
    const Eigen::Index ncp = n + (d0 ? 1 : 0) + (d1 ? 1 : 0);
    const int p = degree;
    auto& rows = ws.rows_;
    rows.clear();
    rows.reserve(static_cast<std::size_t>(ncp));
    // The parameters are sorted: find each span by walking forward (O(1) amortized).
    Eigen::Index span = p;
    const auto span_at = [&](Scalar u) {
      if (u >= k[ncp]) {
        return ncp - 1;
      }
      while (span + 1 < ncp && k[span + 1] <= u) {
        ++span;
      }
      return span;
    };
    for (Eigen::Index i = 0; i < n; ++i) {
      const Scalar u = params[i];
      const Eigen::Index s = span_at(u);
      rows.push_back({s, u, 0, 0});
      if (i == 0 && d0) {
        rows.push_back({s, u, 1, 0});
      }
      if (i + 2 == n && d1) {
        const Scalar ue = params[n - 1];
        rows.push_back({Spline::span_of(k, ncp, p, ue), ue, 1, 1});
      }
    }
    // Bandwidth from the actual column ranges.
    int kl = 0;
    int ku = 0;
    for (Eigen::Index r = 0; r < ncp; ++r) {
      const Eigen::Index first = rows[static_cast<std::size_t>(r)].span - p;
      const Eigen::Index last = rows[static_cast<std::size_t>(r)].span;
      kl = std::max(kl, static_cast<int>(r - first));
      ku = std::max(ku, static_cast<int>(last - r));
    }
    // Row-major right-hand sides: the Dim coordinates of one unknown are contiguous, and the
    // memory is already the Dim × n column-major layout of the control points.
    using Rhs = Eigen::Map<
        Eigen::Matrix<Scalar, Eigen::Dynamic, Dim, Dim == 1 ? Eigen::ColMajor : Eigen::RowMajor>>;
    ws.rhs_.resize(static_cast<std::size_t>(ncp) * Dim);
    Rhs rhs(ws.rhs_.data(), ncp, Dim);
    auto& lu = ws.lu_;
    const auto assemble = [&]() {
      lu.reset(ncp, kl, ku);
      std::array<Scalar, 2 * (Spline::kMaxDegree + 1)> vals{};
      Eigen::Index data = 0;
      for (Eigen::Index r = 0; r < ncp; ++r) {
        const auto& row = rows[static_cast<std::size_t>(r)];
        const Scalar* v = vals.data();
        if (row.order == 0) {
          Spline::basis(k, p, row.span, row.u, vals.data());
        } else {
          Spline::basis_derivatives(k, p, row.span, row.u, 1, vals.data());
          v += p + 1;
        }
        Scalar* a = lu.row(r);
        for (int j = 0; j <= p; ++j) {
          a[row.span - p + j - r] = v[j];
        }
        if (row.order == 0) {
          rhs.row(r) = points.col(data).transpose();
          ++data;
        } else {
          rhs.row(r) = (row.which == 0 ? *d0 : *d1).transpose();
        }
      }
    };
    assemble();
    bool solved = false;
    if (lu.factorize(/*pivoting=*/false)) {  // the totally positive fast path
      lu.solve_in_place(rhs);
      solved = rhs.allFinite();
    }
    if (!solved) {
      assemble();
      if (!lu.factorize(/*pivoting=*/true)) {
        return false;
      }
      lu.solve_in_place(rhs);
      if (!rhs.allFinite()) {
        return false;
      }
    }
    std::copy(ws.rhs_.begin(), ws.rhs_.end(), x);
    return true;
  }

  // Solves the collocation system for given params and knots into x (Dim × ncp): the totally
  // positive sweep when it applies, else (or if it declines) the banded LU.
  template <typename Scalar, int Dim>
  static bool solve(const Eigen::Matrix<Scalar, Dim, Eigen::Dynamic>& points, const Scalar* params,
                    const Scalar* k, int degree,
                    const std::optional<Eigen::Matrix<Scalar, Dim, 1>>& d0,
                    const std::optional<Eigen::Matrix<Scalar, Dim, 1>>& d1,
                    InterpolationWorkspace<Scalar, Dim>& ws, Scalar* x) {
    const Eigen::Index n = points.cols();
    if (n < 1) {
      return false;
    }
    if (!d0 && !d1 && n >= degree + 1) {
      bool fast = false;
      switch (degree) {
        case 1:
          fast = solve_tp<1, Scalar, Dim>(points.data(), n, params, k, ws.factors_, x);
          break;
        case 2:
          fast = solve_tp<2, Scalar, Dim>(points.data(), n, params, k, ws.factors_, x);
          break;
        case 3:
          fast = solve_tp<3, Scalar, Dim>(points.data(), n, params, k, ws.factors_, x);
          break;
        default:
          break;
      }
      if (fast) {
        return true;
      }
    }
    return solve_banded(points, params, k, degree, d0, d1, ws, x);
  }

  template <typename Scalar, int Dim>
  static typename BSpline<Scalar, Dim>::Storage& spare(InterpolationWorkspace<Scalar, Dim>& ws) {
    return ws.spare_;
  }
};

}  // namespace detail

/// Interpolates the columns of `points` (Dim × n, metres) by a clamped B-spline, into `result`,
/// reusing `workspace` and the buffers of `result` (including its spline's knots and control
/// points): repeated fits allocate nothing once the buffers have grown (see
/// InterpolationWorkspace). The result is exactly what interpolate(points, options) returns.
/// Returns result.status.
/// @throws scrubplan::Error for the misuse listed at interpolate(points, options).
template <typename Derived>
FitStatus interpolate(
    const Eigen::MatrixBase<Derived>& points_in,
    const InterpolationOptions<typename Derived::Scalar, Derived::RowsAtCompileTime>& options,
    InterpolationWorkspace<typename Derived::Scalar, Derived::RowsAtCompileTime>& workspace,
    Interpolation<typename Derived::Scalar, Derived::RowsAtCompileTime>& result) {
  using Scalar = typename Derived::Scalar;
  constexpr int Dim = Derived::RowsAtCompileTime;
  static_assert(Dim != Eigen::Dynamic, "interpolate: the point dimension must be fixed");
  using Spline = BSpline<Scalar, Dim>;
  using Point = Eigen::Matrix<Scalar, Dim, 1>;
  detail::require(options.degree >= 1 && options.degree <= Spline::kMaxDegree,
                  "interpolate: degree must be in [1, ", Spline::kMaxDegree, "], got ",
                  options.degree);
  detail::require(options.degree >= 2 || (!options.start_tangent && !options.end_tangent),
                  "interpolate: end tangents need degree >= 2 (a degree-1 spline cannot take "
                  "a tangent condition), got degree ",
                  options.degree);
  detail::require(options.duplicate_tolerance >= Scalar(0),
                  "interpolate: duplicate_tolerance must be >= 0, got ",
                  options.duplicate_tolerance);
  for (const auto* t : {&options.start_tangent, &options.end_tangent}) {
    if (*t) {
      detail::require((*t)->allFinite() && (*t)->norm() > Scalar(0),
                      "interpolate: an end tangent must be finite and non-zero");
    }
  }

  // An expression argument is evaluated once (a plain matrix is used by reference, no copy).
  const auto& points = points_in.eval();
  Interpolation<Scalar, Dim>& out = result;
  // The spline storage to fill: the result's previous spline, else the workspace's spare.
  auto& spare = detail::FitAccess::spare(workspace);
  if (out.spline) {
    spare = std::move(*out.spline).release_storage();
    out.spline.reset();
  }
  out.status = FitStatus::ok;
  out.message.clear();
  out.params.clear();
  out.kept.clear();
  out.merged.clear();
  const Eigen::Index n_in = points.cols();
  auto failed = [&out](FitStatus s, const std::string& msg) {
    out.status = s;
    out.message = msg;
    return s;
  };
  // One pass: finiteness, consecutive duplicates, and the gaps between kept points, which give
  // the parameters and the polygon length without a second distance per point.
  // out.params first holds the gaps |P_kept[j] − P_kept[j−1]| (0 for j = 0), then the parameters.
  out.params.reserve(static_cast<std::size_t>(n_in));
  out.kept.reserve(static_cast<std::size_t>(n_in));
  for (Eigen::Index i = 0; i < n_in; ++i) {
    if (!points.col(i).allFinite()) {
      std::ostringstream os;
      os << "point " << i << " has a non-finite coordinate";
      return failed(FitStatus::non_finite_point, os.str());
    }
    Scalar d = Scalar(0);
    if (!out.kept.empty()) {
      const Eigen::Index last = out.kept.back();
      d = (points.col(i) - points.col(last)).norm();
      if (d <= options.duplicate_tolerance) {
        out.merged.push_back({i, last, d});
        continue;
      }
    }
    out.kept.push_back(i);
    out.params.push_back(d);
  }
  if (!out.merged.empty() && options.duplicates == DuplicatePolicy::reject) {
    std::ostringstream os;
    os.precision(6);
    const auto& m = out.merged.front();
    os << out.merged.size() << " duplicate point(s); first: point " << m.dropped << " is "
       << m.distance << " m from point " << m.kept << " (tolerance " << options.duplicate_tolerance
       << " m)";
    return failed(FitStatus::duplicate_points, os.str());
  }
  const auto n = static_cast<Eigen::Index>(out.kept.size());
  if (n < 2) {
    std::ostringstream os;
    os << "need at least 2 distinct points, got " << n;
    if (!out.merged.empty()) {
      os << " (" << out.merged.size() << " duplicate(s) merged)";
    }
    return failed(FitStatus::too_few_points, os.str());
  }
  if (out.merged.empty()) {
    out.points = points;
  } else {
    out.points.resize(Dim, n);
    for (Eigen::Index i = 0; i < n; ++i) {
      out.points.col(i) = points.col(out.kept[static_cast<std::size_t>(i)]);
    }
  }
  // Parameters ū_i on [0, 1] from the gaps (the same values as parameters()).
  Scalar polygon = Scalar(0);
  for (const Scalar g : out.params) {
    polygon += g;
  }
  detail::parameters_from_gaps(out.params, options.parametrization);
  std::optional<Point> d0;
  std::optional<Point> d1;
  if (options.start_tangent) {
    d0 = Point(options.start_tangent->normalized() * polygon);
  }
  if (options.end_tangent) {
    d1 = Point(options.end_tangent->normalized() * polygon);
  }
  const int extra = (d0 ? 1 : 0) + (d1 ? 1 : 0);
  const int degree = static_cast<int>(std::min<Eigen::Index>(options.degree, n + extra - 1));
  const Eigen::Index ncp = n + extra;
  spare.knots.resize(static_cast<std::size_t>(ncp + degree + 1));
  detail::average_knots_into(out.params.data(), n, degree, d0.has_value(), d1.has_value(),
                             spare.knots.data());
  spare.control_points.resize(Dim, ncp);
  if (!detail::FitAccess::solve(out.points, out.params.data(), spare.knots.data(), degree, d0, d1,
                                workspace, spare.control_points.data())) {
    return failed(FitStatus::singular_system,
                  "the collocation system is singular (near-coincident parameters)");
  }
  out.spline.emplace(degree, std::move(spare));
  return out.status;
}

/// Interpolates the columns of `points` (Dim × n, metres) by a clamped B-spline.
///
/// Allocates O(n) (use the workspace overload above to reuse the buffers). Returns a failed
/// status (never throws) for non-finite points, fewer than 2 distinct points, or duplicates
/// under DuplicatePolicy::reject.
/// @throws scrubplan::Error for a degree outside [1, BSpline::kMaxDegree], a negative or NaN
///         tolerance, or a zero / non-finite end tangent.
template <typename Derived>
Interpolation<typename Derived::Scalar, Derived::RowsAtCompileTime> interpolate(
    const Eigen::MatrixBase<Derived>& points,
    const InterpolationOptions<typename Derived::Scalar, Derived::RowsAtCompileTime>& options =
        {}) {
  InterpolationWorkspace<typename Derived::Scalar, Derived::RowsAtCompileTime> workspace;
  Interpolation<typename Derived::Scalar, Derived::RowsAtCompileTime> out;
  interpolate(points, options, workspace, out);
  return out;
}

/// Interpolates with caller-given parameters and knots (both validated), e.g. to reproduce
/// another library's fit. Returns std::nullopt if the system is singular.
/// @throws scrubplan::Error for inconsistent sizes, a degree outside [1, kMaxDegree], fewer than
///         degree + 1 points, knots violating the BSpline invariants, parameters that are not
///         finite, sorted and inside the knot domain, or non-finite points.
template <typename Scalar, int Dim>
std::optional<BSpline<Scalar, Dim>> interpolate_with(
    const Eigen::Matrix<Scalar, Dim, Eigen::Dynamic>& points, const std::vector<Scalar>& params,
    const std::vector<Scalar>& knots, int degree) {
  const Eigen::Index n = points.cols();
  detail::require(static_cast<Eigen::Index>(params.size()) == n,
                  "interpolate_with: ", params.size(), " parameters for ", n, " points");
  detail::require(static_cast<Eigen::Index>(knots.size()) == n + degree + 1,
                  "interpolate_with: need n + degree + 1 = ", n + degree + 1, " knots, got ",
                  knots.size());
  detail::require(points.allFinite(), "interpolate_with: non-finite point");
  detail::require(degree >= 1 && degree <= BSpline<Scalar, Dim>::kMaxDegree && n >= degree + 1,
                  "interpolate_with: degree ", degree, " with ", n,
                  " points (need 1 <= degree <= ", BSpline<Scalar, Dim>::kMaxDegree,
                  " and n >= degree + 1)");
  // The knots must make a valid spline (this throws with the violated invariant).
  const BSpline<Scalar, Dim> probe(degree, knots,
                                   Eigen::Matrix<Scalar, Dim, Eigen::Dynamic>::Zero(Dim, n));
  for (Eigen::Index i = 0; i < n; ++i) {
    const Scalar u = params[static_cast<std::size_t>(i)];
    detail::require(std::isfinite(u) && u >= probe.u_min() && u <= probe.u_max() &&
                        (i == 0 || params[static_cast<std::size_t>(i - 1)] <= u),
                    "interpolate_with: parameter ", i, " = ", u,
                    " is not finite, sorted and inside [", probe.u_min(), ", ", probe.u_max(), "]");
  }
  InterpolationWorkspace<Scalar, Dim> ws;
  Eigen::Matrix<Scalar, Dim, Eigen::Dynamic> ctrl(Dim, n);
  if (!detail::FitAccess::solve<Scalar, Dim>(points, params.data(), knots.data(), degree,
                                             std::nullopt, std::nullopt, ws, ctrl.data())) {
    return std::nullopt;
  }
  return BSpline<Scalar, Dim>(degree, knots, std::move(ctrl));
}

}  // namespace scrubplan
