// The simulator's TCP side: up to max_clients connections, one poll()-driven thread, faults
// injected here (see include/scrubplan/robot/simulator.hpp).
#include <poll.h>
#include <sys/uio.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <ctime>
#include <limits>

#include "scrubplan/robot/framing.hpp"
#include "scrubplan/robot/simulator.hpp"
#include "socket_util.hpp"

namespace scrubplan::robot {

namespace {
constexpr std::size_t kMaxQueuedBytes = 4u << 20;  // a client that never reads is dropped
constexpr double kNever = std::numeric_limits<double>::infinity();
constexpr int kMaxReadsPerWake = 64;  // then the loop ticks and sends before reading on
constexpr double kMaxStampAge = 1.0;  // s; an older stamp (a clock step) is not believed
constexpr double kLateRead = 1e-3;    // s; counted in SimCounters::late_reads

// The commands that make their sender the motion session (see SimServer).
bool is_motion_command(const std::string& name) {
  return name == "movej" || name == "movel" || name == "movej_canfd" || name == "movep_canfd" ||
         name == "set_arm_stop" || name == "set_arm_slow_stop" || name == "set_arm_pause" ||
         name == "set_arm_continue";
}

FramingLimits limits(const SimConfig& c) {
  FramingLimits l;
  l.max_message_bytes = c.max_message_bytes;
  l.crlf_ends_unclosed = false;  // commands may be pretty-printed
  return l;
}

// True if the peer of `fd` has closed or reset (without reading its data).
bool peer_gone(int fd) {
  pollfd p{fd, POLLRDHUP, 0};
  return ::poll(&p, 1, 0) > 0 && (p.revents & (POLLRDHUP | POLLHUP | POLLERR | POLLNVAL)) != 0;
}
}  // namespace

struct SimServer::Impl {
  struct Out {
    double t_send;
    std::string bytes;
  };
  struct Pending {
    FrameEvent ev;
    double t;  // arrival (s since t0)
  };
  // One connection: its own framing, pending messages, output queue and clock floor.
  struct Session {
    int fd = -1;
    std::uint64_t id = 0;
    FrameSplitter splitter;
    std::deque<Pending> pending;  // framed, not yet handled (a stall holds them)
    std::deque<Out> outq;
    std::size_t queued_bytes = 0;
    double last_send_t = 0;
    bool stalled = false;
    double stall_until = 0;
    double floor_t = 0;   // no message is handled before this (the previous one, a stall's end)
    double empty_t = 0;   // when the socket was last seen without unread bytes
    std::string peer_ip;  // the client's address (set_realtime_push may aim at it)
    explicit Session(const FramingLimits& l) : splitter(l) {}
  };

  SimConfig cfg;
  SimFaults faults;
  mutable std::mutex mu;
  SimCore core;
  int listen_fd = -1;
  std::uint16_t bound_port = 0;
  std::thread thread;
  std::atomic<bool> running{false};
  std::atomic<std::size_t> open_clients{0};
  std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();

  std::vector<std::unique_ptr<Session>> sessions;  // closed ones (fd < 0) removed each loop
  std::uint64_t next_id = 0;
  std::uint64_t motion_id = 0;  // the motion session (0: none open)
  std::uint64_t msg_count = 0;
  bool held = false;  // the hold fault fired (once)
  std::vector<char> read_buf = std::vector<char>(64 * 1024);
  int udp_fd = -1;         // the realtime push's socket, bound to the listening address
  double next_push_t = 0;  // when the next datagram is due

  explicit Impl(SimConfig c) : cfg(c), faults(c.faults), core(std::move(c)) {
    detail::require(cfg.max_clients >= 1, "SimServer: max_clients must be >= 1");
  }

  double now() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  std::size_t open_count() const {
    std::size_t n = 0;
    for (const auto& s : sessions) n += s->fd >= 0 ? 1 : 0;
    return n;
  }

  Session* motion_session() {
    for (auto& s : sessions) {
      if (s->fd >= 0 && s->id == motion_id) return s.get();
    }
    return nullptr;
  }

  // Whether the delay and split faults apply to `s` (see SimFaults).
  bool faulted(const Session& s) { return motion_session() == nullptr || s.id == motion_id; }

  void close_session(Session& s) {
    // The end of a session: the logs on disk are complete up to here (a client may read them).
    {
      std::lock_guard<std::mutex> lock(mu);
      core.flush_logs();
    }
    sock::close_fd(s.fd);
    s.pending.clear();
    s.outq.clear();
    s.queued_bytes = 0;
    s.stalled = false;
    if (s.id == motion_id) motion_id = 0;
  }

  void enqueue(Session& s, std::string m, double t) {
    if (s.fd < 0) return;
    const double delay = faulted(s) ? faults.ack_delay_seconds : 0.0;
    const double ts = std::max(t + delay, s.last_send_t);
    s.last_send_t = ts;
    s.queued_bytes += m.size() + 2;
    s.outq.push_back({ts, std::move(m) + "\r\n"});
    if (s.queued_bytes > kMaxQueuedBytes) close_session(s);
  }

  // Replies to `from`, pushes to the motion session (none open: dropped), in their order.
  void route(Session* from, std::vector<SimOutput> outs, double t) {
    for (SimOutput& o : outs) {
      Session* to = o.push ? motion_session() : from;
      if (to != nullptr) enqueue(*to, std::move(o.text), t);
    }
  }

  // Sends what is due; false if the link broke.
  bool flush(Session& s, double t, bool ignore_timing) {
    const bool split = faults.split_replies > 0 && !ignore_timing && faulted(s);
    while (s.fd >= 0 && !s.outq.empty() && (ignore_timing || s.outq.front().t_send <= t)) {
      Out& o = s.outq.front();
      std::size_t n = o.bytes.size();
      if (split) n = std::min(n, faults.split_replies);
      const ssize_t w = ::send(s.fd, o.bytes.data(), n, MSG_NOSIGNAL);
      if (w < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
        if (errno == EINTR) continue;
        return false;
      }
      const auto sent = static_cast<std::size_t>(w);
      s.queued_bytes -= std::min(s.queued_bytes, sent);
      o.bytes.erase(0, sent);
      if (o.bytes.empty()) {
        s.outq.pop_front();
      } else if (split) {
        o.t_send = t + 0.001;  // the rest in a later segment
        return true;
      }
    }
    return true;
  }

  // Reads what has arrived on `s` and handles each message from its arrival time (see SimServer
  // in simulator.hpp): the stamp of a read is the kernel's receive time of its newest bytes; when
  // one read completes several messages (they reached the socket while this thread was not
  // reading, and the kernel coalesced them, keeping only the newest stamp), they are spread
  // evenly between the last time the socket was seen empty and that stamp — exact for the last
  // one, an estimate for the others (exact for a steady stream).
  void on_readable(Session& s) {
    for (int reads = 0; reads < kMaxReadsPerWake && s.fd >= 0 && !s.stalled; ++reads) {
      alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec))];
      iovec iov{read_buf.data(), read_buf.size()};
      msghdr msg{};
      msg.msg_iov = &iov;
      msg.msg_iovlen = 1;
      msg.msg_control = control;
      msg.msg_controllen = sizeof control;
      const ssize_t r = ::recvmsg(s.fd, &msg, 0);
      if (r < 0 && errno == EINTR) continue;
      if (r < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        s.empty_t = now();
        return;
      }
      if (r <= 0) {
        close_session(s);
        return;
      }
      const double stamp = arrival(msg);
      s.splitter.feed(std::string_view(read_buf.data(), static_cast<std::size_t>(r)));
      const std::size_t first = s.pending.size();
      while (auto ev = s.splitter.next()) s.pending.push_back({std::move(*ev), stamp});
      spread(s.pending, first, std::min(std::max(s.empty_t, s.floor_t), stamp), stamp);
      process_events(s, now());
    }
  }

  // The arrival times of pending[first..] (read at once, the newest bytes received at `stamp`,
  // the socket empty at `lo`): the pass-through frames evenly over (lo, stamp], as a steady
  // stream sends them; another message at the frame before it (a client sends its queries in
  // the period of a frame), or at lo.
  static void spread(std::deque<Pending>& pending, std::size_t first, double lo, double stamp) {
    const auto is_frame = [](const FrameEvent& ev) {
      return ev.is_message() && (ev.text.find("\"movej_canfd\"") != std::string::npos ||
                                 ev.text.find("\"movep_canfd\"") != std::string::npos);
    };
    std::size_t frames = 0;
    for (std::size_t i = first; i < pending.size(); ++i) frames += is_frame(pending[i].ev) ? 1 : 0;
    if (frames == 0) frames = pending.size() - first;  // none: every message counts as one
    const bool all = frames == pending.size() - first;
    double t = lo;
    std::size_t j = 0;
    for (std::size_t i = first; i < pending.size(); ++i) {
      if (all || is_frame(pending[i].ev)) {
        ++j;
        t = j == frames ? stamp : lo + (stamp - lo) * double(j) / double(frames);
      }
      pending[i].t = t;
    }
  }

  // The kernel's receive time (s since t0) of what `msg` read, from its SCM_TIMESTAMPNS stamp
  // (CLOCK_REALTIME, mapped onto our steady clock by its age now); the read time without one.
  double arrival(msghdr& msg) {
    const double t_read = now();
    const auto age = sock::rx_stamp_age(msg, kMaxStampAge);
    return age ? t_read - *age : t_read;
  }

  // Handles one message of `s` at its arrival time; returns its outputs, the command name and
  // whether the hold fault fires now.
  std::vector<SimOutput> handle_one(Session& s, const Pending& p, std::uint64_t k, double t_read,
                                    double& t, std::string& command, bool& hold) {
    std::vector<SimOutput> outs;
    std::lock_guard<std::mutex> lock(mu);
    t = std::max({p.t, s.floor_t, core.now()});
    if (t_read - t >= kLateRead) ++core.counters().late_reads;
    if (p.ev.is_message()) {
      const int injected = k == faults.error_at ? faults.error_code : 0;
      outs = core.handle_tagged(p.ev.text, t, k, injected, &command, s.peer_ip);
    } else {
      ++core.counters().framing_errors;
    }
    hold = faults.hold_after_frame != 0 && !held &&
           core.counters().pass_through >= faults.hold_after_frame;
    return outs;
  }

  // Handles the pending messages of `s` in order, each at its arrival time — never before the
  // previous one, a stall's end (floor_t) or the model's clock — until a fault stops it. The
  // faults act on the motion session (SimFaults).
  void process_events(Session& s, double t_read) {
    while (s.fd >= 0 && !s.stalled && !s.pending.empty()) {
      Pending p = std::move(s.pending.front());
      s.pending.pop_front();
      const std::uint64_t k = ++msg_count;
      double t = 0;
      bool hold = false;
      std::string command;
      std::vector<SimOutput> outs = handle_one(s, p, k, t_read, t, command, hold);
      s.floor_t = t;
      if (is_motion_command(command)) motion_id = s.id;
      if (!faults.ignore_command.empty() && command == faults.ignore_command) {
        outs.erase(std::remove_if(outs.begin(), outs.end(), [](auto& o) { return !o.push; }),
                   outs.end());
      }
      if (k == faults.malformed_reply_at) {
        const auto reply = std::find_if(outs.begin(), outs.end(), [](auto& o) { return !o.push; });
        if (reply == outs.end()) {
          outs.push_back({R"({"state":"joint_state","joint":[0,0,)", false});
        } else {
          reply->text.resize(reply->text.size() / 2);
        }
      }
      route(&s, std::move(outs), t);
      Session* m = motion_session();
      Session& target = m != nullptr ? *m : s;
      const bool drop_here = !faults.drop_on_command.empty() && command == faults.drop_on_command;
      if (drop_here) faults.drop_on_command.clear();  // once
      if ((faults.drop_after != 0 && k == faults.drop_after) || drop_here) {
        flush(target, t, true);
        close_session(target);
        continue;
      }
      if (hold) {
        held = true;
        std::this_thread::sleep_for(std::chrono::duration<double>(faults.hold_seconds));
      }
      if (faults.stall_after != 0 && k == faults.stall_after) {
        if (!flush(target, t, true)) {
          close_session(target);  // the replies up to message N still go out
        } else {
          target.stalled = true;
          target.stall_until = faults.stall_seconds > 0 ? t + faults.stall_seconds : kNever;
        }
      }
    }
  }

  // A stalled session that closed; the others read (EOF closes them).
  void reap() {
    for (auto& s : sessions) {
      if (s->fd < 0) continue;
      if (s->stalled) {
        if (peer_gone(s->fd)) close_session(*s);
      } else {
        on_readable(*s);
      }
    }
  }

  // Accepts every pending connection; beyond max_clients open ones (after reaping those whose
  // peer has gone) it is closed at once and counted.
  void accept_clients() {
    for (;;) {
      sockaddr_in addr{};
      socklen_t len = sizeof addr;
      const int fd = ::accept(listen_fd, reinterpret_cast<sockaddr*>(&addr), &len);
      if (fd < 0) {
        if (errno == EINTR) continue;
        return;  // EAGAIN: none left (or out of descriptors: retried at the next wake)
      }
      if (open_count() >= cfg.max_clients) reap();
      if (open_count() >= cfg.max_clients) {
        {
          std::lock_guard<std::mutex> lock(mu);
          ++core.counters().refused;  // before the client can see the close
        }
        ::close(fd);
        continue;
      }
      auto s = std::make_unique<Session>(limits(cfg));
      s->fd = fd;
      s->id = ++next_id;
      char ip[INET_ADDRSTRLEN] = {};
      if (::inet_ntop(AF_INET, &addr.sin_addr, ip, sizeof ip) != nullptr) s->peer_ip = ip;
      sock::set_nonblocking(fd);
      sock::set_nodelay(fd);
      sock::enable_rx_timestamps(fd);  // refused: read times (see arrival())
      s->floor_t = s->empty_t = now();
      sessions.push_back(std::move(s));
      open_clients = open_count();  // before any reply can reach it
      std::lock_guard<std::mutex> lock(mu);
      ++core.counters().connections;
    }
  }

  void end_stalls(double t) {
    for (auto& s : sessions) {
      if (s->fd >= 0 && s->stalled && t >= s->stall_until) {
        // What arrived during the stall is handled from now on (a stalled controller did not
        // execute it).
        s->stalled = false;
        s->floor_t = std::max(s->floor_t, t);
        process_events(*s, t);
      }
    }
  }

  // The UDP realtime push (RealtimePush): while enabled and a client is connected, a datagram
  // every period with the arm's state at t, to the configured address. A send that comes late
  // (this thread ran late) is not made up: the next is one period after it.
  void realtime_push(double t) {
    std::string datagram;
    sockaddr_in to{};
    {
      std::lock_guard<std::mutex> lock(mu);
      const RealtimePush& p = core.realtime_push();
      if (udp_fd < 0 || !p.enable || open_count() == 0 ||
          (faults.push_stop_after != 0 && core.counters().udp_pushes >= faults.push_stop_after)) {
        next_push_t = t;
        return;
      }
      if (t < next_push_t) return;
      next_push_t = t - next_push_t >= p.period() ? t + p.period() : next_push_t + p.period();
      to.sin_family = AF_INET;
      to.sin_port = htons(p.port);
      if (::inet_pton(AF_INET, p.ip.c_str(), &to.sin_addr) != 1) return;  // checked when set
      datagram = core.realtime_datagram() + "\r\n";
      const std::uint64_t k = ++core.counters().udp_pushes;
      if (k == faults.push_truncate_at) datagram.resize(datagram.size() / 2);
    }
    const ssize_t w = ::sendto(udp_fd, datagram.data(), datagram.size(), MSG_DONTWAIT,
                               reinterpret_cast<const sockaddr*>(&to), sizeof to);
    if (w < 0) {
      std::lock_guard<std::mutex> lock(mu);
      ++core.counters().udp_errors;  // e.g. ECONNREFUSED after an ICMP: nobody listens yet
    }
  }

  void loop() {
    std::vector<pollfd> fds;
    while (running.load()) {
      double t = now();
      end_stalls(t);
      fds.assign(1, pollfd{listen_fd, POLLIN, 0});
      bool want_out = false;
      for (const auto& s : sessions) {
        const bool out = !s->stalled && !s->outq.empty() && s->outq.front().t_send <= t;
        want_out = want_out || out;
        short ev = s->stalled ? POLLRDHUP : POLLIN;
        if (out) ev = static_cast<short>(ev | POLLOUT);
        fds.push_back({s->fd, ev, 0});
      }
      const int rc = ::poll(fds.data(), fds.size(), want_out ? 0 : 1);
      t = now();
      if (rc > 0) {
        for (std::size_t i = 1; i < fds.size(); ++i) {
          Session& s = *sessions[i - 1];
          if ((fds[i].revents & (POLLERR | POLLHUP | POLLNVAL | POLLRDHUP)) != 0 &&
              (fds[i].revents & POLLIN) == 0) {
            close_session(s);
          }
        }
        if ((fds[0].revents & POLLIN) != 0) accept_clients();
      }
      // Read whatever has arrived up to now, poll's event or not, before the model advances to
      // t: a frame that came between poll's return and t is handled at its arrival, not after
      // ticks that already ran past it.
      for (std::size_t i = 0; i < sessions.size(); ++i) {
        if (sessions[i]->fd >= 0 && !sessions[i]->stalled) on_readable(*sessions[i]);
      }
      std::vector<std::string> pushes;
      {
        std::lock_guard<std::mutex> lock(mu);
        t = std::max(t, core.now());
        pushes = core.advance(t);
      }
      if (Session* m = motion_session()) {
        for (std::string& p : pushes) enqueue(*m, std::move(p), t);
      }
      for (auto& s : sessions) {
        if (s->fd >= 0 && !s->stalled && !flush(*s, t, false)) close_session(*s);
      }
      realtime_push(t);
      sessions.erase(
          std::remove_if(sessions.begin(), sessions.end(), [](const auto& s) { return s->fd < 0; }),
          sessions.end());
      open_clients = sessions.size();
    }
  }
};

SimServer::SimServer(SimConfig config) : impl_(std::make_unique<Impl>(std::move(config))) {}

SimServer::~SimServer() {
  stop();
}

Status SimServer::start(const std::string& host, std::uint16_t port) {
  detail::require(!impl_->running.load() && impl_->listen_fd < 0,
                  "SimServer::start: already started");
  std::string err;
  const auto addr = sock::resolve(host, port, err);
  if (!addr) return Status::failure(StatusCode::connect_failed, err);
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return Status::failure(StatusCode::connect_failed, sock::errno_text(errno));
  int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&*addr), sizeof *addr) != 0 ||
      ::listen(fd, SOMAXCONN) != 0) {
    const int e = errno;
    sock::close_fd(fd);
    return Status::failure(
        StatusCode::connect_failed,
        "cannot listen on " + host + ":" + std::to_string(port) + ": " + sock::errno_text(e));
  }
  sock::set_nonblocking(fd);
  sockaddr_in bound{};
  socklen_t len = sizeof bound;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &len);
  impl_->bound_port = ntohs(bound.sin_port);
  impl_->listen_fd = fd;
  // The push leaves from the address clients connect to (RealMan's SDK names the arm by the
  // datagram's sender address).
  impl_->udp_fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in udp_addr = *addr;
  udp_addr.sin_port = 0;
  if (impl_->udp_fd >= 0 &&
      ::bind(impl_->udp_fd, reinterpret_cast<const sockaddr*>(&udp_addr), sizeof udp_addr) != 0) {
    sock::close_fd(impl_->udp_fd);  // no push; TCP still served
  }
  impl_->t0 = std::chrono::steady_clock::now();
  impl_->running = true;
  impl_->thread = std::thread([this] { impl_->loop(); });
  return Status::success();
}

std::uint16_t SimServer::port() const {
  return impl_->bound_port;
}

std::chrono::steady_clock::time_point SimServer::start_time() const {
  return impl_->t0;  // set in start(), before the thread: read-only afterwards
}

void SimServer::stop() {
  if (impl_->running.exchange(false) && impl_->thread.joinable()) impl_->thread.join();
  for (auto& s : impl_->sessions) impl_->close_session(*s);
  impl_->sessions.clear();
  impl_->open_clients = 0;
  sock::close_fd(impl_->listen_fd);
  sock::close_fd(impl_->udp_fd);
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->core.flush_logs();
}

Joints SimServer::joints() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->core.joints();
}
int SimServer::arm_error() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->core.arm_error();
}
bool SimServer::moving() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->core.moving();
}
SimCounters SimServer::counters() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->core.counters();
}
std::size_t SimServer::clients() const {
  return impl_->open_clients.load();
}
std::vector<ExecRecord> SimServer::executed() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->core.executed();
}
std::vector<CommandRecord> SimServer::commands() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->core.commands();
}

}  // namespace scrubplan::robot
