// bench/bench_tool_frame.cpp — tool frames and RPY (scrubplan/frames/tool_frame.hpp,
// frames/pose.hpp).
//
//  * BM_ToolFrame                  tool_frame(n, t) on 1024 precomputed random pairs (items:
//                                  frames);
//  * BM_RotationToRpy/scrubplan    rotation_to_rpy (eq. 17 with the lock branch) on 1024 random
//                                  rotations, beside its peer BM_RotationToRpy/eigen,
//                                  Eigen's R.eulerAngles(2, 1, 0) (same ZYX convention);
//  * BM_PlanToolFrames/<mode>/<n>  a whole scan line of n samples (a cylinder arc) through
//                                  plan_tool_frames: threshold (θ̄ = 5°), smooth (w = 3) and
//                                  exact (smooth, w = 0); items are samples.
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "scrubplan/frames/tool_frame.hpp"

namespace {

constexpr int kBatch = 1024;

std::vector<Eigen::Matrix3d> random_rotations() {
  std::mt19937_64 rng(1801);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Eigen::Matrix3d> out;
  for (int i = 0; i < kBatch; ++i) {
    out.push_back(
        Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().toRotationMatrix());
  }
  return out;
}

void BM_ToolFrame(benchmark::State& state) {
  std::mt19937_64 rng(1802);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Eigen::Vector3d> n, t;
  for (int i = 0; i < kBatch; ++i) {
    n.push_back(Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized());
    t.push_back(Eigen::Vector3d(g(rng), g(rng), g(rng)));
  }
  for (auto _ : state) {
    for (int i = 0; i < kBatch; ++i) {
      auto f = scrubplan::tool_frame<double>(n[i], t[i]);
      benchmark::DoNotOptimize(f);
    }
  }
  state.SetItemsProcessed(state.iterations() * kBatch);
}
BENCHMARK(BM_ToolFrame);

void BM_RotationToRpy_scrubplan(benchmark::State& state) {
  const auto R = random_rotations();
  for (auto _ : state) {
    for (const auto& r : R) {
      auto v = scrubplan::rotation_to_rpy<double>(r);
      benchmark::DoNotOptimize(v);
    }
  }
  state.SetItemsProcessed(state.iterations() * kBatch);
}
BENCHMARK(BM_RotationToRpy_scrubplan)->Name("BM_RotationToRpy/scrubplan");

void BM_RotationToRpy_eigen(benchmark::State& state) {
  const auto R = random_rotations();
  for (auto _ : state) {
    for (const auto& r : R) {
      Eigen::Vector3d v = r.eulerAngles(2, 1, 0);
      benchmark::DoNotOptimize(v);
    }
  }
  state.SetItemsProcessed(state.iterations() * kBatch);
}
BENCHMARK(BM_RotationToRpy_eigen)->Name("BM_RotationToRpy/eigen");

void plan(benchmark::State& state, scrubplan::OrientationMode mode, int w) {
  const auto m = static_cast<Eigen::Index>(state.range(0));
  Eigen::Matrix3Xd p(3, m), t(3, m), n(3, m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const double phi = 0.002 * static_cast<double>(i);
    p.col(i) << 0.2 * std::cos(phi), 0.2 * std::sin(phi), 0.7;
    t.col(i) << -std::sin(phi), std::cos(phi), 0;
    n.col(i) << std::cos(phi), std::sin(phi), 0;
  }
  scrubplan::PathFrameOptions<double> opt;
  opt.mode = mode;
  opt.smooth_half_window = w;
  for (auto _ : state) {
    auto r = scrubplan::plan_tool_frames(p, t, n, opt);
    benchmark::DoNotOptimize(r.samples.data());
  }
  state.SetItemsProcessed(state.iterations() * m);
}
void BM_Plan_threshold(benchmark::State& s) {
  plan(s, scrubplan::OrientationMode::contour_threshold, 0);
}
void BM_Plan_smooth(benchmark::State& s) {
  plan(s, scrubplan::OrientationMode::smooth, 3);
}
void BM_Plan_exact(benchmark::State& s) {
  plan(s, scrubplan::OrientationMode::smooth, 0);
}
BENCHMARK(BM_Plan_threshold)->Name("BM_PlanToolFrames/threshold")->Arg(200)->Arg(2000);
BENCHMARK(BM_Plan_smooth)->Name("BM_PlanToolFrames/smooth")->Arg(200)->Arg(2000);
BENCHMARK(BM_Plan_exact)->Name("BM_PlanToolFrames/exact")->Arg(200)->Arg(2000);

}  // namespace
