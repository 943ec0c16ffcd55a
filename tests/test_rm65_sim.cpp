// Tests of the simulator model (scrubplan/robot/simulator.hpp, SimCore in virtual time): joint
// limits and reach → the documented error codes, movej arrival time under the v% model against
// the analytic trapezoid, movel along the straight line, pass-through tracking, stops, tool
// frames, both current_arm_state forms, the CSV logs, hostile input. And SimServer with several
// clients: a monitor beside a streamer, the bound on clients, many connect/close cycles.
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../src/robot/socket_util.hpp"
#include "scrubplan/arm/rm65.hpp"
#include "scrubplan/robot/client.hpp"
#include "scrubplan/robot/protocol.hpp"
#include "scrubplan/robot/simulator.hpp"
#include "support/tolerance.hpp"

using namespace scrubplan;
using namespace scrubplan::robot;

namespace {

constexpr double kDeg = wire::kPi / 180.0;

Joints deg(double a, double b, double c, double d, double e, double f) {
  return (Joints() << a, b, c, d, e, f).finished() * kDeg;
}

// FACTS.md §1.4: q = (0, 20, 70, 0, 90, 0)° puts the flange at (−0.297557, 0, 0.337061), rpy (π, 0,
// 0).
const Joints kHome = deg(0, 20, 70, 0, 90, 0);

SimConfig config(int generation = 3) {
  SimConfig c;
  c.generation = generation;
  c.arm = rm65_arm();
  c.initial_q = kHome;
  return c;
}

template <typename T>
T decode_as(const std::string& text) {
  const Result<Message> r = decode_message(text);
  REQUIRE(r.ok());
  REQUIRE(std::holds_alternative<T>(r.value()));
  return std::get<T>(r.value());
}

ArmState state_of(SimCore& core, double t) {
  const auto replies = core.handle(encode_command("get_current_arm_state"), t);
  REQUIRE(replies.size() == 1);
  return decode_as<ArmState>(replies[0]);
}

// Runs the core tick by tick until a trajectory push; returns its time (or -1).
double run_until_push(SimCore& core, double t_from, double t_max, bool* arrived = nullptr) {
  const double dt = core.config().tick_s;
  for (double t = t_from; t <= t_max; t += dt) {
    for (const std::string& p : core.advance(t)) {
      const auto ts = decode_as<TrajectoryState>(p);
      if (arrived != nullptr) *arrived = ts.arrived;
      return core.now();
    }
  }
  return -1;
}

// A corner in joint space: J1 rises 0.2° a frame for `corner` frames, then J5 falls 0.2° a frame.
std::vector<Joints> corner_setpoints(int n, int corner) {
  std::vector<Joints> setpoints;
  Joints q = kHome;
  for (int i = 1; i <= n; ++i) {
    (i <= corner ? q[0] : q[4]) += (i <= corner ? 0.2 : -0.2) * kDeg;
    setpoints.push_back(q);
  }
  return setpoints;
}

// The largest distance (rad) of an executed tick from the joint-space polyline kHome →
// setpoints[0] → ….
double polyline_distance(const std::vector<ExecRecord>& log, const std::vector<Joints>& setpoints) {
  std::vector<Joints> poly{kHome};
  poly.insert(poly.end(), setpoints.begin(), setpoints.end());
  double worst = 0;
  for (const ExecRecord& r : log) {
    double d = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k + 1 < poly.size(); ++k) {
      const Joints ab = poly[k + 1] - poly[k];
      const double u = std::clamp((r.q - poly[k]).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      d = std::min(d, (r.q - poly[k] - u * ab).norm());
    }
    worst = std::max(worst, d);
  }
  return worst;
}

}  // namespace

TEST_CASE("sim: movej arrives in the time of the v% trapezoid", "[robot][sim]") {
  for (const int v : {10, 50, 100}) {
    SimCore core(config());
    const Joints target = deg(30, 40, 50, -60, 60, 90);
    const auto acks = core.handle(encode_movej(target, v), 0.0);
    REQUIRE(acks.size() == 1);
    CHECK(decode_as<Ack>(acks[0]).accepted);
    // Analytic model (docs/PROTOCOL.md): path speed v_s = min_i (v%·vmax_i / |Δq_i|), path
    // acceleration k·v_s; trapezoid on s ∈ [0, 1].
    const Joints vmax = rm65::rm65_b<double>().max_speed();
    const double pct = v / 100.0, k = core.config().accel_per_speed;
    double v_s = 1e300;
    for (int i = 0; i < 6; ++i) v_s = std::min(v_s, pct * vmax[i] / std::abs(target[i] - kHome[i]));
    const double a_s = k * v_s;
    const double T = v_s * v_s / a_s <= 1.0 ? 1.0 / v_s + v_s / a_s : 2.0 * std::sqrt(1.0 / a_s);
    bool arrived = false;
    const double t_push = run_until_push(core, 0.0, T + 1.0, &arrived);
    INFO("v = " << v << "%, T = " << T << " s, push at " << t_push);
    CHECK(arrived);
    CHECK(t_push >= T - 1e-9);
    CHECK(t_push <= T + core.config().tick_s + 1e-9);
    CHECK_THAT(core.joints(), test::IsNear(target, 1e-12));
    // No joint above v% of its speed; the limiting joint reaches it (cruise phase).
    const auto& log = core.executed();
    REQUIRE(log.size() > 10);
    double peak_ratio = 0;
    for (std::size_t i = 1; i < log.size(); ++i) {
      const double dt = log[i].t - log[i - 1].t;
      const Joints w = (log[i].q - log[i - 1].q).cwiseAbs() / dt;
      peak_ratio = std::max(peak_ratio, (w.array() / (pct * vmax.array())).maxCoeff());
    }
    CHECK(peak_ratio <= 1.0 + 1e-9);
    CHECK(peak_ratio >= 0.95);
  }
}

TEST_CASE("sim: joint limits and unreachable targets raise the documented codes", "[robot][sim]") {
  SimCore core(config(2));
  // J1 limit ±178°: 179° is out.
  auto r = core.handle(encode_movej(deg(179, 0, 0, 0, 0, 0), 50), 0.0);
  REQUIRE(r.size() == 1);
  CHECK_FALSE(decode_as<Ack>(r[0]).accepted);
  CHECK(state_of(core, 0.01).first_error() == 0x1002);
  CHECK_THAT(core.joints(), test::IsNear(kHome, 0.0));
  // Pass-through beyond J5's ±128°: not executed, the 2nd-gen reply carries 4098.
  r = core.handle(encode_movej_canfd(deg(0, 20, 70, 0, 129, 0), true), 0.02);
  REQUIRE(r.size() == 1);
  CHECK(decode_as<JointState>(r[0]).arm_err == 0x1002);
  core.advance(0.2);
  CHECK_THAT(core.joints(), test::IsNear(kHome, 0.0));
  // movel to a point 1 m away: beyond the 0.61 m reach.
  r = core.handle(encode_movel(pose_from_xyz_rpy<double>(1.0, 0, 0.3, wire::kPi, 0, 0), 50), 0.3);
  REQUIRE(r.size() == 1);
  CHECK_FALSE(decode_as<Ack>(r[0]).accepted);
  CHECK(state_of(core, 0.31).first_error() == 0x1003);
  // A valid motion command clears the error (FACTS.md §3.5).
  r = core.handle(encode_movej(deg(0, 25, 70, 0, 85, 0), 50), 0.4);
  CHECK(decode_as<Ack>(r[0]).accepted);
  CHECK(state_of(core, 0.41).first_error() == 0);
}

TEST_CASE("sim: movel follows the straight line and ends on the target", "[robot][sim]") {
  SimCore core(config());
  const Pose3d start = rm65::forward<double>(rm65::rm65_b<double>(), kHome);
  CHECK(start.translation().x() == Approx(-0.297557).margin(1e-6));  // FACTS.md §1.4
  Pose3d target = start;
  target.translation() += Eigen::Vector3d(0.05, 0.08, 0.04);
  const auto r = core.handle(encode_movel(target, 40), 0.0);
  REQUIRE(decode_as<Ack>(r[0]).accepted);
  bool arrived = false;
  const double L = (target.translation() - start.translation()).norm();
  REQUIRE(run_until_push(core, 0.0, 20.0, &arrived) > L / (0.4 * 0.25));  // slower than v·L
  CHECK(arrived);
  const Pose3d end = core.base_T_flange();
  // The target went through the wire (µm, mrad): the arm ends within those units of it.
  CHECK((end.translation() - target.translation()).norm() < 2e-6);
  CHECK(Eigen::AngleAxisd(end.linear().transpose() * target.linear()).angle() < 2e-3);
  // Every executed flange position lies on the segment (joint interpolation between IK samples
  // 0.5 mm apart: chord error far below 0.1 mm).
  const Eigen::Vector3d a = start.translation(), u = (target.translation() - a).normalized();
  double worst = 0;
  for (const ExecRecord& e : core.executed()) {
    const Eigen::Vector3d d = e.base_T_flange.translation() - a;
    worst = std::max(worst, (d - d.dot(u) * u).norm());
  }
  CHECK(worst < 1e-4);
}

TEST_CASE("sim: pass-through frames are tracked, and gen 3 sends no reply", "[robot][sim]") {
  for (const int gen : {2, 3}) {
    SimCore core(config(gen));
    const double period = 0.01;
    Joints q = kHome;
    double t = 0;
    std::size_t replies = 0;
    for (int i = 0; i < 100; ++i) {
      q[0] += 0.2 * kDeg;  // 20°/s on J1
      q[4] -= 0.1 * kDeg;
      replies += core.handle(encode_movej_canfd(q, true), t).size();
      t += period;
    }
    CHECK(replies == (gen == 2 ? 100u : 0u));
    // High follow: one period behind the latest setpoint.
    core.advance(t - 1e-9);
    CHECK((core.joints() - q).cwiseAbs().maxCoeff() <= 0.2 * kDeg + 1e-9);
    core.advance(t + 0.05);
    CHECK_THAT(core.joints(), test::IsNear(q, 1e-12));
    // The command log has every frame in order.
    REQUIRE(core.commands().size() == 100);
    CHECK(core.commands().back().command == "movej_canfd");
  }
}

TEST_CASE("sim: a late pass-through frame is reached, not cut across", "[robot][sim]") {
  // A corner in joint space: J1 rises 0.2° a frame, then J5 falls 0.2° a frame. The frame at the
  // corner comes on time, 5 ms or 30 ms late (a client's send held back); the client re-anchors,
  // so every later frame follows it by a period. High follow must still pass through every
  // setpoint and move only along the polyline between them; pacing the late setpoint over the
  // whole gap (up to 40 ms) would leave the arm short of it when the next frame arrives and cut
  // the corner.
  const double period = 0.01;
  const int n = 40, corner = 20;
  const std::vector<Joints> setpoints = corner_setpoints(n, corner);
  for (const double delay : {0.0, 0.005, 0.03}) {
    CAPTURE(delay);
    SimCore core(config(3));
    for (int i = 0; i < n; ++i) {
      const double t = (i + 1) * period + (i >= corner - 1 ? delay : 0.0);
      core.handle(encode_movej_canfd(setpoints[std::size_t(i)], true), t);
    }
    core.advance((n + 10) * period);
    // Every setpoint is reached exactly, in order.
    const std::vector<ExecRecord>& log = core.executed();
    std::size_t next = 0;
    for (const ExecRecord& r : log) {
      if (next < setpoints.size() && (r.q - setpoints[next]).cwiseAbs().maxCoeff() <= 1e-12) ++next;
    }
    CHECK(next == setpoints.size());
    // Every executed tick lies on the polyline kHome → setpoints[0] → … (joint space).
    CHECK(polyline_distance(log, setpoints) <= 1e-12);
  }
}

TEST_CASE("sim: a frame a little early takes over a step short by that little, not by a tick",
          "[robot][sim]") {
  // The same corner, every frame 0.1 ms after a 2 ms tick, but the corner's own frame 0.16 ms
  // early (send jitter): it comes 0.06 ms before the tick that would finish the step before it.
  // Sampled only at the ticks, high follow would still be a tick's fifth of that step short and
  // cut it across (0.14 of a step from the polyline); sampled at the frame's time it is 1.6 %
  // short. Truth: the joint-space polyline through the setpoints.
  const double period = 0.01;
  const int n = 40, corner = 20;
  const std::vector<Joints> setpoints = corner_setpoints(n, corner);
  SimCore core(config(3));
  for (int i = 0; i < n; ++i) {
    const double t = (i + 1) * period + 0.0001 - (i == corner ? 0.00016 : 0.0);
    core.handle(encode_movej_canfd(setpoints[std::size_t(i)], true), t);
  }
  core.advance((n + 10) * period);
  const double worst = polyline_distance(core.executed(), setpoints);
  const double step = 0.2 * kDeg;
  // 1.6 % of the step left, cut across the right angle: 0.016 · step / √2 from the polyline.
  CHECK(worst <= 0.02 * step);
  CHECK(worst >= 0.005 * step);  // the early frame did take over before the step was done
  // The arm still ends on the last setpoint.
  CHECK((core.executed().back().q - setpoints.back()).cwiseAbs().maxCoeff() <= 1e-12);
}

TEST_CASE("sim: pause holds, continue arrives, stop halts", "[robot][sim]") {
  const Joints target = deg(60, 20, 70, 0, 90, 0);
  {
    SimCore core(config());
    core.handle(encode_movej(target, 20), 0.0);
    core.advance(0.5);
    core.handle(encode_command("set_arm_pause"), 0.5);
    core.advance(2.0);
    const Joints held = core.joints();
    core.advance(3.0);
    CHECK_THAT(core.joints(), test::IsNear(held, 0.0));
    CHECK(std::abs(held[0] - kHome[0]) > 1 * kDeg);
    CHECK(core.handle(encode_command("set_arm_continue"), 3.0).size() == 1);
    bool arrived = false;
    CHECK(run_until_push(core, 3.0, 30.0, &arrived) > 0);
    CHECK(arrived);
    CHECK_THAT(core.joints(), test::IsNear(target, 1e-12));
  }
  {
    SimCore core(config());
    core.handle(encode_movej(target, 20), 0.0);
    core.advance(0.5);
    const auto r = core.handle(encode_command("set_arm_stop"), 0.5);
    REQUIRE(r.size() == 2);  // the push (trajectory_state false) and the ack
    CHECK_FALSE(decode_as<TrajectoryState>(r[0]).arrived);
    CHECK(decode_as<Ack>(r[1]).key == "arm_stop");
    const Joints frozen = core.joints();
    core.advance(2.0);
    CHECK_THAT(core.joints(), test::IsNear(frozen, 0.0));
  }
  {  // slow stop: decelerates along the path, then the trajectory is dropped
    SimCore core(config());
    core.handle(encode_movej(target, 20), 0.0);
    core.advance(1.0);
    core.handle(encode_command("set_arm_slow_stop"), 1.0);
    bool arrived = true;
    CHECK(run_until_push(core, 1.0, 10.0, &arrived) > 1.0);
    CHECK_FALSE(arrived);
    const Joints q = core.joints();
    CHECK(q[0] < target[0]);
    const double along = (q[0] - kHome[0]) / (target[0] - kHome[0]);  // still on the joint line
    CHECK_THAT(q, test::IsNear((kHome + along * (target - kHome)).eval(), 1e-12));
  }
}

TEST_CASE("sim: tool frames change the reported pose", "[robot][sim]") {
  SimCore core(config());
  const Pose3d flange_T_tool = pose_from_xyz_rpy<double>(0, 0, 0.1, 0, 0, 0);
  auto r = core.handle(
      encode_set_manual_tool_frame("brush", flange_T_tool, 0.5, Eigen::Vector3d(0, 0, 0.05)), 0.0);
  CHECK(decode_as<Ack>(r[0]).accepted);
  r = core.handle(encode_change_tool_frame("brush"), 0.0);
  CHECK(decode_as<Ack>(r[0]).accepted);
  r = core.handle(encode_change_tool_frame("nope"), 0.0);
  CHECK_FALSE(decode_as<Ack>(r[0]).accepted);
  const ArmState s = state_of(core, 0.0);
  const Pose3d expected = rm65::forward<double>(rm65::rm65_b<double>(), kHome) * flange_T_tool;
  CHECK((s.work_T_tool.translation() - expected.translation()).norm() < 1e-6);
  r = core.handle(encode_command("get_current_tool_frame"), 0.0);
  CHECK(decode_as<ToolFrame>(r[0]).name == "brush");
}

TEST_CASE("sim: current_arm_state in the selected form", "[robot][sim]") {
  for (const auto& [form, expected] :
       std::vector<std::pair<StateForm, ErrorForm>>{{StateForm::err_array, ErrorForm::err_array},
                                                    {StateForm::codes, ErrorForm::codes},
                                                    {StateForm::both, ErrorForm::both}}) {
    SimConfig c = config();
    c.state_form = form;
    SimCore core(c);
    const ArmState s = state_of(core, 0.0);
    CHECK(s.form == expected);
    CHECK_THAT(s.q, test::IsNear(kHome, 0.5 * wire::kJointUnit));
    // FACTS.md §1.4 JSON pose of this q: [-297557, 0, 337061, 3142, 0, 0].
    CHECK(s.work_xyzrpy_tool[0] == Approx(-0.297557).margin(1e-6));
    CHECK(s.work_xyzrpy_tool[2] == Approx(0.337061).margin(1e-6));
  }
}

TEST_CASE("sim: the CSV logs hold what was executed", "[robot][sim]") {
  SimConfig c = config();
  c.exec_log_path = SCRUBPLAN_TEST_TMPDIR "/sim_exec.csv";
  c.command_log_path = SCRUBPLAN_TEST_TMPDIR "/sim_commands.csv";
  const Joints target = deg(10, 30, 60, 10, 80, -10);
  {
    SimCore core(c);
    core.handle(encode_movej(target, 80), 0.0);
    REQUIRE(run_until_push(core, 0.0, 10.0) > 0);
    core.flush_logs();
  }
  std::ifstream in(c.exec_log_path);
  std::string line, last;
  std::getline(in, line);
  CHECK(line == "t,mode,q1,q2,q3,q4,q5,q6,x,y,z,roll,pitch,yaw");
  std::size_t rows = 0;
  double t_prev = -1;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::getline(ss, cell, ',');
    const double t = std::stod(cell);
    CHECK(t > t_prev);
    t_prev = t;
    last = line;
    ++rows;
  }
  CHECK(rows > 10);
  // The last row: the target joints and their FK (independently computed here).
  std::stringstream ss(last);
  std::vector<std::string> cells;
  for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
  REQUIRE(cells.size() == 14);
  Joints q;
  for (int i = 0; i < 6; ++i) q[i] = std::stod(cells[static_cast<std::size_t>(2 + i)]);
  CHECK_THAT(q, test::IsNear(target, 1e-8));
  const Pose3d T = rm65::forward<double>(rm65::rm65_b<double>(), target);
  for (int i = 0; i < 3; ++i) {
    CHECK(std::stod(cells[static_cast<std::size_t>(8 + i)]) ==
          Approx(T.translation()[i]).margin(1e-8));
  }
  std::ifstream cmds(c.command_log_path);
  std::getline(cmds, line);
  CHECK(line == "t,seq,command,accepted,error_code,q1,q2,q3,q4,q5,q6");
  std::getline(cmds, line);
  CHECK_THAT(line, Catch::StartsWith("0,0,movej,1,0,"));
}

TEST_CASE("sim: hostile messages never crash the core", "[robot][sim]") {
  SimCore core(config(2));
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> byte(0, 255);
  const std::vector<std::string> seeds = {
      encode_movej(deg(10, 20, 30, 0, 40, 0), 50),
      encode_movej_canfd(kHome, true),
      encode_movel(pose_from_xyz_rpy<double>(-0.3, 0, 0.3, 3.14, 0, 0), 30),
      R"({"command":"movej","joint":[1,2,3],"v":"fast"})",
      R"({"command":"movej_canfd","joint":[1e300,0,0,0,0,0]})",
      R"({"command":"set_manual_tool_frame","tool_name":"xxxxxxxxxxxxxxxx","tool_pose":[]})",
      R"({"command":"movep_canfd","pose_quat":[0,0,0,0,0,0,0],"follow":true})",
      R"({"command":42})",
      "[]",
      "null"};
  double t = 0;
  for (int n = 0; n < 3000; ++n) {
    std::string s = seeds[static_cast<std::size_t>(n) % seeds.size()];
    for (int k = 0; k < n % 4; ++k) {
      s[static_cast<std::size_t>(byte(rng)) % s.size()] = static_cast<char>(byte(rng));
    }
    for (const std::string& reply : core.handle(s, t)) CHECK(decode_message(reply).ok());
    t += 0.003;
    const Joints q = core.joints();
    const rm65::Model<double> m = rm65::rm65_b<double>();
    CHECK(m.within_limits(q, 1e-9));
  }
  CHECK(core.counters().malformed + core.counters().bad_arguments > 0);
}

// ---- SimServer with several clients (docs/PROTOCOL.md §3, "Several clients") ----------------

namespace {

using namespace std::chrono_literals;

const double kWireTol = 0.5 * wire::kJointUnit * (1 + 1e-9);

bool eventually(const std::function<bool()>& pred, std::chrono::milliseconds timeout = 10000ms) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(2ms);
  }
  return pred();
}

// A raw TCP connection to the server (-1 if it fails).
int raw_connect(std::uint16_t port) {
  std::string err;
  const auto addr = sock::resolve("127.0.0.1", port, err);
  if (!addr) return -1;
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd >= 0 && ::connect(fd, reinterpret_cast<const sockaddr*>(&*addr), sizeof *addr) != 0) {
    sock::close_fd(fd);
  }
  return fd;
}

// Ends and joins a thread whatever way the test leaves (a failed REQUIRE included).
struct StopAndJoin {
  std::atomic<bool>& done;
  std::thread& thread;
  ~StopAndJoin() {
    done = true;
    if (thread.joinable()) thread.join();
  }
};

ClientOptions gen_options(int generation) {
  ClientOptions o;
  o.generation = generation;
  return o;
}

}  // namespace

TEST_CASE("server: a monitor polling the state never ends the streamer's session",
          "[robot][sim][server]") {
  for (const int gen : {2, 3}) {
    INFO("generation " << gen);
    SimServer sim(config(gen));
    REQUIRE(sim.start("127.0.0.1", 0).ok());
    const Endpoint ep{"127.0.0.1", sim.port()};
    Client streamer(gen_options(gen));
    REQUIRE(streamer.connect(ep).ok());
    // The streamed ramp: J1 up and J6 down by the same 0.05° a frame, 100 frames 10 ms apart.
    std::vector<Joints> setpoints;
    Joints q = kHome;
    for (int i = 0; i < 100; ++i) {
      q[0] += 0.05 * kDeg;
      q[5] -= 0.05 * kDeg;
      setpoints.push_back(q);
    }
    // The monitor: get_current_arm_state every 20 ms on its own connection. Every state must be
    // a point of the ramp: J1 - home in [0, 5°], J6 mirroring it, the other joints at home.
    std::atomic<bool> done{false};
    int polls = 0, valid = 0;
    std::uint64_t monitor_acks = 0;
    std::thread monitor([&] {
      Client m(gen_options(gen));
      if (!m.connect(ep).ok()) return;
      while (!done.load()) {
        const Result<ArmState> st = m.get_current_arm_state();
        ++polls;
        if (st.ok()) {
          const Joints d = st->q - kHome;
          const bool on_ramp = d[0] >= -kWireTol && d[0] <= 5 * kDeg + kWireTol &&
                               std::abs(d[0] + d[5]) <= 2 * kWireTol &&
                               d.segment<4>(1).cwiseAbs().maxCoeff() <= kWireTol;
          valid += on_ramp && st->first_error() == 0 ? 1 : 0;
        }
        std::this_thread::sleep_for(20ms);
      }
      monitor_acks = m.pass_through().frames_acked;
    });
    StopAndJoin guard{done, monitor};
    REQUIRE(eventually([&] { return sim.clients() == 2; }));
    const StreamReport rep = streamer.stream_joints(setpoints, 10ms);
    CHECK(rep.status.ok());
    CHECK(rep.sent == setpoints.size());
    CHECK(rep.acked == (gen == 2 ? setpoints.size() : 0u));  // the frames' replies: to the streamer
    CHECK_FALSE(rep.stopped);
    // A planned move's push reaches the streamer, the motion session, while the monitor polls.
    REQUIRE(streamer.movej(kHome, 50).ok());
    const Result<TrajectoryState> arrived = streamer.wait_trajectory(10000ms);
    REQUIRE(arrived.ok());
    CHECK(arrived->arrived);
    done = true;
    monitor.join();
    CHECK(streamer.connected());
    CHECK(streamer.get_current_arm_state().ok());
    CHECK(polls >= 10);
    CHECK(valid == polls);
    CHECK(monitor_acks == 0);  // no pass-through reply went to the monitor
    const SimCounters c = sim.counters();
    CHECK(c.connections == 2);
    CHECK(c.refused == 0);
    // Every setpoint executed once, in order, then the movej.
    const auto cmds = sim.commands();
    REQUIRE(cmds.size() == setpoints.size() + 1);
    for (std::size_t i = 0; i < setpoints.size(); ++i) {
      CHECK(cmds[i].command == "movej_canfd");
      CHECK(cmds[i].accepted);
      CHECK_THAT(cmds[i].target, test::IsNear(setpoints[i], kWireTol));
    }
    CHECK(cmds.back().command == "movej");
    CHECK_THAT(sim.joints(), test::IsNear(kHome, kWireTol));
  }
}

TEST_CASE("server: at most max_clients at once, more closed at once and counted",
          "[robot][sim][server]") {
  SimServer sim(config());
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  const Endpoint ep{"127.0.0.1", sim.port()};
  const std::size_t bound = SimConfig{}.max_clients;
  REQUIRE(bound == 8);
  std::vector<Client> clients;
  for (std::size_t i = 0; i < bound; ++i) {
    clients.emplace_back(gen_options(3));
    REQUIRE(clients.back().connect(ep).ok());
    REQUIRE(clients.back().get_joint_degree().ok());
  }
  CHECK(sim.clients() == bound);
  // One more: the kernel completes the handshake, the server closes it at once (EOF, no reply).
  const int extra = raw_connect(sim.port());
  REQUIRE(extra >= 0);
  const std::string query = encode_command("get_joint_degree") + "\r\n";
  ::send(extra, query.data(), query.size(), MSG_NOSIGNAL);
  pollfd p{extra, POLLIN, 0};
  REQUIRE(::poll(&p, 1, 10000) == 1);
  char byte = 0;
  CHECK(::recv(extra, &byte, 1, 0) <= 0);
  ::close(extra);
  CHECK(sim.counters().refused == 1);
  CHECK(sim.counters().connections == bound);
  for (Client& c : clients) CHECK(c.get_joint_degree().ok());  // none was ended
  // A closed one frees its place.
  clients.front().disconnect();
  REQUIRE(eventually([&] { return sim.clients() == bound - 1; }));
  Client late(gen_options(3));
  REQUIRE(late.connect(ep).ok());
  CHECK(late.get_joint_degree().ok());
  CHECK(sim.counters().connections == bound + 1);
  CHECK(sim.counters().refused == 1);
  // The bound is a setting.
  SimConfig one = config();
  one.max_clients = 1;
  SimServer single(one);
  REQUIRE(single.start("127.0.0.1", 0).ok());
  Client first(gen_options(3));
  REQUIRE(first.connect({"127.0.0.1", single.port()}).ok());
  REQUIRE(first.get_joint_degree().ok());
  const int second = raw_connect(single.port());
  REQUIRE(second >= 0);
  REQUIRE(eventually([&] { return single.counters().refused == 1; }));
  ::close(second);
  CHECK(first.get_joint_degree().ok());
  SimConfig none = config();
  none.max_clients = 0;
  CHECK_THROWS_AS(SimServer{none}, Error);
}

TEST_CASE("server: many connect/close cycles are each served", "[robot][sim][server]") {
  SimServer sim(config());
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  constexpr std::uint64_t kCycles = 500;
  for (std::uint64_t i = 0; i < kCycles; ++i) {
    int fd = raw_connect(sim.port());
    REQUIRE(fd >= 0);
    sock::close_fd(fd);
  }
  // Each closed before the next connects: the server reaps it (EOF) before it would refuse one.
  REQUIRE(eventually([&] {
    const SimCounters c = sim.counters();
    return c.connections + c.refused >= kCycles;
  }));
  CHECK(sim.counters().connections == kCycles);
  CHECK(sim.counters().refused == 0);
  REQUIRE(eventually([&] { return sim.clients() == 0; }));
  Client c(gen_options(3));
  REQUIRE(c.connect({"127.0.0.1", sim.port()}).ok());
  CHECK(c.get_current_arm_state().ok());
  CHECK(sim.counters().connections == kCycles + 1);
}

TEST_CASE("server: a fault at a monitor's message acts on the motion session",
          "[robot][sim][server]") {
  for (const bool stall : {false, true}) {
    INFO((stall ? "stall_after 3" : "drop_after 3"));
    SimConfig cfg = config();
    (stall ? cfg.faults.stall_after : cfg.faults.drop_after) = 3;
    SimServer sim(cfg);
    REQUIRE(sim.start("127.0.0.1", 0).ok());
    const Endpoint ep{"127.0.0.1", sim.port()};
    ClientOptions o = gen_options(3);
    o.reply_timeout = 300ms;
    Client monitor(o), streamer(o);
    REQUIRE(monitor.connect(ep).ok());
    REQUIRE(streamer.connect(ep).ok());
    REQUIRE(monitor.get_joint_degree().ok());  // message 1: no motion session yet
    Joints q = kHome;
    q[0] += 0.1 * kDeg;
    REQUIRE(streamer.movej_canfd(q).ok());  // message 2: the streamer is the motion session
    REQUIRE(eventually([&] { return sim.commands().size() == 1; }));
    REQUIRE(monitor.get_joint_degree().ok());  // message 3: answered, then the fault
    // The monitor goes on being served; the streamer's session was dropped or stalled.
    CHECK(monitor.get_current_arm_state().ok());
    const Result<Joints> s = streamer.get_joint_degree();
    CHECK_FALSE(s.ok());
    CHECK(s.status().code == (stall ? StatusCode::timeout : StatusCode::disconnected));
    CHECK(monitor.get_joint_degree().ok());
    CHECK(sim.counters().connections == 2);
  }
}
