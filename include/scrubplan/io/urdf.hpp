// scrubplan/io/urdf.hpp — a serial chain from a URDF robot description (compiled:
// scrubplan::io, read with tinyxml2).
//
// What is read: <robot name>, every <link name>, and every <joint name type> with its <parent
// link>, <child link>, <origin xyz rpy> (default 0; R = Rz(yaw)·Ry(pitch)·Rx(roll), the URDF
// convention), <axis xyz> (default 1 0 0, normalized) and <limit lower upper velocity>.
// Everything else (inertia, geometry, transmissions, gazebo tags) is ignored.
//
// The chain runs from `base_link` to `tip_link` (UrdfOptions; by default the root of the tree
// and its only leaf). On the way, `revolute` joints (which need a <limit> with a velocity > 0
// and lower ≤ upper) and `continuous` joints (limits ±∞, speed from <limit velocity> if given)
// become chain joints; `fixed` joints are folded into the next joint's origin, or into
// last_T_flange after the last moving joint. A prismatic, planar or floating joint, or a
// <mimic>, on the chain is an error (elsewhere in the tree they are ignored).
//
// Errors (a Result naming the source, the element and its line): not XML, no <robot>, a
// duplicate or nameless link or joint, a joint naming an unknown link, a link with two parent
// joints, a cycle, no or several roots or leaves when the option is left empty, a tip that is
// not below the base, a number that is not finite, a zero axis, missing or bad limits, no
// moving joint on the chain.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "scrubplan/arm/kinematics.hpp"
#include "scrubplan/io/result.hpp"

namespace scrubplan::io {

/// Which part of the tree becomes the chain (empty = the default described above).
struct UrdfOptions {
  std::string base_link;
  std::string tip_link;
};

/// The chain read from a URDF, and the names along it.
struct UrdfChain {
  std::string robot_name;
  /// base_link() and flange_link() are the chosen base and tip links; joint names are the
  /// URDF's; fixed joints are folded (see the file comment).
  SerialChain<double> chain;
  /// Every link from base to tip, fixed ones included.
  std::vector<std::string> links;
};

/// Parses URDF text held in memory (the fuzzer entry point); `source` names it in errors.
Result<UrdfChain> parse_urdf(std::string_view text, std::string_view source,
                             const UrdfOptions& options = {});

/// Reads a URDF file; errors name the path.
Result<UrdfChain> read_urdf(const std::string& path, const UrdfOptions& options = {});

}  // namespace scrubplan::io
