// The realtime push's decoder and UDP receiver (see include/scrubplan/robot/realtime_push.hpp).
#include "scrubplan/robot/realtime_push.hpp"

#include <poll.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <nlohmann/json.hpp>
#include <utility>

#include "scrubplan/robot/framing.hpp"
#include "socket_util.hpp"
#include "wire_json.hpp"

namespace scrubplan::robot {

using nlohmann::json;

namespace {

using wirejson::Fail;

constexpr int kMaxDepth = 32;              // {}/[] nesting (the documented datagram has 3)
constexpr std::size_t kMaxErrCodes = 24;   // as current_arm_state's err[] (protocol.cpp)
constexpr std::size_t kMaxStatusLen = 64;  // arm_current_status ("move_through_force_pose": 23)
constexpr std::size_t kReadBuffer = 65536;
constexpr std::size_t kMaxReadsPerPoll = 4096;  // more than the socket buffer holds
constexpr double kMaxStampAge = 1.0;            // s; an older stamp (a clock step) is not believed

Status fail(const std::string& why, std::string_view text) {
  return Status::failure(StatusCode::protocol,
                         "realtime push: " + why + " in '" + printable_excerpt(text, 80) + "'");
}

// Whether {}/[] nest deeper than `max_depth` outside strings (checked before parsing, so that no
// parser or destructor ever recurses on hostile input).
bool too_deep(std::string_view text, int max_depth) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '{' || c == '[') {
      if (++depth > max_depth) return true;
    } else if (c == '}' || c == ']') {
      --depth;
    }
  }
  return false;
}

const json& object_member(const json& j, const char* key) {
  const json* v = wirejson::member(j, key);
  if (v == nullptr || !v->is_object())
    throw Fail{std::string("'") + key + "' missing or not an object"};
  return *v;
}

// `parent`.`key` as N wire integers; the failure names both.
template <std::size_t N>
std::array<std::int64_t, N> int_array(const json& parent, const char* parent_name,
                                      const char* key) {
  try {
    return wirejson::get_int_array<N>(parent, key);
  } catch (const Fail& f) {
    throw Fail{std::string(parent_name) + ": " + f.what};
  }
}

void add_error(std::vector<int>& errors, std::int64_t code) {
  const int c = static_cast<int>(code);
  if (c != 0 && std::find(errors.begin(), errors.end(), c) == errors.end()) errors.push_back(c);
}

// err (an array of codes, or one code: RealMan's English Gen-4 page), arm_err, sys_err (the
// older form), then joint_status.joint_err_code. At least one of err / arm_err / sys_err: a
// datagram that says nothing about errors does not say "no error".
void read_errors(const json& j, const json& joints, RealtimeState& s) {
  const json* err = wirejson::member(j, "err");
  const bool has_codes =
      wirejson::member(j, "arm_err") != nullptr || wirejson::member(j, "sys_err") != nullptr;
  if (err == nullptr && !has_codes) throw Fail{"no 'err' nor 'arm_err'/'sys_err'"};
  if (err != nullptr) {
    if (err->is_array()) {
      if (err->size() > kMaxErrCodes) throw Fail{"'err' holds more than 24 codes"};
      for (const json& e : *err)
        add_error(s.errors, wirejson::as_int(e, "err[]", 0, wire::kMaxWire));
    } else {
      add_error(s.errors, wirejson::as_int(*err, "err", 0, wire::kMaxWire));
    }
  }
  for (const char* key : {"arm_err", "sys_err"}) {
    if (wirejson::member(j, key) != nullptr) {
      add_error(s.errors, wirejson::get_int(j, key, 0, wire::kMaxWire));
    }
  }
  if (const json* codes = wirejson::member(joints, "joint_err_code")) {
    if (!codes->is_array() || codes->size() != 6) {
      throw Fail{"joint_status: 'joint_err_code' must be an array of 6 integers"};
    }
    for (std::size_t i = 0; i < 6; ++i) {
      add_error(s.errors, wirejson::as_int((*codes)[i],
                                           "joint_status.joint_err_code[" + std::to_string(i) + "]",
                                           0, wire::kMaxWire));
    }
  }
}

RealtimeState decode_object(const json& j) {
  const json* state = wirejson::member(j, "state");
  if (state == nullptr || !state->is_string()) throw Fail{"'state' missing or not a string"};
  if (state->get_ref<const std::string&>() != "realtime_arm_joint_state") {
    throw Fail{"'state' is '" + printable_excerpt(state->get_ref<const std::string&>(), 40) +
               "', not 'realtime_arm_joint_state'"};
  }
  RealtimeState s;
  const json& joints = object_member(j, "joint_status");
  s.q = wire::joints_from_wire(int_array<6>(joints, "joint_status", "joint_position"));
  if (wirejson::member(joints, "joint_speed") != nullptr) {
    const auto w = int_array<6>(joints, "joint_status", "joint_speed");
    Joints qd;
    for (int i = 0; i < 6; ++i) {
      qd[i] = wire::from_wire(w[static_cast<std::size_t>(i)], wire::kPushJointSpeedUnit);
    }
    s.qd = qd;
  }
  const json& waypoint = object_member(j, "waypoint");
  const auto p = int_array<3>(waypoint, "waypoint", "position");
  const auto e = int_array<3>(waypoint, "waypoint", "euler");
  if (wirejson::member(waypoint, "quat") != nullptr) int_array<4>(waypoint, "waypoint", "quat");
  s.work_T_tool = wire::pose_from_wire({p[0], p[1], p[2], e[0], e[1], e[2]});
  read_errors(j, joints, s);
  if (const json* st = wirejson::member(j, "arm_current_status")) {
    if (!st->is_string() || st->get_ref<const std::string&>().size() > kMaxStatusLen) {
      throw Fail{"'arm_current_status' is not a string of at most 64 bytes"};
    }
    s.status = st->get<std::string>();
  }
  return s;
}

}  // namespace

Result<RealtimeState> decode_realtime_datagram(std::string_view bytes) {
  if (bytes.size() > kMaxRealtimeDatagram) {
    return fail("datagram of " + std::to_string(bytes.size()) + " bytes, over " +
                    std::to_string(kMaxRealtimeDatagram),
                bytes);
  }
  std::string_view body = bytes;
  if (body.size() >= 2 && body.substr(body.size() - 2) == "\r\n") body.remove_suffix(2);
  if (body.empty()) return fail("empty datagram", bytes);
  if (too_deep(body, kMaxDepth)) return fail("nested deeper than 32", bytes);
  const json j = json::parse(body.begin(), body.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return fail("not valid JSON", bytes);
  if (!j.is_object()) return fail("not a JSON object", bytes);
  // Whitespace, a lone CR or LF after the object: not the controller's framing.
  if (body.back() != '}') return fail("bytes after the object other than CRLF", bytes);
  try {
    return decode_object(j);
  } catch (const Fail& f) {
    return fail(f.what, bytes);
  } catch (const scrubplan::Error& e) {
    return fail(e.what(), bytes);
  } catch (const json::exception& e) {
    return fail(std::string("bad JSON value: ") + e.what(), bytes);
  }
}

// ---- the receiver ----------------------------------------------------------------------------

Result<RealtimeReceiver> RealtimeReceiver::open(const std::string& bind_ip, std::uint16_t port,
                                                std::string controller_ip) {
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(port);
  in_addr controller{};
  if (::inet_pton(AF_INET, bind_ip.c_str(), &addr.sin_addr) != 1) {
    return Status::failure(StatusCode::connect_failed,
                           "realtime push: bind address '" + bind_ip + "' is not a dotted quad");
  }
  if (::inet_pton(AF_INET, controller_ip.c_str(), &controller) != 1) {
    return Status::failure(
        StatusCode::connect_failed,
        "realtime push: controller address '" + controller_ip + "' is not a dotted quad");
  }
  RealtimeReceiver r;
  r.fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (r.fd_ < 0) {
    return Status::failure(StatusCode::connect_failed,
                           "realtime push: socket: " + sock::errno_text(errno));
  }
  if (::bind(r.fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    return Status::failure(StatusCode::connect_failed, "realtime push: cannot bind " + bind_ip +
                                                           ":" + std::to_string(port) + ": " +
                                                           sock::errno_text(errno));
  }
  socklen_t len = sizeof addr;
  if (::getsockname(r.fd_, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    return Status::failure(StatusCode::connect_failed,
                           "realtime push: getsockname: " + sock::errno_text(errno));
  }
  r.port_ = ntohs(addr.sin_port);
  r.controller_addr_ = controller.s_addr;
  sock::enable_rx_timestamps(r.fd_);  // refused: read times
  int rcvbuf = 1 << 20;  // ≈ 1 s of datagrams at 5 ms; the kernel caps it at rmem_max
  ::setsockopt(r.fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  r.buffer_.resize(kReadBuffer);
  return Result<RealtimeReceiver>(std::move(r));
}

RealtimeReceiver::RealtimeReceiver(RealtimeReceiver&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)),
      port_(other.port_),
      controller_addr_(other.controller_addr_),
      max_log_(other.max_log_),
      latest_(std::move(other.latest_)),
      log_(std::move(other.log_)),
      counters_(other.counters_),
      last_error_(std::move(other.last_error_)),
      buffer_(std::move(other.buffer_)) {}

RealtimeReceiver& RealtimeReceiver::operator=(RealtimeReceiver&& other) noexcept {
  if (this != &other) {
    sock::close_fd(fd_);
    fd_ = std::exchange(other.fd_, -1);
    port_ = other.port_;
    controller_addr_ = other.controller_addr_;
    max_log_ = other.max_log_;
    latest_ = std::move(other.latest_);
    log_ = std::move(other.log_);
    counters_ = other.counters_;
    last_error_ = std::move(other.last_error_);
    buffer_ = std::move(other.buffer_);
  }
  return *this;
}

RealtimeReceiver::~RealtimeReceiver() {
  sock::close_fd(fd_);
}

std::uint16_t RealtimeReceiver::port() const {
  return port_;
}

void RealtimeReceiver::take(std::string_view bytes,
                            std::chrono::steady_clock::time_point received) {
  auto r = decode_realtime_datagram(bytes);
  if (!r.ok()) {
    ++counters_.malformed;
    last_error_ = r.status().text;
    return;
  }
  RealtimeState s = std::move(r).value();
  s.received = received;
  ++counters_.accepted;
  if (log_.size() < max_log_) log_.push_back(s);
  latest_ = std::move(s);
}

namespace {

// The kernel's receive time of what `msg` read, mapped onto steady_clock by its age now;
// `read_time` without a believable stamp.
std::chrono::steady_clock::time_point receive_time(
    msghdr& msg, std::chrono::steady_clock::time_point read_time) {
  const auto age = sock::rx_stamp_age(msg, kMaxStampAge);
  if (!age) return read_time;
  return read_time - std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(*age));
}

}  // namespace

std::size_t RealtimeReceiver::poll(std::chrono::milliseconds wait) {
  using clock = std::chrono::steady_clock;
  std::size_t accepted = 0;
  const auto drain = [&] {
    for (std::size_t reads = 0; reads < kMaxReadsPerPoll; ++reads) {
      sockaddr_in from{};
      iovec iov{buffer_.data(), buffer_.size()};
      alignas(cmsghdr) char control[256];
      msghdr msg{};
      msg.msg_name = &from;
      msg.msg_namelen = sizeof from;
      msg.msg_iov = &iov;
      msg.msg_iovlen = 1;
      msg.msg_control = control;
      msg.msg_controllen = sizeof control;
      // MSG_TRUNC: the datagram's real length even when it exceeds the buffer.
      const ssize_t n = ::recvmsg(fd_, &msg, MSG_TRUNC | MSG_DONTWAIT);
      if (n < 0) {
        if (errno == EINTR) continue;
        return;  // EAGAIN: none left (or a socket error: nothing to read)
      }
      const auto read_time = clock::now();
      ++counters_.received;
      if (msg.msg_namelen < sizeof from || from.sin_family != AF_INET ||
          from.sin_addr.s_addr != controller_addr_) {
        ++counters_.foreign;
        continue;
      }
      const auto size = static_cast<std::size_t>(n);
      if (size > kMaxRealtimeDatagram || (msg.msg_flags & MSG_TRUNC) != 0) {
        ++counters_.oversize;
        continue;
      }
      const std::uint64_t before = counters_.accepted;
      take(std::string_view(buffer_.data(), size), receive_time(msg, read_time));
      accepted += static_cast<std::size_t>(counters_.accepted - before);
    }
  };
  if (fd_ < 0) return 0;
  drain();
  if (accepted > 0 || wait.count() <= 0) return accepted;
  const auto deadline = clock::now() + wait;
  while (accepted == 0) {
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - clock::now());
    if (left.count() <= 0) break;
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(std::min<long long>(left.count(), 60000))) < 0 &&
        errno != EINTR) {
      break;
    }
    drain();
  }
  return accepted;
}

const std::optional<RealtimeState>& RealtimeReceiver::latest() const {
  return latest_;
}
const std::vector<RealtimeState>& RealtimeReceiver::log() const {
  return log_;
}
void RealtimeReceiver::clear_log() {
  log_.clear();
}
const RealtimeReceiverCounters& RealtimeReceiver::counters() const {
  return counters_;
}
const std::string& RealtimeReceiver::last_error() const {
  return last_error_;
}
void RealtimeReceiver::reserve_log(std::size_t n) {
  log_.reserve(std::min(n, max_log_));
}

void RealtimeReceiver::set_max_log(std::size_t n) {
  max_log_ = n;
  if (log_.size() > n) log_.resize(n);
}

}  // namespace scrubplan::robot
