// What a client reads from the controller at connect (scrubplan/robot/controller_info.hpp),
// against the in-process simulator: the generation found by the software info (2nd and 3rd),
// limits, speeds and accelerations in SI against the arm model's own, the work frame, the
// installation pose, the tool frame, the realtime push; the tighter of two limit sets and its
// report; the decoders on malformed replies.
#include <catch2/catch.hpp>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "scrubplan/robot/client.hpp"
#include "scrubplan/robot/controller_info.hpp"
#include "scrubplan/robot/simulator.hpp"

using namespace scrubplan;
using namespace scrubplan::robot;
using namespace std::chrono_literals;

namespace {

constexpr double kDeg = wire::kPi / 180.0;

SimConfig config(int generation) {
  SimConfig c;
  c.generation = generation;
  c.arm = rm65_arm();
  c.initial_q = (Joints() << 0, 20, 70, 0, 90, 0).finished() * kDeg;
  c.keep_logs_in_memory = false;
  c.realtime_push.enable = false;
  return c;
}

// The RM-65 with joint 2's range narrowed to ±100° and joint 5's speed to 90 °/s.
class NarrowArm final : public ArmModel {
 public:
  std::string name() const override { return base_->name(); }
  Pose3d forward(const Joints& q) const override { return base_->forward(q); }
  IkOutcome inverse(const Pose3d& T, const Joints& ref) const override {
    return base_->inverse(T, ref);
  }
  Joints lower() const override {
    Joints l = base_->lower();
    l[1] = -100 * kDeg;
    return l;
  }
  Joints upper() const override {
    Joints u = base_->upper();
    u[1] = 100 * kDeg;
    return u;
  }
  Joints max_speed() const override {
    Joints v = base_->max_speed();
    v[4] = 90 * kDeg;
    return v;
  }

 private:
  std::shared_ptr<const ArmModel> base_ = rm65_arm();
};

}  // namespace

TEST_CASE("controller info: a 3rd-generation controller at connect, in SI",
          "[robot][controller][threads]") {
  SimConfig c = config(3);
  c.info.work_frame = "table";
  c.info.base_T_work = pose_from_xyz_rpy<double>({0.2, 0.0, -0.1, 0.0, 0.0, 0.3});
  c.info.install_pose_deg = Eigen::Vector3d(0, 90, 0);
  SimServer sim(c);
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  ClientOptions o;
  o.generation = 2;  // wrong on purpose: the controller's answer decides
  Client client(o);
  REQUIRE(client.connect({"127.0.0.1", sim.port()}).ok());
  const auto r = read_controller_info(client);
  REQUIRE(r.ok());
  const ControllerInfo& info = r.value();
  CHECK(info.generation == 3);
  CHECK(client.options().generation == 3);
  CHECK(info.product == "RM65-BI");
  CHECK(info.controller_version == "V1.7.5");
  const auto arm = rm65_arm();
  // Within the wire's resolution (0.001°; 0.001 RPM).
  CHECK((info.lower - arm->lower()).cwiseAbs().maxCoeff() <= 0.5 * wire::kJointUnit);
  CHECK((info.upper - arm->upper()).cwiseAbs().maxCoeff() <= 0.5 * wire::kJointUnit);
  CHECK((info.max_speed - arm->max_speed()).cwiseAbs().maxCoeff() <= 0.5 * wire::kJointSpeedUnit);
  REQUIRE(info.max_accel.has_value());
  CHECK((*info.max_accel - 5.0 * arm->max_speed()).cwiseAbs().maxCoeff() <=
        0.5 * wire::kJointAccelUnit);
  CHECK(info.work_frame == "table");
  CHECK((info.base_T_work.translation() - c.info.base_T_work.translation()).norm() < 1e-6);
  CHECK_FALSE(info.work_frame_is_base());
  CHECK(info.install_pose_deg == Eigen::Vector3d(0, 90, 0));
  CHECK(info.tool.name == "Arm_Tip");
  REQUIRE(info.push.has_value());
  CHECK(info.push->port == 8089);
  CHECK_FALSE(info.push->enable);
  // The push aimed at this client's own address and an ephemeral port: accepted and reported.
  const auto local = client.local_address();
  REQUIRE(local.has_value());
  CHECK(*local == "127.0.0.1");
  const Status set = set_realtime_push(client, *local, 40123, 2);
  INFO(set.describe());
  REQUIRE(set.ok());
  const auto again = read_controller_info(client);
  REQUIRE(again.ok());
  CHECK(again.value().push->enable);
  CHECK(again.value().push->port == 40123);
  CHECK(again.value().push->cycle == 2);
  CHECK(again.value().push->joint_speed);
  // Another host is refused (the simulator's bound), and said so.
  const Status refused = set_realtime_push(client, "192.0.2.7", 40123, 1);
  CHECK(refused.code == StatusCode::controller);
  CHECK_THROWS_AS(set_realtime_push(client, *local, 40123, 0), scrubplan::Error);
}

TEST_CASE("controller info: a 2nd generation names no model, a silent query is retried",
          "[robot][controller][threads]") {
  SimServer sim(config(2));
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  Client client;  // generation 3 by default
  REQUIRE(client.connect({"127.0.0.1", sim.port()}).ok());
  auto r = read_controller_info(client);
  REQUIRE(r.ok());
  CHECK(r.value().generation == 2);
  CHECK(client.options().generation == 2);
  CHECK_FALSE(r.value().push.has_value());
  client.disconnect();

  // A controller that does not answer get_arm_software_info: the client times out (the link
  // closes), reconnects and asks the 2nd generation's get_arm_software_version.
  SimConfig c = config(2);
  c.faults.ignore_command = "get_arm_software_info";
  SimServer stalled(c);
  REQUIRE(stalled.start("127.0.0.1", 0).ok());
  ClientOptions o;
  o.reply_timeout = 300ms;
  Client slow(o);
  REQUIRE(slow.connect({"127.0.0.1", stalled.port()}).ok());
  r = read_controller_info(slow);
  INFO((r.ok() ? std::string("ok") : r.status().describe()));
  REQUIRE(r.ok());
  CHECK(r.value().generation == 2);
  // A 3rd generation silent the same way does not know get_arm_software_version: a status.
  SimConfig c3 = config(3);
  c3.faults.ignore_command = "get_arm_software_info";
  SimServer stalled3(c3);
  REQUIRE(stalled3.start("127.0.0.1", 0).ok());
  Client slow3(o);
  REQUIRE(slow3.connect({"127.0.0.1", stalled3.port()}).ok());
  r = read_controller_info(slow3);
  REQUIRE_FALSE(r.ok());
  // Older firmware without the optional queries: listed, the rest read.
  SimConfig old_fw = config(3);
  old_fw.faults.ignore_command = "get_install_pose";
  SimServer older(old_fw);
  REQUIRE(older.start("127.0.0.1", 0).ok());
  Client c_old(o);
  REQUIRE(c_old.connect({"127.0.0.1", older.port()}).ok());
  const auto r_old = read_controller_info(c_old);
  REQUIRE(r_old.ok());
  CHECK(r_old.value().unanswered == std::vector<std::string>{"get_install_pose"});
  CHECK(r_old.value().max_speed.isApprox(rm65_arm()->max_speed(), 1e-4));
  CHECK(c_old.connected());
  CHECK(r.status().text.find("neither get_arm_software_info nor get_arm_software_version") !=
        std::string::npos);
}

TEST_CASE("controller info: the tighter limits and where they differ",
          "[robot][controller][threads]") {
  SimConfig c = config(3);
  c.arm = std::make_shared<NarrowArm>();
  SimServer sim(c);
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  Client client;
  REQUIRE(client.connect({"127.0.0.1", sim.port()}).ok());
  const auto r = read_controller_info(client);
  REQUIRE(r.ok());
  const auto arm = rm65_arm();
  const LimitsCheck t = tighter_limits(arm->lower(), arm->upper(), arm->max_speed(), r.value());
  CHECK(t.lower[1] == Approx(-100 * kDeg).margin(wire::kJointUnit));
  CHECK(t.upper[1] == Approx(100 * kDeg).margin(wire::kJointUnit));
  CHECK(t.max_speed[4] == Approx(90 * kDeg).margin(wire::kJointSpeedUnit));
  CHECK(t.lower[0] == Approx(arm->lower()[0]).margin(wire::kJointUnit));
  REQUIRE(t.differences.size() == 3);
  CHECK(t.differences[0] == "joint 2 lower limit: model -130.000 °, controller -100.000 °");
  CHECK(t.differences[2] == "joint 5 max speed: model 225.000 °/s, controller 90.000 °/s");
  // The same model and controller: no difference.
  SimServer same(config(3));
  REQUIRE(same.start("127.0.0.1", 0).ok());
  Client c2;
  REQUIRE(c2.connect({"127.0.0.1", same.port()}).ok());
  const auto r2 = read_controller_info(c2);
  REQUIRE(r2.ok());
  CHECK(
      tighter_limits(arm->lower(), arm->upper(), arm->max_speed(), r2.value()).differences.empty());
}

TEST_CASE("controller info: malformed replies are protocol statuses", "[robot][controller]") {
  CHECK_FALSE(decode_software_info("[]").ok());
  CHECK_FALSE(decode_software_info(R"({"command":"other"})").ok());
  CHECK_FALSE(decode_software_info(R"({"command":"arm_software_info","ctrl_info":3})").ok());
  CHECK(decode_software_info(R"({"command":"arm_software_info"})").value().product.empty());
  CHECK_FALSE(decode_realtime_push_config(R"({"command":"get_realtime_push","cycle":"1"})").ok());
  CHECK_FALSE(decode_realtime_push_config(
                  R"({"command":"get_realtime_push","cycle":1,"enable":true,"port":70000})")
                  .ok());
  // RealMan's V1.6.1 log: a B arm's reply without force_coordinate, with undocumented flags.
  const auto p = decode_realtime_push_config(
      R"({"command":"get_realtime_push","custom":{"expand_state":false,"joint_acc":false,"joint_speed":false,"lift_state":false,"tail_end":false},"cycle":5,"enable":true,"ip":"192.168.1.88","port":8089})");
  REQUIRE(p.ok());
  CHECK(p.value().cycle == 5);
  CHECK(p.value().ip == "192.168.1.88");
  CHECK(p.value().force_coordinate == -1);
  CHECK_FALSE(decode_joint_array(R"({"state":"joint_min_pos","min_pos":[1,2,3]})", "joint_min_pos",
                                 "min_pos", wire::kJointUnit)
                  .ok());
  CHECK_FALSE(decode_joint_array(R"({"state":"joint_max_pos","min_pos":[1,2,3,4,5,6]})",
                                 "joint_min_pos", "min_pos", wire::kJointUnit)
                  .ok());
  CHECK_FALSE(decode_work_frame(R"({"state":"current_work_frame","pose":[0,0,0,0,0,0]})").ok());
  CHECK_FALSE(decode_install_pose(R"({"state":"install_pose","pose":[0,0]})").ok());
  CHECK(decode_install_pose(R"({"state":"install_pose","pose":[0,90,45]})").value() ==
        Eigen::Vector3d(0, 90, 45));
}
