// apps/run_report.cpp — see run_report.hpp.
#include "run_report.hpp"

#include <cmath>

#include "scrubplan/arm/clearance.hpp"
#include "scrubplan/plan/joint_plan.hpp"

namespace scrubplan::app {

void add_run_options(CLI::App& app, PlanCli& c, RunCli& r) {
  app.add_option("--camera", r.camera,
                 "virtual (the default scene, or --mesh), file:PATH (PCD/PLY cloud or 16-bit "
                 "PNG/TIFF depth image with --intrinsics), openni2[:URI] (a device or .oni file)");
  add_plan_options(app, c);
  app.add_option("--robot", r.robot, "the controller: HOST:PORT (e.g. 127.0.0.1:8080)");
  app.add_option("--arm", r.arm, "arm model for planning: rm65-b (default), rm65-6f, URDF");
  app.add_option("--generation", r.generation,
                 "controller generation: auto (default: from its software info), 2 (a reply per "
                 "frame), 3")
      ->check(CLI::IsMember({"auto", "2", "3"}));
  app.add_flag("--camera-in-work-frame", r.camera_in_work_frame,
               "--base-T-camera is given in the controller's current work frame (applied: "
               "base_T_work * it); without it a work frame other than the base is refused");
  app.add_flag("!--no-push", r.use_push,
               "do not use the controller's UDP realtime push (3rd generation): no live tracking "
               "error, no push watchdog; the arm is watched by state polling only");
  app.add_option("--push-timeout-ms", r.push_timeout_ms,
                 "a realtime push silent this long is a fault: slow stop (default 200)")
      ->check(CLI::Range(20, 10000));
  app.add_option("--set-tool-frame", r.tool_frame,
                 "set and select a controller tool frame of this name (at most 10 characters) "
                 "for the brush (its reported poses are then the brush tip's)");
  add_motion_options(app, c, "");
  app.add_option("--segment-points", r.segment_points, "data points per segment N (default 16)")
      ->check(CLI::Range(4, 100000));
  app.add_option("--segment-overlap", r.segment_overlap,
                 "data points past a segment's end in its fit (default 4)")
      ->check(CLI::Range(0, 1000));
  app.add_option("--start-after", r.start_after,
                 "queued setpoints before the first is sent (default 1: at once)")
      ->check(CLI::Range(1, 1000000));
  app.add_option("--move-v", r.move_v, "speed of the planned move to the start (v%, default 20)")
      ->check(CLI::Range(1, 100));
  app.add_option("--rt-priority", r.rt_priority,
                 "run the streaming thread under SCHED_FIFO at this priority (default 50; needs "
                 "root, CAP_SYS_NICE or an rtprio limit; refused, it streams at normal priority "
                 "with a short scheduler slice and says so; 0: never ask)")
      ->check(CLI::Range(0, 99));
  app.add_option("--sim-log", r.sim_log,
                 "the simulator's executed-motion CSV (rm65-sim --log): tracking error");
  app.add_flag("--dry-run", r.dry_run, "plan both ways and report; connect to nothing");
  app.add_flag("!--no-compare", r.compare, "skip the plan-everything-first comparison");
  app.footer(
      "Exit codes: 0 ok, 2 bad input or arguments or out of memory (one line on stderr), 3\n"
      "unreachable (the arm stops at rest after the lines already streamed), 4 link or\n"
      "controller failure, a refused connection, or Ctrl-C / SIGTERM, in any phase (slow stop\n"
      "sent, the arm seen at rest; the last acknowledged setpoint and the stop joints named),\n"
      "1 internal.");
}

void check_run_options(RunCli& r) {
  if (r.robot.empty() && !r.dry_run) throw BadInput{"--robot HOST:PORT is required (or --dry-run)"};
  if (r.robot.empty()) return;
  r.endpoint = robot::parse_endpoint(r.robot);
  if (!r.endpoint) throw BadInput{"--robot: expected HOST:PORT, got '" + r.robot + "'"};
}

Baseline plan_everything_first(const PlanCli& c, const Frame& frame, const Arm<double>& arm,
                               const TimingOptions<double>& to) {
  Baseline b;
  const auto t0 = std::chrono::steady_clock::now();
  auto plan = plan_as_acquired(frame, c.o);
  b.plan_s = seconds_since(t0);
  if (!plan.ok()) {
    b.message = plan.message;
    return b;
  }
  const auto t1 = std::chrono::steady_clock::now();
  // The same clearance from the whole observed cloud as the segmented planner's.
  const auto scene = ClearanceMap<double>::build(frame.cloud, c.o.base_T_camera, to.clearance);
  const auto j = plan_joints(plan.frames, arm, to, &scene).trajectory;
  b.timing_s = seconds_since(t1);
  b.ok = j.ok();
  b.message = j.message;
  b.setpoints = j.setpoints.size();
  b.duration = double(j.duration);
  return b;
}

void print_run_header(const RunCli& r, const PlanCli& c, const Frame& frame, const Arm<double>& arm,
                      const HeapReport& heap) {
  std::printf("scrubplan-run  %s%s\n", frame.description.c_str(),
              frame.depth ? " (planned from the 16-bit depth image itself)" : "");
  std::printf("  arm %s, period %.3g ms, scrub speed %.3g m/s, segments of %zu data points\n",
              arm.name().c_str(), c.period_ms, c.speed, r.segment_points);
  std::string memory = "allocator not tuned (not glibc, or a sanitizer's allocator)";
  if (heap.tuned) {
    memory = "one malloc arena, freed memory kept, heap pre-faulted (MB): " +
             std::to_string(heap.reserved >> 20);
    if (r.rt_priority > 0) memory += heap.locked ? ", pages locked" : ", mlockall refused";
  }
  std::printf("  memory %s\n", memory.c_str());
}

void print_progress(const SessionProgress& p, double since_start, const robot::LiveError& live) {
  std::string live_text;
  if (live.samples > 0) {
    char b[96];
    std::snprintf(b, sizeof b, ", live error %.3f mm (max %.3f)", live.last * 1e3, live.max * 1e3);
    live_text = b;
  }
  std::printf("  [%6.1f s] line %zu of %zu, %zu of %zu%s setpoints sent (%.0f%%), queue %zu%s\n",
              since_start, p.line, p.lines, p.sent, p.planned, p.planning_done ? "" : "+",
              p.planned ? 100.0 * double(p.sent) / double(p.planned) : 0.0, p.queue_depth,
              live_text.c_str());
  std::fflush(stdout);
}

void print_live_error(const robot::LiveError& live, std::size_t dropped) {
  if (live.samples == 0) return;
  std::printf(
      "  live error          max %.4f mm over %zu datagrams (the progress figure: the TCP vs the "
      "setpoint of the same instant, lag included; %zu dropped)\n",
      live.max * 1e3, live.samples, dropped);
}

void print_planner(const SessionReport& s, std::size_t lines, std::size_t trimmed_samples,
                   std::size_t trimmed_lines, const std::vector<SkippedRange>& skipped,
                   std::size_t pieces, std::size_t ik_calls, double max_speed_ratio,
                   double max_accel_ratio) {
  std::printf("  region + line 0     %.3f ms; %zu lines, %zu chunks, %zu setpoints planned\n",
              s.prepare_s * 1e3, lines, s.chunks, s.planned);
  if (trimmed_samples > 0) {
    std::printf("  out of reach        %zu samples trimmed off the ends of %zu lines\n",
                trimmed_samples, trimmed_lines);
  }
  print_skipped(skipped, pieces, 22);
  std::printf(
      "  time to first command %.3f ms (first chunk planned at %.3f ms: region + line 0 %.3f "
      "ms, start joints %.3f ms; streaming thread awake at %.3f ms)\n",
      s.stream.time_to_first_command * 1e3, s.first_chunk_s * 1e3, s.prepare_s * 1e3,
      s.first_next_s * 1e3, s.stream.session_start * 1e3);
  std::printf("  planning            %.3f ms in total on the producer thread (IK calls %zu)\n",
              s.stream.producer_busy * 1e3, ik_calls);
  std::printf("  joint limits        max speed %.1f%%, max acceleration %.1f%% of the limits\n",
              max_speed_ratio * 100, max_accel_ratio * 100);
}

void print_motion(const RunResult& out) {
  const StreamReport& rep = out.session.stream;
  std::printf(
      "  motion              %.2f s streaming (%zu setpoints sent, %zu acknowledged, %zu "
      "periods); wall %.2f s\n",
      rep.stream_time, rep.sent, rep.acknowledged, rep.periods, out.wall_s);
  std::printf(
      "  real time           %zu underruns, %zu slips, max queue %zu; lateness after the "
      "deadline p50 %.3f ms, p99 %.3f ms, max %.3f ms (%s)\n",
      rep.underruns, rep.slips, rep.max_queue_depth, rep.lateness.p50 * 1e3, rep.lateness.p99 * 1e3,
      rep.lateness.max * 1e3, describe_scheduling(rep).c_str());
  if (out.sim) {
    std::printf(
        "  tracking            TCP vs planned path: max %.4f mm, mean %.4f mm (%zu executed "
        "ticks)\n",
        out.sim->path.max * 1e3, out.sim->path.mean * 1e3, out.sim->samples);
  }
  if (out.live) {
    const auto& l = *out.live;
    std::printf(
        "  live tracking       from the realtime push (%zu datagrams): TCP vs planned path max "
        "%.4f mm, mean %.4f mm; vs the setpoint of the same instant max %.4f mm, lag %.2f ms, "
        "max %.4f mm with the lag removed\n",
        l.samples, l.path.max * 1e3, l.path.mean * 1e3, l.timed.max * 1e3, l.timed.lag * 1e3,
        l.timed.max_lag_removed * 1e3);
  }
  if (out.live && out.sim) {
    std::printf("  cross-check         push vs simulator log: path max differs by %.4f mm\n",
                std::abs(out.live->path.max - out.sim->path.max) * 1e3);
  }
  if (out.sim) {
    const auto& t = out.sim->timed;
    std::printf(
        "  tracking in time    TCP vs the planned setpoint of the same instant: max %.4f mm, "
        "mean %.4f mm, p99 %.4f mm; lag %.2f ms (clocks aligned on the first pass-through "
        "tick), max %.4f mm with the lag removed\n",
        t.max * 1e3, t.mean * 1e3, t.p99 * 1e3, t.lag * 1e3, t.max_lag_removed * 1e3);
  }
}

void print_table1(const RunResult& out, const Baseline& base, double geometry_s, double planning_s,
                  double period) {
  const SessionReport& s = out.session;
  const double motion_s = double(s.planned > 0 ? s.planned - 1 : 0) * period;
  const double seg_first =
      s.stream.time_to_first_command > 0 ? s.stream.time_to_first_command : s.first_chunk_s;
  std::printf("  Table 1             segmented | plan everything first | paper (s): yes | no\n");
  std::printf("    before motion     %9.3f ms | %9.3f ms | 4.21 | 20.23\n", seg_first * 1e3,
              (base.plan_s + base.timing_s) * 1e3);
  std::printf("    path extraction   %9.3f ms | %9.3f ms | 4.65 | 18.89\n",
              (s.prepare_s + geometry_s) * 1e3, base.plan_s * 1e3);
  std::printf("    joint planning    %9.3f ms | %9.3f ms | #    | 50\n",
              (planning_s - geometry_s) * 1e3, base.timing_s * 1e3);
  std::printf("    to completion     %9.3f s  | %9.3f s  | 58.86 | 80.12\n", seg_first + motion_s,
              base.plan_s + base.timing_s + base.duration);
}

void print_stream_failure(const RunResult& out, std::size_t line, std::size_t lines) {
  const StreamReport& rep = out.session.stream;
  std::string where;
  if (out.stop_q) {
    const auto& q = *out.stop_q;
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "; the arm stopped at q = [%.4f, %.4f, %.4f, %.4f, %.4f, %.4f] rad", q[0], q[1],
                  q[2], q[3], q[4], q[5]);
    where = buf;
  }
  std::fprintf(
      stderr,
      "scrubplan-run: stream %s: %s; slow stop %s; last acknowledged setpoint %s of %zu "
      "sent (line %zu of %zu)%s\n",
      to_string(rep.status), rep.message.c_str(),
      rep.stop_confirmed ? "confirmed" : (rep.stop_sent ? "sent, unconfirmed" : "not sent"),
      rep.last_acknowledged() ? std::to_string(*rep.last_acknowledged()).c_str() : "none", rep.sent,
      line, lines, where.c_str());
}

}  // namespace scrubplan::app
