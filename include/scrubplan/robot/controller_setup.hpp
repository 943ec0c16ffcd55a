// scrubplan/robot/controller_setup.hpp — what a scrubbing run takes from the controller before it
// plans (compiled: scrubplan::robot): the controller read at connect (controller_info.hpp) and
// applied — the generation (unless forced), the tighter of the model's and the controller's joint
// limits, the work frame (a frame other than the base refused unless the camera pose is given in
// it, then applied to base_T_camera), the tool frame (compared with the brush, or set) — each
// step as one line of text for the user; and the UDP realtime push aimed at a receiver on this
// host (3rd generation).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "scrubplan/arm/timing.hpp"
#include "scrubplan/frames/pose.hpp"
#include "scrubplan/robot/client.hpp"
#include "scrubplan/robot/controller_info.hpp"
#include "scrubplan/robot/endpoint.hpp"
#include "scrubplan/robot/realtime_push.hpp"
#include "scrubplan/robot/status.hpp"

namespace scrubplan::robot {

struct ControllerSetupOptions {
  int generation = 0;                 ///< 0: the controller's (found); 2 or 3: forced
  bool camera_in_work_frame = false;  ///< base_T_camera is given in the current work frame
  std::string tool_frame;             ///< set and select a tool frame of this name ("" no)
};

/// What setup_controller() found and did.
struct ControllerSetup {
  ControllerInfo info;
  /// One line per finding, for the user ("controller RM65-BI V1.7.5, generation 3 (found); …",
  /// "limits differ        J2 upper …", …), in order.
  std::vector<std::string> notes;
  /// The limits to plan within when the controller's are tighter than the model's.
  std::optional<ArmLimits<double>> limits;
  /// Why the run must not go on (a work frame other than the base without
  /// camera_in_work_frame); nothing was changed on the controller then.
  std::optional<std::string> refused;
};

/// Reads the controller (read_controller_info) and applies it (see the file comment):
/// `base_T_camera` becomes base_T_work · base_T_camera with camera_in_work_frame on a non-base
/// work frame; `flange_T_tool` is the brush (compared or set). A failed query or tool-frame
/// command is the Status.
Result<ControllerSetup> setup_controller(Client& client, const ControllerSetupOptions& options,
                                         const ArmLimits<double>& model_limits,
                                         Pose3<double>& base_T_camera,
                                         const Pose3<double>& flange_T_tool);

/// The controller's realtime push aimed at a receiver on this host (an ephemeral port on the
/// link's local address, datagrams only from `controller`'s host), every 5 ms. A failure (the
/// local address unknown, the socket, the controller's refusal) is the Status: the caller then
/// watches the arm by state polling only.
Result<RealtimeReceiver> aim_realtime_push(Client& client, const Endpoint& controller);

}  // namespace scrubplan::robot
