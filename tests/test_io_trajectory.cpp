// Tests of scrubplan/io/trajectory.hpp: traj.csv round trip, traj.json contents, bad input.
#include "scrubplan/io/trajectory.hpp"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "support/analytic_scene.hpp"

namespace {

scrubplan::Plan<double> small_plan() {
  const auto K = scrubplan::test::small_camera(160, 120);
  const auto scene = scrubplan::test::ray_cast(K, scrubplan::test::Sphere{{0.0, 0.0, 0.6}, 0.2});
  scrubplan::PlanOptions<double> o;
  o.region = scrubplan::RegionMode::rect;
  o.roi = {30, 20, 130, 100};
  o.scan.lines = 5;
  return scrubplan::plan_frame(scene.cloud, o);
}

}  // namespace

TEST_CASE("traj.csv round-trips every row exactly") {
  const auto plan = small_plan();
  REQUIRE(plan.ok());
  const auto rows = scrubplan::io::trajectory_rows(plan);
  CHECK(rows.size() == plan.with_pose());
  const auto text = scrubplan::io::format_trajectory_csv(rows);
  CHECK(text.rfind("line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz\n", 0) == 0);
  const auto back = scrubplan::io::parse_trajectory_csv(text, "mem");
  REQUIRE(back);
  REQUIRE(back.value().size() == rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& a = rows[i];
    const auto& b = back.value()[i];
    CHECK(a.line == b.line);
    CHECK(a.index == b.index);
    CHECK(a.s == b.s);
    CHECK(a.point == b.point);
    CHECK(a.normal == b.normal);
    CHECK(a.rpy == b.rpy);
    CHECK(a.flange == b.flange);
  }
  // Rows follow the plan: line by line, s increasing within a line.
  for (std::size_t i = 1; i < rows.size(); ++i) {
    if (rows[i].line == rows[i - 1].line) CHECK(rows[i].s > rows[i - 1].s);
  }
}

TEST_CASE("traj.json holds the summary and every sample's pose") {
  const auto plan = small_plan();
  REQUIRE(plan.ok());
  const auto j = nlohmann::json::parse(scrubplan::io::format_trajectory_json(plan));
  CHECK(j["format"] == "scrubplan-trajectory");
  CHECK(j["summary"]["samples"] == plan.samples());
  CHECK(j["lines"].size() == plan.lines.lines.size());
  const auto& s0 = j["lines"][0]["samples"][0];
  const auto& f0 = plan.frames[0].samples[0];
  CHECK(s0["point"][0].get<double>() == f0.point.x());
  const auto& M = s0["base_T_flange"];
  CHECK(M.size() == 4);
  CHECK(M[2][3].get<double>() == f0.base_T_flange.translation().z());
  CHECK(M[3][3].get<double>() == 1.0);
}

TEST_CASE("traj.csv parser rejects malformed files with the line") {
  const std::string h = "line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz\n";
  const std::string bad[] = {
      "",
      "x,y,z\n",
      h + "0,0,0,1,2,3,0,0,1,0,0,0,1,2\n",
      h + "0,0,0,1,2,3,0,0,1,0,0,0,1,2,3,4\n",
      h + "0,0,0,1,2,nan,0,0,1,0,0,0,1,2,3\n",
      h + "-1,0,0,1,2,3,0,0,1,0,0,0,1,2,3\n",
      h + "0.5,0,0,1,2,3,0,0,1,0,0,0,1,2,3\n",
      h + "0,0,0,1,2,3,0,0,1,0,0,0,1,2,abc\n",
  };
  for (const auto& b : bad) {
    const auto r = scrubplan::io::parse_trajectory_csv(b, "t.csv");
    INFO(b);
    CHECK_FALSE(r);
    CHECK(r.error().rfind("t.csv", 0) == 0);
  }
  CHECK(scrubplan::io::parse_trajectory_csv(h + "0,3,0.5,1,2,3,0,0,1,0,0,0,1,2,3\r\n", "ok"));
}

namespace {

// Setpoints from a small plan, timed on a gantry with an exact inverse (q = flange x, y, z and
// its roll, pitch, yaw).
scrubplan::JointTrajectory<double> small_setpoints() {
  const auto plan = small_plan();
  scrubplan::ArmLimits<double> L;
  L.lower = Eigen::VectorXd::Constant(6, -10);
  L.upper = Eigen::VectorXd::Constant(6, 10);
  L.max_speed = Eigen::VectorXd::Constant(6, 1.0);
  L.max_accel = Eigen::VectorXd::Constant(6, 5.0);
  const auto ik = [](const scrubplan::Pose3d& T,
                     const Eigen::VectorXd* prev) -> std::optional<Eigen::VectorXd> {
    Eigen::VectorXd q(6);
    q.head<3>() = T.translation();
    q.tail<3>() = scrubplan::rotation_to_rpy_near(
        Eigen::Matrix3d(T.linear()),
        prev ? Eigen::Vector3d(prev->tail<3>()) : Eigen::Vector3d::Zero());
    return q;
  };
  scrubplan::TimingOptions<double> o;
  o.period = 0.02;
  return scrubplan::time_parameterize(plan.frames, ik, L, o);
}

}  // namespace

TEST_CASE("joint-setpoint traj.csv round-trips every row exactly") {
  const auto traj = small_setpoints();
  REQUIRE(traj.ok());
  const auto f_T_t = scrubplan::flange_T_tool(scrubplan::ToolGeometry<double>{});
  const auto rows = scrubplan::io::setpoint_rows(traj, f_T_t);
  REQUIRE(rows.size() == traj.setpoints.size());
  // The tool origin and −K of each row are the setpoint's flange pose composed with the tool.
  const auto& s0 = traj.setpoints[rows.size() / 2];
  const auto& r0 = rows[rows.size() / 2];
  CHECK((r0.pose.point - (s0.base_T_flange * f_T_t).translation()).norm() <= 1e-15);
  CHECK((r0.pose.normal + s0.base_T_flange.linear().col(2)).norm() <= 1e-15);
  const auto text = scrubplan::io::format_setpoint_csv(rows);
  CHECK(text.rfind("line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz,t,phase,press,q1,q2,q3,q4,"
                   "q5,q6\n",
                   0) == 0);
  const auto back = scrubplan::io::parse_setpoint_csv(text, "mem");
  REQUIRE(back);
  REQUIRE(back.value().size() == rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& a = rows[i];
    const auto& b = back.value()[i];
    CHECK(a.pose.line == b.pose.line);
    CHECK(a.pose.index == b.pose.index);
    CHECK(a.pose.s == b.pose.s);
    CHECK(a.pose.flange == b.pose.flange);
    CHECK(a.pose.rpy == b.pose.rpy);
    CHECK(a.t == b.t);
    CHECK(a.phase == b.phase);
    CHECK(a.press == b.press);
    CHECK(a.q == b.q);
  }
}

TEST_CASE("joint-setpoint traj.csv parser rejects malformed files with the line") {
  const auto traj = small_setpoints();
  REQUIRE(traj.ok());
  const std::string text = scrubplan::io::format_setpoint_csv(scrubplan::io::setpoint_rows(
      traj, scrubplan::flange_T_tool(scrubplan::ToolGeometry<double>{})));
  const std::string header = text.substr(0, text.find('\n') + 1);
  const std::string row =
      text.substr(header.size(), text.find('\n', header.size()) - header.size());
  const auto fails = [](const std::string& t, const std::string& what) {
    const auto r = scrubplan::io::parse_setpoint_csv(t, "f.csv");
    REQUIRE_FALSE(r);
    CHECK(r.error().find("f.csv") != std::string::npos);
    CHECK(r.error().find(what) != std::string::npos);
  };
  fails("", "empty");
  fails("line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz\n", "expected the header");
  fails("line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz,t,phase,press\n",
        "expected the header");
  fails(header + row.substr(0, row.rfind(',')) + "\n", ":2: expected 24 columns");
  fails(header + row + ",1\n", "more");
  std::string bad_phase = row;
  bad_phase.replace(bad_phase.find("approach"), 8, "hover");
  fails(header + bad_phase + "\n", "unknown phase 'hover'");
  fails(header + row.substr(0, row.rfind(',')) + ",nan\n", "column 24");
  fails(header + "x" + row + "\n", ":2: column 1");
  // Every prefix parses or fails cleanly.
  for (std::size_t n = 0; n < std::min<std::size_t>(text.size(), 3000); n += 7) {
    const auto r = scrubplan::io::parse_setpoint_csv(text.substr(0, n), "p");
    if (!r) CHECK_FALSE(r.error().empty());
  }
}
