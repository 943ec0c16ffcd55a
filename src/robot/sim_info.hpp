// Private: what the simulated controller reports about itself — the connect-time queries
// (software info, joint limits, speeds and accelerations, the DH table, frames, installation
// pose), the realtime-push configuration and its UDP datagram — built from the arm model and
// SimConfig in RealMan's documented reply formats (docs/PROTOCOL.md §3.4 gives each with its
// source). Not installed.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "scrubplan/robot/simulator.hpp"

namespace scrubplan::robot::siminfo {

/// Whether the simulated model carries a six-axis force sensor (the -6F variant).
bool has_force_sensor(const SimConfig& c);

/// The reply to a connect-time query `name` (get_arm_software_info, get_arm_software_version,
/// get_joint_min_pos, get_joint_max_pos, get_joint_max_speed, get_joint_max_acc, get_DH_data,
/// get_install_pose, get_current_work_frame, get_total_work_frame, get_realtime_push), or
/// nullopt when `name` is none of them or the generation does not answer it.
std::optional<nlohmann::json> answer_query(const std::string& name, const SimConfig& c,
                                           const RealtimePush& push);

/// set_realtime_push: `current` updated by the request's fields (each optional, every present
/// one checked: cycle 1..100, enable, port 1..65535, ip a dotted quad that is a loopback address
/// or `peer_ip` ("" keeps it), force_coordinate −1..2, custom flags as bools or 0/1, −1 keeping
/// the flag as RealMan's SDK does); nullopt when any is bad (`why` says which).
std::optional<RealtimePush> parse_realtime_push(const nlohmann::json& request, RealtimePush current,
                                                std::string_view peer_ip, std::string& why);

/// The error fields of a state object in the configured form (SimConfig::state_form): "err"
/// (the non-zero codes, [0] when none) and/or "arm_err" + "sys_err".
void put_errors(nlohmann::json& j, const SimConfig& c, int arm_err, int sys_err);

/// The arm as the realtime push and get_arm_all_state describe it at one instant.
struct ArmSnapshot {
  Joints q = Joints::Zero();   ///< rad
  Joints qd = Joints::Zero();  ///< rad/s
  wire::WirePose work_T_tool{};
  int arm_err = 0;
  int sys_err = 0;
  std::string status = "idle";  ///< arm_current_status ("idle", "move_J", …)
};

/// The UDP datagram (without its CRLF): state realtime_arm_joint_state, joint_status, waypoint,
/// the error fields in the configured form, and the custom parts that are on.
nlohmann::json realtime_datagram(const SimConfig& c, const RealtimePush& push,
                                 const ArmSnapshot& s);

/// get_arm_all_state's reply.
nlohmann::json all_state(const SimConfig& c, const ArmSnapshot& s);

}  // namespace scrubplan::robot::siminfo
