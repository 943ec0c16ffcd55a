// scrubplan-run — the main job: one depth frame → segmented planning on a producer thread →
// a bounded SPSC queue → one joint setpoint per controller period to the RM-65 (movej_canfd), the
// arm moving after the first segment while the rest is planned (paper §4.1, Fig. 8, Table 1).
//
//   scrubplan-run --camera virtual|file:PATH|openni2[:URI] [planning options as scrubplan-plan]
//                 --robot HOST:PORT [--arm rm65-b] [--generation 3] [--period-ms 10]
//                 [--segment-points 16] [--speed 0.05] [--sim-log exec.csv] [--dry-run]
//
// Before streaming the arm is brought to the first setpoint by a planned movej (its arrival
// awaited). At the end it prints time to first command, planning time, motion time, underruns,
// period lateness, the tracking error against the simulator's executed log (--sim-log, the file
// rm65-sim --log writes), and the paper's Table 1 measured both ways: segmented, and planning
// everything first (plan_frame + time_parameterize on the same frame, timed in the same run).
// Exit codes: 0 ok, 2 bad input, 3 unreachable (the arm stops at rest after the lines already
// streamed), 4 link or controller failure (slow stop sent; the last acknowledged setpoint named),
// 1 internal. Ctrl-C (SIGINT) or SIGTERM slow-stops the arm at once, in the move to the start
// too, and exits 4. Every failure, from the move to the start to the last setpoint, ends with
// the arm seen at rest after a slow stop and the joints where it stopped named.
#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "camera_source.hpp"
#include "plan_cli.hpp"
#include "scrubplan/arm/clearance.hpp"
#include "scrubplan/plan/segmented_plan.hpp"
#include "scrubplan/plan/tracking.hpp"
#include "scrubplan/realtime/realtime_memory.hpp"
#include "scrubplan/realtime/spsc_queue.hpp"
#include "scrubplan/realtime/streaming.hpp"
#include "scrubplan/robot/client.hpp"
#include "scrubplan/robot/controller_info.hpp"
#include "scrubplan/robot/realtime_push.hpp"
#include "scrubplan/robot/simulator.hpp"
#include "scrubplan/robot/stream_sink.hpp"

namespace {

using namespace scrubplan::app;
using scrubplan::robot::Joints;

std::atomic<bool> g_interrupted{false};
extern "C" void on_sigint(int) {
  g_interrupted.store(true);
}

// Where the streamed setpoints came from: chunk boundaries for the progress line.
struct Progress {
  std::mutex m;
  std::vector<std::size_t> chunk_end;   // setpoint count after each chunk
  std::vector<std::size_t> chunk_line;  // and its scan line
  std::size_t lines = 0;
  bool planning_done = false;
  // The 1-based line of setpoint `sent` (the line of the chunk it is in, or of the next).
  std::size_t line_of(std::size_t sent) {
    std::lock_guard<std::mutex> lock(m);
    std::size_t i = 0;
    while (i < chunk_end.size() && chunk_end[i] <= sent) ++i;
    const std::size_t line = i < chunk_line.size() ? chunk_line[i] + 1
                             : chunk_line.empty()  ? 1
                                                   : chunk_line.back() + 2;
    return std::min(line, std::max<std::size_t>(lines, 1));
  }
};

struct Baseline {  // plan everything first, on the same frame
  double plan_s = 0, timing_s = 0;
  std::size_t setpoints = 0;
  double duration = 0;
  bool ok = false;
  std::string message;
};

Baseline plan_everything_first(const PlanCli& c, const Frame& frame,
                               const scrubplan::Arm<double>& arm,
                               const scrubplan::TimingOptions<double>& to) {
  Baseline b;
  const auto t0 = std::chrono::steady_clock::now();
  auto plan = plan_as_acquired(frame, c.o);
  b.plan_s = seconds_since(t0);
  if (!plan.ok()) {
    b.message = plan.message;
    return b;
  }
  const auto t1 = std::chrono::steady_clock::now();
  scrubplan::trim_to_reach(plan.frames, arm.ik(), to);
  const auto starts = arm.start_candidates(plan.frames, to.standoff, to.tool.tool_length);
  const auto forward = [&arm](const Eigen::VectorXd& q) { return arm.forward(q); };
  // The same clearance from the whole observed cloud as the segmented planner's.
  const auto scene =
      scrubplan::ClearanceMap<double>::build(frame.cloud, c.o.base_T_camera, to.clearance);
  const auto j = scrubplan::time_parameterize(plan.frames, arm.ik(), arm.limits(), to, starts,
                                              forward, {&scene, arm.forearm_fn()});
  b.timing_s = seconds_since(t1);
  b.ok = j.ok();
  b.message = j.message;
  b.setpoints = j.setpoints.size();
  b.duration = double(j.duration);
  return b;
}

// What the controller said at connect (robot/controller_info.hpp), printed, and applied to the
// run: the generation (unless forced), the tighter joint limits, the work frame (refused unless
// --camera-in-work-frame applies it to base_T_camera), the tool frame (set on request).
struct ControllerSetup {
  std::string generation = "auto";
  bool camera_in_work_frame = false;
  std::string tool_frame;  // set_manual_tool_frame + change_tool_frame to this name ("" no)
};

scrubplan::robot::ControllerInfo check_controller(scrubplan::robot::Client& client,
                                                  const ControllerSetup& setup, PlanCli& c,
                                                  scrubplan::Arm<double>& arm) {
  namespace robot = scrubplan::robot;
  auto r = robot::read_controller_info(client);
  if (!r.ok()) throw robot::Status(r.status());
  robot::ControllerInfo info = std::move(r).value();
  std::printf(
      "  controller %s %s, generation %d%s; work frame '%s', tool frame '%s', installed "
      "at %g, %g, %g deg\n",
      info.product.empty() ? "(model not named)" : info.product.c_str(),
      info.controller_version.c_str(), info.generation,
      setup.generation == "auto" ? " (found)" : "", info.work_frame.c_str(), info.tool.name.c_str(),
      info.install_pose_deg[0], info.install_pose_deg[1], info.install_pose_deg[2]);
  if (!info.install_pose_deg.isZero()) {
    std::printf(
        "  installation        %g, %g, %g deg: the controller's gravity and collision "
        "model; the plan is in the arm's base frame (--base-T-camera), not changed\n",
        info.install_pose_deg[0], info.install_pose_deg[1], info.install_pose_deg[2]);
  }
  for (const auto& q : info.unanswered) {
    std::printf("  not answered        %s (older firmware?): its defaults assumed\n", q.c_str());
  }
  if (setup.generation != "auto" && std::stoi(setup.generation) != info.generation) {
    std::printf("  generation          --generation %s overrides the controller's %d\n",
                setup.generation.c_str(), info.generation);
    client.set_generation(std::stoi(setup.generation));
  }
  const auto& L = arm.limits();
  const auto t = robot::tighter_limits(Joints(L.lower), Joints(L.upper), Joints(L.max_speed), info);
  for (const auto& d : t.differences) std::printf("  limits differ       %s\n", d.c_str());
  if (!t.differences.empty()) {
    Eigen::VectorXd accel = L.max_accel;
    if (info.max_accel) accel = accel.cwiseMin(Eigen::VectorXd(*info.max_accel));
    arm = arm.with_limits(
        {Eigen::VectorXd(t.lower), Eigen::VectorXd(t.upper), Eigen::VectorXd(t.max_speed), accel});
    std::printf(
        "  limits              planning within the tighter of the model's and the "
        "controller's\n");
  }
  if (!info.work_frame_is_base()) {
    if (!setup.camera_in_work_frame) {
      throw BadInput{"the controller's work frame '" + info.work_frame +
                     "' is not its base frame: scrubplan plans in the base frame; select the "
                     "base work frame on the controller, or pass --camera-in-work-frame if "
                     "--base-T-camera is given in '" +
                     info.work_frame + "'"};
    }
    c.o.base_T_camera = info.base_T_work * c.o.base_T_camera;
    std::printf("  work frame          base_T_camera = base_T_work('%s') * the given pose\n",
                info.work_frame.c_str());
  }
  const auto& tool = c.o.frames.flange_T_tool;
  if (!setup.tool_frame.empty()) {
    if (auto s = client.set_manual_tool_frame(setup.tool_frame, tool, 0.0, Eigen::Vector3d::Zero());
        !s.ok()) {
      throw s;
    }
    if (auto s = client.change_tool_frame(setup.tool_frame); !s.ok()) throw s;
    std::printf("  tool frame          '%s' set to the brush (%.4f m along the flange z)\n",
                setup.tool_frame.c_str(), tool.translation().z());
  } else if ((info.tool.flange_T_tool.translation() - tool.translation()).norm() > 1e-3) {
    std::printf(
        "  tool frame          the controller's '%s' is %.4f m from the flange, the brush "
        "%.4f m: the arm's reported poses are of its tool (joints are streamed, so the "
        "motion is not affected; --set-tool-frame NAME sets the brush)\n",
        info.tool.name.c_str(), info.tool.flange_T_tool.translation().norm(),
        tool.translation().norm());
  }
  return info;
}

// The realtime push aimed at a receiver on this host (an ephemeral port), every 5 ms; nullopt
// and `why` when it cannot be (the run then watches the arm by state polling only).
std::optional<scrubplan::robot::RealtimeReceiver> aim_push(scrubplan::robot::Client& client,
                                                           const scrubplan::robot::Endpoint& ep,
                                                           std::string& why) {
  namespace robot = scrubplan::robot;
  const auto local = client.local_address();
  if (!local) {
    why = "this host's address on the link is unknown";
    return std::nullopt;
  }
  auto rx = robot::RealtimeReceiver::open(*local, 0, ep.host);
  if (!rx.ok()) {
    why = rx.status().describe();
    return std::nullopt;
  }
  if (const auto s = robot::set_realtime_push(client, *local, rx.value().port(), 1); !s.ok()) {
    why = s.describe();
    return std::nullopt;
  }
  return std::move(rx).value();
}

// One live tracking sample: a datagram's executed joints and the planned ones of its instant.
struct LiveSample {
  Joints executed = Joints::Zero();
  Joints planned = Joints::Zero();
};

// The live tracking error as the run goes (the monitor thread): the TCP distance of each sample
// (executed against planned, the same instant, the lag included).
struct LiveError {
  double last = 0, max = 0;  // m
  std::size_t samples = 0;
  void drain(scrubplan::SpscQueue<LiveSample>& q, const scrubplan::Arm<double>& arm,
             const scrubplan::Pose3d& tool) {
    LiveSample s;
    while (q.try_pop(s)) {
      // A value, not an expression: the pose it is read from is a temporary.
      const auto tcp = [&](const Joints& j) -> Eigen::Vector3d {
        return (arm.forward(Eigen::VectorXd(j)) * tool).translation();
      };
      last = (tcp(s.executed) - tcp(s.planned)).norm();
      max = std::max(max, last);
      ++samples;
    }
  }
};

// The tracking error from the realtime push's executed joints (the live figure, on a real arm
// as in the simulator): every datagram from the first pass-through frame on, its receive time on
// the planned setpoints' clock.
struct LiveTracking {
  scrubplan::PathDeviation<double> path;
  scrubplan::TimeAlignedDeviation<double> timed;
  std::size_t samples = 0;
};
std::optional<LiveTracking> live_tracking(const scrubplan::robot::RealtimeReceiver& push,
                                          std::chrono::steady_clock::time_point first_frame,
                                          const scrubplan::Arm<double>& arm,
                                          const scrubplan::Pose3d& tool,
                                          const std::vector<Joints>& planned_q, double period) {
  std::vector<Joints> q;
  std::vector<double> t;
  for (const auto& s : push.log()) {
    if (s.received < first_frame) continue;
    q.push_back(s.q);
    t.push_back(std::chrono::duration<double>(s.received - first_frame).count());
  }
  if (q.empty() || planned_q.empty()) return std::nullopt;
  const auto forward = [&arm](const auto& x) { return arm.forward(x); };
  scrubplan::TimeAlignOptions ao;
  ao.clock_offset = 0.0;  // received times are on the sink's clock: setpoint k at k · period
  return LiveTracking{
      scrubplan::tcp_path_deviation(forward, tool, planned_q, q),
      scrubplan::tcp_time_aligned_deviation(forward, tool, planned_q, period, t, q, ao), q.size()};
}

int run(int argc, char** argv) {
  CLI::App app{
      "scrubplan-run: plan the scrubbing of a back segment by segment and stream the joint\n"
      "setpoints to an RM-65 controller (or rm65-sim) at the controller period while the rest\n"
      "is planned. Units: m, rad, s (ms and deg where an option says so)."};
  PlanCli c;
  std::string camera = "virtual", robot_text, arm_spec = "rm65-b", sim_log;
  int move_v = 20, rt_priority = 50;
  ControllerSetup setup;
  bool use_push = true;
  int push_timeout_ms = 200;
  bool dry_run = false, compare = true;
  std::size_t segment_points = 16, segment_overlap = 4, start_after = 1;
  app.add_option("--camera", camera,
                 "virtual (the default scene, or --mesh), file:PATH (PCD/PLY cloud or 16-bit "
                 "PNG/TIFF depth image with --intrinsics), openni2[:URI] (a device or .oni file)");
  add_plan_options(app, c);
  app.add_option("--robot", robot_text, "the controller: HOST:PORT (e.g. 127.0.0.1:8080)");
  app.add_option("--arm", arm_spec, "arm model for planning: rm65-b (default), rm65-6f, URDF");
  app.add_option("--generation", setup.generation,
                 "controller generation: auto (default: from its software info), 2 (a reply per "
                 "frame), 3")
      ->check(CLI::IsMember({"auto", "2", "3"}));
  app.add_flag("--camera-in-work-frame", setup.camera_in_work_frame,
               "--base-T-camera is given in the controller's current work frame (applied: "
               "base_T_work * it); without it a work frame other than the base is refused");
  app.add_flag("!--no-push", use_push,
               "do not use the controller's UDP realtime push (3rd generation): no live tracking "
               "error, no push watchdog; the arm is watched by state polling only");
  app.add_option("--push-timeout-ms", push_timeout_ms,
                 "a realtime push silent this long is a fault: slow stop (default 200)")
      ->check(CLI::Range(20, 10000));
  app.add_option("--set-tool-frame", setup.tool_frame,
                 "set and select a controller tool frame of this name (at most 10 characters) "
                 "for the brush (its reported poses are then the brush tip's)");
  add_motion_options(app, c, "");
  app.add_option("--segment-points", segment_points, "data points per segment N (default 16)")
      ->check(CLI::Range(4, 100000));
  app.add_option("--segment-overlap", segment_overlap,
                 "data points past a segment's end in its fit (default 4)")
      ->check(CLI::Range(0, 1000));
  app.add_option("--start-after", start_after,
                 "queued setpoints before the first is sent (default 1: at once)")
      ->check(CLI::Range(1, 1000000));
  app.add_option("--move-v", move_v, "speed of the planned move to the start (v%, default 20)")
      ->check(CLI::Range(1, 100));
  app.add_option("--rt-priority", rt_priority,
                 "run the streaming thread under SCHED_FIFO at this priority (default 50; needs "
                 "root, CAP_SYS_NICE or an rtprio limit; refused, it streams at normal priority "
                 "with a short scheduler slice and says so; 0: never ask)")
      ->check(CLI::Range(0, 99));
  app.add_option("--sim-log", sim_log,
                 "the simulator's executed-motion CSV (rm65-sim --log): tracking error");
  app.add_flag("--dry-run", dry_run, "plan both ways and report; connect to nothing");
  app.add_flag("!--no-compare", compare, "skip the plan-everything-first comparison");
  app.footer(
      "Exit codes: 0 ok, 2 bad input or arguments or out of memory (one line on stderr), 3\n"
      "unreachable (the arm stops at rest after the lines already streamed), 4 link or\n"
      "controller failure, a refused connection, or Ctrl-C / SIGTERM, in any phase (slow stop\n"
      "sent, the arm seen at rest; the last acknowledged setpoint and the stop joints named),\n"
      "1 internal.");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    throw BadInput{e.what()};
  }
  // Before any thread and the frame: the producer's first frame allocates from touched pages
  // (scrubplan/realtime/realtime_memory.hpp); with --rt-priority the pages are locked too.
  const auto heap = scrubplan::keep_heap(std::size_t(64) << 20, rt_priority > 0);
  if (robot_text.empty() && !dry_run)
    throw BadInput{"--robot HOST:PORT is required (or --dry-run)"};
  std::optional<scrubplan::robot::Endpoint> endpoint;
  if (!robot_text.empty()) {
    endpoint = scrubplan::robot::parse_endpoint(robot_text);
    if (!endpoint) throw BadInput{"--robot: expected HOST:PORT, got '" + robot_text + "'"};
  }

  // ---- the frame ----
  const Frame frame = acquire_frame(camera, c);
  configure(c, frame, true);
  if (c.normals == "dense" && !c.o.intrinsics) {
    c.o.intrinsics = scrubplan::estimate_intrinsics(frame.cloud);
  }
  auto arm = make_arm(arm_spec);
  if (arm.dof() != 6) throw BadInput{arm.name() + ": the RM-65 link streams 6 joints"};
  // ---- the controller: connected and read before planning (its limits and frames apply) ----
  std::optional<scrubplan::robot::Client> client;
  std::optional<scrubplan::robot::ControllerInfo> info;
  if (!dry_run) {
    scrubplan::robot::ClientOptions co;
    co.generation = setup.generation == "2" ? 2 : 3;
    co.reply_timeout = std::chrono::milliseconds(500);
    client.emplace(co);
    if (const auto s = client->connect(*endpoint); !s.ok()) {
      std::fprintf(stderr, "scrubplan-run: link failed: --robot %s: %s (nothing was sent)\n",
                   robot_text.c_str(), s.describe().c_str());
      return 4;
    }
    try {
      info = check_controller(*client, setup, c, arm);
    } catch (const scrubplan::robot::Status& s) {
      std::fprintf(stderr, "scrubplan-run: controller: %s (nothing was sent)\n",
                   s.describe().c_str());
      return 4;
    }
  }
  // ---- the realtime push: the arm's live state every 5 ms (3rd generation) ----
  std::optional<scrubplan::robot::RealtimeReceiver> rt_push;
  if (info && client->options().generation == 3 && use_push) {
    std::string why;
    rt_push = aim_push(*client, *endpoint, why);
    if (rt_push) {
      std::printf(
          "  realtime push       to %s:%u every 5 ms: live tracking, silent %d ms = fault\n",
          client->local_address()->c_str(), unsigned(rt_push->port()), push_timeout_ms);
    } else {
      std::printf("  realtime push       not used (%s): the arm watched by state polling only\n",
                  why.c_str());
    }
  }
  const auto to = timing_options(c);
  std::printf("scrubplan-run  %s%s\n", frame.description.c_str(),
              frame.depth ? " (planned from the 16-bit depth image itself)" : "");
  std::printf("  arm %s, period %.3g ms, scrub speed %.3g m/s, segments of %zu data points\n",
              arm.name().c_str(), c.period_ms, c.speed, segment_points);
  std::string memory = "allocator not tuned (not glibc, or a sanitizer's allocator)";
  if (heap.tuned) {
    memory = "one malloc arena, freed memory kept, heap pre-faulted (MB): " +
             std::to_string(heap.reserved >> 20);
    if (rt_priority > 0) memory += heap.locked ? ", pages locked" : ", mlockall refused";
  }
  std::printf("  memory %s\n", memory.c_str());

  // ---- plan everything first (the Table 1 baseline), on the same frame ----
  Baseline base;
  if (compare) base = plan_everything_first(c, frame, arm, to);

  // ---- segmented: the producer ----
  // On the frame as it came: its depth image (a DepthView; the same chunks as its cloud's, bit
  // for bit) or its cloud. The view is made inside the timed start.
  const auto t_start = std::chrono::steady_clock::now();
  std::optional<scrubplan::DepthView<double>> view;
  if (frame.depth) view.emplace(frame.depth->image, frame.depth->K, frame.depth->scale);
  const scrubplan::SegmentOptions segments{segment_points, segment_overlap};
  const auto stream_with = [&](auto& planner) -> int {
    Progress progress;
    std::vector<Joints> planned_q;  // written by the producer, read after join
    const auto tool = c.o.frames.flange_T_tool;
    double prepare_s = 0, first_chunk_s = 0, first_next_s = 0;
    // run()'s start: the origin of the time to first command and of first_chunk_s.
    auto t_run = t_start;
    std::size_t planned = 0, chunks = 0;
    const auto produce = [&](auto&& push) {
      if (!planner.prepare()) return;
      prepare_s = planner.prepare_seconds();
      {
        std::lock_guard<std::mutex> lock(progress.m);
        progress.lines = planner.line_count();
      }
      while (auto chunk = planner.next()) {
        if (chunks == 0) {
          first_chunk_s = seconds_since(t_run);
          first_next_s = chunk->planning_seconds;
        }
        ++chunks;
        for (const auto& sp : chunk->setpoints) {
          planned_q.emplace_back(sp.q);
          if (!push(planned_q.back())) return;
          ++planned;
        }
        std::lock_guard<std::mutex> lock(progress.m);
        progress.chunk_end.push_back(planned);
        progress.chunk_line.push_back(chunk->line);
        progress.lines = planner.line_count();  // all of them from the second chunk on
      }
      std::lock_guard<std::mutex> lock(progress.m);
      progress.planning_done = true;
    };

    scrubplan::StreamReport rep;
    std::optional<Joints> stop_q;
    std::optional<LiveTracking> live;
    if (dry_run) {
      // Plan only: the producer into a sink that takes every setpoint at once.
      scrubplan::NullSink<Joints> null;
      scrubplan::StreamOptions so;
      so.period = 1e-6;  // as fast as the planner
      scrubplan::Stream<scrubplan::NullSink<Joints>> stream(null, so);
      t_run = std::chrono::steady_clock::now();
      rep = stream.run(produce);
    } else {
      scrubplan::SpscQueue<LiveSample> live_q(4096);  // ≈ 20 s of 5 ms datagrams
      std::atomic<std::size_t> live_dropped{0};
      if (rt_push)
        rt_push->reserve_log(std::size_t(1) << 15);  // ≈ 160 s at 5 ms, before the thread
      scrubplan::robot::StreamSinkOptions ko;
      ko.move_to_start_v = move_v;
      ko.max_joint_speed = Joints(arm.limits().max_speed);  // the move's timeout from its duration
      // The move to the start goes by the first setpoint lifted 100 mm (or 70, 50, 30) along
      // the tool axis (Arm::lifted), and every leg keeps the clearance from the whole observed
      // cloud (check_joint_move; one map, built on the streaming thread at the first check: the
      // producer builds the planner's at the same time).
      ko.start_via = [&](const Joints& q) -> std::optional<Joints> {
        const auto via = arm.lifted(Eigen::VectorXd(q), {0.10, 0.07, 0.05, 0.03});
        if (!via) return std::nullopt;
        return Joints(*via);
      };
      std::optional<scrubplan::ClearanceMap<double>> start_map;
      if (to.clearance.enabled) {
        ko.check_start_move = [&](const Joints& from,
                                  const Joints& q) -> std::optional<std::string> {
          if (!start_map) {
            start_map = scrubplan::ClearanceMap<double>::build(frame.cloud, c.o.base_T_camera,
                                                               to.clearance);
          }
          const auto forward = [&arm](const Eigen::VectorXd& x) { return arm.forward(x); };
          const auto& target = planner.first_contact();  // written before the first setpoint
          const auto chk = scrubplan::check_joint_move<double>(
              *start_map, Eigen::VectorXd(from), Eigen::VectorXd(q), forward, arm.forearm_fn(),
              to.tool.tool_length, to.clearance, target ? &*target : nullptr, 0.005,
              to.tool.press_depth);  // the brush may touch its target within the press
          if (chk.ok) return std::nullopt;
          return chk.message;
        };
      }
      ko.realtime = rt_push ? &*rt_push : nullptr;
      ko.push_timeout = std::chrono::milliseconds(push_timeout_ms);
      // The live tracking error in the progress line: each datagram's executed joints and the
      // planned ones of its instant, handed from the streaming thread to the monitor (which
      // runs the forward kinematics) through a lock-free queue; a full queue drops samples.
      ko.period = to.period;
      ko.on_live_sample = [&live_q, &live_dropped](const scrubplan::robot::RealtimeState& st,
                                                   const Joints& planned_now) {
        if (!live_q.try_push(LiveSample{st.q, planned_now})) live_dropped.fetch_add(1);
      };
      scrubplan::robot::ClientSink sink(*client, ko);
      scrubplan::StreamOptions so;
      so.period = to.period;
      so.start_after = start_after;
      so.realtime_priority = rt_priority;
      scrubplan::Stream<scrubplan::robot::ClientSink> stream(sink, so);
      std::signal(SIGINT, on_sigint);  // Ctrl-C, and a supervisor's SIGTERM: slow stop, exit 4
      std::signal(SIGTERM, on_sigint);
      std::atomic<bool> done{false};
      LiveError live_now;
      std::thread monitor([&] {
        auto next = std::chrono::steady_clock::now() + std::chrono::seconds(1);
        while (!done.load()) {
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
          if (g_interrupted.load()) stream.cancel();
          live_now.drain(live_q, arm, tool);
          if (std::chrono::steady_clock::now() < next) continue;
          next += std::chrono::seconds(1);
          const std::size_t sent = stream.sent();
          std::size_t total = 0, lines = 0;
          bool all = false;
          {
            std::lock_guard<std::mutex> lock(progress.m);
            total = progress.chunk_end.empty() ? 0 : progress.chunk_end.back();
            lines = progress.lines;
            all = progress.planning_done;
          }
          std::string live_text;
          if (live_now.samples > 0) {
            char b[96];
            std::snprintf(b, sizeof b, ", live error %.3f mm (max %.3f)", live_now.last * 1e3,
                          live_now.max * 1e3);
            live_text = b;
          }
          std::printf(
              "  [%6.1f s] line %zu of %zu, %zu of %zu%s setpoints sent (%.0f%%), queue %zu%s\n",
              seconds_since(t_start), progress.line_of(sent), lines, sent, total, all ? "" : "+",
              total ? 100.0 * double(sent) / double(total) : 0.0, stream.queue_depth(),
              live_text.c_str());
          std::fflush(stdout);
        }
      });
      t_run = std::chrono::steady_clock::now();
      rep = stream.run(produce);
      done.store(true);
      monitor.join();
      live_now.drain(live_q, arm, tool);
      if (live_now.samples > 0) {
        std::printf(
            "  live error          max %.4f mm over %zu datagrams (the progress figure: "
            "the TCP vs the setpoint of the same instant, lag included; %zu dropped)\n",
            live_now.max * 1e3, live_now.samples, live_dropped.load());
      }
      stop_q = sink.stop_joints();
      if (rt_push) {
        rt_push->poll(std::chrono::milliseconds(20));  // the last datagrams
        if (sink.first_frame_time()) {
          live = live_tracking(*rt_push, *sink.first_frame_time(), arm, tool, planned_q, to.period);
        }
        // The controller's push as it was before the run (best effort).
        if (client->connected() && info->push && info->push->port != 0 && info->push->cycle >= 1 &&
            info->push->cycle <= 100) {
          (void)scrubplan::robot::set_realtime_push(*client, *info->push);
        }
      }
      client->disconnect();  // the simulator flushes its log
    }
    const double wall_s = seconds_since(t_start);

    // ---- tracking error against the simulator's executed log ----
    std::optional<scrubplan::PathDeviation<double>> tracking;
    std::optional<scrubplan::TimeAlignedDeviation<double>> timed;
    std::size_t exec_rows = 0;
    if (!sim_log.empty() && !dry_run && !planned_q.empty()) {
      std::optional<std::vector<scrubplan::robot::ExecRecord>> log;
      for (int attempt = 0; attempt < 40 && !log; ++attempt) {  // the simulator flushes on close
        auto r = scrubplan::robot::read_exec_log(sim_log);
        if (r.ok() && !r->empty() && r->back().mode != "canfd") log = std::move(r).value();
        if (!log) std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      if (!log) {
        auto r = scrubplan::robot::read_exec_log(sim_log);
        if (!r.ok()) throw BadInput{"--sim-log: " + r.status().describe()};
        log = std::move(r).value();
      }
      const auto executed = scrubplan::robot::streamed_joints(*log);
      exec_rows = executed.size();
      // The planned TCP from the streamed joints, after the run (not on the producer's path).
      const auto forward = [&arm](const auto& q) { return arm.forward(q); };
      if (!executed.empty()) {
        tracking = scrubplan::tcp_path_deviation(forward, tool, planned_q, executed);
        std::vector<double> executed_t;  // the same pass-through ticks' times
        for (const auto& e : *log) {
          if (e.mode == "canfd") executed_t.push_back(e.t);
        }
        timed = scrubplan::tcp_time_aligned_deviation(forward, tool, planned_q, to.period,
                                                      executed_t, executed);
      }
    }

    // ---- report ----
    const double T = to.period;
    std::printf("  region + line 0     %.3f ms; %zu lines, %zu chunks, %zu setpoints planned\n",
                prepare_s * 1e3, planner.line_count(), chunks, planned);
    if (planner.trimmed_samples() > 0) {
      std::printf("  out of reach        %zu samples trimmed off the ends of %zu lines\n",
                  planner.trimmed_samples(), planner.trimmed_lines());
    }
    print_skipped(planner.skipped(), planner.pieces(), 22);
    std::printf(
        "  time to first command %.3f ms (first chunk planned at %.3f ms: region + line 0 %.3f "
        "ms, start joints %.3f ms; streaming thread awake at %.3f ms)\n",
        rep.time_to_first_command * 1e3, first_chunk_s * 1e3, prepare_s * 1e3, first_next_s * 1e3,
        rep.session_start * 1e3);
    std::printf("  planning            %.3f ms in total on the producer thread (IK calls %zu)\n",
                rep.producer_busy * 1e3, planner.ik_calls());
    std::printf("  joint limits        max speed %.1f%%, max acceleration %.1f%% of the limits\n",
                planner.max_speed_ratio() * 100, planner.max_accel_ratio() * 100);
    if (!dry_run) {
      std::printf(
          "  motion              %.2f s streaming (%zu setpoints sent, %zu acknowledged, %zu "
          "periods); wall %.2f s\n",
          rep.stream_time, rep.sent, rep.acknowledged, rep.periods, wall_s);
      std::printf(
          "  real time           %zu underruns, %zu slips, max queue %zu; lateness after the "
          "deadline p50 %.3f ms, p99 %.3f ms, max %.3f ms (%s)\n",
          rep.underruns, rep.slips, rep.max_queue_depth, rep.lateness.p50 * 1e3,
          rep.lateness.p99 * 1e3, rep.lateness.max * 1e3,
          scrubplan::describe_scheduling(rep).c_str());
      if (tracking) {
        std::printf(
            "  tracking            TCP vs planned path: max %.4f mm, mean %.4f mm (%zu "
            "executed ticks)\n",
            tracking->max * 1e3, tracking->mean * 1e3, exec_rows);
      }
      if (live) {
        std::printf(
            "  live tracking       from the realtime push (%zu datagrams): TCP vs planned path "
            "max %.4f mm, mean %.4f mm; vs the setpoint of the same instant max %.4f mm, lag "
            "%.2f ms, max %.4f mm with the lag removed\n",
            live->samples, live->path.max * 1e3, live->path.mean * 1e3, live->timed.max * 1e3,
            live->timed.lag * 1e3, live->timed.max_lag_removed * 1e3);
      }
      if (live && tracking) {
        std::printf("  cross-check         push vs simulator log: path max differs by %.4f mm\n",
                    std::abs(live->path.max - tracking->max) * 1e3);
      }
      if (timed) {
        std::printf(
            "  tracking in time    TCP vs the planned setpoint of the same instant: max %.4f mm, "
            "mean %.4f mm, p99 %.4f mm; lag %.2f ms (clocks aligned on the first pass-through "
            "tick), max %.4f mm with the lag removed\n",
            timed->max * 1e3, timed->mean * 1e3, timed->p99 * 1e3, timed->lag * 1e3,
            timed->max_lag_removed * 1e3);
      }
    }
    if (compare && base.ok) {
      const double motion_s = double(planned > 0 ? planned - 1 : 0) * T;
      const double seg_first =
          rep.time_to_first_command > 0 ? rep.time_to_first_command : first_chunk_s;
      std::printf(
          "  Table 1             segmented | plan everything first | paper (s): yes | no\n");
      std::printf("    before motion     %9.3f ms | %9.3f ms | 4.21 | 20.23\n", seg_first * 1e3,
                  (base.plan_s + base.timing_s) * 1e3);
      std::printf("    path extraction   %9.3f ms | %9.3f ms | 4.65 | 18.89\n",
                  (prepare_s + planner.geometry_seconds()) * 1e3, base.plan_s * 1e3);
      std::printf("    joint planning    %9.3f ms | %9.3f ms | #    | 50\n",
                  (planner.planning_seconds() - planner.geometry_seconds()) * 1e3,
                  base.timing_s * 1e3);
      std::printf("    to completion     %9.3f s  | %9.3f s  | 58.86 | 80.12\n",
                  seg_first + motion_s, base.plan_s + base.timing_s + base.duration);
    } else if (compare) {
      std::printf("  Table 1             plan everything first failed: %s\n", base.message.c_str());
    }

    if (planner.status() != scrubplan::SegmentedStatus::ok) {
      throw Unreachable{planner.message() + " (the arm stopped at rest after " +
                        std::to_string(rep.sent) + " setpoints)"};
    }
    if (rep.status != scrubplan::StreamStatus::ok) {
      std::string where;
      if (stop_q) {
        char buf[160];
        std::snprintf(
            buf, sizeof buf, "; the arm stopped at q = [%.4f, %.4f, %.4f, %.4f, %.4f, %.4f] rad",
            (*stop_q)[0], (*stop_q)[1], (*stop_q)[2], (*stop_q)[3], (*stop_q)[4], (*stop_q)[5]);
        where = buf;
      }
      std::fprintf(
          stderr,
          "scrubplan-run: stream %s: %s; slow stop %s; last acknowledged setpoint %s of "
          "%zu sent (line %zu of %zu)%s\n",
          scrubplan::to_string(rep.status), rep.message.c_str(),
          rep.stop_confirmed ? "confirmed" : (rep.stop_sent ? "sent, unconfirmed" : "not sent"),
          rep.last_acknowledged() ? std::to_string(*rep.last_acknowledged()).c_str() : "none",
          rep.sent, progress.line_of(rep.acknowledged), planner.line_count(), where.c_str());
      return 4;
    }
    return 0;
  };
  if (view) {
    scrubplan::SegmentedPlanner<double, scrubplan::DepthView<double>> planner(*view, c.o, arm, to,
                                                                              segments);
    return stream_with(planner);
  }
  scrubplan::SegmentedPlanner<double> planner(frame.cloud, c.o, arm, to, segments);
  return stream_with(planner);
}

}  // namespace

int main(int argc, char** argv) {
  return scrubplan::app::guarded_main("scrubplan-run", run, argc, argv);
}
