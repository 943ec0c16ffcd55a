// bench/bench_streaming.cpp — streaming (issue 5 §6, docs/PERFORMANCE.md "Streaming"):
//
//  * BM_Queue/...         the setpoint FIFO: scrubplan::SpscQueue beside Debian's
//                         moodycamel::ReaderWriterQueue (libreaderwriterqueue-dev, optional:
//                         skipped with a message when not found at configure time) on the item
//                         the stream moves (an index + a 6-vector of joints):
//      single/<queue>         push + pop pairs on one thread (items are pairs)
//      throughput/<queue>     a producer thread pushes 2^20 items, the consumer pops them
//                             (items/s; a failed try spins, yielding every 64 tries)
//      pingpong/<queue>       one item there and back over two queues between two threads
//                             (round trip; p50/p99/max counters in ns from per-trip clocks)
//  * BM_FirstCommand/...  frame in memory → first setpoint, on the default scene with the
//                         scrubplan-run defaults:
//      segmented/period_us:T/stride:S
//                             SegmentedPlanner prepare() + the first next(), the start joints
//                             (counters: the two parts, the first chunk's geometry and start
//                             branch choice; approach_chunk_ms: the second next(), untimed);
//                             S: the auto region's lattice stride
//      depth/view:V           the same (10 ms, stride 4) from the frame a depth camera delivers,
//                             the default scene at 1 mm depth units: V = 1 plans the DepthView
//                             of the image itself, V = 0 deprojects it to a cloud first (what
//                             a cloud-only planner costs; its baseline)
//      plan_everything_first  plan_frame + start candidates + time_parameterize of the whole
//                             back (counters: the two parts)
//      segmented_total        prepare() + every next() (the whole back, chunk by chunk)
//      prepare_stages/stride:S  auto_region and every line's extract_scan_lines
//  * BM_Stream/first_handoff/start_spin_us:S  the producer's first push → the first send (µs,
//                         p50/p90/p99/max), the producer planning (busy) 0.5 ms before it and
//                         5 ms after; S = 0: a sleeping poll every 50 µs (the same-run baseline)
//  * BM_Jitter/...        a Stream over a null sink for a fixed number of periods with busy-loop
//                         threads (floating-point arithmetic, no system calls); one iteration
//                         each. Scheduling S: 0 = the kernel's defaults (no slice request, 50 µs
//                         timer slack), 1 = StreamOptions' defaults at normal priority (a 0.1 ms
//                         scheduler slice, 1 ns timer slack), 2 = SCHED_FIFO (priority 80).
//      stream/period_us:T/periods:N/sched:S/spin_us:P/busy:B
//                             B busy threads: 1 keeps the other core busy, 2 both cores
//      planner/period_us:T/periods:N/sched:S      the same fed by the segmented planner of the
//                                                 default scene (spin 100 µs, 1 busy thread):
//                                                 real underruns
//      sleep_until/period_us:T/periods:N/sched:S  raw baseline on a thread of its own:
//                                                 sleep_until absolute deadlines (1 busy thread)
//                         Counters: lateness p50/p99/max (µs after the deadline), slips,
//                         underruns, periods, realtime (1 when SCHED_FIFO was granted),
//                         short_slice / timer_slack (1 when granted). The period counts can be
//                         raised for a long run by hand with SCRUBPLAN_BENCH_JITTER_PERIODS
//                         (e.g. 100000: 200 s at 2 ms).
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#if defined(__unix__)
#include <pthread.h>
#include <sched.h>
#endif

#if SCRUBPLAN_BENCH_HAVE_READERWRITERQUEUE
#include <readerwriterqueue/readerwriterqueue.h>
#endif

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/arm/timing.hpp"
#include "scrubplan/io/frame_source.hpp"
#include "scrubplan/math.hpp"
#include "scrubplan/plan/plan.hpp"
#include "scrubplan/plan/segmented_plan.hpp"
#include "scrubplan/realtime/spsc_queue.hpp"
#include "scrubplan/realtime/streaming.hpp"
#include "scrubplan/scene/default_scene.hpp"
#include "scrubplan/scene/depth_noise.hpp"
#include "scrubplan/surface/region.hpp"
#include "scrubplan/surface/scan_lines.hpp"

namespace {

using Joints6 = Eigen::Matrix<double, 6, 1>;
using clock_type = std::chrono::steady_clock;

double seconds_since(clock_type::time_point t0) {
  return std::chrono::duration<double>(clock_type::now() - t0).count();
}

// ---- queues ----------------------------------------------------------------------------------

// The streamed item (as Stream's own): the setpoint's index and its joints.
struct Item {
  std::size_t index = 0;
  Joints6 q = Joints6::Zero();
};

struct ScrubplanQueue {
  explicit ScrubplanQueue(std::size_t capacity) : q(capacity) {}
  bool push(const Item& x) { return q.try_push(x); }
  bool pop(Item& x) { return q.try_pop(x); }
  scrubplan::SpscQueue<Item> q;
};

#if SCRUBPLAN_BENCH_HAVE_READERWRITERQUEUE
struct MoodycamelQueue {
  // try_enqueue never allocates: the capacity is reserved here.
  explicit MoodycamelQueue(std::size_t capacity) : q(capacity) {}
  bool push(const Item& x) { return q.try_enqueue(x); }
  bool pop(Item& x) { return q.try_dequeue(x); }
  moodycamel::ReaderWriterQueue<Item> q;
};
#endif

// A failed try spins, yielding the core every 64 tries (the machine may have fewer free cores
// than threads).
template <typename F>
void until(F&& attempt) {
  for (unsigned n = 1; !attempt(); ++n) {
    if (n % 64 == 0) std::this_thread::yield();
  }
}

template <typename Q>
void queue_single(benchmark::State& state) {
  Q q(8192);
  Item in, out;
  in.q.setConstant(0.25);
  for (auto _ : state) {
    ++in.index;
    benchmark::DoNotOptimize(q.push(in));
    benchmark::DoNotOptimize(q.pop(out));
    benchmark::ClobberMemory();
  }
  if (out.index != in.index) state.SkipWithError("the queue lost an item");
  state.SetItemsProcessed(state.iterations());
}

template <typename Q>
void queue_throughput(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  std::size_t bad = 0;
  for (auto _ : state) {
    Q q(1024);
    std::thread producer([&] {
      Item x;
      for (std::size_t i = 0; i < n; ++i) {
        x.index = i;
        x.q[0] = double(i);
        until([&] { return q.push(x); });
      }
    });
    Item y;
    for (std::size_t i = 0; i < n; ++i) {
      until([&] { return q.pop(y); });
      if (y.index != i || y.q[0] != double(i)) ++bad;
    }
    producer.join();
  }
  if (bad) state.SkipWithError("items out of order");
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(n));
}

template <typename Q>
void queue_pingpong(benchmark::State& state) {
  Q there(16), back(16);
  std::atomic<bool> stop{false};
  std::thread echo([&] {
    Item x;
    for (unsigned n = 1; !stop.load(std::memory_order_relaxed); ++n) {
      if (there.pop(x)) {
        until([&] { return back.push(x); });
      } else if (n % 64 == 0) {
        std::this_thread::yield();
      }
    }
  });
  std::vector<double> trip;
  trip.reserve(std::size_t(1) << 20);  // the first 2^20 trips give the percentiles
  Item x, y;
  bool lost = false;
  for (auto _ : state) {
    const auto t0 = clock_type::now();
    ++x.index;
    until([&] { return there.push(x); });
    until([&] { return back.pop(y); });
    const double dt = seconds_since(t0);
    state.SetIterationTime(dt);
    if (trip.size() < trip.capacity()) trip.push_back(dt);
    lost |= y.index != x.index;
  }
  stop.store(true);
  echo.join();
  if (lost) state.SkipWithError("the echo lost an item");
  const auto d = scrubplan::duration_stats(trip);
  state.counters["p50_ns"] = d.p50 * 1e9;
  state.counters["p99_ns"] = d.p99 * 1e9;
  state.counters["max_ns"] = d.max * 1e9;
}

BENCHMARK_TEMPLATE(queue_single, ScrubplanQueue)->Name("BM_Queue/single/scrubplan");
BENCHMARK_TEMPLATE(queue_throughput, ScrubplanQueue)
    ->Name("BM_Queue/throughput/scrubplan")
    ->Arg(1 << 20)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(queue_pingpong, ScrubplanQueue)
    ->Name("BM_Queue/pingpong/scrubplan")
    ->UseManualTime()
    ->Unit(benchmark::kNanosecond);
#if SCRUBPLAN_BENCH_HAVE_READERWRITERQUEUE
BENCHMARK_TEMPLATE(queue_single, MoodycamelQueue)->Name("BM_Queue/single/moodycamel");
BENCHMARK_TEMPLATE(queue_throughput, MoodycamelQueue)
    ->Name("BM_Queue/throughput/moodycamel")
    ->Arg(1 << 20)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(queue_pingpong, MoodycamelQueue)
    ->Name("BM_Queue/pingpong/moodycamel")
    ->UseManualTime()
    ->Unit(benchmark::kNanosecond);
#else
void missing_peer(benchmark::State& state) {
  for (auto _ : state) {
  }
  state.SkipWithError(
      "moodycamel::ReaderWriterQueue not found at configure time (Debian "
      "libreaderwriterqueue-dev): peer skipped");
}

BENCHMARK(missing_peer)->Name("BM_Queue/moodycamel")->Iterations(1);
#endif

// ---- time to first command -------------------------------------------------------------------

using scrubplan::kPi;

// The default scene as scrubplan-run --camera virtual renders it: the MakeHuman back
// Loop-subdivided twice, D435-like camera 0.7 m behind, D435-like noise, seed 1.
struct Scene {
  scrubplan::PointCloud<double> cloud;
  Eigen::AlignedBox3d crop;
};

const Scene& default_scene() {
  static const Scene s = [] {
    auto mesh = scrubplan::io::read_default_mesh();
    if (!mesh) throw std::runtime_error(mesh.error());
    const auto T = scrubplan::default_back_camera(0.7);
    Scene out;
    out.cloud =
        scrubplan::render_scene(mesh.value(), 2, scrubplan::PinholeIntrinsics<double>::d435_like(),
                                T, scrubplan::DepthNoiseModel<double>::d435_like(), 1)
            .noisy.camera_p;
    out.crop = scrubplan::makehuman::back_box_in_camera(T);
    return out;
  }();
  return s;
}

// scrubplan-run's defaults (apps/plan_cli.cpp configure(…, robot = true), timing_options()).
scrubplan::PlanOptions<double> run_plan_options() {
  scrubplan::PlanOptions<double> o;
  o.region = scrubplan::RegionMode::automatic;
  o.box = default_scene().crop;
  o.auto_region.max_incidence = 60.0 * kPi / 180.0;
  o.scan.lines = 20;
  o.scan.median_window = 5;
  o.scan.serpentine = true;
  o.symmetric_tool = true;
  o.normals = scrubplan::GridNormalMethod::dense;
  o.intrinsics = scrubplan::PinholeIntrinsics<double>::d435_like();
  o.frames.flange_T_tool = scrubplan::flange_T_tool(scrubplan::ToolGeometry<double>{0.10, 0.005});
  o.frames.contour_threshold = 5.0 * kPi / 180.0;
  o.frames.mode = scrubplan::OrientationMode::smooth;
  o.frames.smooth_half_window = 10;
  o.base_T_camera = scrubplan::default_base_T_camera(0.7);
  return o;
}

scrubplan::TimingOptions<double> run_timing_options() {
  scrubplan::TimingOptions<double> to;
  to.scrub_speed = 0.05;
  to.period = 0.01;
  to.standoff = 0.03;
  to.tool = {0.10, 0.005};
  return to;
}

const scrubplan::Arm<double>& rm65_b() {
  static const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  return arm;
}

// Args: the controller period (µs; scrubplan-run's default is 10 ms), the auto region's lattice
// stride (1: the default, every pixel). Also times the second next() (chunk 1, the approach:
// what streaming needs once the arm has reached the start), outside the first-command time.
void first_command_segmented(benchmark::State& state) {
  const auto& cloud = default_scene().cloud;
  auto o = run_plan_options();
  o.auto_region.stride = int(state.range(1));
  auto to = run_timing_options();
  to.period = double(state.range(0)) * 1e-6;
  double prepare = 0, next = 0, geometry = 0, approach = 0;
  std::size_t setpoints = 0, ik_calls = 0;
  for (auto _ : state) {
    const auto t0 = clock_type::now();
    scrubplan::SegmentedPlanner<double> planner(cloud, o, rm65_b(), to);
    if (!planner.prepare()) {
      state.SkipWithError(planner.message().c_str());
      return;
    }
    const auto t1 = clock_type::now();
    const auto chunk = planner.next();
    if (!chunk || chunk->setpoints.empty()) {
      state.SkipWithError(("first chunk: " + planner.message()).c_str());
      return;
    }
    benchmark::DoNotOptimize(chunk->setpoints.front().q.data());
    const auto t2 = clock_type::now();
    prepare += std::chrono::duration<double>(t1 - t0).count();
    next += std::chrono::duration<double>(t2 - t1).count();
    geometry += chunk->geometry_seconds;
    setpoints = chunk->setpoints.size();
    ik_calls = planner.ik_calls();
    state.PauseTiming();
    const auto t3 = clock_type::now();
    const auto second = planner.next();
    approach += std::chrono::duration<double>(clock_type::now() - t3).count();
    benchmark::DoNotOptimize(second);
    state.ResumeTiming();
  }
  const auto avg = benchmark::Counter::kAvgIterations;
  state.counters["prepare_ms"] = benchmark::Counter(prepare * 1e3, avg);
  state.counters["next_ms"] = benchmark::Counter(next * 1e3, avg);
  state.counters["next_geometry_ms"] = benchmark::Counter(geometry * 1e3, avg);
  state.counters["next_timing_ms"] = benchmark::Counter((next - geometry) * 1e3, avg);
  state.counters["chunk_setpoints"] = double(setpoints);
  state.counters["ik_calls"] = double(ik_calls);
  state.counters["approach_chunk_ms"] = benchmark::Counter(approach * 1e3, avg);
}

// The default scene as a D435 delivers it: 16-bit depth at 1 mm.
const scrubplan::DepthImage& default_depth() {
  static const scrubplan::DepthImage image =
      scrubplan::quantize_depth(default_scene().cloud, 0.001);
  return image;
}

// The first command from the depth image: planned on its DepthView (view = 1) or on the cloud
// deprojected from it inside the timed region (view = 0, the baseline).
void first_command_depth(benchmark::State& state) {
  const bool view = state.range(0) != 0;
  const auto& image = default_depth();
  const auto K = scrubplan::PinholeIntrinsics<double>::d435_like();
  auto o = run_plan_options();
  o.auto_region.stride = 4;
  const auto to = run_timing_options();
  double prepare = 0, deprojection = 0;
  const auto first = [&](const auto& source) {
    using Source = std::decay_t<decltype(source)>;
    scrubplan::SegmentedPlanner<double, Source> planner(source, o, rm65_b(), to);
    if (!planner.prepare()) return std::string(planner.message());
    const auto chunk = planner.next();
    if (!chunk || chunk->setpoints.empty()) return "first chunk: " + planner.message();
    benchmark::DoNotOptimize(chunk->setpoints.front().q.data());
    prepare += planner.prepare_seconds();
    return std::string();
  };
  for (auto _ : state) {
    std::string failed;
    if (view) {
      failed = first(scrubplan::DepthView<double>(image, K, 0.001));
    } else {
      const auto t0 = clock_type::now();
      const auto cloud = scrubplan::deproject(image, K, 0.001);
      deprojection += std::chrono::duration<double>(clock_type::now() - t0).count();
      failed = first(cloud);
    }
    if (!failed.empty()) {
      state.SkipWithError(failed.c_str());
      return;
    }
  }
  const auto avg = benchmark::Counter::kAvgIterations;
  state.counters["deproject_ms"] = benchmark::Counter(deprojection * 1e3, avg);
  state.counters["prepare_ms"] = benchmark::Counter(prepare * 1e3, avg);
}

void first_command_whole(benchmark::State& state) {
  const auto& cloud = default_scene().cloud;
  const auto o = run_plan_options();
  const auto to = run_timing_options();
  const auto& arm = rm65_b();
  double plan_s = 0, timing_s = 0;
  std::size_t setpoints = 0, ik_calls = 0;
  for (auto _ : state) {
    const auto t0 = clock_type::now();
    const auto plan = scrubplan::plan_frame(cloud, o);
    if (!plan.ok()) {
      state.SkipWithError(plan.message.c_str());
      return;
    }
    const auto t1 = clock_type::now();
    const auto starts = arm.start_candidates(plan.frames, to.standoff, to.tool.tool_length);
    const auto j = scrubplan::time_parameterize(plan.frames, arm.ik(), arm.limits(), to, starts);
    if (!j.ok() || j.setpoints.empty()) {
      state.SkipWithError(j.message.c_str());
      return;
    }
    benchmark::DoNotOptimize(j.setpoints.front().q.data());
    const auto t2 = clock_type::now();
    plan_s += std::chrono::duration<double>(t1 - t0).count();
    timing_s += std::chrono::duration<double>(t2 - t1).count();
    setpoints = j.setpoints.size();
    ik_calls = j.ik_calls;
  }
  const auto avg = benchmark::Counter::kAvgIterations;
  state.counters["plan_frame_ms"] = benchmark::Counter(plan_s * 1e3, avg);
  state.counters["time_parameterize_ms"] = benchmark::Counter(timing_s * 1e3, avg);
  state.counters["setpoints"] = double(setpoints);
  state.counters["ik_calls"] = double(ik_calls);
}

void segmented_total(benchmark::State& state) {
  const auto& cloud = default_scene().cloud;
  const auto o = run_plan_options();
  const auto to = run_timing_options();
  std::size_t chunks = 0, setpoints = 0, ik_calls = 0;
  for (auto _ : state) {
    scrubplan::SegmentedPlanner<double> planner(cloud, o, rm65_b(), to);
    if (!planner.prepare()) {
      state.SkipWithError(planner.message().c_str());
      return;
    }
    chunks = 0;
    while (auto chunk = planner.next()) {
      benchmark::DoNotOptimize(chunk->setpoints.data());
      ++chunks;
    }
    if (planner.status() != scrubplan::SegmentedStatus::ok) {
      state.SkipWithError(planner.message().c_str());
      return;
    }
    setpoints = planner.setpoints_emitted();
    ik_calls = planner.ik_calls();
  }
  state.counters["chunks"] = double(chunks);
  state.counters["setpoints"] = double(setpoints);
  state.counters["ik_calls"] = double(ik_calls);
}

// prepare()'s stages alone, as prepare() calls them.
// Args: the auto region's lattice stride.
void prepare_stages(benchmark::State& state) {
  const auto& cloud = default_scene().cloud;
  auto o = run_plan_options();
  o.auto_region.stride = int(state.range(0));
  double lattice_s = 0, region_s = 0, lines_s = 0;
  std::size_t lines = 0;
  for (auto _ : state) {
    const auto t0 = clock_type::now();
    scrubplan::AutoRegionOptions<double> ao = o.auto_region;
    ao.box = o.box;
    // auto_region() in its two steps: the lattice (what prepare() waits for), then every row.
    scrubplan::AutoRegionRows<double> rows(cloud, ao);
    const auto tl = clock_type::now();
    if (!rows.ok()) {
      state.SkipWithError(rows.message().c_str());
      return;
    }
    const scrubplan::RegionMask region = rows.take();
    const auto t1 = clock_type::now();
    scrubplan::ScanLineOptions<double> scan = o.scan;
    scan.fit = false;
    const auto s = scrubplan::extract_scan_lines(cloud, region, scan);
    benchmark::DoNotOptimize(s.lines.data());
    const auto t2 = clock_type::now();
    lattice_s += std::chrono::duration<double>(tl - t0).count();
    region_s += std::chrono::duration<double>(t1 - t0).count();
    lines_s += std::chrono::duration<double>(t2 - t1).count();
    lines = s.lines.size();
  }
  const auto avg = benchmark::Counter::kAvgIterations;
  state.counters["lattice_ms"] = benchmark::Counter(lattice_s * 1e3, avg);
  state.counters["auto_region_ms"] = benchmark::Counter(region_s * 1e3, avg);
  state.counters["scan_lines_ms"] = benchmark::Counter(lines_s * 1e3, avg);
  state.counters["lines"] = double(lines);
}

BENCHMARK(first_command_segmented)
    ->Name("BM_FirstCommand/segmented")
    ->ArgNames({"period_us", "stride"})
    ->Args({10000, 1})
    ->Args({10000, 4})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(first_command_segmented)
    ->Name("BM_FirstCommand/segmented_2ms")
    ->ArgNames({"period_us", "stride"})
    ->Args({2000, 1})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(first_command_depth)
    ->Name("BM_FirstCommand/depth")
    ->ArgNames({"view"})
    ->Arg(1)
    ->Arg(0)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(first_command_whole)
    ->Name("BM_FirstCommand/plan_everything_first")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(segmented_total)->Name("BM_FirstCommand/segmented_total")->Unit(benchmark::kMillisecond);
BENCHMARK(prepare_stages)
    ->Name("BM_FirstCommand/prepare_stages")
    ->ArgNames({"stride"})
    ->Arg(1)
    ->Arg(4)
    ->Unit(benchmark::kMillisecond);

// ---- period jitter ---------------------------------------------------------------------------

using NullSink = scrubplan::NullSink<Joints6>;

// Keeps a core busy with floating-point arithmetic until destroyed.
class BusyCores {
 public:
  explicit BusyCores(int n) {
    for (int i = 0; i < n; ++i) {
      threads_.emplace_back([this] {
        double x = 1.0;
        while (!stop_.load(std::memory_order_relaxed)) {
          for (int k = 0; k < 4096; ++k) x = x * 1.0000001 + 1e-9;
        }
        sink_.store(x);
      });
    }
  }
  BusyCores(const BusyCores&) = delete;
  BusyCores& operator=(const BusyCores&) = delete;
  ~BusyCores() {
    stop_.store(true);
    for (auto& t : threads_) t.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<double> sink_{0};
  std::vector<std::thread> threads_;
};

constexpr int kRealtimePriority = 80;

// Scheduling argument → StreamOptions (0: kernel defaults, 1: the library's, 2: SCHED_FIFO).
void apply_scheduling(scrubplan::StreamOptions& so, std::int64_t sched) {
  so.realtime_priority = sched == 2 ? kRealtimePriority : 0;
  if (sched == 0) {
    so.scheduler_slice = 0;
    so.fine_timer_slack = false;
  }
}

void jitter_counters(benchmark::State& state, const scrubplan::DurationStats& late,
                     std::size_t slips, std::size_t underruns, std::size_t periods, bool rt,
                     bool slice, bool slack) {
  state.counters["p50_us"] = late.p50 * 1e6;
  state.counters["p99_us"] = late.p99 * 1e6;
  state.counters["max_us"] = late.max * 1e6;
  state.counters["slips"] = double(slips);
  state.counters["underruns"] = double(underruns);
  state.counters["periods"] = double(periods);
  state.counters["realtime"] = rt ? 1.0 : 0.0;
  state.counters["short_slice"] = slice ? 1.0 : 0.0;
  state.counters["timer_slack"] = slack ? 1.0 : 0.0;
}

// Args: period (µs), periods, SCHED_FIFO (0/1), spin (µs).
void jitter_stream(benchmark::State& state) {
  const double period = double(state.range(0)) * 1e-6;
  const auto n = static_cast<std::size_t>(state.range(1));
  scrubplan::StreamOptions so;
  so.period = period;
  so.queue_capacity = n;  // the producer pushes everything at once, never waits
  so.spin = double(state.range(3)) * 1e-6;
  apply_scheduling(so, state.range(2));
  scrubplan::StreamReport r;
  for (auto _ : state) {
    NullSink sink;
    scrubplan::Stream<NullSink> stream(sink, so);
    BusyCores busy(int(state.range(4)));
    r = stream.run([&](auto push) {
      Joints6 q = Joints6::Zero();
      for (std::size_t k = 0; k < n; ++k) {
        q[0] = 1e-4 * double(k);
        if (!push(q)) return;
      }
    });
  }
  if (r.status != scrubplan::StreamStatus::ok || r.sent != n) {
    state.SkipWithError(("stream: " + r.message).c_str());
    return;
  }
  jitter_counters(state, r.lateness, r.slips, r.underruns, r.periods, r.realtime, r.short_slice,
                  r.fine_timer_slack);
}

// The same with the real producer: the segmented planner of the default scene (timed at the
// stream's period) pushes its chunks as it plans them, until N setpoints. Args: period (µs),
// periods, scheduling (0/1/2, as above); spin 100 µs; 1 busy thread.
void jitter_planner(benchmark::State& state) {
  const double period = double(state.range(0)) * 1e-6;
  const auto n = static_cast<std::size_t>(state.range(1));
  const auto& cloud = default_scene().cloud;  // rendered before the stream starts
  const auto o = run_plan_options();
  auto to = run_timing_options();
  to.period = period;
  scrubplan::StreamOptions so;
  so.period = period;
  apply_scheduling(so, state.range(2));
  scrubplan::StreamReport r;
  for (auto _ : state) {
    NullSink sink;
    scrubplan::Stream<NullSink> stream(sink, so);
    BusyCores busy(1);
    r = stream.run([&](auto push) {
      scrubplan::SegmentedPlanner<double> planner(cloud, o, rm65_b(), to);
      if (!planner.prepare()) return;
      std::size_t k = 0;
      while (auto chunk = planner.next()) {
        for (const auto& sp : chunk->setpoints) {
          if (k++ == n || !push(Joints6(sp.q))) return;
        }
      }
    });
  }
  if (r.status != scrubplan::StreamStatus::ok || r.sent != n) {
    state.SkipWithError(("stream: " + r.message + ", " + std::to_string(r.sent) + " sent").c_str());
    return;
  }
  jitter_counters(state, r.lateness, r.slips, r.underruns, r.periods, r.realtime, r.short_slice,
                  r.fine_timer_slack);
  state.counters["first_command_ms"] = r.time_to_first_command * 1e3;
  state.counters["planning_ms"] = r.producer_busy * 1e3;
}

// The raw baseline: sleep_until absolute deadlines k·T from the first (no spin, no queue), on a
// thread of its own scheduled as the stream's would be.
void jitter_sleep_until(benchmark::State& state) {
  const auto period = std::chrono::duration_cast<clock_type::duration>(
      std::chrono::duration<double>(double(state.range(0)) * 1e-6));
  const auto n = static_cast<std::size_t>(state.range(1));
  const auto sched = state.range(2);
  std::vector<double> late;
  late.reserve(n);
  bool rt = false, slice = false, slack = false;
  for (auto _ : state) {
    late.clear();
    BusyCores busy(1);
    std::thread t([&] {
#if defined(__unix__)
      if (sched == 2) {
        sched_param p{};
        p.sched_priority = kRealtimePriority;
        rt = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p) == 0;
      }
#endif
      if (sched == 1 || (sched == 2 && !rt)) {
        slice = scrubplan::detail::request_scheduler_slice(100e-6);
        slack = scrubplan::detail::set_fine_timer_slack();
      }
      auto deadline = clock_type::now();
      for (std::size_t k = 0; k < n; ++k) {
        deadline += period;
        std::this_thread::sleep_until(deadline);
        late.push_back(std::chrono::duration<double>(clock_type::now() - deadline).count());
      }
    });
    t.join();
  }
  // Its "slips": wake-ups later than half a period (it does not re-anchor; later deadlines are
  // then already past, a burst).
  const double half = 0.5 * double(state.range(0)) * 1e-6;
  const auto slips = static_cast<std::size_t>(
      std::count_if(late.begin(), late.end(), [&](double x) { return x > half; }));
  const auto d = scrubplan::duration_stats(late);
  jitter_counters(state, d, slips, 0, n, rt, slice, slack);
}

// The first setpoint's hand-off: from the producer's push to the sink's first send, after the
// producer has planned (busy) for 0.5 ms as the planner's first chunk does, and goes on planning
// for 5 ms after it (the next chunks). Arg: StreamOptions::start_spin (µs). One stream per
// iteration.
struct HandoffSink {
  clock_type::time_point first{};
  std::size_t sent = 0;
  std::optional<scrubplan::SinkError> send(std::size_t, const Joints6&) {
    if (sent++ == 0) first = clock_type::now();
    return std::nullopt;
  }
  std::optional<scrubplan::SinkError> poll() { return std::nullopt; }
  std::optional<scrubplan::SinkError> finish(double) { return std::nullopt; }
  std::size_t acknowledged() const { return sent; }
  bool stop() { return true; }
};

void stream_handoff(benchmark::State& state) {
  scrubplan::StreamOptions so;
  so.period = 1e-3;
  so.start_spin = double(state.range(0)) * 1e-6;
  std::vector<double> handoff;
  for (auto _ : state) {
    HandoffSink sink;
    scrubplan::Stream<HandoffSink, Joints6> stream(sink, so);
    clock_type::time_point pushed{};
    const auto r = stream.run([&](auto push) {
      auto until = clock_type::now() + std::chrono::microseconds(500);
      while (clock_type::now() < until) {
      }
      pushed = clock_type::now();
      push(Joints6::Zero());
      until = clock_type::now() + std::chrono::milliseconds(5);
      while (clock_type::now() < until) {
      }
    });
    if (r.sent != 1) {
      state.SkipWithError("hand-off: nothing sent");
      return;
    }
    handoff.push_back(std::chrono::duration<double>(sink.first - pushed).count());
  }
  const auto d = scrubplan::duration_stats(handoff);
  state.counters["p50_us"] = d.p50 * 1e6;
  state.counters["p99_us"] = d.p99 * 1e6;
  state.counters["max_us"] = d.max * 1e6;
  std::sort(handoff.begin(), handoff.end());
  state.counters["p90_us"] = handoff[handoff.size() * 9 / 10] * 1e6;
}
BENCHMARK(stream_handoff)
    ->Name("BM_Stream/first_handoff")
    ->ArgName("start_spin_us")
    ->Arg(5000)
    ->Arg(0)
    ->Iterations(300)
    ->Unit(benchmark::kMillisecond);

std::int64_t jitter_periods(std::int64_t fallback) {
  if (const char* s = std::getenv("SCRUBPLAN_BENCH_JITTER_PERIODS")) {
    const long long v = std::atoll(s);
    if (v > 0) return v;
  }
  return fallback;
}

[[maybe_unused]] const bool jitter_registered = [] {
  // 10 ms (the default controller period) and 2 ms; 500 and 2000 periods: 5 s and 4 s a run.
  const std::int64_t configs[][2] = {{10000, jitter_periods(500)}, {2000, jitter_periods(2000)}};
  const auto one_run = [](benchmark::internal::Benchmark* b) {
    b->Iterations(1)->UseRealTime()->Unit(benchmark::kMillisecond);
  };
  for (const auto& c : configs) {
    for (const std::int64_t sched : {0, 1, 2}) {
      for (const auto& [spin, busy] :
           {std::pair<std::int64_t, std::int64_t>{100, 1}, {0, 1}, {100, 2}}) {
        one_run(benchmark::RegisterBenchmark("BM_Jitter/stream", jitter_stream)
                    ->ArgNames({"period_us", "periods", "sched", "spin_us", "busy"})
                    ->Args({c[0], c[1], sched, spin, busy}));
      }
      one_run(benchmark::RegisterBenchmark("BM_Jitter/planner", jitter_planner)
                  ->ArgNames({"period_us", "periods", "sched"})
                  ->Args({c[0], c[1], sched}));
      one_run(benchmark::RegisterBenchmark("BM_Jitter/sleep_until", jitter_sleep_until)
                  ->ArgNames({"period_us", "periods", "sched"})
                  ->Args({c[0], c[1], sched}));
    }
  }
  return true;
}();

}  // namespace
