// scrubplan-run — the main job: one depth frame → segmented planning on a producer thread →
// a bounded SPSC queue → one joint setpoint per controller period to the RM-65 (movej_canfd), the
// arm moving after the first segment while the rest is planned (paper §4.1, Fig. 8, Table 1):
// scrubplan::ScrubSession (plan/session.hpp) with robot::ClientSink; the controller read and
// applied first (robot/controller_setup.hpp), the tracking error from the realtime push or the
// simulator's log after (robot/live_tracking.hpp). This file parses, calls and prints.
//
//   scrubplan-run --camera virtual|file:PATH|openni2[:URI] [planning options as scrubplan-plan]
//                 --robot HOST:PORT [--arm rm65-b] [--generation auto] [--period-ms 10]
//                 [--segment-points 16] [--speed 0.05] [--sim-log exec.csv] [--dry-run]
//
// Exit codes: 0 ok, 2 bad input, 3 unreachable (the arm stops at rest after the lines already
// streamed), 4 link or controller failure or Ctrl-C / SIGTERM (slow stop sent, the arm seen at
// rest, the last acknowledged setpoint and the stop joints named), 1 internal.
#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <optional>
#include <string>

#include "camera_source.hpp"
#include "plan_cli.hpp"
#include "run_report.hpp"
#include "scrubplan/plan/session.hpp"
#include "scrubplan/realtime/realtime_memory.hpp"
#include "scrubplan/robot/controller_setup.hpp"
#include "scrubplan/robot/live_tracking.hpp"
#include "scrubplan/robot/start_move.hpp"
#include "scrubplan/robot/stream_sink.hpp"

namespace {

using namespace scrubplan::app;
namespace robot = scrubplan::robot;
using robot::Joints;

std::atomic<bool> g_interrupted{false};
extern "C" void on_sigint(int) {
  g_interrupted.store(true);
}

// The link: connected, the controller read and applied, the realtime push aimed (gen 3).
struct Link {
  std::optional<robot::Client> client;
  std::optional<robot::ControllerSetup> setup;
  std::optional<robot::RealtimeReceiver> push;
};

Link connect(const RunCli& r, PlanCli& c, scrubplan::Arm<double>& arm) {
  Link link;
  robot::ClientOptions co;
  co.generation = r.generation == "2" ? 2 : 3;
  co.reply_timeout = std::chrono::milliseconds(500);
  link.client.emplace(co);
  if (const auto s = link.client->connect(*r.endpoint); !s.ok())
    throw LinkFailure{"link failed: --robot " + r.robot + ": " + s.describe() +
                      " (nothing was sent)"};
  robot::ControllerSetupOptions so{r.generation == "auto" ? 0 : std::stoi(r.generation),
                                   r.camera_in_work_frame, r.tool_frame};
  auto setup = robot::setup_controller(*link.client, so, arm.limits(), c.o.base_T_camera,
                                       c.o.frames.flange_T_tool);
  if (!setup.ok())
    throw LinkFailure{"controller: " + setup.status().describe() + " (nothing was sent)"};
  for (const auto& note : setup->notes) std::printf("  %s\n", note.c_str());
  if (setup->refused) throw BadInput{*setup->refused};
  if (setup->limits) arm = arm.with_limits(*setup->limits);
  link.setup = std::move(setup).value();
  if (link.client->options().generation != 3 || !r.use_push) return link;
  auto rx = robot::aim_realtime_push(*link.client, *r.endpoint);
  if (rx.ok()) {
    link.push = std::move(rx).value();
    std::printf("  realtime push       to %s:%u every 5 ms: live tracking, silent %d ms = fault\n",
                link.client->local_address()->c_str(), unsigned(link.push->port()),
                r.push_timeout_ms);
  } else {
    std::printf("  realtime push       not used (%s): the arm watched by state polling only\n",
                rx.status().describe().c_str());
  }
  return link;
}

// The session into the controller (or, --dry-run, into a sink that takes everything at once).
template <typename Source>
int scrub(const Source& source, const RunCli& r, const PlanCli& c, const Frame& frame,
          const scrubplan::Arm<double>& arm, const scrubplan::TimingOptions<double>& to, Link& link,
          const Baseline& base, std::chrono::steady_clock::time_point t_start) {
  scrubplan::ScrubSession<double, Source, Joints> session(source, c.o, arm, to,
                                                          {r.segment_points, r.segment_overlap});
  RunResult out;
  if (r.dry_run) {
    scrubplan::NullSink<Joints> null;
    scrubplan::StreamOptions so;
    so.period = 1e-6;  // as fast as the planner
    out.session = session.run(null, so);
  } else {
    scrubplan::SpscQueue<robot::LiveSample> live_q(4096);  // ≈ 20 s of 5 ms datagrams
    std::atomic<std::size_t> live_dropped{0};
    if (link.push) link.push->reserve_log(std::size_t(1) << 15);  // ≈ 160 s, before the thread
    robot::StreamSinkOptions ko;
    ko.move_to_start_v = r.move_v;
    ko.max_joint_speed = Joints(arm.limits().max_speed);  // the move's timeout from its duration
    robot::guard_start_move(ko, arm, to, frame.cloud, c.o.base_T_camera,
                            [&session] { return session.planner().first_contact(); });
    ko.realtime = link.push ? &*link.push : nullptr;
    ko.push_timeout = std::chrono::milliseconds(r.push_timeout_ms);
    ko.period = to.period;
    ko.on_live_sample = [&live_q, &live_dropped](const robot::RealtimeState& st,
                                                 const Joints& planned_now) {
      if (!live_q.try_push(robot::LiveSample{st.q, planned_now})) live_dropped.fetch_add(1);
    };
    robot::ClientSink sink(*link.client, ko);
    scrubplan::StreamOptions so;
    so.period = to.period;
    so.start_after = r.start_after;
    so.realtime_priority = r.rt_priority;
    std::signal(SIGINT, on_sigint);  // Ctrl-C, and a supervisor's SIGTERM: slow stop, exit 4
    std::signal(SIGTERM, on_sigint);
    robot::LiveError live_now;
    double next_print = 1.0;
    out.session = session.run(sink, so, [&](const scrubplan::SessionProgress& p) {
      live_now.drain(live_q, arm, c.o.frames.flange_T_tool);
      if (p.elapsed >= next_print) {
        next_print += 1.0;
        print_progress(p, scrubplan::app::seconds_since(t_start), live_now);
      }
      return !g_interrupted.load();
    });
    live_now.drain(live_q, arm, c.o.frames.flange_T_tool);
    print_live_error(live_now, live_dropped.load());
    out.stop_q = sink.stop_joints();
    if (link.push) {
      link.push->poll(std::chrono::milliseconds(20));  // the last datagrams
      if (sink.first_frame_time()) {
        out.live = robot::live_tracking(*link.push, *sink.first_frame_time(), arm,
                                        c.o.frames.flange_T_tool, session.planned(), to.period);
      }
      const auto& before = link.setup->info.push;  // the controller's push as it was (best effort)
      if (link.client->connected() && before && before->port != 0 && before->cycle >= 1 &&
          before->cycle <= 100) {
        (void)robot::set_realtime_push(*link.client, *before);
      }
    }
    link.client->disconnect();  // the simulator flushes its log
  }
  out.wall_s = seconds_since(t_start);
  if (!r.sim_log.empty() && !r.dry_run && !session.planned().empty()) {
    auto t = robot::sim_log_tracking(r.sim_log, arm, c.o.frames.flange_T_tool, session.planned(),
                                     to.period);
    if (!t.ok()) throw BadInput{"--sim-log: " + t.status().describe()};
    out.sim = std::move(t).value();
  }
  return report_run(r, to, session, out, base);
}

int run(int argc, char** argv) {
  CLI::App app{
      "scrubplan-run: plan the scrubbing of a back segment by segment and stream the joint\n"
      "setpoints to an RM-65 controller (or rm65-sim) at the controller period while the rest\n"
      "is planned. Units: m, rad, s (ms and deg where an option says so)."};
  PlanCli c;
  RunCli r;
  add_run_options(app, c, r);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    throw BadInput{e.what()};
  }
  // Before any thread and the frame: the producer's first frame allocates from touched pages
  // (scrubplan/realtime/realtime_memory.hpp); with --rt-priority the pages are locked too.
  const auto heap = scrubplan::keep_heap(std::size_t(64) << 20, r.rt_priority > 0);
  check_run_options(r);
  const Frame frame = acquire_frame(r.camera, c);
  configure(c, frame, true);
  if (c.normals == "dense" && !c.o.intrinsics)
    c.o.intrinsics = scrubplan::estimate_intrinsics(frame.cloud);
  auto arm = make_arm(r.arm);
  if (arm.dof() != 6) throw BadInput{arm.name() + ": the RM-65 link streams 6 joints"};
  // The controller: connected and read before planning (its limits and frames apply).
  Link link;
  if (!r.dry_run) link = connect(r, c, arm);
  const auto to = timing_options(c);
  print_run_header(r, c, frame, arm, heap);
  // Plan everything first (the Table 1 baseline), on the same frame.
  const Baseline base = r.compare ? plan_everything_first(c, frame, arm, to) : Baseline{};
  // On the frame as it came: its depth image (a DepthView; the same chunks as its cloud's, bit
  // for bit) or its cloud. The view is made inside the timed start.
  const auto t_start = std::chrono::steady_clock::now();
  if (frame.depth) {
    const scrubplan::DepthView<double> view(frame.depth->image, frame.depth->K, frame.depth->scale);
    return scrub(view, r, c, frame, arm, to, link, base, t_start);
  }
  return scrub(frame.cloud, r, c, frame, arm, to, link, base, t_start);
}

}  // namespace

int main(int argc, char** argv) {
  return scrubplan::app::guarded_main("scrubplan-run", run, argc, argv);
}
