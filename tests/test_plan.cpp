// Tests of scrubplan/plan/plan.hpp: the whole frame → tool path pipeline on analytic scenes
// (a ray-cast cylinder "back"), against the analytic normals and hand-made transforms.
#include "scrubplan/plan/plan.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "support/analytic_scene.hpp"

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

scrubplan::PinholeIntrinsics<double> camera() {
  return scrubplan::test::small_camera(320, 240);
}

// A vertical cylinder of radius 0.2 m, 0.75 m in front of the camera: a back, roughly.
const scrubplan::test::Cylinder kBack{{0.0, 0.0, 0.95}, 0.2, 0.25};

double angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

Eigen::Vector3d cylinder_normal(const Eigen::Vector3d& p) {
  Eigen::Vector3d n(p.x() - kBack.centre.x(), 0, p.z() - kBack.centre.z());
  return n.normalized();  // outward: toward the camera on the visible side
}

scrubplan::PlanOptions<double> roi_options() {
  scrubplan::PlanOptions<double> o;
  o.region = scrubplan::RegionMode::rect;
  o.roi = {70, 40, 250, 200};
  o.scan.lines = 10;
  return o;
}

}  // namespace

TEST_CASE("plan_frame on a cylinder: normals, tool axes and flange offsets are right") {
  const auto scene = scrubplan::test::ray_cast(camera(), kBack);
  auto o = roi_options();
  const double d = 0.10, delta = 0.004;
  o.frames.flange_T_tool = scrubplan::flange_T_tool(scrubplan::ToolGeometry<double>{d, delta});
  o.frames.mode = scrubplan::OrientationMode::deviation_threshold;
  for (const auto method : {scrubplan::GridNormalMethod::dual_triangulation,
                            scrubplan::GridNormalMethod::pca, scrubplan::GridNormalMethod::dense}) {
    o.normals = method;
    const auto plan = scrubplan::plan_frame(scene.cloud, o);
    INFO(scrubplan::to_string(method));
    REQUIRE(plan.ok());
    CHECK(plan.lines.lines.size() == 10);
    CHECK(plan.with_pose() == plan.samples());
    CHECK(plan.normals.missing == 0);
    double worst = 0;
    for (std::size_t i = 0; i < plan.frames.size(); ++i) {
      for (const auto& s : plan.frames[i].samples) {
        const Eigen::Vector3d n = cylinder_normal(s.point);
        worst = std::max(worst, angle(s.normal, n));
        // The flange is behind the contact point along the commanded axis K by d − δ.
        const Eigen::Vector3d K = s.base_T_tool.linear().col(2);
        CHECK((s.flange_position() - (s.point - (d - delta) * K)).norm() < 1e-12);
        // The commanded axis follows −n within the threshold (deviation mode).
        CHECK(angle(K, -s.normal) <= o.frames.contour_threshold + 1e-12);
        // The RPY reproduce the commanded rotation.
        CHECK((scrubplan::rpy_to_rotation(s.tool_rpy) - s.base_T_tool.linear()).norm() < 1e-12);
      }
    }
    // Noise-free, smooth surface: grid estimates within a degree (boundary lines one-sided;
    // the dense estimate reads a 17-px neighbourhood).
    CHECK(worst < 1.5 * kDeg);
  }
}

// Without smoothing, plan_frame's dense normals are computed at the sample pixels only; they
// must be exactly what the estimator gives over the whole region (dense_dual_triangulation_normals
// on the region's bounds) read at those pixels, with the same 3 × 3 fallback — on a noisy
// cloud with holes, so that the fallback and the missing cases occur.
TEST_CASE("dense normals at the samples equal the whole-region estimate read there") {
  auto scene = scrubplan::test::ray_cast(camera(), kBack);
  scrubplan::test::add_noise_and_holes(scene.cloud, 0.0015, 0.08, 5);
  auto o = roi_options();
  o.normals = scrubplan::GridNormalMethod::dense;
  o.intrinsics = camera();
  o.scan.median_window = 1;
  o.dense.smoothing = 0;  // (the default smooths first: computed over the band, not per pixel)
  o.dense.radius = 4;
  const auto plan = scrubplan::plan_frame(scene.cloud, o);
  REQUIRE(plan.ok());
  scrubplan::DenseNormalOptions<double> d = o.dense;
  d.u_begin = plan.region.bounds.u0;
  d.u_end = plan.region.bounds.u1;
  d.v_begin = plan.region.bounds.v0;
  d.v_end = plan.region.bounds.v1;
  const auto dense = scrubplan::dense_dual_triangulation_normals(scene.cloud, d);
  const auto K = camera();
  std::size_t compared = 0, fallback = 0, missing = 0;
  for (std::size_t i = 0; i < plan.frames.size(); ++i) {
    const auto& smp = plan.lines.lines[i].samples.samples;
    for (std::size_t j = 0; j < smp.size(); ++j) {
      const auto uv = K.project(smp[j].point);
      REQUIRE(uv);
      const long u0 = std::lround((*uv)(0)), v0 = std::lround((*uv)(1));
      Eigen::Vector3d expect = Eigen::Vector3d::Zero();
      int ring_used = -1;
      for (int ring = 0; ring <= 1 && ring_used < 0; ++ring) {
        for (long dv = -ring; dv <= ring && ring_used < 0; ++dv) {
          for (long du = -ring; du <= ring && ring_used < 0; ++du) {
            const long u = u0 + du, v = v0 + dv;
            if (u < 0 || v < 0 || u >= long(K.width) || v >= long(K.height)) continue;
            const std::size_t at = std::size_t(v) * K.width + std::size_t(u);
            if (dense.count[at] == 0) continue;
            expect = dense.normals[at];
            ring_used = ring;
          }
        }
      }
      const auto& got = plan.normals.normals[i].col(Eigen::Index(j));
      if (ring_used < 0) {
        ++missing;
        CHECK(got.isZero(0));
        continue;
      }
      fallback += ring_used == 1 ? 1 : 0;
      ++compared;
      for (int c = 0; c < 3; ++c) REQUIRE(got[c] == expect[c]);
    }
  }
  INFO(compared << " compared, " << fallback << " from the 3 x 3 ring, " << missing << " missing");
  CHECK(compared > 1000);
  CHECK(fallback > 0);
}

TEST_CASE("plan_frame with base_T_camera equals the camera-frame plan moved by hand") {
  const auto scene = scrubplan::test::ray_cast(camera(), kBack);
  auto o = roi_options();
  const auto cam = scrubplan::plan_frame(scene.cloud, o);
  Eigen::Isometry3d base_T_camera = Eigen::Isometry3d::Identity();
  base_T_camera.linear() = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(-1.2, Eigen::Vector3d::UnitX()))
                               .toRotationMatrix();
  base_T_camera.translation() << 0.4, -0.1, 0.9;
  o.base_T_camera = base_T_camera;
  const auto base = scrubplan::plan_frame(scene.cloud, o);
  REQUIRE(cam.ok());
  REQUIRE(base.ok());
  REQUIRE(base.samples() == cam.samples());
  for (std::size_t i = 0; i < cam.frames.size(); ++i) {
    for (std::size_t k = 0; k < cam.frames[i].samples.size(); ++k) {
      const auto& c = cam.frames[i].samples[k];
      const auto& b = base.frames[i].samples[k];
      CHECK((b.point - base_T_camera * c.point).norm() < 1e-12);
      CHECK((b.normal - base_T_camera.linear() * c.normal).norm() < 1e-12);
      CHECK((b.base_T_flange.matrix() - (base_T_camera * c.base_T_flange).matrix()).norm() < 1e-12);
    }
  }
}

TEST_CASE("horizontal lines in the base frame and the automatic region") {
  const auto scene = scrubplan::test::ray_cast(camera(), kBack);
  scrubplan::PlanOptions<double> o;  // automatic region
  o.scan.orientation = scrubplan::LineOrientation::horizontal;
  o.scan.lines = 8;
  Eigen::Isometry3d base_T_camera = Eigen::Isometry3d::Identity();
  base_T_camera.linear() << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // base z up = camera −y
  o.base_T_camera = base_T_camera;
  const auto plan = scrubplan::plan_frame(scene.cloud, o);
  REQUIRE(plan.ok());
  CHECK(plan.lines.lines.size() == 8);
  for (std::size_t i = 0; i < plan.frames.size(); ++i) {
    for (const auto& s : plan.frames[i].samples) {
      CHECK(std::abs(s.point.z() - plan.lines.lines[i].level) < 1e-9);  // level in the base
    }
  }
}

TEST_CASE("plan_frame reports expected failures as statuses") {
  const auto scene = scrubplan::test::ray_cast(camera(), kBack);
  auto o = roi_options();
  o.roi = {0, 0, 5, 5};  // a corner where nothing is hit
  CHECK(scrubplan::plan_frame(scene.cloud, o).status == scrubplan::PlanStatus::no_region);
  o = roi_options();
  o.roi = {150, 40, 153, 200};  // 3 columns wide: every line too short
  const auto short_lines = scrubplan::plan_frame(scene.cloud, o);
  CHECK(short_lines.status == scrubplan::PlanStatus::no_lines);
  CHECK(short_lines.message.find("dropped") != std::string::npos);
  o = roi_options();
  o.normals = scrubplan::GridNormalMethod::dense;
  auto shuffled = scene.cloud;
  for (std::size_t i = 0; i + 7 < shuffled.size(); i += 7)
    std::swap(shuffled.points[i], shuffled.points[i + 3]);
  CHECK(scrubplan::plan_frame(shuffled, o).status == scrubplan::PlanStatus::no_intrinsics);
  scrubplan::PointCloud<double> empty(40, 30);
  CHECK(scrubplan::plan_frame(empty, scrubplan::PlanOptions<double>{}).status ==
        scrubplan::PlanStatus::no_region);
}

TEST_CASE("plan_frame from a DepthView is the plan of its deprojected cloud, bit for bit") {
  // The analytic back quantized to 0.1 mm, as a depth camera delivers it.
  const auto K = camera();
  const auto scene = scrubplan::test::ray_cast(K, kBack);
  scrubplan::DepthImage image{K.width, K.height, std::vector<std::uint16_t>(K.width * K.height, 0)};
  for (std::size_t i = 0; i < image.data.size(); ++i) {
    if (scene.cloud.valid(i)) {
      image.data[i] = std::uint16_t(std::lround(scene.cloud.points[i].z() / 1e-4));
    }
  }
  const scrubplan::DepthView<double> view(image, K, 1e-4);
  const auto cloud = scrubplan::deproject(image, K, 1e-4);
  Eigen::Isometry3d base_T_camera = Eigen::Isometry3d::Identity();
  base_T_camera.linear() = Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()).matrix();
  base_T_camera.translation() << 0.4, 0.1, 0.9;
  struct Case {
    const char* name;
    scrubplan::PlanOptions<double> o;
  };
  std::vector<Case> cases;
  cases.push_back({"rect, dual triangulation", roi_options()});
  auto automatic = roi_options();
  automatic.region = scrubplan::RegionMode::automatic;
  automatic.auto_region.stride = 4;
  automatic.box =
      Eigen::AlignedBox3d(Eigen::Vector3d(-0.15, -0.2, 0.5), Eigen::Vector3d(0.15, 0.2, 1.0));
  automatic.base_T_camera = base_T_camera;
  cases.push_back({"automatic, stride 4, crop box", automatic});
  auto dense = automatic;
  dense.normals = scrubplan::GridNormalMethod::dense;  // the view's intrinsics, smoothed
  cases.push_back({"dense, smoothed", dense});
  dense.dense.smoothing = 0;
  dense.intrinsics = K;
  cases.push_back({"dense, unsmoothed", dense});
  auto box = roi_options();
  box.region = scrubplan::RegionMode::box;
  box.box = automatic.box.transformed(base_T_camera);
  box.box_in_base = true;
  box.base_T_camera = base_T_camera;
  box.normals = scrubplan::GridNormalMethod::pca;
  box.scan.orientation = scrubplan::LineOrientation::horizontal;
  cases.push_back({"box in the base, horizontal lines, pca", box});
  for (const auto& c : cases) {
    CAPTURE(c.name);
    const auto a = scrubplan::plan_frame(view, c.o);
    const auto b = scrubplan::plan_frame(cloud, c.o);
    REQUIRE(a.ok());
    REQUIRE(b.ok());
    CHECK(a.region.mask == b.region.mask);
    REQUIRE(a.frames.size() == b.frames.size());
    CHECK(a.frames.size() >= 5);
    std::size_t poses = 0;
    for (std::size_t i = 0; i < a.frames.size(); ++i) {
      CHECK(a.normals.normals[i] == b.normals.normals[i]);
      const auto &x = a.frames[i].samples, &y = b.frames[i].samples;
      REQUIRE(x.size() == y.size());
      for (std::size_t k = 0; k < x.size(); ++k) {
        REQUIRE(x[k].has_pose == y[k].has_pose);
        poses += x[k].has_pose ? 1 : 0;
        CHECK(x[k].base_T_flange.matrix() == y[k].base_T_flange.matrix());
      }
    }
    CHECK(poses > 200);
  }
}
