// scrubplan/robot/start_move.hpp — the planned move to a scrubbing plan's first setpoint made
// safe (ClientSink's move to the start, robot/stream_sink.hpp): by a via point lifted off the
// skin along the tool axis, every leg's joint-space line clear of everything the camera saw.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/arm/clearance.hpp"
#include "scrubplan/arm/timing.hpp"
#include "scrubplan/frames/pose.hpp"
#include "scrubplan/robot/stream_sink.hpp"

namespace scrubplan::robot {

/// Sets `sink.start_via` (the first setpoint's flange lifted 100 mm — or 70, 50, 30 — back along
/// its tool axis, Arm::lifted: the last leg a short move towards the skin, not a swing across
/// it) and, when `timing.clearance` is enabled, `sink.check_start_move` (each leg's joint-space
/// line keeps the clearance from the whole observed `camera_cloud` — the brush, tool body, wrist
/// and forearm — except that the brush may touch the plan's first contact point within the
/// press; the map is built at the first check, on the streaming thread). `first_contact` gives
/// that point once the planner knows it (SegmentedPlanner::first_contact(): written before the
/// first setpoint). Keeps references to `arm` and `camera_cloud`.
template <typename Source>
void guard_start_move(StreamSinkOptions& sink, const Arm<double>& arm,
                      const TimingOptions<double>& timing, const Source& camera_cloud,
                      const Pose3<double>& base_T_camera,
                      std::function<std::optional<Eigen::Vector3d>()> first_contact) {
  sink.start_via = [&arm](const Joints& q) -> std::optional<Joints> {
    const auto via = arm.lifted(Eigen::VectorXd(q), {0.10, 0.07, 0.05, 0.03});
    if (!via) return std::nullopt;
    return Joints(*via);
  };
  if (!timing.clearance.enabled) return;
  auto map = std::make_shared<std::optional<ClearanceMap<double>>>();
  sink.check_start_move = [map, &arm, &camera_cloud, base_T_camera, timing,
                           first_contact = std::move(first_contact)](
                              const Joints& from, const Joints& q) -> std::optional<std::string> {
    if (!*map) *map = ClearanceMap<double>::build(camera_cloud, base_T_camera, timing.clearance);
    const auto forward = [&arm](const Eigen::VectorXd& x) { return arm.forward(x); };
    const auto target = first_contact();
    const auto chk = check_joint_move<double>(
        **map, Eigen::VectorXd(from), Eigen::VectorXd(q), forward, arm.forearm_fn(),
        timing.tool.tool_length, timing.clearance, target ? &*target : nullptr, 0.005,
        timing.tool.press_depth);  // the brush may touch its target within the press
    if (chk.ok) return std::nullopt;
    return chk.message;
  };
}

}  // namespace scrubplan::robot
