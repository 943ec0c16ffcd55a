// Tests of scrubplan/robot/framing.hpp, wire.hpp and protocol.hpp: framing (pretty-printed JSON,
// every split point, oversize, garbage), unit round trips, and decoding of every documented reply
// form with the FACTS.md §3 examples as the truth.
#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "scrubplan/robot/framing.hpp"
#include "scrubplan/robot/protocol.hpp"
#include "scrubplan/robot/wire.hpp"
#include "support/tolerance.hpp"

using namespace scrubplan;
using namespace scrubplan::robot;

namespace {

constexpr double kDeg = wire::kPi / 180.0;

std::vector<FrameEvent> split_all(FrameSplitter& s, const std::string& bytes) {
  s.feed(bytes);
  std::vector<FrameEvent> out;
  while (auto e = s.next()) out.push_back(*e);
  return out;
}

std::vector<FrameEvent> split_all(const std::string& bytes, FramingLimits limits = {}) {
  FrameSplitter s(limits);
  return split_all(s, bytes);
}

// What the ROS1 client sends: cJSON_Print output (newlines and tabs) followed by CRLF.
const std::string kPretty =
    "{\n\t\"command\":\t\"movej\",\n\t\"joint\":\t[10100, 200, 20300, 30400, 500, 20600],\n"
    "\t\"v\":\t50,\n\t\"r\":\t0,\n\t\"trajectory_connect\":\t0\n}\r\n";
const std::string kStop = "{\"command\":\"set_arm_stop\"}\r\n";
// Braces, brackets, escaped quotes and a CRLF inside strings must not end a message.
const std::string kTricky = "{\"tool_name\":\"a}b{\\\"c]\\r\\n\",\"x\":[{\"y\":\"}\"}]}\r\n";

std::string without_crlf(const std::string& s) {
  return s.substr(0, s.size() - 2);
}

template <typename T>
T as(const Result<Message>& r) {
  REQUIRE(r.ok());
  REQUIRE(std::holds_alternative<T>(r.value()));
  return std::get<T>(r.value());
}

}  // namespace

TEST_CASE("framing: compact, pretty-printed and string-tricky messages", "[robot][framing]") {
  const auto ev = split_all(kStop + kPretty + kTricky);
  REQUIRE(ev.size() == 3);
  CHECK(ev[0].is_message());
  CHECK(ev[0].text == without_crlf(kStop));
  CHECK(ev[1].text == without_crlf(kPretty));
  CHECK(ev[2].text == without_crlf(kTricky));
  // The pretty-printed command decodes to what its compact twin says.
  const nlohmann::json j = nlohmann::json::parse(ev[1].text);
  CHECK(j["joint"][2] == 20300);
}

TEST_CASE("framing: the same events whatever the split", "[robot][framing]") {
  const std::string stream = kStop + kPretty + "garbage here\n" + kTricky + kStop;
  const auto whole = split_all(stream);
  REQUIRE(whole.size() == 5);
  CHECK_FALSE(whole[2].is_message());
  // Byte by byte.
  {
    FrameSplitter s;
    std::vector<FrameEvent> got;
    for (const char c : stream) {
      s.feed(std::string_view(&c, 1));
      while (auto e = s.next()) got.push_back(*e);
    }
    REQUIRE(got.size() == whole.size());
    for (std::size_t i = 0; i < got.size(); ++i) CHECK(got[i].text == whole[i].text);
  }
  // Split in two at every byte.
  for (std::size_t cut = 0; cut <= stream.size(); ++cut) {
    FrameSplitter s;
    auto a = split_all(s, stream.substr(0, cut));
    const auto b = split_all(s, stream.substr(cut));
    a.insert(a.end(), b.begin(), b.end());
    REQUIRE(a.size() == whole.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      CHECK(a[i].kind == whole[i].kind);
      CHECK(a[i].text == whole[i].text);
    }
  }
}

TEST_CASE("framing: CRLF is required after the object, a bare LF keeps waiting",
          "[robot][framing]") {
  FrameSplitter s;
  CHECK(split_all(s, "{\"command\":\"get_joint_degree\"}\n").empty());
  CHECK(s.partial());
  const auto ev = split_all(s, "  \r\n");
  REQUIRE(ev.size() == 1);
  CHECK(ev[0].text == "{\"command\":\"get_joint_degree\"}");
  CHECK_FALSE(s.partial());
}

TEST_CASE("framing: hostile input becomes error events and the stream recovers",
          "[robot][framing]") {
  SECTION("oversize") {
    FramingLimits lim;
    lim.max_message_bytes = 64;
    const std::string big = "{\"command\":\"" + std::string(1000, 'x') + "\"}\r\n";
    const auto ev = split_all(big + kStop, lim);
    REQUIRE(ev.size() == 2);
    CHECK_FALSE(ev[0].is_message());
    CHECK_THAT(ev[0].text, Catch::Contains("longer than 64 bytes"));
    CHECK(ev[1].text == without_crlf(kStop));
  }
  SECTION("an object that never closes is bounded") {
    FramingLimits lim;
    lim.max_message_bytes = 256;
    FrameSplitter s(lim);
    for (int i = 0; i < 10000; ++i) s.feed("{\"a\":[1,2,3],");
    const auto e = s.next();
    REQUIRE(e);
    CHECK_FALSE(e->is_message());
  }
  SECTION("nesting bomb") {
    const auto ev = split_all(std::string(1000, '[').insert(0, "{\"a\":") + "\r\n" + kStop);
    REQUIRE(ev.size() == 2);
    CHECK_THAT(ev[0].text, Catch::Contains("nested deeper than 32"));
    CHECK(ev[1].is_message());
  }
  SECTION("garbage outside an object, binary bytes shown escaped") {
    const auto ev = split_all(std::string("\x01\xff zz\r\n", 7) + kStop);
    REQUIRE(ev.size() == 2);
    CHECK_THAT(ev[0].text, Catch::Contains("outside a JSON object") && Catch::Contains("\\x01"));
    CHECK(ev[1].is_message());
  }
  SECTION("bytes after the closing brace") {
    const auto ev = split_all("{\"a\":1} x\r\n{\"a\":2}{\"b\":3}\r\n" + kStop);
    REQUIRE(ev.size() == 3);
    CHECK_FALSE(ev[0].is_message());
    CHECK_FALSE(ev[1].is_message());
    CHECK(ev[2].text == without_crlf(kStop));
  }
  SECTION("truncated single-line reply (client mode)") {
    FramingLimits lim;
    lim.crlf_ends_unclosed = true;
    const auto ev = split_all("{\"state\":\"joint_state\",\"joint\":[1,2,\r\n" + kStop, lim);
    REQUIRE(ev.size() == 2);
    CHECK_THAT(ev[0].text, Catch::Contains("truncated"));
    CHECK(ev[1].text == without_crlf(kStop));
    // Without the option the broken line swallows what follows (bounded by the size limit).
    const auto tolerant = split_all("{\"state\":\"joint_state\",\"joint\":[1,2,\r\n" + kStop);
    CHECK(tolerant.empty());
  }
}

TEST_CASE("wire units: documented examples and round trips", "[robot][wire]") {
  // FACTS.md §3.2: 10.1° → 10100, 0.1 m → 100000, 0.4 rad → 400.
  Joints q;
  q << 10.1 * kDeg, 0.2 * kDeg, -20.3 * kDeg, 30.4 * kDeg, 0.5 * kDeg, 20.6 * kDeg;
  const auto wq = wire::joints_to_wire(q);
  CHECK(wq == wire::WireJoints{10100, 200, -20300, 30400, 500, 20600});
  const Pose3d p = pose_from_xyz_rpy<double>(0.1, 0.2, 0.03, 0.4, 0.5, 0.6);
  CHECK(wire::pose_to_wire(p) == wire::WirePose{100000, 200000, 30000, 400, 500, 600});

  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ang(-6.28, 6.28), pos(-0.9, 0.9), rpy(-3.1, 3.1),
      pitch(-1.5, 1.5);
  for (int n = 0; n < 1000; ++n) {
    Joints a;
    for (int i = 0; i < 6; ++i) a[i] = ang(rng);
    const Joints back = wire::joints_from_wire(wire::joints_to_wire(a));
    // Half a wire unit: 0.0005° = 8.7e-6 rad (plus round-off).
    CHECK_THAT(back, test::IsNear(a, 0.5 * wire::kJointUnit * (1 + 1e-9)));
    const XyzRpy<double> v =
        (XyzRpy<double>() << pos(rng), pos(rng), pos(rng), rpy(rng), pitch(rng), rpy(rng))
            .finished();
    const XyzRpy<double> vb = wire::xyzrpy_from_wire(wire::pose_to_wire(pose_from_xyz_rpy(v)));
    CHECK_THAT(vb.head<3>().eval(), test::IsNear(v.head<3>().eval(), 0.5e-6 * (1 + 1e-6)));
    CHECK_THAT(vb.tail<3>().eval(), test::IsNear(v.tail<3>().eval(), 0.5e-3 * (1 + 1e-6)));
  }
  Joints bad = q;
  bad[3] = std::nan("");
  CHECK_THROWS_AS(wire::joints_to_wire(bad), scrubplan::Error);
  bad[3] = 1e12;
  CHECK_THROWS_AS(wire::joints_to_wire(bad), scrubplan::Error);
}

TEST_CASE("encoders: documented command shapes", "[robot][protocol]") {
  Joints q;
  q << 10.1 * kDeg, 0.2 * kDeg, 20.3 * kDeg, 30.4 * kDeg, 0.5 * kDeg, 20.6 * kDeg;
  const std::string mj = encode_movej(q, 50);
  REQUIRE(mj.size() > 2);
  CHECK(mj.substr(mj.size() - 2) == "\r\n");
  CHECK(mj.find('\n') == mj.size() - 1);  // one line
  const auto j = nlohmann::json::parse(mj);
  CHECK(
      j ==
      nlohmann::json::parse(
          R"({"command":"movej","joint":[10100,200,20300,30400,500,20600],"v":50,"r":0,"trajectory_connect":0})"));
  const Pose3d p = pose_from_xyz_rpy<double>(0.1, 0.2, 0.03, 0.4, 0.5, 0.6);
  CHECK(nlohmann::json::parse(encode_movep_canfd(p, true)) ==
        nlohmann::json::parse(
            R"({"command":"movep_canfd","pose":[100000,200000,30000,400,500,600],"follow":true})"));
  CHECK(nlohmann::json::parse(encode_movej_canfd(q, false))["follow"] == false);
  CHECK(nlohmann::json::parse(encode_movel(p, 20))["pose"][3] == 400);
  CHECK(
      nlohmann::json::parse(
          encode_set_manual_tool_frame("brush", p, 5.0, Eigen::Vector3d(0.001, 0.002, 0.003))) ==
      nlohmann::json::parse(
          R"({"command":"set_manual_tool_frame","tool_name":"brush","tool_pose":[100000,200000,30000,400,500,600],"payload":5000,"position":[1000,2000,3000]})"));
  CHECK(encode_command("set_arm_stop") == kStop);
  CHECK_THROWS_AS(encode_movej(q, 0), scrubplan::Error);
  CHECK_THROWS_AS(encode_movej(q, 101), scrubplan::Error);
  CHECK_THROWS_AS(encode_command("set arm"), scrubplan::Error);
  CHECK_THROWS_AS(encode_change_tool_frame("a_name_too_long"), scrubplan::Error);
}

TEST_CASE("decoding: current_arm_state in both documented forms", "[robot][protocol]") {
  Joints q_expected;
  q_expected << 0.1, 0.2, 0.3, 0.4, 0.5, 0.6;
  q_expected *= kDeg;
  const XyzRpy<double> pose_expected =
      (XyzRpy<double>() << 0.1, 0.2, 0.03, 0.4, 0.5, 0.6).finished();
  const double tol = 1e-12;
  {  // DOCS v3.7.4
    const auto r = decode_message(
        R"({"state":"current_arm_state","arm_state":{"joint":[100,200,300,400,500,600],"pose":[100000,200000,30000,400,500,600],"arm_err":0,"sys_err":0}})");
    const auto s = as<ArmState>(r);
    CHECK_THAT(s.q, test::IsNear(q_expected, tol));
    CHECK_THAT(s.work_xyzrpy_tool, test::IsNear(pose_expected, tol));
    CHECK_THAT(s.work_T_tool.matrix(),
               test::IsNear(pose_from_xyz_rpy<double>(pose_expected).matrix(), tol));
    CHECK(s.form == ErrorForm::codes);
    CHECK(s.first_error() == 0);
  }
  {  // WEB (newer)
    const auto r = decode_message(
        R"({"state":"current_arm_state","arm_state":{"joint":[100,200,300,400,500,600],"pose":[100000,200000,30000,400,500,600],"err":[0]}})");
    const auto s = as<ArmState>(r);
    CHECK_THAT(s.q, test::IsNear(q_expected, tol));
    CHECK(s.form == ErrorForm::err_array);
    CHECK(s.errors.empty());
  }
  {  // Both, with codes: 0x1002 = 4098.
    const auto r = decode_message(
        R"({"state":"current_arm_state","arm_state":{"joint":[0,0,0,0,0,0],"pose":[0,0,850500,0,0,3142],"err":[4098],"arm_err":4098,"sys_err":0}})");
    const auto s = as<ArmState>(r);
    CHECK(s.form == ErrorForm::both);
    CHECK(s.first_error() == 0x1002);
    CHECK(s.errors.size() == 1);
    CHECK(s.work_xyzrpy_tool[2] == Approx(0.8505).margin(1e-12));
  }
}

TEST_CASE("decoding: the other documented replies and pushes", "[robot][protocol]") {
  {
    const auto d =
        as<JointDegree>(decode_message(R"({"state":"joint_degree","joint":[10,20,30,40,50,60]})"));
    CHECK(d.q[5] == Approx(0.06 * kDeg).margin(1e-15));
  }
  {
    const auto js = as<JointState>(decode_message(
        R"({"state":"joint_state","joint":[1000,0,20000,30000,0,20000],"arm_err":0})"));
    CHECK(js.q[2] == Approx(20.0 * kDeg).margin(1e-15));
    CHECK(js.arm_err == 0);
  }
  {
    const auto ps = as<PoseState>(decode_message(
        R"({"state":"pose_state","pose":[100000,200000,30000,400,500,600],"joint":[0,0,0,0,0,0],"arm_err":4099})"));
    CHECK(ps.arm_err == 0x1003);
    CHECK(ps.work_T_tool.translation().x() == Approx(0.1).margin(1e-15));
  }
  {
    const auto t = as<TrajectoryState>(decode_message(
        R"({"state":"current_trajectory_state","trajectory_state":true,"device":0,"trajectory_connect":1})"));
    CHECK(t.arrived);
    CHECK(t.connect);
    const auto f = as<TrajectoryState>(decode_message(
        R"({"state":"current_trajectory_state","trajectory_state":false,"device":0,"trajectory_connect":0})"));
    CHECK_FALSE(f.arrived);
  }
  for (const auto& [text, cmd, key, accepted] :
       std::vector<std::tuple<std::string, std::string, std::string, bool>>{
           {R"({"command":"movej","receive_state":true})", "movej", "receive_state", true},
           {R"({"command":"movej","receive_state":false})", "movej", "receive_state", false},
           {R"({"command":"set_arm_stop","arm_stop":true})", "set_arm_stop", "arm_stop", true},
           {R"({"command":"set_arm_slow_stop","arm_slow_stop":true})", "set_arm_slow_stop",
            "arm_slow_stop", true},
           {R"({"command":"set_arm_pause","arm_pause":true})", "set_arm_pause", "arm_pause", true},
           {R"({"command":"set_arm_continue","arm_continue":true})", "set_arm_continue",
            "arm_continue", true},
           {R"({"command":"set_change_tool_frame","change_tool_frame":false})",
            "set_change_tool_frame", "change_tool_frame", false},
           {R"({"command":"set_realtime_push","state":true})", "set_realtime_push", "state", true},
       }) {
    const auto a = as<Ack>(decode_message(text));
    CHECK(a.command == cmd);
    CHECK(a.key == key);
    CHECK(a.accepted == accepted);
  }
  {
    const auto t = as<ToolFrame>(decode_message(
        R"({"state":"current_tool_frame","tool_name":"tool2_frame","pose":[100000,200000,30000,400,500,600],"payload":5000,"position":[1000,2000,3000]})"));
    CHECK(t.name == "tool2_frame");
    CHECK(t.payload_kg == Approx(5.0));
    CHECK(t.flange_p_com.z() == Approx(0.003).margin(1e-15));
  }
  {  // Irregular but well-formed: not an error.
    const auto r = decode_message(
        R"({"Product_version":"RM65-BI","algorithm_info":{"version":"1.2.3"},"command":"arm_software_info","ctrl_info":{"build_time":"2023/12/13 20:58:10","version":"V1.4.6"}})");
    const auto o = as<OtherMessage>(r);
    CHECK(o.name == "arm_software_info");
    CHECK(reply_key(r.value()) == ReplyKey{true, "arm_software_info"});
  }
}

TEST_CASE("decoding: malformed and hostile replies are statuses", "[robot][protocol]") {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"not json", "not valid JSON"},
      {"[1,2,3]", "not a JSON object"},
      {R"({"state":"joint_degree","joint":[1,2,3,4,5]})", "'joint' must be an array of 6"},
      {R"({"state":"joint_degree","joint":[1,2,3,4,5,6.5]})", "'joint[5]' is not an integer"},
      {R"({"state":"joint_degree","joint":[1,2,3,4,5,"6"]})", "'joint[5]' is not an integer"},
      {R"({"state":"joint_degree","joint":[1,2,3,4,5,99999999999]})", "out of range"},
      {R"({"state":"joint_degree","joint":[1,2,3,4,5,1e300]})", "not an integer"},
      {R"({"state":"joint_degree"})", "'joint' missing"},
      {R"({"state":"current_arm_state","arm_state":[1]})", "'arm_state' missing or not an object"},
      {R"({"state":"current_arm_state","arm_state":{"joint":[0,0,0,0,0,0],"pose":[0,0,0,0,0,0]}})",
       "no 'err'"},
      {R"({"state":"current_arm_state","arm_state":{"joint":[0,0,0,0,0,0],"pose":[0,0,0,0,0,0],"err":7}})",
       "'err' must be an array"},
      {R"({"state":"current_trajectory_state","trajectory_state":"yes"})", "not a boolean"},
      {R"({"state":7})", "'state' is not a string"},
      {R"({"command":["movej"]})", "'command' is not a string"},
      // fuzz_decode (issue 21): decoded as an Ack naming no command.
      {R"({"che":true,"command":""})", "'command' is empty"},
      {R"({"state":"joint_state","joint":[1,2,3,4,5,6],"arm_err":-1})", "out of range"},
  };
  for (const auto& [text, why] : cases) {
    INFO(text);
    const auto r = decode_message(text);
    REQUIRE_FALSE(r.ok());
    CHECK(r.status().code == StatusCode::protocol);
    CHECK_THAT(r.status().text, Catch::Contains(why));
  }
  // Random bytes never crash the decoder.
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> byte(0, 255);
  const std::string seed =
      R"({"state":"current_arm_state","arm_state":{"joint":[100,200,300,400,500,600],"pose":[100000,200000,30000,400,500,600],"err":[0]}})";
  int failures = 0;
  for (int n = 0; n < 3000; ++n) {
    std::string s = seed;
    for (int k = 0; k < 3; ++k) {
      s[static_cast<std::size_t>(byte(rng)) % s.size()] = static_cast<char>(byte(rng));
    }
    const auto r = decode_message(s);
    if (!r.ok()) {
      ++failures;
      CHECK(r.status().code == StatusCode::protocol);
      CHECK_FALSE(r.status().text.empty());
    }
  }
  CHECK(failures > 0);
}

TEST_CASE("status: controller codes are described", "[robot][status]") {
  CHECK(controller_error_text(0x1002) == "target angle beyond the joint limit");
  CHECK(controller_error_text(4099) == "target unreachable (singular point)");
  CHECK(controller_error_text(12345) == "unknown error code");
  const Status s = Status::failure(StatusCode::controller, "movej refused", 0x1002);
  CHECK(s.describe() == "controller (0x1002): movej refused");
  CHECK_FALSE(s.ok());
  CHECK_THROWS_AS(Result<int>(Status::success()), scrubplan::Error);
  const Result<int> r(s);
  CHECK_THROWS_AS(r.value(), scrubplan::Error);
}
