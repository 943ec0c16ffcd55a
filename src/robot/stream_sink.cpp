// ClientSink: see include/scrubplan/robot/stream_sink.hpp.
#include "scrubplan/robot/stream_sink.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>

namespace scrubplan::robot {

using Clock = std::chrono::steady_clock;

ClientSink::ClientSink(Client& client, StreamSinkOptions options)
    : client_(client),
      o_(options),
      acked0_(client.pass_through().frames_acked),
      confirmed0_(client.pass_through().frames_confirmed) {
  detail::require(o_.stall_timeout.count() > 0 && o_.state_interval.count() > 0,
                  "ClientSink: stall timeout and state interval must be > 0");
  next_state_ = Clock::now() + o_.state_interval;
}

SinkError ClientSink::error_of(const Status& s) {
  return {s.describe(), s.controller_code};
}

namespace {

SinkError controller_error(int code) {
  char b[16];
  std::snprintf(b, sizeof b, "%04X", unsigned(code));
  return {"controller reports error 0x" + std::string(b) + ": " +
              std::string(controller_error_text(code)),
          code};
}

std::string seconds_text(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f s", s);
  return b;
}

}  // namespace

double planned_move_duration(const Joints& from, const Joints& to, const Joints& max_speed,
                             int v_percent) {
  detail::require(v_percent >= 1 && v_percent <= 100 && (max_speed.array() > 0).all() &&
                      max_speed.allFinite() && from.allFinite() && to.allFinite(),
                  "planned_move_duration: need finite joints, speeds > 0 and v in 1..100");
  const double v = double(v_percent) / 100.0;
  return ((to - from).cwiseAbs().array() / (v * max_speed.array())).maxCoeff();
}

// Each datagram logged since the last call, from the first frame on, with the planned joints of
// its instant (StreamSinkOptions::on_live_sample). One between the last setpoint sent and the
// next waits for the next (`at_end`: the plan holds its last setpoint).
void ClientSink::report_live_samples(bool at_end) {
  const auto& log = o_.realtime->log();
  if (!o_.on_live_sample || o_.period <= 0 || !first_frame_ || sent_ == 0) {
    live_seen_ = log.size();
    return;
  }
  for (; live_seen_ < log.size(); ++live_seen_) {
    const RealtimeState& st = log[live_seen_];
    if (st.received < *first_frame_) continue;
    const double f = std::chrono::duration<double>(st.received - *first_frame_).count() / o_.period;
    const auto k = static_cast<std::uint64_t>(f);
    if (k + kLiveHistory <= sent_) continue;  // older than the ring
    if (k + 1 >= sent_ && !at_end) break;     // the next setpoint is not sent yet
    Joints planned = history_[(sent_ - 1) % kLiveHistory];
    if (k + 1 < sent_) {
      const double u = f - double(k);
      const Joints& a = history_[k % kLiveHistory];
      planned = a + u * (history_[(k + 1) % kLiveHistory] - a);
    }
    o_.on_live_sample(st, planned);
  }
}

// The realtime push (StreamSinkOptions::realtime): what arrived read, an error code or a push
// silent for push_timeout (counted from the first watch, so the push has that long to start) a
// fault.
std::optional<SinkError> ClientSink::watch_push(Clock::time_point now) {
  if (o_.realtime == nullptr) return std::nullopt;
  o_.realtime->poll();
  report_live_samples(false);
  if (!push_watch_start_) push_watch_start_ = now;
  const auto& st = o_.realtime->latest();
  const bool fresh = st && st->received >= *push_watch_start_;
  if (fresh && st->first_error() != 0) {
    SinkError e = controller_error(st->first_error());
    e.message += " (realtime push)";
    return e;
  }
  const auto last = fresh ? st->received : *push_watch_start_;
  if (now - last > o_.push_timeout) {
    return SinkError{
        "realtime push stopped: no datagram for " +
            std::to_string(
                std::chrono::duration_cast<std::chrono::milliseconds>(now - last).count()) +
            " ms (bound " + std::to_string(o_.push_timeout.count()) + " ms)",
        0};
  }
  return std::nullopt;
}

std::optional<SinkError> ClientSink::send(std::size_t /*index*/, const Joints& q) {
  if (auto e = watch_push(Clock::now())) return e;
  if (sent_ == 0 && o_.move_to_start_v > 0) {
    if (auto e = move_to_start(q)) return e;
  }
  const Status s = client_.movej_canfd(q, o_.follow);
  if (!s.ok()) return error_of(s);
  if (sent_ == 0) first_frame_ = Clock::now();
  history_[sent_ % kLiveHistory] = q;
  ++sent_;
  last_q_ = q;
  if (client_.options().generation == 2) in_flight_.push_back(Clock::now());
  return std::nullopt;
}

// The state watchdog (generation 3 while streaming, both during the move to start): a query every
// state_interval, its reply taken without blocking; no reply within the client's reply timeout is a
// stall.
std::optional<SinkError> ClientSink::watch_state(Clock::time_point now) {
  if (!client_.arm_state_query_pending()) {
    if (now < next_state_) return std::nullopt;
    next_state_ = now + o_.state_interval;
    ++state_queries_;
    if (const Status q = client_.send_arm_state_query(); !q.ok()) return error_of(q);
    return std::nullopt;
  }
  auto taken = client_.take_arm_state();
  if (!taken) return std::nullopt;
  if (!taken->ok()) {
    SinkError e = error_of(taken->status());
    if (taken->status().code == StatusCode::timeout) e.message = "stall: " + e.message;
    return e;
  }
  last_state_ = taken->value();
  if (const int code = (*taken)->first_error(); code != 0) return controller_error(code);
  return std::nullopt;
}

std::optional<SinkError> ClientSink::move_to_start(const Joints& q) {
  auto st = client_.get_current_arm_state();
  if (!st.ok()) return error_of(st.status());
  if (const int code = st->first_error(); code != 0) return controller_error(code);
  const Joints from = st->q;
  std::optional<Joints> via;
  if (o_.start_via) via = o_.start_via(q);
  if (o_.check_start_move) {  // every leg before anything moves
    const auto refuse = [](const std::string& why) {
      return SinkError{"the move to the first setpoint: refused before moving: " + why, 0};
    };
    if (auto why = o_.check_start_move(from, via ? *via : q)) return refuse(*why);
    if (via) {
      if (auto why = o_.check_start_move(*via, q)) return refuse(*why + " (the last leg)");
    }
  }
  if (via) {
    if (auto e = move_leg(from, *via, "the move to the first setpoint's via point")) return e;
    return move_leg(*via, q, "the move to the first setpoint");
  }
  return move_leg(from, q, "the move to the first setpoint");
}

// One planned movej from `from` (where the arm is) to `to`, its arrival awaited within the
// timeout derived from its duration, the state watched, interrupt() honoured.
std::optional<SinkError> ClientSink::move_leg(const Joints& from, const Joints& to,
                                              const char* what) {
  const auto fail = [what](std::string text, int code = 0) {
    return SinkError{std::string(what) + ": " + std::move(text), code};
  };
  double planned = 0;
  move_timeout_used_ = o_.move_timeout;
  const bool derived = (o_.max_joint_speed.array() > 0).all();
  if (derived) {
    planned = planned_move_duration(from, to, o_.max_joint_speed, o_.move_to_start_v);
    move_timeout_used_ = std::chrono::milliseconds(static_cast<long long>(
                             std::ceil(planned * o_.move_timeout_factor * 1000.0))) +
                         o_.move_timeout_margin;
  }
  if (interrupted_.load(std::memory_order_acquire)) return fail("interrupted before moving");
  if (const Status m = client_.movej(to, o_.move_to_start_v); !m.ok()) return error_of(m);
  const auto t0 = Clock::now(), deadline = t0 + move_timeout_used_;
  next_state_ = t0 + o_.state_interval;
  for (;;) {
    if (interrupted_.load(std::memory_order_acquire)) return fail("interrupted while moving");
    const auto now = Clock::now();
    if (now >= deadline) {
      return fail("no arrival within " + seconds_text(1e-3 * double(move_timeout_used_.count())) +
                  (derived ? " (planned " + seconds_text(planned) + ")" : ""));
    }
    if (auto e = watch_state(now)) return e;
    if (auto e = watch_push(now)) return e;
    const auto slice = std::min<Clock::duration>(std::chrono::milliseconds(20), deadline - now);
    const auto arrival =
        client_.wait_trajectory(std::chrono::duration_cast<std::chrono::milliseconds>(slice));
    if (!arrival.ok()) {
      if (arrival.status().code == StatusCode::timeout && client_.connected()) continue;
      return error_of(arrival.status());
    }
    if (!arrival->arrived) return fail("stopped before arriving (stopped or refused)");
    break;
  }
  // Generation 2 polls no state while streaming: none may be left pending.
  if (auto e = finish_state_query()) return e;
  next_state_ = Clock::now() + o_.state_interval;
  return std::nullopt;
}

// A state query still on its way: its reply taken (or its timeout reported) now.
std::optional<SinkError> ClientSink::finish_state_query() {
  while (client_.arm_state_query_pending()) {
    if (const Status p = client_.poll(std::chrono::milliseconds(1)); !p.ok()) return error_of(p);
    if (auto e = watch_state(Clock::now())) return e;
  }
  return std::nullopt;
}

std::optional<SinkError> ClientSink::poll() {
  const Status s = client_.poll();
  if (!s.ok()) return error_of(s);
  const auto now = Clock::now();
  if (auto e = watch_push(now)) return e;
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
  return watch_state(now);
}

std::optional<SinkError> ClientSink::finish(double timeout_s) {
  const auto deadline = Clock::now() + scrubplan::detail::steady_duration(timeout_s, 3600.0);
  const auto ms = std::chrono::milliseconds(static_cast<long long>(timeout_s * 1000.0));
  const Status s = client_.wait_pass_through_acks(ms);
  if (!s.ok()) return error_of(s);
  in_flight_.clear();
  if (auto e = finish_state_query()) return e;  // a query on its way answered first
  if (sent_ == 0) return std::nullopt;
  // The end confirmed by the arm itself (generation 3 answers no frame): no error code, and the
  // joints at the last setpoint.
  for (;;) {
    auto st = client_.get_current_arm_state();
    if (!st.ok()) {
      SinkError e = error_of(st.status());
      if (st.status().code == StatusCode::timeout) e.message = "stall: " + e.message;
      return e;
    }
    last_state_ = st.value();
    if (const int code = st->first_error(); code != 0) return controller_error(code);
    if (auto e = watch_push(Clock::now())) return e;
    const double off = (st->q - last_q_).cwiseAbs().maxCoeff();
    if (off <= o_.rest_tolerance) {
      if (o_.realtime != nullptr) report_live_samples(true);
      return std::nullopt;
    }
    if (Clock::now() >= deadline) {
      char b[160];
      std::snprintf(b, sizeof b,
                    "the arm did not reach the last setpoint within %.2f s (%.4f rad away)",
                    timeout_s, off);
      return SinkError{b, 0};
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

std::size_t ClientSink::acknowledged() const {
  if (client_.options().generation == 2) {
    return static_cast<std::size_t>(client_.pass_through().frames_confirmed - confirmed0_);
  }
  return static_cast<std::size_t>(sent_);
}

// Reads the arm's joints every 50 ms until two readings agree within rest_tolerance (at rest),
// for at most stop_settle_timeout; nullopt when it was not seen at rest.
std::optional<Joints> ClientSink::settle() {
  const auto deadline = Clock::now() + o_.stop_settle_timeout;
  std::optional<Joints> prev;
  while (client_.connected()) {
    auto st = client_.get_current_arm_state();
    if (!st.ok()) return std::nullopt;
    last_state_ = st.value();
    if (prev && (st->q - *prev).cwiseAbs().maxCoeff() <= o_.rest_tolerance) return st->q;
    prev = st->q;
    if (Clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return std::nullopt;
}

bool ClientSink::stop() {
  // Two tries at most: the second only when the link was lost (before the slow stop's reply or
  // while waiting for rest): re-dial, send the slow stop again, wait for rest again.
  bool acked = false;
  std::optional<Joints> rest;
  for (int attempt = 0; attempt < 2 && !rest; ++attempt) {
    if (!client_.connected() && !client_.reconnect().ok()) break;
    if (!client_.slow_stop().ok()) {
      if (client_.connected()) break;  // refused by a live controller: nothing to retry
      continue;
    }
    acked = true;
    rest = settle();
    if (!rest && client_.connected()) {  // still moving: halt at once
      if (client_.stop().ok()) rest = settle();
      if (!rest && client_.connected()) break;
    }
  }
  if (rest) {
    stop_q_ = rest;
  } else if (client_.connected()) {
    if (auto st = client_.get_current_arm_state(); st.ok()) stop_q_ = st->q;
  }
  return acked && rest.has_value();
}

}  // namespace scrubplan::robot
