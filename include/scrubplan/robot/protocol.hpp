// scrubplan/robot/protocol.hpp — typed encoders and decoders for the RM-65 JSON commands and
// replies used by scrubplan (FACTS.md §3.3–§3.7).
//
// Encoders take SI values (rad, m, kg) and return one compact JSON object + "\r\n", with wire
// units exactly as documented (wire.hpp). Misuse (non-finite values, v outside 1..100, a tool
// name longer than 10 characters) throws scrubplan::Error.
//
// decode_message() turns one framed message (framing.hpp) into a typed Message. Any malformed or
// hostile text — not JSON, not an object, a field of the wrong type, an array of the wrong length,
// a non-integer or out-of-range wire value — is a Status (StatusCode::protocol) naming the field;
// it never throws and never yields a half-filled value. Well-formed messages this layer does not
// model come back as OtherMessage (their name and text), so unknown replies are not errors.
#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "scrubplan/frames/pose.hpp"
#include "scrubplan/robot/status.hpp"
#include "scrubplan/robot/wire.hpp"

namespace scrubplan::robot {

// ---- commands --------------------------------------------------------------------------------

/// {"command":"<name>"}\r\n for the argument-less commands: get_current_arm_state,
/// get_joint_degree, set_arm_stop, set_arm_slow_stop, set_arm_pause, set_arm_continue,
/// clear_system_err, get_current_tool_frame, …
/// @throws Error unless `name` is non-empty [a-z0-9_].
std::string encode_command(std::string_view name);

/// movej: joint-space planned move to `q` (rad) at `v_percent` (1..100) of the joint speed and
/// acceleration limits; `r_percent` blend (0..100), `trajectory_connect` (FACTS.md §3.3).
std::string encode_movej(const Joints& q, int v_percent, int r_percent = 0,
                         bool trajectory_connect = false);
/// movel: straight-line move of the current tool to `work_T_tool` (metres; orientation sent as
/// roll-pitch-yaw mrad) at `v_percent` of the line speed/acceleration.
std::string encode_movel(const Pose3d& work_T_tool, int v_percent, int r_percent = 0,
                         bool trajectory_connect = false);
/// movej_canfd: pass-through joint setpoint, not planned by the controller. `follow` true =
/// high follow (period ≤ 10 ms), false = low follow.
std::string encode_movej_canfd(const Joints& q, bool follow);
/// movep_canfd: pass-through pose setpoint of the current tool (Euler form).
std::string encode_movep_canfd(const Pose3d& work_T_tool, bool follow);
/// set_manual_tool_frame: define tool `name` (≤ 10 characters) at `flange_T_tool`, payload in kg
/// (0..5) with its centre of mass `flange_p_com` (m).
std::string encode_set_manual_tool_frame(std::string_view name, const Pose3d& flange_T_tool,
                                         double payload_kg, const Eigen::Vector3d& flange_p_com);
/// set_change_tool_frame: make tool `name` current.
std::string encode_change_tool_frame(std::string_view name);

// ---- replies and pushes ----------------------------------------------------------------------

/// Which error fields a current_arm_state reply carried (FACTS.md §3.5 documents both forms).
enum class ErrorForm {
  codes,      ///< "arm_err" + "sys_err" (DOCS v3.7.4)
  err_array,  ///< "err":[...] (WEB, ROS1 V2.6)
  both,       ///< both present
};

/// {"state":"current_arm_state","arm_state":{...}}.
struct ArmState {
  Joints q = Joints::Zero();                                 ///< rad
  XyzRpy<double> work_xyzrpy_tool = XyzRpy<double>::Zero();  ///< m, rad, as on the wire
  Pose3d work_T_tool = Pose3d::Identity();                   ///< the same pose as a transform
  std::vector<int> errors;                                   ///< every non-zero code of either form
  int arm_err = 0;
  int sys_err = 0;
  ErrorForm form = ErrorForm::codes;
  /// The first non-zero error code, 0 when the arm reports none.
  int first_error() const { return errors.empty() ? 0 : errors.front(); }
};
/// {"state":"joint_degree","joint":[...]}.
struct JointDegree {
  Joints q = Joints::Zero();
};
/// The 2nd-generation reply to each movej_canfd frame: {"state":"joint_state","joint":[...],
/// "arm_err":0}.
struct JointState {
  Joints q = Joints::Zero();
  int arm_err = 0;
};
/// The 2nd-generation reply to each movep_canfd frame: {"state":"pose_state",...}.
struct PoseState {
  Pose3d work_T_tool = Pose3d::Identity();
  Joints q = Joints::Zero();
  int arm_err = 0;
};
/// The push at the end of a planned motion: {"state":"current_trajectory_state",
/// "trajectory_state":true,"device":0,"trajectory_connect":0}; `arrived` false when the motion
/// ended without reaching its target (stopped, failed).
struct TrajectoryState {
  bool arrived = false;
  int device = 0;
  bool connect = false;
};
/// {"state":"current_tool_frame","tool_name":...,"pose":[...],"payload":g,"position":[...]}.
struct ToolFrame {
  std::string name;
  Pose3d flange_T_tool = Pose3d::Identity();
  double payload_kg = 0.0;
  Eigen::Vector3d flange_p_com = Eigen::Vector3d::Zero();
};
/// An acknowledgement {"command":"<name>","<key>":true|false}: receive_state, arm_stop,
/// arm_slow_stop, arm_pause, arm_continue, manual_tool_frame, change_tool_frame, clear_state, …
struct Ack {
  std::string command;
  std::string key;
  bool accepted = false;
};
/// A well-formed message this layer does not model.
struct OtherMessage {
  std::string name;  ///< its "state" value, else its "command" value, else empty
  std::string json;
};

using Message = std::variant<Ack, ArmState, JointDegree, JointState, PoseState, TrajectoryState,
                             ToolFrame, OtherMessage>;

/// One framed message → a typed Message, or a protocol Status naming what is wrong.
Result<Message> decode_message(std::string_view json_text);

/// What a reply is matched on: an ack carries "command":<name>, a query reply "state":<name>.
struct ReplyKey {
  bool is_state = false;
  std::string name;
  bool operator==(const ReplyKey& o) const { return is_state == o.is_state && name == o.name; }
};
/// The key of a decoded message.
ReplyKey reply_key(const Message& m);

}  // namespace scrubplan::robot
