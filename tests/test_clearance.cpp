// Tests of scrubplan/arm/clearance.hpp: the observed scene as a grid of representatives, capsule
// distances against brute force over every observed point, the target-surface exclusion, and
// the straight joint-space move check.
#include "scrubplan/arm/clearance.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <tuple>
#include <vector>

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/io/frame_source.hpp"
#include "scrubplan/math.hpp"
#include "scrubplan/plan/plan.hpp"
#include "scrubplan/scene/default_scene.hpp"
#include "scrubplan/surface/camera.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace {

using scrubplan::Capsule;
using scrubplan::ClearanceMap;
using scrubplan::ClearanceOptions;
using V3 = Eigen::Vector3d;
using scrubplan::kPi;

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

namespace {

// The body mesh as the truth: the signed distance of a point to the nearest triangle (outside
// > 0 by the face's outward normal), through a grid of 20 mm cells holding the triangles whose
// bounding boxes meet them.
class MeshDistance {
 public:
  explicit MeshDistance(const scrubplan::TriangleMesh<double>& m) : m_(m) {
    lo_ = hi_ = m.vertices.front();
    for (const auto& v : m.vertices) {
      lo_ = lo_.cwiseMin(v);
      hi_ = hi_.cwiseMax(v);
    }
    for (int k = 0; k < 3; ++k) n_[k] = long((hi_[k] - lo_[k]) / kCell) + 1;
    cells_.resize(std::size_t(n_[0] * n_[1] * n_[2]));
    for (std::size_t t = 0; t < m.triangles.size(); ++t) {
      V3 a = m.vertices[m.triangles[t][0]], b = a;
      for (auto i : m.triangles[t]) {
        a = a.cwiseMin(m.vertices[i]);
        b = b.cwiseMax(m.vertices[i]);
      }
      const auto c0 = cell(a), c1 = cell(b);
      for (long z = c0[2]; z <= c1[2]; ++z)
        for (long y = c0[1]; y <= c1[1]; ++y)
          for (long x = c0[0]; x <= c1[0]; ++x) cells_[id(x, y, z)].push_back(std::uint32_t(t));
    }
  }
  // Signed distance of every point of a capsule (sampled every 2 mm) minus its radius, the
  // least, where below `reach` (else reach).
  double capsule(const Capsule<double>& c, double reach) const {
    const double len = (c.b - c.a).norm();
    const int n = std::max(1, int(std::ceil(len / 0.002)));
    const auto c0 = cell(c.a.cwiseMin(c.b).array() - (c.radius + reach));
    const auto c1 = cell(c.a.cwiseMax(c.b).array() + (c.radius + reach));
    std::vector<std::uint32_t> cand;
    for (long z = c0[2]; z <= c1[2]; ++z)
      for (long y = c0[1]; y <= c1[1]; ++y)
        for (long x = c0[0]; x <= c1[0]; ++x) {
          const auto& v = cells_[id(x, y, z)];
          cand.insert(cand.end(), v.begin(), v.end());
        }
    if (cand.empty()) return reach;
    double best = reach;
    for (int k = 0; k <= n; ++k) {
      const V3 p = c.a + (c.b - c.a) * (double(k) / n);
      double d2 = std::numeric_limits<double>::infinity(), sgn = 1;
      for (auto t : cand) {
        const auto& tr = m_.triangles[t];
        const V3 q = closest(p, m_.vertices[tr[0]], m_.vertices[tr[1]], m_.vertices[tr[2]]);
        const double e = (p - q).squaredNorm();
        if (e < d2) {
          d2 = e;
          sgn = (p - q).dot(m_.face_normal(t)) >= 0 ? 1 : -1;
        }
      }
      best = std::min(best, sgn * std::sqrt(d2) - c.radius);
    }
    return best;
  }

 private:
  static constexpr double kCell = 0.02;
  std::array<long, 3> cell(const V3& p) const {
    std::array<long, 3> c{};
    for (int k = 0; k < 3; ++k) c[k] = std::clamp(long((p[k] - lo_[k]) / kCell), 0L, n_[k] - 1);
    return c;
  }
  std::size_t id(long x, long y, long z) const { return std::size_t((z * n_[1] + y) * n_[0] + x); }
  // The closest point of triangle abc to p (Ericson, Real-Time Collision Detection §5.1.5).
  static V3 closest(const V3& p, const V3& a, const V3& b, const V3& c) {
    const V3 ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return a;
    const V3 bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return b;
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
    const V3 cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return c;
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
      return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
    const double den = 1 / (va + vb + vc);
    return a + ab * (vb * den) + ac * (vc * den);
  }
  const scrubplan::TriangleMesh<double>& m_;
  V3 lo_, hi_;
  std::array<long, 3> n_{};
  std::vector<std::vector<std::uint32_t>> cells_;
};

// The frame: the MakeHuman body seen from 0.72 m behind, 30 mm off the spine, no crop
// box (head and arms in view), the default robot placement, planned as scrubplan-plan --robot
// rm65-b plans it. Returns the worst penetration of the mesh over the setpoints: the tool body,
// wrist and forearm below 0, the brush tip deeper than the press (positive: the depth, m).
struct BodyRun {
  scrubplan::JointTrajectory<double> j;
  double worst_body = 1, worst_tip = 1;  // least signed distance (m); tip: + press
  std::size_t setpoints = 0;
  std::string where;        // of worst_body
  double worst_travel = 1;  // any body, travelling (m)
};

BodyRun run_body(bool with_scene) {
  static const auto scene = [] {
    auto obj = scrubplan::io::read_default_mesh();
    REQUIRE(obj);
    const double h = scrubplan::makehuman::kShoulderBladeHeight;
    const double zb = scrubplan::makehuman::kBackSurfaceZ;
    const auto mesh_T_camera =
        scrubplan::look_at<double>(V3(0.03, h, zb - 0.72), V3(0.03, h, zb), V3(0, -1, 0));
    auto sc =
        scrubplan::render_scene(obj.value(), 1, scrubplan::PinholeIntrinsics<double>::d435_like(),
                                mesh_T_camera, scrubplan::DepthNoiseModel<double>::none(), 0);
    auto mesh = std::move(sc.skin);
    auto render = std::move(sc.render);
    return std::make_tuple(std::move(mesh), mesh_T_camera, std::move(render));
  }();
  const auto& [mesh_in_mesh, mesh_T_camera, render] = scene;
  const scrubplan::Pose3d base_T_camera = scrubplan::default_base_T_camera(0.72);
  scrubplan::PlanOptions<double> o;
  o.auto_region.max_incidence = 60.0 * kPi / 180.0;
  o.auto_region.stride = 4;
  o.scan.serpentine = true;
  o.symmetric_tool = true;
  o.normals = scrubplan::GridNormalMethod::dense;
  o.intrinsics = scrubplan::PinholeIntrinsics<double>::d435_like();
  o.frames.mode = scrubplan::OrientationMode::smooth;
  o.frames.smooth_half_window = 10;
  o.frames.flange_T_tool = scrubplan::flange_T_tool(scrubplan::ToolGeometry<double>{0.10, 0.005});
  o.base_T_camera = base_T_camera;
  auto plan = scrubplan::plan_frame(render.camera_p, o);
  REQUIRE(plan.ok());
  // The region takes in more than the back (no crop box): head or arms.
  CHECK(plan.region.bounds.u1 - plan.region.bounds.u0 > 400);
  const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  scrubplan::TimingOptions<double> to;
  to.tool = {0.10, 0.005};
  scrubplan::trim_to_reach(plan.frames, arm.ik(), to);
  std::vector<Eigen::VectorXd> starts;
  for (const auto& f : plan.frames) {
    for (const auto& s : f.samples) {
      if (s.has_pose && starts.empty()) {
        starts = arm.inverse_all(scrubplan::at_press(s, -to.standoff, 0.10));
      }
    }
  }
  const auto fk = [&arm](const Eigen::VectorXd& q) { return arm.forward(q); };
  const auto map = ClearanceMap<double>::build(render.camera_p, base_T_camera, to.clearance);
  scrubplan::SceneClearance<double> sc;
  if (with_scene) sc = scrubplan::SceneClearance<double>{&map, arm.forearm_fn()};
  BodyRun r;
  r.j = scrubplan::time_parameterize(plan.frames, arm.ik(), arm.limits(), to, starts, fk, sc);
  REQUIRE(r.j.ok());
  // The mesh in the base frame.
  scrubplan::TriangleMesh<double> body = mesh_in_mesh;
  body.transform(base_T_camera * mesh_T_camera.inverse());
  static std::optional<MeshDistance> truth;
  static std::optional<scrubplan::TriangleMesh<double>> kept;
  if (!kept) {
    kept = std::move(body);
    truth.emplace(*kept);
  }
  for (const auto& sp : r.j.setpoints) {
    const auto fa = arm.forearm(sp.q);
    const auto T = arm.forward(sp.q);
    for (const auto& [b, c] : scrubplan::body_capsules(T, 0.10, to.clearance, &fa)) {
      if (b == scrubplan::Body::brush) {
        // The brush tip: no deeper than the press (in contact), out of the body in the air.
        const Capsule<double> tip{c.a, c.a, 0.0};
        r.worst_tip = std::min(r.worst_tip, truth->capsule(tip, 0.02) + 0.005);
        // The brush touches the skin in contact and at the contact end of approach and retreat
        // (the target surface): there its tip's depth is what counts.
        if (sp.phase != scrubplan::Phase::travel) continue;
      }
      const double dist = truth->capsule(c, 0.02);
      if (sp.phase == scrubplan::Phase::travel) r.worst_travel = std::min(r.worst_travel, dist);
      if (dist < r.worst_body) {
        r.worst_body = dist;
        r.where = std::string(scrubplan::to_string(b)) + " in " + scrubplan::to_string(sp.phase) +
                  " at line " + std::to_string(sp.line) + ", sample " + std::to_string(sp.index);
      }
    }
    ++r.setpoints;
  }
  return r;
}

}  // namespace

TEST_CASE("clearance: the MakeHuman body without a crop box — no setpoint takes the tool into it") {
  const BodyRun with = run_body(true);
  INFO("setpoints " << with.setpoints << ", pieces " << with.j.pieces << ", skipped "
                    << with.j.skipped.size() << ", worst body " << with.worst_body * 1e3 << " mm ("
                    << with.where << "), tip " << with.worst_tip * 1e3 << " mm");
  CHECK(with.setpoints > 1000);
  // By the mesh itself: no body part enters it, the brush tip no deeper than the 5 mm press
  // (1 mm for the render's and the plan's own errors).
  CHECK(with.worst_body >= 0.0);
  CHECK(with.worst_tip >= -0.001);
  // The region-only guard of before (no scene) takes some part of the tool into the body.
  const BodyRun without = run_body(false);
  INFO("without the scene: worst body " << without.worst_body * 1e3 << " mm (" << without.where
                                        << "), tip " << without.worst_tip * 1e3 << " mm");
  // Travelling, every body keeps the 10 mm from the mesh (the cloud is the mesh's visible
  // surface); the region-only guard of before (no scene) lets the brush come nearer the body than
  // that (8.4 mm on this frame: the 20 mm into the arm came with its noise and pose).
  CHECK(with.worst_travel >= 0.010);
  CHECK(without.worst_travel < 0.010);
}
