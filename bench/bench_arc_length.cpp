// bench/bench_arc_length.cpp — constant-step sampling (scrubplan::sample_arc_length).
//
//  * BM_Sample/corrected/<n>    sample only (the spline fitted outside the loop), l = 2 mm;
//  * BM_FitSample/scrubplan/<n> interpolate + sample, l = 2 mm (a scan line end to end);
//  * BM_Stepper/<method>/1000   the three steppers on the same 1000-point line: items are
//                               samples, counters give the step fluctuation |chord − l| / l
//                               (max_fluct, mean_fluct) and the corrected stepper's worst
//                               Newton count (newton_max); corrected_tol1e-9 is a variant with
//                               a looser Newton stop, for profiling.
// The data points are ~2 mm apart, so l = 2 mm gives about one sample per data point.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>

#include "baseline_arc_length.hpp"
#include "scan_line.hpp"
#include "scrubplan/curve/arc_length.hpp"
#include "scrubplan/curve/interpolation.hpp"

namespace {

namespace sb = scrubplan_bench;
constexpr double kStep = 0.002;  // l = 2 mm

const scrubplan::BSpline3d& fitted(Eigen::Index n) {
  static std::map<Eigen::Index, std::unique_ptr<scrubplan::BSpline3d>> cache;
  auto& slot = cache[n];
  if (!slot) {
    auto fit = scrubplan::interpolate(sb::scan_line(n));
    slot = std::make_unique<scrubplan::BSpline3d>(std::move(*fit.spline));
  }
  return *slot;
}

void BM_Sample_corrected(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  const auto& spline = fitted(n);
  scrubplan::StepperOptions<double> opt;
  opt.method = scrubplan::Stepper::corrected;
  std::size_t samples = 0;
  for (auto _ : state) {
    auto res = scrubplan::sample_arc_length(spline, kStep, opt);
    samples = res.samples.size();
    benchmark::DoNotOptimize(res);
  }
  state.SetComplexityN(n);
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(samples));
  state.counters["samples"] = static_cast<double>(samples);
}
BENCHMARK(BM_Sample_corrected)
    ->Name("BM_Sample/corrected")
    ->RangeMultiplier(10)
    ->Range(100, 1'000'000)
    ->Complexity(benchmark::oN)
    ->Unit(benchmark::kMicrosecond);

void BM_FitSample(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  const Eigen::Matrix3Xd& pts = sb::scan_line(n);
  std::size_t samples = 0;
  for (auto _ : state) {
    auto fit = scrubplan::interpolate(pts);
    auto res = scrubplan::sample_arc_length(*fit.spline, kStep);
    samples = res.samples.size();
    benchmark::DoNotOptimize(res);
  }
  state.SetComplexityN(n);
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(samples));
  state.counters["samples"] = static_cast<double>(samples);
}
BENCHMARK(BM_FitSample)
    ->Name("BM_FitSample/scrubplan")
    ->RangeMultiplier(10)
    ->Range(100, 1'000'000)
    ->Complexity(benchmark::oN)
    ->Unit(benchmark::kMicrosecond);

void BM_Stepper(benchmark::State& state, scrubplan::Stepper method, double chord_tolerance) {
  const Eigen::Index n = state.range(0);
  const auto& spline = fitted(n);
  scrubplan::StepperOptions<double> opt;
  opt.method = method;
  if (chord_tolerance > 0.0) {
    opt.chord_tolerance = chord_tolerance;
  }
  const auto ref = scrubplan::sample_arc_length(spline, kStep, opt);
  if (!ref.ok()) {
    state.SkipWithError(ref.message.c_str());
    return;
  }
  for (auto _ : state) {
    auto res = scrubplan::sample_arc_length(spline, kStep, opt);
    benchmark::DoNotOptimize(res);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(ref.samples.size()));
  state.counters["samples"] = static_cast<double>(ref.samples.size());
  state.counters["max_fluct"] = ref.max_fluctuation;
  state.counters["mean_fluct"] = ref.mean_fluctuation;
  state.counters["newton_max"] = ref.max_newton_iterations;
}
// The sampler before the per-span evaluator (bench/baseline_arc_length.hpp), same options.
void BM_Stepper_baseline(benchmark::State& state) {
  const auto& spline = fitted(state.range(0));
  const scrubplan::StepperOptions<double> opt;
  const auto ref = scrubplan_bench::baseline::sample_arc_length(spline, kStep, opt);
  for (auto _ : state) {
    auto res = scrubplan_bench::baseline::sample_arc_length(spline, kStep, opt);
    benchmark::DoNotOptimize(res);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(ref.samples.size()));
  state.counters["samples"] = static_cast<double>(ref.samples.size());
  state.counters["max_fluct"] = ref.max_fluctuation;
  state.counters["newton_max"] = ref.max_newton_iterations;
}
BENCHMARK(BM_Stepper_baseline)
    ->Name("BM_Stepper/corrected_baseline")
    ->Arg(1000)
    ->Unit(benchmark::kMicrosecond);

// A typical scan line of the whole-back plan: 90 points over 0.53 m (≈ 6 mm apart), sampled
// at l = 2 mm (≈ 265 samples), corrected stepper with the default options:
//  * baseline    the old sampler (bench/baseline_arc_length.hpp) on the BSpline;
//  * spline      sample_arc_length(spline, l): builds the evaluator inside (allocates);
//  * reuse       an evaluator and an ArcLengthSampling kept across calls: assign(spline) +
//                sample_arc_length(evaluator, l, options, out), no allocation.
// Items are samples; `max_fluct` is max |chord − l| / l of the run, `s_diff_m` the largest
// difference between the arc lengths s of the new and the old sampler.
const scrubplan::BSpline3d& typical_line() {
  static const scrubplan::BSpline3d s = [] {
    const Eigen::Matrix3Xd pts = sb::make_scan_line(90, sb::kSeed + 7, 0.53 / 89);
    return *scrubplan::interpolate(pts).spline;
  }();
  return s;
}
void BM_ScanLine(benchmark::State& state, int variant) {
  const auto& spline = typical_line();
  const scrubplan::StepperOptions<double> opt;
  const auto old = scrubplan_bench::baseline::sample_arc_length(spline, kStep, opt);
  const auto now = scrubplan::sample_arc_length(spline, kStep, opt);
  if (!old.ok() || !now.ok() || old.samples.size() != now.samples.size()) {
    state.SkipWithError("the samplers disagree");
    return;
  }
  double s_diff = 0.0;
  for (std::size_t i = 0; i < now.samples.size(); ++i) {
    s_diff = std::max(s_diff, std::abs(now.samples[i].s - old.samples[i].s));
  }
  scrubplan::BSplineEvaluator<double, 3> ev;
  scrubplan::ArcLengthSampling<double, 3> out;
  for (auto _ : state) {
    if (variant == 0) {
      auto res = scrubplan_bench::baseline::sample_arc_length(spline, kStep, opt);
      benchmark::DoNotOptimize(res);
    } else if (variant == 1) {
      auto res = scrubplan::sample_arc_length(spline, kStep, opt);
      benchmark::DoNotOptimize(res);
    } else {
      ev.assign(spline);
      scrubplan::sample_arc_length(ev, kStep, opt, out);
      benchmark::DoNotOptimize(out);
    }
    benchmark::ClobberMemory();
  }
  const auto& ref = variant == 0 ? old : now;
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(ref.samples.size()));
  state.counters["samples"] = static_cast<double>(ref.samples.size());
  state.counters["max_fluct"] = ref.max_fluctuation;
  state.counters["newton_max"] = ref.max_newton_iterations;
  state.counters["s_diff_m"] = s_diff;
}
BENCHMARK_CAPTURE(BM_ScanLine, baseline, 0)
    ->Name("BM_ScanLine/baseline")
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ScanLine, spline, 1)
    ->Name("BM_ScanLine/spline")
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ScanLine, reuse, 2)->Name("BM_ScanLine/reuse")->Unit(benchmark::kMicrosecond);

BENCHMARK_CAPTURE(BM_Stepper, first_order, scrubplan::Stepper::first_order, 0.0)
    ->Name("BM_Stepper/first_order")
    ->Arg(1000)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Stepper, second_order, scrubplan::Stepper::second_order, 0.0)
    ->Name("BM_Stepper/second_order")
    ->Arg(1000)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Stepper, corrected, scrubplan::Stepper::corrected, 0.0)
    ->Name("BM_Stepper/corrected")
    ->Arg(1000)
    ->Unit(benchmark::kMicrosecond);
// A profiling variant: the corrected stepper with a looser Newton stop, 1e-9·l (the accuracy the
// header promises) instead of the default 64·eps·l, which is below the round-off of
// |p(u) − p0| for coordinates of ~1 m and so is met only when the bracket collapses.
BENCHMARK_CAPTURE(BM_Stepper, corrected_tol1e9, scrubplan::Stepper::corrected, 1e-9)
    ->Name("BM_Stepper/corrected_tol1e-9")
    ->Arg(1000)
    ->Unit(benchmark::kMicrosecond);

}  // namespace
