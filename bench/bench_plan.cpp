// bench/bench_plan.cpp — the whole plan of one frame, load excluded (PEERS.md: "frame →
// whole-back trajectory ≤ 2 ms after the frame is in memory").
//
//  * BM_Plan/default_scene      the README demo: the MakeHuman back from 0.7 m, D435-like noise,
//                               automatic region, 20 lines, s = 10 mm, l = 2 mm, dual
//                               triangulation, contour-threshold frames
//  * BM_Plan/default_scene_stride4  the same with the automatic region on a 4-px lattice
//  * BM_Plan/default_scene_joints   stride 4, then the RM-65-B's joints at every sample (the
//                               default placement; solve_joints: each line from its first
//                               pose's most central branch, then inverse_nearest sample to
//                               sample, into a joint matrix per line): the frame → joint path,
//                               before time parameterization
//  * BM_Plan/default_scene_joints_inverse  the same joints by Arm::inverse per sample into a
//                               vector of VectorXd (one allocation each): its baseline
//  * BM_Plan/depth_joints/view:V  default_scene_joints from the frame a depth camera delivers
//                               (the default scene at 1 mm depth units): V = 1 plans the
//                               DepthView of the image itself, V = 0 deprojects it to a cloud
//                               first (a cloud-only planner; its baseline, counter deproject_ms)
//  * BM_Plan/default_scene_timing  stride 4, then the whole motion timed for the RM-65-B
//                               (time_parameterize, as scrubplan-plan --robot); _clearance: the
//                               same with the clearance map of the whole cloud and every node and
//                               setpoint checked against it (its cost, in the same run)
//  * BM_Plan/default_scene_roi  the same with a fixed pixel ROI (no automatic region)
//  * BM_Plan/five_people_roi    the real Kinect cloud, the nearest back as a pixel ROI
//  * BM_Plan/stages/...         the stages alone on the default scene
// Items are trajectory samples.
#include <benchmark/benchmark.h>

#include <chrono>
#include <string>
#include <vector>

#include "real_data.hpp"
#include "scrubplan/arm/arm.hpp"
#include "scrubplan/io/obj.hpp"
#include "scrubplan/io/pcd.hpp"
#include "scrubplan/plan/plan.hpp"
#include "scrubplan/scene/default_scene.hpp"
#include "scrubplan/scene/depth_noise.hpp"

namespace {

const scrubplan::PointCloud<double>& default_scene() {
  static const scrubplan::PointCloud<double> cloud = [] {
    scrubplan::io::ObjOptions oo;
    oo.scale = scrubplan::makehuman::kScale;
    oo.groups = {"body"};
    auto mesh =
        scrubplan::io::read_obj(std::string(SCRUBPLAN_DATA_DIR) + "/makehuman/base.obj", oo);
    if (!mesh) throw std::runtime_error(mesh.error());
    const auto render = scrubplan::render_depth(mesh.value().mesh,
                                                scrubplan::PinholeIntrinsics<double>::d435_like(),
                                                scrubplan::default_back_camera(0.7));
    return scrubplan::apply_depth_noise(render, scrubplan::DepthNoiseModel<double>::d435_like(), 1)
        .camera_p;
  }();
  return cloud;
}

using scrubplan_bench::five_people;

void run_plan(benchmark::State& state, const scrubplan::PointCloud<double>& cloud,
              const scrubplan::PlanOptions<double>& o) {
  std::size_t samples = 0;
  scrubplan::PlanTimings sum;
  for (auto _ : state) {
    const auto plan = scrubplan::plan_frame(cloud, o);
    if (!plan.ok()) {
      state.SkipWithError(plan.message.c_str());
      return;
    }
    samples = plan.samples();
    sum.region += plan.timings.region;
    sum.scan_lines += plan.timings.scan_lines;
    sum.normals += plan.timings.normals;
    sum.frames += plan.timings.frames;
    benchmark::DoNotOptimize(plan.frames.data());
  }
  state.counters["samples"] = static_cast<double>(samples);
  // The stages (plan.timings, wall clock), mean ms per plan.
  const double per = 1e3 / static_cast<double>(state.iterations());
  state.counters["region_ms"] = sum.region * per;
  state.counters["scan_lines_ms"] = sum.scan_lines * per;
  state.counters["normals_ms"] = sum.normals * per;
  state.counters["frames_ms"] = sum.frames * per;
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * samples));
}

// The demo's region: the automatic region within the back box (camera frame).
scrubplan::PlanOptions<double> demo_options() {
  scrubplan::PlanOptions<double> o;
  o.box = scrubplan::makehuman::back_box_in_camera(scrubplan::default_back_camera(0.7));
  return o;
}

void BM_plan_default(benchmark::State& state) {
  run_plan(state, default_scene(), demo_options());
}

void BM_plan_default_stride4(benchmark::State& state) {
  auto o = demo_options();
  o.auto_region.stride = 4;
  run_plan(state, default_scene(), o);
}

void run_joints(benchmark::State& state, bool per_sample) {
  auto o = demo_options();
  o.auto_region.stride = 4;
  o.base_T_camera = scrubplan::default_base_T_camera(0.7);
  const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  // solve_joints (a joint matrix per line), or per_sample: Arm::inverse sample to sample into a
  // vector of VectorXd (the same joints; its baseline, one allocation per sample).
  std::size_t samples = 0, solved = 0;
  for (auto _ : state) {
    const auto plan = scrubplan::plan_frame(default_scene(), o);
    if (!plan.ok()) {
      state.SkipWithError(plan.message.c_str());
      return;
    }
    samples = solved = 0;
    for (const auto& f : plan.frames) samples += f.report.with_pose;
    if (!per_sample) {
      const auto joints = scrubplan::solve_joints(plan.frames, arm);
      for (const auto& lj : joints) solved += lj.solved_count;
      benchmark::DoNotOptimize(joints.data());
      continue;
    }
    std::vector<Eigen::VectorXd> q;
    q.reserve(plan.samples());
    for (const auto& f : plan.frames) {
      const Eigen::VectorXd* prev = nullptr;
      for (const auto& smp : f.samples) {
        if (!smp.has_pose) continue;
        auto next = arm.inverse(smp.base_T_flange, prev);
        if (!next) continue;  // out of reach (the planners trim such line ends)
        q.push_back(std::move(*next));
        prev = &q.back();
        ++solved;
      }
    }
    benchmark::DoNotOptimize(q.data());
  }
  state.counters["samples"] = static_cast<double>(samples);
  state.counters["solved"] = static_cast<double>(solved);
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * samples));
}

void BM_plan_depth_joints(benchmark::State& state) {
  static const scrubplan::DepthImage image = scrubplan::quantize_depth(default_scene(), 0.001);
  const bool view = state.range(0) != 0;
  const auto K = scrubplan::PinholeIntrinsics<double>::d435_like();
  auto o = demo_options();
  o.auto_region.stride = 4;
  o.base_T_camera = scrubplan::default_base_T_camera(0.7);
  const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  std::size_t samples = 0, solved = 0;
  double deprojection = 0;
  for (auto _ : state) {
    scrubplan::Plan<double> plan;
    if (view) {
      plan = scrubplan::plan_frame(scrubplan::DepthView<double>(image, K, 0.001), o);
    } else {
      const auto t0 = std::chrono::steady_clock::now();
      const auto cloud = scrubplan::deproject(image, K, 0.001);
      deprojection += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      plan = scrubplan::plan_frame(cloud, o);
    }
    if (!plan.ok()) {
      state.SkipWithError(plan.message.c_str());
      return;
    }
    const auto joints = scrubplan::solve_joints(plan.frames, arm);
    samples = solved = 0;
    for (const auto& f : plan.frames) samples += f.report.with_pose;
    for (const auto& lj : joints) solved += lj.solved_count;
    benchmark::DoNotOptimize(joints.data());
  }
  state.counters["samples"] = static_cast<double>(samples);
  state.counters["solved"] = static_cast<double>(solved);
  state.counters["deproject_ms"] =
      benchmark::Counter(deprojection * 1e3, benchmark::Counter::kAvgIterations);
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * samples));
}

// The whole motion as scrubplan-plan --robot rm65-b times it (the default placement, stride 4,
// serpentine, the symmetric brush smoothed over ±10 samples, incidence ≤ 60°): plan_frame,
// trim_to_reach, time_parameterize with the forward kinematics; `scene`: also the clearance map
// of the whole cloud (built in the loop) and every node and setpoint checked against it.
void run_timing(benchmark::State& state, bool scene) {
  auto o = demo_options();
  o.auto_region.stride = 4;
  o.auto_region.max_incidence = 60.0 * 3.14159265358979323846 / 180.0;
  o.scan.serpentine = true;
  o.symmetric_tool = true;
  o.frames.mode = scrubplan::OrientationMode::smooth;
  o.frames.smooth_half_window = 10;
  o.base_T_camera = scrubplan::default_base_T_camera(0.7);
  const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  const scrubplan::TimingOptions<double> to;
  const auto fk = [&arm](const Eigen::VectorXd& q) { return arm.forward(q); };
  std::size_t setpoints = 0;
  double map_s = 0;
  for (auto _ : state) {
    auto plan = scrubplan::plan_frame(default_scene(), o);
    if (!plan.ok()) {
      state.SkipWithError(plan.message.c_str());
      return;
    }
    scrubplan::trim_to_reach(plan.frames, arm.ik(), to);
    const auto starts = arm.start_candidates(plan.frames, to.standoff, 0.10);
    scrubplan::ClearanceMap<double> map;
    scrubplan::SceneClearance<double> sc;
    if (scene) {
      const auto t0 = std::chrono::steady_clock::now();
      map = scrubplan::ClearanceMap<double>::build(default_scene(), o.base_T_camera, to.clearance);
      map_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      sc = scrubplan::SceneClearance<double>{&map, arm.forearm_fn()};
    }
    const auto j =
        scrubplan::time_parameterize(plan.frames, arm.ik(), arm.limits(), to, starts, fk, sc);
    if (!j.ok()) {
      state.SkipWithError(j.message.c_str());
      return;
    }
    setpoints = j.setpoints.size();
    benchmark::DoNotOptimize(j.setpoints.data());
  }
  state.counters["setpoints"] = static_cast<double>(setpoints);
  state.counters["map_ms"] = benchmark::Counter(map_s * 1e3, benchmark::Counter::kAvgIterations);
}

void BM_plan_default_timing(benchmark::State& state) {
  run_timing(state, false);
}

void BM_plan_default_timing_clearance(benchmark::State& state) {
  run_timing(state, true);
}

void BM_plan_default_joints(benchmark::State& state) {
  run_joints(state, false);
}

void BM_plan_default_joints_inverse(benchmark::State& state) {
  run_joints(state, true);
}

void BM_plan_default_dense(benchmark::State& state) {
  auto o = demo_options();
  o.normals = scrubplan::GridNormalMethod::dense;
  o.intrinsics = scrubplan::PinholeIntrinsics<double>::d435_like();
  run_plan(state, default_scene(), o);
}

void BM_plan_default_uncropped(benchmark::State& state) {
  run_plan(state, default_scene(), {});
}

void BM_plan_default_roi(benchmark::State& state) {
  scrubplan::PlanOptions<double> o;
  o.region = scrubplan::RegionMode::rect;
  o.roi = {200, 60, 440, 420};
  run_plan(state, default_scene(), o);
}

void BM_plan_five_people(benchmark::State& state) {
  scrubplan::PlanOptions<double> o;
  o.region = scrubplan::RegionMode::rect;
  o.roi = {470, 150, 600, 330};
  run_plan(state, five_people(), o);
}

void BM_stage_region(benchmark::State& state) {
  const auto& c = default_scene();
  for (auto _ : state) {
    scrubplan::AutoRegionOptions<double> ao;
    ao.box = demo_options().box;
    auto r = scrubplan::auto_region(c, ao);
    benchmark::DoNotOptimize(r.region);
  }
}

void BM_stage_scan_lines(benchmark::State& state) {
  const auto& c = default_scene();
  scrubplan::AutoRegionOptions<double> ao;
  ao.box = demo_options().box;
  const auto region = *scrubplan::auto_region(c, ao).region;
  for (auto _ : state) {
    auto s = scrubplan::extract_scan_lines(c, region);
    benchmark::DoNotOptimize(s.lines.data());
  }
}

BENCHMARK(BM_plan_default)->Name("BM_Plan/default_scene")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_plan_default_stride4)
    ->Name("BM_Plan/default_scene_stride4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_plan_default_joints)
    ->Name("BM_Plan/default_scene_joints")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_plan_default_timing)
    ->Name("BM_Plan/default_scene_timing")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_plan_default_timing_clearance)
    ->Name("BM_Plan/default_scene_timing_clearance")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_plan_default_joints_inverse)
    ->Name("BM_Plan/default_scene_joints_inverse")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_plan_depth_joints)
    ->Name("BM_Plan/depth_joints")
    ->ArgNames({"view"})
    ->Arg(1)
    ->Arg(0)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_plan_default_dense)
    ->Name("BM_Plan/default_scene_dense")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_plan_default_uncropped)
    ->Name("BM_Plan/default_scene_uncropped")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_plan_default_roi)->Name("BM_Plan/default_scene_roi")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_plan_five_people)->Name("BM_Plan/five_people_roi")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_stage_region)->Name("BM_Plan/stages/auto_region")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_stage_scan_lines)->Name("BM_Plan/stages/scan_lines")->Unit(benchmark::kMillisecond);

}  // namespace
