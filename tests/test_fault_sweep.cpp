// The crash-point sweep (issue 21): a short streamed run into the loopback RM-65 simulator — the
// planned move to the first setpoint, then pass-through frames — repeated with one fault at every
// message index k the clean run handles (and past it), for every kind of fault: the link dropped,
// the controller stalled (no reads, no replies, until the link closes), a garbled reply, a
// controller error code raised, and an interrupt (Stream::cancel(), what Ctrl-C does) when the
// simulator handles message k; and an interrupt at a set of times. Both controller generations.
//
// Every run must end with:
//   * the stream either complete (every setpoint executed once, in order) or failed with the slow
//     stop sent and confirmed (ClientSink::stop(): acknowledged, the arm seen at rest);
//   * the setpoints the simulator executed a prefix of the planned ones, once each, in order
//     (nothing sent twice, nothing out of order), and (generation 2) the acknowledged ones a
//     prefix of those;
//   * the stop point known: the joints ClientSink read at rest are the simulator's joints;
//   * the arm at rest within kStopBound of the fault (the simulator's executed log: the last tick
//     whose joints moved).
//
// kStopBound, argued from the options below: the fault is noticed within the longer of a state
// poll's interval plus its reply timeout (50 + 200 ms; generation 3 and the move) or the
// generation-2 stall watchdog plus a period (100 + 5 ms), a lost link at the next read (≤ 20 ms);
// the stop then needs a reconnect (loopback: < 10 ms, up to 5 attempts with 100–800 ms backoff only
// when refused, which the simulator never does) and the slow stop's deceleration (movej at v = 50:
// a path speed at most the fastest joint's 50 %, braked at accel_per_speed = 5 s⁻¹ × that speed:
// ≤ 0.2 s; pass-through: one period to the last setpoint). 0.25 + 0.01 + 0.2 + 0.005 = 0.465 s;
// kStopBound = 1.0 s leaves the rest for a loaded 2-core machine under a sanitizer (the
// simulator's thread not run for a while: its clock is the kernel's receive time, see
// simulator.hpp). SCRUBPLAN_SWEEP_STRIDE=n tests every n-th index only (the asan preset).
#include <arpa/inet.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <optional>
#include <string>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>

#include "scrubplan/math.hpp"
#include "scrubplan/realtime/streaming.hpp"
#include "scrubplan/robot/client.hpp"
#include "scrubplan/robot/realtime_push.hpp"
#include "scrubplan/robot/simulator.hpp"
#include "scrubplan/robot/stream_sink.hpp"

using namespace scrubplan;
using namespace std::chrono_literals;
using Joints6 = Eigen::Matrix<double, 6, 1>;
using robot::ClientSink;
using robot::SimFaults;

namespace {

using scrubplan::kPi;
constexpr double kPeriod = 0.005;   // s
constexpr double kStopBound = 1.0;  // s from the fault to the arm at rest (file comment)
constexpr double kWireTol = 1e-4;   // rad: the wire's 0.001° and rounding, with room
constexpr std::size_t kSetpoints = 30;

const Joints6 kHome = (Joints6() << 0, 20, 70, 0, 90, 0).finished() * (kPi / 180.0);

// 30 setpoints from kHome + 0.1 rad on every joint, a raised-cosine excursion of 0.05 rad: the move
// to the start covers 0.1 rad per joint (≈ 0.3 s at v = 50 in the simulator).
std::vector<Joints6> motion() {
  std::vector<Joints6> out;
  for (std::size_t k = 0; k < kSetpoints; ++k) {
    const double w = 0.5 - 0.5 * std::cos(2 * kPi * double(k) / double(kSetpoints - 1));
    out.push_back(kHome + Joints6::Constant(0.1 + 0.05 * w));
  }
  return out;
}

enum class Fault { none, drop, stall, garbage, error, interrupt };

const char* name(Fault f) {
  switch (f) {
    case Fault::none:
      return "none";
    case Fault::drop:
      return "drop";
    case Fault::stall:
      return "stall";
    case Fault::garbage:
      return "garbage";
    case Fault::error:
      return "error";
    case Fault::interrupt:
      return "interrupt";
  }
  return "?";
}

struct Outcome {
  StreamReport report;
  std::vector<Joints6> received;  // pass-through targets the simulator accepted, in order
  std::vector<robot::ExecRecord> executed;
  std::optional<Joints6> stop_q;
  Joints6 final_q = Joints6::Zero();
  bool moving_at_end = false;
  std::optional<double> fault_t;  // simulator time (s) when message k had been handled
  std::uint64_t messages = 0;
  std::uint64_t connections = 0;  // connections the simulator served (> 1: the client re-dialed)
  robot::RealtimeReceiverCounters push;  // with the realtime push watched
  // The live samples (on_live_sample): receive time after the first frame (s), executed and
  // planned joints.
  std::vector<std::tuple<double, Joints6, Joints6>> live;
};

// One run with `fault` at message k (Fault::interrupt with k = 0: at `at_s` after run()), and the
// link dropped after message `drop_too` as well when it is not 0.
// `with_push`: the sink watches the simulator's UDP realtime push (a receiver on an ephemeral
// port); `tweak` changes the simulator's configuration further (push faults).
Outcome run_once(int generation, Fault fault, std::uint64_t k, double at_s = 0,
                 std::uint64_t drop_too = 0, bool with_push = false,
                 const std::function<void(robot::SimConfig&)>& tweak = {}) {
  SimFaults f;
  f.drop_after = drop_too;
  if (fault == Fault::drop) f.drop_after = k;
  if (fault == Fault::stall) f.stall_after = k;  // until the client closes the link
  if (fault == Fault::garbage) f.malformed_reply_at = k;
  if (fault == Fault::error) f.error_at = k;
  robot::SimConfig c;
  c.generation = generation;
  c.arm = robot::rm65_arm();
  c.initial_q = kHome;
  c.faults = f;
  std::optional<robot::RealtimeReceiver> rx;
  if (with_push) {
    auto r = robot::RealtimeReceiver::open("127.0.0.1", 0, "127.0.0.1");
    REQUIRE(r.ok());
    rx = std::move(r).value();
    c.realtime_push.port = rx->port();
  }
  if (tweak) tweak(c);
  robot::SimServer sim(c);
  REQUIRE(sim.start("127.0.0.1", 0).ok());
  robot::ClientOptions co;
  co.generation = generation;
  co.reply_timeout = 200ms;
  robot::Client client(co);
  REQUIRE(client.connect(robot::Endpoint{"127.0.0.1", sim.port()}).ok());
  robot::StreamSinkOptions ko;
  ko.move_to_start_v = 50;
  ko.max_joint_speed = robot::rm65_arm()->max_speed();
  ko.state_interval = 50ms;
  ko.stall_timeout = 100ms;
  ko.realtime = rx ? &*rx : nullptr;
  ko.push_timeout = 100ms;
  ko.period = kPeriod;
  std::vector<std::pair<robot::RealtimeState, Joints6>> live;
  ko.on_live_sample = [&live](const robot::RealtimeState& st, const Joints6& planned) {
    live.emplace_back(st, planned);
  };
  ClientSink sink(client, ko);
  StreamOptions so;
  so.period = kPeriod;
  Stream<ClientSink> stream(sink, so);
  const auto plan = motion();

  Outcome out;
  std::atomic<bool> done{false};
  std::thread watcher([&] {
    const auto t_run = std::chrono::steady_clock::now();
    while (!done.load()) {
      const bool hit =
          k > 0 ? sim.counters().messages >= k
                : std::chrono::steady_clock::now() - t_run >= std::chrono::duration<double>(at_s);
      if (hit && fault != Fault::none) {
        out.fault_t =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - sim.start_time())
                .count();
        if (fault == Fault::interrupt) stream.cancel();
        return;
      }
      std::this_thread::sleep_for(200us);
    }
  });
  out.report = stream.run([&](auto push) {
    for (const auto& q : plan)
      if (!push(q)) return;
  });
  done.store(true);
  watcher.join();
  out.stop_q = sink.stop_joints();
  client.disconnect();
  std::this_thread::sleep_for(100ms);  // anything still moving would show in the log
  out.moving_at_end = sim.moving();
  out.final_q = sim.joints();
  out.messages = sim.counters().messages;
  out.connections = sim.counters().connections;
  for (const auto& cmd : sim.commands()) {
    if (cmd.command == "movej_canfd" && cmd.accepted) out.received.push_back(cmd.target);
  }
  out.executed = sim.executed();
  if (rx) out.push = rx->counters();
  for (const auto& [st, planned] : live) {
    REQUIRE(sink.first_frame_time().has_value());
    const double t = std::chrono::duration<double>(st.received - *sink.first_frame_time()).count();
    out.live.emplace_back(t, st.q, planned);
  }
  sim.stop();
  return out;
}

// The simulator time of the last tick whose joints moved (0 if none did).
double last_motion_t(const std::vector<robot::ExecRecord>& log) {
  double t = 0;
  for (std::size_t i = 1; i < log.size(); ++i) {
    if ((log[i].q - log[i - 1].q).cwiseAbs().maxCoeff() > 1e-9) t = log[i].t;
  }
  return t;
}

// The longest time from a fault to the arm at rest over the runs so far (for RELIABILITY.md).
double g_worst_stop = 0;

// The run's safety properties (file comment).
void check_outcome(int generation, const Outcome& o, const std::vector<Joints6>& plan) {
  const StreamReport& r = o.report;
  INFO("status " << to_string(r.status) << ": " << r.message << "; sent " << r.sent << ", acked "
                 << r.acknowledged << ", executed " << o.received.size());
  REQUIRE(o.received.size() <= plan.size());
  for (std::size_t i = 0; i < o.received.size(); ++i) {
    INFO("setpoint " << i);
    REQUIRE((o.received[i] - plan[i]).cwiseAbs().maxCoeff() <= kWireTol);
  }
  // Generation 2 acknowledges what it executed; generation 3 answers nothing, and acknowledged
  // counts the frames written to the socket (robot/stream_sink.hpp).
  CHECK(r.acknowledged <= (generation == 2 ? o.received.size() : r.sent));
  CHECK(o.received.size() <= r.sent);
  CHECK_FALSE(o.moving_at_end);
  if (r.status == StreamStatus::ok) {
    CHECK(o.received.size() == plan.size());
    CHECK((o.final_q - plan.back()).cwiseAbs().maxCoeff() <= kWireTol);
    return;
  }
  CHECK(r.stop_sent);
  CHECK(r.stop_confirmed);
  REQUIRE(o.stop_q.has_value());
  CHECK((*o.stop_q - o.final_q).cwiseAbs().maxCoeff() <= kWireTol);
  if (o.fault_t) {
    const double settled = last_motion_t(o.executed);
    INFO("fault at " << *o.fault_t << " s, last motion at " << settled << " s");
    CHECK(settled - *o.fault_t <= kStopBound);
    g_worst_stop = std::max(g_worst_stop, settled - *o.fault_t);
  }
}

std::uint64_t stride() {
  const char* s = std::getenv("SCRUBPLAN_SWEEP_STRIDE");
  const long v = s ? std::strtol(s, nullptr, 10) : 1;
  return v >= 1 ? std::uint64_t(v) : 1;
}

// Every message index of the clean run (and two past it) with `fault`.
void sweep(int generation, Fault fault) {
  const auto plan = motion();
  const Outcome clean = run_once(generation, Fault::none, 0);
  REQUIRE(clean.report.status == StreamStatus::ok);
  check_outcome(generation, clean, plan);
  const std::uint64_t m = clean.messages;
  std::size_t failed = 0;
  for (std::uint64_t k = 1; k <= m + 2; k += stride()) {
    INFO("generation " << generation << ", " << name(fault) << " at message " << k << " of " << m);
    const Outcome o = run_once(generation, fault, k);
    check_outcome(generation, o, plan);
    failed += o.report.status != StreamStatus::ok;
  }
  // The faults took effect: each kind ends most runs early (a garbled reply only where a reply
  // is read; generation 3 answers no pass-through frame).
  INFO(name(fault) << ": " << failed << " of " << (m + 2 + stride() - 1) / stride()
                   << " runs ended by the fault");
  CHECK(failed >= (fault == Fault::garbage && generation == 3 ? 2u : m / (3 * stride())));
  std::printf(
      "sweep gen %d %-9s: %llu messages, %zu of %llu runs ended by the fault, the arm at "
      "rest at most %.3f s after a fault so far\n",
      generation, name(fault), static_cast<unsigned long long>(m), failed,
      static_cast<unsigned long long>((m + 2 + stride() - 1) / stride()), g_worst_stop);
}

}  // namespace

TEST_CASE("fault sweep: link dropped at every message (gen 2)", "[sweep][threads]") {
  sweep(2, Fault::drop);
}
TEST_CASE("fault sweep: link dropped at every message (gen 3)", "[sweep][threads]") {
  sweep(3, Fault::drop);
}
TEST_CASE("fault sweep: controller stalls at every message (gen 2)", "[sweep][threads]") {
  sweep(2, Fault::stall);
}
TEST_CASE("fault sweep: controller stalls at every message (gen 3)", "[sweep][threads]") {
  sweep(3, Fault::stall);
}
TEST_CASE("fault sweep: a garbled reply at every message (gen 2)", "[sweep][threads]") {
  sweep(2, Fault::garbage);
}
TEST_CASE("fault sweep: a garbled reply at every message (gen 3)", "[sweep][threads]") {
  sweep(3, Fault::garbage);
}
TEST_CASE("fault sweep: a controller error at every message (gen 2)", "[sweep][threads]") {
  sweep(2, Fault::error);
}
TEST_CASE("fault sweep: a controller error at every message (gen 3)", "[sweep][threads]") {
  sweep(3, Fault::error);
}
TEST_CASE("fault sweep: interrupt (Ctrl-C) at every message (gen 2)", "[sweep][threads]") {
  sweep(2, Fault::interrupt);
}
TEST_CASE("fault sweep: interrupt (Ctrl-C) at every message (gen 3)", "[sweep][threads]") {
  sweep(3, Fault::interrupt);
}

TEST_CASE("fault sweep: interrupt at a set of times, the move to start included",
          "[sweep][threads]") {
  const auto plan = motion();
  for (int generation : {2, 3}) {
    // 0 to 0.6 s: before the move, during it (≈ 0.3 s), during the stream (0.15 s) and after.
    for (double at = 0; at <= 0.6; at += 0.04) {
      INFO("generation " << generation << ", interrupt at " << at << " s");
      check_outcome(generation, run_once(generation, Fault::interrupt, 0, at), plan);
    }
  }
  std::printf("sweep interrupts at 0-0.6 s: the arm at rest at most %.3f s after one\n",
              g_worst_stop);
}

// A second fault under the stop: a controller error mid-stream, then the link dropped after every
// later message — the stop's own messages included (the slow stop, the state reads while waiting
// for rest). ClientSink::stop() re-dials and stops again: every run ends stopped and confirmed.
TEST_CASE("fault sweep: the link dropped during the stop that follows an error",
          "[sweep][threads]") {
  const auto plan = motion();
  for (int generation : {2, 3}) {
    const Outcome clean = run_once(generation, Fault::none, 0);
    const std::uint64_t k0 = clean.messages / 2;  // mid-stream
    const Outcome once = run_once(generation, Fault::error, k0);
    REQUIRE(once.report.status != StreamStatus::ok);
    check_outcome(generation, once, plan);
    std::size_t redialed = 0;
    for (std::uint64_t j = k0 + 1; j <= once.messages + 1; j += stride()) {
      INFO("generation " << generation << ", error at message " << k0 << ", link dropped after "
                         << j << " of " << once.messages);
      const Outcome o = run_once(generation, Fault::error, k0, 0, j);
      check_outcome(generation, o, plan);
      REQUIRE(o.connections >= 1);
      redialed += o.connections > 1;  // the stop sent again on a new link
    }
    // A drop after the error, before or under the stop, made the client re-dial to stop: every
    // drop index but those after the stop was confirmed (the last state reads).
    CHECK(redialed >= 1);
    std::printf(
        "sweep gen %d error at %llu then drop: %llu later messages, %zu runs re-dialed "
        "the stop, the arm at rest at most %.3f s after a fault so far\n",
        generation, static_cast<unsigned long long>(k0),
        static_cast<unsigned long long>(once.messages - k0), redialed, g_worst_stop);
  }
}

// The realtime push watched (issue 22): it stops after every count from its first datagram to
// past the run's end, a datagram truncated, a controller error, and datagrams from a foreign
// address. A push that stops while the arm moves ends the run stopped and confirmed (the TCP link
// still serves the stop); a truncated or foreign datagram is ignored; an error code stops it.
TEST_CASE(
    "fault sweep: the realtime push stops, is truncated, carries an error, has a foreign "
    "sender",
    "[sweep][threads][push]") {
  const auto plan = motion();
  const Outcome clean = run_once(3, Fault::none, 0, 0, 0, true);
  REQUIRE(clean.report.status == StreamStatus::ok);
  check_outcome(3, clean, plan);
  const std::uint64_t n = clean.push.accepted;
  CHECK(n >= 10);  // ≈ 0.5 s at 5 ms
  // The live samples: each datagram after the first frame, its planned joints the setpoints
  // interpolated at its instant (computed here from the plan), the executed ones within two
  // periods' travel of them (high follow lags one period; the largest step is 0.05·π/29 rad,
  // 5.4 mrad: 0.02 rad leaves room for the datagram's age and the wire's rounding).
  REQUIRE(clean.live.size() >= 5);
  for (const auto& [t, executed, planned] : clean.live) {
    INFO("live sample at " << t << " s");
    REQUIRE(t >= 0);
    const double f = t / kPeriod;
    const auto k = static_cast<std::size_t>(f);
    const Joints6 want = k + 1 < plan.size()
                             ? Joints6(plan[k] + (f - double(k)) * (plan[k + 1] - plan[k]))
                             : plan.back();
    CHECK((planned - want).cwiseAbs().maxCoeff() <= 1e-12);
    CHECK((executed - planned).cwiseAbs().maxCoeff() <= 0.02);
  }
  std::size_t stopped = 0;
  for (std::uint64_t k = 1; k <= n + 2; k += stride()) {
    INFO("the push stops after datagram " << k << " of " << n);
    const Outcome o = run_once(3, Fault::none, 0, 0, 0, true,
                               [k](robot::SimConfig& c) { c.faults.push_stop_after = k; });
    check_outcome(3, o, plan);
    if (o.report.status != StreamStatus::ok) {
      ++stopped;
      CHECK(o.report.message.find("realtime push stopped") != std::string::npos);
    }
  }
  CHECK(stopped >= (n / 2) / stride());
  // A truncated datagram: ignored (counted), the run completes.
  const Outcome cut = run_once(3, Fault::none, 0, 0, 0, true,
                               [](robot::SimConfig& c) { c.faults.push_truncate_at = 20; });
  CHECK(cut.report.status == StreamStatus::ok);
  CHECK(cut.push.malformed == 1);
  check_outcome(3, cut, plan);
  // A controller error raised mid-stream shows in the push (or the state poll, whichever comes
  // first): the run stops, confirmed.
  const Outcome err = run_once(3, Fault::error, clean.messages / 2, 0, 0, true);
  CHECK(err.report.status != StreamStatus::ok);
  CHECK(err.report.message.find("0x1001") != std::string::npos);
  check_outcome(3, err, plan);
  // A foreign sender (127.0.0.2) sends well-formed datagrams claiming an error and other joints
  // to the receiver's port all through the run: ignored (counted foreign), the run completes.
  std::thread foreign;
  std::atomic<bool> run_done{false};
  const Outcome spoofed = run_once(3, Fault::none, 0, 0, 0, true, [&](robot::SimConfig& c) {
    const std::uint16_t port = c.realtime_push.port;
    foreign = std::thread([port, &run_done] {
      const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
      sockaddr_in from{}, to{};
      from.sin_family = to.sin_family = AF_INET;
      ::inet_pton(AF_INET, "127.0.0.2", &from.sin_addr);
      ::inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
      to.sin_port = htons(port);
      REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&from), sizeof from) == 0);
      const std::string d =
          R"({"state":"realtime_arm_joint_state","err":[4097],"joint_status":{"joint_position":[0,0,0,0,0,0]},"waypoint":{"position":[0,0,0],"euler":[0,0,0]}})"
          "\r\n";
      while (!run_done.load()) {
        ::sendto(fd, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof to);
        std::this_thread::sleep_for(2ms);
      }
      ::close(fd);
    });
  });
  run_done.store(true);
  foreign.join();
  CHECK(spoofed.report.status == StreamStatus::ok);
  CHECK(spoofed.push.foreign > 10);
  check_outcome(3, spoofed, plan);
  std::printf(
      "sweep push: %llu datagrams in the clean run, %zu of %llu stop points ended the "
      "run; the arm at rest at most %.3f s after a fault so far\n",
      static_cast<unsigned long long>(n), stopped,
      static_cast<unsigned long long>((n + 2 + stride() - 1) / stride()), g_worst_stop);
}
