// scrubplan/robot/client.hpp — a JSON-over-TCP client for the RM-65 controller (FACTS.md §3).
//
// One Client owns one TCP link (POSIX sockets, TCP_NODELAY). Every call returns a Status or a
// Result: the link's failures (connect refused or timed out, the peer closing, a reply timeout,
// malformed or truncated bytes) and the controller's refusals (receive_state false, arm_err in
// a 2nd-generation pass-through reply) each come back with a category, the controller's error
// code when known, and a line of text. Nothing blocks longer than its timeout.
//
// Replies and pushes. Controller → client messages are single-line JSON + CRLF; the reader
// accepts any split into TCP segments. A request waits for the reply with its key ("command" for
// acks, "state" for queries); messages that arrive meanwhile are dispatched: pass-through replies
// (2nd gen) are counted, current_trajectory_state pushes are queued for wait_trajectory(), anything
// else is ignored.
//
// Controller generations. 2nd gen answers every movej_canfd / movep_canfd frame (joint_state /
// pose_state); 3rd gen sends nothing. The pass-through calls never wait for a reply on either:
// they send and drain whatever has already arrived; a 2nd-gen reply with arm_err ≠ 0 makes the
// next pass-through call or poll() return that controller error (and that frame is not sent).
//
// Reconnect policy (docs/PROTOCOL.md):
//   * a reply timeout, a malformed/truncated reply or a socket error CLOSES the link: a late reply
//     could otherwise be taken for the answer to a later request, and a pass-through stream cannot
//     be resumed blindly. Every later call returns not_connected until connect()/reconnect().
//   * reconnect() re-dials the last endpoint up to `max_attempts` times with exponential backoff
//     (first_delay × backoff^k, capped at max_delay). It resets the pass-through counters and the
//     queued pushes; the caller must re-read the arm state before streaming again.
//   * the stopping calls (stop, slow_stop, pause) on a dead link make one reconnect attempt
//     (when `reconnect_to_stop`), so that a stream that lost its link can still stop the arm.
//   * the client never reconnects on its own during motion.
// A controller refusal leaves the link open.
//
// Not thread-safe: one thread uses a Client (the streaming thread, typically).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "scrubplan/frames/pose.hpp"
#include "scrubplan/robot/endpoint.hpp"
#include "scrubplan/robot/protocol.hpp"
#include "scrubplan/robot/status.hpp"
#include "scrubplan/robot/wire.hpp"

namespace scrubplan::robot {

struct ReconnectPolicy {
  int max_attempts = 5;
  std::chrono::milliseconds first_delay{100};
  double backoff = 2.0;
  std::chrono::milliseconds max_delay{2000};
  bool reconnect_to_stop = true;  ///< stop/slow_stop/pause on a dead link try one reconnect
};

struct ClientOptions {
  int generation = 3;  ///< 2: a reply per pass-through frame; 3: none
  std::chrono::milliseconds connect_timeout{2000};
  std::chrono::milliseconds reply_timeout{1000};  ///< per request
  std::chrono::milliseconds send_timeout{500};    ///< a send that cannot finish (stalled peer)
  std::size_t max_message_bytes = 16384;
  std::size_t max_queued_pushes = 256;  ///< oldest trajectory pushes dropped beyond this
  bool query_error_on_refusal = true;   ///< after a false ack, read the error code from the arm
  ReconnectPolicy reconnect;
};

/// Pass-through bookkeeping since the last connect() or reset_pass_through().
struct PassThroughCounters {
  std::uint64_t frames_sent = 0;   ///< setpoints written completely to the socket
  std::uint64_t frames_acked = 0;  ///< 2nd-gen joint_state / pose_state replies received
  /// 2nd gen: the replies without arm_err before the first with one (the frames confirmed
  /// executed, a prefix of the sent ones; a reply with arm_err refuses its frame).
  std::uint64_t frames_confirmed = 0;
  std::optional<Joints> last_feedback;  ///< joints of the last 2nd-gen reply (rad)
  int last_arm_err = 0;
};

/// The outcome of stream_joints().
struct StreamReport {
  Status status;            ///< ok, or the first failure
  std::size_t sent = 0;     ///< setpoints sent: indices [0, sent) left the client
  std::size_t acked = 0;    ///< 2nd gen: setpoints answered by the controller
  bool stopped = false;     ///< a slow stop was sent after a failure (and acknowledged)
  double max_late_s = 0.0;  ///< worst send time after its absolute deadline
};

class Client {
 public:
  explicit Client(ClientOptions options = {});
  ~Client();
  Client(Client&&) noexcept;
  Client& operator=(Client&&) noexcept;
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  /// Connects within connect_timeout (closing any previous link).
  Status connect(const Endpoint& endpoint);
  /// The reconnect policy above, to the last endpoint.
  Status reconnect();
  /// Closes the link (idempotent).
  void disconnect();
  bool connected() const;
  const ClientOptions& options() const;
  /// Switches the pass-through handling to `generation` (2 or 3; read_controller_info() finds
  /// it). @throws Error on another value.
  void set_generation(int generation);
  /// This host's address on the link as the controller sees it (the realtime push's target);
  /// nullopt when not connected.
  std::optional<std::string> local_address() const;
  /// The endpoint of the last connect().
  std::optional<Endpoint> endpoint() const;

  // ---- queries ----
  Result<ArmState> get_current_arm_state();
  /// get_current_arm_state without waiting (a real-time thread must not block on a reply):
  /// poll() reads the reply, take_arm_state() hands it over. One query at a time; a blocking
  /// request in between (any query or planned-motion command) cancels it.
  /// @throws Error if a query is already pending.
  Status send_arm_state_query();
  /// The pending query's reply once poll() has read it; nullopt while it is on its way (or none
  /// is pending). No reply within reply_timeout of the send: a timeout status, the link closed
  /// (as a blocking query's timeout).
  std::optional<Result<ArmState>> take_arm_state();
  bool arm_state_query_pending() const;
  Result<Joints> get_joint_degree();
  Result<ToolFrame> get_current_tool_frame();

  // ---- planned motion (ack only; the arrival comes as a push) ----
  /// movej to `q` (rad) at v% (1..100). @throws Error on non-finite q or v out of range.
  Status movej(const Joints& q, int v_percent);
  /// movel of the current tool to `work_T_tool` at v% (1..100).
  Status movel(const Pose3d& work_T_tool, int v_percent);
  /// The next current_trajectory_state push (queued or arriving within `timeout`). A timeout here
  /// does not close the link (motions may be long).
  Result<TrajectoryState> wait_trajectory(std::chrono::milliseconds timeout);

  // ---- stopping ----
  Status stop();          ///< set_arm_stop: halt at once, trajectory discarded
  Status slow_stop();     ///< set_arm_slow_stop: decelerate along the path, then discard
  Status pause();         ///< set_arm_pause: decelerate and hold, resumable
  Status resume();        ///< set_arm_continue
  Status clear_errors();  ///< clear_system_err

  // ---- tool frames ----
  Status set_manual_tool_frame(const std::string& name, const Pose3d& flange_T_tool,
                               double payload_kg, const Eigen::Vector3d& flange_p_com);
  Status change_tool_frame(const std::string& name);

  // ---- pass-through (never waits for a reply) ----
  Status movej_canfd(const Joints& q, bool follow = true);
  Status movep_canfd(const Pose3d& work_T_tool, bool follow = true);
  /// Reads and dispatches what arrives within `wait` (0: only what is already there).
  Status poll(std::chrono::milliseconds wait = std::chrono::milliseconds(0));
  /// 2nd gen: waits until every sent frame has been answered; 3rd gen: ok at once.
  Status wait_pass_through_acks(std::chrono::milliseconds timeout);
  const PassThroughCounters& pass_through() const;
  void reset_pass_through();
  /// Sends `setpoints` with movej_canfd, one per `period`, at absolute deadlines
  /// (start + i·period). On the first failure it sends a slow stop (reconnecting once if the link
  /// is down) and returns the failure with the count of setpoints sent. A simple fixed-period
  /// streamer for tests and tools; the real-time streaming thread sits above this class.
  StreamReport stream_joints(const std::vector<Joints>& setpoints, std::chrono::microseconds period,
                             bool follow = true);

  /// A raw request: sends `wire_text` (one encoded command) and waits for the reply with `key`.
  Result<Message> request(const std::string& wire_text, const ReplyKey& key);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace scrubplan::robot
