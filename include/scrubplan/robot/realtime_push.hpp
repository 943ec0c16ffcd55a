// scrubplan/robot/realtime_push.hpp — the client's receiver of the controller's UDP realtime push.
//
// A 3rd-generation controller (and rm65-sim) sends, every `cycle` × 5 ms while a TCP client is
// connected, one datagram of compact JSON + "\r\n" from the address the clients connect to, to
// the configured ip:port (default 8089; get_realtime_push / set_realtime_push). RealMan's
// documented shape (docs/PROTOCOL.md §2, "The realtime push receiver"):
//   {"state":"realtime_arm_joint_state",
//    "joint_status":{"joint_position":[6 × 0.001°], "joint_speed":[6 × 0.01 RPM] (optional),
//                    "joint_err_code":[6], "joint_current":[0.001 mA], …},
//    "waypoint":{"position":[3 × µm], "euler":[3 × 0.001 rad], "quat":[4 × 1e-6, w x y z]},
//    "err":[codes] (newer) and/or "arm_err":code,"sys_err":code (older),
//    "arm_current_status":"idle" (optional), six_force_sensor, rm_plus_*, … (ignored)}
// decode_realtime_datagram() turns one into SI (rad, rad/s, m); RealtimeReceiver owns the UDP
// socket, keeps only what the controller's address sent, and logs the decoded states.
//
// Bounds: a datagram is at most 16 KiB (the controller's are under 1.8 kB; larger ones are
// counted oversize and ignored); `err` holds at most 24 codes, arm_current_status at most 64
// bytes; every wire integer fits 32 bits (error codes 0..2³¹−1); the log holds at most
// set_max_log() states (2'000'000 by default, ≈ 2.8 h at 5 ms). Nothing a peer sends can throw or
// crash: a malformed datagram is a Status (decode) or a counted, ignored datagram (receiver).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "scrubplan/frames/pose.hpp"
#include "scrubplan/robot/status.hpp"
#include "scrubplan/robot/wire.hpp"

namespace scrubplan::robot {

/// One realtime-push datagram, decoded into SI.
struct RealtimeState {
  /// The kernel's receive time (SO_TIMESTAMPNS, mapped onto steady_clock by its age), else the
  /// read time; the epoch for a datagram decoded without a receiver.
  std::chrono::steady_clock::time_point received{};
  Joints q = Joints::Zero();                ///< joint_position (rad)
  std::optional<Joints> qd;                 ///< joint_speed (rad/s), when present
  Pose3d work_T_tool = Pose3d::Identity();  ///< waypoint position + euler (m, rad), work frame
  /// Every distinct non-zero code of err[] (or a scalar err), arm_err, sys_err and
  /// joint_err_code[], in that order.
  std::vector<int> errors;
  std::string status;  ///< arm_current_status ("" when absent)

  /// The first of `errors`, 0 when there is none.
  int first_error() const { return errors.empty() ? 0 : errors.front(); }
};

/// The longest datagram accepted (bytes, CRLF included).
inline constexpr std::size_t kMaxRealtimeDatagram = 16384;

/// Decodes one datagram: a JSON object, optionally followed by "\r\n" (nothing else after its
/// closing brace). Strict: not JSON, not an object, `state` not "realtime_arm_joint_state", a
/// missing or ill-typed joint_status.joint_position (6 integers within the 32-bit wire range) or
/// waypoint (position[3], euler[3]; quat[4] when present), a joint_speed / joint_err_code that is
/// not 6 integers, error fields that are not integers ≥ 0, a non-string arm_current_status →
/// StatusCode::protocol naming the field. Unknown keys are ignored. Never throws on any input.
Result<RealtimeState> decode_realtime_datagram(std::string_view bytes);

/// What a RealtimeReceiver has read, by fate. received = accepted + foreign + malformed + oversize.
struct RealtimeReceiverCounters {
  std::uint64_t received = 0;   ///< datagrams read
  std::uint64_t accepted = 0;   ///< decoded and kept (latest(), log())
  std::uint64_t foreign = 0;    ///< from an address other than the controller's (not decoded)
  std::uint64_t malformed = 0;  ///< from the controller, but decode_realtime_datagram failed
  std::uint64_t oversize = 0;   ///< longer than kMaxRealtimeDatagram (not decoded)
};

/// A UDP socket that receives the push. Not thread-safe: one thread polls it (it has no thread
/// of its own); movable, not copyable. The socket is non-blocking, with SO_TIMESTAMPNS on.
class RealtimeReceiver {
 public:
  /// Binds `bind_ip:port` (a dotted quad; port 0: ephemeral). Datagrams whose sender address is
  /// not `controller_ip` (a dotted quad; the address the TCP client connects to) are counted
  /// (foreign) and ignored. A bad address or a bind failure is a Status (connect_failed).
  static Result<RealtimeReceiver> open(const std::string& bind_ip, std::uint16_t port,
                                       std::string controller_ip);

  RealtimeReceiver(RealtimeReceiver&& other) noexcept;
  RealtimeReceiver& operator=(RealtimeReceiver&& other) noexcept;
  RealtimeReceiver(const RealtimeReceiver&) = delete;
  RealtimeReceiver& operator=(const RealtimeReceiver&) = delete;
  ~RealtimeReceiver();  ///< closes the socket

  /// The bound port (the ephemeral one when opened with 0).
  std::uint16_t port() const;

  /// Reads every datagram already queued, never blocking; with `wait` > 0, when none is
  /// accepted at once, waits up to `wait` for one to be (then reads the rest queued). Each
  /// accepted datagram becomes latest() and is appended to log() while it holds fewer than
  /// max_log states (beyond, it is not logged but still latest()). Returns how many were
  /// accepted.
  std::size_t poll(std::chrono::milliseconds wait = std::chrono::milliseconds(0));

  /// The newest accepted state (nullopt before the first).
  const std::optional<RealtimeState>& latest() const;
  /// The accepted states in arrival order (the first max_log of them since clear_log()).
  const std::vector<RealtimeState>& log() const;
  void clear_log();
  const RealtimeReceiverCounters& counters() const;
  /// The last malformed datagram's reason ("" if none).
  const std::string& last_error() const;
  /// The log's bound (default 2'000'000); a log already longer keeps its first `n` states.
  void set_max_log(std::size_t n);
  /// Room for `n` states in the log now (at most the bound), so that a poll on a real-time thread
  /// does not grow it.
  void reserve_log(std::size_t n);

 private:
  RealtimeReceiver() = default;
  void take(std::string_view bytes, std::chrono::steady_clock::time_point received);

  int fd_ = -1;
  std::uint16_t port_ = 0;
  std::uint32_t controller_addr_ = 0;  ///< network order
  std::size_t max_log_ = 2000000;
  std::optional<RealtimeState> latest_;
  std::vector<RealtimeState> log_;
  RealtimeReceiverCounters counters_;
  std::string last_error_;
  std::vector<char> buffer_;
};

}  // namespace scrubplan::robot
