// scrubplan/robot/framing.hpp — splitting a TCP byte stream into RM-65 JSON messages.
//
// The RM-65 wire carries one JSON object per message, terminated by "\r\n" (FACTS.md §3.1).
// RealMan's own ROS1 client sends pretty-printed objects (embedded "\n" and tabs) followed by
// "\r\n"; the controller answers with compact one-line objects + "\r\n". The splitter is a
// streaming state machine that tracks brace/bracket depth and JSON strings (with escapes), so
//   * bytes may arrive in any split (one at a time, or many messages in one read);
//   * line breaks inside an object are whitespace (pretty-printed JSON), and braces or "\r\n"
//     inside strings do not count;
//   * a message is complete at the "\r\n" that follows its closing brace (a bare "\n" after the
//     object keeps waiting, as a controller that "does not respond" without CRLF);
// and it fails safe on hostile input, as an error event (never a crash, never unbounded memory):
//   * bytes outside an object (anything but whitespace before '{'): error, skipped to the next
//   "\n";
//   * bytes between the closing brace and "\r\n": error, skipped to the next "\r\n";
//   * a message longer than `max_message_bytes` or nested deeper than `max_depth`: error,
//     skipped to the next "\r\n";
//   * with `crlf_ends_unclosed` (for controller replies, which are single-line): "\r\n" inside an
//     unclosed object ends it as a "truncated message" error, so a broken reply cannot swallow
//     the replies behind it.
// The splitter only frames; JSON validity is checked by the decoder (protocol.hpp).
#pragma once

#include <cstddef>
#include <deque>
#include <optional>
#include <string>
#include <string_view>

namespace scrubplan::robot {

struct FramingLimits {
  std::size_t max_message_bytes = 16384;  ///< longest accepted message, braces included
  int max_depth = 32;                     ///< deepest accepted {}/[] nesting
  bool crlf_ends_unclosed = false;        ///< "\r\n" inside an unclosed object = truncation
};

/// One framing outcome: a complete message (the JSON text, without the CRLF), or an error with a
/// one-line description (the offending bytes shown escaped, at most 40 of them).
struct FrameEvent {
  enum class Kind { message, error };
  Kind kind = Kind::message;
  std::string text;
  bool is_message() const { return kind == Kind::message; }
};

/// Streaming splitter. feed() scans the bytes at once (O(bytes)); next() hands out the events
/// in order. Not thread-safe. Memory: the current message (≤ max_message_bytes) plus the
/// undelivered events.
class FrameSplitter {
 public:
  explicit FrameSplitter(FramingLimits limits = {});
  void feed(std::string_view bytes);
  /// The next complete message or error, if any.
  std::optional<FrameEvent> next();
  /// Drops the partial message and the pending events (after a reconnect).
  void reset();
  /// True while a message is partly received (bytes fed but not yet complete).
  bool partial() const { return state_ != State::idle; }
  const FramingLimits& limits() const { return limits_; }

 private:
  enum class State { idle, object, after_object, skip_line, skip_crlf };
  void push_error(std::string what);
  void byte(char c);

  FramingLimits limits_;
  State state_ = State::idle;
  std::string current_;
  std::string excerpt_;  // first bytes of a garbage run, for the error text
  int depth_ = 0;
  bool in_string_ = false;
  bool escape_ = false;
  bool prev_cr_ = false;
  std::deque<FrameEvent> events_;
};

/// Up to `max_bytes` of `bytes` with control and non-ASCII bytes written as \xNN (for error
/// messages about hostile input).
std::string printable_excerpt(std::string_view bytes, std::size_t max_bytes = 40);

}  // namespace scrubplan::robot
