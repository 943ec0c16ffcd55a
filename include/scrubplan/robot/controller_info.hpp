// scrubplan/robot/controller_info.hpp — what an RM-65 controller tells a careful client at
// connect, read the way RealMan's own SDK reads it (docs/PROTOCOL.md §2, the formats and their
// sources in §3.4).
//
// read_controller_info() sends RealMan's connect queries (get_arm_software_info, then
// get_realtime_push on the 3rd generation, get_current_work_frame, get_current_tool_frame,
// get_install_pose, get_joint_min_pos / _max_pos / _max_acc / _max_speed) and decodes each reply
// into SI (rad, rad/s, rad/s², m). The generation is the controller's: a get_arm_software_info
// reply that names the model (Product_version, "仅第三代机械臂支持") is a 3rd generation, one
// without it a 2nd; no reply at all (the link then closes, as after any reply timeout) is tried
// once more with the 2nd generation's get_arm_software_version after a reconnect. The client is
// switched to the generation found.
//
// tighter_limits() gives a planner the tighter of its model's limits and the controller's, and
// says where they differ. A work frame other than the base moves every pose on the wire; a
// client that plans in the base frame must either refuse it or apply it (see scrubplan-run).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "scrubplan/frames/pose.hpp"
#include "scrubplan/robot/protocol.hpp"
#include "scrubplan/robot/status.hpp"
#include "scrubplan/robot/wire.hpp"

namespace scrubplan::robot {

class Client;

/// The UDP realtime push's configuration (get_realtime_push / set_realtime_push): every
/// `cycle` × 5 ms, a JSON datagram of the arm's state to ip:port.
struct RealtimePushConfig {
  bool enable = true;
  int cycle = 1;              ///< × 5 ms, 1..100
  std::uint16_t port = 8089;  ///< the controller's documented default
  std::string ip = "127.0.0.1";
  int force_coordinate = -1;       ///< −1: no force sensor (the key absent)
  bool joint_speed = true;         ///< custom.joint_speed: "joint_speed" in joint_status
  bool arm_current_status = true;  ///< custom.arm_current_status
  bool lift_state = false, expand_state = false, hand_state = false, aloha_state = false;
  double period() const { return 0.005 * cycle; }  ///< s
};

/// What the controller reported at connect, in SI.
struct ControllerInfo {
  int generation = 3;
  std::string product;                ///< Product_version ("RM65-BI"); "" on a 2nd generation
  std::string controller_version;     ///< ctrl_info.version ("V1.7.5"); "" when not reported
  Joints lower = Joints::Zero();      ///< rad (get_joint_min_pos)
  Joints upper = Joints::Zero();      ///< rad (get_joint_max_pos)
  Joints max_speed = Joints::Zero();  ///< rad/s (get_joint_max_speed, 0.001 RPM on the wire)
  std::optional<Joints> max_accel;    ///< rad/s² (get_joint_max_acc), when answered
  std::string work_frame;             ///< its name ("Base", "World", …)
  Pose3d base_T_work = Pose3d::Identity();
  Eigen::Vector3d install_pose_deg = Eigen::Vector3d::Zero();  ///< whole degrees, x y z
  ToolFrame tool;                                              ///< the current tool frame
  std::optional<RealtimePushConfig> push;                      ///< 3rd generation, when answered
  /// The optional queries the controller did not answer (get_realtime_push,
  /// get_current_work_frame, get_install_pose, get_joint_max_acc): their fields keep the
  /// defaults above (the work frame: the base, named "").
  std::vector<std::string> unanswered;
  /// True when the work frame is the base (within 1 µm and 1 mrad: the wire's resolution).
  bool work_frame_is_base() const;
};

// ---- decoders of the connect replies (pure; a protocol Status names what is wrong) ----
struct SoftwareInfo {
  std::string product;  ///< "" when the reply names no model (a 2nd generation)
  std::string controller_version;
};
Result<SoftwareInfo> decode_software_info(std::string_view json_text);
Result<RealtimePushConfig> decode_realtime_push_config(std::string_view json_text);
/// get_joint_min_pos / get_joint_max_pos (0.001° → rad), get_joint_max_speed (0.001 RPM →
/// rad/s), get_joint_max_acc (0.001 RPM/s → rad/s²): `state` and `key` name the reply.
Result<Joints> decode_joint_array(std::string_view json_text, const std::string& state,
                                  const std::string& key, double unit);
/// get_current_work_frame: its name and base_T_work.
Result<std::pair<std::string, Pose3d>> decode_work_frame(std::string_view json_text);
/// get_install_pose: whole degrees.
Result<Eigen::Vector3d> decode_install_pose(std::string_view json_text);

/// Sends the connect queries (file comment) on a connected client, switches the client to the
/// controller's generation, and returns what it said. Required: the software info (or the 2nd
/// generation's version), the tool frame, the joint limits and speeds — one not answered
/// (its reply timeout, the link then closed) is a status naming it. The others are optional
/// (older firmware may not know them): unanswered, the link is re-dialed and the query listed in
/// ControllerInfo::unanswered. A malformed reply is always a status.
Result<ControllerInfo> read_controller_info(Client& client);

/// set_realtime_push with every field of `push` (enable, cycle, port, ip, the custom flags;
/// force_coordinate when ≥ 0). A refusal (state false) is a controller status.
/// @throws Error if push.cycle ∉ [1, 100] or push.port is 0.
Status set_realtime_push(Client& client, const RealtimePushConfig& push);
/// The push to ip:port every cycle × 5 ms, with joint speeds and the arm's status.
Status set_realtime_push(Client& client, const std::string& ip, std::uint16_t port, int cycle);

/// The tighter of a model's limits and the controller's (per joint: the larger lower, the
/// smaller upper and max_speed), and one line per joint and quantity where they differ by more
/// than the wire's resolution.
struct LimitsCheck {
  Joints lower, upper, max_speed;
  std::vector<std::string> differences;
};
LimitsCheck tighter_limits(const Joints& model_lower, const Joints& model_upper,
                           const Joints& model_speed, const ControllerInfo& info);

}  // namespace scrubplan::robot
