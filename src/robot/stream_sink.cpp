// ClientSink: see include/scrubplan/robot/stream_sink.hpp.
#include "scrubplan/robot/stream_sink.hpp"

#include <string>

namespace scrubplan::robot {

using Clock = std::chrono::steady_clock;

ClientSink::ClientSink(Client& client, StreamSinkOptions options)
    : client_(client), o_(options), acked0_(client.pass_through().frames_acked) {
  detail::require(o_.stall_timeout.count() > 0 && o_.state_interval.count() > 0,
                  "ClientSink: stall timeout and state interval must be > 0");
  next_state_ = Clock::now() + o_.state_interval;
}

SinkError ClientSink::error_of(const Status& s) {
  return {s.describe(), s.controller_code};
}

std::optional<SinkError> ClientSink::send(std::size_t /*index*/, const Joints& q) {
  if (sent_ == 0 && o_.move_to_start_v > 0) {
    if (const Status m = client_.movej(q, o_.move_to_start_v); !m.ok()) return error_of(m);
    const auto arrival = client_.wait_trajectory(o_.move_timeout);
    if (!arrival.ok()) return error_of(arrival.status());
    if (!arrival->arrived) {
      return SinkError{"the move to the first setpoint did not arrive (stopped or refused)", 0};
    }
  }
  const Status s = client_.movej_canfd(q, o_.follow);
  if (!s.ok()) return error_of(s);
  ++sent_;
  if (client_.options().generation == 2) in_flight_.push_back(Clock::now());
  return std::nullopt;
}

std::optional<SinkError> ClientSink::poll() {
  const Status s = client_.poll();
  if (!s.ok()) return error_of(s);
  const auto now = Clock::now();
  if (client_.options().generation == 2) {
    const std::uint64_t acked = client_.pass_through().frames_acked - acked0_;
    while (!in_flight_.empty() && sent_ - in_flight_.size() < acked) in_flight_.pop_front();
    if (!in_flight_.empty() && now - in_flight_.front() > o_.stall_timeout) {
      return SinkError{"stall: no reply to pass-through frame " +
                           std::to_string(sent_ - in_flight_.size()) + " within " +
                           std::to_string(o_.stall_timeout.count()) + " ms",
                       0};
    }
    return std::nullopt;
  }
  // The state query goes out without waiting; its reply is taken by a later poll() (the
  // streaming thread never blocks on it).
  if (!client_.arm_state_query_pending()) {
    if (now < next_state_) return std::nullopt;
    next_state_ = now + o_.state_interval;
    ++state_queries_;
    if (const Status q = client_.send_arm_state_query(); !q.ok()) return error_of(q);
    return std::nullopt;
  }
  auto taken = client_.take_arm_state();
  if (!taken) return std::nullopt;
  auto& st = *taken;
  if (!st.ok()) {
    SinkError e = error_of(st.status());
    if (st.status().code == StatusCode::timeout) e.message = "stall: " + e.message;
    return e;
  }
  last_state_ = st.value();
  if (const int code = st->first_error(); code != 0) {
    return SinkError{"controller reports error 0x" +
                         [&] {
                           char b[16];
                           std::snprintf(b, sizeof b, "%04X", unsigned(code));
                           return std::string(b);
                         }() +
                         ": " + std::string(controller_error_text(code)),
                     code};
  }
  return std::nullopt;
}

std::optional<SinkError> ClientSink::finish(double timeout_s) {
  const auto ms = std::chrono::milliseconds(static_cast<long long>(timeout_s * 1000.0));
  const Status s = client_.wait_pass_through_acks(ms);
  if (!s.ok()) return error_of(s);
  in_flight_.clear();
  return std::nullopt;
}

std::size_t ClientSink::acknowledged() const {
  if (client_.options().generation == 2) {
    return static_cast<std::size_t>(client_.pass_through().frames_acked - acked0_);
  }
  return static_cast<std::size_t>(sent_);
}

bool ClientSink::stop() {
  const bool ok = client_.slow_stop().ok();
  if (client_.connected()) {
    auto st = client_.get_current_arm_state();
    if (st.ok()) stop_q_ = st->q;
  }
  return ok;
}

}  // namespace scrubplan::robot
