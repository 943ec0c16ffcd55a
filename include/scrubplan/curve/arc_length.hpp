// scrubplan/curve/arc_length.hpp — arc length and constant-step sampling of a B-spline
// (paper §3.2.1, eq. 5–6), and the interpolation error report of the paper's Fig. 4.
//
// Three steppers walk the curve from u_min to u_max with nominal step l (metres of chord):
//  * first_order  — the paper's eq. 5–6 exactly: Δu_i = l / |p′(u_i)|, u_{i+1} = u_i + Δu_i.
//                   Its chord error is O(l²·κ) and grows where |p′| changes fast.
//  * second_order — the constant-feed Taylor step Δu = l/σ − l²·(p′·p″)/(2σ⁴), σ = |p′(u_i)|,
//                   from u(s): du/ds = 1/σ, d²u/ds² = −(p′·p″)/σ⁴. (Much of the CNC interpolator
//                   literature copies Yang & Kong's variable-feedrate quadratic term, which is
//                   only valid for a constant feed — Farouki, Pythagorean-Hodograph Curves,
//                   §29.2; for constant l, as here, the formula above is the exact
//                   second-order term.)
//  * corrected    — the second-order step as predictor, then safeguarded Halley iterations
//                   (Newton with the curvature term) on g(u) = |p(u) − p(u_i)| − l,
//                   g′(u) = c·p′/|c|, g″(u) = (|p′|² + c·p″ − g′²)/|c|, c = p(u) − p(u_i), so
//                   that consecutive samples are l apart to round-off (≤ 1e-9·l in double).
// Every stepper puts the first sample at u_min (the first data point) and the last exactly at
// u_max (the last data point); only that final step is shorter than l (it lies in (0, l]). The
// step fluctuation max/mean |chord − l|/l is taken over all steps but that final one.
// Each sample carries its true arc length s from the start (Gauss–Lobatto checked against
// Gauss–Legendre, split at knots). The curve is read from a BSplineEvaluator (per-span
// polynomials: p, p′, p″ and |p′| by Horner on the known span).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "scrubplan/curve/bspline.hpp"
#include "scrubplan/curve/detail/gauss_legendre.hpp"
#include "scrubplan/curve/interpolation.hpp"
#include "scrubplan/error.hpp"

namespace scrubplan {

/// The default relative tolerance of the arc-length quadrature: ε^0.6 (4e-10 in double,
/// 7e-5 in float). It bounds |G8 − G5|, the error of the 5-point rule; the 8-point value that is
/// returned is typically several orders more accurate (the tests check 1e-12 on closed forms).
template <typename Scalar>
Scalar default_length_tolerance() {
  return static_cast<Scalar>(
      std::pow(static_cast<double>(std::numeric_limits<Scalar>::epsilon()), 0.6));
}

enum class Stepper { first_order, second_order, corrected };

inline const char* to_string(Stepper s) {
  switch (s) {
    case Stepper::first_order:
      return "first-order";
    case Stepper::second_order:
      return "second-order";
    case Stepper::corrected:
      return "corrected";
  }
  return "unknown";
}

enum class StepStatus {
  ok,
  too_many_samples,    ///< length / step exceeds StepperOptions::max_samples
  degenerate_tangent,  ///< |p′(u)| = 0 at a sample: the curve stops (a cusp) and the step is
                       ///< undefined; the samples up to that point are returned
  step_too_small,      ///< the step does not advance u in this precision (l ≪ |p′|·ulp(u))
};

/// How ArcSample::s is computed.
enum class SampleLength {
  quadrature,  ///< the true arc length: adaptive Gauss–Legendre over each step (default)
  chord,       ///< the cumulative chord length (free; below the arc length by O(κ²l³/24) a step)
};

template <typename Scalar>
struct StepperOptions {
  Stepper method = Stepper::corrected;
  SampleLength sample_length = SampleLength::quadrature;
  /// Relative tolerance of the per-step quadrature (SampleLength::quadrature): 1e-7 of each
  /// step, i.e. s to 0.1 µm per metre of path (float: 1e-4).
  Scalar length_tolerance =
      std::max(Scalar(1e-7), Scalar(1e3) * std::numeric_limits<Scalar>::epsilon());
  /// Corrected stepper: stop Newton when |chord − l| ≤ chord_tolerance·l, or when the chord is
  /// at the round-off of the coordinates (16 ε·|p|), whichever is larger.
  Scalar chord_tolerance =
      std::max(Scalar(1e-12), Scalar(64) * std::numeric_limits<Scalar>::epsilon());
  int max_iterations = 60;
  std::size_t max_samples = 50'000'000;
};

/// One sample: arc length from the start (m), curve parameter, point (m), unit tangent.
template <typename Scalar, int Dim = 3>
struct ArcSample {
  Scalar s;
  Scalar u;
  Eigen::Matrix<Scalar, Dim, 1> point;
  Eigen::Matrix<Scalar, Dim, 1> tangent;
};

template <typename Scalar, int Dim = 3>
struct ArcLengthSampling {
  StepStatus status = StepStatus::ok;
  std::string message;  ///< empty when ok
  std::vector<ArcSample<Scalar, Dim>> samples;
  Scalar step = Scalar(0);              ///< the requested l
  Scalar max_fluctuation = Scalar(0);   ///< max |chord − l| / l over all but the final step
  Scalar mean_fluctuation = Scalar(0);  ///< mean of the same
  Scalar final_step = Scalar(0);        ///< chord of the final (shorter) step
  int max_newton_iterations = 0;        ///< corrected stepper: worst step
  bool ok() const { return status == StepStatus::ok; }
};

namespace detail {

// ∫_a^b speed(u) du on a piece where the integrand is smooth (no knot inside): the 8-point
// Gauss–Legendre value of each sub-piece, accepted when the 5-point value agrees with it within
// the sub-piece's share of the error budget tol·|∫| (so the total error is ≈ tol relative),
// otherwise bisected. 13 evaluations on a smooth piece; at most kMaxPieces sub-pieces and depth
// 30 whatever the integrand does (a cusp where |p′| → 0 is not smooth), so the cost is bounded.
template <typename Scalar, typename F>
Scalar adaptive_length(const F& speed, Scalar a, Scalar b, Scalar tol) {
  constexpr int kMaxPieces = 2048;
  struct Piece {
    Scalar a, b;
    int depth;
  };
  std::array<Piece, 40> stack{};
  std::size_t top = 0;
  stack[top++] = {a, b, 0};
  const Scalar width = b - a;
  Scalar budget = Scalar(-1);  // set from the first estimate
  Scalar total = Scalar(0);
  int pieces = 0;
  while (top > 0) {
    const Piece p = stack[--top];
    ++pieces;
    const Scalar g8 = integrate<GaussLegendre8>(speed, p.a, p.b);
    const Scalar g5 = integrate<GaussLegendre5>(speed, p.a, p.b);
    if (budget < Scalar(0)) {
      budget = tol * std::abs(g8);
    }
    const Scalar m = (p.a + p.b) / Scalar(2);
    const bool converged = std::abs(g8 - g5) <= budget * ((p.b - p.a) / width);
    if (converged || p.depth >= 30 || pieces >= kMaxPieces || top + 2 > stack.size() ||
        !(m > p.a && m < p.b)) {
      total += g8;
    } else {
      stack[top++] = {m, p.b, p.depth + 1};
      stack[top++] = {p.a, m, p.depth + 1};
    }
  }
  return total;
}

}  // namespace detail

/// ∫_a^b |p′(u)| du (metres): split at the knots inside (a, b) and integrated adaptively per
/// piece (Gauss–Legendre 8 checked against 5, bisected until they agree to
/// `relative_tolerance`). Does not allocate.
template <typename Scalar, int Dim>
Scalar arc_length_between(const BSpline<Scalar, Dim>& spline, Scalar a, Scalar b,
                          Scalar relative_tolerance = default_length_tolerance<Scalar>()) {
  detail::require(relative_tolerance > Scalar(0), "arc_length: tolerance must be > 0");
  if (!(b > a)) {
    return Scalar(0);
  }
  a = spline.clamp(a);
  b = spline.clamp(b);
  const auto speed = [&](Scalar u) { return spline.template derivatives<1>(u)[1].norm(); };
  const auto& k = spline.knots();
  const auto last = static_cast<Eigen::Index>(k.size()) - 1;
  Scalar total = Scalar(0);
  Scalar lo = a;
  for (Eigen::Index span = spline.find_span(a); lo < b; ++span) {
    const Scalar next = span + 1 <= last ? std::min(b, k[static_cast<std::size_t>(span + 1)]) : b;
    if (next > lo) {
      total += detail::adaptive_length(speed, lo, next, relative_tolerance);
    }
    lo = span + 1 <= last ? next : b;
  }
  return total;
}

/// Total arc length of the curve (m): arc_length_between(u_min, u_max). Does not allocate.
template <typename Scalar, int Dim>
Scalar arc_length(const BSpline<Scalar, Dim>& spline,
                  Scalar relative_tolerance = default_length_tolerance<Scalar>()) {
  return arc_length_between(spline, spline.u_min(), spline.u_max(), relative_tolerance);
}

namespace detail {

// p, p′, p″ at u (from the evaluator, on a known piece).
template <typename Scalar, int Dim>
struct CurvePoint {
  Scalar u;
  Eigen::Index piece;
  std::array<Eigen::Matrix<Scalar, Dim, 1>, 3> d;
};

// u inside the domain; `piece` is a hint, updated.
template <typename Scalar, int Dim>
CurvePoint<Scalar, Dim> curve_point(const BSplineEvaluator<Scalar, Dim>& ev, Scalar u,
                                    Eigen::Index& piece) {
  piece = ev.find_piece(u, piece);
  return {u, piece, ev.template derivatives_on<2>(piece, u)};
}

template <typename Scalar, int Dim>
ArcSample<Scalar, Dim> make_sample(Scalar s, const CurvePoint<Scalar, Dim>& c) {
  const Scalar speed = c.d[1].norm();
  ArcSample<Scalar, Dim> out{s, c.u, c.d[0], c.d[1]};
  out.tangent = speed > Scalar(0) ? Eigen::Matrix<Scalar, Dim, 1>(c.d[1] / speed)
                                  : Eigen::Matrix<Scalar, Dim, 1>::Zero();
  return out;
}

// ∫_a^b speed(u) du on a smooth piece, given speed(a) = fa and speed(b) = fb: the 5-point
// Gauss–Lobatto rule L5 (ends, ±√(3/7), midpoint; exact to degree 7) checked against the
// 3-point Gauss–Legendre rule G3 (midpoint, ±√(3/5); exact to degree 5), which shares its
// midpoint, so a piece costs 5 new evaluations. Accepted when |L5 − G3| (which bounds the error
// of G3; L5 is more accurate still) is within the piece's share of tol·|∫|, otherwise bisected,
// each half reusing the known ends; at most kMaxPieces sub-pieces and depth 30 whatever the
// integrand does.
template <typename Scalar, typename F>
Scalar lobatto_length(const F& speed, Scalar a, Scalar b, Scalar fa, Scalar fb, Scalar tol) {
  constexpr int kMaxPieces = 2048;
  struct Piece {
    Scalar a, b, fa, fb;
    int depth;
  };
  std::array<Piece, 40> stack;  // not value-initialized: written before read
  std::size_t top = 0;
  stack[top++] = {a, b, fa, fb, 0};
  const Scalar width = b - a;
  Scalar budget = Scalar(-1);  // set from the first estimate
  Scalar total = Scalar(0);
  int pieces = 0;
  while (top > 0) {
    const Piece p = stack[--top];
    ++pieces;
    const Scalar m = (p.a + p.b) / Scalar(2);
    const Scalar h = (p.b - p.a) / Scalar(2);
    const Scalar xl = h * Scalar(0.6546536707079771);    // √(3/7)
    const Scalar xg = h * Scalar(GaussLegendre3::x[2]);  // √(3/5)
    const Scalar fm = speed(m);
    const Scalar inner = speed(m - xl) + speed(m + xl);
    const Scalar ends = p.fa + p.fb;
    const Scalar lobatto =
        h * (Scalar(0.1) * ends + Scalar(49.0 / 90.0) * inner + Scalar(32.0 / 45.0) * fm);
    const Scalar gauss = h * (Scalar(GaussLegendre3::w[0]) * (speed(m - xg) + speed(m + xg)) +
                              Scalar(GaussLegendre3::w[1]) * fm);
    if (budget < Scalar(0)) {
      budget = tol * std::abs(lobatto);
    }
    const bool converged = std::abs(lobatto - gauss) <= budget * ((p.b - p.a) / width);
    if (converged || p.depth >= 30 || pieces >= kMaxPieces || top + 2 > stack.size() ||
        !(m > p.a && m < p.b)) {
      total += lobatto;
    } else {
      stack[top++] = {m, p.b, fm, p.fb, p.depth + 1};
      stack[top++] = {p.a, m, p.fa, fm, p.depth + 1};
    }
  }
  return total;
}

// ∫ |p′| over a step [a, b], split at the piece ends (each sub-piece integrated on its own
// polynomial). a lies in piece `piece` with |p′(a)| = fa there; |p′(b)| = fb in piece
// `piece_b` (reused when the last sub-piece is that piece, else evaluated).
template <typename Scalar, int Dim>
Scalar step_length(const BSplineEvaluator<Scalar, Dim>& ev, Eigen::Index piece, Scalar a, Scalar fa,
                   Scalar b, Eigen::Index piece_b, Scalar fb, Scalar tol) {
  Scalar total = Scalar(0);
  Scalar lo = a;
  Scalar flo = fa;
  for (Eigen::Index i = piece; i < ev.num_pieces(); ++i) {
    const Scalar hi = i + 1 < ev.num_pieces() ? std::min(b, ev.piece_end(i)) : b;
    const auto speed = [&ev, i](Scalar u) { return ev.speed_on(i, u); };
    if (hi > lo) {
      const Scalar fhi = (hi == b && i == piece_b) ? fb : speed(hi);
      total += lobatto_length(speed, lo, hi, flo, fhi, tol);
    }
    if (!(hi < b)) {
      break;
    }
    lo = hi;
    flo = ev.speed_on(i + 1, lo);
  }
  return total;
}

// The corrected step: the parameter u > u0 with |p(u) − p0| = l, starting from `guess`.
// Returns u_max (and sets `at_end`) if the chord never reaches l before the end. `last` holds
// the curve point of the last evaluated parameter (the returned one unless the bracket
// collapsed to round-off).
template <typename Scalar, int Dim>
Scalar corrected_step(const BSplineEvaluator<Scalar, Dim>& ev, Scalar u0,
                      const Eigen::Matrix<Scalar, Dim, 1>& p0, Scalar l, Scalar guess,
                      const StepperOptions<Scalar>& opt, bool& at_end, int& iterations,
                      Eigen::Index& piece, CurvePoint<Scalar, Dim>& last) {
  const Scalar u_end = ev.u_max();
  at_end = false;
  iterations = 0;
  // Safeguarded Halley iterations on g(u) = |p(u) − p0| − l from the predictor, which is
  // accurate to O(l³): usually one correction brings |g| to round-off. The bracket [a, b] with
  // g(a) < 0 ≤ g(b) (g(u0) = −l) grows as the iterations learn it; before a b is known, a step
  // that does not move forward doubles the distance from u0 instead.
  Scalar a = u0, b = u_end;
  bool have_b = false;
  // A strictly positive first trial step, even when l/σ underflows.
  const Scalar du = std::max(guess - u0, std::numeric_limits<Scalar>::epsilon() *
                                             std::max(std::abs(u0), u_end - ev.u_min()));
  Scalar u = std::min(u0 + du, u_end);
  last = curve_point(ev, u, piece);
  const Scalar tol =
      std::max(opt.chord_tolerance * l,
               Scalar(16) * std::numeric_limits<Scalar>::epsilon() * p0.cwiseAbs().maxCoeff());
  for (int it = 0; it < opt.max_iterations; ++it) {
    iterations = it + 1;
    const Eigen::Matrix<Scalar, Dim, 1> c = last.d[0] - p0;
    const Scalar r = c.norm();
    const Scalar gu = r - l;
    if (std::abs(gu) <= tol) {
      return u;
    }
    if (gu < Scalar(0)) {
      if (!(u < u_end)) {
        at_end = true;  // the chord never reaches l before the end
        return u_end;
      }
      a = u;
    } else {
      b = u;
      have_b = true;
    }
    // Halley's update (Newton with the curvature term, cubic convergence): g′ = c·p′/r,
    // g″ = (|p′|² + c·p″ − g′²)/r; Newton's if the Halley denominator is not positive.
    const Scalar dg = r > Scalar(0) ? c.dot(last.d[1]) / r : Scalar(0);
    Scalar next = std::numeric_limits<Scalar>::quiet_NaN();
    if (dg > Scalar(0)) {
      const Scalar ddg = (last.d[1].squaredNorm() + c.dot(last.d[2]) - dg * dg) / r;
      const Scalar den = Scalar(2) * dg * dg - gu * ddg;
      next = den > Scalar(0) ? u - Scalar(2) * gu * dg / den : u - gu / dg;
    }
    if (!have_b) {
      // Not bracketed yet: forward only, at most to the end; twice as far from u0 otherwise.
      if (!(next > a)) next = u0 + Scalar(2) * (a - u0);
      next = std::min(next, u_end);
    } else if (!(next > a && next < b)) {
      next = (a + b) / Scalar(2);
    }
    if (std::abs(next - u) <= Scalar(4) * std::numeric_limits<Scalar>::epsilon() * std::abs(u) ||
        (have_b && b - a <= Scalar(4) * std::numeric_limits<Scalar>::epsilon() * std::abs(b))) {
      return next;  // the bracket is at round-off: the best this precision can do
    }
    u = next;
    last = curve_point(ev, u, piece);
  }
  return u;
}

}  // namespace detail

/// Samples the curve at constant step l (metres) with the chosen stepper (see the file comment)
/// into `out`, reusing its sample buffer (no allocation once it has grown). The curve is read
/// from a BSplineEvaluator (the per-span polynomials of the spline: p, p′ and p″ by Horner on
/// the known span, to a few ulp of de Boor's values). Returns out.status.
/// @throws scrubplan::Error for a step that is not finite and > 0, bad options, or an empty
///         evaluator.
template <typename Scalar, int Dim>
StepStatus sample_arc_length(const BSplineEvaluator<Scalar, Dim>& ev, Scalar step,
                             const StepperOptions<Scalar>& options,
                             ArcLengthSampling<Scalar, Dim>& out) {
  detail::require(std::isfinite(step) && step > Scalar(0),
                  "sample_arc_length: step must be finite and > 0, got ", step);
  detail::require(options.chord_tolerance > Scalar(0) && options.max_iterations >= 1 &&
                      options.length_tolerance > Scalar(0),
                  "sample_arc_length: chord_tolerance and length_tolerance must be > 0 and "
                  "max_iterations >= 1");
  detail::require(!ev.empty(), "sample_arc_length: empty evaluator (assign a spline first)");
  out.status = StepStatus::ok;
  out.message.clear();
  out.samples.clear();
  out.step = step;
  out.max_fluctuation = Scalar(0);
  out.mean_fluctuation = Scalar(0);
  out.final_step = Scalar(0);
  out.max_newton_iterations = 0;
  const Scalar u_end = ev.u_max();
  Eigen::Index piece = 0;
  detail::CurvePoint<Scalar, Dim> cur = detail::curve_point(ev, ev.u_min(), piece);
  detail::CurvePoint<Scalar, Dim> next = cur;
  Scalar u = cur.u;
  Scalar s = Scalar(0);
  out.samples.push_back(detail::make_sample(s, cur));
  double fluct_sum = 0.0;
  std::size_t steps = 0;
  while (u < u_end) {
    if (out.samples.size() >= options.max_samples) {
      std::ostringstream os;
      os << "more than " << options.max_samples << " samples at step " << step << " m";
      out.status = StepStatus::too_many_samples;
      out.message = os.str();
      return out.status;
    }
    const auto& d = cur.d;
    const Scalar sigma = d[1].norm();
    if (!(sigma > Scalar(0))) {
      std::ostringstream os;
      os << "zero tangent |p'(u)| = 0 at u = " << u << " (a cusp); sampling stopped";
      out.status = StepStatus::degenerate_tangent;
      out.message = os.str();
      return out.status;
    }
    Scalar du = step / sigma;  // eq. 5
    if (options.method != Stepper::first_order) {
      const Scalar second =
          du - step * step * d[1].dot(d[2]) / (Scalar(2) * sigma * sigma * sigma * sigma);
      if (second > Scalar(0)) {
        du = second;
      }
    }
    Scalar u_next = u + du;  // eq. 6
    bool final_step = false;
    bool have_next = false;
    Eigen::Index hint = cur.piece;
    if (options.method == Stepper::corrected) {
      int iters = 0;
      u_next =
          detail::corrected_step(ev, u, d[0], step, u_next, options, final_step, iters, hint, next);
      have_next = true;
      out.max_newton_iterations = std::max(out.max_newton_iterations, iters);
    }
    if (!(u_next < u_end)) {
      u_next = u_end;
      final_step = true;
    }
    if (!(u_next > u)) {
      std::ostringstream os;
      os << "step " << step << " m is below the parameter resolution at u = " << u
         << " (|p'| = " << sigma << ")";
      out.status = StepStatus::step_too_small;
      out.message = os.str();
      return out.status;
    }
    if (!have_next || next.u != u_next) {
      next = detail::curve_point(ev, u_next, hint);
    }
    auto sample = detail::make_sample(s, next);
    const Scalar chord = (sample.point - out.samples.back().point).norm();
    s += options.sample_length == SampleLength::quadrature
             ? detail::step_length(ev, cur.piece, u, sigma, u_next, next.piece, next.d[1].norm(),
                                   options.length_tolerance)
             : chord;
    sample.s = s;
    if (final_step) {
      out.final_step = chord;
    } else {
      const Scalar f = std::abs(chord - step) / step;
      out.max_fluctuation = std::max(out.max_fluctuation, f);
      fluct_sum += static_cast<double>(f);
      ++steps;
    }
    out.samples.push_back(std::move(sample));
    u = u_next;
    cur = next;
  }
  out.mean_fluctuation =
      steps > 0 ? static_cast<Scalar>(fluct_sum / static_cast<double>(steps)) : Scalar(0);
  return out.status;
}

/// Samples the curve at constant step l (metres) from an evaluator built once (several
/// samplings of one spline, or a thread-local evaluator reused with assign()).
/// Allocates the sample vector (about length/l + 2 entries).
template <typename Scalar, int Dim>
ArcLengthSampling<Scalar, Dim> sample_arc_length(const BSplineEvaluator<Scalar, Dim>& ev,
                                                 Scalar step,
                                                 const StepperOptions<Scalar>& options = {}) {
  ArcLengthSampling<Scalar, Dim> out;
  sample_arc_length(ev, step, options, out);
  return out;
}

/// Samples the curve at constant step l (metres) with the chosen stepper (see the file comment).
///
/// Allocates the sample vector (about length/l + 2 entries) and a BSplineEvaluator of the
/// spline (O(n)); use the evaluator overloads to reuse both.
/// @throws scrubplan::Error for a step that is not finite and > 0, or bad options.
template <typename Scalar, int Dim>
ArcLengthSampling<Scalar, Dim> sample_arc_length(const BSpline<Scalar, Dim>& spline, Scalar step,
                                                 const StepperOptions<Scalar>& options = {}) {
  detail::require(std::isfinite(step) && step > Scalar(0),
                  "sample_arc_length: step must be finite and > 0, got ", step);
  return sample_arc_length(BSplineEvaluator<Scalar, Dim>(spline), step, options);
}

/// The paper's Fig. 4: how far the sampled trajectory (the polyline through the samples) lies
/// from each data point, and how far the spline itself lies from it at its parameter.
template <typename Scalar>
struct InterpolationError {
  std::vector<Scalar> per_point;     ///< distance of data point i to the sample polyline (m)
  Scalar max = Scalar(0);            ///< max of per_point
  Scalar mean = Scalar(0);           ///< mean of per_point
  Scalar max_at_params = Scalar(0);  ///< max |p(ū_i) − P_i|: the interpolation residual (m)
};

/// Computes the Fig. 4 report for a fit and its samples. O(n log m). Allocates per_point.
/// @throws scrubplan::Error if the fit failed or there are no samples.
template <typename Scalar, int Dim>
InterpolationError<Scalar> interpolation_error(const Interpolation<Scalar, Dim>& fit,
                                               const ArcLengthSampling<Scalar, Dim>& sampling) {
  detail::require(fit.ok() && !sampling.samples.empty(),
                  "interpolation_error: needs a successful fit and at least one sample");
  const auto& spline = *fit.spline;
  const auto& smp = sampling.samples;
  InterpolationError<Scalar> out;
  const Eigen::Index n = fit.points.cols();
  out.per_point.resize(static_cast<std::size_t>(n));
  double sum = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto P = fit.points.col(i);
    const Scalar ui = fit.params[static_cast<std::size_t>(i)];
    out.max_at_params = std::max(out.max_at_params, (spline.evaluate(ui) - P).norm());
    // The samples bracketing ū_i (by parameter) and their neighbours.
    auto it = std::lower_bound(smp.begin(), smp.end(), ui,
                               [](const ArcSample<Scalar, Dim>& a, Scalar v) { return a.u < v; });
    const auto j = static_cast<std::ptrdiff_t>(it - smp.begin());
    Scalar best = std::numeric_limits<Scalar>::infinity();
    const auto m = static_cast<std::ptrdiff_t>(smp.size());
    for (std::ptrdiff_t a = std::max<std::ptrdiff_t>(0, j - 2); a <= std::min(m - 1, j + 1); ++a) {
      const auto& A = smp[static_cast<std::size_t>(a)].point;
      if (a + 1 >= m) {
        best = std::min(best, (P - A).norm());
        continue;
      }
      const auto& B = smp[static_cast<std::size_t>(a + 1)].point;
      const Eigen::Matrix<Scalar, Dim, 1> ab = B - A;
      const Scalar len2 = ab.squaredNorm();
      const Scalar t =
          len2 > Scalar(0) ? std::clamp((P - A).dot(ab) / len2, Scalar(0), Scalar(1)) : Scalar(0);
      best = std::min(best, (P - (A + t * ab)).norm());
    }
    out.per_point[static_cast<std::size_t>(i)] = best;
    out.max = std::max(out.max, best);
    sum += static_cast<double>(best);
  }
  out.mean = static_cast<Scalar>(sum / static_cast<double>(n));
  return out;
}

}  // namespace scrubplan
