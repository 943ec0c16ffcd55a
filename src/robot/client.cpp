// The RM-65 client (see include/scrubplan/robot/client.hpp).
#include "scrubplan/robot/client.hpp"

#include <poll.h>

#include <deque>
#include <thread>

#include "scrubplan/robot/framing.hpp"
#include "socket_util.hpp"

namespace scrubplan::robot {

namespace {
using Clock = std::chrono::steady_clock;

int ms_until(Clock::time_point deadline) {
  const auto d =
      std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return d <= 0 ? 0 : static_cast<int>(std::min<long long>(d, 60000));
}

std::string ms_text(std::chrono::milliseconds ms) {
  return std::to_string(ms.count()) + " ms";
}
}  // namespace

struct Client::Impl {
  ClientOptions opt;
  int fd = -1;
  std::optional<Endpoint> endpoint;
  FrameSplitter splitter;
  std::deque<TrajectoryState> pushes;
  PassThroughCounters pt;
  Status sticky;  // a controller error reported by a pass-through reply
  std::optional<ReplyKey> waiting;
  std::optional<Message> reply;
  std::optional<Clock::time_point> query_sent;  // send_arm_state_query() pending since

  explicit Impl(ClientOptions o) : opt(std::move(o)), splitter(limits(opt)) {}

  static FramingLimits limits(const ClientOptions& o) {
    FramingLimits l;
    l.max_message_bytes = o.max_message_bytes;
    l.crlf_ends_unclosed = true;  // controller replies are single-line
    return l;
  }

  Status fail_link(StatusCode code, std::string text) {
    sock::close_fd(fd);
    splitter.reset();
    waiting.reset();
    query_sent.reset();
    return Status::failure(code, std::move(text));
  }

  Status connect(const Endpoint& ep) {
    sock::close_fd(fd);
    endpoint = ep;
    splitter.reset();
    pushes.clear();
    pt = {};
    sticky = {};
    std::string err;
    const auto addr = sock::resolve(ep.host, ep.port, err);
    if (!addr) return Status::failure(StatusCode::connect_failed, err);
    fd = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) return fail_link(StatusCode::connect_failed, sock::errno_text(errno));
    sock::set_nonblocking(fd);
    sock::set_nodelay(fd);
    if (::connect(fd, reinterpret_cast<const sockaddr*>(&*addr), sizeof *addr) != 0) {
      if (errno != EINPROGRESS) {
        return fail_link(StatusCode::connect_failed,
                         "cannot connect to " + ep.str() + ": " + sock::errno_text(errno));
      }
      pollfd p{fd, POLLOUT, 0};
      const int rc = ::poll(&p, 1, static_cast<int>(opt.connect_timeout.count()));
      if (rc == 0) {
        return fail_link(
            StatusCode::connect_failed,
            "connect to " + ep.str() + " timed out after " + ms_text(opt.connect_timeout));
      }
      int so = 0;
      socklen_t len = sizeof so;
      ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &so, &len);
      if (rc < 0 || so != 0) {
        return fail_link(StatusCode::connect_failed, "cannot connect to " + ep.str() + ": " +
                                                         sock::errno_text(so ? so : errno));
      }
    }
    return Status::success();
  }

  Status send_all(const std::string& bytes, const char* what) {
    if (fd < 0)
      return Status::failure(StatusCode::not_connected,
                             std::string("not connected (") + what + ")");
    const auto deadline = Clock::now() + opt.send_timeout;
    std::size_t off = 0;
    while (off < bytes.size()) {
      const ssize_t w = ::send(fd, bytes.data() + off, bytes.size() - off, MSG_NOSIGNAL);
      if (w >= 0) {
        off += static_cast<std::size_t>(w);
        continue;
      }
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) {
        return fail_link(StatusCode::disconnected,
                         std::string("sending ") + what + ": " + sock::errno_text(errno));
      }
      pollfd p{fd, POLLOUT, 0};
      if (::poll(&p, 1, ms_until(deadline)) <= 0) {
        return fail_link(StatusCode::timeout, std::string("sending ") + what +
                                                  ": the controller accepted no data for " +
                                                  ms_text(opt.send_timeout));
      }
    }
    return Status::success();
  }

  // Handles the framed events already split; a framing or decoding error closes the link.
  Status dispatch_events() {
    while (auto ev = splitter.next()) {
      if (!ev->is_message()) return fail_link(StatusCode::protocol, ev->text);
      Result<Message> m = decode_message(ev->text);
      if (!m.ok()) return fail_link(StatusCode::protocol, m.status().text);
      const Message& msg = m.value();
      if (const auto* js = std::get_if<JointState>(&msg)) {
        on_pass_through_reply(js->q, js->arm_err);
      } else if (const auto* ps = std::get_if<PoseState>(&msg)) {
        on_pass_through_reply(ps->q, ps->arm_err);
      } else if (const auto* ts = std::get_if<TrajectoryState>(&msg)) {
        pushes.push_back(*ts);
        while (pushes.size() > opt.max_queued_pushes) pushes.pop_front();
      } else if (waiting && reply_key(msg) == *waiting && !reply) {
        reply = std::move(m).value();
      }
    }
    return Status::success();
  }

  void on_pass_through_reply(const Joints& q, int arm_err) {
    ++pt.frames_acked;
    if (arm_err == 0 && pt.frames_confirmed + 1 == pt.frames_acked) ++pt.frames_confirmed;
    pt.last_feedback = q;
    pt.last_arm_err = arm_err;
    if (arm_err != 0 && sticky.ok()) {
      sticky = Status::failure(
          StatusCode::controller,
          "pass-through frame " + std::to_string(pt.frames_acked) +
              " answered with arm_err: " + std::string(controller_error_text(arm_err)),
          arm_err);
    }
  }

  // Reads once (waiting at most until `deadline`); false result = link failure.
  // `got` tells whether bytes arrived.
  Status read_once(Clock::time_point deadline, bool& got) {
    got = false;
    if (fd < 0) return Status::failure(StatusCode::not_connected, "not connected");
    pollfd p{fd, POLLIN, 0};
    const int rc = ::poll(&p, 1, ms_until(deadline));
    if (rc < 0 && errno != EINTR)
      return fail_link(StatusCode::disconnected, sock::errno_text(errno));
    if (rc <= 0) return Status::success();
    char buf[4096];
    const ssize_t r = ::recv(fd, buf, sizeof buf, 0);
    if (r == 0) return fail_link(StatusCode::disconnected, "the controller closed the link");
    if (r < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return Status::success();
      return fail_link(StatusCode::disconnected, sock::errno_text(errno));
    }
    got = true;
    splitter.feed(std::string_view(buf, static_cast<std::size_t>(r)));
    return dispatch_events();
  }

  // Sends a request and arms the wait for the reply with `key` (a pending
  // send_arm_state_query() is cancelled).
  Status start_request(const std::string& wire_text, const ReplyKey& key) {
    if (fd < 0)
      return Status::failure(StatusCode::not_connected, "not connected (" + key.name + ")");
    // Drain what is already there so an old message is not taken for this reply.
    if (Status s = poll_now(); !s.ok()) return s;
    query_sent.reset();
    waiting = key;
    reply.reset();
    return send_all(wire_text, key.name.c_str());
  }

  // No reply with `key` within the reply timeout: the link is closed.
  Status no_reply(const ReplyKey& key) {
    return fail_link(StatusCode::timeout,
                     "no reply '" + key.name + "' within " + ms_text(opt.reply_timeout));
  }

  Result<Message> request(const std::string& wire_text, const ReplyKey& key) {
    if (Status s = start_request(wire_text, key); !s.ok()) return s;
    const auto deadline = Clock::now() + opt.reply_timeout;
    while (!reply) {
      if (Clock::now() >= deadline) return no_reply(key);
      bool got = false;
      if (Status s = read_once(deadline, got); !s.ok()) return s;
    }
    waiting.reset();
    Message m = std::move(*reply);
    reply.reset();
    return m;
  }

  Status poll_now() {
    bool got = true;
    while (got && fd >= 0) {
      if (Status s = read_once(Clock::now(), got); !s.ok()) return s;
    }
    return Status::success();
  }

  // An ack request: ok when accepted; a controller status (with the arm's error code) otherwise.
  Status ack_request(const std::string& wire_text, const std::string& command) {
    Result<Message> r = request(wire_text, ReplyKey{false, command});
    if (!r.ok()) return r.status();
    const auto* a = std::get_if<Ack>(&r.value());
    if (a == nullptr) {
      return fail_link(StatusCode::protocol,
                       "reply to '" + command + "' is not an acknowledgement");
    }
    if (a->accepted) return Status::success();
    int code = 0;
    if (opt.query_error_on_refusal) {
      Result<Message> st =
          request(encode_command("get_current_arm_state"), ReplyKey{true, "current_arm_state"});
      if (st.ok()) {
        if (const auto* s = std::get_if<ArmState>(&st.value())) code = s->first_error();
      }
    }
    std::string text = command + " refused (" + a->key + " false)";
    if (code != 0) text += ": " + std::string(controller_error_text(code));
    return Status::failure(StatusCode::controller, text, code);
  }

  Status stopping(const char* command) {
    if (fd < 0 && opt.reconnect.reconnect_to_stop && endpoint) {
      if (Status s = connect(*endpoint); !s.ok()) return s;
    }
    return ack_request(encode_command(command), command);
  }

  Status pass_through(const std::string& wire_text, const char* what) {
    if (fd < 0)
      return Status::failure(StatusCode::not_connected,
                             std::string("not connected (") + what + ")");
    if (Status s = poll_now(); !s.ok()) return s;
    if (!sticky.ok()) return sticky;
    if (Status s = send_all(wire_text, what); !s.ok()) return s;
    ++pt.frames_sent;
    return Status::success();
  }
};

Client::Client(ClientOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {
  detail::require(impl_->opt.generation == 2 || impl_->opt.generation == 3,
                  "robot::Client: generation must be 2 or 3, got ", impl_->opt.generation);
}
Client::~Client() {
  if (impl_) sock::close_fd(impl_->fd);
}
Client::Client(Client&&) noexcept = default;
Client& Client::operator=(Client&&) noexcept = default;

Status Client::connect(const Endpoint& endpoint) {
  return impl_->connect(endpoint);
}

Status Client::reconnect() {
  detail::require(impl_->endpoint.has_value(), "robot::Client::reconnect: never connected");
  const ReconnectPolicy& p = impl_->opt.reconnect;
  auto delay = p.first_delay;
  Status last = Status::failure(StatusCode::connect_failed, "no attempt made");
  for (int k = 0; k < std::max(1, p.max_attempts); ++k) {
    if (k > 0) {
      std::this_thread::sleep_for(delay);
      delay = std::min(p.max_delay, std::chrono::milliseconds(static_cast<long long>(
                                        static_cast<double>(delay.count()) * p.backoff)));
    }
    last = impl_->connect(*impl_->endpoint);
    if (last.ok()) return last;
  }
  last.text += " (after " + std::to_string(std::max(1, p.max_attempts)) + " attempts)";
  return last;
}

void Client::disconnect() {
  sock::close_fd(impl_->fd);
  impl_->splitter.reset();
}
bool Client::connected() const {
  return impl_->fd >= 0;
}
const ClientOptions& Client::options() const {
  return impl_->opt;
}
void Client::set_generation(int generation) {
  detail::require(generation == 2 || generation == 3,
                  "robot::Client: generation must be 2 or 3, got ", generation);
  impl_->opt.generation = generation;
}
std::optional<std::string> Client::local_address() const {
  if (impl_->fd < 0) return std::nullopt;
  sockaddr_in a{};
  socklen_t len = sizeof a;
  char ip[INET_ADDRSTRLEN] = {};
  if (::getsockname(impl_->fd, reinterpret_cast<sockaddr*>(&a), &len) != 0 ||
      ::inet_ntop(AF_INET, &a.sin_addr, ip, sizeof ip) == nullptr) {
    return std::nullopt;
  }
  return std::string(ip);
}
std::optional<Endpoint> Client::endpoint() const {
  return impl_->endpoint;
}

Result<Message> Client::request(const std::string& wire_text, const ReplyKey& key) {
  return impl_->request(wire_text, key);
}

Result<ArmState> Client::get_current_arm_state() {
  Result<Message> r =
      impl_->request(encode_command("get_current_arm_state"), ReplyKey{true, "current_arm_state"});
  if (!r.ok()) return r.status();
  return std::get<ArmState>(r.value());
}

Status Client::send_arm_state_query() {
  detail::require(!impl_->query_sent, "Client::send_arm_state_query: a query is already pending");
  if (Status s = impl_->start_request(encode_command("get_current_arm_state"),
                                      ReplyKey{true, "current_arm_state"});
      !s.ok()) {
    return s;
  }
  impl_->query_sent = Clock::now();
  return Status::success();
}

std::optional<Result<ArmState>> Client::take_arm_state() {
  Impl& m = *impl_;
  if (!m.query_sent) return std::nullopt;
  if (m.reply) {
    Result<ArmState> r = std::get<ArmState>(*m.reply);
    m.reply.reset();
    m.waiting.reset();
    m.query_sent.reset();
    return r;
  }
  if (Clock::now() - *m.query_sent >= m.opt.reply_timeout) {
    return Result<ArmState>(m.no_reply(*m.waiting));
  }
  return std::nullopt;
}

bool Client::arm_state_query_pending() const {
  return impl_->query_sent.has_value();
}

Result<Joints> Client::get_joint_degree() {
  Result<Message> r =
      impl_->request(encode_command("get_joint_degree"), ReplyKey{true, "joint_degree"});
  if (!r.ok()) return r.status();
  return std::get<JointDegree>(r.value()).q;
}

Result<ToolFrame> Client::get_current_tool_frame() {
  Result<Message> r = impl_->request(encode_command("get_current_tool_frame"),
                                     ReplyKey{true, "current_tool_frame"});
  if (!r.ok()) return r.status();
  return std::get<ToolFrame>(r.value());
}

Status Client::movej(const Joints& q, int v_percent) {
  return impl_->ack_request(encode_movej(q, v_percent), "movej");
}
Status Client::movel(const Pose3d& work_T_tool, int v_percent) {
  return impl_->ack_request(encode_movel(work_T_tool, v_percent), "movel");
}

Result<TrajectoryState> Client::wait_trajectory(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (impl_->pushes.empty()) {
    if (impl_->fd < 0) return Status::failure(StatusCode::not_connected, "not connected");
    if (Clock::now() >= deadline) {
      return Status::failure(StatusCode::timeout,
                             "no current_trajectory_state within " + ms_text(timeout));
    }
    bool got = false;
    if (Status s = impl_->read_once(deadline, got); !s.ok()) return s;
  }
  const TrajectoryState t = impl_->pushes.front();
  impl_->pushes.pop_front();
  return t;
}

Status Client::stop() {
  return impl_->stopping("set_arm_stop");
}
Status Client::slow_stop() {
  return impl_->stopping("set_arm_slow_stop");
}
Status Client::pause() {
  return impl_->stopping("set_arm_pause");
}
Status Client::resume() {
  return impl_->ack_request(encode_command("set_arm_continue"), "set_arm_continue");
}
Status Client::clear_errors() {
  impl_->sticky = {};
  return impl_->ack_request(encode_command("clear_system_err"), "clear_system_err");
}

Status Client::set_manual_tool_frame(const std::string& name, const Pose3d& flange_T_tool,
                                     double payload_kg, const Eigen::Vector3d& flange_p_com) {
  return impl_->ack_request(
      encode_set_manual_tool_frame(name, flange_T_tool, payload_kg, flange_p_com),
      "set_manual_tool_frame");
}
Status Client::change_tool_frame(const std::string& name) {
  return impl_->ack_request(encode_change_tool_frame(name), "set_change_tool_frame");
}

Status Client::movej_canfd(const Joints& q, bool follow) {
  return impl_->pass_through(encode_movej_canfd(q, follow), "movej_canfd");
}
Status Client::movep_canfd(const Pose3d& work_T_tool, bool follow) {
  return impl_->pass_through(encode_movep_canfd(work_T_tool, follow), "movep_canfd");
}

Status Client::poll(std::chrono::milliseconds wait) {
  if (impl_->fd < 0) return Status::failure(StatusCode::not_connected, "not connected");
  const auto deadline = Clock::now() + wait;
  bool got = false;
  do {
    if (Status s = impl_->read_once(deadline, got); !s.ok()) return s;
  } while (got || Clock::now() < deadline);
  if (!impl_->sticky.ok()) {
    Status s = impl_->sticky;
    return s;
  }
  return Status::success();
}

Status Client::wait_pass_through_acks(std::chrono::milliseconds timeout) {
  if (impl_->opt.generation != 2) return Status::success();
  const auto deadline = Clock::now() + timeout;
  while (impl_->pt.frames_acked < impl_->pt.frames_sent) {
    if (impl_->fd < 0) return Status::failure(StatusCode::not_connected, "not connected");
    if (Clock::now() >= deadline) {
      return Status::failure(StatusCode::timeout,
                             std::to_string(impl_->pt.frames_sent - impl_->pt.frames_acked) +
                                 " of " + std::to_string(impl_->pt.frames_sent) +
                                 " pass-through frames unanswered after " + ms_text(timeout) +
                                 " (is the controller 3rd generation?)");
    }
    bool got = false;
    if (Status s = impl_->read_once(deadline, got); !s.ok()) return s;
  }
  return impl_->sticky;
}

const PassThroughCounters& Client::pass_through() const {
  return impl_->pt;
}
void Client::reset_pass_through() {
  impl_->pt = {};
  impl_->sticky = {};
}

StreamReport Client::stream_joints(const std::vector<Joints>& setpoints,
                                   std::chrono::microseconds period, bool follow) {
  detail::require(period.count() > 0, "robot::Client::stream_joints: period must be > 0");
  StreamReport rep;
  const std::uint64_t acked0 = impl_->pt.frames_acked;
  const auto start = Clock::now();
  for (std::size_t i = 0; i < setpoints.size(); ++i) {
    const auto deadline = start + period * static_cast<long long>(i);
    std::this_thread::sleep_until(deadline);
    rep.max_late_s =
        std::max(rep.max_late_s, std::chrono::duration<double>(Clock::now() - deadline).count());
    Status s = movej_canfd(setpoints[i], follow);
    if (!s.ok()) {
      rep.status = s;
      break;
    }
    ++rep.sent;
  }
  if (rep.status.ok()) rep.status = wait_pass_through_acks(impl_->opt.reply_timeout);
  rep.acked = static_cast<std::size_t>(impl_->pt.frames_acked - acked0);
  if (!rep.status.ok()) rep.stopped = slow_stop().ok();
  return rep;
}

}  // namespace scrubplan::robot
