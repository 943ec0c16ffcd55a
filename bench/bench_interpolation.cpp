// bench/bench_interpolation.cpp — global interpolation (scrubplan::interpolate) vs Eigen's
// SplineFitting::Interpolate (dense Householder QR, O(n³)) on the same scan lines.
//
// Pairs line up by name: BM_Fit/scrubplan/<n> vs BM_Fit/eigen/<n>.
// Both fits use chord-length parameters and averaged knots (Piegl & Tiller 9.8), so they solve
// the same collocation system; the counter `ctrl_diff_m` is the largest difference between the
// two fits' control points (metres), computed once outside the timed loop.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "eigen_splines.hpp"
#include "scan_line.hpp"
#include "scrubplan/curve/interpolation.hpp"

namespace {

namespace sb = scrubplan_bench;
using EigenSpline = Eigen::Spline<double, 3>;

// Fit only: screening, chord parameters, averaged knots, banded collocation solve, BSpline.
void BM_Fit_scrubplan(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  const Eigen::Matrix3Xd& pts = sb::scan_line(n);
  {
    const auto check = scrubplan::interpolate(pts);
    if (!check.ok() || check.spline->num_control_points() != n) {
      state.SkipWithError("scrubplan::interpolate failed on the scan line");
      return;
    }
  }
  for (auto _ : state) {
    auto fit = scrubplan::interpolate(pts);
    benchmark::DoNotOptimize(fit);
  }
  state.SetComplexityN(n);
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_Fit_scrubplan)
    ->Name("BM_Fit/scrubplan")
    ->Arg(50)
    ->Arg(100)
    ->Arg(200)
    ->Arg(1000)
    ->Arg(3000)
    ->Arg(10'000)
    ->Arg(100'000)
    ->Arg(1'000'000)
    ->Complexity(benchmark::oN)
    ->Unit(benchmark::kMicrosecond);

// The same with a reused workspace and result (interpolate(points, options, workspace, result)):
// after the first fit, no allocation, so no fresh pages (the fresh path above pays ~112 B of
// new memory per point and fit).
void BM_Fit_scrubplan_reuse(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  const Eigen::Matrix3Xd& pts = sb::scan_line(n);
  scrubplan::InterpolationWorkspace<double, 3> ws;
  scrubplan::Interpolation<double, 3> fit;
  const scrubplan::InterpolationOptions<double, 3> opt;
  {
    const auto fresh = scrubplan::interpolate(pts);
    if (scrubplan::interpolate(pts, opt, ws, fit) != scrubplan::FitStatus::ok ||
        fit.spline->control_points() != fresh.spline->control_points()) {
      state.SkipWithError("the workspace fit differs from the fresh one");
      return;
    }
  }
  for (auto _ : state) {
    scrubplan::interpolate(pts, opt, ws, fit);
    benchmark::DoNotOptimize(fit);
  }
  state.SetComplexityN(n);
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_Fit_scrubplan_reuse)
    ->Name("BM_Fit/scrubplan_reuse")
    ->Arg(50)
    ->Arg(100)
    ->Arg(200)
    ->Arg(1000)
    ->Arg(3000)
    ->Arg(10'000)
    ->Arg(100'000)
    ->Arg(1'000'000)
    ->Complexity(benchmark::oN)
    ->Unit(benchmark::kMicrosecond);

// The same in float (the points cast once, outside the loop).
void BM_Fit_scrubplan_float(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  const Eigen::Matrix3Xf pts = sb::scan_line(n).cast<float>();
  for (auto _ : state) {
    auto fit = scrubplan::interpolate(pts);
    benchmark::DoNotOptimize(fit);
  }
  state.SetComplexityN(n);
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_Fit_scrubplan_float)
    ->Name("BM_Fit/scrubplan_float")
    ->Arg(1000)
    ->Arg(100'000)
    ->Unit(benchmark::kMicrosecond);

// Eigen: chord lengths (O(n), counted for parity: ours computes its parameters too), then
// SplineFitting::Interpolate (knot averaging, dense n×n matrix, HouseholderQR, solve).
void BM_Fit_eigen(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  const Eigen::Matrix3Xd& pts = sb::scan_line(n);
  {
    EigenSpline::KnotVectorType chord;
    Eigen::ChordLengths(pts, chord);
    const EigenSpline e = Eigen::SplineFitting<EigenSpline>::Interpolate(pts, 3, chord);
    const auto ours = scrubplan::interpolate(pts);
    if (!ours.ok() || e.ctrls().cols() != ours.spline->num_control_points()) {
      state.SkipWithError("fits disagree in size");
      return;
    }
    state.counters["ctrl_diff_m"] =
        (e.ctrls().matrix() - ours.spline->control_points()).cwiseAbs().maxCoeff();
  }
  for (auto _ : state) {
    EigenSpline::KnotVectorType chord;
    Eigen::ChordLengths(pts, chord);
    EigenSpline e = Eigen::SplineFitting<EigenSpline>::Interpolate(pts, 3, chord);
    benchmark::DoNotOptimize(e.ctrls().data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_Fit_eigen)
    ->Name("BM_Fit/eigen")
    ->Arg(50)
    ->Arg(200)
    ->Arg(1000)
    ->Arg(3000)
    ->Unit(benchmark::kMicrosecond);

// Profiling variants: the stages of interpolate() through the public API, on the same points.
//  * params:  scrubplan::parameters (chord length);
//  * knots:   scrubplan::average_knots;
//  * solve:   scrubplan::interpolate_with (collocation rows, banded LU, solve, BSpline ctor).
// interpolate() adds to these the input screening and the bookkeeping copies.
void BM_Profile_fit_stage(benchmark::State& state, int stage) {
  const Eigen::Index n = state.range(0);
  const Eigen::Matrix3Xd& pts = sb::scan_line(n);
  const auto params = scrubplan::parameters(pts, scrubplan::Parametrization::chord_length);
  const auto knots = scrubplan::average_knots(params, 3);
  for (auto _ : state) {
    if (stage == 0) {
      auto p = scrubplan::parameters(pts, scrubplan::Parametrization::chord_length);
      benchmark::DoNotOptimize(p.data());
    } else if (stage == 1) {
      auto k = scrubplan::average_knots(params, 3);
      benchmark::DoNotOptimize(k.data());
    } else {
      auto s = scrubplan::interpolate_with(pts, params, knots, 3);
      benchmark::DoNotOptimize(s);
    }
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK_CAPTURE(BM_Profile_fit_stage, params, 0)
    ->Name("BM_Profile_fit/params")
    ->Arg(1000)
    ->Arg(100'000)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Profile_fit_stage, knots, 1)
    ->Name("BM_Profile_fit/knots")
    ->Arg(1000)
    ->Arg(100'000)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Profile_fit_stage, solve, 2)
    ->Name("BM_Profile_fit/solve")
    ->Arg(1000)
    ->Arg(100'000)
    ->Unit(benchmark::kMicrosecond);

}  // namespace
