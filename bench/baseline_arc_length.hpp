// bench/baseline_arc_length.hpp — the constant-step sampler as it was before the per-piece
// polynomial evaluator (commit 1d20c0a, include/scrubplan/curve/arc_length.hpp), kept verbatim
// under scrubplan_bench::baseline so that bench_arc_length.cpp can time the old and the new
// implementation in the same run. Not part of the library.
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

#include "scrubplan/curve/arc_length.hpp"

namespace scrubplan_bench::baseline {

using scrubplan::ArcLengthSampling;
using scrubplan::ArcSample;
using scrubplan::BSpline;
using scrubplan::default_length_tolerance;
using scrubplan::SampleLength;
using scrubplan::Stepper;
using scrubplan::StepperOptions;
using scrubplan::StepStatus;
namespace detail {
using scrubplan::detail::GaussLegendre5;
using scrubplan::detail::GaussLegendre8;
using scrubplan::detail::integrate;
using scrubplan::detail::require;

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

namespace detail {

template <typename Scalar, int Dim>
ArcSample<Scalar, Dim> make_sample(const BSpline<Scalar, Dim>& spline, Scalar s, Scalar u) {
  const auto d = spline.template derivatives<1>(u);
  const Scalar speed = d[1].norm();
  ArcSample<Scalar, Dim> out{s, u, d[0], d[1]};
  out.tangent = speed > Scalar(0) ? Eigen::Matrix<Scalar, Dim, 1>(d[1] / speed)
                                  : Eigen::Matrix<Scalar, Dim, 1>::Zero();
  return out;
}

// The corrected step: the parameter u > u0 with |p(u) − p0| = l, starting from `guess`.
// Returns u_max (and sets `at_end`) if the chord never reaches l before the end.
template <typename Scalar, int Dim>
Scalar corrected_step(const BSpline<Scalar, Dim>& spline, Scalar u0,
                      const Eigen::Matrix<Scalar, Dim, 1>& p0, Scalar l, Scalar guess,
                      const StepperOptions<Scalar>& opt, bool& at_end, int& iterations) {
  const Scalar u_end = spline.u_max();
  const auto g = [&](Scalar u) { return (spline.evaluate(u) - p0).norm() - l; };
  at_end = false;
  iterations = 0;
  // Bracket [a, b] with g(a) < 0 ≤ g(b). g(u0) = −l.
  Scalar a = u0;
  // A strictly positive first trial step, even when l/σ underflows.
  Scalar du = std::max(guess - u0, std::numeric_limits<Scalar>::epsilon() *
                                       std::max(std::abs(u0), u_end - spline.u_min()));
  Scalar b = std::min(u0 + du, u_end);
  Scalar gb = g(b);
  while (gb < Scalar(0)) {
    if (b >= u_end) {
      at_end = true;
      return u_end;
    }
    a = b;
    du *= Scalar(2);
    b = std::min(u0 + du, u_end);
    gb = g(b);
  }
  // Safeguarded Newton inside [a, b], started at the first-order-accurate point b when the
  // predictor already brackets, else at the midpoint.
  Scalar u = b;
  const Scalar tol =
      std::max(opt.chord_tolerance * l,
               Scalar(16) * std::numeric_limits<Scalar>::epsilon() * p0.cwiseAbs().maxCoeff());
  for (int it = 0; it < opt.max_iterations; ++it) {
    iterations = it + 1;
    const auto d = spline.template derivatives<1>(u);
    const Eigen::Matrix<Scalar, Dim, 1> c = d[0] - p0;
    const Scalar r = c.norm();
    const Scalar gu = r - l;
    if (std::abs(gu) <= tol) {
      return u;
    }
    if (gu < Scalar(0)) {
      a = u;
    } else {
      b = u;
    }
    const Scalar dg = r > Scalar(0) ? c.dot(d[1]) / r : Scalar(0);
    Scalar next = dg > Scalar(0) ? u - gu / dg : (a + b) / Scalar(2);
    if (!(next > a && next < b)) {
      next = (a + b) / Scalar(2);
    }
    if (std::abs(next - u) <= Scalar(4) * std::numeric_limits<Scalar>::epsilon() * std::abs(u) ||
        b - a <= Scalar(4) * std::numeric_limits<Scalar>::epsilon() * std::abs(b)) {
      return next;  // the bracket is at round-off: the best this precision can do
    }
    u = next;
  }
  return u;
}

}  // namespace detail

template <typename Scalar, int Dim>
ArcLengthSampling<Scalar, Dim> sample_arc_length(const BSpline<Scalar, Dim>& spline, Scalar step,
                                                 const StepperOptions<Scalar>& options = {}) {
  detail::require(std::isfinite(step) && step > Scalar(0),
                  "sample_arc_length: step must be finite and > 0, got ", step);
  detail::require(options.chord_tolerance > Scalar(0) && options.max_iterations >= 1 &&
                      options.length_tolerance > Scalar(0),
                  "sample_arc_length: chord_tolerance and length_tolerance must be > 0 and "
                  "max_iterations >= 1");
  using Point = Eigen::Matrix<Scalar, Dim, 1>;
  ArcLengthSampling<Scalar, Dim> out;
  out.step = step;
  const Scalar u_end = spline.u_max();
  Scalar u = spline.u_min();
  Scalar s = Scalar(0);
  out.samples.push_back(detail::make_sample(spline, s, u));
  double fluct_sum = 0.0;
  std::size_t steps = 0;
  while (u < u_end) {
    if (out.samples.size() >= options.max_samples) {
      std::ostringstream os;
      os << "more than " << options.max_samples << " samples at step " << step << " m";
      out.status = StepStatus::too_many_samples;
      out.message = os.str();
      return out;
    }
    const auto d = spline.template derivatives<2>(u);
    const Scalar sigma = d[1].norm();
    if (!(sigma > Scalar(0))) {
      std::ostringstream os;
      os << "zero tangent |p'(u)| = 0 at u = " << u << " (a cusp); sampling stopped";
      out.status = StepStatus::degenerate_tangent;
      out.message = os.str();
      return out;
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
    if (options.method == Stepper::corrected) {
      int iters = 0;
      u_next =
          detail::corrected_step(spline, u, Point(d[0]), step, u_next, options, final_step, iters);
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
      return out;
    }
    auto sample = detail::make_sample(spline, s, u_next);
    const Scalar chord = (sample.point - out.samples.back().point).norm();
    s += options.sample_length == SampleLength::quadrature
             ? baseline::arc_length_between(spline, u, u_next, options.length_tolerance)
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
  }
  out.mean_fluctuation =
      steps > 0 ? static_cast<Scalar>(fluct_sum / static_cast<double>(steps)) : Scalar(0);
  return out;
}

}  // namespace scrubplan_bench::baseline
