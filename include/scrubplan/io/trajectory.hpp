// scrubplan/io/trajectory.hpp — the planned tool path as CSV and JSON (compiled: scrubplan::io).
//
// traj.csv: header `line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz`, one row per sample
// with a commanded pose: the scan line and sample index, the arc length s along the line (m),
// the contact point on the skin (base frame, m), the unit outward normal there (toward the
// camera), the tool RPY (rad; R = Rz(yaw)·Ry(pitch)·Rx(roll); the tool z axis is K = −n as
// commanded) and the flange position (m). Numbers in the shortest form that reads back exactly.
//
// traj.json: {"format": "scrubplan-trajectory", "version": 1, "summary": {...},
//             "lines": [{"line": i, "level": ..., "reversed": bool, "length": m,
//                        "interpolation_error_max": m, "updates": n, "held": n,
//                        "max_axis_error": rad,
//                        "samples": [{"index", "s", "point", "normal", "rpy", "flange",
//                                     "base_T_flange": 4×4 rows}, ...]}, ...]}
//
// With joints (scrubplan-plan --robot): one row per setpoint at the controller period, header
// `line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz,t,phase,press,q1,…,qN`: the same first
// columns (s is the path parameter σ from the start of the motion; x, y, z the tool-frame
// origin — the contact point while scrubbing; n = −K as commanded; RPY of the tool frame), then
// the time t (s), the phase (scrub, approach, retreat, travel), the press depth (m; negative in
// the air) and the joints (rad).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "scrubplan/arm/timing.hpp"
#include "scrubplan/io/result.hpp"
#include "scrubplan/plan/plan.hpp"

namespace scrubplan::io {

/// One row of traj.csv.
struct TrajectoryRow {
  std::size_t line = 0, index = 0;
  double s = 0;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();
  Eigen::Vector3d flange = Eigen::Vector3d::Zero();
};

/// The rows of a plan (samples with a commanded pose, line by line).
std::vector<TrajectoryRow> trajectory_rows(const Plan<double>& plan);

/// The traj.csv text of `rows`.
std::string format_trajectory_csv(const std::vector<TrajectoryRow>& rows);
/// Writes traj.csv.
Status write_trajectory_csv(const std::string& path, const Plan<double>& plan);
/// Parses traj.csv text (the fuzzer entry); errors name `source` and the line.
Result<std::vector<TrajectoryRow>> parse_trajectory_csv(std::string_view text,
                                                        std::string_view source);
/// Reads traj.csv.
Result<std::vector<TrajectoryRow>> read_trajectory_csv(const std::string& path);

/// One row of a joint-setpoint traj.csv.
struct SetpointRow {
  TrajectoryRow pose;  ///< line, index, s = σ, tool origin, −K, tool RPY, flange position
  double t = 0;
  Phase phase = Phase::scrub;
  double press = 0;
  Eigen::VectorXd q;
};

/// The rows of a joint trajectory; `flange_T_tool` places the tool frame on the flange.
std::vector<SetpointRow> setpoint_rows(const JointTrajectory<double>& trajectory,
                                       const Pose3d& flange_T_tool);
/// The joint-setpoint traj.csv text of `rows` (all rows must have the same number of joints).
std::string format_setpoint_csv(const std::vector<SetpointRow>& rows);
/// Parses a joint-setpoint traj.csv (the fuzzer entry); errors name `source` and the line.
Result<std::vector<SetpointRow>> parse_setpoint_csv(std::string_view text, std::string_view source);
/// Reads a joint-setpoint traj.csv.
Result<std::vector<SetpointRow>> read_setpoint_csv(const std::string& path);

/// The traj.json text of a plan.
std::string format_trajectory_json(const Plan<double>& plan);
/// Writes traj.json.
Status write_trajectory_json(const std::string& path, const Plan<double>& plan);

}  // namespace scrubplan::io
