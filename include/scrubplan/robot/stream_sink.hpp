// scrubplan/robot/stream_sink.hpp — the RM-65 client as the Sink of scrubplan::Stream
// (realtime/streaming.hpp): one movej_canfd per setpoint, the controller generation's way of
// confirming them, watchdogs for a stalled controller, and the slow stop that ends a failed stream.
//
// Acknowledgement. A 2nd-generation controller answers every pass-through frame with a
// joint_state reply, in order: acknowledged() counts those replies up to the first that carries
// an arm_err (that frame was refused, not executed). A 3rd-generation controller
// answers nothing: acknowledged() counts the frames written completely to the socket (the most
// that is known without replies), and the arm's state is polled every `state_interval` instead:
// the query is sent without waiting and its reply taken by a later poll(), so a controller slow
// to answer never holds back the next setpoint.
//
// Watchdogs (poll(), once per period). Generation 2: the oldest unanswered frame older than
// `stall_timeout` is a stall. Generation 3: a state query that gets no reply within the
// client's reply timeout is a stall; a state with an error code is a controller error. Any
// error the client reports (lost link, malformed reply, arm_err in a reply) ends the stream.
//
// Move to start (move_to_start_v > 0): the first send() reads the arm's joints, asks
// `check_start_move` (e.g. a clearance check of the joint-space line) and refuses before moving
// if it objects, then sends a movej to the first setpoint (by `start_via` first, when given: two
// legs, each checked, the second checked before the first moves) and waits for its
// current_trajectory_state push, within a timeout derived from the move's planned duration (the
// largest joint travel at v% of that joint's speed limit, × `move_timeout_factor`, +
// `move_timeout_margin`; the fixed `move_timeout` without the limits). While it waits, the arm's
// state is polled every `state_interval` on both generations (a controller that stops answering
// is a stall, an error code ends the move) and interrupt() — Stream::cancel(), Ctrl-C — returns
// within 20 ms. Any of these is an error of send(), and the Stream then calls stop().
//
// finish() (after the last setpoint): generation 2 waits for every frame's reply; both then read
// the arm's state until its joints are at the last setpoint (within `rest_tolerance`), within
// the stream's finish timeout — an error code, no reply (a stall) or not arriving is an error, so
// that a fault after the last state poll is not taken for success (generation 3 answers no frame).
//
// stop(): set_arm_slow_stop (when the link is down: one reconnect attempt, then the client's
// reconnect policy), then the arm's state read every 50 ms until two readings agree within
// `rest_tolerance` (at rest); not at rest within `stop_settle_timeout`: set_arm_stop, and the state
// read once more. A link lost after the slow stop was sent (no reply, or while waiting for rest)
// is re-dialed once by the policy, and the slow stop sent and the rest awaited again: a stop is
// never left unconfirmed only because the link dropped under it. Confirmed = a stop was
// acknowledged and the arm was seen at rest; stop_joints() is where it rests (the stop point).
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <string>

#include "scrubplan/realtime/streaming.hpp"
#include "scrubplan/robot/client.hpp"
#include "scrubplan/robot/realtime_push.hpp"

namespace scrubplan::robot {

struct StreamSinkOptions {
  bool follow = true;                             ///< movej_canfd follow flag (true: high follow)
  std::chrono::milliseconds stall_timeout{250};   ///< gen 2: longest wait for a frame's reply
  std::chrono::milliseconds state_interval{100};  ///< gen 3 and the move: state polling period
  /// > 0: the first setpoint is reached by a planned movej at this v% and its arrival awaited
  /// before the first pass-through frame; 0: stream from where the arm is.
  int move_to_start_v = 0;
  /// The arm's joint speed limits (rad/s): all > 0, the move's timeout is derived from them;
  /// otherwise (the default, zeros) the fixed move_timeout applies.
  Joints max_joint_speed = Joints::Zero();
  double move_timeout_factor = 2.0;                     ///< × the planned duration
  std::chrono::milliseconds move_timeout_margin{2000};  ///< + this
  std::chrono::milliseconds move_timeout{60000};        ///< without max_joint_speed
  /// Asked before the move to start with the arm's joints and the first setpoint (rad): a reason
  /// refuses the move (nothing is sent). Empty: no check.
  std::function<std::optional<std::string>(const Joints& from, const Joints& to)> check_start_move;
  /// A via point for the move to the start (e.g. the first setpoint lifted off the skin along the
  /// tool axis): the arm goes there first, then to the first setpoint, each a checked movej, so
  /// that the last leg is a short move towards the skin rather than a swing across it. Empty, or
  /// nullopt: one movej.
  std::function<std::optional<Joints>(const Joints& to)> start_via;
  /// The controller's UDP realtime push (a RealtimeReceiver the caller opened and aimed the
  /// push at), polled on every call from the move to the start to the end: a datagram with an
  /// error code is a fault, and so is no datagram for push_timeout (the push stopped: the arm's
  /// live state is lost). nullptr: not used. The receiver's log is the run's executed motion.
  RealtimeReceiver* realtime = nullptr;
  std::chrono::milliseconds push_timeout{200};
  /// With `realtime` and `period` > 0: called on the streaming thread for each datagram received
  /// from the first pass-through frame on, with the planned joints of the same instant (the sent
  /// setpoints, k at k · period after first_frame_time(), interpolated between two: a datagram
  /// past the last one sent waits for the next; at the end, the last) — the live tracking
  /// error's samples. Keep it short and allocation-free
  /// (hand the pair to another thread). Datagrams older than the last kLiveHistory setpoints are
  /// not reported.
  std::function<void(const RealtimeState& executed, const Joints& planned)> on_live_sample;
  double period = 0;  ///< s: the stream's period (0: no live samples)
  std::chrono::milliseconds stop_settle_timeout{3000};  ///< stop(): longest wait for rest
  double rest_tolerance = 2e-4;  ///< rad: two readings 50 ms apart this close = at rest
};

/// The planned duration (s) of a movej from `from` to `to` at v% of `max_speed` (rad/s): the
/// largest joint travel over its speed at v% (the acceleration phases not counted).
double planned_move_duration(const Joints& from, const Joints& to, const Joints& max_speed,
                             int v_percent);

class ClientSink {
 public:
  /// Sent setpoints kept for on_live_sample (a fixed ring: no allocation while streaming).
  static constexpr std::size_t kLiveHistory = 512;

  /// `client` must be connected; it is used from the streaming thread only while streaming.
  explicit ClientSink(Client& client, StreamSinkOptions options = {});

  std::optional<SinkError> send(std::size_t index, const Joints& q);
  /// Makes a send() blocked in the move to start return (thread-safe; Stream::cancel()).
  void interrupt() { interrupted_.store(true, std::memory_order_release); }
  std::optional<SinkError> poll();
  std::optional<SinkError> finish(double timeout_s);
  std::size_t acknowledged() const;
  bool stop();

  /// The joints read after stop() (nullopt if the state could not be read).
  const std::optional<Joints>& stop_joints() const { return stop_q_; }
  /// The last arm state read while streaming (generation 3 polling), if any.
  const std::optional<ArmState>& last_state() const { return last_state_; }
  std::size_t state_queries() const { return state_queries_; }
  /// When the first pass-through frame was written (nullopt before): t = 0 of the planned
  /// setpoints' clock (setpoint k at k · period).
  const std::optional<std::chrono::steady_clock::time_point>& first_frame_time() const {
    return first_frame_;
  }
  /// The move to start's timeout as used (ms; 0 before it).
  std::chrono::milliseconds move_timeout_used() const { return move_timeout_used_; }

 private:
  static SinkError error_of(const Status& s);
  std::optional<SinkError> move_to_start(const Joints& q);
  std::optional<SinkError> move_leg(const Joints& from, const Joints& to, const char* what);
  std::optional<SinkError> watch_state(std::chrono::steady_clock::time_point now);
  std::optional<SinkError> finish_state_query();
  std::optional<SinkError> watch_push(std::chrono::steady_clock::time_point now);
  void report_live_samples(bool at_end);
  std::optional<Joints> settle();
  Client& client_;
  StreamSinkOptions o_;
  std::uint64_t acked0_ = 0, confirmed0_ = 0, sent_ = 0;
  std::deque<std::chrono::steady_clock::time_point> in_flight_;  // gen 2: unanswered frames
  std::chrono::steady_clock::time_point next_state_{};
  std::optional<Joints> stop_q_;
  std::optional<ArmState> last_state_;
  std::size_t state_queries_ = 0;
  std::chrono::milliseconds move_timeout_used_{0};
  Joints last_q_ = Joints::Zero();  // the last setpoint sent
  std::atomic<bool> interrupted_{false};
  std::optional<std::chrono::steady_clock::time_point> push_watch_start_;  // the first watch
  std::optional<std::chrono::steady_clock::time_point> first_frame_;
  std::array<Joints, kLiveHistory> history_{};  // sent setpoint i at history_[i % kLiveHistory]
  std::size_t live_seen_ = 0;                   // realtime log entries already reported
};

}  // namespace scrubplan::robot
