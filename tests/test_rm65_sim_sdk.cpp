// The simulator speaks what RealMan's SDK (RM_API2) asks at connect and during motion (issue 22,
// docs/PROTOCOL.md §3.4): every documented example replayed request → reply. A reply must carry
// the documented discriminator and every documented key with the documented JSON type and array
// length; values are checked against independent truth — the replies a real RM65-BI (controller
// V1.6.1) gave in RM_API2's own demo log (joint limits and speeds), the MDH table of RealMan's
// RM65 parameter page, forward kinematics computed here, finite differences of the joints.
// SimServer: the UDP realtime push at its cycle, reconfigured, disabled, bounded, and its faults.
#include <arpa/inet.h>
#include <sys/socket.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "scrubplan/arm/rm65.hpp"
#include "scrubplan/robot/protocol.hpp"
#include "scrubplan/robot/simulator.hpp"

using namespace scrubplan;
using namespace scrubplan::robot;
using nlohmann::json;

namespace {

constexpr double kDeg = wire::kPi / 180.0;
const Joints kHome = (Joints() << 0, 20, 70, 0, 90, 0).finished() * kDeg;

SimConfig config(int generation = 3, Rm65Variant v = Rm65Variant::b) {
  SimConfig c;
  c.generation = generation;
  c.arm = rm65_arm(v);
  c.initial_q = kHome;
  return c;
}

json ask(SimCore& core, const std::string& request, double t = 0) {
  const auto replies = core.handle(request, t);
  REQUIRE(replies.size() == 1);
  const json j = json::parse(replies[0], nullptr, false);
  REQUIRE(j.is_object());
  return j;
}

// `got` has every key of `documented` with the same JSON type (integers as integers, arrays of
// the same length, objects recursively), and the same string at `discriminator`.
void same_shape(const json& documented, const json& got, const std::string& path = "") {
  INFO("at '" << path << "': documented " << documented.dump() << ", got " << got.dump());
  if (documented.is_object()) {
    REQUIRE(got.is_object());
    for (const auto& [key, value] : documented.items()) {
      INFO("key " << key);
      REQUIRE(got.contains(key));
      same_shape(value, got.at(key), path + "/" + key);
    }
  } else if (documented.is_array()) {
    REQUIRE(got.is_array());
    CHECK(got.size() == documented.size());
    for (std::size_t i = 0; i < std::min(got.size(), documented.size()); ++i)
      same_shape(documented[i], got[i], path + "/" + std::to_string(i));
  } else if (documented.is_number_integer()) {
    CHECK(got.is_number_integer());
  } else {
    CHECK(got.type() == documented.type());
  }
}

struct Example {
  const char* request;
  const char* documented;  // verbatim
  const char* source;
};

// RM_API2 Demo/RMDemo_C/RMDemo_ModbusRTU/readme.md @ 982a8f0b: what rm_create_robot_arm (C API
// 1.0.0) asked a real RM65-BI (controller V1.6.1), in its order, and the controller's replies.
const Example kConnectSequence[] = {
    {R"({"command":"get_arm_software_info"})",
     R"({"Product_version":"RM65-BI","algorithm_info":{"version":"1.4.4"},"command":"arm_software_info","ctrl_info":{"build_time":"2024/08/28 18:36:18","commit_id":"0315333","version":"V1.6.1"},"dynamic_info":{"model_version":"2"},"plan_info":{"build_time":"2024/08/28 18:36:33","commit_id":"166c4a8","version":"V1.6.1"}})",
     "RM_API2 demo log"},
    {R"({"command":"get_current_work_frame"})",
     R"({"frame_name":"World","pose":[0,0,0,0,0,0],"state":"current_work_frame"})",
     "RM_API2 demo log"},
    {R"({"command":"get_current_tool_frame"})",
     R"({"payload":0,"pose":[0,0,0,0,0,0],"position":[0,0,0],"state":"current_tool_frame","tool_name":"Arm_Tip"})",
     "RM_API2 demo log"},
    {R"({"command":"get_install_pose"})", R"({"pose":[0,0,0],"state":"install_pose"})",
     "RM_API2 demo log"},
    {R"({"command":"get_joint_min_pos"})",
     R"({"min_pos":[-178000,-130000,-135000,-178000,-128000,-360000],"state":"joint_min_pos"})",
     "RM_API2 demo log"},
    {R"({"command":"get_joint_max_pos"})",
     R"({"max_pos":[178000,130000,135000,178000,128000,360000],"state":"joint_max_pos"})",
     "RM_API2 demo log"},
    {R"({"command":"get_joint_max_acc"})",
     R"({"joint_acc":[100000,100000,100000,100000,100000,100000],"state":"joint_max_acc"})",
     "RM_API2 demo log"},
    {R"({"command":"get_joint_max_speed"})",
     R"({"joint_speed":[30000,30000,37500,37500,37500,37500],"state":"joint_max_speed"})",
     "RM_API2 demo log"},
};

// rm_docs docs/robot/json/*.md (udpConfig, armConfig, systemConfig, motion docs).
const Example kDocumented[] = {
    {R"({"command":"get_realtime_push"})",
     R"({"command":"get_realtime_push","custom":{"expand_state":true,"joint_speed":true,"lift_state":true,"arm_current_status":true},"cycle":100,"enable":true,"ip":"192.168.1.10","port":8099})",
     "udpConfig.md (force_coordinate: force-sensor versions only)"},
    {R"({"command":"get_DH_data"})",
     R"({"command":"get_DH_data","joint_1":[1000,2000,3000,4000],"joint_2":[1000,2000,3000,4000],"joint_3":[1000,2000,3000,4000],"joint_4":[1000,2000,3000,4000],"joint_5":[1000,2000,3000,4000],"joint_6":[1000,2000,3000,4000]})",
     "armConfig.md"},
    {R"({"command":"get_arm_all_state"})",
     R"({"state":"arm_all_state","all_state":{"temperature":[21,22,23,24,25,26],"current":[11,12,13,14,15,16],"voltage":[31,32,33,34,35,36],"err_flag":[1,2,3,4,5,6],"en_flag":[1,1,1,1,1,1],"sys_err":0}})",
     "systemConfig.md"},
    {R"({"command":"get_arm_current_trajectory"})",
     R"({"state":"arm_current_trajectory","type":"none","data":[0,0,0,0,0,0]})",
     "motion docs (English)"},
    {R"({"command":"get_current_arm_state"})",
     R"({"state":"current_arm_state","arm_state":{"joint":[100,200,300,400,500,600],"pose":[100000,200000,30000,400,500,600],"err":[0]}})",
     "armState (web, controller >= V1.6.7)"},
    {R"({"command":"set_install_pose","pose":[0,90,45]})",
     R"({"command":"set_install_pose","set_state":true})", "InstallPos.md"},
    {R"({"command":"set_realtime_push","cycle":100,"enable":true,"port":8099,"force_coordinate":2,"ip":"127.0.0.1","custom":{"joint_speed":true,"lift_state":true,"expand_state":true,"arm_current_status":true}})",
     R"({"command":"set_realtime_push","state":true})",
     "udpConfig.md (its ip 192.168.1.223 made a loopback one: the simulator's bound)"},
};

// The documented realtime push datagram (udpConfig.md, 3rd generation), without the six-axis
// force block (force-sensor versions only).
const char* kDocumentedDatagram =
    R"({"arm_current_status":"idle","arm_err":0,"joint_status":{"joint_current":[43000,2085000,1020000,1000,257000,-57000],"joint_en_flag":[1,1,1,1,1,1],"joint_err_code":[0,0,0,0,0,0],"joint_position":[13434,-69764,2926,-4742,-45721,-223],"joint_temperature":[33000,35000,37000,36000,37000,39000],"joint_voltage":[22000,22000,22000,22000,22000,22000]},"state":"realtime_arm_joint_state","sys_err":0,"waypoint":{"euler":[2935,2935,2935],"position":[578568,127709,345856],"quat":[-23405,824245,106348,555663]}})";

}  // namespace

TEST_CASE("sdk: the connect sequence of RealMan's SDK, each reply in the real controller's form",
          "[robot][sim][sdk]") {
  SimCore core(config());
  for (const Example& e : kConnectSequence) {
    INFO(e.request << " (" << e.source << ")");
    const json real = json::parse(e.documented);
    const json got = ask(core, e.request);
    same_shape(real, got);
    if (real.contains("state")) CHECK(got.at("state") == real.at("state"));
    if (real.contains("command")) CHECK(got.at("command") == real.at("command"));
  }
  // The simulated RM65-B's limits and speeds are the real RM65-BI's, wire integer for wire
  // integer (the datasheet model against the controller's own replies).
  for (int k : {4, 5, 7}) {
    const json real = json::parse(kConnectSequence[k].documented);
    CHECK(ask(core, kConnectSequence[k].request) == real);
  }
  // The acceleration limit is the simulator's own (movej at v = 100: accel_per_speed × the top
  // speed), in 0.001 RPM/s.
  const json acc = ask(core, R"({"command":"get_joint_max_acc"})");
  const Joints vmax = rm65_arm()->max_speed();
  for (int i = 0; i < 6; ++i) {
    const double rpm_s = 5.0 * vmax[i] * 60.0 / (2 * wire::kPi);
    CHECK(acc["joint_acc"][std::size_t(i)].get<double>() == Approx(rpm_s * 1000).margin(0.5));
  }
  const json info = ask(core, R"({"command":"get_arm_software_info"})");
  CHECK(info["Product_version"] == "RM65-BI");
  CHECK(info["ctrl_info"]["commit_id"] == "rm65sim");      // names the simulator
  CHECK_FALSE(info.contains("robot_controller_version"));  // "4.0" would mean a 4th generation
  SimCore six_f(config(3, Rm65Variant::six_f));
  CHECK(ask(six_f, R"({"command":"get_arm_software_info"})")["Product_version"] == "RM65-6FI");
}

TEST_CASE("sdk: documented examples, request to reply", "[robot][sim][sdk]") {
  SimCore core(config());
  for (const Example& e : kDocumented) {
    INFO(e.request << " (" << e.source << ")");
    const json doc = json::parse(e.documented);
    const json got = ask(core, e.request);
    same_shape(doc, got);
    if (doc.contains("state") && doc.at("state").is_string()) CHECK(got["state"] == doc["state"]);
    if (doc.contains("command")) CHECK(got["command"] == doc["command"]);
    if (doc.contains("state") && doc.at("state").is_boolean()) CHECK(got["state"] == doc["state"]);
  }
  // get_DH_data: RealMan's RM65 MDH table (RM65OntologyParameters.md: a, alpha, d, offset in
  // mm and degrees), as alpha (0.001°), a (µm), d (µm), offset (0.001°) per joint.
  const json dh = ask(core, R"({"command":"get_DH_data"})");
  const int table[6][4] = {{0, 0, 240500, 0},     {90000, 0, 0, 90000}, {0, 256000, 0, 90000},
                           {90000, 0, 210000, 0}, {-90000, 0, 0, 0},    {90000, 0, 144000, 0}};
  for (int i = 0; i < 6; ++i) {
    for (int k = 0; k < 4; ++k)
      CHECK(dh["joint_" + std::to_string(i + 1)][std::size_t(k)] == table[i][k]);
  }
  SimCore six_f(config(3, Rm65Variant::six_f));
  CHECK(ask(six_f, R"({"command":"get_DH_data"})")["joint_6"][2] == 172500);
  // The install pose round trip (whole degrees), a bad one refused and kept.
  CHECK(ask(core, R"({"command":"get_install_pose"})")["pose"] == json({0, 90, 45}));
  CHECK(ask(core, R"({"command":"set_install_pose","pose":[0,900,0]})")["set_state"] == false);
  CHECK(ask(core, R"({"command":"get_install_pose"})")["pose"] == json({0, 90, 45}));
  // The 2nd generation names no model in get_arm_software_info ("仅第三代机械臂支持") and answers
  // its own get_arm_software_version; it has no realtime push and no DH query.
  SimCore gen2(config(2));
  CHECK_FALSE(ask(gen2, R"({"command":"get_arm_software_info"})").contains("Product_version"));
  CHECK(ask(gen2, R"({"command":"get_arm_software_version"})")["state"] == "arm_software_version");
  CHECK(gen2.handle(R"({"command":"get_realtime_push"})", 0).empty());
  CHECK(gen2.handle(R"({"command":"get_DH_data"})", 0).empty());
  CHECK(core.handle(R"({"command":"get_arm_software_version"})", 0).empty());
  // An unknown command: no reply (RealMan documents none), counted.
  const auto unknown0 = core.counters().unknown;
  CHECK(core.handle(R"({"command":"no_such_command"})", 0).empty());
  CHECK(core.counters().unknown == unknown0 + 1);
}

TEST_CASE("sdk: set_realtime_push checks every field and keeps the rest", "[robot][sim][sdk]") {
  SimCore core(config());
  const auto get = [&] { return ask(core, R"({"command":"get_realtime_push"})"); };
  const json before = get();
  CHECK(before["enable"] == true);
  CHECK(before["cycle"] == 1);
  CHECK(before["port"] == 8089);
  CHECK_FALSE(before.contains("force_coordinate"));  // a B arm has no force sensor
  // Refused, nothing changed: another host, a bad address, cycles and ports out of range, types.
  for (const char* bad : {
           R"({"command":"set_realtime_push","ip":"192.168.1.223"})",
           R"({"command":"set_realtime_push","ip":"localhost"})",
           R"({"command":"set_realtime_push","cycle":0})",
           R"({"command":"set_realtime_push","cycle":101})",
           R"({"command":"set_realtime_push","cycle":1.5})",
           R"({"command":"set_realtime_push","port":0})",
           R"({"command":"set_realtime_push","port":70000})",
           R"({"command":"set_realtime_push","enable":"yes"})",
           R"({"command":"set_realtime_push","custom":{"joint_speed":2}})",
           R"({"command":"set_realtime_push","custom":[]})",
           R"({"command":"set_realtime_push","cycle":2,"ip":"8.8.8.8"})",
       }) {
    INFO(bad);
    CHECK(ask(core, bad)["state"] == false);
    CHECK(get() == before);
  }
  // Partial settings keep the other fields; custom flags as bools or 0/1.
  CHECK(ask(core,
            R"({"command":"set_realtime_push","cycle":4,"custom":{"joint_speed":0}})")["state"] ==
        true);
  const json after = get();
  CHECK(after["cycle"] == 4);
  CHECK(after["port"] == 8089);
  CHECK(after["custom"]["joint_speed"] == false);
  CHECK(after["custom"]["arm_current_status"] == true);
  // RealMan's SDK marks a custom flag it does not set with −1 ("不设置，保持之前的状态"), and
  // may leave ip empty: both keep what was set.
  CHECK(
      ask(core,
          R"({"command":"set_realtime_push","ip":"","custom":{"joint_speed":-1,"arm_current_status":-1,"lift_state":0}})")
          ["state"] == true);
  CHECK(get()["custom"]["joint_speed"] == false);
  CHECK(get()["custom"]["arm_current_status"] == true);
  CHECK(get()["ip"] == "127.0.0.1");
  // The client's own address is allowed (SimServer passes it).
  const auto r = core.handle_tagged(R"({"command":"set_realtime_push","ip":"10.0.0.7"})", 0, 0, 0,
                                    nullptr, "10.0.0.7");
  REQUIRE(r.size() == 1);
  CHECK(json::parse(r[0].text)["state"] == true);
  CHECK(core.realtime_push().ip == "10.0.0.7");
}

TEST_CASE("sdk: the realtime datagram is the documented one, from the arm's own motion",
          "[robot][sim][sdk]") {
  SimCore core(config());
  const json doc = json::parse(kDocumentedDatagram);
  const rm65::Model<double> model = rm65::rm65_b<double>();
  const auto datagram = [&] { return json::parse(core.realtime_datagram()); };
  json d = datagram();
  same_shape(doc, d);
  CHECK(d["state"] == "realtime_arm_joint_state");
  CHECK(d["arm_current_status"] == "idle");
  // A movej: the joints, their speeds and the waypoint at each instant.
  const Joints target = kHome + Joints::Constant(0.3);
  REQUIRE(json::parse(core.handle(encode_movej(target, 30), 0.0).at(0))["receive_state"] == true);
  core.advance(0.2);
  const json a = datagram();
  core.advance(0.2 + core.config().tick_s);
  const json b = datagram();
  CHECK(a["arm_current_status"] == "move_J");
  const Joints qa =
      wire::joints_from_wire(a["joint_status"]["joint_position"].get<wire::WireJoints>());
  const Joints qb =
      wire::joints_from_wire(b["joint_status"]["joint_position"].get<wire::WireJoints>());
  CHECK((qa - core.joints()).norm() < 1.0);  // sanity: a moving arm
  CHECK((qb - core.joints()).cwiseAbs().maxCoeff() <= 0.5 * wire::kJointUnit + 1e-12);
  // joint_speed (0.01 RPM) against the joints' finite difference over the tick.
  const Joints fd = (qb - qa) / core.config().tick_s;
  for (int i = 0; i < 6; ++i) {
    const double rad_s = b["joint_status"]["joint_speed"][std::size_t(i)].get<double>() *
                         (2 * wire::kPi / 60.0 * 1e-2);
    CHECK(rad_s == Approx(fd[i]).margin(0.01 + 0.02 * std::abs(fd[i])));
  }
  // waypoint: the tool (here the flange) pose of those joints, by forward kinematics here.
  const Pose3d T = rm65::forward<double>(model, qb);
  for (int k = 0; k < 3; ++k) {
    CHECK(b["waypoint"]["position"][std::size_t(k)].get<double>() * 1e-6 ==
          Approx(T.translation()[k]).margin(1e-6));
  }
  const Eigen::Quaterniond q(T.linear());
  const auto w = b["waypoint"]["quat"];
  const Eigen::Quaterniond got(w[0].get<double>() * 1e-6, w[1].get<double>() * 1e-6,
                               w[2].get<double>() * 1e-6, w[3].get<double>() * 1e-6);
  CHECK(got.angularDistance(q) < 1e-3);
  // Pause, pass-through, an error code: the state and the error fields follow.
  REQUIRE(!core.handle(R"({"command":"set_arm_pause"})", 0.25).empty());
  core.advance(1.0);
  CHECK(datagram()["arm_current_status"] == "pause");
  core.handle(encode_movej_canfd(qb + Joints::Constant(0.01), true), 1.01);
  core.advance(1.012);
  CHECK(datagram()["arm_current_status"] == "move_through_joint");
  core.handle(encode_command("get_current_arm_state"), 1.02, 0, 0x1001);
  d = datagram();
  CHECK(d["err"] == json({0x1001}));
  CHECK(d["arm_err"] == 0x1001);
  // joint_speed leaves the datagram with custom.joint_speed off.
  core.handle(R"({"command":"set_realtime_push","custom":{"joint_speed":false}})", 1.03);
  CHECK_FALSE(datagram()["joint_status"].contains("joint_speed"));
  // The 6F arm adds the six-axis force block.
  SimCore six_f(config(3, Rm65Variant::six_f));
  CHECK(json::parse(six_f.realtime_datagram()).contains("six_force_sensor"));
}

TEST_CASE("sdk: get_arm_current_trajectory names the running move", "[robot][sim][sdk]") {
  SimCore core(config());
  const auto traj = [&](double t) {
    return ask(core, R"({"command":"get_arm_current_trajectory"})", t);
  };
  json j = traj(0);
  CHECK(j["type"] == "none");
  CHECK(wire::joints_from_wire(j["data"].get<wire::WireJoints>()).isApprox(core.joints(), 1e-4));
  core.handle(encode_movej(kHome + Joints::Constant(0.2), 20), 0.0);
  j = traj(0.1);
  CHECK(j["type"] == "movej");
  CHECK(wire::joints_from_wire(j["data"].get<wire::WireJoints>()).isApprox(core.joints(), 1e-4));
  core.advance(20.0);
  CHECK(traj(20.0)["type"] == "none");
  const Pose3d T = rm65_arm()->forward(core.joints());
  Pose3d goal = T;
  goal.translation().z() += 0.05;
  core.handle(encode_movel(goal, 20), 20.0);
  j = traj(20.1);
  CHECK(j["type"] == "movel");
  const Pose3d now = wire::pose_from_wire(j["data"].get<wire::WirePose>());
  CHECK((now.translation() - rm65_arm()->forward(core.joints()).translation()).norm() < 2e-6);
}

TEST_CASE("sdk: a work frame moves every pose on the wire", "[robot][sim][sdk]") {
  SimConfig c = config();
  c.info.work_frame = "table";
  c.info.base_T_work = pose_from_xyz_rpy<double>({0.1, -0.2, 0.05, 0.0, 0.0, 0.5});
  SimCore core(c);
  const json wf = ask(core, R"({"command":"get_current_work_frame"})");
  CHECK(wf["frame_name"] == "table");
  CHECK((wire::pose_from_wire(wf["pose"].get<wire::WirePose>()).translation() -
         c.info.base_T_work.translation())
            .norm() < 1e-6);
  // current_arm_state: work_T_tool = base_T_work⁻¹ · FK.
  const json st = ask(core, R"({"command":"get_current_arm_state"})");
  const Pose3d work_T_tool = c.info.base_T_work.inverse() * rm65_arm()->forward(kHome);
  const Pose3d reported = wire::pose_from_wire(st["arm_state"]["pose"].get<wire::WirePose>());
  CHECK((reported.translation() - work_T_tool.translation()).norm() < 1e-6);
  CHECK(Eigen::Quaterniond(reported.linear())
            .angularDistance(Eigen::Quaterniond(work_T_tool.linear())) <
        1e-3);  // the wire's 0.5 mrad per angle
  // movel to a pose given in the work frame ends at base_T_work · it.
  Pose3d goal = work_T_tool;
  goal.translation().x() += 0.03;
  REQUIRE(json::parse(core.handle(encode_movel(goal, 30), 0.0).at(0))["receive_state"] == true);
  core.advance(10.0);
  const Pose3d reached = rm65_arm()->forward(core.joints());
  CHECK((reached.translation() - (c.info.base_T_work * goal).translation()).norm() < 2e-6);
}

namespace {
// A UDP socket on an ephemeral loopback port.
struct UdpListener {
  int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  std::uint16_t port = 0;
  UdpListener() {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    socklen_t len = sizeof a;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    port = ntohs(a.sin_port);
    timeval tv{0, 200000};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~UdpListener() { ::close(fd); }
  // The datagrams received in `seconds`, with their sender addresses.
  std::vector<std::string> collect(double seconds, std::vector<std::string>* senders = nullptr) {
    std::vector<std::string> out;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    char buf[4096];
    while (std::chrono::steady_clock::now() < end) {
      sockaddr_in from{};
      socklen_t len = sizeof from;
      const ssize_t n =
          ::recvfrom(fd, buf, sizeof buf, 0, reinterpret_cast<sockaddr*>(&from), &len);
      if (n < 0) continue;
      out.emplace_back(buf, std::size_t(n));
      char ip[INET_ADDRSTRLEN] = {};
      ::inet_ntop(AF_INET, &from.sin_addr, ip, sizeof ip);
      if (senders != nullptr) senders->push_back(ip);
    }
    return out;
  }
};

// A minimal TCP client: one request, its reply line.
struct Line {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  explicit Line(std::uint16_t port) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    timeval tv{2, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~Line() { ::close(fd); }
  std::string ask(const std::string& request) {
    const std::string m = request + "\r\n";
    REQUIRE(::send(fd, m.data(), m.size(), MSG_NOSIGNAL) == ssize_t(m.size()));
    std::string reply;
    char c = 0;
    while (::recv(fd, &c, 1, 0) == 1) {
      reply += c;
      if (reply.size() >= 2 && reply.compare(reply.size() - 2, 2, "\r\n") == 0) break;
    }
    return reply;
  }
};
}  // namespace

TEST_CASE("sdk server: the UDP push at its cycle, reconfigured, disabled, bounded",
          "[robot][sim][sdk][server][threads]") {
  UdpListener udp;
  SimConfig c = config();
  c.realtime_push.port = udp.port;
  c.keep_logs_in_memory = false;
  SimServer sim(c);
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  CHECK(udp.collect(0.1).empty());  // no client connected: no push
  Line line(sim.port());
  std::vector<std::string> senders;
  auto got = udp.collect(0.5, &senders);
  // Never more than one datagram per 5 ms cycle: the sends keep their phase, so a window of W
  // holds at most W / period + 1 of them, +1 for the receive times' jitter at its edges. At least
  // a quarter of them on a loaded machine.
  CHECK(got.size() <= 102);
  CHECK(got.size() >= 25);
  for (std::size_t i = 0; i < got.size(); ++i) {
    INFO("datagram " << i);
    REQUIRE(got[i].size() > 2);
    CHECK(got[i].compare(got[i].size() - 2, 2, "\r\n") == 0);
    const json j = json::parse(got[i].substr(0, got[i].size() - 2), nullptr, false);
    REQUIRE(j.is_object());
    CHECK(j["state"] == "realtime_arm_joint_state");
    CHECK(senders[i] == "127.0.0.1");  // from the address the client connected to
  }
  // cycle 4 (20 ms): at most 27 in 0.5 s.
  CHECK(line.ask(R"({"command":"set_realtime_push","cycle":4})").find("\"state\":true") !=
        std::string::npos);
  udp.collect(0.05);
  got = udp.collect(0.5);
  CHECK(got.size() <= 27);
  CHECK(got.size() >= 6);
  // Disabled: nothing after the reply (one may be in flight); enabled again: back.
  line.ask(R"({"command":"set_realtime_push","enable":false})");
  udp.collect(0.05);
  CHECK(udp.collect(0.3).empty());
  line.ask(R"({"command":"set_realtime_push","enable":true,"cycle":1})");
  CHECK(udp.collect(0.3).size() >= 10);
  // Aimed elsewhere: refused, the push stays where it was.
  CHECK(line.ask(R"({"command":"set_realtime_push","ip":"192.0.2.1"})").find("\"state\":false") !=
        std::string::npos);
  CHECK(udp.collect(0.2).size() >= 5);
  sim.stop();
  CHECK(sim.counters().udp_pushes > 0);
}

TEST_CASE("sdk server: push faults, it stops and a datagram is truncated",
          "[robot][sim][sdk][server][threads][fault]") {
  UdpListener udp;
  SimConfig c = config();
  c.realtime_push.port = udp.port;
  c.keep_logs_in_memory = false;
  c.faults.push_stop_after = 20;
  c.faults.push_truncate_at = 5;
  SimServer sim(c);
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  Line line(sim.port());
  const auto got = udp.collect(0.6);
  CHECK(got.size() == 20);  // then it stops; TCP still answers
  CHECK(line.ask(R"({"command":"get_joint_degree"})").find("joint_degree") != std::string::npos);
  REQUIRE(got.size() >= 5);
  for (std::size_t i = 0; i < got.size(); ++i) {
    const bool whole = got[i].size() > 2 && got[i].compare(got[i].size() - 2, 2, "\r\n") == 0 &&
                       json::parse(got[i].substr(0, got[i].size() - 2), nullptr, false).is_object();
    CHECK(whole == (i != 4));
  }
}
