// apps/run_report.hpp — scrubplan-run's options and what it prints: the header, the progress
// line, the live tracking error, and the report at the end (the planner's figures, real time,
// tracking, the paper's Table 1 both ways) with its exit code.
#pragma once

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <optional>
#include <string>

#include "plan_cli.hpp"
#include "scrubplan/plan/session.hpp"
#include "scrubplan/realtime/realtime_memory.hpp"
#include "scrubplan/robot/endpoint.hpp"
#include "scrubplan/robot/live_tracking.hpp"

namespace scrubplan::app {

/// scrubplan-run's own options (the planning ones are PlanCli's).
struct RunCli {
  std::string camera = "virtual", robot, arm = "rm65-b", sim_log;
  std::string generation = "auto", tool_frame;
  bool camera_in_work_frame = false, use_push = true, dry_run = false, compare = true;
  int move_v = 20, rt_priority = 50, push_timeout_ms = 200;
  std::size_t segment_points = 16, segment_overlap = 4, start_after = 1;
  std::optional<robot::Endpoint> endpoint;  // parsed from `robot` by check_run_options()
};
void add_run_options(CLI::App& app, PlanCli& c, RunCli& r);
/// --robot required unless --dry-run, and parsed. @throws BadInput.
void check_run_options(RunCli& r);

/// Plan everything first (plan_frame + plan_joints on the same frame): the Table 1 baseline.
struct Baseline {
  double plan_s = 0, timing_s = 0;
  std::size_t setpoints = 0;
  double duration = 0;
  bool ok = false;
  std::string message;
};
Baseline plan_everything_first(const PlanCli& c, const Frame& frame, const Arm<double>& arm,
                               const TimingOptions<double>& to);

void print_run_header(const RunCli& r, const PlanCli& c, const Frame& frame, const Arm<double>& arm,
                      const HeapReport& heap);
/// The progress line, once a second.
void print_progress(const SessionProgress& p, double since_start, const robot::LiveError& live);
void print_live_error(const robot::LiveError& live, std::size_t dropped);

/// What a run measured besides the session's report.
struct RunResult {
  SessionReport session;
  std::optional<robot::Joints> stop_q;        // where the arm stopped (after a failure)
  std::optional<robot::TrackingReport> live;  // from the realtime push
  std::optional<robot::TrackingReport> sim;   // from the simulator's log (--sim-log)
  double wall_s = 0;
};

/// The report lines of the planner (region, trims, skips, first command, planning, limits).
void print_planner(const SessionReport& s, std::size_t lines, std::size_t trimmed_samples,
                   std::size_t trimmed_lines, const std::vector<SkippedRange>& skipped,
                   std::size_t pieces, std::size_t ik_calls, double max_speed_ratio,
                   double max_accel_ratio);
/// The motion, real-time and tracking lines.
void print_motion(const RunResult& out);
/// The paper's Table 1, segmented against planning everything first.
void print_table1(const RunResult& out, const Baseline& base, double geometry_s, double planning_s,
                  double period);
/// The failure line of a stream that did not end ok (stderr).
void print_stream_failure(const RunResult& out, std::size_t line, std::size_t lines);

/// Prints the report and returns the exit code (0; 3 unreachable: throws Unreachable; 4 the
/// stream failed or was cancelled).
template <typename Session>
int report_run(const RunCli& r, const TimingOptions<double>& to, const Session& session,
               const RunResult& out, const Baseline& base) {
  const auto& planner = session.planner();
  print_planner(out.session, planner.line_count(), planner.trimmed_samples(),
                planner.trimmed_lines(), planner.skipped(), planner.pieces(), planner.ik_calls(),
                planner.max_speed_ratio(), planner.max_accel_ratio());
  if (!r.dry_run) print_motion(out);
  if (r.compare && base.ok) {
    print_table1(out, base, planner.geometry_seconds(), planner.planning_seconds(), to.period);
  } else if (r.compare) {
    std::printf("  Table 1             plan everything first failed: %s\n", base.message.c_str());
  }
  if (planner.status() != SegmentedStatus::ok) {
    throw Unreachable{planner.message() + " (the arm stopped at rest after " +
                      std::to_string(out.session.stream.sent) + " setpoints)"};
  }
  if (out.session.stream.status != StreamStatus::ok) {
    print_stream_failure(out, session.line_of(out.session.stream.acknowledged),
                         planner.line_count());
    return 4;
  }
  return 0;
}

}  // namespace scrubplan::app
