// scrubplan-plan — one depth frame in, the scrubbing tool path out (paper §3.2, §4.2).
//
// Sources: a cloud file (PCD or PLY; an unorganized cloud is organized by projection through
// --intrinsics), a 16-bit depth image with its intrinsics, or a mesh seen by the virtual depth
// camera (with the noise model). Without a source: the embedded default scene, the MakeHuman
// back seen from 0.7 m behind at shoulder-blade height by a 640 × 480 D435-like camera with
// D435-like noise. Exit codes: 0 ok, 2 bad input or arguments or out of memory (one line on
// stderr; an output that could not be written is named, the old file kept), 3 unreachable
// (nothing written), 1 internal.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "plan_cli.hpp"
#include "scrubplan/io/csv.hpp"
#include "scrubplan/io/ply.hpp"
#include "scrubplan/io/trajectory.hpp"
#include "scrubplan/plan/joint_plan.hpp"
#include "scrubplan/plan/plan.hpp"

namespace {

using namespace scrubplan::app;

// The true normal of each sample (virtual camera): the render's smooth normal at the pixel its
// ray passes through (samples lie within a pixel of the rendered surface).
struct Truth {
  std::optional<scrubplan::NormalErrorStats> normal_error;
  std::vector<std::vector<Eigen::Vector3d>> base_truth;  // per line, per sample; zero = unknown
};

Truth compare_with_truth(const Frame& frame, const PlanCli& c,
                         const scrubplan::Plan<double>& plan) {
  const auto& o = c.o;
  Truth t;
  auto& normal_error = t.normal_error;
  auto& base_truth = t.base_truth;
  if (frame.truth) {
    const auto Kv =
        c.intrinsics ? c.intrinsics->K : scrubplan::PinholeIntrinsics<double>::d435_like();
    std::vector<Eigen::Vector3d> est, truth;
    for (std::size_t i = 0; i < plan.lines.lines.size(); ++i) {
      const auto& smp = plan.lines.lines[i].samples.samples;
      base_truth.emplace_back(smp.size(), Eigen::Vector3d::Zero());
      for (std::size_t k = 0; k < smp.size(); ++k) {
        const auto uv = Kv.project(smp[k].point);
        if (!uv) continue;
        const long u = std::lround((*uv)(0)), v = std::lround((*uv)(1));
        if (u < 0 || v < 0 || u >= long(Kv.width) || v >= long(Kv.height)) continue;
        Eigen::Vector3d n = (*frame.truth)[std::size_t(v) * Kv.width + std::size_t(u)];
        if (!n.allFinite()) continue;
        if (n.dot(-smp[k].point) < 0) n = -n;
        est.push_back(plan.normals.normals[i].col(Eigen::Index(k)));
        truth.push_back(n);
        base_truth[i][k] = o.base_T_camera.linear() * n;
      }
    }
    normal_error = scrubplan::compare_normals(est, truth);
  }
  return t;
}

struct ModeReport {
  scrubplan::OrientationMode mode;
  std::size_t updates = 0, held = 0;
  double max_axis_est = 0;  // vs the estimated normal (rad)
  std::optional<scrubplan::NormalErrorStats> vs_truth;
};

// The three orientation modes on the same samples (the chosen one is what is written).
std::vector<ModeReport> orientation_modes(const scrubplan::Plan<double>& plan,
                                          const scrubplan::PlanOptions<double>& o, const Truth& t) {
  const auto& base_truth = t.base_truth;
  std::vector<ModeReport> mode_reports;
  for (const auto m :
       {scrubplan::OrientationMode::deviation_threshold,
        scrubplan::OrientationMode::contour_threshold, scrubplan::OrientationMode::smooth}) {
    ModeReport r{m, 0, 0, 0.0, std::nullopt};
    auto fo = o.frames;
    fo.mode = m;
    std::vector<Eigen::Vector3d> axis, neg_truth;
    for (std::size_t i = 0; i < plan.lines.lines.size(); ++i) {
      const auto& smp = plan.lines.lines[i].samples.samples;
      Eigen::Matrix3Xd P(3, Eigen::Index(smp.size())), T(3, Eigen::Index(smp.size()));
      for (std::size_t k = 0; k < smp.size(); ++k) {
        P.col(Eigen::Index(k)) = smp[k].point;
        T.col(Eigen::Index(k)) = smp[k].tangent;
      }
      const auto f = m == o.frames.mode ? plan.frames[i]
                                        : scrubplan::plan_tool_frames(P, T, plan.normals.normals[i],
                                                                      fo, o.base_T_camera);
      r.updates += f.report.updates;
      r.held += f.report.held;
      r.max_axis_est = std::max(r.max_axis_est, double(f.report.max_axis_error));
      if (!base_truth.empty()) {
        for (std::size_t k = 0; k < f.samples.size(); ++k) {
          if (!f.samples[k].has_pose || base_truth[i][k].isZero()) continue;
          axis.push_back(f.samples[k].base_T_tool.linear().col(2));
          neg_truth.push_back(-base_truth[i][k]);
        }
      }
    }
    if (!base_truth.empty()) r.vs_truth = scrubplan::compare_normals(axis, neg_truth);
    mode_reports.push_back(r);
  }

  return mode_reports;
}

struct Outputs {
  std::string out_path, json_path, ply_path;
};

void write_outputs(const Outputs& w, const scrubplan::Plan<double>& plan,
                   const std::optional<scrubplan::JointTrajectory<double>>& joints,
                   const scrubplan::PlanOptions<double>& o) {
  const auto& out_path = w.out_path;
  const auto& json_path = w.json_path;
  const auto& ply_path = w.ply_path;
  if (joints) {
    const auto rows = scrubplan::io::setpoint_rows(*joints, o.frames.flange_T_tool);
    if (auto st =
            scrubplan::io::write_text_file(out_path, scrubplan::io::format_setpoint_csv(rows));
        !st)
      throw BadInput{st.error};
  } else if (auto st = scrubplan::io::write_trajectory_csv(out_path, plan); !st) {
    throw BadInput{st.error};
  }
  std::string written = out_path;
  if (!json_path.empty()) {
    if (auto st = scrubplan::io::write_trajectory_json(json_path, plan); !st)
      throw BadInput{st.error + " (" + written + " was written)"};
    written += ", " + json_path;
  }
  if (!ply_path.empty()) {
    scrubplan::PointCloud<double> pts;
    for (const auto& f : plan.frames) {
      for (const auto& s : f.samples) {
        if (!s.has_pose) continue;
        pts.points.push_back(s.point);
        pts.normals.push_back(s.normal);
      }
    }
    pts.width = pts.points.size();
    pts.height = 1;
    if (auto st = scrubplan::io::write_ply(ply_path, pts); !st)
      throw BadInput{st.error + " (" + written + (json_path.empty() ? " was" : " were") +
                     " written)"};
  }
}

void print_robot(const PlanCli& c, const scrubplan::Arm<double>& arm,
                 const scrubplan::JointTrajectory<double>& j, const scrubplan::ReachTrims& trimmed,
                 const scrubplan::TimingOptions<double>& to) {
  std::size_t scrub_rows = 0;
  for (const auto& sp : j.setpoints) scrub_rows += sp.phase == scrubplan::Phase::scrub ? 1 : 0;
  std::printf("  robot             %s%s\n", arm.name().c_str(),
              c.default_placement ? " (default placement: base 0.50 m in front of the back, 0.25 m "
                                    "below the camera, turned -0.5 rad)"
                                  : "");
  if (trimmed.samples > 0) {
    std::printf("  out of reach      %zu samples trimmed off the ends of %zu lines\n",
                trimmed.samples, trimmed.lines);
  }
  print_skipped(j.skipped, j.pieces, 20);
  std::printf(
      "  setpoints         %zu at %.3g ms (%zu scrubbing); motion %.2f s, scrubbing %.2f s at "
      "%.3g m/s (%.1f%% of it slowed for joint limits or line ends)\n",
      j.setpoints.size(), to.period * 1e3, scrub_rows, j.duration, j.scrub_time, c.speed,
      j.slowed_fraction * 100);
  std::printf(
      "  joint limits      max speed %.1f%%, max acceleration %.1f%% of the limits "
      "(acceleration limit = 1.5 x speed limit per second)\n",
      j.max_speed_ratio * 100, j.max_accel_ratio * 100);
  std::printf(
      "  contact           press %.3g..%.3g mm while scrubbing (brush range 0..10 mm); "
      "travel clearance >= %.3g mm (standoff %.3g mm)\n",
      j.min_press * 1e3, j.max_press * 1e3, j.min_travel_clearance * 1e3, c.standoff * 1e3);
  std::printf(
      "  scene clearance   >= %.3g mm out of contact (%s), >= %.3g mm in contact outside the "
      "%.3g mm target (%s); bound %.3g mm (brush, tool, wrist, forearm vs every point seen)\n",
      j.min_scene_clearance * 1e3, scrubplan::to_string(j.min_scene_body),
      j.min_contact_scene_clearance * 1e3, to.clearance.touch_radius * 1e3,
      scrubplan::to_string(j.min_contact_scene_body), to.clearance.clearance * 1e3);
}

void print_summary(const Frame& frame, const PlanCli& c, const scrubplan::Plan<double>& plan,
                   const Truth& truth, const std::vector<ModeReport>& mode_reports,
                   const std::optional<scrubplan::JointTrajectory<double>>& joints,
                   const std::function<void()>& print_robot_part, double timing_seconds,
                   const Outputs& w) {
  const auto& o = c.o;
  const auto& normal_error = truth.normal_error;
  const auto& out_path = w.out_path;
  const auto& json_path = w.json_path;
  const auto& ply_path = w.ply_path;
  std::printf("scrubplan-plan  %s\n", frame.description.c_str());
  std::printf("  cloud             %zu x %zu, %zu valid points%s\n", frame.cloud.width,
              frame.cloud.height, frame.cloud.valid_count(),
              frame.depth ? " (planned from the 16-bit depth image itself)" : "");
  std::printf("  region            %zu pixels, columns %zu..%zu, rows %zu..%zu\n",
              plan.region.count, plan.region.bounds.u0, plan.region.bounds.u1,
              plan.region.bounds.v0, plan.region.bounds.v1);
  std::printf("  lines             %zu kept, %zu dropped%s\n", plan.lines.lines.size(),
              plan.lines.dropped.size(), c.serpentine ? " (serpentine)" : "");
  for (const auto& d : plan.lines.dropped) {
    std::printf("                    dropped at %g: %s\n", d.level, d.reason.c_str());
  }
  double max_fluct = 0, length = 0;
  for (const auto& l : plan.lines.lines) {
    max_fluct = std::max(max_fluct, l.samples.max_fluctuation);
    length += l.samples.samples.empty() ? 0.0 : l.samples.samples.back().s;
  }
  std::printf(
      "  samples           %zu at step %.4g mm over %.4f m of path; step fluctuation max %.3g\n",
      plan.samples(), o.scan.step * 1e3, length, max_fluct);
  std::printf("  interpolation     max deviation %.4g mm at the data points (paper Fig. 4)\n",
              plan.max_interpolation_error() * 1e3);
  std::printf("  normals           %s, %zu without a normal\n", scrubplan::to_string(o.normals),
              plan.normals.missing);
  if (normal_error) {
    std::printf(
        "                    vs the mesh: mean %.3g deg, p95 %.3g deg, max %.3g deg (%zu "
        "samples)\n",
        normal_error->mean_deg, normal_error->p95_deg, normal_error->max_deg,
        normal_error->compared);
  }
  std::printf("  tool frames       tool length %.3g m, press depth %.3g mm, threshold %.3g deg\n",
              c.tool_length, c.press_depth * 1e3, c.contour_deg);
  for (const auto& r : mode_reports) {
    const std::string name =
        std::string(scrubplan::to_string(r.mode)) + (r.mode == o.frames.mode ? " *" : "");
    std::printf("    %-21s %5zu updates, %5zu held; tool axis vs estimated normal max %.3g deg",
                name.c_str(), r.updates, r.held, r.max_axis_est * 180.0 / kPi);
    if (r.vs_truth) {
      std::printf("; vs true normal mean %.3g, max %.3g deg", r.vs_truth->mean_deg,
                  r.vs_truth->max_deg);
    }
    std::printf("\n");
  }
  if (print_robot_part) print_robot_part();
  std::printf(
      "  time              load %.2f ms | region %.3f ms, scan lines %.3f ms, normals %.3f ms, "
      "frames %.3f ms, plan total %.3f ms\n",
      frame.load_seconds * 1e3, plan.timings.region * 1e3, plan.timings.scan_lines * 1e3,
      plan.timings.normals * 1e3, plan.timings.frames * 1e3, plan.timings.total * 1e3);
  if (joints) {
    std::printf("                    joints (IK + timing, %zu IK calls) %.3f ms\n",
                joints->ik_calls, timing_seconds * 1e3);
  }
  std::printf("  wrote             %s%s%s%s%s\n", out_path.c_str(), json_path.empty() ? "" : ", ",
              json_path.c_str(), ply_path.empty() ? "" : ", ", ply_path.c_str());
}

int run(int argc, char** argv) {
  CLI::App app{
      "scrubplan-plan: plan the scrubbing tool path over a back seen by a depth camera.\n"
      "Units: metres, radians (degrees where the option says deg). Without --cloud, --depth or\n"
      "--mesh it plans on the default scene: the MakeHuman back seen from 0.7 m behind by a\n"
      "640 x 480 D435-like virtual camera (fx = fy = 615, cx = 319.5, cy = 239.5) with\n"
      "D435-like depth noise."};
  PlanCli c;
  std::string out_path, json_path, ply_path, robot;
  add_plan_options(app, c);
  app.add_option("--out", out_path,
                 "trajectory CSV: line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz")
      ->required();
  app.add_option("--robot", robot,
                 "rm65-b, rm65-6f or a URDF file: write joint setpoints at the controller period "
                 "(t, phase, press, q1..qN columns; serpentine order)");
  add_motion_options(app, c, "with --robot: ");
  app.add_option("--json", json_path, "also write the trajectory as JSON");
  app.add_option("--ply", ply_path, "also write the contact points with normals as PLY");
  app.footer(std::string("Outputs: '-' is standard output (the summary then goes to stderr); a "
                         "symbolic link is\nfollowed, a device or FIFO written in place, a file "
                         "replaced whole or not at all.\n") +
             kPlanExitCodes);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    throw BadInput{e.what()};
  }
  const auto outputs = {out_path, json_path, ply_path};
  if (std::count(outputs.begin(), outputs.end(), std::string("-")) > 1)
    throw BadInput{"only one of --out, --json, --ply can be '-' (standard output)"};
  for (const char* opt : {"--speed", "--period-ms", "--standoff"}) {
    if (robot.empty() && app.count(opt) > 0) throw BadInput{std::string(opt) + " needs --robot"};
  }
  const Frame frame = load_frame(c);
  configure(c, frame, !robot.empty());
  std::optional<scrubplan::Arm<double>> arm;
  if (!robot.empty()) arm = make_arm(robot);
  const auto& o = c.o;

  // ---- plan ----
  auto plan = plan_as_acquired(frame, o);
  if (!plan.ok()) throw BadInput{frame.description + ": " + plan.message};

  // ---- joints: setpoints at the controller period ----
  std::optional<scrubplan::JointTrajectory<double>> joints;
  double timing_seconds = 0;
  scrubplan::ReachTrims trimmed;
  const scrubplan::TimingOptions<double> to = timing_options(c);
  if (arm) {
    const auto t_timing = std::chrono::steady_clock::now();
    // Every motion keeps its clearance from the whole observed cloud (not only the region).
    const auto scene =
        scrubplan::ClearanceMap<double>::build(frame.cloud, o.base_T_camera, to.clearance);
    auto jp = scrubplan::plan_joints(plan.frames, *arm, to, &scene);
    trimmed = jp.trims;
    joints = std::move(jp.trajectory);
    timing_seconds = seconds_since(t_timing);
    if (!joints->ok()) {
      throw Unreachable{arm->name() + ": " + joints->message +
                        (c.default_placement || !c.base_T_camera_path.empty()
                             ? ""
                             : " (no --base-T-camera: the base frame is the camera frame)")};
    }
  }

  const Truth truth = compare_with_truth(frame, c, plan);
  const auto mode_reports = orientation_modes(plan, o, truth);
  const Outputs w{out_path, json_path, ply_path};
  write_outputs(w, plan, joints, o);
  if (std::count(outputs.begin(), outputs.end(), std::string("-")) > 0) {
    std::fflush(stdout);
    ::dup2(STDERR_FILENO, STDOUT_FILENO);  // the summary after the data: to stderr
  }
  std::function<void()> robot_part;
  if (joints) robot_part = [&] { print_robot(c, *arm, *joints, trimmed, to); };
  print_summary(frame, c, plan, truth, mode_reports, joints, robot_part, timing_seconds, w);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return scrubplan::app::guarded_main("scrubplan-plan", run, argc, argv);
}
