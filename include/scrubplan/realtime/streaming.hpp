// scrubplan/realtime/streaming.hpp — two threads and a FIFO (the paper's Fig. 8): a producer plans
// the motion chunk by chunk and pushes joint setpoints into a bounded lock-free SPSC queue; a
// streaming thread sends one setpoint per controller period, at absolute deadlines
// (start + k·T, so lateness never accumulates), to a Sink (the RM-65 client, a test double, …).
//
//   Stream<Sink> stream(sink, options);
//   StreamReport r = stream.run([&](auto push) {          // runs on the calling thread
//     while (auto chunk = planner.next()) for (auto& sp : chunk->setpoints) if (!push(sp.q))
//     return;
//   });
//
// The producer's push(q) blocks (sleeping 50 µs at a time) while the queue is full and returns
// false once the stream has stopped (the producer should then return). Setpoints are numbered
// 0, 1, 2, … in push order; the streaming thread sends them in that order, each exactly once.
//
// The first send may take long (a sink that first moves the arm to the first setpoint with a
// planned move): the deadlines are anchored at its return.
//
// Underrun. A period that finds the queue empty while the producer is still working sends
// nothing: the arm holds the last setpoint (the RM-65's pass-through mode keeps its last target),
// and the period is counted. The deadlines stay absolute; the queued setpoints that follow are
// sent one per period from the next deadline. (With SegmentedPlanner every chunk ends at rest, so
// an underrun between chunks holds a resting arm.)
//
// Lateness. A send that leaves more than half a period after its deadline re-anchors the
// deadlines at its own time (a slip): the arm then gets the next setpoint a period later, as
// planned, instead of a burst of late ones (which would move it faster than the plan). Each
// wait sleeps until `spin` before the deadline and spins the rest. The streaming thread runs under
// SCHED_FIFO when asked and permitted; otherwise (Linux) at normal priority with a timer slack of
// 1 ns (not 50 µs) and a short scheduler slice (EEVDF, Linux ≥ 6.12: a thread that asks for a
// short slice preempts a CPU-bound one sooner when it wakes), neither of which needs privileges.
//
// Failures. Every send and every poll (called once per period, after the send) may report a
// SinkError: a lost link, a controller error code, a stall (the sink's own watchdog), a malformed
// reply. Then the stream stops sending, calls sink.stop() (a slow stop), stops the producer and
// reports: the error, the number of setpoints sent, the number the receiver acknowledged
// (sink.acknowledged(): a prefix of the sent ones) and so the index of the last acknowledged
// setpoint, and whether the stop was confirmed. Nothing is re-sent after a failure. Every failure
// and every cancel ends in sink.stop(), also before the first setpoint was sent: a sink's first
// send may have started a planned move that failed or was cancelled midway, and the stop of an
// arm at rest costs one request and confirms where it is.
//
// Counters: time to first command (from run() to the first send), the producer's busy time, the
// largest queue depth, underruns, and the lateness of every send after its deadline (p50, p99,
// max). Cancel from another thread with cancel(): the stream then stops like after a failure; a
// sink with a member `void interrupt()` (thread-safe) is also interrupted, so that a send blocked
// in a planned move returns at once (ClientSink's move to the start).
//
// Sink (any type with these members; called from the streaming thread only):
//   std::optional<SinkError> send(std::size_t index, const Joints& q);
//   std::optional<SinkError> poll();                 // once per period, after the send
//   std::optional<SinkError> finish(double timeout_s);  // after the last setpoint: wait for acks
//   std::size_t acknowledged() const;               // setpoints the receiver confirmed (prefix)
//   bool stop();                                    // slow stop; true when confirmed
//   void interrupt();     // optional, thread-safe: make a blocked send() return (cancel())
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <functional>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#if defined(__unix__) || defined(__APPLE__)
#include <pthread.h>
#include <sched.h>
#endif
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__linux__)
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

#include "scrubplan/error.hpp"
#include "scrubplan/realtime/spsc_queue.hpp"

namespace scrubplan {

namespace detail {

/// Asks the kernel for a scheduler slice of `seconds` for the calling thread, keeping its policy
/// (only SCHED_OTHER threads are changed) and nice value. True when the kernel reports that
/// slice back (Linux ≥ 6.12: EEVDF custom slices, clamped to 0.1–100 ms; older kernels accept
/// and ignore it, and report 0). No privilege is needed.
inline bool request_scheduler_slice(double seconds) {
#if defined(__linux__) && defined(SYS_sched_setattr) && defined(SYS_sched_getattr)
  struct Attr {  // the kernel's struct sched_attr, first version (48 bytes)
    std::uint32_t size, policy;
    std::uint64_t flags;
    std::int32_t nice;
    std::uint32_t priority;
    std::uint64_t runtime, deadline, period;
  };
  if (!(seconds > 0) || sched_getscheduler(0) != SCHED_OTHER) return false;
  const auto ns = static_cast<std::uint64_t>(std::min(seconds, 0.1) * 1e9);
  errno = 0;
  const int nice = getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)));
  if (errno != 0) return false;
  Attr a{};
  a.size = sizeof(Attr);
  a.policy = SCHED_OTHER;
  a.nice = nice;
  a.runtime = ns;
  if (syscall(SYS_sched_setattr, 0, &a, 0u) != 0) return false;
  Attr got{};
  if (syscall(SYS_sched_getattr, 0, &got, static_cast<unsigned>(sizeof(Attr)), 0u) != 0)
    return false;
  // Granted: the slice read back is the request, or the kernel's clamp of it (≥ 0.1 ms).
  return got.runtime > 0 && got.runtime <= std::max<std::uint64_t>(ns, 100000);
#else
  (void)seconds;
  return false;
#endif
}

/// The calling thread's CPU (Linux), or -1.
inline int current_cpu() {
#if defined(__linux__)
  return sched_getcpu();
#else
  return -1;
#endif
}

/// `seconds` clamped to [0, most] as a steady-clock duration (the options' times).
inline std::chrono::steady_clock::duration steady_duration(
    double seconds, double most = std::numeric_limits<double>::infinity()) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(std::max(0.0, std::min(seconds, most))));
}

/// Whether a sink has `void interrupt()` (Stream::cancel() calls it).
template <typename Sink, typename = void>
struct has_interrupt : std::false_type {};
template <typename Sink>
struct has_interrupt<Sink, std::void_t<decltype(std::declval<Sink&>().interrupt())>>
    : std::true_type {};

/// A spin-wait hint to the CPU.
inline void cpu_relax() {
#if defined(__SSE2__)
  _mm_pause();
#endif
}

/// Sets the calling thread's timer slack to 1 ns (Linux); true when set.
inline bool set_fine_timer_slack() {
#if defined(__linux__)
  return prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL) == 0;
#else
  return false;
#endif
}

}  // namespace detail

/// What a sink reports when it cannot go on. `code` is the controller's error code when known.
struct SinkError {
  std::string message;
  int code = 0;
};

enum class StreamStatus {
  ok,               ///< every produced setpoint sent (and acknowledged, where the sink acks)
  sink_failed,      ///< the sink reported an error (link, controller, stall, protocol)
  producer_failed,  ///< the producer threw; what it produced before was sent
  cancelled,        ///< cancel() was called
};

inline const char* to_string(StreamStatus s) {
  switch (s) {
    case StreamStatus::ok:
      return "ok";
    case StreamStatus::sink_failed:
      return "sink failed";
    case StreamStatus::producer_failed:
      return "producer failed";
    case StreamStatus::cancelled:
      return "cancelled";
  }
  return "unknown";
}

struct StreamOptions {
  double period = 0.01;               ///< controller period T (s)
  std::size_t queue_capacity = 8192;  ///< setpoints (rounded up to a power of two)
  double finish_timeout = 1.0;        ///< s to wait for the last acknowledgements
  /// Send nothing until this many setpoints are queued or the producer is done (a cushion
  /// against underruns; 1 = start with the first setpoint).
  std::size_t start_after = 1;
  /// Before the first send, for this long after run() starts (s): poll the queue without
  /// sleeping while the streaming thread runs on another CPU than the producer (Linux; the
  /// producer's CPU as of run() and of its last push), so that the first setpoint leaves within
  /// microseconds of its push instead of after a sleep and a wake-up (50 µs to over 1 ms on a
  /// VM). On the producer's CPU it sleeps 50 µs between polls, never taking the CPU from the
  /// planning it waits for. 0: always sleep.
  double start_spin = 5e-3;
  /// After the constructor has started the streaming thread, for this long (s): the thread
  /// polls for run() (yielding its CPU each time) before it sleeps on a condition variable, so
  /// that a run() soon after construction does not wait for a sleeping thread's wake-up (on a VM
  /// an idle vCPU can take over a millisecond to run it again). 0: sleep at once.
  double ready_spin = 20e-3;
  /// Sleep until this long before each deadline, then spin to it (s): trims the wake-up latency
  /// of the sleep at the cost of a little CPU (1 % at 10 ms with the default).
  double spin = 100e-6;
  /// > 0: run the streaming thread under SCHED_FIFO at this priority while streaming (needs
  /// CAP_SYS_NICE or root; without it the stream runs at normal priority and reports so).
  int realtime_priority = 0;
  /// At normal priority: the scheduler slice to ask for (s; Linux ≥ 6.12 honours 0.1–100 ms
  /// through sched_setattr, older kernels ignore it). 0 leaves the kernel's default (≈ 3 ms).
  double scheduler_slice = 100e-6;
  /// At normal priority: set the streaming thread's timer slack to 1 ns (Linux; the default of
  /// 50 µs lets every sleep end up to 50 µs late).
  bool fine_timer_slack = true;
};

/// Percentiles of a set of durations (s).
struct DurationStats {
  double p50 = 0, p99 = 0, max = 0;
  std::size_t count = 0;
};

/// Nearest-rank percentiles; an empty set gives zeros. Sorts `v`.
inline DurationStats duration_stats(std::vector<double>& v) {
  DurationStats d;
  d.count = v.size();
  if (v.empty()) return d;
  std::sort(v.begin(), v.end());
  const auto rank = [&](double p) {
    const auto k = static_cast<std::size_t>(std::ceil(p * double(v.size())));
    return v[std::min(v.size() - 1, k > 0 ? k - 1 : 0)];
  };
  d.p50 = rank(0.50);
  d.p99 = rank(0.99);
  d.max = v.back();
  return d;
}

struct StreamReport {
  StreamStatus status = StreamStatus::ok;
  std::string message;           ///< the failure, when status ≠ ok
  int controller_code = 0;       ///< the sink's error code, when it gave one
  std::size_t produced = 0;      ///< setpoints the producer pushed
  std::size_t sent = 0;          ///< setpoints sent: indices [0, sent)
  std::size_t acknowledged = 0;  ///< the receiver confirmed indices [0, acknowledged)
  /// The last acknowledged setpoint's index (nullopt: none).
  std::optional<std::size_t> last_acknowledged() const {
    if (acknowledged == 0) return std::nullopt;
    return acknowledged - 1;
  }
  bool stop_sent = false;            ///< a failure or cancel made the stream call sink.stop()
  bool stop_confirmed = false;       ///< … and the sink confirmed the stop
  double time_to_first_command = 0;  ///< s from run() to the first send (0 if none)
  /// s from run() until the streaming thread began its session (its wake-up: it can send only
  /// from then on)
  double session_start = 0;
  double producer_busy = 0;   ///< s the producer spent outside push() (planning)
  double producer_wall = 0;   ///< s from run() until the producer returned
  double stream_time = 0;     ///< s from the first send to the last period
  std::size_t periods = 0;    ///< periods from the first send on (sends + underruns + idle)
  std::size_t underruns = 0;  ///< periods with the queue empty while the producer was working
  /// Sends later than half a period: the deadlines were re-anchored after each (time stretched,
  /// never a burst of late setpoints that would move the arm faster than planned).
  std::size_t slips = 0;
  bool realtime = false;        ///< the streaming thread ran under SCHED_FIFO
  bool realtime_asked = false;  ///< StreamOptions::realtime_priority > 0
  /// At normal priority: the kernel granted StreamOptions::scheduler_slice (read back).
  bool short_slice = false;
  bool fine_timer_slack = false;  ///< at normal priority: the 1 ns timer slack was set
  std::size_t max_queue_depth = 0;
  DurationStats lateness;  ///< each send's delay after its deadline
};

/// How the streaming thread was scheduled, for a report: "SCHED_FIFO", "normal priority, short
/// scheduler slice", "normal priority", each normal one prefixed "SCHED_FIFO refused: " when
/// SCHED_FIFO was asked for.
inline std::string describe_scheduling(const StreamReport& r) {
  if (r.realtime) return "SCHED_FIFO";
  return std::string(r.realtime_asked ? "SCHED_FIFO refused: " : "") + "normal priority" +
         (r.short_slice ? ", short scheduler slice" : "");
}

/// A sink that takes every setpoint at once and acknowledges it: dry runs (plan at the
/// producer's pace through the same code path) and benchmarks.
template <typename Joints = Eigen::Matrix<double, 6, 1>>
struct NullSink {
  std::size_t sent = 0;
  std::optional<SinkError> send(std::size_t /*index*/, const Joints& /*q*/) {
    ++sent;
    return std::nullopt;
  }
  std::optional<SinkError> poll() { return std::nullopt; }
  std::optional<SinkError> finish(double /*timeout_s*/) { return std::nullopt; }
  std::size_t acknowledged() const { return sent; }
  bool stop() { return true; }
};

/// The two-thread streamer over a Sink (see the file comment). One run() per object.
template <typename Sink, typename Joints = Eigen::Matrix<double, 6, 1>>
class Stream {
 public:
  /// Starts the streaming thread and returns once it runs, waiting for run(): creating a thread
  /// (0.2–0.4 ms on these VMs: the clone and its stack's mapping) and its start (up to 1 ms
  /// more) are not on the path to the first command.
  /// @throws scrubplan::Error if the period is not finite and > 0 or start_after is 0.
  Stream(Sink& sink, StreamOptions options = {})
      : sink_(sink), o_(options), queue_(options.queue_capacity) {
    detail::require(std::isfinite(o_.period) && o_.period > 0,
                    "Stream: the period must be finite and > 0, got ", o_.period);
    detail::require(o_.start_after >= 1, "Stream: start_after must be >= 1");
    worker_ = std::thread([this] {
      started_.store(true, std::memory_order_release);
      const auto until =
          std::chrono::steady_clock::now() + detail::steady_duration(o_.ready_spin, 1.0);
      while (!posted_.load(std::memory_order_acquire) && std::chrono::steady_clock::now() < until) {
        std::this_thread::yield();
      }
      std::function<void()>* job = nullptr;
      {
        std::unique_lock<std::mutex> lock(m_);
        cv_.wait(lock, [this] { return job_ != nullptr || quit_; });
        job = job_;
      }
      if (job) (*job)();
      std::lock_guard<std::mutex> lock(m_);
      job_done_ = true;
      cv_.notify_all();
    });
    while (!started_.load(std::memory_order_acquire)) std::this_thread::yield();
  }
  Stream(const Stream&) = delete;
  Stream& operator=(const Stream&) = delete;
  /// Ends the streaming thread (at once when run() was never called).
  ~Stream() {
    {
      std::lock_guard<std::mutex> lock(m_);
      quit_ = true;
    }
    posted_.store(true, std::memory_order_release);
    cv_.notify_all();
    worker_.join();
  }

  /// Asks the stream to stop (thread-safe): it slow-stops the sink and reports cancelled. A sink
  /// with `interrupt()` is interrupted too (a send blocked in a planned move returns).
  void cancel() {
    cancel_.store(true, std::memory_order_release);
    if constexpr (detail::has_interrupt<Sink>::value) sink_.interrupt();
  }

  /// The queue's current depth (thread-safe snapshot).
  std::size_t queue_depth() const { return queue_.size(); }
  /// Setpoints sent so far (thread-safe).
  std::size_t sent() const { return sent_.load(std::memory_order_acquire); }

  /// Runs `produce(push)` on the calling thread (the producer) and streams on the thread the
  /// constructor started, woken first, until the producer is done and its setpoints are sent,
  /// or a failure / cancel. `push` is `bool(const Joints&)`. The sink is called from the
  /// streaming thread only (and from the calling thread after it has ended, to stop the arm
  /// after a producer failure). Once per object.
  /// @throws scrubplan::Error when called a second time.
  template <typename Produce>
  StreamReport run(Produce&& produce) {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    {
      // The streaming thread's one session is over once a run() has returned.
      std::lock_guard<std::mutex> lock(m_);
      detail::require(!job_done_, "Stream::run: once per Stream");
    }
    StreamReport r;
    Session ss(t0, r);
    std::exception_ptr producer_error;
    // The streaming thread's session, handed to it first: its wake-up overlaps the producer's
    // first chunk.
    std::function<void()> session([this, &ss] { stream_session(ss); });
    {
      std::lock_guard<std::mutex> lock(m_);
      job_ = &session;
    }
    posted_.store(true, std::memory_order_release);
    cv_.notify_all();
    // The producer: this thread.
    double waiting = 0;
    const auto push = [&](const Joints& q) {
      Item item{ss.produced.load(std::memory_order_relaxed), q};
      if (!item.q.allFinite()) {
        throw Error("Stream: the producer pushed a non-finite setpoint (index " +
                    std::to_string(item.index) + ")");
      }
      // Only the first send's wait reads it.
      if (sent_.load(std::memory_order_relaxed) == 0) {
        ss.producer_cpu.store(detail::current_cpu(), std::memory_order_relaxed);
      }
      const auto w0 = clock::now();
      while (!queue_.try_push(item)) {
        if (stopping_.load(std::memory_order_acquire)) return false;
        std::this_thread::sleep_for(std::chrono::microseconds(50));
      }
      waiting += std::chrono::duration<double>(clock::now() - w0).count();
      ss.produced.fetch_add(1, std::memory_order_release);
      return !stopping_.load(std::memory_order_acquire);
    };
    try {
      produce(push);
    } catch (...) {
      producer_error = std::current_exception();
    }
    const double wall = std::chrono::duration<double>(clock::now() - t0).count();
    const double busy = wall - waiting;
    ss.producer_done.store(true, std::memory_order_release);
    {
      std::unique_lock<std::mutex> lock(m_);
      cv_.wait(lock, [this] { return job_done_; });
      job_ = nullptr;  // `session` ends with this call
    }
    r.produced = ss.produced.load(std::memory_order_acquire);
    r.producer_busy = busy;
    r.producer_wall = wall;
    if (producer_error && r.status == StreamStatus::ok) {
      r.status = StreamStatus::producer_failed;
      try {
        std::rethrow_exception(producer_error);
      } catch (const std::exception& e) {
        r.message = e.what();
      } catch (...) {
        r.message = "unknown exception";
      }
      r.stop_sent = true;
      r.stop_confirmed = sink_.stop();
    }
    return r;
  }

 private:
  // What run() shares with its session on the streaming thread.
  struct Session {
    std::chrono::steady_clock::time_point t0;  ///< run()'s start
    StreamReport& r;                           ///< filled by both, the producer's part last
    std::atomic<bool> producer_done{false};
    std::atomic<std::size_t> produced{0};
    /// Where the producer runs (start_spin: the streaming thread spins only on another CPU).
    std::atomic<int> producer_cpu{detail::current_cpu()};
    Session(std::chrono::steady_clock::time_point start, StreamReport& report)
        : t0(start), r(report) {}
  };

  // The streaming thread's session of run() (see the file comment): waits for start_after
  // setpoints (or the producer's end), sends one setpoint per period at absolute deadlines,
  // polls the sink, and ends once everything produced is sent, or at a failure or cancel (then
  // it stops the sink). Fills ss.r but for the producer's figures.
  void stream_session(Session& ss) {
    using clock = std::chrono::steady_clock;
    const auto t0 = ss.t0;
    StreamReport& r = ss.r;
    const std::atomic<bool>& producer_done = ss.producer_done;
    const std::atomic<int>& producer_cpu = ss.producer_cpu;
    r.session_start = std::chrono::duration<double>(clock::now() - t0).count();
    const auto period = detail::steady_duration(o_.period);
    // Room for 2^16 periods' lateness (11 min at 10 ms), its first page touched, before the
    // first send: no allocation (the thread's first: a fresh malloc arena) and no page fault
    // (12–14 µs on a VM) between the first push and its send.
    std::vector<double> late;
    late.reserve(std::size_t(1) << 16);
    late.push_back(0);
    late.clear();
    std::optional<SinkError> err;
    const auto spin = detail::steady_duration(o_.spin);
    const auto start_spin = detail::steady_duration(o_.start_spin, 1.0);
    RealtimeScope rt(o_.realtime_priority);
    r.realtime = rt.active;
    r.realtime_asked = o_.realtime_priority > 0;
    if (!rt.active) {
      r.short_slice = o_.scheduler_slice > 0 && detail::request_scheduler_slice(o_.scheduler_slice);
      r.fine_timer_slack = o_.fine_timer_slack && detail::set_fine_timer_slack();
    }
    bool started = false;
    clock::time_point first{}, deadline{};
    Item item;
    for (;;) {
      if (cancel_.load(std::memory_order_acquire)) {
        r.status = StreamStatus::cancelled;
        r.message = "cancelled";
        break;
      }
      const bool done = producer_done.load(std::memory_order_acquire);
      if (!started) {
        if (queue_.size() >= o_.start_after || (done && !queue_.empty())) {
          started = true;
          first = deadline = clock::now();
        } else if (done) {
          break;  // nothing to send
        } else {
          // Spin on another CPU than the producer's; on its CPU, sleep: spinning there would
          // take the CPU from the planning it waits for (under SCHED_FIFO, all of it).
          const int cpu = detail::current_cpu();
          if (cpu >= 0 && cpu != producer_cpu.load(std::memory_order_relaxed) &&
              clock::now() - t0 < start_spin) {
            detail::cpu_relax();
          } else {
            std::this_thread::sleep_for(std::chrono::microseconds(50));
          }
          continue;
        }
      } else {
        std::this_thread::sleep_until(deadline - spin);
        while (clock::now() < deadline) {
        }
      }
      const auto now = clock::now();
      r.max_queue_depth = std::max(r.max_queue_depth, queue_.size());
      if (queue_.try_pop(item)) {
        late.push_back(std::chrono::duration<double>(now - deadline).count());
        if (r.sent == 0) r.time_to_first_command = std::chrono::duration<double>(now - t0).count();
        err = sink_.send(item.index, item.q);
        if (err) break;
        // The first send may block (a sink that moves the arm to the start first): the periods
        // count from its return.
        if (r.sent == 0) deadline = clock::now();
        ++r.sent;
        // A send that left more than half a period late: re-anchor, so that the next setpoint
        // still follows it by a period (the motion is stretched, never compressed).
        if (now - deadline > period / 2) {
          deadline = clock::now();
          ++r.slips;
        }
        sent_.store(r.sent, std::memory_order_release);
      } else if (producer_done.load(std::memory_order_acquire) && queue_.empty()) {
        break;  // everything sent
      } else {
        ++r.underruns;
      }
      ++r.periods;
      err = sink_.poll();
      if (err) break;
      deadline += period;
    }
    if (started) r.stream_time = std::chrono::duration<double>(clock::now() - first).count();
    if (!err && r.status == StreamStatus::ok && r.sent > 0) err = sink_.finish(o_.finish_timeout);
    if (err && cancel_.load(std::memory_order_acquire)) {  // a send interrupted by cancel()
      r.status = StreamStatus::cancelled;
      r.message = "cancelled (" + err->message + ")";
    } else if (err) {
      r.status = StreamStatus::sink_failed;
      r.message = err->message;
      r.controller_code = err->code;
    }
    const bool failed = r.status != StreamStatus::ok;
    stopping_.store(true, std::memory_order_release);
    // Before the stop: a reconnect to stop may reset the sink's acknowledgement counters.
    r.acknowledged = std::min(sink_.acknowledged(), r.sent);
    if (failed) {  // also with nothing sent: the first send may have moved the arm
      r.stop_sent = true;
      r.stop_confirmed = sink_.stop();
    }
    r.lateness = duration_stats(late);
  }

  struct Item {
    std::size_t index = 0;
    Joints q = Joints::Zero();
  };
  // SCHED_FIFO for the thread that makes it while it lives (where permitted).
  struct RealtimeScope {
    bool active = false;
#if defined(__unix__) || defined(__APPLE__)
    int old_policy = 0;
    sched_param old_param{};
    explicit RealtimeScope(int priority) {
      if (priority <= 0) return;
      if (pthread_getschedparam(pthread_self(), &old_policy, &old_param) != 0) return;
      sched_param p{};
      p.sched_priority = std::min(priority, sched_get_priority_max(SCHED_FIFO));
      active = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p) == 0;
    }
    ~RealtimeScope() {
      if (active) pthread_setschedparam(pthread_self(), old_policy, &old_param);
    }
#else
    explicit RealtimeScope(int) {}
#endif
    RealtimeScope(const RealtimeScope&) = delete;
    RealtimeScope& operator=(const RealtimeScope&) = delete;
  };
  Sink& sink_;
  StreamOptions o_;
  SpscQueue<Item> queue_;
  std::atomic<bool> cancel_{false}, stopping_{false};
  std::atomic<std::size_t> sent_{0};
  // The streaming thread and its one session (run()'s), handed over under m_.
  std::mutex m_;
  std::condition_variable cv_;
  std::function<void()>* job_ = nullptr;
  bool quit_ = false, job_done_ = false;
  std::atomic<bool> posted_{false};   // job_ or quit_ set (the worker's polling before it sleeps)
  std::atomic<bool> started_{false};  // the worker runs (the constructor waits for it)
  std::thread worker_;                // started in the constructor's body, joined by the destructor
};

}  // namespace scrubplan
