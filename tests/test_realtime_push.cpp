// The client's receiver of the UDP realtime push (realtime_push.hpp). Truth: RealMan's documented
// datagrams (udpConfig.md / the Gen-4 page, verbatim) and their units worked by hand; every cut
// and mutation of them; the simulator's executed log (sim.executed()) for what the push of
// rm65-sim carries during a movej, the finite differences of the received joints for their
// speeds; the simulator's fault counts; datagrams a test socket sends from 127.0.0.1 and
// 127.0.0.2 for the sender filter and the bounds.
#include "scrubplan/robot/realtime_push.hpp"

#include <arpa/inet.h>
#include <sys/socket.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "scrubplan/arm/rm65.hpp"
#include "scrubplan/math.hpp"
#include "scrubplan/robot/client.hpp"
#include "scrubplan/robot/protocol.hpp"
#include "scrubplan/robot/simulator.hpp"

using namespace scrubplan;
using namespace scrubplan::robot;
using namespace std::chrono_literals;

namespace {

using scrubplan::kPi;
constexpr double kDeg = kPi / 180.0;
const Joints kHome = (Joints() << 0, 20, 70, 0, 90, 0).finished() * kDeg;

// RealMan's documented datagrams (r22-formats §9.2), verbatim.
// 3rd gen, arm_err + sys_err [udpConfig.md]:
const std::string kCodesForm =
    R"({"arm_current_status":"idle","arm_err":0,"joint_status":{"joint_current":[43000,2085000,1020000,1000,257000,-57000],"joint_en_flag":[1,1,1,1,1,1],"joint_err_code":[0,0,0,0,0,0],"joint_position":[13434,-69764,2926,-4742,-45721,-223],"joint_temperature":[33000,35000,37000,36000,37000,39000],"joint_voltage":[22000,22000,22000,22000,22000,22000]},"six_force_sensor":{"force":[-13000,3799,-22393,-216,-408,481],"zero_force":[17476,10415,30827,5,2,2],"coordinate":1},"state":"realtime_arm_joint_state","sys_err":0,"waypoint":{"euler":[2935,2935,2935],"position":[578568,127709,345856],"quat":[-23405,824245,106348,555663]}})";
// The oldest form, without arm_current_status:
const std::string kOldestForm =
    R"({"arm_err":0,"joint_status":{"joint_current":[43000,2085000,1020000,1000,257000,-57000],"joint_en_flag":[1,1,1,1,1,1],"joint_err_code":[0,0,0,0,0,0],"joint_position":[13434,-69764,2926,-4742,-45721,-223],"joint_temperature":[33000,35000,37000,36000,37000,39000],"joint_voltage":[22000,22000,22000,22000,22000,22000]},"six_force_sensor":{"force":[-13000,3799,-22393,-216,-408, 481],"zero_force":[17476,10415,30827,5,2,2],"coordinate":1},"state":"realtime_arm_joint_state","sys_err":0,"waypoint":{"euler":[2935,2935,2935],"position":[578568,127709,345856],"quat":[-23405,824245,106348,555663]}})";
// The newest, err-array form with the rm_plus blocks (the Gen-4 page; its line breaks kept):
const std::string kErrArrayForm =
    R"({"rm_plus_state":{"angle":[0,0,0,0,0,0],"current":[0,0,0,0,0,0],"dof_err":[0,0,0,0,0,0],"dof_state":[0,0,0,0,0,0],"normal_force":[65535,65535,65535,65535,65535,65535,65535,65535,65535,65535,65535,65535,65535],"pos":[0,0,0,0,0,0],"speed":[0,0,0,0,0,0],"sys_state":0,"sys_err":0,"tangential_force":[65535,65535,65535,65535,65535,65535,65535,65535,65535,65535,65535,65535,65535],"tangential_force_dir":[65535,65535,65535,65535,65535,65535,65535,65535,65535,65535,65535,65535,65535],"tma":[4294967295,4294967295,4294967295],"tsa":[4294967295,4294967295,4294967295,4294967295,4294967295,4294967295,4294967295,4294967295]},
"rm_plus_base":{"angle_low":[0,0,0,0,0,0],"angle_up":[5500,7000,7000,7000,7000,9000],"bee":0,"bv":1286,"check":0,"dof":6,"force":false,"force_low":[0,0,0,0,0,0],"force_up":[0,0,0,0,0,0],"hand":1,"hv":256,"id":1,"manu":"QN","pos_low":[0,0,0,0,0,0],"pos_up":[100,100,100,100,100,100],"speed_low":[0,0,0,0,0,0],"speed_up":[100,100,100,100,100,100],"sv":772,"touch":true,"touch_num":0,"touch_sw":0,"type":2},"aloha_state":{"io1_state":0,"io2_state":0},"arm_current_status":"idle","err":[0],"joint_status":{"joint_current":[43000,2085000,1020000,1000,257000,-57000],"joint_en_flag":[1,1,1,1,1,1],"joint_err_code":[0,0,0,0,0,0],"joint_position":[13434,-69764,2926,-4742,-45721,-223],"joint_temperature":[33000,35000,37000,36000,37000,39000],"joint_voltage":[22000,22000,22000,22000,22000,22000]},"six_force_sensor":{"force":[-13000,3799,-22393,-216,-408,481],"zero_force":[17476,10415,30827,5,2,2],"coordinate":1},"state":"realtime_arm_joint_state","waypoint":{"euler":[2935,2935,2935],"position":[578568,127709,345856],"quat":[-23405,824245,106348,555663]}})";

const std::vector<std::string>& documented() {
  static const std::vector<std::string> all{kCodesForm, kOldestForm, kErrArrayForm};
  return all;
}

// `text` with the first occurrence of `from` replaced by `to` (which must exist).
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  return text.replace(at, from.size(), to);
}

// The documented example's values, worked by hand: 0.001° → rad, µm → m, 0.001 rad Euler
// (R = Rz(yaw)·Ry(pitch)·Rx(roll)).
void check_documented_values(const RealtimeState& s) {
  const double wire_q[6] = {13434, -69764, 2926, -4742, -45721, -223};
  for (int i = 0; i < 6; ++i) {
    CHECK(s.q[i] == wire_q[i] * (kPi / 180.0 / 1000.0));  // the wire int × 0.001°, exactly
    CHECK(s.q[i] / kDeg == Approx(wire_q[i] / 1000.0).epsilon(1e-14));  // 13.434°, …
  }
  CHECK(s.work_T_tool.translation().x() == Approx(0.578568).epsilon(1e-15));
  CHECK(s.work_T_tool.translation().y() == Approx(0.127709).epsilon(1e-15));
  CHECK(s.work_T_tool.translation().z() == Approx(0.345856).epsilon(1e-15));
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(2.935, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(2.935, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(2.935, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  CHECK((s.work_T_tool.linear() - R).norm() < 1e-12);
  CHECK_FALSE(s.qd.has_value());  // no documented example carries joint_speed
}

// ---- sockets for the tests ----

// A UDP socket bound to `ip` (port ephemeral) that sends to 127.0.0.1:`port`.
struct Sender {
  int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in to{};
  Sender(const char* ip, std::uint16_t port) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    REQUIRE(::inet_pton(AF_INET, ip, &a.sin_addr) == 1);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    to.sin_family = AF_INET;
    to.sin_port = htons(port);
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  }
  ~Sender() { ::close(fd); }
  void send(const std::string& d) {
    REQUIRE(::sendto(fd, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof to) ==
            ssize_t(d.size()));
  }
};

RealtimeReceiver open_receiver(const std::string& controller = "127.0.0.1") {
  auto r = RealtimeReceiver::open("127.0.0.1", 0, controller);
  REQUIRE(r.ok());
  RealtimeReceiver rx = std::move(r).value();
  REQUIRE(rx.port() != 0);
  return rx;
}

// Polls until `done` holds or `limit` passes (a bound for a broken build, not a speed claim).
void poll_until(RealtimeReceiver& rx, const std::function<bool()>& done,
                std::chrono::milliseconds limit = 3000ms) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (!done() && std::chrono::steady_clock::now() < end) rx.poll(5ms);
}

SimConfig sim_config(std::uint16_t push_port) {
  SimConfig c;
  c.arm = rm65_arm();
  c.initial_q = kHome;
  c.realtime_push.port = push_port;
  return c;
}

double since(std::chrono::steady_clock::time_point t, std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(t - t0).count();
}

}  // namespace

// ---- 1. the documented datagrams ----

TEST_CASE("realtime push: RealMan's documented datagrams decode into SI", "[robot][udp]") {
  for (std::size_t k = 0; k < documented().size(); ++k) {
    INFO("documented example " << k);
    for (const std::string& tail : {std::string(), std::string("\r\n")}) {
      const auto r = decode_realtime_datagram(documented()[k] + tail);
      REQUIRE(r.ok());
      check_documented_values(*r);
      CHECK(r->errors.empty());  // arm_err 0, sys_err 0 / err [0], joint_err_code all 0
      CHECK(r->first_error() == 0);
      CHECK(r->status == (k == 1 ? "" : "idle"));  // the oldest form has no arm_current_status
    }
  }
}

TEST_CASE("realtime push: error codes of every form, joint_speed in 0.01 RPM", "[robot][udp]") {
  // arm_err 0x1002 (4098), sys_err 0x5003 (20483), joint 3's err code 1: listed in that order.
  std::string codes = replaced(kCodesForm, R"("arm_err":0)", R"("arm_err":4098)");
  codes = replaced(codes, R"("sys_err":0)", R"("sys_err":20483)");
  codes = replaced(codes, R"("joint_err_code":[0,0,0,0,0,0])", R"("joint_err_code":[0,0,1,0,0,0])");
  auto r = decode_realtime_datagram(codes);
  REQUIRE(r.ok());
  CHECK(r->errors == std::vector<int>{4098, 20483, 1});
  CHECK(r->first_error() == 4098);
  // err[] of the newest form; both forms at once (rm65-sim's default) name a code once.
  r = decode_realtime_datagram(replaced(kErrArrayForm, R"("err":[0])", R"("err":[4099,0,4098])"));
  REQUIRE(r.ok());
  CHECK(r->errors == std::vector<int>{4099, 4098});
  r = decode_realtime_datagram(
      replaced(kCodesForm, R"("arm_err":0)", R"("err":[4098],"arm_err":4098)"));
  REQUIRE(r.ok());
  CHECK(r->errors == std::vector<int>{4098});
  // The English Gen-4 page's scalar "err":0, and a non-zero scalar.
  CHECK(decode_realtime_datagram(replaced(kErrArrayForm, R"("err":[0])", R"("err":0)")).ok());
  r = decode_realtime_datagram(replaced(kErrArrayForm, R"("err":[0])", R"("err":4103)"));
  REQUIRE(r.ok());
  CHECK(r->errors == std::vector<int>{4103});
  // joint_speed: 0.01 RPM = 2π/6000 rad/s per unit (udpConfig.md, rm_joint_status_t).
  r = decode_realtime_datagram(
      replaced(kCodesForm, R"("joint_status":{)",
               R"("joint_status":{"joint_speed":[6000,-3000,1,0,-1,123456],)"));
  REQUIRE(r.ok());
  REQUIRE(r->qd.has_value());
  const double wire_qd[6] = {6000, -3000, 1, 0, -1, 123456};
  for (int i = 0; i < 6; ++i) {
    CHECK((*r->qd)[i] == Approx(wire_qd[i] * 0.01 * 2 * kPi / 60).epsilon(1e-14));
  }
  CHECK((*r->qd)[0] == Approx(2 * kPi).epsilon(1e-14));  // 60 RPM = one turn per second
}

TEST_CASE("realtime push: rm65-sim's datagram in each error form, with its arm error",
          "[robot][udp]") {
  for (const StateForm form : {StateForm::codes, StateForm::err_array, StateForm::both}) {
    SimConfig c = sim_config(9);
    c.state_form = form;
    SimCore core(c);
    auto r = decode_realtime_datagram(core.realtime_datagram() + "\r\n");
    REQUIRE(r.ok());
    CHECK((r->q - kHome).cwiseAbs().maxCoeff() <= 0.5 * wire::kJointUnit + 1e-15);
    REQUIRE(r->qd.has_value());
    CHECK(r->qd->isZero());
    CHECK(r->status == "idle");
    CHECK(r->errors.empty());
    // FK of the home joints (the work and tool frames are the base and the flange): within
    // half a wire unit, 0.5 µm per axis and 0.5 mrad per Euler angle (≤ 1.5 mrad in rotation).
    const Pose3d T = rm65_arm()->forward(kHome);
    CHECK((r->work_T_tool.translation() - T.translation()).cwiseAbs().maxCoeff() <= 0.5e-6 + 1e-12);
    CHECK(Eigen::AngleAxisd(r->work_T_tool.linear().transpose() * T.linear()).angle() <= 1.5e-3);
    // A target beyond joint 1's limit (±178°): refused with 0x1002, and the push says so.
    Joints beyond = kHome;
    beyond[0] = 200 * kDeg;
    std::string m = encode_movej(beyond, 50);
    m.resize(m.size() - 2);
    core.handle(m, 0.01);
    REQUIRE(core.arm_error() == 0x1002);
    r = decode_realtime_datagram(core.realtime_datagram());
    REQUIRE(r.ok());
    CHECK(r->errors == std::vector<int>{0x1002});
  }
}

// ---- 2. hostile and malformed datagrams ----

TEST_CASE("realtime push: every cut of a datagram is refused but the whole one", "[robot][udp]") {
  for (const std::string& doc : documented()) {
    const std::string full = doc + "\r\n";
    for (std::size_t n = 0; n <= full.size(); ++n) {
      INFO("cut at " << n << " of " << full.size());
      const auto r = decode_realtime_datagram(std::string_view(full).substr(0, n));
      CHECK(r.ok() == (n == doc.size() || n == full.size()));
      if (!r.ok()) {
        CHECK(r.status().code == StatusCode::protocol);
        CHECK_FALSE(r.status().text.empty());
      }
    }
  }
}

TEST_CASE("realtime push: malformed datagrams are protocol errors naming the field",
          "[robot][udp]") {
  struct Case {
    std::string from, to, names;
  };
  const std::string jp = R"("joint_position":[13434,-69764,2926,-4742,-45721,-223])";
  const std::vector<Case> cases{
      {R"("state":"realtime_arm_joint_state")", R"("state":"current_arm_state")", "state"},
      {R"("state":"realtime_arm_joint_state")", R"("state":5)", "state"},
      {R"("state":"realtime_arm_joint_state")", R"("stat":"realtime_arm_joint_state")", "state"},
      {R"("joint_status":{)", R"("joint_status":[],"x":{)", "joint_status"},
      {jp, R"("joint_position":[13434,-69764,2926,-4742,-45721])", "joint_position"},
      {jp, R"("joint_position":[13434,-69764,2926,-4742,-45721,-223,0])", "joint_position"},
      {jp, R"("joint_position":[13434,-69764,2926.5,-4742,-45721,-223])", "joint_position[2]"},
      {jp, R"("joint_position":[13434,-69764,"2926",-4742,-45721,-223])", "joint_position[2]"},
      {jp, R"("joint_position":[13434,-69764,2147483648,-4742,-45721,-223])", "joint_position[2]"},
      {jp, R"("joint_position":[13434,-69764,-2147483648,-4742,-45721,-223])", "joint_position[2]"},
      {jp, R"("joint_position":[13434,-69764,99999999999999999999,-4742,-45721,-223])",
       "joint_position[2]"},
      {jp, R"("joint_position":[13434,-69764,1e300,-4742,-45721,-223])", "joint_position[2]"},
      {jp, R"("joint_position":[13434,-69764,null,-4742,-45721,-223])", "joint_position[2]"},
      {jp, R"("joint_position":[[1],[2],[3],[4],[5],[6]])", "joint_position[0]"},
      {jp, R"("joint_position":{"0":1})", "joint_position"},
      {jp, R"("joint_pos":[13434,-69764,2926,-4742,-45721,-223])", "joint_position"},
      {R"("joint_status":{)", R"("joint_status":{"joint_speed":[1,2,3],)", "joint_speed"},
      {R"("joint_status":{)", R"("joint_status":{"joint_speed":"fast",)", "joint_speed"},
      {R"("joint_err_code":[0,0,0,0,0,0])", R"("joint_err_code":[0,0])", "joint_err_code"},
      {R"("joint_err_code":[0,0,0,0,0,0])", R"("joint_err_code":[0,0,0,-1,0,0])",
       "joint_err_code[3]"},
      {R"("waypoint":{)", R"("waypoint":7,"w":{)", "waypoint"},
      {R"("position":[578568,127709,345856])", R"("position":[578568,127709])", "position"},
      {R"("position":[578568,127709,345856])", R"("pos":[578568,127709,345856])", "position"},
      {R"("euler":[2935,2935,2935])", R"("euler":[2935,2935,true])", "euler[2]"},
      {R"("quat":[-23405,824245,106348,555663])", R"("quat":[-23405,824245,106348])", "quat"},
      {R"("arm_err":0)", R"("arm_err":1.5)", "arm_err"},
      {R"("arm_err":0)", R"("arm_err":-4098)", "arm_err"},
      {R"("sys_err":0)", R"("sys_err":"0")", "sys_err"},
      {R"("arm_err":0)", R"("err":"none")", "err"},
      {R"("arm_err":0)", R"("err":[0,-1])", "err[]"},
      {R"("arm_err":0)", R"("err":[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0])", "err"},
      {R"("arm_current_status":"idle")", R"("arm_current_status":0)", "arm_current_status"},
      {R"("arm_current_status":"idle")", R"("arm_current_status":")" + std::string(65, 'x') + "\"",
       "arm_current_status"},
  };
  for (const Case& c : cases) {
    const std::string bad = replaced(kCodesForm, c.from, c.to);
    INFO(bad);
    const auto r = decode_realtime_datagram(bad + "\r\n");
    REQUIRE_FALSE(r.ok());
    CHECK(r.status().code == StatusCode::protocol);
    CHECK(r.status().text.find(c.names) != std::string::npos);
  }
  // No error field at all (neither err nor arm_err/sys_err) does not read as "no error".
  std::string silent = replaced(kCodesForm, R"("arm_err":0,)", "");
  silent = replaced(silent, R"(,"sys_err":0)", "");
  const auto r = decode_realtime_datagram(silent);
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().text.find("err") != std::string::npos);
}

TEST_CASE("realtime push: garbage, nesting, framing and mutations never crash", "[robot][udp]") {
  const std::vector<std::string> garbage{
      "",
      "\r\n",
      "\r",
      "null",
      "[]",
      "42",
      "\"realtime_arm_joint_state\"",
      "{}",
      "{\"state\":\"realtime_arm_joint_state\"}",
      std::string("\x00\xff\xfe{", 4),
      "hello\r\n",
      std::string(100000, '{'),
      std::string(5000, '[') + std::string(5000, ']'),
      kCodesForm + "x",
      kCodesForm + " ",
      kCodesForm + "\n",
      kCodesForm + "\r\n\r\n",
      kCodesForm + kCodesForm,
      kCodesForm.substr(0, kCodesForm.size() - 1) + ",}",
      replaced(
          kCodesForm, R"("six_force_sensor":{)",
          R"("deep":)" + std::string(40, '[') + std::string(40, ']') + R"(,"six_force_sensor":{)"),
  };
  for (std::size_t i = 0; i < garbage.size(); ++i) {
    INFO("garbage " << i);
    const auto r = decode_realtime_datagram(garbage[i]);
    CHECK_FALSE(r.ok());
    if (!r.ok()) CHECK(r.status().code == StatusCode::protocol);
  }
  // Nesting within the bound in an ignored key is fine (the rm_plus blocks are ignored too).
  CHECK(decode_realtime_datagram(replaced(kCodesForm, R"("six_force_sensor":{)",
                                          R"("deep":)" + std::string(20, '[') +
                                              std::string(20, ']') + R"(,"six_force_sensor":{)"))
            .ok());
  // 5000 random byte mutations of the documented datagram: each a value, never an exception; an
  // accepted one has finite joints and a rotation.
  std::mt19937 rng(22);
  std::size_t accepted = 0;
  for (int k = 0; k < 5000; ++k) {
    std::string m = kErrArrayForm;
    const int flips = 1 + int(rng() % 4);
    for (int f = 0; f < flips; ++f) m[rng() % m.size()] = static_cast<char>(rng() % 256);
    Result<RealtimeState> r = Status::failure(StatusCode::protocol, "unset");
    REQUIRE_NOTHROW(r = decode_realtime_datagram(m));
    if (r.ok()) {
      ++accepted;
      CHECK(r->q.allFinite());
      CHECK((r->work_T_tool.linear().transpose() * r->work_T_tool.linear() -
             Eigen::Matrix3d::Identity())
                .norm() < 1e-9);
    } else {
      CHECK(r.status().code == StatusCode::protocol);
    }
  }
  CHECK(accepted > 0);  // flips inside ignored values (rm_plus_*) keep the datagram valid
  CHECK(accepted < 5000);
}

// ---- 3. against the simulator ----

TEST_CASE("realtime push: rm65-sim's push during a movej is its executed motion",
          "[robot][udp][sim][threads]") {
  RealtimeReceiver rx = open_receiver();
  SimConfig c = sim_config(rx.port());
  SimServer sim(c);
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  // No client, no push: the simulator pushes only while one is connected.
  CHECK(rx.poll(50ms) == 0);
  Client client;
  REQUIRE(client.connect({"127.0.0.1", sim.port()}).ok());
  REQUIRE(rx.poll(2000ms) > 0);
  REQUIRE(rx.latest().has_value());
  CHECK((rx.latest()->q - kHome).cwiseAbs().maxCoeff() <= 0.5 * wire::kJointUnit + 1e-12);
  CHECK(rx.latest()->status == "idle");
  rx.clear_log();

  const Joints target = kHome + (Joints() << 20, -15, 10, 25, -20, 30).finished() * kDeg;
  REQUIRE(client.movej(target, 50).ok());
  bool arrived = false;
  const auto limit = std::chrono::steady_clock::now() + 10s;
  while (!arrived && std::chrono::steady_clock::now() < limit) {
    rx.poll(5ms);
    const auto t = client.wait_trajectory(1ms);
    arrived = t.ok() && t->arrived;
  }
  REQUIRE(arrived);
  const auto rest = std::chrono::steady_clock::now() + 60ms;  // a few idle datagrams after it
  while (std::chrono::steady_clock::now() < rest) rx.poll(5ms);
  const std::vector<ExecRecord> exec = sim.executed();
  const auto t0 = sim.start_time();
  sim.stop();

  const std::vector<RealtimeState>& got = rx.log();
  CHECK(rx.counters().malformed == 0);
  CHECK(rx.counters().foreign == 0);
  CHECK(rx.counters().oversize == 0);
  // The move takes ≥ 0.3 s of the simulator's clock (joint 6 turns 30° at 50 % of 225°/s, plus
  // the ramps), 60 cycles of 5 ms: asking for 10 datagrams while it moves only asks the
  // simulator's thread to run once in 30 ms.
  std::size_t moving = 0;
  for (const auto& s : got) moving += s.status == "move_J" ? 1 : 0;
  CHECK(moving >= 10);
  REQUIRE(got.size() >= 2);
  CHECK(got.back().status == "idle");
  CHECK((got.back().q - target).cwiseAbs().maxCoeff() <= 0.5 * wire::kJointUnit + 1e-12);

  // Each datagram carries the joints of one executed tick, rounded to 0.001°: it must equal, to
  // half a wire unit (8.7 µrad), a record of the executed log (the log keeps every tick whose
  // joints changed, so an unchanged tick equals the record before it; the initial joints stand
  // before the first record), at a tick no later than its receive time — the tick precedes the
  // send, which precedes the kernel's receive stamp; 1 ms covers mapping that CLOCK_REALTIME
  // stamp onto steady_clock (two clock reads microseconds apart). Datagrams arrive in order, so
  // the matches never go back: the first match at or after the previous one is taken.
  struct Truth {
    double t;
    Joints q;
  };
  std::vector<Truth> truth{{-1e9, kHome}};
  for (const auto& e : exec) truth.push_back({e.t, e.q});
  const double half_unit = 0.5 * wire::kJointUnit + 1e-12;
  const double stamp_tol = 1e-3;
  const auto matches = [&](const RealtimeState& s, std::size_t j) {
    return truth[j].t <= since(s.received, t0) + stamp_tol &&
           (s.q - truth[j].q).cwiseAbs().maxCoeff() <= half_unit;
  };
  std::vector<std::size_t> match(got.size());
  std::vector<bool> unique(got.size());
  std::size_t j = 0;
  double worst_lag = 0;
  for (std::size_t k = 0; k < got.size(); ++k) {
    INFO("datagram " << k << " received at " << since(got[k].received, t0) << " s");
    while (j < truth.size() && !matches(got[k], j)) ++j;
    REQUIRE(j < truth.size());
    match[k] = j;
    unique[k] = j + 1 >= truth.size() || !matches(got[k], j + 1);
    if (j > 0 && unique[k] && got[k].status == "move_J") {
      worst_lag = std::max(worst_lag, since(got[k].received, t0) - truth[j].t);  // a figure only
    }
  }
  // The speeds: joint_speed is the speed over the tick before the datagram's (sim_core: Δq/Δt of
  // the last tick), the finite difference of two received joints is the mean speed between their
  // ticks ta < tb; both are means of the joint's speed over sub-intervals of [ta, tb], so they
  // differ by at most its acceleration × (tb − ta). movej's acceleration is accel_per_speed
  // times its cruise speed (simulator.hpp), bounded per joint by accel_per_speed × the largest
  // speed of the executed log. Add the wire rounding: 0.5 × 0.01 RPM for joint_speed, one
  // 0.001° over (tb − ta) for the two rounded joints. Pairs are taken where each datagram
  // matched one tick only (a tie happens only while the arm moves less than 0.001° a tick).
  Joints vmax = Joints::Zero();
  for (std::size_t i = 1; i < exec.size(); ++i) {
    if (exec[i].t > exec[i - 1].t) {
      vmax = vmax.cwiseMax(((exec[i].q - exec[i - 1].q) / (exec[i].t - exec[i - 1].t)).cwiseAbs());
    }
  }
  CHECK(vmax.maxCoeff() > 0.5);  // the move did run (≈ 1.2 rad/s on joint 6)
  std::size_t pairs = 0;
  double worst_ratio = 0;
  for (std::size_t k = 1; k < got.size(); ++k) {
    const std::size_t a = match[k - 1], b = match[k];
    if (a == 0 || b <= a || !unique[k - 1] || !unique[k]) continue;
    REQUIRE(got[k].qd.has_value());
    const double dt = truth[b].t - truth[a].t;
    const Joints fd = (got[k].q - got[k - 1].q) / dt;
    for (int i = 0; i < 6; ++i) {
      const double bound = c.accel_per_speed * vmax[i] * dt + 0.5 * wire::kPushJointSpeedUnit +
                           wire::kJointUnit / dt + 1e-9;
      INFO("datagram " << k << " joint " << i + 1 << ": joint_speed " << (*got[k].qd)[i]
                       << " rad/s, finite difference " << fd[i] << " over " << dt << " s");
      CHECK(std::abs((*got[k].qd)[i] - fd[i]) <= bound);
      worst_ratio = std::max(worst_ratio, std::abs((*got[k].qd)[i] - fd[i]) / bound);
    }
    ++pairs;
  }
  CHECK(pairs >= 5);  // of the ≥ 10 datagrams received while it moved
  WARN("movej: " << got.size() << " datagrams (" << moving << " moving), " << exec.size()
                 << " executed records, " << pairs << " speed pairs, worst speed error "
                 << worst_ratio << " of its bound, worst receive lag after the tick while moving "
                 << worst_lag << " s");
}

TEST_CASE("realtime push: the simulator's push faults, counted",
          "[robot][udp][sim][threads][fault]") {
  RealtimeReceiver rx = open_receiver();
  SimConfig c = sim_config(rx.port());
  c.keep_logs_in_memory = false;
  c.faults.push_stop_after = 12;
  c.faults.push_truncate_at = 4;
  SimServer sim(c);
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  Client client;
  REQUIRE(client.connect({"127.0.0.1", sim.port()}).ok());
  const auto& n = rx.counters();
  poll_until(rx, [&] { return n.accepted + n.malformed >= 12; });
  // The simulator sends exactly 12 (then stops; push_stop_after), the 4th cut in half: 11
  // accepted, 1 malformed. Twelve datagrams of < 1 kB fit the socket's buffer, which loopback
  // delivers without loss, and after 100 ms more (20 cycles) no 13th has come.
  const auto more = std::chrono::steady_clock::now() + 100ms;
  while (std::chrono::steady_clock::now() < more) rx.poll(5ms);
  CHECK(n.accepted == 11);
  CHECK(n.malformed == 1);
  CHECK(n.received == 12);
  CHECK(rx.log().size() == 11);
  CHECK(rx.last_error().find("not valid JSON") != std::string::npos);
  CHECK(sim.counters().udp_pushes == 12);
  CHECK(client.get_joint_degree().ok());  // TCP goes on
}

// ---- 4. the sender filter ----

TEST_CASE("realtime push: datagrams from another address are foreign and ignored",
          "[robot][udp][sim][threads]") {
  RealtimeReceiver rx = open_receiver("127.0.0.1");
  SimConfig c = sim_config(rx.port());
  c.keep_logs_in_memory = false;
  c.faults.push_stop_after = 10;
  SimServer sim(c);
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  Client client;
  REQUIRE(client.connect({"127.0.0.1", sim.port()}).ok());
  // A well-formed documented datagram from 127.0.0.2 (Linux routes all of 127/8 to lo): its
  // joints (13.434°, …) are not the simulator's (kHome), so a leak would show in the log.
  Sender other("127.0.0.2", rx.port());
  for (int i = 0; i < 5; ++i) other.send(kCodesForm + "\r\n");
  const auto& n = rx.counters();
  poll_until(rx, [&] { return n.accepted >= 10 && n.foreign >= 5; });
  const auto more = std::chrono::steady_clock::now() + 50ms;
  while (std::chrono::steady_clock::now() < more) rx.poll(5ms);
  // Exactly: the simulator's 10 (push_stop_after) and the test's 5 (loopback, no loss).
  CHECK(n.foreign == 5);
  CHECK(n.accepted == 10);
  CHECK(n.malformed == 0);
  CHECK(n.received == 15);
  REQUIRE(rx.log().size() == 10);
  for (const auto& s : rx.log()) {
    CHECK((s.q - kHome).cwiseAbs().maxCoeff() <= 0.5 * wire::kJointUnit + 1e-12);
  }
}

// ---- 5. bounds and opening ----

TEST_CASE("realtime push: the log's bound, oversize datagrams, stamps", "[robot][udp][threads]") {
  RealtimeReceiver rx = open_receiver();
  rx.set_max_log(3);
  Sender from_controller("127.0.0.1", rx.port());
  const auto sent_at = std::chrono::steady_clock::now();
  for (int k = 0; k < 10; ++k) {
    from_controller.send(replaced(kCodesForm, "13434", std::to_string(1000 * k)) +
                         "\r\n");  // joint 1 = k°
  }
  const auto& n = rx.counters();
  poll_until(rx, [&] { return n.accepted >= 10; });
  const auto read_by = std::chrono::steady_clock::now();
  CHECK(n.accepted == 10);
  REQUIRE(rx.log().size() == 3);  // the first three; latest() is still the tenth
  for (int k = 0; k < 3; ++k) CHECK(rx.log()[std::size_t(k)].q[0] == Approx(k * kDeg));
  REQUIRE(rx.latest().has_value());
  CHECK(rx.latest()->q[0] == Approx(9 * kDeg));
  // The receive time lies between the send and the read (1 ms for the stamp's mapping).
  for (const auto& s : rx.log()) {
    CHECK(s.received >= sent_at - 1ms);
    CHECK(s.received <= read_by + 1ms);
  }
  rx.set_max_log(2);  // a shorter bound trims the log to its first states
  CHECK(rx.log().size() == 2);
  rx.clear_log();
  CHECK(rx.log().empty());
  from_controller.send(kOldestForm);
  poll_until(rx, [&] { return n.accepted >= 11; });
  CHECK(rx.log().size() == 1);

  // Oversize: a datagram of 16384 bytes is taken, of 16385 or 65507 (IPv4's largest) it is not.
  const auto padded = [&](std::size_t size) {
    const std::string head = R"({"pad":")";
    const std::string tail = "\"," + kCodesForm.substr(1) + "\r\n";
    return head + std::string(size - head.size() - tail.size(), 'p') + tail;
  };
  from_controller.send(padded(16384));
  from_controller.send(padded(16385));
  from_controller.send(padded(65507));
  poll_until(rx, [&] { return n.accepted >= 12 && n.oversize >= 2; });
  CHECK(n.accepted == 12);
  CHECK(n.oversize == 2);
  CHECK(n.received == 14);
  // A datagram that is not the push: malformed, its reason kept, nothing else changed.
  from_controller.send("{\"state\":\"current_arm_state\"}\r\n");
  poll_until(rx, [&] { return n.malformed >= 1; });
  CHECK(n.malformed == 1);
  CHECK(rx.last_error().find("realtime_arm_joint_state") != std::string::npos);
  CHECK(rx.latest()->q[0] == Approx(13.434 * kDeg));  // still the 16384-byte one
  CHECK(rx.poll() == 0);                              // nothing queued: returns at once
}

TEST_CASE("realtime push: opening fails as a status", "[robot][udp]") {
  auto bad = RealtimeReceiver::open("localhost", 0, "127.0.0.1");
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.status().code == StatusCode::connect_failed);
  bad = RealtimeReceiver::open("127.0.0.1", 0, "controller");
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.status().code == StatusCode::connect_failed);
  RealtimeReceiver first = open_receiver();
  bad = RealtimeReceiver::open("127.0.0.1", first.port(), "127.0.0.1");  // port taken
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.status().code == StatusCode::connect_failed);
  CHECK(bad.status().text.find(std::to_string(first.port())) != std::string::npos);
  // Moved: the new owner receives, the old one is empty.
  RealtimeReceiver second = std::move(first);
  Sender s("127.0.0.1", second.port());
  s.send(kErrArrayForm + "\r\n");
  poll_until(second, [&] { return second.counters().accepted >= 1; });
  CHECK(second.counters().accepted == 1);
  CHECK(first.poll() == 0);  // NOLINT(bugprone-use-after-move): a moved-from receiver is closed
}
