// src/robot/controller_setup.cpp — see scrubplan/robot/controller_setup.hpp.
#include "scrubplan/robot/controller_setup.hpp"

#include <cstdio>
#include <utility>

namespace scrubplan::robot {
namespace {

template <typename... Args>
std::string line(const char* format, Args... args) {
  char buf[512];
  std::snprintf(buf, sizeof buf, format, args...);
  return buf;
}

void note_controller(ControllerSetup& s, bool forced) {
  const ControllerInfo& info = s.info;
  s.notes.push_back(
      line("controller %s %s, generation %d%s; work frame '%s', tool frame '%s', installed at %g, "
           "%g, %g deg",
           info.product.empty() ? "(model not named)" : info.product.c_str(),
           info.controller_version.c_str(), info.generation, forced ? "" : " (found)",
           info.work_frame.c_str(), info.tool.name.c_str(), info.install_pose_deg[0],
           info.install_pose_deg[1], info.install_pose_deg[2]));
  if (!info.install_pose_deg.isZero()) {
    s.notes.push_back(
        line("installation        %g, %g, %g deg: the controller's gravity and collision model; "
             "the plan is in the arm's base frame (--base-T-camera), not changed",
             info.install_pose_deg[0], info.install_pose_deg[1], info.install_pose_deg[2]));
  }
  for (const auto& q : info.unanswered) {
    s.notes.push_back(
        line("not answered        %s (older firmware?): its defaults assumed", q.c_str()));
  }
}

void apply_limits(ControllerSetup& s, const ArmLimits<double>& L) {
  const auto t = tighter_limits(Joints(L.lower), Joints(L.upper), Joints(L.max_speed), s.info);
  for (const auto& d : t.differences) s.notes.push_back("limits differ       " + d);
  if (t.differences.empty()) return;
  Eigen::VectorXd accel = L.max_accel;
  if (s.info.max_accel) accel = accel.cwiseMin(Eigen::VectorXd(*s.info.max_accel));
  s.limits = ArmLimits<double>{Eigen::VectorXd(t.lower), Eigen::VectorXd(t.upper),
                               Eigen::VectorXd(t.max_speed), accel};
  s.notes.emplace_back(
      "limits              planning within the tighter of the model's and the controller's");
}

Status apply_tool(ControllerSetup& s, Client& client, const std::string& name,
                  const Pose3<double>& tool) {
  if (!name.empty()) {
    if (auto st = client.set_manual_tool_frame(name, tool, 0.0, Eigen::Vector3d::Zero()); !st.ok())
      return st;
    if (auto st = client.change_tool_frame(name); !st.ok()) return st;
    s.notes.push_back(line("tool frame          '%s' set to the brush (%.4f m along the flange z)",
                           name.c_str(), tool.translation().z()));
  } else if ((s.info.tool.flange_T_tool.translation() - tool.translation()).norm() > 1e-3) {
    s.notes.push_back(
        line("tool frame          the controller's '%s' is %.4f m from the flange, the brush "
             "%.4f m: the arm's reported poses are of its tool (joints are streamed, so the "
             "motion is not affected; --set-tool-frame NAME sets the brush)",
             s.info.tool.name.c_str(), s.info.tool.flange_T_tool.translation().norm(),
             tool.translation().norm()));
  }
  return Status::success();
}

}  // namespace

Result<ControllerSetup> setup_controller(Client& client, const ControllerSetupOptions& o,
                                         const ArmLimits<double>& model_limits,
                                         Pose3<double>& base_T_camera,
                                         const Pose3<double>& flange_T_tool) {
  auto r = read_controller_info(client);
  if (!r.ok()) return r.status();
  ControllerSetup s;
  s.info = std::move(r).value();
  note_controller(s, o.generation != 0);
  if (o.generation != 0 && o.generation != s.info.generation) {
    s.notes.push_back(line("generation          --generation %d overrides the controller's %d",
                           o.generation, s.info.generation));
    client.set_generation(o.generation);
  }
  apply_limits(s, model_limits);
  if (!s.info.work_frame_is_base()) {
    if (!o.camera_in_work_frame) {
      s.refused = "the controller's work frame '" + s.info.work_frame +
                  "' is not its base frame: scrubplan plans in the base frame; select the base "
                  "work frame on the controller, or pass --camera-in-work-frame if "
                  "--base-T-camera is given in '" +
                  s.info.work_frame + "'";
      return s;
    }
    base_T_camera = s.info.base_T_work * base_T_camera;
    s.notes.push_back(line("work frame          base_T_camera = base_T_work('%s') * the given pose",
                           s.info.work_frame.c_str()));
  }
  if (auto st = apply_tool(s, client, o.tool_frame, flange_T_tool); !st.ok()) return st;
  return s;
}

Result<RealtimeReceiver> aim_realtime_push(Client& client, const Endpoint& controller) {
  const auto local = client.local_address();
  if (!local) {
    return Status::failure(StatusCode::not_connected, "this host's address on the link is unknown");
  }
  auto rx = RealtimeReceiver::open(*local, 0, controller.host);
  if (!rx.ok()) return rx.status();
  if (const auto s = set_realtime_push(client, *local, rx.value().port(), 1); !s.ok()) return s;
  return std::move(rx).value();
}

}  // namespace scrubplan::robot
