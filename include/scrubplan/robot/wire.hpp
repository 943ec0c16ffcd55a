// scrubplan/robot/wire.hpp — RM-65 wire units ↔ SI, at the protocol boundary only.
//
// Every value on the RM-65 JSON wire is an integer (FACTS.md §3.2):
//   joint angles  0.001°          (10.1° → 10100)
//   positions     0.001 mm = 1 µm (0.1 m → 100000)
//   Euler angles  0.001 rad       (0.4 rad → 400), roll-pitch-yaw, R = Rz(yaw)·Ry(pitch)·Rx(roll)
//   quaternions   1e-6            (0.4 → 400000)
//   payload       g               (5 kg → 5000)
// The library above this boundary speaks SI only (rad, m, kg). Encoding rounds to the nearest
// wire unit, so a round trip SI → wire → SI is exact to half a unit: 0.5 m° = 8.7e-6 rad for
// joints, 0.5 µm for positions, 0.5 mrad for Euler angles (the controller's own resolution).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>

#include "scrubplan/error.hpp"
#include "scrubplan/frames/pose.hpp"
#include "scrubplan/math.hpp"

namespace scrubplan::robot {

/// Six joint angles, radians (SI). Index i is joint i+1.
using Joints = Eigen::Matrix<double, 6, 1>;

namespace wire {

using scrubplan::kPi;  // wire::kPi: the library's one π (scrubplan/math.hpp)
/// One wire unit of a joint angle (0.001°) in radians.
inline constexpr double kJointUnit = kPi / 180.0 / 1000.0;
/// One wire unit of a position (0.001 mm) in metres.
inline constexpr double kPositionUnit = 1e-6;
/// One wire unit of an Euler angle (0.001 rad) in radians.
inline constexpr double kEulerUnit = 1e-3;
/// One wire unit of a quaternion component.
inline constexpr double kQuatUnit = 1e-6;
/// One wire unit of a payload (g) in kg.
inline constexpr double kPayloadUnit = 1e-3;
/// One wire unit of a joint speed limit (0.001 RPM, get_joint_max_speed) in rad/s; of a joint
/// acceleration limit (0.001 RPM/s, get_joint_max_acc) in rad/s².
inline constexpr double kJointSpeedUnit = 2.0 * kPi / 60.0 * 1e-3;
inline constexpr double kJointAccelUnit = kJointSpeedUnit;
/// One wire unit of the realtime push's joint_speed (0.01 RPM: RealMan's udpConfig and the
/// SDK's rm_joint_status_t; a newer page says 0.02 RPM, docs/PROTOCOL.md §3.4) in rad/s.
inline constexpr double kPushJointSpeedUnit = 2.0 * kPi / 60.0 * 1e-2;
/// Wire integers must fit a signed 32-bit value (the controller's C structs use int).
inline constexpr std::int64_t kMaxWire = 2147483647;

/// `si / unit` rounded to the nearest integer.
/// @throws Error if `si` is not finite or the result does not fit a 32-bit integer.
inline std::int64_t to_wire(double si, double unit) {
  detail::require(std::isfinite(si), "robot::wire: value must be finite, got ", si);
  const double w = std::round(si / unit);
  detail::require(std::abs(w) <= static_cast<double>(kMaxWire),
                  "robot::wire: value out of the 32-bit wire range: ", si);
  return static_cast<std::int64_t>(w);
}
inline double from_wire(std::int64_t w, double unit) {
  return static_cast<double>(w) * unit;
}

using WireJoints = std::array<std::int64_t, 6>;
using WirePose = std::array<std::int64_t, 6>;  ///< x, y, z (µm), rx, ry, rz (mrad)

/// Joints (rad) → 0.001° integers. @throws Error on a non-finite angle.
inline WireJoints joints_to_wire(const Joints& q) {
  WireJoints w{};
  for (int i = 0; i < 6; ++i) w[static_cast<std::size_t>(i)] = to_wire(q[i], kJointUnit);
  return w;
}
/// 0.001° integers → joints (rad).
inline Joints joints_from_wire(const WireJoints& w) {
  Joints q;
  for (int i = 0; i < 6; ++i) q[i] = from_wire(w[static_cast<std::size_t>(i)], kJointUnit);
  return q;
}

/// A pose (metres, rotation) → [x, y, z] in µm and [rx, ry, rz] roll-pitch-yaw in mrad.
/// @pre the pose is rigid. @throws Error otherwise or on non-finite values.
inline WirePose pose_to_wire(const Pose3d& a_T_b) {
  const XyzRpy<double> v = pose_to_xyz_rpy<double>(a_T_b);
  WirePose w{};
  for (int i = 0; i < 3; ++i) w[static_cast<std::size_t>(i)] = to_wire(v[i], kPositionUnit);
  for (int i = 3; i < 6; ++i) w[static_cast<std::size_t>(i)] = to_wire(v[i], kEulerUnit);
  return w;
}
/// [x, y, z] µm + [rx, ry, rz] mrad → (x, y, z, roll, pitch, yaw) in m and rad.
inline XyzRpy<double> xyzrpy_from_wire(const WirePose& w) {
  XyzRpy<double> v;
  for (int i = 0; i < 3; ++i) v[i] = from_wire(w[static_cast<std::size_t>(i)], kPositionUnit);
  for (int i = 3; i < 6; ++i) v[i] = from_wire(w[static_cast<std::size_t>(i)], kEulerUnit);
  return v;
}
/// [x, y, z] µm + [rx, ry, rz] mrad → the pose.
inline Pose3d pose_from_wire(const WirePose& w) {
  return pose_from_xyz_rpy<double>(xyzrpy_from_wire(w));
}

}  // namespace wire
}  // namespace scrubplan::robot
