// Tests of scrubplan/io/urdf.hpp: RealMan's three RM-65 URDFs (joint names, limits, axes, the
// chain's FK against a hand-built product of the file's numbers), base/tip selection, fixed
// joints folded, continuous joints, the URDF default axis, and hostile input: every malformed
// document is an error naming the source and the problem, random mutations never crash.
#include "scrubplan/io/urdf.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "scrubplan/io/csv.hpp"
#include "support/random_curves.hpp"
#include "support/tolerance.hpp"

namespace io = scrubplan::io;
namespace test = scrubplan::test;
using scrubplan::Pose3d;

namespace {

std::string data_path(const std::string& name) {
  return std::string(SCRUBPLAN_DATA_DIR) + "/rm65/" + name;
}

// A small tree: base → (fixed) mount → a (revolute z) → b (continuous, axis default x) →
// (fixed) tool; plus a side branch a → camera (fixed).
const char* kTree = R"(<?xml version="1.0"?>
<robot name="tree">
  <link name="base"/><link name="mount"/><link name="a"/><link name="b"/><link name="tool"/>
  <link name="camera"/>
  <joint name="mount_fixed" type="fixed">
    <parent link="base"/><child link="mount"/><origin xyz="0 0 0.1" rpy="0 0 0.5"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="mount"/><child link="a"/><origin xyz="0.2 0 0" rpy="0.1 0.2 0.3"/>
    <axis xyz="0 0 2"/>
    <limit lower="-1" upper="1.5" velocity="2" effort="1"/>
  </joint>
  <joint name="j2" type="continuous">
    <parent link="a"/><child link="b"/><origin xyz="0 0.3 0"/>
  </joint>
  <joint name="tool_fixed" type="fixed">
    <parent link="b"/><child link="tool"/><origin xyz="0 0 0.05" rpy="3.14159 0 0"/>
  </joint>
  <joint name="cam" type="fixed">
    <parent link="a"/><child link="camera"/><origin xyz="0.1 0 0"/>
  </joint>
</robot>
)";

}  // namespace

TEST_CASE("RealMan's RM65-B URDF reads as a 6-joint chain", "[io][urdf]") {
  const auto r = io::read_urdf(data_path("RM65-B.urdf"));
  REQUIRE(r.ok());
  const auto& u = r.value();
  CHECK(u.robot_name == "RM65-B");
  const auto& c = u.chain;
  REQUIRE(c.dof() == 6);
  CHECK(c.base_link() == "base_link");
  CHECK(c.flange_link() == "link_6");
  REQUIRE(u.links.size() == 7);
  CHECK(u.links.front() == "base_link");
  const std::vector<double> limit{3.106, 2.2689, 2.356, 3.106, 2.234, 6.28};
  for (int i = 0; i < 6; ++i) {
    const auto& j = c.joints()[std::size_t(i)];
    CHECK(j.name == "joint_" + std::to_string(i + 1));
    CHECK_THAT(j.axis, test::IsNear(Eigen::Vector3d::UnitZ(), 0.0));
    CHECK(j.limits.lower == -limit[std::size_t(i)]);
    CHECK(j.limits.upper == limit[std::size_t(i)]);
    CHECK(j.limits.max_speed == 3.14);
  }
  // The chain's FK equals the file's numbers multiplied by hand (FACTS.md §1.2 table).
  const std::vector<std::array<double, 6>> origins{
      {0, 0, 0.2405, 0, 0, 0},     {0, 0, 0, 1.5708, -1.5708, 0}, {0.256, 0, 0, 0, 0, 1.5708},
      {0, -0.21, 0, 1.5708, 0, 0}, {0, 0, 0, -1.5708, 0, 0},      {0, -0.144, 0, 1.5708, 0, 0}};
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> ang(-2, 2);
  for (int trial = 0; trial < 100; ++trial) {
    Eigen::VectorXd q(6);
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    for (int i = 0; i < 6; ++i) {
      q[i] = ang(rng);
      const auto& o = origins[std::size_t(i)];
      X = X * Eigen::Translation3d(o[0], o[1], o[2]) *
          Eigen::AngleAxisd(o[5], Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(o[4], Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(o[3], Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(q[i], Eigen::Vector3d::UnitZ());
    }
    CHECK_THAT(c.forward(q).matrix(), test::IsNear(X.matrix(), 1e-14));
  }
}

TEST_CASE("The 6F and ROS2 URDFs: d6 and the datasheet-like limits", "[io][urdf]") {
  const auto f = io::read_urdf(data_path("RM65-6F.urdf"));
  REQUIRE(f.ok());
  CHECK(f.value().chain.joints()[5].parent_T_joint.translation().y() == -0.1725);
  const auto ros = io::read_urdf(data_path("rm_65.urdf"));
  REQUIRE(ros.ok());
  const auto& c = ros.value().chain;
  REQUIRE(c.dof() == 6);
  CHECK(c.joints()[0].name == "joint1");
  CHECK(c.flange_link() == "Link6");
  CHECK(c.joints()[0].limits.upper == 3.1);
  CHECK(c.joints()[2].limits.max_speed == 3.92);
}

TEST_CASE("base_link and tip_link choose a sub-chain", "[io][urdf]") {
  const std::string text = io::read_text_file(data_path("RM65-B.urdf")).value();
  const auto r = io::parse_urdf(text, "b", {"link_2", "link_5"});
  REQUIRE(r.ok());
  CHECK(r.value().chain.dof() == 3);
  CHECK(r.value().chain.joints()[0].name == "joint_3");
  CHECK(r.value().links == std::vector<std::string>{"link_2", "link_3", "link_4", "link_5"});
  const auto bad = io::parse_urdf(text, "b", {"link_5", "link_2"});
  REQUIRE_FALSE(bad.ok());
  CHECK_THAT(bad.error(), Catch::Contains("'link_2' is not below base link 'link_5'"));
  const auto none = io::parse_urdf(text, "b", {"", "link_9"});
  CHECK_THAT(none.error(), Catch::Contains("tip link 'link_9' is not in the file"));
}

TEST_CASE("Fixed joints fold, continuous joints are unlimited, the default axis is x",
          "[io][urdf]") {
  // Two leaves (tool, camera): the tip must be chosen.
  const auto ambiguous = io::parse_urdf(kTree, "tree.urdf");
  REQUIRE_FALSE(ambiguous.ok());
  CHECK_THAT(ambiguous.error(), Catch::StartsWith("tree.urdf: 2 leaf links; choose tip_link"));
  const auto r = io::parse_urdf(kTree, "tree.urdf", {"", "tool"});
  REQUIRE(r.ok());
  const auto& c = r.value().chain;
  REQUIRE(c.dof() == 2);
  CHECK(c.base_link() == "base");
  CHECK(c.flange_link() == "tool");
  CHECK(c.joints()[0].limits.lower == -1);
  CHECK(c.joints()[0].limits.upper == 1.5);
  CHECK(c.joints()[0].limits.max_speed == 2);
  CHECK_THAT(c.joints()[0].axis, test::IsNear(Eigen::Vector3d::UnitZ(), 0.0));  // normalized
  CHECK(std::isinf(c.joints()[1].limits.lower));
  CHECK(std::isinf(c.joints()[1].limits.max_speed));
  CHECK_THAT(c.joints()[1].axis, test::IsNear(Eigen::Vector3d::UnitX(), 0.0));
  const Eigen::Vector2d q(0.4, -0.7);
  const Pose3d expected = scrubplan::pose_from_xyz_rpy<double>(0, 0, 0.1, 0, 0, 0.5) *
                          scrubplan::pose_from_xyz_rpy<double>(0.2, 0, 0, 0.1, 0.2, 0.3) *
                          Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) *
                          Eigen::Translation3d(0, 0.3, 0) *
                          Eigen::AngleAxisd(-0.7, Eigen::Vector3d::UnitX()) *
                          scrubplan::pose_from_xyz_rpy<double>(0, 0, 0.05, 3.14159, 0, 0);
  CHECK_THAT(c.forward(q).matrix(), test::IsNear(expected.matrix(), 1e-15));
  // The camera branch as the tip.
  const auto cam = io::parse_urdf(kTree, "tree.urdf", {"", "camera"});
  REQUIRE(cam.ok());
  CHECK(cam.value().chain.dof() == 1);
}

TEST_CASE("Malformed URDFs are errors naming the source and the problem", "[io][urdf]") {
  const auto j = [](const std::string& body) {
    return "<robot name='r'><link name='a'/><link name='b'/>" + body + "</robot>";
  };
  const std::string ok_joint =
      "<joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
      "<limit lower='-1' upper='1' velocity='1'/></joint>";
  REQUIRE(io::parse_urdf(j(ok_joint), "x").ok());
  const std::vector<std::pair<std::string, std::string>> cases{
      {"", "not valid XML"},
      {"<robot", "not valid XML"},
      {"<model/>", "no <robot> element (first element <model>)"},
      {"<robot/>", "no <link>"},
      {"<robot><link name='a'/><link name='a'/></robot>", "duplicate link 'a'"},
      {"<robot><link/></robot>", "<link> without a name"},
      {j(""), "2 root links"},
      {j("<joint name='j' type='revolute'><parent link='a'/><child link='z'/></joint>"),
       "unknown child link 'z'"},
      {j("<joint name='j' type='revolute'><parent link='a'/></joint>"), "needs <parent"},
      {j("<joint name='j'><parent link='a'/><child link='b'/></joint>"), "has no type"},
      {j("<joint name='j' type='prismatic'><parent link='a'/><child link='b'/></joint>"),
       "type 'prismatic' is not supported"},
      {j("<joint name='j' type='revolute'><parent link='a'/><child link='b'/></joint>"),
       "needs a <limit>"},
      {j("<joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
         "<limit lower='1' upper='-1' velocity='1'/></joint>"),
       "lower 1 above upper -1"},
      {j("<joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
         "<limit lower='-1' upper='1'/></joint>"),
       "needs 'velocity'"},
      {j("<joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
         "<limit lower='-1' upper='1' velocity='0'/></joint>"),
       "velocity> must be > 0"},
      {j("<joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
         "<limit lower='nan' upper='1' velocity='1'/></joint>"),
       "<limit lower> 'nan' is not a finite number"},
      {j("<joint name='j' type='continuous'><parent link='a'/><child link='b'/>"
         "<origin xyz='0 0'/></joint>"),
       "<origin xyz> '0 0' is not three finite numbers"},
      {j("<joint name='j' type='continuous'><parent link='a'/><child link='b'/>"
         "<origin rpy='0 0 1e999'/></joint>"),
       "<origin rpy>"},
      {j("<joint name='j' type='continuous'><parent link='a'/><child link='b'/>"
         "<axis xyz='0 0 0'/></joint>"),
       "is zero"},
      {j("<joint name='j' type='continuous'><parent link='a'/><child link='b'/>"
         "<mimic joint='k'/></joint>"),
       "<mimic> joints are not supported"},
      {j("<joint name='j' type='fixed'><parent link='a'/><child link='b'/></joint>"),
       "no revolute or continuous joint"},
      {j("<joint name='j' type='fixed'><parent link='a'/><child link='a'/></joint>"),
       "is its own parent"},
      {j(ok_joint + ok_joint), "defined twice"},
      {j("<joint name='j' type='fixed'><parent link='a'/><child link='b'/></joint>"
         "<joint name='k' type='fixed'><parent link='b'/><child link='a'/></joint>"),
       "0 root links"},
  };
  for (const auto& [text, expected] : cases) {
    INFO(text);
    const auto r = io::parse_urdf(text, "bad.urdf");
    REQUIRE_FALSE(r.ok());
    CHECK_THAT(r.error(), Catch::StartsWith("bad.urdf") && Catch::Contains(expected));
  }
  // Errors inside a joint name its line.
  const auto r = io::parse_urdf(
      "<robot>\n<link name='a'/>\n<link name='b'/>\n<joint name='j' type='revolute'>"
      "<parent link='a'/><child link='b'/></joint></robot>",
      "lines.urdf");
  CHECK_THAT(r.error(), Catch::StartsWith("lines.urdf:4: joint 'j'"));
  const auto missing = io::read_urdf("/nonexistent/arm.urdf");
  CHECK_THAT(missing.error(), Catch::StartsWith("/nonexistent/arm.urdf: cannot open"));
}

TEST_CASE("Random mutations of a URDF never crash the reader", "[io][urdf][fuzz]") {
  const std::string text = io::read_text_file(data_path("RM65-B.urdf")).value();
  std::mt19937_64 rng(test::env_or("SCRUBPLAN_STRESS_SEED", 1));
  const auto count = test::env_or("SCRUBPLAN_STRESS_COUNT", 2000);
  const std::string alphabet = "<>/=\"' 0123456789.-eE+xyzrpnaINF\n\t";
  std::size_t ok = 0;
  for (std::uint64_t trial = 0; trial < count; ++trial) {
    std::string s = text;
    std::uniform_int_distribution<int> edits(1, 8);
    for (int e = edits(rng); e > 0; --e) {
      std::uniform_int_distribution<std::size_t> at(0, s.size() - 1);
      const std::size_t p = at(rng);
      switch (rng() % 4) {
        case 0:
          s[p] = alphabet[rng() % alphabet.size()];
          break;
        case 1:
          s.erase(p, 1 + rng() % 20);
          break;
        case 2:
          s.insert(p, 1, alphabet[rng() % alphabet.size()]);
          break;
        default:
          s.resize(p);  // truncated
          break;
      }
      if (s.empty()) s = "<";
    }
    const auto r = io::parse_urdf(s, "fuzz.urdf");
    if (r.ok()) {
      ++ok;
      // Whatever parsed is a valid chain: FK at zero is finite.
      CHECK(r.value()
                .chain.forward(Eigen::VectorXd::Zero(r.value().chain.dof()))
                .matrix()
                .allFinite());
    } else {
      CHECK_THAT(r.error(), Catch::StartsWith("fuzz.urdf"));
    }
  }
  INFO(ok << " of " << count << " mutated files still parsed");
  CHECK(ok < count);
}
