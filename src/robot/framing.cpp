// The RM-65 message splitter (see include/scrubplan/robot/framing.hpp).
#include "scrubplan/robot/framing.hpp"

#include <cstdio>
#include <utility>

namespace scrubplan::robot {

std::string printable_excerpt(std::string_view bytes, std::size_t max_bytes) {
  std::string out;
  const std::size_t n = bytes.size() < max_bytes ? bytes.size() : max_bytes;
  for (std::size_t i = 0; i < n; ++i) {
    const auto u = static_cast<unsigned char>(bytes[i]);
    if (u >= 0x20 && u < 0x7f) {
      out.push_back(static_cast<char>(u));
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", static_cast<unsigned>(u));
      out += buf;
    }
  }
  if (bytes.size() > max_bytes) out += "...";
  return out;
}

FrameSplitter::FrameSplitter(FramingLimits limits) : limits_(limits) {}

void FrameSplitter::reset() {
  state_ = State::idle;
  current_.clear();
  excerpt_.clear();
  depth_ = 0;
  in_string_ = escape_ = prev_cr_ = false;
  events_.clear();
}

std::optional<FrameEvent> FrameSplitter::next() {
  if (events_.empty()) return std::nullopt;
  FrameEvent e = std::move(events_.front());
  events_.pop_front();
  return e;
}

void FrameSplitter::feed(std::string_view bytes) {
  for (const char c : bytes) byte(c);
}

void FrameSplitter::push_error(std::string what) {
  events_.push_back({FrameEvent::Kind::error, std::move(what)});
}

void FrameSplitter::byte(char c) {
  const bool is_lf = c == '\n';
  const bool crlf = is_lf && prev_cr_;
  prev_cr_ = c == '\r';
  switch (state_) {
    case State::idle:
      if (c == '{') {
        state_ = State::object;
        current_.assign(1, c);
        depth_ = 1;
        in_string_ = escape_ = false;
      } else if (c != ' ' && c != '\t' && c != '\r' && c != '\n') {
        state_ = State::skip_line;
        excerpt_.assign(1, c);
      }
      return;
    case State::skip_line:  // garbage outside an object: report it at the next line break
      if (is_lf) {
        push_error("bytes outside a JSON object: '" + printable_excerpt(excerpt_) + "'");
        excerpt_.clear();
        state_ = State::idle;
      } else if (excerpt_.size() <= 40) {
        excerpt_.push_back(c);
      }
      return;
    case State::skip_crlf:  // resynchronise after an error inside or after an object
      if (crlf) state_ = State::idle;
      return;
    case State::after_object:
      if (crlf) {
        events_.push_back({FrameEvent::Kind::message, std::move(current_)});
        current_.clear();
        state_ = State::idle;
      } else if (c != ' ' && c != '\t' && c != '\r' && c != '\n') {
        push_error("bytes after the end of a JSON object: '" +
                   printable_excerpt(std::string(1, c)) + "' after '" +
                   printable_excerpt(current_) + "'");
        current_.clear();
        state_ = State::skip_crlf;
      }
      return;
    case State::object:
      break;
  }
  // Inside an object.
  if (crlf && limits_.crlf_ends_unclosed) {
    current_.pop_back();  // the '\r'
    push_error("truncated message (line ended inside an unclosed object): '" +
               printable_excerpt(current_) + "'");
    current_.clear();
    state_ = State::idle;
    return;
  }
  if (current_.size() >= limits_.max_message_bytes) {
    push_error("message longer than " + std::to_string(limits_.max_message_bytes) + " bytes: '" +
               printable_excerpt(current_) + "'");
    current_.clear();
    state_ = crlf ? State::idle : State::skip_crlf;
    return;
  }
  current_.push_back(c);
  if (in_string_) {
    if (escape_) {
      escape_ = false;
    } else if (c == '\\') {
      escape_ = true;
    } else if (c == '"') {
      in_string_ = false;
    }
    return;
  }
  if (c == '"') {
    in_string_ = true;
  } else if (c == '{' || c == '[') {
    if (++depth_ > limits_.max_depth) {
      push_error("message nested deeper than " + std::to_string(limits_.max_depth) + ": '" +
                 printable_excerpt(current_) + "'");
      current_.clear();
      state_ = State::skip_crlf;
    }
  } else if (c == '}' || c == ']') {
    if (--depth_ == 0) state_ = State::after_object;
  }
}

}  // namespace scrubplan::robot
