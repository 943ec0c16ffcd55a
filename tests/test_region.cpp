// Tests of scrubplan/region.hpp: rectangle and box regions, erosion, and the automatic region on
// analytic scenes (a body in front of a wall above a grazing floor).
#include "scrubplan/region.hpp"

#include <catch2/catch.hpp>

#include "support/analytic_scene.hpp"

namespace {

scrubplan::PinholeIntrinsics<double> small_camera() {
  return scrubplan::test::small_camera(160, 120);
}

}  // namespace

TEST_CASE("region_from_rect keeps the valid pixels of the rectangle, clipped") {
  scrubplan::PointCloud<double> c(10, 8);
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (i % 7 != 0) c.points[i] = Eigen::Vector3d(0, 0, 1);
  }
  const auto r = scrubplan::region_from_rect(c, {2, 1, 40, 5});
  std::size_t expected = 0;
  for (std::size_t v = 1; v < 5; ++v) {
    for (std::size_t u = 2; u < 10; ++u) expected += (v * 10 + u) % 7 != 0 ? 1 : 0;
  }
  CHECK(r.count == expected);
  CHECK(r.bounds.u0 == 2);
  CHECK(r.bounds.u1 == 10);
  CHECK(r.bounds.v0 == 1);
  CHECK(r.bounds.v1 == 5);
  CHECK_FALSE(r.contains(0, 0));
  CHECK_THROWS_AS(scrubplan::region_from_rect(
                      scrubplan::PointCloud<double>(std::vector<Eigen::Vector3d>(5)), {0, 0, 1, 1}),
                  scrubplan::Error);
}

TEST_CASE("region_from_box selects points in another frame") {
  const auto K = small_camera();
  const auto scene =
      scrubplan::test::ray_cast(K, scrubplan::test::Plane{{0, 0, -1}, -0.8});  // z = 0.8
  Eigen::Isometry3d base_T_camera = Eigen::Isometry3d::Identity();
  base_T_camera.translation() << 1.0, 2.0, 3.0;
  // In the base frame the plane is at z = 3.8; keep x ≥ 1 (camera x ≥ 0).
  const Eigen::AlignedBox3d box(Eigen::Vector3d(1.0, -10, 3.7), Eigen::Vector3d(10, 10, 3.9));
  const auto r = scrubplan::region_from_box(scene.cloud, box, base_T_camera);
  std::size_t expected = 0;
  for (const auto& p : scene.cloud.points) expected += p.x() >= 0.0 ? 1 : 0;
  CHECK(r.count == expected);
}

TEST_CASE("erosion shrinks a rectangle by exactly the inset") {
  std::vector<std::uint8_t> m(30 * 20, 0);
  for (std::size_t v = 3; v < 15; ++v) {
    for (std::size_t u = 5; u < 25; ++u) m[v * 30 + u] = 1;
  }
  scrubplan::detail::erode(m, 30, 20, 2);
  scrubplan::RegionMask r{30, 20, m, 0, {}};
  r.update();
  CHECK(r.bounds.u0 == 7);
  CHECK(r.bounds.u1 == 23);
  CHECK(r.bounds.v0 == 5);
  CHECK(r.bounds.v1 == 13);
  CHECK(r.count == 16 * 8);
}

TEST_CASE("auto_region picks the nearest camera-facing surface, not the floor or the wall") {
  const auto K = small_camera();
  const scrubplan::test::Sphere body{{0.0, -0.01, 0.7}, 0.06};
  const scrubplan::test::Plane wall{{0, 0, -1}, -1.5};  // z = 1.5 m
  // The floor y = 0.1 m below the camera (y down), seen at > 80° incidence from z ≈ 1 m on,
  // meeting the wall: without the incidence test floor and wall are one surface.
  const scrubplan::test::Plane floor{{0, -1, 0}, -0.1};
  const auto scene = scrubplan::test::ray_cast(K, body, wall, floor);
  scrubplan::AutoRegionOptions<double> o;
  o.min_pixels = 200;
  o.inset = 3;
  const auto a = scrubplan::auto_region(scene.cloud, o);
  REQUIRE(a.region);
  CHECK(a.components >= 2);
  CHECK(a.median_depth < 0.7);
  // Every region pixel is on the sphere's front, at least `inset` pixels inside its silhouette.
  std::size_t on_body = 0;
  for (std::size_t i = 0; i < scene.cloud.size(); ++i) {
    if (!a.region->mask[i]) continue;
    const Eigen::Vector3d p = scene.cloud.points[i];
    CHECK(std::abs((p - body.centre).norm() - body.radius) < 1e-9);
    ++on_body;
  }
  CHECK(on_body == a.region->count);
  CHECK(on_body > 3000);
  // A seed on the wall selects the wall instead.
  o.seed = std::make_pair(std::size_t{5}, std::size_t{5});
  const auto w = scrubplan::auto_region(scene.cloud, o);
  REQUIRE(w.region);
  CHECK(w.median_depth > 1.4);
}

TEST_CASE("auto_region reports an empty scene as a value") {
  scrubplan::PointCloud<double> empty(40, 30);
  const auto a = scrubplan::auto_region(empty);
  CHECK_FALSE(a.region);
  CHECK(a.message.find("no valid point") != std::string::npos);
  // Valid points, but no component reaches min_pixels: a 40 × 30 fronto-parallel plate.
  scrubplan::PointCloud<double> plate(40, 30);
  for (std::size_t v = 0; v < 30; ++v) {
    for (std::size_t u = 0; u < 40; ++u) {
      plate.points[v * 40 + u] =
          Eigen::Vector3d((double(u) - 20) * 0.002, (double(v) - 15) * 0.002, 0.8);
    }
  }
  scrubplan::AutoRegionOptions<double> o;
  o.min_pixels = 40 * 30 + 1;
  const auto b = scrubplan::auto_region(plate, o);
  CHECK_FALSE(b.region);
  CHECK(b.message.find("no connected") != std::string::npos);
  o.min_pixels = 40 * 30;
  o.inset = 2;
  const auto c = scrubplan::auto_region(plate, o);
  REQUIRE(c.region);
  // Inset 2 from the plate's own border (the image border): (40 − 4) × (30 − 4) pixels.
  CHECK(c.region->count == 36 * 26);
  CHECK(c.region->bounds.u0 == 2);
  CHECK(c.region->bounds.v1 == 28);
}
