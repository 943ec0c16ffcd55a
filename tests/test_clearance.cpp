// Tests of scrubplan/clearance.hpp: the observed scene as a grid of representatives, capsule
// distances against brute force over every observed point, the target-surface exclusion, and
// the straight joint-space move check.
#include "scrubplan/clearance.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "scrubplan/arm.hpp"
#include "scrubplan/camera.hpp"
#include "scrubplan/cloud.hpp"

namespace {

using scrubplan::Capsule;
using scrubplan::ClearanceMap;
using scrubplan::ClearanceOptions;
using V3 = Eigen::Vector3d;

// An organized cloud: a plane z = 1 m (camera frame), 2 mm pixels, and in front of it (nearer
// the camera) a bar at z = 0.8 m over columns 40..59 (a depth edge), some pixels invalid.
scrubplan::PointCloud<double> plane_with_bar() {
  scrubplan::PointCloud<double> c(100, 80);
  for (std::size_t v = 0; v < c.height; ++v) {
    for (std::size_t u = 0; u < c.width; ++u) {
      if ((u * 7 + v * 3) % 29 == 0) continue;  // invalid
      const double x = (double(u) - 50) * 0.002, y = (double(v) - 40) * 0.002;
      const bool bar = u >= 40 && u < 60;
      c.points[v * c.width + u] = V3(x, y, bar ? 0.8 : 1.0);
    }
  }
  return c;
}

// Least |p − segment| − r over every valid point (the truth the map bounds from below).
double brute(const scrubplan::PointCloud<double>& cloud, const scrubplan::Pose3d& T,
             const Capsule<double>& c, const V3* ex = nullptr, double ex_r = 0) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& p0 : cloud.points) {
    if (!scrubplan::PointCloud<double>::is_valid(p0)) continue;
    const V3 p = T * p0;
    if (ex && (p - *ex).norm() < ex_r) continue;
    best = std::min(best, ClearanceMap<double>::segment_distance(p, c.a, c.b) - c.radius);
  }
  return best;
}

}  // namespace

TEST_CASE("clearance map: capsule distances bound every observed point's from below") {
  const auto cloud = plane_with_bar();
  const scrubplan::Pose3d T =
      scrubplan::make_pose(scrubplan::rpy_to_rotation(0.3, -0.2, 1.1), V3(0.4, -0.1, 0.25));
  ClearanceOptions<double> o;
  const auto map = ClearanceMap<double>::build(cloud, T, o);
  CHECK(map.observed() == cloud.valid_count());
  // Thinned by 2 x 2 blocks: about a quarter, the bar's edge adds none (its blocks are whole).
  CHECK(map.size() < cloud.valid_count() / 3);
  CHECK(map.max_spread() <= o.merge);
  CHECK(map.max_spread() > 0.002);  // a 2 x 2 block's diagonal, 2.8 mm
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-0.12, 0.12), Z(0.6, 1.1), R(0.0, 0.04);
  int near = 0;
  for (int k = 0; k < 300; ++k) {
    Capsule<double> c{T * V3(U(rng), U(rng), Z(rng)), T * V3(U(rng), U(rng), Z(rng)), R(rng)};
    const double truth = brute(cloud, T, c);
    const double cap = 0.06;
    const double d = map.distance(c, cap);
    if (truth < cap) {
      ++near;
      CHECK(d <= truth + 1e-12);
      CHECK(d >= truth - map.max_spread() - 1e-12);
    } else {
      CHECK(d <= cap);
      CHECK(d >= cap - map.max_spread());
    }
  }
  CHECK(near > 100);
}

TEST_CASE("clearance map: a capsule over the plane, through the bar, and the exclusion") {
  const auto cloud = plane_with_bar();
  const scrubplan::Pose3d I = scrubplan::Pose3d::Identity();
  const auto map = ClearanceMap<double>::build(cloud, I);
  // A sphere 30 mm in front of the plane, beside the bar: 30 − 10 mm, the spread below.
  const Capsule<double> over{V3(-0.06, 0.0, 0.97), V3(-0.06, 0.0, 0.97), 0.01};
  CHECK(map.distance(over, 1.0) == Approx(0.02).margin(0.0035));
  CHECK(map.distance(over, 1.0) <= brute(cloud, I, over));
  // A segment through the bar (z = 0.8 m) is inside it.
  const Capsule<double> through{V3(0.0, 0.0, 0.75), V3(0.0, 0.0, 0.85), 0.0};
  CHECK(map.distance(through, 1.0) < 0.0);
  // Leaving out the points within 50 mm of the bar's point it crosses: the rest is farther.
  const V3 at(0.0, 0.0, 0.8);
  const double d_ex = map.distance(through, 1.0, &at, 0.05);
  CHECK(d_ex <= brute(cloud, I, through, &at, 0.05) + 1e-12);
  CHECK(d_ex > 0.04);
  // Nothing within the cap: the cap.
  const Capsule<double> far{V3(0, 0, 0.2), V3(0.01, 0, 0.2), 0.01};
  CHECK(map.distance(far, 0.05) == 0.05);
  // An empty scene: every distance is the cap.
  CHECK(ClearanceMap<double>().distance(through, 0.05) == 0.05);
}

TEST_CASE("clearance map: a depth image's view gives the deprojected cloud's map") {
  scrubplan::DepthImage img;
  img.width = 64;
  img.height = 48;
  img.data.assign(img.width * img.height, 0);
  for (std::size_t i = 0; i < img.data.size(); ++i) {
    img.data[i] = (i % 13 == 0) ? 0 : std::uint16_t(700 + (i % 64) * 2 + (i / 64 > 30 ? 150 : 0));
  }
  const auto K = scrubplan::PinholeIntrinsics<double>::d435_like();
  scrubplan::PinholeIntrinsics<double> K64 = K;
  K64.width = 64;
  K64.height = 48;
  K64.cx = 31.5;
  K64.cy = 23.5;
  const scrubplan::DepthView<double> view(img, K64, 0.001);
  const auto cloud = scrubplan::deproject(img, K64, 0.001);
  const auto a = ClearanceMap<double>::build(view, scrubplan::Pose3d::Identity());
  const auto b = ClearanceMap<double>::build(cloud, scrubplan::Pose3d::Identity());
  REQUIRE(a.size() == b.size());
  const Capsule<double> c{V3(0.0, 0.0, 0.6), V3(0.02, 0.01, 0.75), 0.01};
  CHECK(a.distance(c, 1.0) == b.distance(c, 1.0));
  CHECK(a.distance(c, 1.0) < 0.1);
}

TEST_CASE("clearance: body capsules and the straight joint move against a bar across its path") {
  // A bar of points across the path of a gantry's flange (q = x, y, z; the tool along +z).
  scrubplan::PointCloud<double> bar(200, 1);
  for (std::size_t i = 0; i < bar.width; ++i) {
    bar.points[i] = V3(0.3, -0.2 + 0.002 * double(i), 0.5);
  }
  const auto map = ClearanceMap<double>::build(bar, scrubplan::Pose3d::Identity());
  ClearanceOptions<double> o;
  const double d = 0.10;
  const auto fk = [](const Eigen::VectorXd& q) {
    scrubplan::Pose3d T = scrubplan::Pose3d::Identity();
    T.translation() = q.head<3>();
    return T;
  };
  // The tip (flange + 0.1 m along z) at z = 0.5 m sweeps through the bar at x = 0.3 m.
  Eigen::VectorXd from(3), to(3);
  from << 0.0, 0.0, 0.4;
  to << 0.6, 0.0, 0.4;
  const auto hit = scrubplan::check_joint_move<double>(map, from, to, fk, {}, d, o);
  CHECK_FALSE(hit.ok);
  CHECK(hit.min_clearance < 0);
  CHECK(hit.body == scrubplan::Body::brush);
  CHECK(hit.at == Approx(0.5).margin(0.02));
  CHECK(hit.message.find("brush") != std::string::npos);
  // 10 mm brush radius + 10 mm clearance: a tip 25 mm above the bar clears it (by 15 mm less
  // the spread: every other bar point stands for its neighbour 2 mm away), the tool body along
  // z farther.
  from[2] = to[2] = 0.5 - d - 0.025;
  const auto above = scrubplan::check_joint_move<double>(map, from, to, fk, {}, d, o);
  CHECK(above.ok);
  CHECK(map.max_spread() == Approx(0.002));
  CHECK(above.min_clearance == Approx(0.015 - 0.002).margin(1e-9));
  // The forearm, when given, is checked too: an elbow–wrist segment through the bar.
  const std::function<scrubplan::Forearm<double>(const Eigen::VectorXd&)> arm =
      [](const Eigen::VectorXd& q) {
        return scrubplan::Forearm<double>{V3(q[0], 0.0, 0.5), V3(q[0], 0.0, 0.3)};
      };
  const auto fore = scrubplan::check_joint_move<double>(map, from, to, fk, arm, d, o);
  CHECK_FALSE(fore.ok);
  CHECK(fore.body == scrubplan::Body::forearm);
  // Bad input is misuse.
  CHECK_THROWS_AS(scrubplan::check_joint_move<double>(map, from, Eigen::VectorXd(2), fk, {}, d, o),
                  scrubplan::Error);
}

TEST_CASE("Arm::forearm: the elbow and wrist centre are MDH frames 3 and 4 (RM-65 and chain)") {
  const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  const auto chain = scrubplan::Arm<double>::from_chain("mdh", scrubplan::rm65::rm65_b().chain());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-2.0, 2.0);
  for (int k = 0; k < 50; ++k) {
    Eigen::VectorXd q(6);
    for (int j = 0; j < 6; ++j) q[j] = U(rng);
    const auto links = scrubplan::rm65::rm65_b().chain().forward_links(q);
    const auto f = arm.forearm(q);
    CHECK((f.elbow - links[2].translation()).norm() < 1e-12);
    CHECK((f.wrist - links[3].translation()).norm() < 1e-12);
    // The wrist centre is d6 behind the flange along its z; the forearm is d4 long.
    const auto T = arm.forward(q);
    CHECK((f.wrist - (T.translation() - 0.144 * T.linear().col(2))).norm() < 1e-12);
    CHECK((f.wrist - f.elbow).norm() == Approx(0.210).margin(1e-12));
    const auto g = chain.forearm(q);
    CHECK((g.elbow - f.elbow).norm() < 1e-12);
    CHECK((g.wrist - f.wrist).norm() < 1e-12);
  }
}
