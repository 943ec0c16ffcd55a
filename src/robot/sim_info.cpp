// The simulated controller's self-description and realtime push (see sim_info.hpp; the formats
// and their sources are in docs/PROTOCOL.md §3.4).
#include "sim_info.hpp"

#include <arpa/inet.h>

#include <array>
#include <cmath>
#include <vector>

#include "wire_json.hpp"

namespace scrubplan::robot::siminfo {

using nlohmann::json;

namespace {

std::string product_version(const SimConfig& c) {
  if (!c.info.product_version.empty()) return c.info.product_version;
  // The names real controllers report: RM65-BI (the B arm), RM65-6FI (six-axis force).
  return has_force_sensor(c) ? "RM65-6FI" : "RM65-BI";
}

std::vector<std::int64_t> to_wire_all(const Joints& v, double unit) {
  std::vector<std::int64_t> w;
  for (int i = 0; i < 6; ++i) w.push_back(wire::to_wire(v[i], unit));
  return w;
}

json software_info(const SimConfig& c) {
  const json build{{"build_time", "2026/12/22 00:00:00"},
                   {"commit_id", "rm65sim"},  // names the simulator; no SDK reads it
                   {"version", c.info.controller_version}};
  json j{{"command", "arm_software_info"},
         {"algorithm_info", {{"version", "1.6.0"}}},
         {"ctrl_info", build},
         {"dynamic_info", {{"model_version", "2"}}},
         {"plan_info", build}};
  // "机械臂型号，仅第三代机械臂支持" (systemConfig.md): only a 3rd-generation controller names
  // its model, which is how a client tells the generations apart.
  if (c.generation == 3) j["Product_version"] = product_version(c);
  return j;
}

// The 2nd-generation query (systemConfig.md): versions as uint32 (0x6B = RM65-B, then the
// version digits, 0x6B0309 = V3.0.9).
json software_version(const SimConfig& c) {
  return json{{"state", "arm_software_version"},    {"Product_version", product_version(c)},
              {"Plan_version", 0x6B0309},           {"Ctrl_version", 0x6B0309},
              {"Real-time_Kernal1", 515},           {"Real-time_Kernal2", 515},
              {"Plan_build_info", "202612220000"},  {"ctrlM4_build_info", "202612220000"},
              {"ctrlM7_build_info", "202612220000"}};
}

json dh_data(const SimConfig& c) {
  json j{{"command", "get_DH_data"}};
  const auto rows = c.arm->mdh();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& r = rows[i];  // alpha, a, d, offset → 0.001°, µm, µm, 0.001°
    j["joint_" + std::to_string(i + 1)] = {
        wire::to_wire(r[0], wire::kJointUnit), wire::to_wire(r[1], wire::kPositionUnit),
        wire::to_wire(r[2], wire::kPositionUnit), wire::to_wire(r[3], wire::kJointUnit)};
  }
  return j;
}

json push_config(const SimConfig& c, const RealtimePush& p) {
  json j{{"command", "get_realtime_push"},
         {"custom",
          {{"arm_current_status", p.arm_current_status},
           {"aloha_state", p.aloha_state},
           {"expand_state", p.expand_state},
           {"hand", p.hand_state},
           {"joint_speed", p.joint_speed},
           {"lift_state", p.lift_state}}},
         {"cycle", p.cycle},
         {"enable", p.enable},
         {"ip", p.ip},
         {"port", p.port}};
  // A real B arm (no force sensor) leaves force_coordinate out (RM_API2's V1.6.1 log).
  if (has_force_sensor(c)) j["force_coordinate"] = p.force_coordinate;
  return j;
}

bool loopback(const in_addr& a) {
  return (ntohl(a.s_addr) >> 24) == 127;
}

// Simulated electrical readings (the model has no drives): 24 V, 30 °C, a current that grows
// with the joint's speed — plausible, constant at rest, documented as simulated.
std::vector<std::int64_t> currents(const Joints& qd) {
  std::vector<std::int64_t> w;
  for (int i = 0; i < 6; ++i) w.push_back(std::llround(200000 + 400000 * std::abs(qd[i])));
  return w;  // 0.001 mA
}

}  // namespace

void put_errors(json& j, const SimConfig& c, int arm_err, int sys_err) {
  std::vector<int> errs;
  if (arm_err != 0) errs.push_back(arm_err);
  if (sys_err != 0) errs.push_back(sys_err);
  if (errs.empty()) errs.push_back(0);
  if (c.state_form != StateForm::codes) j["err"] = errs;
  if (c.state_form != StateForm::err_array) {
    j["arm_err"] = arm_err;
    j["sys_err"] = sys_err;
  }
}

bool has_force_sensor(const SimConfig& c) {
  return c.arm->name().find("6F") != std::string::npos;
}

std::optional<json> answer_query(const std::string& name, const SimConfig& c,
                                 const RealtimePush& push) {
  const ArmModel& arm = *c.arm;
  if (name == "get_arm_software_info") return software_info(c);
  if (name == "get_arm_software_version") {
    if (c.generation != 2) return std::nullopt;  // the 3rd generation has get_arm_software_info
    return software_version(c);
  }
  if (name == "get_joint_min_pos")
    return json{{"state", "joint_min_pos"},
                {"min_pos", to_wire_all(arm.lower(), wire::kJointUnit)}};
  if (name == "get_joint_max_pos")
    return json{{"state", "joint_max_pos"},
                {"max_pos", to_wire_all(arm.upper(), wire::kJointUnit)}};
  if (name == "get_joint_max_speed") {
    return json{{"state", "joint_max_speed"},
                {"joint_speed", to_wire_all(arm.max_speed(), wire::kJointSpeedUnit)}};
  }
  if (name == "get_joint_max_acc") {
    // movej at v = 100 accelerates a joint at accel_per_speed × its top speed (SimConfig).
    return json{
        {"state", "joint_max_acc"},
        {"joint_acc", to_wire_all(c.accel_per_speed * arm.max_speed(), wire::kJointAccelUnit)}};
  }
  if (name == "get_DH_data") {
    if (c.generation != 3 || arm.mdh().empty()) return std::nullopt;  // "第三代控制器适用"
    return dh_data(c);
  }
  if (name == "get_install_pose") {
    std::vector<std::int64_t> deg;
    for (int i = 0; i < 3; ++i) deg.push_back(std::llround(c.info.install_pose_deg[i]));
    return json{{"state", "install_pose"}, {"pose", deg}};
  }
  if (name == "get_current_work_frame") {
    return json{{"state", "current_work_frame"},
                {"frame_name", c.info.work_frame},
                {"pose", wire::pose_to_wire(c.info.base_T_work)}};
  }
  if (name == "get_total_work_frame") {
    return json{{"state", "total_work_frame"}, {"frame_names", {c.info.work_frame}}};
  }
  if (name == "get_realtime_push") {
    if (c.generation != 3) return std::nullopt;  // the UDP push is a 3rd-generation interface
    return push_config(c, push);
  }
  return std::nullopt;
}

std::optional<RealtimePush> parse_realtime_push(const json& j, RealtimePush p,
                                                std::string_view peer_ip, std::string& why) {
  try {
    if (wirejson::member(j, "cycle")) p.cycle = int(wirejson::get_int(j, "cycle", 1, 100));
    if (wirejson::member(j, "enable")) p.enable = wirejson::get_bool(j, "enable");
    if (wirejson::member(j, "port")) p.port = std::uint16_t(wirejson::get_int(j, "port", 1, 65535));
    if (wirejson::member(j, "force_coordinate"))
      p.force_coordinate = int(wirejson::get_int(j, "force_coordinate", -1, 2));
    if (const json* ip = wirejson::member(j, "ip");
        ip != nullptr && !(ip->is_string() && ip->get_ref<const std::string&>().empty())) {
      if (!ip->is_string()) throw wirejson::Fail{"'ip' is not a string"};
      const std::string text = ip->get<std::string>();
      in_addr a{};
      if (::inet_pton(AF_INET, text.c_str(), &a) != 1)
        throw wirejson::Fail{"'ip' is not an IPv4 address"};
      if (!loopback(a) && text != peer_ip)
        throw wirejson::Fail{"'ip' is neither a loopback address nor the client's own"};
      p.ip = text;
    }
    if (const json* custom = wirejson::member(j, "custom")) {
      if (!custom->is_object()) throw wirejson::Fail{"'custom' is not an object"};
      const std::array<std::pair<const char*, bool*>, 6> flags{
          {{"joint_speed", &p.joint_speed},
           {"arm_current_status", &p.arm_current_status},
           {"lift_state", &p.lift_state},
           {"expand_state", &p.expand_state},
           {"hand", &p.hand_state},
           {"aloha_state", &p.aloha_state}}};
      for (const auto& [key, flag] : flags) {
        const json* v = wirejson::member(*custom, key);
        // −1: "不设置，保持之前的状态" (RealMan's rm_udp_custom_config_t), as when absent.
        if (v == nullptr || (v->is_number_integer() && v->get<std::int64_t>() == -1)) continue;
        *flag = wirejson::get_bool(*custom, key);
      }
    }
  } catch (const wirejson::Fail& f) {
    why = f.what;
    return std::nullopt;
  }
  return p;
}

json realtime_datagram(const SimConfig& c, const RealtimePush& push, const ArmSnapshot& s) {
  json joints{{"joint_current", currents(s.qd)},
              {"joint_en_flag", std::vector<int>(6, 1)},
              {"joint_err_code", std::vector<int>(6, 0)},
              {"joint_position", wire::joints_to_wire(s.q)},
              {"joint_temperature", std::vector<int>(6, 30000)},
              {"joint_voltage", std::vector<int>(6, 24000)}};
  if (push.joint_speed) joints["joint_speed"] = to_wire_all(s.qd, wire::kPushJointSpeedUnit);
  const Pose3d T = wire::pose_from_wire(s.work_T_tool);
  const Eigen::Quaterniond qu(T.linear());
  json j{{"state", "realtime_arm_joint_state"},
         {"joint_status", joints},
         {"waypoint",
          {{"position", {s.work_T_tool[0], s.work_T_tool[1], s.work_T_tool[2]}},
           {"euler", {s.work_T_tool[3], s.work_T_tool[4], s.work_T_tool[5]}},
           {"quat",
            {wire::to_wire(qu.w(), wire::kQuatUnit), wire::to_wire(qu.x(), wire::kQuatUnit),
             wire::to_wire(qu.y(), wire::kQuatUnit), wire::to_wire(qu.z(), wire::kQuatUnit)}}}}};
  put_errors(j, c, s.arm_err, s.sys_err);
  if (push.arm_current_status) j["arm_current_status"] = s.status;
  if (has_force_sensor(c)) {
    j["six_force_sensor"] = {{"force", std::vector<int>(6, 0)},
                             {"zero_force", std::vector<int>(6, 0)},
                             {"coordinate", push.force_coordinate < 0 ? 0 : push.force_coordinate}};
  }
  if (push.aloha_state) j["aloha_state"] = {{"io1_state", 0}, {"io2_state", 0}};
  return j;
}

json all_state(const SimConfig& c, const ArmSnapshot& s) {
  json a{{"temperature", std::vector<int>(6, 30000)},
         {"current", currents(s.qd)},
         {"voltage", std::vector<int>(6, 24000)},
         {"err_flag", std::vector<int>(6, 0)},
         {"en_flag", std::vector<int>(6, 1)}};
  put_errors(a, c, s.arm_err, s.sys_err);
  if (c.state_form == StateForm::err_array) a["sys_err"] = s.sys_err;  // the documented key
  return json{{"state", "arm_all_state"}, {"all_state", a}};
}

}  // namespace scrubplan::robot::siminfo
