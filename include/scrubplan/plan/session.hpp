// scrubplan/plan/session.hpp — the main job as one object: a frame's segmented plan
// (plan/segmented_plan.hpp) streamed to a sink while the rest is planned (realtime/streaming.hpp;
// the paper's Fig. 8): the producer thread plans chunk by chunk straight into the stream's
// bounded queue, the streaming thread sends one setpoint per period, and a monitor thread hands a
// progress snapshot to the caller's callback (which may cancel).
//
//   ScrubSession<double> session(cloud, plan_options, arm, timing, {16, 4});
//   ClientSink sink(client, sink_options);                 // or any Sink of streaming.hpp
//   SessionReport r = session.run(sink, stream_options, [](const SessionProgress& p) {
//     print(p);  return !interrupted;                      // false: cancel (a slow stop)
//   });
//   session.planner().status();  session.planned();       // why it ended; what was streamed
//
// The producer runs on the calling thread; the callback on the monitor thread, every
// `monitor_period` (it must not block for long: a cancel waits for it).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/arm/timing.hpp"
#include "scrubplan/plan/plan.hpp"
#include "scrubplan/plan/segmented_plan.hpp"
#include "scrubplan/realtime/streaming.hpp"

namespace scrubplan {

/// Where a session is: a snapshot, consistent in itself.
struct SessionProgress {
  double elapsed = 0;           ///< s since run() began
  std::size_t sent = 0;         ///< setpoints sent to the sink
  std::size_t planned = 0;      ///< setpoints planned so far (the chunks done)
  std::size_t line = 1;         ///< the 1-based scan line of the setpoint being sent
  std::size_t lines = 0;        ///< lines of the plan (all of them from the second chunk on)
  bool planning_done = false;   ///< every chunk planned
  std::size_t queue_depth = 0;  ///< setpoints waiting in the queue
};

/// What a session did. Why it ended: stream.status (the sink, a cancel) and, on the planner's
/// side, ScrubSession::planner().status() / message() (a line the arm cannot follow).
struct SessionReport {
  StreamReport stream;
  std::size_t chunks = 0;    ///< chunks planned
  std::size_t planned = 0;   ///< setpoints pushed into the stream
  double prepare_s = 0;      ///< region + line 0 (SegmentedPlanner::prepare)
  double first_chunk_s = 0;  ///< from run() to the first chunk planned
  double first_next_s = 0;   ///< of which the first next() (the start joints)
  double wall_s = 0;         ///< run() as a whole
};

/// The session (see the file comment). `Source`: a PointCloud or a DepthView, as
/// SegmentedPlanner; `Joints`: the setpoint type the sink takes. Keeps references to the source
/// and the arm. One run() per session.
template <typename Scalar, typename Source = PointCloud<Scalar>,
          typename Joints = Eigen::Matrix<Scalar, 6, 1>>
class ScrubSession {
 public:
  using Progress = std::function<bool(const SessionProgress&)>;

  /// @throws scrubplan::Error as SegmentedPlanner.
  ScrubSession(const Source& source, PlanOptions<Scalar> plan, const Arm<Scalar>& arm,
               TimingOptions<Scalar> timing, SegmentOptions segments = {})
      : planner_(source, std::move(plan), arm, std::move(timing), segments) {}
  ScrubSession(const ScrubSession&) = delete;
  ScrubSession& operator=(const ScrubSession&) = delete;

  /// Plans and streams to `sink` (see the file comment); `on_progress` (may be empty) on the
  /// monitor thread every `monitor_period`, false from it cancels the stream.
  template <typename Sink>
  SessionReport run(Sink& sink, const StreamOptions& options, Progress on_progress = {},
                    std::chrono::milliseconds monitor_period = std::chrono::milliseconds(20)) {
    Stream<Sink, Joints> stream(sink, options);
    t0_ = std::chrono::steady_clock::now();
    SessionReport rep;
    std::atomic<bool> done{false};
    std::thread monitor;
    if (on_progress) {
      monitor = std::thread([&] {
        while (!done.load()) {
          std::this_thread::sleep_for(monitor_period);
          if (done.load()) break;
          if (!on_progress(snapshot(stream.sent(), stream.queue_depth()))) stream.cancel();
        }
      });
    }
    {
      std::lock_guard<std::mutex> lock(m_);
      cancel_ = [&stream] { stream.cancel(); };
    }
    if (cancelled_.load()) stream.cancel();
    rep.stream = stream.run([&](auto&& push) { produce(push, rep); });
    {
      std::lock_guard<std::mutex> lock(m_);
      cancel_ = nullptr;
    }
    done.store(true);
    if (monitor.joinable()) monitor.join();
    rep.wall_s = seconds_since(t0_);
    sent_final_ = rep.stream.sent;
    return rep;
  }

  /// Stops the stream like a failure (a slow stop); thread-safe, also before run().
  void cancel() {
    cancelled_.store(true);
    std::lock_guard<std::mutex> lock(m_);
    if (cancel_) cancel_();
  }

  /// The 1-based scan line of setpoint `sent` (the line of the chunk it is in, or of the next).
  std::size_t line_of(std::size_t sent) const {
    std::lock_guard<std::mutex> lock(m_);
    return line_of_locked(sent);
  }
  /// A snapshot after run() (sent = the setpoints sent).
  SessionProgress progress() const { return snapshot(sent_final_, 0); }

  /// The planner (its status, figures and what it trimmed or skipped); read it after run().
  const SegmentedPlanner<Scalar, Source>& planner() const { return planner_; }
  /// The setpoints pushed into the stream, in order (the plan the sink was given); read it
  /// after run().
  const std::vector<Joints>& planned() const { return planned_; }

 private:
  static double seconds_since(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  }

  // The producer: every chunk's setpoints straight into the stream.
  template <typename Push>
  void produce(Push& push, SessionReport& rep) {
    if (!planner_.prepare()) return;
    rep.prepare_s = planner_.prepare_seconds();
    set_lines();
    while (auto chunk = planner_.next()) {
      if (rep.chunks == 0) {
        rep.first_chunk_s = seconds_since(t0_);
        rep.first_next_s = chunk->planning_seconds;
      }
      ++rep.chunks;
      for (const auto& sp : chunk->setpoints) {
        planned_.emplace_back(sp.q);
        if (!push(planned_.back())) return;
        ++rep.planned;
      }
      std::lock_guard<std::mutex> lock(m_);
      chunk_end_.push_back(rep.planned);
      chunk_line_.push_back(chunk->line);
      lines_ = planner_.line_count();  // all of them from the second chunk on
    }
    std::lock_guard<std::mutex> lock(m_);
    planning_done_ = true;
  }

  void set_lines() {
    std::lock_guard<std::mutex> lock(m_);
    lines_ = planner_.line_count();
  }

  std::size_t line_of_locked(std::size_t sent) const {
    std::size_t i = 0;
    while (i < chunk_end_.size() && chunk_end_[i] <= sent) ++i;
    const std::size_t line = i < chunk_line_.size() ? chunk_line_[i] + 1
                             : chunk_line_.empty()  ? 1
                                                    : chunk_line_.back() + 2;
    return std::min(line, std::max<std::size_t>(lines_, 1));
  }

  SessionProgress snapshot(std::size_t sent, std::size_t queue_depth) const {
    SessionProgress p;
    p.elapsed = seconds_since(t0_);
    p.sent = sent;
    p.queue_depth = queue_depth;
    std::lock_guard<std::mutex> lock(m_);
    p.planned = chunk_end_.empty() ? 0 : chunk_end_.back();
    p.lines = lines_;
    p.planning_done = planning_done_;
    p.line = line_of_locked(sent);
    return p;
  }

  SegmentedPlanner<Scalar, Source> planner_;
  std::vector<Joints> planned_;
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
  std::atomic<bool> cancelled_{false};
  std::size_t sent_final_ = 0;
  mutable std::mutex m_;  // guards what follows (the producer writes, the monitor reads)
  std::vector<std::size_t> chunk_end_;   // setpoint count after each chunk
  std::vector<std::size_t> chunk_line_;  // and its scan line
  std::size_t lines_ = 0;
  bool planning_done_ = false;
  std::function<void()> cancel_;
};

}  // namespace scrubplan
