// Tests of scrubplan/realtime/spsc_queue.hpp, realtime/streaming.hpp, plan/segmented_plan.hpp and
// robot/stream_sink.hpp: the FIFO, the two-thread streamer against a scripted sink, segment
// joins against analytic curves and the whole-line fit, the segmented planner against the
// plan-everything-first pipeline, and the end-to-end stream into the loopback RM-65 simulator —
// sequence accounting against the simulator's command log, tracking error against its executed
// log, and every injected fault ending with the arm stopped and the stop index known. No timing
// asserts: every wait is bounded.
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <sstream>
#include <thread>
#include <vector>

#if defined(__linux__)
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#endif

#include "scrubplan/math.hpp"
#include "scrubplan/plan/segmented_plan.hpp"
#include "scrubplan/plan/tracking.hpp"
#include "scrubplan/realtime/spsc_queue.hpp"
#include "scrubplan/realtime/streaming.hpp"
#include "scrubplan/robot/client.hpp"
#include "scrubplan/robot/simulator.hpp"
#include "scrubplan/robot/stream_sink.hpp"
#include "scrubplan/scene/depth_noise.hpp"
#include "support/back_scene.hpp"

using namespace scrubplan;
using namespace std::chrono_literals;
using Joints6 = Eigen::Matrix<double, 6, 1>;

namespace {

using scrubplan::kPi;

// A sink that records what it gets and fails on request.
struct ScriptedSink {
  std::vector<std::size_t> indices;
  std::vector<Joints6> qs;
  std::size_t fail_send_at = SIZE_MAX;  // the send of this index fails
  std::size_t ack_lag = 0;              // acknowledged() = sent − lag
  bool stopped = false;
  std::size_t polls = 0;
  std::optional<SinkError> send(std::size_t index, const Joints6& q) {
    if (index == fail_send_at) return SinkError{"link lost", 0};
    indices.push_back(index);
    qs.push_back(q);
    return std::nullopt;
  }
  std::optional<SinkError> poll() {
    ++polls;
    return std::nullopt;
  }
  std::optional<SinkError> finish(double) { return std::nullopt; }
  std::size_t acknowledged() const {
    return indices.size() > ack_lag ? indices.size() - ack_lag : 0;
  }
  bool stop() {
    stopped = true;
    return true;
  }
};

Joints6 ramp(std::size_t k) {
  return Joints6::Constant(1e-3 * double(k));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
TEST_CASE("SpscQueue: FIFO order, capacity, full and empty", "[streaming][queue]") {
  SpscQueue<int> q(5);
  CHECK(q.capacity() == 8);
  CHECK(q.empty());
  int out = -1;
  CHECK_FALSE(q.try_pop(out));
  CHECK(out == -1);
  for (int i = 0; i < 8; ++i) CHECK(q.try_push(i));
  CHECK_FALSE(q.try_push(99));
  CHECK(q.size() == 8);
  for (int i = 0; i < 8; ++i) {
    REQUIRE(q.try_pop(out));
    CHECK(out == i);
  }
  CHECK_FALSE(q.try_pop(out));
  CHECK_THROWS_AS(SpscQueue<int>(0), Error);
}

TEST_CASE("SpscQueue: two threads move 200k items in order", "[streaming][queue][threads]") {
  SpscQueue<std::uint64_t> q(64);
  constexpr std::uint64_t n = 200000;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < n; ++i) {
      while (!q.try_push(i * 3 + 1)) std::this_thread::yield();
    }
  });
  std::uint64_t expected = 0, bad = 0, v = 0;
  while (expected < n) {
    if (q.try_pop(v)) {
      if (v != expected * 3 + 1) ++bad;
      ++expected;
    } else {
      std::this_thread::yield();
    }
  }
  producer.join();
  CHECK(bad == 0);
  CHECK(q.empty());
}

TEST_CASE("duration_stats: nearest-rank percentiles", "[streaming]") {
  std::vector<double> v;
  for (int i = 100; i >= 1; --i) v.push_back(double(i));
  const auto d = duration_stats(v);
  CHECK(d.p50 == 50.0);
  CHECK(d.p99 == 99.0);
  CHECK(d.max == 100.0);
  CHECK(d.count == 100);
  std::vector<double> none;
  CHECK(duration_stats(none).max == 0.0);
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("Stream: every setpoint sent once, in order, at the period", "[streaming][threads]") {
  ScriptedSink sink;
  StreamOptions so;
  so.period = 0.001;
  so.queue_capacity = 16;  // smaller than the motion: the producer waits for room
  Stream<ScriptedSink> stream(sink, so);
  const auto r = stream.run([](auto push) {
    for (std::size_t k = 0; k < 300; ++k) {
      if (!push(ramp(k))) return;
    }
  });
  CHECK(r.status == StreamStatus::ok);
  CHECK(r.produced == 300);
  CHECK(r.sent == 300);
  REQUIRE(sink.indices.size() == 300);
  for (std::size_t k = 0; k < 300; ++k) {
    CHECK(sink.indices[k] == k);
    CHECK(sink.qs[k] == ramp(k));
  }
  CHECK(r.acknowledged == 300);
  CHECK(r.last_acknowledged() == std::optional<std::size_t>(299));
  CHECK(r.max_queue_depth <= 16);
  CHECK_FALSE(sink.stopped);
  CHECK(r.lateness.count == 300);
  // 300 sends at 1 ms cannot take less than 299 periods.
  CHECK(r.stream_time >= 0.299);
}

TEST_CASE("describe_scheduling: what the report says of the streaming thread", "[streaming]") {
  StreamReport r;
  CHECK(describe_scheduling(r) == "normal priority");
  r.short_slice = true;
  CHECK(describe_scheduling(r) == "normal priority, short scheduler slice");
  r.realtime_asked = true;
  CHECK(describe_scheduling(r) == "SCHED_FIFO refused: normal priority, short scheduler slice");
  r.short_slice = false;
  CHECK(describe_scheduling(r) == "SCHED_FIFO refused: normal priority");
  r.realtime = true;
  CHECK(describe_scheduling(r) == "SCHED_FIFO");
}

#if defined(__linux__)
namespace {
// The streaming thread's scheduling, read from inside it (independently of the library's code).
struct SchedulingProbe {
  std::size_t sent = 0;
  long timer_slack_ns = -1;
  long long slice_ns = -1;
  int nice = 100;
  std::optional<scrubplan::SinkError> send(std::size_t, const Eigen::Matrix<double, 6, 1>&) {
    if (sent++ == 0) {
      timer_slack_ns = static_cast<long>(prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0));
      struct {
        std::uint32_t size, policy;
        std::uint64_t flags;
        std::int32_t nice;
        std::uint32_t priority;
        std::uint64_t runtime, deadline, period;
      } a{};
      if (syscall(SYS_sched_getattr, 0, &a, static_cast<unsigned>(sizeof a), 0u) == 0)
        slice_ns = static_cast<long long>(a.runtime);
      errno = 0;
      nice = getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)));
    }
    return std::nullopt;
  }
  std::optional<scrubplan::SinkError> poll() { return std::nullopt; }
  std::optional<scrubplan::SinkError> finish(double) { return std::nullopt; }
  std::size_t acknowledged() const { return sent; }
  bool stop() { return true; }
};

StreamReport probe_run(SchedulingProbe& probe, const StreamOptions& so) {
  Stream<SchedulingProbe> stream(probe, so);
  return stream.run([](auto push) {
    for (std::size_t k = 0; k < 3; ++k) {
      if (!push(ramp(k))) return;
    }
  });
}
}  // namespace

TEST_CASE("Stream: at normal priority, a short scheduler slice and 1 ns timer slack, nice kept",
          "[streaming][threads]") {
  StreamOptions so;
  so.period = 0.001;
  SECTION("the defaults: 0.1 ms slice where the kernel has custom slices (Linux >= 6.12)") {
    SchedulingProbe probe;
    const auto r = probe_run(probe, so);
    REQUIRE(r.status == StreamStatus::ok);
    CHECK_FALSE(r.realtime);
    CHECK(r.fine_timer_slack);
    CHECK(probe.timer_slack_ns == 1);
    // Granted exactly when the thread itself reads the requested slice back.
    CHECK(r.short_slice == (probe.slice_ns == 100000));
    CHECK(probe.nice == 0);
    INFO("slice read back: " << probe.slice_ns << " ns");
    CHECK(probe.slice_ns >= 0);
  }
  SECTION("a request below the kernel's 0.1 ms floor is clamped, and still reported") {
    so.scheduler_slice = 10e-6;
    SchedulingProbe probe;
    const auto r = probe_run(probe, so);
    CHECK(r.short_slice == (probe.slice_ns == 100000));
  }
  SECTION("a niced caller's nice value is kept (new threads inherit it)") {
    SchedulingProbe probe;
    StreamReport r;
    bool niced = false;
    std::thread caller([&] {  // no assertions off the test's thread
      niced = setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 7) == 0;
      if (niced) r = probe_run(probe, so);
    });
    caller.join();
    REQUIRE(niced);
    CHECK(r.status == StreamStatus::ok);
    CHECK(probe.nice == 7);
    CHECK(r.short_slice == (probe.slice_ns == 100000));
  }
  SECTION("off: the kernel's defaults stay") {
    so.scheduler_slice = 0;
    so.fine_timer_slack = false;
    SchedulingProbe probe;
    const auto r = probe_run(probe, so);
    CHECK_FALSE(r.short_slice);
    CHECK_FALSE(r.fine_timer_slack);
    CHECK(probe.timer_slack_ns > 1);  // inherited (50 µs by default)
    CHECK(probe.slice_ns != 100000);
  }
}
#endif

TEST_CASE("Stream: a slow producer underruns, the arm holds and nothing is lost",
          "[streaming][threads][fault]") {
  ScriptedSink sink;
  StreamOptions so;
  so.period = 0.001;
  Stream<ScriptedSink> stream(sink, so);
  const auto r = stream.run([](auto push) {
    for (std::size_t k = 0; k < 40; ++k) {
      if (k % 10 == 0 && k > 0) std::this_thread::sleep_for(20ms);  // a slow chunk
      if (!push(ramp(k))) return;
    }
  });
  CHECK(r.status == StreamStatus::ok);
  // Three pauses of 20 periods each: an underrun in each unless the streaming thread is off the
  // CPU across that whole pause (≥ 20 ms: it then finds the next setpoint queued). Bound: one —
  // three holds of ≥ 20 ms, each over a pause, are not a loaded VM but a stopped one.
  CHECK(r.underruns >= 1);
  CHECK(r.periods >= r.sent + r.underruns);
  REQUIRE(sink.indices.size() == 40);
  for (std::size_t k = 0; k < 40; ++k) CHECK(sink.indices[k] == k);
  CHECK(r.producer_busy > 0.05);
}

TEST_CASE("Stream: a sink failure stops the arm and the producer, the stop index is known",
          "[streaming][threads][fault]") {
  ScriptedSink sink;
  sink.fail_send_at = 57;
  sink.ack_lag = 2;
  StreamOptions so;
  so.period = 0.0005;
  so.queue_capacity = 8;
  Stream<ScriptedSink> stream(sink, so);
  std::size_t pushed = 0;
  const auto r = stream.run([&](auto push) {
    for (std::size_t k = 0; k < 100000; ++k) {
      if (!push(ramp(k))) return;
      ++pushed;
    }
  });
  CHECK(r.status == StreamStatus::sink_failed);
  CHECK(r.message == "link lost");
  CHECK(r.sent == 57);
  CHECK(sink.indices.size() == 57);
  CHECK(sink.indices.back() == 56);
  CHECK(r.acknowledged == 55);
  CHECK(r.last_acknowledged() == std::optional<std::size_t>(54));
  CHECK(r.stop_sent);
  CHECK(r.stop_confirmed);
  CHECK(sink.stopped);
  CHECK(pushed < 100000);  // the producer was told to stop
}

TEST_CASE("Stream: cancel, a producer exception, and misuse", "[streaming][threads][fault]") {
  {
    ScriptedSink sink;
    StreamOptions so;
    so.period = 0.001;
    Stream<ScriptedSink> stream(sink, so);
    std::thread canceller([&] {
      while (stream.sent() < 20) std::this_thread::sleep_for(1ms);
      stream.cancel();
    });
    const auto r = stream.run([](auto push) {
      for (std::size_t k = 0; k < 100000; ++k) {
        if (!push(ramp(k))) return;
      }
    });
    canceller.join();
    CHECK(r.status == StreamStatus::cancelled);
    CHECK(r.sent >= 20);
    CHECK(r.sent < 100000);
    CHECK(sink.stopped);
    for (std::size_t k = 0; k < sink.indices.size(); ++k) CHECK(sink.indices[k] == k);
  }
  {
    ScriptedSink sink;
    StreamOptions so;
    so.period = 0.0005;
    Stream<ScriptedSink> stream(sink, so);
    const auto r = stream.run([](auto push) {
      for (std::size_t k = 0; k < 10; ++k) push(ramp(k));
      push(Joints6::Constant(std::nan("")));
    });
    CHECK(r.status == StreamStatus::producer_failed);
    CHECK_THAT(r.message, Catch::Contains("non-finite"));
    CHECK(r.sent == 10);
    CHECK(sink.stopped);
    // Once per Stream: its thread ran the one session and has ended.
    CHECK_THROWS_AS(stream.run([](auto push) { push(ramp(0)); }), Error);
    CHECK(sink.indices.size() == 10);
  }
  {
    // A Stream never run: its waiting thread ends with it, nothing sent or stopped.
    ScriptedSink sink;
    { Stream<ScriptedSink> idle(sink); }
    CHECK(sink.indices.empty());
    CHECK_FALSE(sink.stopped);
  }
  ScriptedSink sink;
  StreamOptions bad;
  bad.period = 0;
  CHECK_THROWS_AS((Stream<ScriptedSink>(sink, bad)), Error);
}

// ---------------------------------------------------------------------------------------------
TEST_CASE("sample_segmented: joins are C0 and G1, the curve stays on the analytic arc",
          "[streaming][segments]") {
  // Data points every 1 cm on a circle of radius 0.2 m (a quarter turn): the cubic fit of each
  // segment lies within a few µm of the circle, like the whole-line fit.
  const double R = 0.2;
  const int n = 32;
  Eigen::Matrix3Xd data(3, n);
  for (int i = 0; i < n; ++i) {
    const double a = 0.05 * i;
    data.col(i) << R * std::cos(a), R * std::sin(a), 0.01 * a;
  }
  SegmentOptions so;
  so.points = 8;
  so.overlap = 3;
  const double step = 0.002;
  const auto seg = sample_segmented<double>(data, step, so);
  REQUIRE(seg.ok);
  CHECK(seg.segments == 4);  // 8 + 7 + 7 + 10 (a short remainder joins the last)
  CHECK(seg.joins.size() == 3);
  CHECK(seg.max_join_gap <= 1e-12);
  CHECK(seg.max_join_tangent_angle <= 1e-9);
  // Ends exactly at the first and last data points.
  CHECK((seg.samples.front().point - data.col(0)).norm() <= 1e-12);
  CHECK((seg.samples.back().point - data.col(n - 1)).norm() <= 1e-12);
  // Consecutive samples l apart (only the steps into a join and the last one may be shorter).
  std::vector<std::size_t> short_ok(seg.joins.begin(), seg.joins.end());
  short_ok.push_back(seg.samples.size() - 1);
  double worst_dev = 0, worst_tangent = 0;
  for (std::size_t k = 0; k < seg.samples.size(); ++k) {
    const auto& p = seg.samples[k].point;
    const double a = std::atan2(p.y(), p.x());
    const Eigen::Vector3d on(R * std::cos(a), R * std::sin(a), 0.01 * a);
    worst_dev = std::max(worst_dev, (p - on).norm());
    const Eigen::Vector3d t_true =
        Eigen::Vector3d(-R * std::sin(a), R * std::cos(a), 0.01).normalized();
    worst_tangent =
        std::max(worst_tangent, std::acos(std::min(1.0, seg.samples[k].tangent.dot(t_true))));
    if (k == 0) continue;
    const double chord = (p - seg.samples[k - 1].point).norm();
    CHECK(chord <= step * (1 + 1e-9));
    if (std::find(short_ok.begin(), short_ok.end(), k) == short_ok.end()) {
      CHECK(chord == Approx(step).epsilon(1e-6));
    }
    CHECK(seg.samples[k].s > seg.samples[k - 1].s);
  }
  CHECK(worst_dev <= 5e-6);
  CHECK(worst_tangent <= 1e-3);
  // The arc length of the samples matches the circle's (helix) length.
  const double length = 0.05 * (n - 1) * std::sqrt(R * R + 0.01 * 0.01);
  CHECK(seg.samples.back().s == Approx(length).epsilon(1e-5));

  // One segment (N ≥ n) is the whole-line fit exactly.
  SegmentOptions whole;
  whole.points = 100;
  const auto one = sample_segmented<double>(data, step, whole);
  const auto fit = interpolate(data);
  const auto ref = sample_arc_length(*fit.spline, step);
  REQUIRE(one.samples.size() == ref.samples.size());
  for (std::size_t k = 0; k < ref.samples.size(); ++k) {
    CHECK((one.samples[k].point - ref.samples[k].point).norm() <= 1e-12);
  }
  CHECK_THROWS_AS(sample_segmented<double>(data, step, SegmentOptions{3, 1}), Error);
  CHECK_FALSE(sample_segmented<double>(data.leftCols(1), step, so).ok);
}

// ---------------------------------------------------------------------------------------------
namespace {

struct Scene {
  PointCloud<double> cloud;
  PlanOptions<double> plan;
  TimingOptions<double> timing;
};

// The default scene on the RM-65-B, with the options scrubplan-plan --robot used before issue 23
// (smooth over ±10 samples; the apps now average ±2).
Scene robot_scene(std::size_t lines) {
  const auto& back = test::back_scene();
  Scene s;
  s.cloud = apply_depth_noise(back.render, DepthNoiseModel<double>::d435_like(), 1).camera_p;
  s.plan.region = RegionMode::automatic;
  s.plan.box = back.crop;
  s.plan.auto_region.max_incidence = 60.0 * kPi / 180.0;
  s.plan.scan.lines = lines;
  s.plan.scan.serpentine = true;
  s.plan.symmetric_tool = true;
  s.plan.normals = GridNormalMethod::dense;
  s.plan.intrinsics = PinholeIntrinsics<double>::d435_like();
  s.plan.frames.mode = OrientationMode::smooth;
  s.plan.frames.smooth_half_window = 10;
  s.plan.base_T_camera = default_base_T_camera(0.7);
  return s;
}

// Largest |Δq|/T and |Δ²q|/T² ratios to the limits over a uniformly timed joint sequence.
std::pair<double, double> limit_ratios(const std::vector<Eigen::VectorXd>& q, double T,
                                       const ArmLimits<double>& lim) {
  double sr = 0, ar = 0;
  for (std::size_t k = 1; k < q.size(); ++k) {
    sr = std::max(sr,
                  (((q[k] - q[k - 1]) / T).cwiseAbs().array() / lim.max_speed.array()).maxCoeff());
    if (k >= 2) {
      const Eigen::VectorXd a = (q[k] - 2 * q[k - 1] + q[k - 2]) / (T * T);
      ar = std::max(ar, (a.cwiseAbs().array() / lim.max_accel.array()).maxCoeff());
    }
  }
  return {sr, ar};
}

// What every planned motion satisfies: uniform in time, within the joint limits (positions,
// and speeds and accelerations by finite differences), its chunks joined at rest.
void check_motion(const std::vector<Setpoint<double>>& sp,
                  const std::vector<std::size_t>& chunk_start, const ArmLimits<double>& lim,
                  double T) {
  std::vector<Eigen::VectorXd> q;
  for (std::size_t k = 0; k < sp.size(); ++k) {
    CHECK(sp[k].t == Approx(double(k) * T));
    CHECK((sp[k].q.array() >= lim.lower.array() - 1e-12).all());
    CHECK((sp[k].q.array() <= lim.upper.array() + 1e-12).all());
    q.push_back(sp[k].q);
  }
  const auto [sr, ar] = limit_ratios(q, T, lim);
  CHECK(sr <= 1.0);
  CHECK(ar <= 1.0);
  for (std::size_t i = 1; i < chunk_start.size(); ++i) {
    const std::size_t k = chunk_start[i];
    if (k > 0 && k < q.size()) CHECK((q[k] - q[k - 1]).cwiseAbs().maxCoeff() <= 1e-3);
  }
}

}  // namespace

TEST_CASE("SegmentedPlanner: same frames as plan_frame, continuous chunks within the limits",
          "[streaming][segments][planner]") {
  auto sc = robot_scene(20);  // dense normals, as scrubplan-plan --robot
  const auto arm = Arm<double>::from_rm65(rm65::rm65_b());
  SegmentOptions whole;
  whole.points = 1000;  // one segment per line: the geometry must equal plan_frame's
  SegmentedPlanner<double> planner(sc.cloud, sc.plan, arm, sc.timing, whole);
  REQUIRE(planner.prepare());
  const auto plan = plan_frame(sc.cloud, sc.plan);
  REQUIRE(plan.ok());
  CHECK(planner.line_count() == 1);  // line 0 alone before the first command
  const std::size_t lines = 4;       // the first four lines (the rest is the same code)
  std::vector<Eigen::VectorXd> q;
  std::vector<std::size_t> chunk_start, chunk_line;
  while (chunk_line.size() < lines + 2) {
    const auto c = planner.next();
    INFO(planner.message());
    REQUIRE(c);
    chunk_start.push_back(q.size());
    chunk_line.push_back(c->line);
    // Chunk 0 is the start joints alone, chunk 1 the rest of the approach to line 0; then one
    // chunk per line.
    const std::size_t expect_line = chunk_line.size() <= 2 ? 0 : chunk_line.size() - 3;
    REQUIRE(c->line == expect_line);
    if (chunk_line.size() == 1) CHECK(c->setpoints.size() == 1);
    if (chunk_line.size() <= 2) {
      REQUIRE(c->frames.samples.empty());
      for (const auto& sp : c->setpoints) CHECK(sp.phase == Phase::approach);
    } else {
      // The frames (normals, tool axes, flange poses) are plan_frame's.
      const auto& ref = plan.frames[c->line].samples;
      REQUIRE(c->frames.samples.size() == ref.size());
      double worst_pos = 0, worst_rot = 0;
      for (std::size_t k = 0; k < ref.size(); ++k) {
        REQUIRE(c->frames.samples[k].has_pose == ref[k].has_pose);
        const auto& a = c->frames.samples[k].base_T_flange;
        const auto& b = ref[k].base_T_flange;
        worst_pos = std::max(worst_pos, (a.translation() - b.translation()).norm());
        worst_rot =
            std::max(worst_rot, Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle());
      }
      CHECK(worst_pos <= 1e-9);
      CHECK(worst_rot <= 1e-9);
    }
    for (const auto& sp : c->setpoints) {
      REQUIRE(sp.q.size() == 6);
      CHECK(sp.t == Approx(double(q.size()) * sc.timing.period));
      CHECK((sp.q.array() >= arm.limits().lower.array() - 1e-12).all());
      CHECK((sp.q.array() <= arm.limits().upper.array() + 1e-12).all());
      q.push_back(sp.q);
    }
  }
  CHECK(planner.status() == SegmentedStatus::ok);
  CHECK(planner.line_count() == plan.frames.size());
  // Chunks join at rest: the step across a join is no larger than a resting step.
  for (std::size_t i = 1; i < chunk_start.size(); ++i) {
    const std::size_t k = chunk_start[i];
    CHECK((q[k] - q[k - 1]).cwiseAbs().maxCoeff() <= 1e-3);
  }
  // The concatenated motion is within the joint limits (finite differences at the period).
  const auto [sr, ar] = limit_ratios(q, sc.timing.period, arm.limits());
  CHECK(sr <= 1.0);
  CHECK(ar <= 1.0);
  // Plan-everything-first on the same lines: the same motion, so about the same duration.
  const std::vector<PathFrames<double>> first(plan.frames.begin(), plan.frames.begin() + lines);
  const auto& s0 = first[0].samples.front();
  const auto starts =
      arm.inverse_all(at_press(s0, -sc.timing.standoff, sc.timing.tool.tool_length));
  const auto whole_tp = time_parameterize(first, arm.ik(), arm.limits(), sc.timing, starts);
  REQUIRE(whole_tp.ok());
  const double seg_duration = double(q.size() - 1) * sc.timing.period;
  CHECK(seg_duration == Approx(whole_tp.duration).epsilon(0.02));
  CHECK(q.front().isApprox(whole_tp.setpoints.front().q, 1e-9));
}

TEST_CASE("SegmentedPlanner over a DepthView: the chunks of its deprojected cloud, bit for bit",
          "[streaming][segments][planner]") {
  // The default scene as a D435 delivers it (1 mm depth units), planned from the image itself
  // and from its deprojected cloud; segments of 8 data points, so that the joins are exercised.
  auto sc = robot_scene(6);
  const auto K = PinholeIntrinsics<double>::d435_like();
  const DepthImage image = quantize_depth(sc.cloud, 0.001);
  const DepthView<double> view(image, K, 0.001);
  const auto cloud = deproject(image, K, 0.001);
  const auto arm = Arm<double>::from_rm65(rm65::rm65_b());
  for (const int smoothing : {4, 0}) {  // the dense normals' two paths (smoothed, per pixel)
    CAPTURE(smoothing);
    auto o = sc.plan;
    o.dense.smoothing = smoothing;
    SegmentedPlanner<double, DepthView<double>> a(view, o, arm, sc.timing, SegmentOptions{8, 3});
    SegmentedPlanner<double> b(cloud, o, arm, sc.timing, SegmentOptions{8, 3});
    REQUIRE(a.prepare());
    REQUIRE(b.prepare());
    std::size_t chunks = 0, setpoints = 0;
    while (true) {
      auto x = a.next();
      auto y = b.next();
      REQUIRE(bool(x) == bool(y));
      if (!x) break;
      ++chunks;
      CHECK(x->line == y->line);
      REQUIRE(x->setpoints.size() == y->setpoints.size());
      for (std::size_t k = 0; k < x->setpoints.size(); ++k) {
        CHECK(x->setpoints[k].t == y->setpoints[k].t);
        CHECK(x->setpoints[k].q == y->setpoints[k].q);
      }
      setpoints += x->setpoints.size();
    }
    CHECK(a.status() == SegmentedStatus::ok);
    CHECK(b.status() == SegmentedStatus::ok);
    CHECK(a.line_count() == b.line_count());
    CHECK(a.line_count() >= 5);
    CHECK(chunks == a.line_count() + 2);  // the start joints, the approach, a chunk per line
    CHECK(setpoints > 1000);
  }
}

TEST_CASE("SegmentedPlanner: the start branch is what following every IK solution in full picks",
          "[streaming][segments][planner]") {
  // Brute force, independently of the planner's probe and branch and bound: every solution of
  // the first air pose followed over line 0's posed samples; the most samples followed, then the
  // smallest largest joint step, then the first in inverse_all's order.
  const auto arm = Arm<double>::from_rm65(rm65::rm65_b());
  std::size_t placements = 0, distinct = 0;
  std::vector<std::size_t> winners;
  for (const double yaw : {-0.35, 0.0, 0.3}) {
    for (const double dz : {-0.06, 0.0, 0.05}) {
      auto sc = robot_scene(8);
      Eigen::Isometry3d adj = Eigen::Isometry3d::Identity();
      adj.rotate(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
      adj.translation().z() = dz;
      sc.plan.base_T_camera = adj * sc.plan.base_T_camera;
      SegmentOptions whole;
      whole.points = 1000;
      SegmentedPlanner<double> planner(sc.cloud, sc.plan, arm, sc.timing, whole);
      if (!planner.prepare()) continue;
      std::vector<MotionChunk<double>> chunks;
      while (chunks.size() < 3) {
        auto c = planner.next();
        if (!c) break;
        chunks.push_back(std::move(*c));
      }
      if (chunks.size() < 3 || chunks[2].line != 0) continue;
      INFO("yaw " << yaw << ", dz " << dz);
      const auto& samples = chunks[2].frames.samples;  // line 0, as the planner followed it
      const PathSample<double>* first = nullptr;
      for (const auto& smp : samples) {
        if (smp.has_pose) {
          first = &smp;
          break;
        }
      }
      REQUIRE(first);
      const auto starts =
          arm.inverse_all(at_press(*first, -sc.timing.standoff, sc.timing.tool.tool_length));
      REQUIRE(!starts.empty());
      std::size_t best = 0, best_reached = 0;
      double best_worst = std::numeric_limits<double>::infinity();
      for (std::size_t j = 0; j < starts.size(); ++j) {
        Eigen::VectorXd q = starts[j];
        std::size_t reached = 0;
        double worst = 0;
        for (const auto& smp : samples) {
          if (!smp.has_pose) continue;
          const auto next = arm.inverse(smp.base_T_flange, &q);
          if (!next) break;
          worst = std::max(worst, (*next - q).cwiseAbs().maxCoeff());
          q = *next;
          ++reached;
        }
        if (j == 0 || reached > best_reached || (reached == best_reached && worst < best_worst)) {
          best = j;
          best_reached = reached;
          best_worst = worst;
        }
      }
      REQUIRE(chunks[0].setpoints.size() == 1);
      CHECK(chunks[0].setpoints[0].q == starts[best]);
      ++placements;
      distinct += starts.size() > 1 ? 1 : 0;
      winners.push_back(best);
    }
  }
  CHECK(placements >= 6);
  CHECK(distinct == placements);  // several solutions to choose from everywhere
  INFO("winning candidates' indices vary with the placement");
  CHECK(std::adjacent_find(winners.begin(), winners.end(), std::not_equal_to<>()) != winners.end());
}

TEST_CASE("SegmentedPlanner: segments of 8 data points follow the whole-line plan",
          "[streaming][segments][planner]") {
  auto sc = robot_scene(20);
  sc.plan.normals = GridNormalMethod::dual_triangulation;  // the paper's grid estimator
  const auto arm = Arm<double>::from_rm65(rm65::rm65_b());
  SegmentedPlanner<double> planner(sc.cloud, sc.plan, arm, sc.timing, SegmentOptions{8, 3});
  REQUIRE(planner.prepare());
  const auto plan = plan_frame(sc.cloud, sc.plan);
  REQUIRE(plan.ok());
  std::vector<Eigen::VectorXd> q;
  std::size_t joins = 0;
  const std::size_t lines = 3;
  for (std::size_t i = 0; i < lines + 2; ++i) {  // chunks 0 and 1: the start, the approach
    const auto c = planner.next();
    INFO(planner.message());
    REQUIRE(c);
    for (const auto& sp : c->setpoints) q.push_back(sp.q);
  }
  for (std::size_t i = 0; i < lines; ++i) {
    const auto& smp = planner.sampling(i);
    REQUIRE(smp);
    joins += smp->joins.size();
    CHECK(smp->max_join_gap <= 1e-12);
    CHECK(smp->max_join_tangent_angle <= 1e-9);
    // Within 0.1 mm of the whole-line samples' polyline (noisy data: the fits differ only
    // through the segment ends).
    const auto& ref = plan.lines.lines[i].samples.samples;
    double worst = 0;
    for (const auto& s : smp->samples) {
      double best = 1e9;
      for (std::size_t k = 1; k < ref.size(); ++k) {
        const Eigen::Vector3d ab = ref[k].point - ref[k - 1].point;
        const double t =
            std::clamp((s.point - ref[k - 1].point).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
        best = std::min(best, (s.point - (ref[k - 1].point + t * ab)).norm());
      }
      worst = std::max(worst, best);
    }
    CHECK(worst <= 1e-4);
    CHECK(smp->samples.back().s == Approx(ref.back().s).epsilon(1e-3));
  }
  CHECK(joins >= 3);
  const auto [sr, ar] = limit_ratios(q, sc.timing.period, arm.limits());
  CHECK(sr <= 1.0);
  CHECK(ar <= 1.0);
}

TEST_CASE("SegmentedPlanner: base placements with branch flips are planned in pieces",
          "[streaming][segments][planner]") {
  // The camera 0.35–0.55 m above the base: following one IK branch along some lines needs a
  // wrist flip (a jump by π), which used to end the planning (discontinuous). The arm retreats,
  // changes the branch in the air and approaches again; the flips are reported, the motion is
  // continuous and within the limits, and the plan-everything-first timing succeeds too.
  const auto arm = Arm<double>::from_rm65(rm65::rm65_b());
  std::size_t flips = 0, split_lines = 0;
  double widest = 0;
  for (const double height : {0.35, 0.40, 0.45, 0.50, 0.55}) {
    CAPTURE(height);
    auto sc = robot_scene(6);
    sc.plan.base_T_camera = default_base_T_camera(0.7, 0.50, height, -0.5);
    SegmentOptions whole;
    whole.points = 1000;  // one segment per line: the geometry equals plan_frame's
    SegmentedPlanner<double> planner(sc.cloud, sc.plan, arm, sc.timing, whole);
    REQUIRE(planner.prepare());
    std::vector<Setpoint<double>> sp;
    std::vector<std::size_t> chunk_start;
    while (const auto c = planner.next()) {
      chunk_start.push_back(sp.size());
      std::size_t scrub_runs = 0;
      for (std::size_t k = 0; k < c->setpoints.size(); ++k) {
        const auto& s = c->setpoints[k];
        if (s.phase == Phase::scrub && (k == 0 || c->setpoints[k - 1].phase != Phase::scrub)) {
          ++scrub_runs;
        }
        sp.push_back(s);
      }
      split_lines += scrub_runs >= 2 ? 1 : 0;
    }
    INFO(planner.message());
    REQUIRE(planner.status() == SegmentedStatus::ok);
    for (const auto& r : planner.skipped()) {
      flips += r.reason == SkipReason::branch_flip ? 1 : 0;
      CHECK(r.line < planner.line_count());
      CHECK(r.first <= r.end);
    }
    // Lines whose branch changes would swing the brush into the body (joint-space travels are
    // checked by the brush tip's height, TimingOptions::joint_travel_clearance) are skipped,
    // not travelled: at least one piece is scrubbed, and below, the air stays clear.
    CHECK(planner.pieces() >= 1);
    check_motion(sp, chunk_start, arm.limits(), sc.timing.period);
    // Every setpoint's pose is its joints' (the IK's on the path, the forward kinematics' in a
    // joint-space travel); the widest joint change within one travel.
    for (std::size_t k = 0; k < sp.size();) {
      std::size_t e = k;
      while (e < sp.size() && sp[e].phase == sp[k].phase) ++e;
      Eigen::VectorXd lo = sp[k].q, hi = sp[k].q;
      for (std::size_t m = k; m < e; ++m) {
        lo = lo.cwiseMin(sp[m].q);
        hi = hi.cwiseMax(sp[m].q);
        CHECK((arm.forward(sp[m].q).matrix() - sp[m].base_T_flange.matrix()).norm() <= 1e-6);
      }
      if (sp[k].phase == Phase::travel) widest = std::max(widest, (hi - lo).maxCoeff());
      k = e;
    }
    // Plan everything first on the same placement: it no longer fails either.
    auto plan = plan_frame(sc.cloud, sc.plan);
    REQUIRE(plan.ok());
    trim_to_reach(plan.frames, arm.ik(), sc.timing);
    const auto& s0 = *std::find_if(plan.frames[0].samples.begin(), plan.frames[0].samples.end(),
                                   [](const auto& s) { return s.has_pose; });
    const auto starts =
        arm.inverse_all(at_press(s0, -sc.timing.standoff, sc.timing.tool.tool_length));
    const auto forward = [&arm](const Eigen::VectorXd& x) { return arm.forward(x); };
    const auto all =
        time_parameterize(plan.frames, arm.ik(), arm.limits(), sc.timing, starts, forward);
    INFO(all.message);
    CHECK(all.ok());
    // In the air the brush tip stays above the skin: at least the standoff over a Cartesian
    // hop, half of it over a joint-space travel (a margin of 2 mm for the setpoints between the
    // checked fine nodes); the height along the normal of the nearest sample of the whole plan.
    double lowest = 1e9;
    for (const auto& s : sp) {
      if (s.phase != Phase::travel) continue;
      const Eigen::Vector3d tip = s.base_T_flange.translation() +
                                  sc.timing.tool.tool_length * s.base_T_flange.linear().col(2);
      const PathSample<double>* near = nullptr;
      for (const auto& f : plan.frames) {
        for (const auto& smp : f.samples) {
          if (smp.has_pose &&
              (!near || (smp.point - tip).squaredNorm() < (near->point - tip).squaredNorm())) {
            near = &smp;
          }
        }
      }
      REQUIRE(near);
      lowest = std::min(lowest, (tip - near->point).dot(near->normal));
    }
    CHECK(lowest >= 0.5 * sc.timing.standoff - 0.002);
  }
  // Across the placements: flips reported, a line scrubbed in two pieces, and a travel that
  // changes the branch (a joint turning by more than 3 rad in the air).
  CHECK(flips >= 1);
  CHECK(split_lines >= 1);
  CHECK(widest > 3.0);
}

TEST_CASE("SegmentedPlanner: unreachable stretches in the middle of a line are planned in pieces",
          "[streaming][segments][planner]") {
  // An RM-65-B whose range of one joint leaves out what some stretches inside line 0 need: the
  // joint whose value dips farthest inside the line below both its ends, bounded at 40 % of the
  // dip's depth (its other bound just beyond the line's values, so that no other branch reaches
  // there). A joint whose air poses (at the standoff, where the arm retreats and approaches)
  // lie on the kept side of the bound, so that the arm can leave the skin and come back right
  // beside each stretch. The planner scrubs the line in pieces around the stretches, reports
  // each, and the motion stays continuous and within the narrowed limits.
  auto sc = robot_scene(3);
  SegmentOptions whole;
  whole.points = 1000;  // one segment per line: the geometry equals plan_frame's
  const auto datasheet = rm65::rm65_b();
  const auto full_arm = Arm<double>::from_rm65(datasheet);
  const auto plan = plan_frame(sc.cloud, sc.plan);
  REQUIRE(plan.ok());
  const auto& ref = plan.frames[0].samples;
  // The joints of line 0's posed samples on the skin (IK continuation, as a line is followed)
  // and in the air above each.
  std::vector<Eigen::VectorXd> skin, air;
  for (const auto& smp : ref) {
    if (!smp.has_pose) continue;
    const auto q = full_arm.inverse(smp.base_T_flange, skin.empty() ? nullptr : &skin.back());
    REQUIRE(q);
    const auto qa =
        full_arm.inverse(at_press(smp, -sc.timing.standoff, sc.timing.tool.tool_length), &*q);
    REQUIRE(qa);
    skin.push_back(*q);
    air.push_back(*qa);
  }
  const std::size_t n = skin.size();
  REQUIRE(n >= 40);
  int joint = -1;
  double sign = 1, dip = 0, bound = 0, far_side = 0;
  for (int j = 0; j < 6; ++j) {
    for (const double sg : {1.0, -1.0}) {
      bool air_kept = true;
      double low = 1e9, high = -1e9;
      for (std::size_t k = 0; k < n; ++k) {
        air_kept &= sg * (air[k][j] - skin[k][j]) >= 0;
        high = std::max(high, sg * skin[k][j]);
        if (k >= n / 8 && k < n - n / 8) low = std::min(low, sg * skin[k][j]);
      }
      const double ends = std::min(sg * skin.front()[j], sg * skin.back()[j]);
      if (air_kept && ends - low > dip) {
        joint = j;
        sign = sg;
        dip = ends - low;
        bound = low + 0.4 * dip;
        far_side = high + 0.3;
      }
    }
  }
  INFO("joint " << joint << " sign " << sign << " dip " << dip << " rad");
  REQUIRE(dip >= 0.05);
  rm65::Joints<double> lower = datasheet.lower(), upper = datasheet.upper();
  if (sign > 0) {
    lower[joint] = std::max(lower[joint], bound);
    upper[joint] = std::min(upper[joint], far_side);
  } else {
    upper[joint] = std::min(upper[joint], -bound);
    lower[joint] = std::max(lower[joint], -far_side);
  }
  const rm65::Model<double> narrowed("RM65-B narrowed", datasheet.d1(), datasheet.a2(),
                                     datasheet.d4(), datasheet.d6(), lower, upper,
                                     datasheet.max_speed());
  const auto arm = Arm<double>::from_rm65(narrowed);
  // Which samples of line 0 the narrowed arm reaches at all (any IK branch).
  const auto reach = [&arm](const std::vector<PathSample<double>>& samples) {
    std::vector<bool> r(samples.size(), false);
    for (std::size_t k = 0; k < samples.size(); ++k) {
      r[k] = samples[k].has_pose && !arm.inverse_all(samples[k].base_T_flange).empty();
    }
    return r;
  };
  const auto reachable = reach(ref);
  REQUIRE(std::count(reachable.begin(), reachable.end(), false) > 0);
  REQUIRE(reachable.front());
  REQUIRE(reachable.back());

  for (const SegmentOptions seg : {whole, SegmentOptions{8, 3}}) {
    CAPTURE(seg.points);
    SegmentedPlanner<double> planner(sc.cloud, sc.plan, arm, sc.timing, seg);
    REQUIRE(planner.prepare());
    std::vector<Setpoint<double>> sp;
    std::vector<std::size_t> chunk_start;
    std::size_t line0_runs = 0;             // runs of line 0's scrub setpoints
    std::vector<PathSample<double>> line0;  // line 0's samples as this planner fits them
    while (const auto c = planner.next()) {
      chunk_start.push_back(sp.size());
      if (c->line == 0 && !c->frames.samples.empty()) line0 = c->frames.samples;
      for (const auto& s : c->setpoints) {
        if (s.line == 0 && s.phase == Phase::scrub &&
            (sp.empty() || sp.back().phase != Phase::scrub || sp.back().line != 0)) {
          ++line0_runs;
        }
        sp.push_back(s);
      }
    }
    INFO(planner.message());
    REQUIRE(planner.status() == SegmentedStatus::ok);
    // Line 0's ranges: unreachable, strictly inside the line, holding every sample the arm
    // cannot reach; a scrubbed piece on either side of each.
    std::vector<SkippedRange> on0;
    for (const auto& r : planner.skipped()) {
      INFO(to_string(r));
      if (r.line != 0) continue;
      on0.push_back(r);
      CHECK(r.reason == SkipReason::unreachable);
      CHECK(r.first > 0);
      CHECK(r.end < line0.size());
    }
    REQUIRE(!on0.empty());
    CHECK(line0_runs == on0.size() + 1);
    CHECK(planner.pieces() >= line0_runs);
    const auto reached = reach(line0);
    for (std::size_t k = 0; k < line0.size(); ++k) {
      if (!line0[k].has_pose || reached[k]) continue;
      const bool inside = std::any_of(
          on0.begin(), on0.end(), [k](const SkippedRange& r) { return k >= r.first && k < r.end; });
      CAPTURE(k);
      CHECK(inside);
    }
    // Within the narrowed limits (the arm's), continuous; every pose its joints'.
    check_motion(sp, chunk_start, arm.limits(), sc.timing.period);
    for (const auto& p : sp) {
      CHECK((arm.forward(p.q).matrix() - p.base_T_flange.matrix()).norm() <= 1e-6);
    }
  }
}

TEST_CASE("SegmentedPlanner: failures are statuses", "[streaming][segments][planner]") {
  auto sc = robot_scene(3);
  const auto arm = Arm<double>::from_rm65(rm65::rm65_b());
  {
    auto far = sc;
    far.plan.base_T_camera.translation() += Eigen::Vector3d(3.0, 0, 0);  // out of reach
    SegmentedPlanner<double> p(far.cloud, far.plan, arm, far.timing);
    REQUIRE(p.prepare());
    CHECK_FALSE(p.next());
    CHECK(p.status() == SegmentedStatus::unreachable);
    CHECK_THAT(p.message(), Catch::Contains("no line within the arm's reach"));
    CHECK(p.setpoints_emitted() == 0);
    CHECK(p.trimmed_lines() == p.line_count());
  }
  {
    PointCloud<double> empty(640, 480);
    for (auto& pt : empty.points) pt.setConstant(std::nan(""));
    SegmentedPlanner<double> p(empty, sc.plan, arm, sc.timing);
    CHECK_FALSE(p.prepare());
    CHECK(p.status() == SegmentedStatus::no_region);
  }
  CHECK_THROWS_AS(SegmentedPlanner<double>(sc.cloud, sc.plan, arm, sc.timing, SegmentOptions{3, 1}),
                  Error);
}

// ---------------------------------------------------------------------------------------------
namespace {

using robot::Client;
using robot::ClientOptions;
using robot::ClientSink;
using robot::SimConfig;
using robot::SimFaults;
using robot::SimServer;

const Joints6 kHome = (Joints6() << 0, 20, 70, 0, 90, 0).finished() * (kPi / 180.0);

// A smooth joint motion from kHome: a raised-cosine excursion of 0.2 rad on every joint.
std::vector<Joints6> smooth_motion(std::size_t n) {
  std::vector<Joints6> out;
  for (std::size_t k = 0; k < n; ++k) {
    const double w = 0.5 - 0.5 * std::cos(2 * kPi * double(k) / double(n - 1));
    out.push_back(kHome + Joints6::Constant(0.2 * w));
  }
  return out;
}

struct Loopback {
  SimServer sim;
  Client client;
  Loopback(int generation, SimFaults faults = {}, ClientOptions co = {})
      : sim([&] {
          SimConfig c;
          c.generation = generation;
          c.arm = robot::rm65_arm();
          c.initial_q = kHome;
          c.faults = faults;
          return c;
        }()),
        client([&] {
          co.generation = generation;
          co.reply_timeout = 300ms;
          return co;
        }()) {
    REQUIRE(sim.start("127.0.0.1", 0).ok());
    REQUIRE(client.connect(robot::Endpoint{"127.0.0.1", sim.port()}).ok());
  }
  // The pass-through targets the simulator received, in order.
  std::vector<Joints6> received() const {
    std::vector<Joints6> out;
    for (const auto& c : sim.commands()) {
      if (c.command == "movej_canfd" && c.accepted) out.push_back(c.target);
    }
    return out;
  }
};

StreamReport stream_to(const std::vector<Joints6>& motion, double period, ClientSink& sink,
                       std::chrono::milliseconds chunk_delay = 0ms) {
  StreamOptions so;
  so.period = period;
  Stream<ClientSink> stream(sink, so);
  return stream.run([&](auto push) {
    for (std::size_t k = 0; k < motion.size(); ++k) {
      if (chunk_delay.count() > 0 && k > 0 && k % 100 == 0) {
        // A slow chunk: the one before is sent first (a bounded wait), then the pause, so that
        // the sender meets an empty queue at its next deadline however slow its sends are.
        const auto until = std::chrono::steady_clock::now() + 10s;
        while (stream.sent() < k && std::chrono::steady_clock::now() < until) {
          std::this_thread::sleep_for(1ms);
        }
        std::this_thread::sleep_for(chunk_delay);
      }
      if (!push(motion[k])) return;
    }
  });
}

// Received targets are the first `count` setpoints, once each, in order (to the wire's 0.001°).
void check_prefix(const std::vector<Joints6>& received, const std::vector<Joints6>& motion,
                  std::size_t count) {
  REQUIRE(received.size() == count);
  const double tol = 0.5e-3 * kPi / 180.0 + 1e-12;
  for (std::size_t k = 0; k < count; ++k) {
    INFO("setpoint " << k);
    CHECK((received[k] - motion[k]).cwiseAbs().maxCoeff() <= tol);
  }
}

}  // namespace

TEST_CASE("stream into the simulator: every setpoint executed once, in order (gen 2 and 3)",
          "[streaming][threads][e2e]") {
  const auto motion = smooth_motion(200);
  for (int gen : {2, 3}) {
    INFO("generation " << gen);
    Loopback lb(gen);
    ClientSink sink(lb.client);
    const auto r = stream_to(motion, 0.002, sink);
    CHECK(r.status == StreamStatus::ok);
    CHECK(r.sent == motion.size());
    CHECK(r.acknowledged == motion.size());
    CHECK_FALSE(r.stop_sent);
    // The simulator's log: each setpoint once, in order.
    std::this_thread::sleep_for(50ms);
    check_prefix(lb.received(), motion, motion.size());
    CHECK(lb.sim.arm_error() == 0);
  }
}

TEST_CASE("stream faults: each ends stopped with the stop index known and nothing duplicated",
          "[streaming][threads][e2e][fault]") {
  const auto motion = smooth_motion(400);
  const double T = 0.002;
  SECTION("link dropped mid-stream (gen 2)") {
    SimFaults f;
    f.drop_after = 120;
    Loopback lb(2, f);
    ClientSink sink(lb.client);
    const auto r = stream_to(motion, T, sink);
    CHECK(r.status == StreamStatus::sink_failed);
    CHECK(r.stop_sent);
    CHECK(r.sent < motion.size());
    // gen 2: the acknowledged setpoints are exactly those the controller executed.
    const auto got = lb.received();
    CHECK(r.acknowledged == got.size());
    check_prefix(got, motion, got.size());
    CHECK(r.last_acknowledged() == std::optional<std::size_t>(got.size() - 1));
  }
  SECTION("stall (gen 2): no replies → stall watchdog") {
    SimFaults f;
    f.stall_after = 80;
    f.stall_seconds = 1.0;
    Loopback lb(2, f);
    ClientSink sink(lb.client);
    const auto r = stream_to(motion, T, sink);
    CHECK(r.status == StreamStatus::sink_failed);
    CHECK_THAT(r.message, Catch::Contains("stall"));
    CHECK(r.stop_sent);
    const auto got = lb.received();
    CHECK(got.size() >= 80);
    check_prefix(got, motion, got.size());
    CHECK(r.acknowledged <= got.size());
  }
  SECTION("stall (gen 3): the state poll times out") {
    SimFaults f;
    f.stall_after = 100;
    f.stall_seconds = 1.0;
    Loopback lb(3, f);
    ClientSink sink(lb.client);
    const auto r = stream_to(motion, T, sink);
    CHECK(r.status == StreamStatus::sink_failed);
    CHECK_THAT(r.message, Catch::Contains("stall"));
    const auto got = lb.received();
    check_prefix(got, motion, got.size());
    CHECK(r.sent >= got.size());
  }
  SECTION("malformed reply (gen 2)") {
    SimFaults f;
    f.malformed_reply_at = 150;
    Loopback lb(2, f);
    ClientSink sink(lb.client);
    const auto r = stream_to(motion, T, sink);
    CHECK(r.status == StreamStatus::sink_failed);
    CHECK(r.stop_sent);
    const auto got = lb.received();
    check_prefix(got, motion, got.size());
    CHECK(r.acknowledged <= got.size());
    CHECK(r.acknowledged >= 149);
  }
  SECTION("controller error code (gen 2 reply, gen 3 state)") {
    for (int gen : {2, 3}) {
      SimFaults f;
      f.error_at = 90;
      f.error_code = 0x1001;
      Loopback lb(gen, f);
      ClientSink sink(lb.client);
      const auto r = stream_to(motion, T, sink);
      CHECK(r.status == StreamStatus::sink_failed);
      CHECK(r.controller_code == 0x1001);
      CHECK(r.stop_sent);
      const auto got = lb.received();
      check_prefix(got, motion, got.size());
      // Message 90 raised the fault (gen 3: state polls are messages too); nothing after it ran.
      CHECK(got.size() >= 85);
      CHECK(got.size() <= 89);
    }
  }
  SECTION("replies split across TCP segments complete normally (gen 2)") {
    SimFaults f;
    f.split_replies = 16;  // ~6 pieces a reply, 1 ms apart: within a 10 ms period
    Loopback lb(2, f);
    ClientSink sink(lb.client);
    const auto shorter = smooth_motion(100);
    const auto r = stream_to(shorter, 0.01, sink);
    CHECK(r.status == StreamStatus::ok);
    CHECK(r.acknowledged == shorter.size());
    std::this_thread::sleep_for(50ms);
    check_prefix(lb.received(), shorter, shorter.size());
  }
  SECTION("slow acks (30 ms late) complete normally (gen 2)") {
    SimFaults f;
    f.ack_delay_seconds = 0.03;
    Loopback lb(2, f);
    ClientSink sink(lb.client);
    const auto r = stream_to(motion, T, sink);
    CHECK(r.status == StreamStatus::ok);
    CHECK(r.acknowledged == motion.size());
    std::this_thread::sleep_for(50ms);
    check_prefix(lb.received(), motion, motion.size());
  }
  SECTION("producer slower than the period: underruns, nothing lost") {
    Loopback lb(2);
    ClientSink sink(lb.client);
    // Each 100 setpoints sent, the producer pauses 250 ms: an underrun unless the sender is
    // held from one deadline to past the pause's end (under TSan the sends once took longer
    // than the period, so 100 setpoints outlasted a pause that began at their push).
    const auto r = stream_to(motion, T, sink, 250ms);
    CHECK(r.status == StreamStatus::ok);
    CHECK(r.underruns > 0);
    std::this_thread::sleep_for(50ms);
    check_prefix(lb.received(), motion, motion.size());
  }
}

TEST_CASE("end to end: segmented plan → stream → simulator, each setpoint once, tracking ≤ 0.5 mm",
          "[streaming][threads][e2e][planner]") {
  auto sc = robot_scene(2);
  sc.plan.region = RegionMode::rect;
  sc.plan.roi = {290, 220, 350, 300};  // a small patch between the shoulder blades: a short run
  sc.timing.standoff = 0.02;
  const auto arm = Arm<double>::from_rm65(rm65::rm65_b());
  SegmentedPlanner<double> planner(sc.cloud, sc.plan, arm, sc.timing, SegmentOptions{8, 3});
  std::vector<Joints6> planned;
  const Pose3d tool = sc.plan.frames.flange_T_tool;
  for (int gen : {3}) {
    Loopback lb(gen);
    robot::StreamSinkOptions ko;
    ko.move_to_start_v = 50;
    ClientSink sink(lb.client, ko);
    StreamOptions so;
    so.period = sc.timing.period;
    Stream<ClientSink> stream(sink, so);
    const auto r = stream.run([&](auto push) {
      if (!planner.prepare()) return;
      while (auto c = planner.next()) {
        for (const auto& sp : c->setpoints) {
          planned.push_back(Joints6(sp.q));
          if (!push(planned.back())) return;
        }
      }
    });
    INFO(planner.message() << " / " << r.message);
    REQUIRE(planner.status() == SegmentedStatus::ok);
    REQUIRE(r.status == StreamStatus::ok);
    REQUIRE(planned.size() > 100);
    CHECK(r.sent == planned.size());
    CHECK(r.underruns == 0);
    std::this_thread::sleep_for(100ms);  // the last setpoint reached
    check_prefix(lb.received(), planned, planned.size());
    // The executed motion: on the planned path, within the limits.
    const auto log = lb.sim.executed();
    const auto lim = arm.limits();
    double worst_speed = 0;
    const robot::ExecRecord* prev = nullptr;
    for (const auto& e : log) {
      CHECK((e.q.array() >= lim.lower.array() - 1e-9).all());
      CHECK((e.q.array() <= lim.upper.array() + 1e-9).all());
      if (e.mode == "canfd") {
        if (prev && prev->mode == "canfd" && e.t > prev->t) {
          const Eigen::VectorXd v = (e.q - prev->q) / (e.t - prev->t);
          worst_speed =
              std::max(worst_speed, (v.cwiseAbs().array() / lim.max_speed.array()).maxCoeff());
        }
      }
      prev = &e;
    }
    const auto executed = robot::streamed_joints(log);
    REQUIRE(executed.size() > planned.size());
    const auto forward = [&arm](const auto& q) { return arm.forward(q); };
    const auto dev = tcp_path_deviation(forward, tool, planned, executed);
    CHECK(dev.max <= 0.5e-3);
    // What was commanded: no joint faster than its limit from one setpoint to the next.
    const std::vector<Eigen::VectorXd> planned_q(planned.begin(), planned.end());
    const double planned_speed = limit_ratios(planned_q, sc.timing.period, lim).first;
    CHECK(planned_speed <= 1.0 + 1e-9);
    // What was executed: the simulator caps each tick's step at the joint speed; frames that
    // reach it bunched (its thread late on a loaded machine) are followed at that cap, a ratio
    // of 1 up to the rounding of the tick times.
    CHECK(worst_speed <= 1.0 + 1e-6);
  }
}

namespace {

// A ClientSink that notes when each send() returned (the frame written to the socket), and holds
// the streaming thread for `hold` after sending setpoint `late` − 1 (as when the VM does not run
// its vCPU): setpoint `late` leaves hold − T after its deadline, the stream slips and re-anchors
// its deadlines there. hold 0: no hold.
struct ProbeSink {
  ClientSink& sink;
  std::size_t late = 0;
  std::chrono::milliseconds hold{0};
  std::vector<double> sent_at;  // s on the steady clock, by setpoint index
  std::optional<SinkError> send(std::size_t index, const Joints6& q) {
    auto e = sink.send(index, q);
    if (sent_at.size() <= index) sent_at.resize(index + 1, 0.0);
    sent_at[index] =
        std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    if (hold.count() > 0 && index + 1 == late) std::this_thread::sleep_for(hold);
    return e;
  }
  std::optional<SinkError> poll() { return sink.poll(); }
  std::optional<SinkError> finish(double timeout_s) { return sink.finish(timeout_s); }
  std::size_t acknowledged() const { return sink.acknowledged(); }
  bool stop() { return sink.stop(); }
};

// A right angle in joint space at 20°/s (T = 10 ms): J1 turns 0.2° a period up to setpoint
// `corner`, then J5 (0.2° ≈ 1 mm of tool tip a period here).
std::vector<Joints6> corner_motion(std::size_t n, std::size_t corner) {
  std::vector<Joints6> motion;
  Joints6 q = kHome;
  for (std::size_t k = 0; k < n; ++k) {
    (k <= corner ? q[0] : q[4]) += (k <= corner ? 0.2 : -0.2) * kPi / 180.0;  // turns at corner
    motion.push_back(q);
  }
  return motion;
}

// Streams `motion` at period T through `sink` (move to start at v 50%).
StreamReport stream_probe(const std::vector<Joints6>& motion, double T, ProbeSink& sink) {
  StreamOptions so;
  so.period = T;
  Stream<ProbeSink> stream(sink, so);
  return stream.run([&](auto push) {
    for (const auto& m : motion) {
      if (!push(m)) return;
    }
  });
}

// The flange's largest distance from the planned joint polyline through the forward kinematics,
// over what the simulator executed (m).
double flange_deviation(const Loopback& lb, const std::vector<Joints6>& motion) {
  const auto arm = Arm<double>::from_rm65(rm65::rm65_b());
  const auto executed = robot::streamed_joints(lb.sim.executed());
  const auto forward = [&arm](const auto& j) { return arm.forward(j); };
  return tcp_path_deviation(forward, Pose3d(Pose3d::Identity()), motion, executed).max;
}

// The most the flange can leave the planned polyline at `corner` when one frame there is taken
// over before it is reached: high follow then heads from setpoint i straight to i + 2 (joint
// space) for i = corner − 2 … corner; each such chord, through the forward kinematics (100
// points), against the polyline (m): 0.337 mm here, the right angle's legs (1.04 mm of J1, 0.50
// mm of J5 a period) giving ab / (a + b). A bound argued from the geometry, not from the
// machine's timing: it holds whatever the load as long as at most one frame at the corner is
// overtaken — what a send the client makes late, or two frames sharing one stamp, do (the two
// mechanisms measured under ASan and TSan with both cores busy: docs/STREAMING.md); two in a row
// would cut 0.40–0.51 mm.
double corner_cut_bound(const std::vector<Joints6>& motion, std::size_t corner) {
  const auto arm = Arm<double>::from_rm65(rm65::rm65_b());
  std::vector<Eigen::Vector3d> poly;
  for (const auto& q : motion) poly.push_back(arm.forward(q).translation());
  double worst = 0;
  for (std::size_t i = corner - 2; i <= corner; ++i) {
    std::vector<Eigen::Vector3d> chord;
    for (int k = 0; k <= 100; ++k) {
      const Joints6 q = motion[i] + (double(k) / 100) * (motion[i + 2] - motion[i]);
      chord.push_back(arm.forward(q).translation());
    }
    worst = std::max(worst, path_deviation(poly, chord).max);
  }
  return worst;
}

}  // namespace

namespace {

// The send of the corner setpoint leaves 30 ms late (the thread held 40 ms); the stream slips and
// sends the next one a period after it. The controller must reach the late setpoint before
// heading on: spread over the whole 40 ms gap, it would still be short of the corner when the
// next one arrives, and the tool tip would cut the corner by 0.3 mm. `strict`: the bound of an
// idle machine without sanitizers (the stress test), else the geometric one (the unit test).
void late_send_at_corner(bool strict) {
  const double T = 0.01;
  const std::size_t n = 100, corner = 50;
  const auto motion = corner_motion(n, corner);
  for (const int gen : {2, 3}) {
    CAPTURE(gen);
    Loopback lb(gen);
    robot::StreamSinkOptions ko;
    ko.move_to_start_v = 50;
    ClientSink client_sink(lb.client, ko);
    ProbeSink sink{client_sink, corner, 40ms, {}};
    const auto r = stream_probe(motion, T, sink);
    INFO(r.message);
    REQUIRE(r.status == StreamStatus::ok);
    CHECK(r.sent == n);
    CHECK(r.acknowledged == n);
    CHECK(r.slips >= 1);
    // The hold: send `corner` returns ≥ 40 ms after send `corner` − 1 did. Its lateness is 30
    // ms when send `corner` − 1 left on time; when that one left more than half a period late
    // itself (a loaded machine), the deadlines were re-anchored after the hold and the lateness
    // is that one's (19 ms seen under load): either way more than half a period, the slip.
    REQUIRE(sink.sent_at.size() == n);
    CHECK(sink.sent_at[corner] - sink.sent_at[corner - 1] >= 0.040);
    CHECK(r.lateness.max > T / 2);
    if (strict) CHECK(r.lateness.max >= 0.025);
    std::this_thread::sleep_for(100ms);  // the last setpoint reached
    check_prefix(lb.received(), motion, n);
    // The flange against the planned polyline: on it but for the wire's 0.001° and the bend of
    // joint-space steps (≈ 0.4 µm measured). Strict (stress): a third of the cut above — room
    // for the simulator's own thread taking the corner frame up to 3 ms later than the next
    // one's period allows, which cuts that share; fails on a loaded VM or under a sanitizer now
    // and then. Otherwise (unit): the cut of one overtaken frame, corner_cut_bound() (0.337 mm),
    // which only a second anomaly at the same corner could exceed.
    const double bound = strict ? 0.1e-3 : corner_cut_bound(motion, corner);
    CHECK(bound <= 0.5e-3);  // the e2e tracking bound
    CHECK(flange_deviation(lb, motion) <= bound);
  }
}

}  // namespace

TEST_CASE("end to end: a send 30 ms late at a corner, the arm still passes every setpoint",
          "[streaming][threads][e2e][fault]") {
  late_send_at_corner(false);
}

// Hidden ('.') and tagged [timing] alone, so that no other tag selects it: ctest's
// stress.streaming_timing runs it (label stress only).
TEST_CASE("stress: a send 30 ms late at a corner, the corner within 0.1 mm", "[.timing]") {
  late_send_at_corner(true);
}

namespace {

// `strict`: the stress test's bounds (an idle machine, no sanitizer), else the unit test's.
void simulator_held_at_corner(bool strict) {
  // The same right angle, sent on time; the simulator's own thread sleeps after the frame two
  // before the corner (as when the host does not run its vCPU): 18 ms — the next frame is read
  // 8 ms after it arrived —, or 40 ms — the next four, the corner among them, are read at once
  // (the kernel coalesces them and stamps them with the newest's time). Handled at their read
  // time, the one frame would be taken 8 ms late, and the four would be chased at the speed cap,
  // cutting the corner by 0.21 mm (measured with read times). Handled from the kernel's receive
  // time (18 ms), spread back to when the socket was last seen empty (40 ms), the controller
  // moves as it would have on its own CPU: each mechanism alone fails one of the two holds.
  const double T = 0.01;
  const std::size_t n = 100, corner = 50;
  const auto motion = corner_motion(n, corner);
  for (const auto hold : {18ms, 40ms}) {
    for (const int gen : {2, 3}) {
      CAPTURE(hold.count(), gen);
      SimFaults f;
      f.hold_after_frame = corner - 1;  // frames are counted from 1: setpoint corner − 2
      f.hold_seconds = std::chrono::duration<double>(hold).count();
      Loopback lb(gen, f);
      robot::StreamSinkOptions ko;
      ko.move_to_start_v = 50;
      ClientSink client_sink(lb.client, ko);
      ProbeSink sink{client_sink, 0, 0ms, {}};
      const auto r = stream_probe(motion, T, sink);
      INFO(r.message);
      REQUIRE(r.status == StreamStatus::ok);
      CHECK(r.sent == n);
      CHECK(r.acknowledged == n);
      REQUIRE(sink.sent_at.size() == n);
      std::this_thread::sleep_for(100ms);  // the last setpoint reached
      check_prefix(lb.received(), motion, n);
      const auto counters = lb.sim.counters();
      CHECK(counters.pass_through == n);
      // Read ≥ 1 ms after arriving. Strict: the frame after the 18 ms hold (sent 10 ms after the
      // one before it) and three of the four the 40 ms hold coalesces; a client send held back
      // 7 ms there already misses the first. Unit: one frame of the 40 ms hold, which only a
      // client send held back ≥ 29 ms at the same moment could miss.
      if (strict) {
        CHECK(counters.late_reads >= (hold == 18ms ? 1 : 3));
      } else if (hold == 40ms) {
        CHECK(counters.late_reads >= 1);
      }
      // The frames' times in the command log across the hold: as far apart as the client sent
      // them (a period, unless the stream itself slipped), not bunched at the hold's end.
      std::vector<double> t_frames;
      for (const auto& c : lb.sim.commands()) {
        if (c.command == "movej_canfd") t_frames.push_back(c.t);
      }
      REQUIRE(t_frames.size() == n);
      double worst = 0, irregular = 0;
      std::ostringstream intervals, sim_intervals;
      for (std::size_t k = corner - 2; k < corner + 4; ++k) {
        const double sim = t_frames[k + 1] - t_frames[k];
        const double sent = sink.sent_at[k + 1] - sink.sent_at[k];
        worst = std::max(worst, std::abs(sim - sent));
        irregular = std::max(irregular, std::abs(sent - T));
        intervals << sent * 1e3 << " ";
        sim_intervals << sim * 1e3 << " ";
      }
      INFO("client send intervals around the corner (ms): " << intervals.str());
      INFO("the simulator's frame intervals (ms): " << sim_intervals.str());
      INFO("largest send interval off the period: " << irregular * 1e3 << " ms");
      // The flange: the 40 ms hold cuts 0.21 mm with read times; on time it is 0.45 µm from the
      // polyline. (Before the simulator's high follow was sampled at the frames' own times, a
      // frame 0.06 ms early against the tick that would have finished the step before it cut the
      // corner by the tick's share, 0.12–0.19 mm with sends regular.)
      if (strict) {
        // Stress (an idle machine, no sanitizer): the frame intervals as the client sent them to
        // 5 ms (read times are 30 ms off at the 40 ms hold, 8 ms at 18 ms; under TSan the client's
        // own send stamps jitter by up to 3.7 ms, under ASan with the other core busy two frames
        // now and then share one stamp, 4.0 ms), and the corner to 0.1 mm — which a send the
        // client itself makes late misses (3 ms under ASan, the corner cut 0.19 mm, as a
        // controller would).
        CHECK(worst <= 0.005);
        CHECK(flange_deviation(lb, motion) <= 0.1e-3);
      } else {
        // Unit: the cut of one overtaken frame (corner_cut_bound(): geometry, not timing, 0.337
        // mm), below the e2e tracking bound; the 0.21 mm of read times is within it, the stress
        // test tells them apart.
        const double bound = corner_cut_bound(motion, corner);
        CHECK(bound <= 0.5e-3);
        CHECK(flange_deviation(lb, motion) <= bound);
      }
    }
  }
}

}  // namespace

TEST_CASE(
    "end to end: the simulator's thread held at a corner, the arm still passes every "
    "setpoint",
    "[streaming][threads][e2e][fault]") {
  simulator_held_at_corner(false);
}

// Hidden ('.') and tagged [timing] alone, so that no other tag selects it: ctest's
// stress.streaming_timing runs it (label stress only).
TEST_CASE(
    "stress: the simulator's thread held at a corner, frames a period apart, the corner "
    "within 0.1 mm",
    "[.timing]") {
  simulator_held_at_corner(true);
}

TEST_CASE("path_deviation: distances to a planned polyline", "[streaming][tracking]") {
  // Planned: a square corner; executed: points 1 mm off the legs, and one cutting the corner.
  std::vector<Eigen::Vector3d> planned{{0, 0, 0}, {0.1, 0, 0}, {0.1, 0.1, 0}};
  std::vector<Eigen::Vector3d> executed{{0.02, 0.001, 0}, {0.099, 0.05, 0}, {0.095, 0.005, 0}};
  const auto d = path_deviation(planned, executed);
  CHECK(d.compared == 3);
  CHECK(d.max == Approx(0.005).epsilon(1e-12));
  CHECK(d.max_at == 2);
  CHECK(d.mean == Approx((0.001 + 0.001 + 0.005) / 3).epsilon(1e-12));
  CHECK_THROWS_AS(path_deviation<double>({}, executed), Error);
}

TEST_CASE("tcp_path_deviation: joints through the forward kinematics and the tool",
          "[streaming][tracking]") {
  // A Cartesian gantry (q = flange position and a yaw about z) and a tool 0.1 m along the
  // flange's x: the planned joints move the tool tip along x from 0.1 to 0.2 m at yaw 0; the
  // executed ones are 2 mm off in y, then the last one is turned by yaw 0.1 rad at the end: its
  // tip (0.1 + 0.1 cos 0.1, 0.1 sin 0.1) is beside the planned line by 0.1 sin 0.1 = 9.98 mm, a
  // tool error the flange alone (on the line) does not show.
  const auto forward = [](const Eigen::Vector4d& q) {
    Pose3d T = Pose3d::Identity();
    T.translation() = q.head<3>();
    T.linear() = Eigen::AngleAxisd(q(3), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    return T;
  };
  Pose3d tool = Pose3d::Identity();
  tool.translation() = Eigen::Vector3d(0.1, 0, 0);
  std::vector<Eigen::Vector4d> planned, executed;
  for (int k = 0; k <= 10; ++k) planned.emplace_back(0.01 * k, 0, 0, 0);
  for (int k = 0; k <= 10; ++k) executed.emplace_back(0.01 * k, 0.002, 0, 0);
  executed.emplace_back(0.1, 0, 0, 0.1);
  const auto d = tcp_path_deviation(forward, tool, planned, executed);
  CHECK(d.compared == executed.size());
  const double off = 0.1 * std::sin(0.1);
  CHECK(d.max == Approx(off).epsilon(1e-12));
  CHECK(d.max_at == executed.size() - 1);
  CHECK(d.mean == Approx((11 * 0.002 + off) / 12).epsilon(1e-12));
}
