// Tests of scrubplan/plan/tracking.hpp's time-aligned figure (time_aligned_deviation,
// tcp_time_aligned_deviation) against constructed truth: a known motion delayed by a known lag
// (the lag found, the error the analytic error of that delay, the path distance ~0 beside it), the
// clock alignment on the first executed sample, the simulator's high follow (one period behind,
// in virtual time), and misuse. (path_deviation's own tests are in test_streaming.cpp.)
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/arm/rm65.hpp"
#include "scrubplan/plan/tracking.hpp"
#include "scrubplan/robot/protocol.hpp"
#include "scrubplan/robot/simulator.hpp"

using namespace scrubplan;
using Vec3 = Eigen::Vector3d;

namespace {

// A motion known in continuous time, sampled: the planned setpoints at k · T, the executed
// points at `clock + start + i · h` on the executed clock, each where the motion was `lag`
// earlier (holding at the ends).
struct Sampled {
  std::vector<Vec3> planned;
  std::vector<double> t;
  std::vector<Vec3> executed;
};

template <typename Motion>
Sampled sample(const Motion& at, double T, std::size_t n, double h, double clock, double start,
               double lag) {
  Sampled s;
  for (std::size_t k = 0; k < n; ++k) s.planned.push_back(at(double(k) * T));
  const double end = double(n - 1) * T + lag + 0.05;
  for (std::size_t i = 0; start + double(i) * h <= end; ++i) {
    const double t = start + double(i) * h;
    s.t.push_back(clock + t);
    s.executed.push_back(at(t - lag));
  }
  return s;
}

}  // namespace

TEST_CASE("time_aligned_deviation: a straight line run late is on the path but not on time",
          "[tracking]") {
  // 0.1 m/s along x for 1 s (setpoints at 10 ms), executed 13 ms late, sampled every 2 ms on a
  // clock 12.345 s ahead. Truth: the path distance is 0 (every point is on the x axis), the time
  // error v · L = 1.3 mm wherever both move (less while one holds at an end), the lag 13 ms.
  const double v = 0.1, T = 0.01, L = 0.013, c = 12.345;
  const std::size_t n = 101;
  const auto at = [&](double t) { return Vec3(v * std::clamp(t, 0.0, 1.0), 0.2, 0.3); };
  const auto s = sample(at, T, n, 0.002, c, 0.0, L);
  TimeAlignOptions o;
  o.clock_offset = c;
  const auto d = time_aligned_deviation(s.planned, T, s.t, s.executed, o);
  CHECK(d.compared == s.executed.size());
  CHECK(d.clock_offset == c);
  CHECK(d.lag == Approx(L).margin(1e-9));
  CHECK(d.max == Approx(v * L).margin(1e-12));
  CHECK(d.p99 == Approx(v * L).margin(1e-12));
  CHECK(d.mean < v * L);
  CHECK(d.mean > 0.9 * v * L);  // all but the ends' 13 ms of 1.06 s
  CHECK(d.max_lag_removed <= 1e-12);
  const auto p = path_deviation(s.planned, s.executed);
  CHECK(p.max <= 1e-15);
  // On time: no error, no lag.
  const auto on_time = sample(at, T, n, 0.002, c, 0.0, 0.0);
  const auto z = time_aligned_deviation(on_time.planned, T, on_time.t, on_time.executed, o);
  CHECK(z.max <= 1e-15);
  CHECK(std::abs(z.lag) <= 1e-9);
  // Early by the same 13 ms: the lag is negative, the error the same.
  const auto early = sample(at, T, n, 0.002, c, 0.0, -L);
  const auto e = time_aligned_deviation(early.planned, T, early.t, early.executed, o);
  CHECK(e.lag == Approx(-L).margin(1e-9));
  CHECK(e.max == Approx(v * L).margin(1e-12));
}

TEST_CASE("time_aligned_deviation: a circle run late, the chord of the delay", "[tracking]") {
  // R = 0.1 m at ω = 1 rad/s for 3 s, 20 ms late: executed(t) = planned(t − L), |P(t) − P(t − L)|
  // = 2 R sin(ω L / 2) = 2.000 mm while both move. The planned motion between setpoints is the
  // chord (10 ms: a sagitta R (1 − cos(ω T / 2)) = 1.25 µm), so the error is the analytic one to
  // that sagitta, the lag to a microsecond — and the path distance is the sagitta alone.
  const double R = 0.1, w = 1.0, T = 0.01, L = 0.02;
  const std::size_t n = 301;
  const auto at = [&](double t) {
    const double a = w * std::clamp(t, 0.0, 3.0);
    return Vec3(R * std::cos(a), R * std::sin(a), 0.5);
  };
  const auto s = sample(at, T, n, 0.002, 0.0, 0.0, L);
  TimeAlignOptions o;
  o.clock_offset = 0.0;
  const auto d = time_aligned_deviation(s.planned, T, s.t, s.executed, o);
  const double analytic = 2 * R * std::sin(w * L / 2);
  const double sagitta = R * (1 - std::cos(w * T / 2));
  INFO("max " << d.max << ", lag " << d.lag);
  CHECK(std::abs(d.max - analytic) <= sagitta + 1e-12);
  CHECK(std::abs(d.p99 - analytic) <= sagitta + 1e-12);
  CHECK(std::abs(d.lag - L) <= 1e-6);
  CHECK(d.max_lag_removed <= sagitta + 1e-12);
  CHECK(path_deviation(s.planned, s.executed).max <= sagitta + 1e-12);
}

TEST_CASE("time_aligned_deviation: the clock aligned on the first executed sample", "[tracking]") {
  // Without a given offset the first executed sample is taken as the first setpoint's instant.
  // The executed log begins 0.7 ms after the motion's start on its clock (the first tick after the
  // first setpoint arrived) and runs 13 ms late: the offset read is clock + 0.7 ms, so the lag
  // found is 13 − 0.7 = 12.3 ms, and the error that of 12.3 ms (documented: the lag reads short by
  // the first sample's delay, the transport before it is not seen).
  const double v = 0.1, T = 0.01, L = 0.013, c = 100.0, first = 0.0007;
  const auto at = [&](double t) { return Vec3(v * std::clamp(t, 0.0, 1.0), 0, 0); };
  const auto s = sample(at, T, 101, 0.002, c, first, L);
  const auto d = time_aligned_deviation(s.planned, T, s.t, s.executed);
  CHECK(d.clock_offset == Approx(c + first).margin(1e-12));
  CHECK(d.lag == Approx(L - first).margin(1e-9));
  CHECK(d.max == Approx(v * (L - first)).margin(1e-12));
}

TEST_CASE("time_aligned_deviation: holds, a plan that never moves, and misuse", "[tracking]") {
  std::vector<Vec3> still{Vec3(0, 0, 1), Vec3(0, 0, 1)};
  const std::vector<double> t{0.0, 0.002, 0.004};
  const std::vector<Vec3> off{Vec3(0.001, 0, 1), Vec3(0.002, 0, 1), Vec3(0, 0.003, 1)};
  const auto d = time_aligned_deviation(still, 0.01, t, off);
  CHECK(d.lag == 0.0);  // nothing to align
  CHECK(d.max == Approx(0.003).epsilon(1e-12));
  CHECK(d.max_at == 2);
  CHECK(d.mean == Approx(0.002).epsilon(1e-12));
  CHECK(d.p99 == Approx(0.003).epsilon(1e-12));
  const auto none = time_aligned_deviation(still, 0.01, {}, std::vector<Vec3>{});
  CHECK(none.compared == 0);
  CHECK(none.max == 0.0);
  // Misuse throws.
  CHECK_THROWS_AS(time_aligned_deviation(std::vector<Vec3>{}, 0.01, t, off), Error);
  CHECK_THROWS_AS(time_aligned_deviation(still, 0.0, t, off), Error);
  CHECK_THROWS_AS(time_aligned_deviation(still, std::nan(""), t, off), Error);
  CHECK_THROWS_AS(time_aligned_deviation(still, 0.01, {0.0, 0.002}, off), Error);
  CHECK_THROWS_AS(time_aligned_deviation(still, 0.01, {0.0, 0.004, 0.002}, off), Error);
  CHECK_THROWS_AS(time_aligned_deviation(still, 0.01, {0.0, 0.002, std::nan("")}, off), Error);
  TimeAlignOptions o;
  o.max_lag = -1;
  CHECK_THROWS_AS(time_aligned_deviation(still, 0.01, t, off, o), Error);
}

TEST_CASE("tcp_time_aligned_deviation: the simulator's high follow runs one period behind",
          "[tracking][robot]") {
  // The RM-65-B model in virtual time (no sockets): frames of a J1 ramp (0.2° and J5 −0.1° a
  // frame, 10 ms) from t0 = 10 ms; high follow reaches each setpoint a period after it came
  // (docs/PROTOCOL.md), so the executed TCP is the planned one a period late: the lag is T and
  // the error is the TCP's step of one period (truth: FK of consecutive setpoints), while the
  // path distance stays at the joint-space step's bend.
  using Joints = robot::Joints;
  const double kDeg = robot::wire::kPi / 180.0, T = 0.01, t0 = 0.01;
  robot::SimConfig cfg;
  cfg.generation = 3;
  cfg.arm = robot::rm65_arm();
  cfg.initial_q = (Joints() << 0, 20, 70, 0, 90, 0).finished() * kDeg;
  robot::SimCore core(cfg);
  std::vector<Joints> planned;
  Joints q = cfg.initial_q;
  for (int i = 0; i < 100; ++i) {
    if (i > 0) {  // the first setpoint is where the arm is (the move to start's end)
      q[0] += 0.2 * kDeg;
      q[4] -= 0.1 * kDeg;
    }
    planned.push_back(q);
    core.handle(robot::encode_movej_canfd(q, true), t0 + double(i) * T);
  }
  core.advance(t0 + 100 * T + 0.05);
  std::vector<double> t;
  std::vector<Joints> executed;
  for (const auto& e : core.executed()) {
    if (e.mode == "canfd") {
      t.push_back(e.t);
      executed.push_back(e.q);
    }
  }
  REQUIRE(executed.size() > 300);
  const auto arm = Arm<double>::from_rm65(rm65::rm65_b());
  const auto forward = [&arm](const auto& j) { return arm.forward(j); };
  const Pose3d tool = Pose3d::Identity();
  double step = 0;  // the TCP's largest step between setpoints
  for (std::size_t k = 1; k < planned.size(); ++k) {
    step = std::max(
        step, (forward(planned[k]).translation() - forward(planned[k - 1]).translation()).norm());
  }
  TimeAlignOptions o;
  o.clock_offset = t0;  // the first frame's time: planned t = 0
  const auto d = tcp_time_aligned_deviation(forward, tool, planned, T, t, executed, o);
  INFO("max " << d.max * 1e3 << " mm, p99 " << d.p99 * 1e3 << " mm, lag " << d.lag * 1e3
              << " ms, step " << step * 1e3 << " mm");
  CHECK(d.lag == Approx(T).margin(1e-5));
  CHECK(d.max == Approx(step).epsilon(1e-3));
  CHECK(d.max_lag_removed <= 0.01 * step);
  const auto p = tcp_path_deviation(forward, tool, planned, executed);
  CHECK(p.max <= 0.01 * step);
  // Aligned on the first pass-through tick instead: that tick is at most one simulator tick after
  // the first frame, and the lag found is short by as much.
  const auto a = tcp_time_aligned_deviation(forward, tool, planned, T, t, executed);
  CHECK(a.clock_offset >= t0);
  CHECK(a.clock_offset <= t0 + cfg.tick_s + 1e-9);
  CHECK(a.lag == Approx(T - (a.clock_offset - t0)).margin(1e-5));
}
