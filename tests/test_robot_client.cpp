// Tests of scrubplan/robot/client.hpp against the in-process simulator (SimServer on an
// ephemeral 127.0.0.1 port): every command, generations 2 and 3, and every injected fault ending
// with a Status — never a hang (every wait has a timeout; no timing asserts).
#include <sys/socket.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "../src/robot/socket_util.hpp"
#include "scrubplan/arm/rm65.hpp"
#include "scrubplan/robot/client.hpp"
#include "scrubplan/robot/simulator.hpp"
#include "support/tolerance.hpp"

using namespace scrubplan;
using namespace scrubplan::robot;
using namespace std::chrono_literals;

namespace {

constexpr double kDeg = wire::kPi / 180.0;
const Joints kHome = (Joints() << 0, 20, 70, 0, 90, 0).finished() * kDeg;
const double kWireTol = 0.5 * wire::kJointUnit * (1 + 1e-9);

SimConfig sim_config(int generation, SimFaults faults = {}) {
  SimConfig c;
  c.generation = generation;
  c.arm = rm65_arm();
  c.initial_q = kHome;
  c.faults = faults;
  return c;
}

struct Rig {
  SimServer sim;
  Client client;
  Rig(int generation, SimFaults faults = {}, ClientOptions opt = {})
      : sim(sim_config(generation, faults)), client(with_gen(opt, generation)) {
    REQUIRE(sim.start("127.0.0.1", 0).ok());
    REQUIRE(client.connect(endpoint()).ok());
  }
  Endpoint endpoint() const { return Endpoint{"127.0.0.1", sim.port()}; }
  static ClientOptions with_gen(ClientOptions o, int g) {
    o.generation = g;
    return o;
  }
};

bool eventually(const std::function<bool()>& pred, std::chrono::milliseconds timeout = 5000ms) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return pred();
}

std::vector<Joints> ramp(std::size_t n, double step_rad) {
  std::vector<Joints> v;
  Joints q = kHome;
  for (std::size_t i = 0; i < n; ++i) {
    q[0] += step_rad;
    q[5] -= step_rad;
    v.push_back(q);
  }
  return v;
}

ClientOptions fast_timeouts() {
  ClientOptions o;
  o.reply_timeout = 300ms;
  o.send_timeout = 300ms;
  o.connect_timeout = 500ms;
  o.reconnect.max_attempts = 2;
  o.reconnect.first_delay = 10ms;
  return o;
}

}  // namespace

TEST_CASE("client: queries, planned moves, stops and tools", "[robot][client]") {
  Rig rig(3);
  Client& c = rig.client;
  const auto st = c.get_current_arm_state();
  REQUIRE(st.ok());
  CHECK_THAT(st->q, test::IsNear(kHome, kWireTol));
  CHECK(st->first_error() == 0);
  const auto jd = c.get_joint_degree();
  REQUIRE(jd.ok());
  CHECK_THAT(jd.value(), test::IsNear(kHome, kWireTol));

  Joints target = kHome;
  target[0] += 5 * kDeg;
  target[3] -= 5 * kDeg;
  REQUIRE(c.movej(target, 100).ok());
  const auto arrived = c.wait_trajectory(5000ms);
  REQUIRE(arrived.ok());
  CHECK(arrived->arrived);
  CHECK_THAT(rig.sim.joints(), test::IsNear(target, kWireTol));

  // movel of 2 cm along y; the arm ends there (FK of the simulator's joints).
  const Pose3d start = c.get_current_arm_state()->work_T_tool;
  Pose3d goal = start;
  goal.translation().y() += 0.02;
  REQUIRE(c.movel(goal, 50).ok());
  REQUIRE(c.wait_trajectory(5000ms)->arrived);
  const Pose3d reached = rm65::forward<double>(rm65::rm65_b<double>(), rig.sim.joints());
  CHECK((reached.translation() - goal.translation()).norm() < 2e-6);

  // Refusals carry the controller's code.
  Joints beyond = kHome;
  beyond[1] = 131 * kDeg;
  Status s = c.movej(beyond, 50);
  CHECK(s.code == StatusCode::controller);
  CHECK(s.controller_code == 0x1002);
  CHECK_THAT(s.text, Catch::Contains("joint limit"));
  s = c.movel(pose_from_xyz_rpy<double>(0.9, 0, 0.2, wire::kPi, 0, 0), 50);
  CHECK(s.code == StatusCode::controller);
  CHECK(s.controller_code == 0x1003);
  CHECK(c.clear_errors().ok());
  CHECK(c.get_current_arm_state()->first_error() == 0);

  // Stops, pause and continue on a long move.
  target = kHome;
  target[0] += 90 * kDeg;
  REQUIRE(c.movej(target, 10).ok());
  CHECK(c.pause().ok());
  CHECK(c.resume().ok());
  CHECK(c.slow_stop().ok());
  const auto ended = c.wait_trajectory(5000ms);
  REQUIRE(ended.ok());
  CHECK_FALSE(ended->arrived);
  REQUIRE(c.movej(target, 10).ok());
  CHECK(c.stop().ok());
  CHECK_FALSE(c.wait_trajectory(5000ms)->arrived);
  CHECK_FALSE(rig.sim.moving());

  // Tool frames.
  const Pose3d flange_T_tool = pose_from_xyz_rpy<double>(0, 0, 0.1, 0, 0, 0);
  CHECK(c.set_manual_tool_frame("brush", flange_T_tool, 0.4, Eigen::Vector3d(0, 0, 0.05)).ok());
  CHECK(c.change_tool_frame("brush").ok());
  const auto tf = c.get_current_tool_frame();
  REQUIRE(tf.ok());
  CHECK(tf->name == "brush");
  CHECK(tf->flange_T_tool.translation().z() == Approx(0.1).margin(1e-6));
  const Status missing = c.change_tool_frame("nope");
  CHECK(missing.controller_code == 0x100F);
  c.disconnect();
  CHECK(c.get_joint_degree().status().code == StatusCode::not_connected);
}

TEST_CASE("client: pass-through streaming with both generations", "[robot][client]") {
  for (const int gen : {2, 3}) {
    INFO("generation " << gen);
    Rig rig(gen);
    const auto setpoints = ramp(50, 0.1 * kDeg);
    const StreamReport rep = rig.client.stream_joints(setpoints, 10ms);
    CHECK(rep.status.ok());
    CHECK(rep.sent == setpoints.size());
    CHECK(rep.acked == (gen == 2 ? setpoints.size() : 0u));
    CHECK_FALSE(rep.stopped);
    // Sequence accounting: every setpoint received once, in order (3rd gen: the client does not
    // know when the last one arrives, so wait for the simulator to have it).
    REQUIRE(eventually([&] { return rig.sim.commands().size() == setpoints.size(); }));
    REQUIRE(eventually([&] { return !rig.sim.moving(); }));
    CHECK_THAT(rig.sim.joints(), test::IsNear(setpoints.back(), kWireTol));
    const auto cmds = rig.sim.commands();
    for (std::size_t i = 0; i < cmds.size(); ++i) {
      CHECK(cmds[i].command == "movej_canfd");
      CHECK(cmds[i].accepted);
      CHECK_THAT(cmds[i].target, test::IsNear(setpoints[i], kWireTol));
    }
    // movep_canfd too: a pose near the current one.
    const Pose3d here = rig.client.get_current_arm_state()->work_T_tool;
    Pose3d there = here;
    there.translation().z() += 0.005;
    CHECK(rig.client.movep_canfd(there).ok());
    CHECK(rig.client.wait_pass_through_acks(2000ms).ok());
  }
}

TEST_CASE("client: a generation mismatch ends with a status", "[robot][client]") {
  {
    Rig rig(3, {}, fast_timeouts());
    Client c2(Rig::with_gen(fast_timeouts(), 2));  // expects replies the controller never sends
    REQUIRE(c2.connect(rig.endpoint()).ok());      // replaces the first client
    REQUIRE(c2.movej_canfd(kHome).ok());
    const Status s = c2.wait_pass_through_acks(200ms);
    CHECK(s.code == StatusCode::timeout);
    CHECK_THAT(s.text, Catch::Contains("3rd generation"));
  }
  {
    Rig rig(2, {}, fast_timeouts());
    Client c3(Rig::with_gen(fast_timeouts(), 3));
    REQUIRE(c3.connect(rig.endpoint()).ok());
    for (const Joints& q : ramp(5, 0.1 * kDeg)) REQUIRE(c3.movej_canfd(q).ok());
    CHECK(c3.get_joint_degree().ok());  // the unexpected replies are dispatched, not errors
    CHECK(c3.pass_through().frames_acked == 5);
  }
}

TEST_CASE("client: link dropped mid-stream", "[robot][client][fault]") {
  SimFaults f;
  f.drop_after = 20;
  Rig rig(3, f, fast_timeouts());
  const StreamReport rep = rig.client.stream_joints(ramp(200, 0.05 * kDeg), 5ms);
  CHECK(rep.status.code == StatusCode::disconnected);
  CHECK(rep.sent >= 20);
  CHECK(rep.sent < 200);
  CHECK(rep.stopped);  // the slow stop went out on a fresh link
  // The simulator executed exactly the first 20 frames.
  const auto cmds = rig.sim.commands();
  REQUIRE(cmds.size() == 20);
  CHECK(cmds.back().seq == 20);
}

TEST_CASE("client: a stalled controller times out", "[robot][client][fault]") {
  SimFaults f;
  f.stall_after = 2;
  Rig rig(3, f, fast_timeouts());
  for (int i = 0; i < 2; ++i) {
    const auto ok = rig.client.get_joint_degree();
    INFO(ok.status().describe());
    CHECK(ok.ok());
  }
  const auto r = rig.client.get_current_arm_state();
  CHECK(r.status().code == StatusCode::timeout);
  CHECK_FALSE(rig.client.connected());  // a timeout closes the link
  CHECK(rig.client.movej_canfd(kHome).code == StatusCode::not_connected);
  // Reconnecting replaces the stalled link.
  REQUIRE(rig.client.reconnect().ok());
  CHECK(rig.client.get_joint_degree().ok());
}

TEST_CASE("client: slow acks", "[robot][client][fault]") {
  SimFaults f;
  f.ack_delay_seconds = 0.1;
  {
    Rig rig(3, f);  // reply timeout 1 s: slow but in time
    const auto r = rig.client.get_current_arm_state();
    CHECK(r.ok());
  }
  {
    ClientOptions o = fast_timeouts();
    o.reply_timeout = 30ms;
    Rig rig(3, f, o);
    CHECK(rig.client.get_current_arm_state().status().code == StatusCode::timeout);
  }
}

TEST_CASE("client: a state query without waiting", "[robot][client][fault]") {
  SimFaults f;
  f.ack_delay_seconds = 0.05;  // every reply leaves 50 ms late
  {
    Rig rig(3, f);
    REQUIRE(rig.client.send_arm_state_query().ok());
    CHECK(rig.client.arm_state_query_pending());
    CHECK_FALSE(rig.client.take_arm_state());                   // the reply cannot be there yet
    CHECK_THROWS_AS(rig.client.send_arm_state_query(), Error);  // one at a time
    std::optional<Result<ArmState>> st;
    REQUIRE(eventually([&] {
      REQUIRE(rig.client.poll().ok());
      st = rig.client.take_arm_state();
      return st.has_value();
    }));
    REQUIRE(st->ok());
    CHECK((st->value().q - kHome).cwiseAbs().maxCoeff() <=
          0.0005 * wire::kPi / 180.0 + 1e-12);  // 0.001° wire
    CHECK_FALSE(rig.client.arm_state_query_pending());
    CHECK_FALSE(rig.client.take_arm_state());  // nothing pending
    // A blocking request in between cancels a pending query (and gets its own reply).
    REQUIRE(rig.client.send_arm_state_query().ok());
    const auto j = rig.client.get_joint_degree();
    REQUIRE(j.ok());
    CHECK_FALSE(rig.client.arm_state_query_pending());
    CHECK((j.value() - kHome).cwiseAbs().maxCoeff() <= 0.0005 * wire::kPi / 180.0 + 1e-12);
  }
  {
    // No reply (the controller stalls after message 1): a timeout once reply_timeout has passed,
    // and the link closed, as a blocking query's timeout.
    SimFaults stall;
    stall.stall_after = 1;
    Rig rig(3, stall, fast_timeouts());
    REQUIRE(rig.client.get_joint_degree().ok());
    REQUIRE(rig.client.send_arm_state_query().ok());
    std::optional<Result<ArmState>> st;
    REQUIRE(eventually([&] {
      rig.client.poll();
      st = rig.client.take_arm_state();
      return st.has_value();
    }));
    CHECK(st->status().code == StatusCode::timeout);
    CHECK_FALSE(rig.client.connected());
    CHECK_FALSE(rig.client.arm_state_query_pending());
  }
}

TEST_CASE("client: a malformed reply is a protocol status", "[robot][client][fault]") {
  SimFaults f;
  f.malformed_reply_at = 2;
  Rig rig(3, f, fast_timeouts());
  CHECK(rig.client.get_joint_degree().ok());
  const auto r = rig.client.get_current_arm_state();
  CHECK(r.status().code == StatusCode::protocol);
  CHECK_THAT(r.status().text, Catch::Contains("truncated"));
  REQUIRE(rig.client.reconnect().ok());
  CHECK(rig.client.get_current_arm_state().ok());
}

TEST_CASE("client: a controller error code mid-stream", "[robot][client][fault]") {
  SimFaults f;
  f.error_at = 10;
  f.error_code = 0x1007;
  {  // 2nd gen: the reply to frame 10 carries the code; the stream stops there.
    Rig rig(2, f, fast_timeouts());
    const StreamReport rep = rig.client.stream_joints(ramp(100, 0.05 * kDeg), 10ms);
    CHECK(rep.status.code == StatusCode::controller);
    CHECK(rep.status.controller_code == 0x1007);
    CHECK(rep.sent >= 10);
    CHECK(rep.sent < 100);
    CHECK(rep.stopped);
    // Frames sent before the error reply was read are new motion commands that clear it.
    if (rep.sent == 10) CHECK(rig.sim.arm_error() == 0x1007);
  }
  {  // 3rd gen, planned move: the refusal's code comes from the arm state.
    Rig rig(3, f, fast_timeouts());
    for (int i = 0; i < 9; ++i) REQUIRE(rig.client.movej_canfd(kHome).ok());
    const Status s = rig.client.movej(kHome, 50);
    CHECK(s.code == StatusCode::controller);
    CHECK(s.controller_code == 0x1007);
    CHECK_THAT(s.text, Catch::Contains("joint overspeed"));
  }
}

TEST_CASE("client: replies split across TCP segments", "[robot][client][fault]") {
  SimFaults f;
  f.split_replies = 7;
  Rig rig(2, f);
  for (int i = 0; i < 3; ++i) {
    const auto r = rig.client.get_current_arm_state();
    REQUIRE(r.ok());
    CHECK_THAT(r->q, test::IsNear(kHome, kWireTol));
  }
  const StreamReport rep = rig.client.stream_joints(ramp(10, 0.05 * kDeg), 10ms);
  CHECK(rep.status.ok());
  CHECK(rep.acked == 10);
}

TEST_CASE("client: connect failures and the reconnect policy", "[robot][client][fault]") {
  std::uint16_t port = 0;
  {
    SimServer sim(sim_config(3));
    REQUIRE(sim.start("127.0.0.1", 0).ok());
    port = sim.port();
  }  // closed: nothing listens there now
  Client c(fast_timeouts());
  const Status s = c.connect(Endpoint{"127.0.0.1", port});
  CHECK(s.code == StatusCode::connect_failed);
  const Status r = c.reconnect();
  CHECK(r.code == StatusCode::connect_failed);
  CHECK_THAT(r.text, Catch::Contains("after 2 attempts"));
  CHECK(c.stop().code == StatusCode::connect_failed);  // the one reconnect for a stop fails too
  CHECK(c.get_joint_degree().status().code == StatusCode::not_connected);
  CHECK(c.connect(Endpoint{"", 8080}).code == StatusCode::connect_failed);
}

TEST_CASE("server: a hostile client cannot break it", "[robot][client][fault]") {
  Rig rig(3);
  std::string err;
  const auto addr = sock::resolve("127.0.0.1", rig.sim.port(), err);
  REQUIRE(addr);
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  REQUIRE(::connect(fd, reinterpret_cast<const sockaddr*>(&*addr), sizeof *addr) == 0);
  std::string junk = std::string(1, '\0') + "\x01\xff garbage\r\n" + std::string(100000, '{') +
                     "\r\n" + "{\"command\":\"" + std::string(50000, 'x') + "\"}\r\n" +
                     "{\"command\":\"movej\",\"joint\":[1e400]}\r\n{\"command\":";
  CHECK(::send(fd, junk.data(), junk.size(), MSG_NOSIGNAL) > 0);
  ::close(fd);  // mid-message
  REQUIRE(eventually([&] { return rig.sim.counters().framing_errors >= 3; }));
  // The simulator still serves a well-behaved client.
  REQUIRE(rig.client.reconnect().ok());
  CHECK(rig.client.get_current_arm_state().ok());
  CHECK_THAT(rig.sim.joints(), test::IsNear(kHome, 0.0));
}
