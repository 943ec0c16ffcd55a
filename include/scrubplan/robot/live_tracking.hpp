// scrubplan/robot/live_tracking.hpp — how closely the arm followed the plan, measured from what
// the arm reports (compiled: scrubplan::robot):
//   * live, as the run goes: each realtime-push datagram's executed joints and the planned ones
//     of its instant (ClientSink::on_live_sample), handed through a lock-free queue to a thread
//     that runs the forward kinematics (LiveError: the TCP distance, the lag included);
//   * after the run, from the push's log (live_tracking(): on a real arm as in the simulator) or
//     from the simulator's executed-motion log (sim_log_tracking(), rm65-sim --log): the TCP's
//     distance from the planned path, and from the setpoint of the same instant
//     (plan/tracking.hpp).
#pragma once

#include <chrono>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/frames/pose.hpp"
#include "scrubplan/plan/tracking.hpp"
#include "scrubplan/realtime/spsc_queue.hpp"
#include "scrubplan/robot/realtime_push.hpp"
#include "scrubplan/robot/status.hpp"
#include "scrubplan/robot/wire.hpp"

namespace scrubplan::robot {

/// One live sample: a datagram's executed joints and the planned ones of its instant (rad).
struct LiveSample {
  Joints executed = Joints::Zero();
  Joints planned = Joints::Zero();
};

/// The live tracking error so far: the TCP (flange · tool) distance of each sample, executed
/// against planned (m).
struct LiveError {
  double last = 0, max = 0;
  std::size_t samples = 0;
  /// Takes every sample queued so far (the consumer side of `queue`).
  void drain(SpscQueue<LiveSample>& queue, const Arm<double>& arm, const Pose3<double>& tool);
};

/// The tracking error of a run, after it: from the planned path and in time.
struct TrackingReport {
  PathDeviation<double> path;
  TimeAlignedDeviation<double> timed;
  std::size_t samples = 0;  ///< executed states compared
};

/// From the realtime push's log: every datagram received from `first_frame` (the first
/// pass-through frame's send time, ClientSink::first_frame_time()) on, its receive time on the
/// planned setpoints' clock (setpoint k at k · period). nullopt when there is none.
std::optional<TrackingReport> live_tracking(const RealtimeReceiver& push,
                                            std::chrono::steady_clock::time_point first_frame,
                                            const Arm<double>& arm, const Pose3<double>& tool,
                                            const std::vector<Joints>& planned, double period);

/// From the simulator's executed-motion CSV (rm65-sim --log): read when the simulator has
/// flushed it (up to 10 s of retries: it flushes when the client disconnects), the pass-through
/// ticks compared. nullopt when the log has no pass-through tick; a log that cannot be read is
/// the Status.
Result<std::optional<TrackingReport>> sim_log_tracking(const std::string& path,
                                                       const Arm<double>& arm,
                                                       const Pose3<double>& tool,
                                                       const std::vector<Joints>& planned,
                                                       double period);

}  // namespace scrubplan::robot
