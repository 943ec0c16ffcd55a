// scrubplan/robot/simulator.hpp — a loopback simulator of the RM-65 controller (rm65-sim).
//
// SimCore is the controller without sockets: it takes framed JSON commands with their arrival
// time and returns the replies, and advances the arm in fixed ticks (deterministic, virtual time:
// the model tests drive it directly). SimServer puts it behind a TCP listener on loopback and adds
// the injectable faults. The protocol subset, the motion model and the faults are documented in
// docs/PROTOCOL.md; the facts behind them are FACTS.md §3–§5.
//
// Motion model (SI inside; wire units only in the JSON):
//   movej  joint-space straight line, one trapezoidal profile for all joints: the path speed is
//          the largest at which no joint exceeds v% of its max speed, the acceleration is
//          `accel_per_speed` (s⁻¹) times that speed (max joint acceleration is not documented).
//   movel  straight tool line + slerp, trapezoid at v% of the configured line speed 0.25 m/s and
//          acceleration 1.6 m/s² (and 0.6 rad/s, 4 rad/s² for the rotation; set_arm_init
//          defaults), joints through the IK along the line, slowed so no joint exceeds its speed.
//   Planned moves queue (10 deep on generation 2, 300 on 3); each end pushes
//   current_trajectory_state (true on arrival, false when stopped).
//   movej_canfd / movep_canfd (pass-through, not planned): high follow reaches each setpoint in
//          the interval since the previous one, at most the stream's nominal period (the lower
//          median of the last 8 intervals: a late frame is reached a period after it arrives),
//          a one-period lag, speed-capped; low follow is a first-order lag
//          (`low_follow_time_constant_s`), speed-capped.
//   Errors: targets beyond a joint limit → 0x1002, unreachable → 0x1003 (ack false / arm_err in
//          the 2nd-gen reply / arm_err and err[] in current_arm_state); errors persist until
//          clear_system_err or the next accepted motion command.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "scrubplan/frames/pose.hpp"
#include "scrubplan/robot/arm_model.hpp"
#include "scrubplan/robot/controller_info.hpp"
#include "scrubplan/robot/endpoint.hpp"
#include "scrubplan/robot/status.hpp"
#include "scrubplan/robot/wire.hpp"

namespace scrubplan::robot {

/// Which error fields current_arm_state carries (FACTS.md §3.5).
enum class StateForm {
  err_array,  ///< "err":[...] (WEB / ROS1 V2.6)
  codes,      ///< "arm_err" + "sys_err" (DOCS v3.7.4)
  both,       ///< both (the FACTS.md §3.5 advice; default)
};

/// Injectable faults of SimServer. Messages are counted from 1 over the server's lifetime (all
/// connections), framing errors included. 0 disables a fault. With several clients the faults
/// act on the motion session (see SimServer): drop_after, stall_after, ack_delay_seconds and
/// split_replies on it (before any motion command, or once it has closed: drop and stall on the
/// sender of message N, delays and splits on every session); malformed_reply_at and error_at on
/// message K itself, whoever sent it; the hold stops the whole server.
struct SimFaults {
  std::uint64_t drop_after = 0;    ///< close the link after handling message N (its replies sent)
  std::uint64_t stall_after = 0;   ///< after message N: stop reading and answering
  double stall_seconds = 0.0;      ///< how long a stall lasts; 0 = until the link closes
  double ack_delay_seconds = 0.0;  ///< every reply and push leaves this late (order kept)
  std::uint64_t malformed_reply_at = 0;  ///< the reply to message K is cut in half (+ CRLF)
  /// Message K raises `error_code` instead of executing. It is a hardware fault: it latches,
  /// and every later motion command (planned or pass-through) is refused with it until
  /// clear_system_err — unlike the refusals of FACTS.md §3.5, which the next motion command clears.
  std::uint64_t error_at = 0;
  int error_code = 0x1001;        ///< the code raised at `error_at` (joint comm. error)
  std::size_t split_replies = 0;  ///< write replies in chunks of this many bytes, ≥1 ms apart
  /// After the K-th accepted pass-through frame the server's thread sleeps `hold_seconds`: no
  /// read, no tick, no send — as when the host does not run the simulator's vCPU. Unlike a
  /// stall, the controller it plays goes on: the frames that arrive meanwhile are executed from
  /// the times the kernel received them (see SimServer).
  std::uint64_t hold_after_frame = 0;
  double hold_seconds = 0.0;
  /// Messages with this command get no reply (a controller that does not know it, e.g. older
  /// firmware); "" none.
  std::string ignore_command;
  /// Close the link after handling the first message with this command (its replies sent), as
  /// drop_after does at a message number; "" none.
  std::string drop_on_command;
  /// The realtime push: no datagram after the N-th (the push stops, TCP goes on).
  std::uint64_t push_stop_after = 0;
  /// The realtime push: datagram K is sent cut in half (a truncated datagram).
  std::uint64_t push_truncate_at = 0;
};

/// The simulator's UDP realtime push (set_realtime_push / get_realtime_push; docs/PROTOCOL.md
/// §3.4): every `cycle` × 5 ms, while enabled and a client is connected, SimServer sends the
/// arm's state as one JSON datagram to ip:port. A client may only aim it at a loopback address
/// or at its own address (a simulator must not be made to flood another host).
using RealtimePush = RealtimePushConfig;

/// What the simulated controller says about itself and its set-up at connect (docs/PROTOCOL.md
/// §3.4). The work frame is the frame of every pose on the wire (arm state, movel, movep_canfd,
/// the push's waypoint): base_T_work ≠ identity moves them, as on a real controller.
struct SimControllerInfo {
  std::string product_version;  ///< "" = the arm model's name (RM65-B, RM65-6F)
  /// ctrl_info / plan_info "version": ≥ V1.6.7, the firmware whose "err" arrays RealMan's SDK
  /// 1.1 reads (RM_API2 issues #3 and #6).
  std::string controller_version = "V1.7.5";
  std::string work_frame = "Base";
  Pose3d base_T_work = Pose3d::Identity();
  Eigen::Vector3d install_pose_deg = Eigen::Vector3d::Zero();  ///< set_install_pose x, y, z (°)
};

struct SimConfig {
  int generation = 3;  ///< 2: a joint_state/pose_state reply per pass-through frame; 3: none
  StateForm state_form = StateForm::both;
  std::shared_ptr<const ArmModel> arm;  ///< required
  Joints initial_q = Joints::Zero();    ///< rad
  double tick_s = 0.002;                ///< motion integration step (s)
  double accel_per_speed = 5.0;         ///< joint acceleration = this × speed (s⁻¹), movej
  double line_speed = 0.25;             ///< m/s at v = 100 (movel)
  double line_accel = 1.6;              ///< m/s²
  double angular_speed = 0.6;           ///< rad/s
  double angular_accel = 4.0;           ///< rad/s²
  double low_follow_time_constant_s = 0.05;
  double max_frame_interval_s = 0.1;  ///< high follow: longest interval used to pace one setpoint
  std::size_t max_message_bytes = 16384;
  /// SimServer: clients served at once (≥ 1); a connection beyond it is closed at once and
  /// counted (SimCounters::refused). RealMan documents no bound for the controller (PROTOCOL.md).
  std::size_t max_clients = 8;
  std::string exec_log_path;     ///< CSV of executed motion (t, mode, joints, flange pose); "" none
  std::string command_log_path;  ///< CSV of received motion commands; "" none
  bool keep_logs_in_memory = true;
  std::size_t max_log_records = 2000000;  ///< in-memory bound (oldest kept, later dropped)
  SimFaults faults;
  RealtimePush realtime_push;
  SimControllerInfo info;
};

/// One executed tick: time (s since start), mode ("movej", "movel", "canfd", "stop", "idle"),
/// joints (rad) and base_T_flange of those joints.
struct ExecRecord {
  double t = 0;
  std::string mode;
  Joints q = Joints::Zero();
  Pose3d base_T_flange = Pose3d::Identity();
};

/// Parses an executed-motion log (the CSV SimConfig::exec_log_path writes: t, mode, q1..q6 in
/// rad, x, y, z in m, roll, pitch, yaw in rad). A failure names the source, line and problem.
Result<std::vector<ExecRecord>> parse_exec_log(std::string_view text, std::string_view source);
/// Reads and parses the log at `path` (a status if it cannot be read).
Result<std::vector<ExecRecord>> read_exec_log(const std::string& path);

/// The joints of the log's ticks that followed pass-through setpoints (mode "canfd"), in order:
/// the executed side of a streaming run's tracking error (tcp_path_deviation in plan/tracking.hpp).
inline std::vector<Joints> streamed_joints(const std::vector<ExecRecord>& log) {
  std::vector<Joints> q;
  for (const auto& e : log) {
    if (e.mode == "canfd") q.push_back(e.q);
  }
  return q;
}

/// One received motion command: its message number, name, whether it was accepted, and its
/// joint target (rad; the IK solution for pose commands, zero when none).
struct CommandRecord {
  double t = 0;
  std::uint64_t seq = 0;
  std::string command;
  bool accepted = false;
  int error_code = 0;
  Joints target = Joints::Zero();
};

struct SimCounters {
  std::uint64_t messages = 0;        ///< framed messages handled
  std::uint64_t framing_errors = 0;  ///< garbage / oversize / nesting events
  std::uint64_t malformed = 0;       ///< not JSON, not an object, or without a "command" string
  std::uint64_t bad_arguments = 0;   ///< known command, arguments of the wrong shape
  std::uint64_t unknown = 0;         ///< unknown command names (no reply)
  std::uint64_t connections = 0;     ///< connections served (SimServer)
  std::uint64_t refused = 0;         ///< connections closed at once: max_clients were open
  std::uint64_t pushes = 0;          ///< current_trajectory_state pushes (TCP)
  std::uint64_t udp_pushes = 0;      ///< realtime-push datagrams sent (UDP)
  std::uint64_t udp_errors = 0;      ///< datagrams the kernel refused (sendto failed)
  std::uint64_t pass_through = 0;    ///< movej_canfd / movep_canfd frames accepted
  std::uint64_t late_reads = 0;      ///< frames read ≥ 1 ms after the kernel received them
};

/// One output of SimCore::handle_tagged: a reply to the message handled, or a push
/// (current_trajectory_state: a planned move ended), which SimServer sends to the motion session.
struct SimOutput {
  std::string text;  ///< without CRLF
  bool push = false;
};

/// The controller without sockets. Not thread-safe (SimServer serialises access).
class SimCore {
 public:
  /// @throws Error if config.arm is null, initial_q is outside the limits or a rate ≤ 0.
  explicit SimCore(SimConfig config);
  ~SimCore();
  SimCore(const SimCore&) = delete;
  SimCore& operator=(const SimCore&) = delete;

  /// Handles one framed message received at time t (s, non-decreasing); advances the arm to t
  /// first. `seq` numbers it for the command log; a non-zero `injected_error` makes the message
  /// raise that code instead of executing. Returns the replies and pushes (without CRLF).
  std::vector<std::string> handle(std::string_view message, double t, std::uint64_t seq = 0,
                                  int injected_error = 0);
  /// handle() with each output tagged as reply or push, in the same order; `command` (if not
  /// null) gets the message's command name ("" when it has none). `peer_ip` is the sender's
  /// address (set_realtime_push may aim the push at it; "" = loopback targets only).
  std::vector<SimOutput> handle_tagged(std::string_view message, double t, std::uint64_t seq = 0,
                                       int injected_error = 0, std::string* command = nullptr,
                                       std::string_view peer_ip = {});
  /// Advances the arm to time t (s); returns the pushes (current_trajectory_state).
  std::vector<std::string> advance(double t);

  Joints joints() const;
  Joints joint_speeds() const;  ///< rad/s over the last tick
  Pose3d base_T_flange() const;
  /// The realtime push as configured now (SimConfig::realtime_push, then set_realtime_push).
  const RealtimePush& realtime_push() const;
  /// The push's datagram for the arm's state now (JSON, without the CRLF SimServer appends).
  std::string realtime_datagram() const;
  int arm_error() const;
  bool moving() const;
  std::size_t queued() const;  ///< planned moves not yet finished (the running one included)
  double now() const;
  const SimCounters& counters() const;
  SimCounters& counters();
  const std::vector<ExecRecord>& executed() const;
  const std::vector<CommandRecord>& commands() const;
  const SimConfig& config() const;
  void flush_logs();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// SimCore behind a TCP listener, serving up to SimConfig::max_clients connections at once
/// (more are closed at once and counted), each with its own framing, pending messages and output
/// queue: a new connection never ends another's session, and each reply goes to the connection
/// that asked. All connections share the one arm. The *motion session* is the connection that
/// sent the latest motion command (movej, movel, movej_canfd, movep_canfd, set_arm_stop,
/// set_arm_slow_stop, set_arm_pause, set_arm_continue — accepted or not): the pushes
/// (current_trajectory_state) go to it, and to no one once it has closed; the 2nd-generation
/// reply to a pass-through frame is a reply, so it goes to the frame's sender. Messages of all
/// connections are handled in arrival order on one clock. Runs its own thread (one poll() over
/// the listener and every connection); every public call is thread-safe. docs/PROTOCOL.md §3.
///
/// Arrival times: a real controller runs on its own CPU and executes a frame from when it
/// arrives; this thread shares the machine and may run late (a loaded machine, a VM whose vCPU
/// the host does not run for tens of milliseconds), and would then read several frames at once
/// and chase the newest. So every client socket has SO_TIMESTAMPNS on and each message is handled
/// at the time the kernel received it: a read's stamp is its newest bytes' receive time, and the
/// frames one read completes (the kernel coalesces what arrives unread, keeping the newest stamp)
/// are spread evenly back to when the socket was last seen empty. Never before the connection's
/// previous message, a stall's end or the model's clock; the ticks up to each arrival run first,
/// with the target before it. Without a stamp (the option refused) the read time is used.
class SimServer {
 public:
  /// @throws Error as SimCore does, or if config.max_clients is 0.
  explicit SimServer(SimConfig config);
  ~SimServer();  ///< stop()
  SimServer(const SimServer&) = delete;
  SimServer& operator=(const SimServer&) = delete;

  /// Binds `host:port` (port 0 = ephemeral) and starts serving. Connection/bind failures are a
  /// Status (connect_failed). @throws Error if already started.
  Status start(const std::string& host = "127.0.0.1", std::uint16_t port = 8080);
  /// The bound port (after start()).
  std::uint16_t port() const;
  /// The instant of start(): the simulator's times (ExecRecord::t, CommandRecord::t) are
  /// seconds since it.
  std::chrono::steady_clock::time_point start_time() const;
  /// Stops the thread, closes the sockets, flushes the logs. Idempotent.
  void stop();

  Joints joints() const;
  int arm_error() const;
  bool moving() const;
  SimCounters counters() const;
  std::size_t clients() const;  ///< connections open now
  std::vector<ExecRecord> executed() const;
  std::vector<CommandRecord> commands() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace scrubplan::robot
