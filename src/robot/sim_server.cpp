// The simulator's TCP side: one client at a time, poll()-driven, faults injected here
// (see include/scrubplan/robot/simulator.hpp).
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
}  // namespace

struct SimServer::Impl {
  SimConfig cfg;
  SimFaults faults;
  mutable std::mutex mu;
  SimCore core;
  FrameSplitter splitter;
  int listen_fd = -1;
  int client_fd = -1;
  std::uint16_t bound_port = 0;
  std::thread thread;
  std::atomic<bool> running{false};
  std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();

  struct Out {
    double t_send;
    std::string bytes;
  };
  std::deque<Out> outq;
  std::size_t queued_bytes = 0;
  double last_send_t = 0;
  std::uint64_t msg_count = 0;
  bool stalled = false;
  double stall_until = 0;
  bool held = false;   // the hold fault fired (once)
  double floor_t = 0;  // no message is handled before this (the previous one, a stall's end)
  double empty_t = 0;  // when the socket was last seen without unread bytes
  struct Pending {
    FrameEvent ev;
    double t;  // arrival (s since t0)
  };
  std::deque<Pending> pending;  // framed, not yet handled (a stall holds them)
  std::vector<char> read_buf = std::vector<char>(64 * 1024);

  explicit Impl(SimConfig c)
      : cfg(c), faults(c.faults), core(std::move(c)), splitter(limits(cfg)) {}

  static FramingLimits limits(const SimConfig& c) {
    FramingLimits l;
    l.max_message_bytes = c.max_message_bytes;
    l.crlf_ends_unclosed = false;  // commands may be pretty-printed
    return l;
  }

  double now() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  void drop_client() {
    // The end of a session: the logs on disk are complete up to here (a client may read them).
    core.flush_logs();
    sock::close_fd(client_fd);
    splitter.reset();
    pending.clear();
    outq.clear();
    queued_bytes = 0;
    stalled = false;
  }

  void enqueue(std::vector<std::string> msgs, double t) {
    for (std::string& m : msgs) {
      const double ts = std::max(t + faults.ack_delay_seconds, last_send_t);
      last_send_t = ts;
      queued_bytes += m.size() + 2;
      outq.push_back({ts, std::move(m) + "\r\n"});
    }
    if (queued_bytes > kMaxQueuedBytes) drop_client();
  }

  // Sends what is due; false if the link broke.
  bool flush(double t, bool ignore_timing) {
    while (client_fd >= 0 && !outq.empty() && (ignore_timing || outq.front().t_send <= t)) {
      Out& o = outq.front();
      std::size_t n = o.bytes.size();
      if (faults.split_replies > 0 && !ignore_timing) n = std::min(n, faults.split_replies);
      const ssize_t w = ::send(client_fd, o.bytes.data(), n, MSG_NOSIGNAL);
      if (w < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
        if (errno == EINTR) continue;
        return false;
      }
      const auto sent = static_cast<std::size_t>(w);
      queued_bytes -= std::min(queued_bytes, sent);
      o.bytes.erase(0, sent);
      if (o.bytes.empty()) {
        outq.pop_front();
      } else if (faults.split_replies > 0 && !ignore_timing) {
        o.t_send = t + 0.001;  // the rest in a later segment
        return true;
      }
    }
    return true;
  }

  // Reads what has arrived and handles each message from its arrival time (see SimServer in
  // simulator.hpp): the stamp of a read is the kernel's receive time of its newest bytes; when
  // one read completes several messages (they reached the socket while this thread was not
  // reading, and the kernel coalesced them, keeping only the newest stamp), they are spread
  // evenly between the last time the socket was seen empty and that stamp — exact for the last
  // one, an estimate for the others (exact for a steady stream).
  void on_readable() {
    for (int reads = 0; reads < kMaxReadsPerWake && client_fd >= 0 && !stalled; ++reads) {
      alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec))];
      iovec iov{read_buf.data(), read_buf.size()};
      msghdr msg{};
      msg.msg_iov = &iov;
      msg.msg_iovlen = 1;
      msg.msg_control = control;
      msg.msg_controllen = sizeof control;
      const ssize_t r = ::recvmsg(client_fd, &msg, 0);
      if (r < 0 && errno == EINTR) continue;
      if (r < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        empty_t = now();
        return;
      }
      if (r <= 0) {
        drop_client();
        return;
      }
      const double stamp = arrival(msg);
      splitter.feed(std::string_view(read_buf.data(), static_cast<std::size_t>(r)));
      const std::size_t first = pending.size();
      while (auto ev = splitter.next()) pending.push_back({std::move(*ev), stamp});
      spread(first, std::min(std::max(empty_t, floor_t), stamp), stamp);
      process_events(now());
    }
  }

  // The arrival times of pending[first..] (read at once, the newest bytes received at `stamp`,
  // the socket empty at `lo`): the pass-through frames evenly over (lo, stamp], as a steady
  // stream sends them; another message at the frame before it (a client sends its queries in
  // the period of a frame), or at lo.
  void spread(std::size_t first, double lo, double stamp) {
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
    double t = t_read;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level != SOL_SOCKET || c->cmsg_type != SCM_TIMESTAMPNS) continue;
      timespec stamp{}, real{};
      std::memcpy(&stamp, CMSG_DATA(c), sizeof stamp);
      if (stamp.tv_sec == 0 || ::clock_gettime(CLOCK_REALTIME, &real) != 0) continue;
      const double age =
          double(real.tv_sec - stamp.tv_sec) + 1e-9 * double(real.tv_nsec - stamp.tv_nsec);
      if (age >= 0 && age <= kMaxStampAge) t = t_read - age;
    }
    return t;
  }

  // Handles the pending messages in order, each at its arrival time — never before the
  // previous one, a stall's end (floor_t) or the model's clock — until a fault stops it.
  void process_events(double t_read) {
    while (client_fd >= 0 && !stalled && !pending.empty()) {
      Pending p = std::move(pending.front());
      pending.pop_front();
      const FrameEvent& ev = p.ev;
      const std::uint64_t k = ++msg_count;
      double t = 0;
      bool hold = false;
      std::vector<std::string> replies;
      {
        std::lock_guard<std::mutex> lock(mu);
        t = std::max({p.t, floor_t, core.now()});
        if (t_read - t >= kLateRead) ++core.counters().late_reads;
        if (ev.is_message()) {
          const int injected = k == faults.error_at ? faults.error_code : 0;
          replies = core.handle(ev.text, t, k, injected);
        } else {
          ++core.counters().framing_errors;
        }
        hold = faults.hold_after_frame != 0 && !held &&
               core.counters().pass_through >= faults.hold_after_frame;
      }
      floor_t = t;
      if (k == faults.malformed_reply_at) {
        if (replies.empty()) {
          replies.push_back(R"({"state":"joint_state","joint":[0,0,)");
        } else {
          replies.front().resize(replies.front().size() / 2);
        }
      }
      enqueue(std::move(replies), t);
      if (faults.drop_after != 0 && k == faults.drop_after) {
        flush(t, true);
        drop_client();
        return;
      }
      if (hold) {
        held = true;
        std::this_thread::sleep_for(std::chrono::duration<double>(faults.hold_seconds));
      }
      if (faults.stall_after != 0 && k == faults.stall_after) {
        if (!flush(t, true)) drop_client();  // the replies up to message N still go out
        stalled = true;
        stall_until = faults.stall_seconds > 0 ? t + faults.stall_seconds : kNever;
        return;
      }
    }
  }

  void accept_client() {
    sockaddr_in addr{};
    socklen_t len = sizeof addr;
    const int fd = ::accept(listen_fd, reinterpret_cast<sockaddr*>(&addr), &len);
    if (fd < 0) return;
    drop_client();  // one client at a time: the newest wins
    client_fd = fd;
    sock::set_nonblocking(client_fd);
    sock::set_nodelay(client_fd);
    sock::enable_rx_timestamps(client_fd);  // refused: read times (see arrival())
    floor_t = empty_t = now();
    std::lock_guard<std::mutex> lock(mu);
    ++core.counters().connections;
  }

  void loop() {
    while (running.load()) {
      double t = now();
      if (stalled && t >= stall_until) {
        // What arrived during the stall is handled from now on (a stalled controller did not
        // execute it).
        stalled = false;
        floor_t = std::max(floor_t, t);
        process_events(t);
      }
      pollfd fds[2];
      nfds_t n = 0;
      fds[n++] = {listen_fd, POLLIN, 0};
      const bool want_out = !stalled && !outq.empty() && outq.front().t_send <= t;
      if (client_fd >= 0) {
        short ev = 0;
        ev = static_cast<short>(ev | (stalled ? POLLRDHUP : POLLIN));
        if (want_out) ev = static_cast<short>(ev | POLLOUT);
        fds[n++] = {client_fd, ev, 0};
      }
      int timeout_ms = 1;
      if (want_out) timeout_ms = 0;
      const int rc = ::poll(fds, n, timeout_ms);
      t = now();
      if (rc > 0) {
        if ((fds[0].revents & POLLIN) != 0) accept_client();
        if (n > 1 && client_fd == fds[1].fd) {
          if ((fds[1].revents & (POLLERR | POLLHUP | POLLNVAL | POLLRDHUP)) != 0 &&
              (fds[1].revents & POLLIN) == 0) {
            drop_client();
          }
        }
      }
      // Read whatever has arrived up to now, poll's event or not, before the model advances to
      // t: a frame that came between poll's return and t is handled at its arrival, not after
      // ticks that already ran past it.
      if (client_fd >= 0 && !stalled) {
        on_readable();
        t = std::max(t, floor_t);
      }
      std::vector<std::string> pushes;
      {
        std::lock_guard<std::mutex> lock(mu);
        pushes = core.advance(t);
      }
      if (client_fd >= 0) {
        enqueue(std::move(pushes), t);
        if (!stalled && !flush(t, false)) drop_client();
      }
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
      ::listen(fd, 4) != 0) {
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
  impl_->drop_client();
  sock::close_fd(impl_->listen_fd);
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
std::vector<ExecRecord> SimServer::executed() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->core.executed();
}
std::vector<CommandRecord> SimServer::commands() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->core.commands();
}

}  // namespace scrubplan::robot
