// src/robot/live_tracking.cpp — see scrubplan/robot/live_tracking.hpp.
#include "scrubplan/robot/live_tracking.hpp"

#include <algorithm>
#include <thread>
#include <utility>

#include "scrubplan/robot/simulator.hpp"

namespace scrubplan::robot {

void LiveError::drain(SpscQueue<LiveSample>& queue, const Arm<double>& arm,
                      const Pose3<double>& tool) {
  LiveSample s;
  while (queue.try_pop(s)) {
    // A value, not an expression: the pose it is read from is a temporary.
    const auto tcp = [&](const Joints& j) -> Eigen::Vector3d {
      return (arm.forward(Eigen::VectorXd(j)) * tool).translation();
    };
    last = (tcp(s.executed) - tcp(s.planned)).norm();
    max = std::max(max, last);
    ++samples;
  }
}

std::optional<TrackingReport> live_tracking(const RealtimeReceiver& push,
                                            std::chrono::steady_clock::time_point first_frame,
                                            const Arm<double>& arm, const Pose3<double>& tool,
                                            const std::vector<Joints>& planned, double period) {
  std::vector<Joints> q;
  std::vector<double> t;
  for (const auto& s : push.log()) {
    if (s.received < first_frame) continue;
    q.push_back(s.q);
    t.push_back(std::chrono::duration<double>(s.received - first_frame).count());
  }
  if (q.empty() || planned.empty()) return std::nullopt;
  const auto forward = [&arm](const auto& x) { return arm.forward(x); };
  TimeAlignOptions ao;
  ao.clock_offset = 0.0;  // received times are on the sink's clock: setpoint k at k · period
  return TrackingReport{tcp_path_deviation(forward, tool, planned, q),
                        tcp_time_aligned_deviation(forward, tool, planned, period, t, q, ao),
                        q.size()};
}

Result<std::optional<TrackingReport>> sim_log_tracking(const std::string& path,
                                                       const Arm<double>& arm,
                                                       const Pose3<double>& tool,
                                                       const std::vector<Joints>& planned,
                                                       double period) {
  std::optional<std::vector<ExecRecord>> log;
  // The simulator flushes on close: up to 10 s (a loaded machine writes 10^4 rows slowly).
  for (int attempt = 0; attempt < 200 && !log; ++attempt) {
    auto r = read_exec_log(path);
    if (r.ok() && !r->empty() && r->back().mode != "canfd") log = std::move(r).value();
    if (!log) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (!log) {
    auto r = read_exec_log(path);
    if (!r.ok()) return r.status();
    log = std::move(r).value();
  }
  const auto executed = streamed_joints(*log);
  if (executed.empty() || planned.empty()) return std::optional<TrackingReport>();
  std::vector<double> executed_t;  // the same pass-through ticks' times
  for (const auto& e : *log) {
    if (e.mode == "canfd") executed_t.push_back(e.t);
  }
  // The planned TCP from the streamed joints, after the run (not on the producer's path).
  const auto forward = [&arm](const auto& q) { return arm.forward(q); };
  return std::optional<TrackingReport>(TrackingReport{
      tcp_path_deviation(forward, tool, planned, executed),
      tcp_time_aligned_deviation(forward, tool, planned, period, executed_t, executed),
      executed.size()});
}

}  // namespace scrubplan::robot
