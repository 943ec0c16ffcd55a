// scrubplan/robot/status.hpp — the outcome of every RM-65 client call and codec function.
//
// Link and controller problems are expected failures (a lost link, a stalled controller, a
// malformed reply, a target beyond a joint limit): they come back as a Status holding a category,
// the controller's own error code when one is known (FACTS.md §3.9, e.g. 0x1002 = 4098 "target
// angle beyond the joint limit") and one line of text — never as an exception, never as a crash.
// Misuse (a NaN joint angle, v outside 1..100) throws scrubplan::Error.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <utility>

#include "scrubplan/error.hpp"

namespace scrubplan::robot {

/// What went wrong, coarsely. `controller` means the controller answered and refused or
/// reported an error code; every other failure is about the link or the bytes on it.
enum class StatusCode {
  ok,
  not_connected,   ///< no link: never connected, disconnected, or closed after a link failure
  connect_failed,  ///< TCP connect refused, unreachable or timed out
  timeout,       ///< no (complete) reply within the reply timeout, or a send that could not finish
  disconnected,  ///< the peer closed the link or a socket error occurred
  protocol,      ///< malformed, truncated, oversize or unexpected bytes from the peer
  controller,    ///< the controller refused (receive_state false, …) or reported an error code
};

/// The name of a status code ("timeout", "controller", …).
std::string_view status_code_name(StatusCode code);

/// The English meaning of an RM-65 system/arm error code (FACTS.md §3.9), e.g. 0x1002 →
/// "target angle beyond the joint limit"; "unknown error code" for codes not in the table.
std::string_view controller_error_text(int code);

/// The outcome of one call: ok, or a category, the controller's error code (0 when none is known)
/// and a one-line description.
struct Status {
  StatusCode code = StatusCode::ok;
  int controller_code = 0;  ///< arm_err / sys_err / err[] value when the controller gave one
  std::string text;

  bool ok() const { return code == StatusCode::ok; }
  explicit operator bool() const { return ok(); }
  static Status success() { return {}; }
  static Status failure(StatusCode code, std::string text, int controller_code = 0) {
    return {code, controller_code, std::move(text)};
  }
  /// "timeout: no reply to get_current_arm_state within 1000 ms", "controller (0x1002): …".
  std::string describe() const;
};

/// A value or a failed Status.
template <typename T>
class Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT(google-explicit-constructor)
  Result(Status status) : status_(std::move(status)) {
    detail::require(!status_.ok(), "robot::Result: a failure needs a non-ok status");
  }

  bool ok() const { return value_.has_value(); }
  explicit operator bool() const { return ok(); }
  /// The value. @throws scrubplan::Error if the result holds a failure.
  const T& value() const& {
    detail::require(ok(), "robot::Result::value() on a failure: ", status_.describe());
    return *value_;
  }
  T&& value() && {
    detail::require(ok(), "robot::Result::value() on a failure: ", status_.describe());
    return std::move(*value_);
  }
  const T& operator*() const& { return value(); }
  const T* operator->() const { return &value(); }
  /// Ok when the result holds a value.
  const Status& status() const { return status_; }

 private:
  std::optional<T> value_;
  Status status_;
};

}  // namespace scrubplan::robot
