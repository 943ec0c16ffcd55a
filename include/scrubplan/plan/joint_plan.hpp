// scrubplan/plan/joint_plan.hpp — a whole frame's plan to joint setpoints in one call: what
// scrubplan-plan --robot and scrubplan-run's plan-everything-first baseline do (the segmented
// planner, plan/segmented_plan.hpp, does the same line by line).
//
//   1. trim_to_reach(): the line ends the arm cannot reach (IK, at the press and at the standoff)
//      are cut off; nothing left → unreachable, no timing;
//   2. Arm::start_candidates(): every IK branch of the first standoff pose is a start; the one
//      that follows the whole back with the smallest largest joint step is kept;
//   3. time_parameterize(): pieces where the arm cannot follow a line, joint-space travels timed
//      by the forward kinematics where the branch changes, every motion clear of `scene`
//      (the whole observed cloud, not only the region) for the brush, tool body, wrist and
//      forearm (docs/TIMING.md).
#pragma once

#include <string>
#include <vector>

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/arm/clearance.hpp"
#include "scrubplan/arm/timing.hpp"
#include "scrubplan/frames/tool_frame.hpp"

namespace scrubplan {

/// What plan_joints() did: the trim and the motion (its status and message say why not ok).
template <typename Scalar>
struct JointPlan {
  ReachTrims trims;
  JointTrajectory<Scalar> trajectory;
  bool ok() const { return trajectory.ok(); }
};

/// The joint setpoints of `frames` (base frame, as plan_frame() returns them; trimmed in place)
/// for `arm` with timing `to`, clear of `scene` (nullptr or empty: no scene check). A plan with
/// no sample within reach after the trim is `unreachable` ("no line within the arm's reach: …").
/// @throws scrubplan::Error on invalid options (time_parameterize()).
template <typename Scalar>
JointPlan<Scalar> plan_joints(std::vector<PathFrames<Scalar>>& frames, const Arm<Scalar>& arm,
                              const TimingOptions<Scalar>& to,
                              const ClearanceMap<Scalar>* scene = nullptr) {
  JointPlan<Scalar> out;
  out.trims = trim_to_reach(frames, arm.ik(), to);
  if (out.trims.posed == 0) {
    out.trajectory.status = TimingStatus::unreachable;
    out.trajectory.message = "no line within the arm's reach: every sample of " +
                             std::to_string(out.trims.lines) + " lines trimmed (" +
                             std::to_string(out.trims.samples) + " samples)";
    return out;
  }
  const auto starts = arm.start_candidates(frames, to.standoff, to.tool.tool_length);
  const auto forward = [&arm](const Eigen::VectorX<Scalar>& q) { return arm.forward(q); };
  out.trajectory = time_parameterize(frames, arm.ik(), arm.limits(), to, starts, forward,
                                     SceneClearance<Scalar>{scene, arm.forearm_fn()});
  return out;
}

}  // namespace scrubplan
