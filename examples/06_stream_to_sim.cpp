// Example 6 — stream a back to the arm: scrubplan::ScrubSession into rm65-sim's controller.
//
// The default scene (io::render_frame), two short scan lines in the middle of the back, the
// RM-65-B placed as the demos place it (default_base_T_camera); the simulator runs in this
// process on an ephemeral loopback port (robot::SimServer, the same one rm65-sim serves). The
// session plans line by line on this thread while its streaming thread sends a setpoint every
// 10 ms (ClientSink: a planned move to the first setpoint, then pass-through frames). Prints the
// progress once a second and the report at the end.
#include <cstdio>

#include "scrubplan/io/frame_source.hpp"
#include "scrubplan/plan/session.hpp"
#include "scrubplan/robot/client.hpp"
#include "scrubplan/robot/simulator.hpp"
#include "scrubplan/robot/start_move.hpp"
#include "scrubplan/robot/stream_sink.hpp"
#include "scrubplan/scene/default_scene.hpp"

int main() {
  namespace robot = scrubplan::robot;
  auto frame = scrubplan::io::render_frame({});
  if (!frame) {
    std::fprintf(stderr, "%s\n", frame.error().c_str());
    return 2;
  }
  const auto& cloud = frame.value().cloud;
  // What scrubplan-run plans by default, on a 120 × 24 pixel window of the back.
  scrubplan::PlanOptions<double> o;
  o.region = scrubplan::RegionMode::rect;
  o.roi = {260, 228, 380, 252};
  o.scan.lines = 2;
  o.scan.serpentine = true;
  o.symmetric_tool = true;
  o.normals = scrubplan::GridNormalMethod::dense;
  o.intrinsics = scrubplan::PinholeIntrinsics<double>::d435_like();
  o.frames.mode = scrubplan::OrientationMode::smooth;
  o.frames.smooth_half_window = 10;
  o.base_T_camera = scrubplan::default_base_T_camera(0.7);
  const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  scrubplan::TimingOptions<double> to;
  to.scrub_speed = 0.1;

  robot::SimConfig sc;
  sc.arm = robot::rm65_arm();
  robot::SimServer sim(sc);
  if (const auto s = sim.start("127.0.0.1", 0); !s.ok()) {
    std::fprintf(stderr, "simulator: %s\n", s.describe().c_str());
    return 4;
  }
  robot::Client client;
  if (const auto s = client.connect({"127.0.0.1", sim.port()}); !s.ok()) {
    std::fprintf(stderr, "link: %s\n", s.describe().c_str());
    return 4;
  }
  scrubplan::ScrubSession<double> session(cloud, o, arm, to, {16, 4});
  robot::StreamSinkOptions ko;
  ko.move_to_start_v = 50;
  ko.max_joint_speed = robot::Joints(arm.limits().max_speed);
  robot::guard_start_move(ko, arm, to, cloud, o.base_T_camera,
                          [&session] { return session.planner().first_contact(); });
  robot::ClientSink sink(client, ko);
  scrubplan::StreamOptions so;
  so.period = to.period;
  double next = 1.0;
  const auto report = session.run(sink, so, [&next](const scrubplan::SessionProgress& p) {
    if (p.elapsed >= next) {
      next += 1.0;
      std::printf("  [%4.1f s] line %zu of %zu, %zu of %zu setpoints sent\n", p.elapsed, p.line,
                  p.lines, p.sent, p.planned);
    }
    return true;
  });
  client.disconnect();
  const auto& planner = session.planner();
  std::printf("%zu lines, %zu setpoints planned in %zu chunks; first command after %.2f ms\n",
              planner.line_count(), report.planned, report.chunks,
              report.stream.time_to_first_command * 1e3);
  std::printf(
      "stream %s: %zu sent, %zu acknowledged, %zu underruns; the simulator executed %zu "
      "pass-through frames\n",
      scrubplan::to_string(report.stream.status), report.stream.sent, report.stream.acknowledged,
      report.stream.underruns, std::size_t(sim.counters().pass_through));
  if (planner.status() != scrubplan::SegmentedStatus::ok) {
    std::fprintf(stderr, "plan: %s\n", planner.message().c_str());
    return 3;
  }
  return report.stream.status == scrubplan::StreamStatus::ok && report.stream.sent > 0 ? 0 : 4;
}
