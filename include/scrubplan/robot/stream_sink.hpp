// scrubplan/robot/stream_sink.hpp — the RM-65 client as the Sink of scrubplan::Stream
// (streaming.hpp): one movej_canfd per setpoint, the controller generation's way of confirming
// them, watchdogs for a stalled controller, and the slow stop that ends a failed stream.
//
// Acknowledgement. A 2nd-generation controller answers every pass-through frame with a
// joint_state reply, in order: acknowledged() counts those replies. A 3rd-generation controller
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
// Move to start (move_to_start_v > 0): the first send() is a movej to the first setpoint and
// waits for its current_trajectory_state push (a refusal or no arrival is an error).
//
// stop(): set_arm_slow_stop (the client reconnects once for it when the link is down), then one
// state query for the joints where the arm came to rest (stop_joints()).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>

#include "scrubplan/robot/client.hpp"
#include "scrubplan/streaming.hpp"

namespace scrubplan::robot {

struct StreamSinkOptions {
  bool follow = true;                             ///< movej_canfd follow flag (true: high follow)
  std::chrono::milliseconds stall_timeout{250};   ///< gen 2: longest wait for a frame's reply
  std::chrono::milliseconds state_interval{100};  ///< gen 3: state polling period
  /// > 0: the first setpoint is reached by a planned movej at this v% and its arrival awaited
  /// (within `move_timeout`) before the first pass-through frame; 0: stream from where the arm is.
  int move_to_start_v = 0;
  std::chrono::milliseconds move_timeout{60000};
};

class ClientSink {
 public:
  /// `client` must be connected; it is used from the streaming thread only while streaming.
  explicit ClientSink(Client& client, StreamSinkOptions options = {});

  std::optional<SinkError> send(std::size_t index, const Joints& q);
  std::optional<SinkError> poll();
  std::optional<SinkError> finish(double timeout_s);
  std::size_t acknowledged() const;
  bool stop();

  /// The joints read after stop() (nullopt if the state could not be read).
  const std::optional<Joints>& stop_joints() const { return stop_q_; }
  /// The last arm state read while streaming (generation 3 polling), if any.
  const std::optional<ArmState>& last_state() const { return last_state_; }
  std::size_t state_queries() const { return state_queries_; }

 private:
  static SinkError error_of(const Status& s);
  Client& client_;
  StreamSinkOptions o_;
  std::uint64_t acked0_ = 0, sent_ = 0;
  std::deque<std::chrono::steady_clock::time_point> in_flight_;  // gen 2: unanswered frames
  std::chrono::steady_clock::time_point next_state_{};
  std::optional<Joints> stop_q_;
  std::optional<ArmState> last_state_;
  std::size_t state_queries_ = 0;
};

}  // namespace scrubplan::robot
