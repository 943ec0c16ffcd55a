// Tests of scrubplan/surface/region.hpp: rectangle and box regions, erosion, and the automatic
// region on analytic scenes (a body in front of a wall above a grazing floor).
#include "scrubplan/surface/region.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <limits>
#include <numeric>
#include <random>

#include "scrubplan/io/depth_image.hpp"
#include "scrubplan/io/intrinsics.hpp"
#include "scrubplan/io/pcd.hpp"
#include "support/analytic_scene.hpp"
#include "support/back_scene.hpp"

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

TEST_CASE("erosion equals the square test pixel by pixel on random masks") {
  // Brute force: a pixel survives when every pixel of the (2m+1)² square around it is inside
  // the image and set.
  std::mt19937 rng(7);
  const std::pair<std::size_t, std::size_t> sizes[] = {{37, 23}, {5, 40}, {1, 1}, {64, 3}};
  for (const auto& [W, H] : sizes) {
    for (const std::size_t m : {std::size_t(1), std::size_t(2), std::size_t(3), std::size_t(6)}) {
      for (const double density : {0.6, 0.95}) {
        std::bernoulli_distribution bit(density);
        std::vector<std::uint8_t> mask(W * H);
        for (auto& x : mask) x = bit(rng) ? 1 : 0;
        std::vector<std::uint8_t> expected(W * H, 0);
        for (std::size_t v = 0; v < H; ++v) {
          for (std::size_t u = 0; u < W; ++u) {
            bool all = u >= m && v >= m && u + m < W && v + m < H;
            for (std::size_t y = v - std::min(v, m); all && y <= v + m; ++y) {
              for (std::size_t x = u - m; all && x <= u + m; ++x) all = mask[y * W + x] == 1;
            }
            expected[v * W + u] = all ? 1 : 0;
          }
        }
        scrubplan::detail::erode(mask, W, H, m);
        CAPTURE(W, H, m, density);
        CHECK(mask == expected);
      }
    }
  }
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
  o.stride = GENERATE(1, 2, 4);
  CAPTURE(o.stride);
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
  o.stride = 1;  // the per-pixel erosion: exactly 2 pixels
  const auto c = scrubplan::auto_region(plate, o);
  REQUIRE(c.region);
  // Inset 2 from the plate's own border (the image border): (40 − 4) × (30 − 4) pixels.
  CHECK(c.region->count == 36 * 26);
  CHECK(c.region->bounds.u0 == 2);
  CHECK(c.region->bounds.v1 == 28);
}

namespace {

// A 64 × 48 fronto-parallel plate at z = 0.8 m split at column 30 (between the stride-4 node
// columns 28 and 32): the right part is `right_z`, or invalid (NaN) on column 30 alone.
scrubplan::PointCloud<double> split_plate(double right_z, bool groove) {
  scrubplan::PointCloud<double> c(64, 48);
  for (std::size_t v = 0; v < 48; ++v) {
    for (std::size_t u = 0; u < 64; ++u) {
      const double z = u < 30 ? 0.8 : right_z;
      if (groove && u == 30) continue;
      c.points[v * 64 + u] = Eigen::Vector3d((double(u) - 32) * 0.002, (double(v) - 24) * 0.002, z);
    }
  }
  return c;
}

}  // namespace

TEST_CASE("the lattice region follows the full-resolution pixels between its nodes") {
  scrubplan::AutoRegionOptions<double> o;
  o.stride = 4;
  o.min_pixels = 300;
  o.inset = 0;
  // A depth step of 0.1 m (well beyond the 0.015 + 0.01·z jump, and beyond it over the two
  // pixels from a node) and a one-pixel invalid groove: neither falls on a node column, both
  // split the plate; the nearest part (or, for the groove, the first found) is the region.
  for (const bool groove : {false, true}) {
    CAPTURE(groove);
    const auto c = split_plate(groove ? 0.8 : 0.9, groove);
    const auto a = scrubplan::auto_region(c, o);
    REQUIRE(a.region);
    CHECK(a.components == 2);
    CHECK(a.region->bounds.u1 <= 30);
    CHECK(a.region->bounds.u0 == 0);
    CHECK(a.region->count == 30 * 48);  // every pixel of the left part, inset 0
    // A seed right of the split selects the other part, but for column 30: it is in the cell
    // of node column 28 (cells span [4a − 1, 4a + 3)), whose surface it does not continue, so it
    // belongs to neither part (the groove's column is invalid anyway).
    auto os = o;
    os.seed = std::make_pair(std::size_t{50}, std::size_t{20});
    const auto b = scrubplan::auto_region(c, os);
    REQUIRE(b.region);
    CHECK(b.region->bounds.u0 == 31);
    CHECK(b.region->count == 33 * 48);
  }
  // One surface without the split: one component, the whole plate.
  const auto whole = scrubplan::auto_region(split_plate(0.8, false), o);
  REQUIRE(whole.region);
  CHECK(whole.components == 1);
  CHECK(whole.region->count == 64 * 48);
}

namespace {

// |a ∩ b| / |a ∪ b| and the share of a's pixels outside b.
std::pair<double, double> overlap(const scrubplan::RegionMask& a, const scrubplan::RegionMask& b) {
  std::size_t both = 0, either = 0, a_only = 0;
  for (std::size_t i = 0; i < a.mask.size(); ++i) {
    both += (a.mask[i] && b.mask[i]) ? 1 : 0;
    either += (a.mask[i] || b.mask[i]) ? 1 : 0;
    a_only += (a.mask[i] && !b.mask[i]) ? 1 : 0;
  }
  return {double(both) / double(either), double(a_only) / double(a.count)};
}

}  // namespace

TEST_CASE("the lattice region matches the per-pixel region on the rendered back and a real cloud") {
  // The per-pixel algorithm (stride 1) is the reference. The lattice's region differs only
  // along its border: its erosion is ⌈inset / stride⌉ nodes (4 to 6 px against exactly 4) and
  // its cells follow the nodes' connectivity, so on a region of ~10⁵ pixels with a perimeter of
  // ~2·10³ the border band of ~2 px is a few per cent of the area.
  struct Case {
    const char* name;
    scrubplan::PointCloud<double> cloud;
    Eigen::AlignedBox3d box;
  };
  std::vector<Case> cases;
  const auto& back = scrubplan::test::back_scene();
  cases.push_back({"rendered MakeHuman back", back.render.camera_p, back.crop});
  auto five =
      scrubplan::io::read_pcd(std::string(SCRUBPLAN_DATA_DIR) + "/pcl_kinect/five_people.pcd");
  REQUIRE(five);
  // The nearest person's back in the real Kinect cloud (as the app.plan.five_people test).
  cases.push_back(
      {"five_people.pcd", five.value(),
       Eigen::AlignedBox3d(Eigen::Vector3d(0.3, -0.6, 1.5), Eigen::Vector3d(0.9, 0.4, 2.2))});
  for (const auto& c : cases) {
    CAPTURE(c.name);
    scrubplan::AutoRegionOptions<double> o;
    o.box = c.box;
    o.stride = 1;
    const auto exact = scrubplan::auto_region(c.cloud, o);
    REQUIRE(exact.region);
    for (const int stride : {2, 4}) {
      CAPTURE(stride);
      o.stride = stride;
      const auto lattice = scrubplan::auto_region(c.cloud, o);
      REQUIRE(lattice.region);
      const auto [iou, outside] = overlap(*lattice.region, *exact.region);
      CAPTURE(iou, outside, lattice.region->count, exact.region->count);
      CHECK(iou > 0.9);
      // Outside the reference: on the real cloud the per-pixel test rejects single pixels
      // whose noisy normal exceeds the incidence limit and erodes holes around them; the
      // lattice tests incidence at its nodes only. Measured at strides 2 and 4: IoU 0.990 and
      // 0.977, outside 0.3 % and 0.6 % on the render; IoU 0.964 and 0.919, outside 2.2 % and
      // 5.4 % on the Kinect cloud.
      CHECK(outside < (c.name[0] == 'r' ? 0.01 : 0.08));
      CHECK(std::abs(lattice.median_depth - exact.median_depth) < 0.01);
    }
  }
}

TEST_CASE("auto_region: a crop box in another frame equals the same box in the camera frame") {
  // frame_T_camera with exact entries: x_f = −y_c + 1, y_f = x_c − 2, z_f = z_c + 0.5 (a quarter
  // turn about z and a translation by dyadic numbers, so that the mapped box is axis-aligned in
  // the camera frame and both tests compare the same numbers up to the translation's rounding).
  Eigen::Isometry3d frame_T_camera = Eigen::Isometry3d::Identity();
  frame_T_camera.linear() << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  frame_T_camera.translation() << 1.0, -2.0, 0.5;
  const auto& back = scrubplan::test::back_scene();
  const Eigen::AlignedBox3d camera_box = back.crop;
  // The camera box's corners mapped: x_f ∈ [−y_hi + 1, −y_lo + 1], y_f ∈ [x_lo − 2, x_hi − 2].
  const Eigen::Vector3d lo = camera_box.min(), hi = camera_box.max();
  const Eigen::AlignedBox3d frame_box(Eigen::Vector3d(-hi.y() + 1, lo.x() - 2, lo.z() + 0.5),
                                      Eigen::Vector3d(-lo.y() + 1, hi.x() - 2, hi.z() + 0.5));
  for (const int stride : {1, 4}) {
    CAPTURE(stride);
    scrubplan::AutoRegionOptions<double> o;
    o.stride = stride;
    o.box = camera_box;
    const auto in_camera = scrubplan::auto_region(back.render.camera_p, o);
    o.box = frame_box;
    o.box_frame_T_camera = frame_T_camera;
    const auto in_frame = scrubplan::auto_region(back.render.camera_p, o);
    REQUIRE(in_camera.region);
    REQUIRE(in_frame.region);
    // Rounding of the translation can move a point exactly on a face to the other side: allow
    // a handful of pixels of ~10⁵.
    const auto [iou, outside] = overlap(*in_frame.region, *in_camera.region);
    CAPTURE(iou, outside, in_frame.region->count, in_camera.region->count);
    CHECK(iou > 0.9999);
    CHECK(in_frame.region->count > 10000);
  }
}

TEST_CASE("AutoRegionRows fills rows on demand, in any order, to auto_region's mask") {
  const auto& back = scrubplan::test::back_scene();
  auto five =
      scrubplan::io::read_pcd(std::string(SCRUBPLAN_DATA_DIR) + "/pcl_kinect/five_people.pcd");
  REQUIRE(five);
  struct Case {
    const char* name;
    const scrubplan::PointCloud<double>* cloud;
    Eigen::AlignedBox3d box;
    int stride;
  };
  const Eigen::AlignedBox3d five_box(Eigen::Vector3d(0.3, -0.6, 1.5),
                                     Eigen::Vector3d(0.9, 0.4, 2.2));
  const Case cases[] = {{"back", &back.render.camera_p, back.crop, 1},
                        {"back", &back.render.camera_p, back.crop, 4},
                        {"back", &back.render.camera_p, back.crop, 3},
                        {"five_people", &five.value(), five_box, 4}};
  std::mt19937 rng(5);
  for (const auto& c : cases) {
    CAPTURE(c.name, c.stride);
    scrubplan::AutoRegionOptions<double> o;
    o.box = c.box;
    o.stride = c.stride;
    const auto ref = scrubplan::auto_region(*c.cloud, o);
    REQUIRE(ref.region);
    const auto& want = *ref.region;
    scrubplan::AutoRegionRows<double> rows(*c.cloud, o);
    REQUIRE(rows.ok());
    CHECK(rows.components() == ref.components);
    CHECK(rows.median_depth() == ref.median_depth);
    CHECK_FALSE(rows.complete());
    // Constructed: the exact rows, a column range holding them all, the first and last row.
    const auto& m = rows.mask();
    CHECK(m.bounds.v0 == want.bounds.v0);
    CHECK(m.bounds.v1 == want.bounds.v1);
    CHECK(m.bounds.u0 <= want.bounds.u0);
    CHECK(m.bounds.u1 >= want.bounds.u1);
    const std::size_t W = want.width;
    const auto row_of = [W](const scrubplan::RegionMask& r, std::size_t v) {
      return std::vector<std::uint8_t>(r.mask.begin() + std::ptrdiff_t(v * W),
                                       r.mask.begin() + std::ptrdiff_t((v + 1) * W));
    };
    CHECK(row_of(m, want.bounds.v0) == row_of(want, want.bounds.v0));
    CHECK(row_of(m, want.bounds.v1 - 1) == row_of(want, want.bounds.v1 - 1));
    // A shuffled half of the rows, each right as soon as it is filled; the others still empty.
    std::vector<std::size_t> order(want.height);
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    order.resize(order.size() / 2);
    std::vector<bool> filled(want.height, false);
    filled[want.bounds.v0] = filled[want.bounds.v1 - 1] = true;
    std::size_t count = 0;
    for (const std::size_t v : order) {
      const bool has = rows.fill_row(v);
      filled[v] = true;
      const auto expect = row_of(want, v);
      CHECK(has == (std::count(expect.begin(), expect.end(), 1) > 0));
      count += row_of(m, v) == expect ? 0 : 1;
    }
    CHECK(count == 0);  // rows that differ
    std::size_t stray = 0;
    for (std::size_t v = 0; v < want.height; ++v) {
      if (filled[v]) continue;
      const auto r = row_of(m, v);
      stray += std::size_t(std::count(r.begin(), r.end(), 1));
    }
    CHECK(stray == 0);
    CHECK(m.count < want.count);
    const scrubplan::RegionMask all = rows.take();
    CHECK(all.mask == want.mask);
    CHECK(all.count == want.count);
    CHECK(all.bounds.u0 == want.bounds.u0);
    CHECK(all.bounds.u1 == want.bounds.u1);
    CHECK(all.bounds.v0 == want.bounds.v0);
    CHECK(all.bounds.v1 == want.bounds.v1);
  }
}

TEST_CASE("AutoRegionRows reports no region as auto_region does") {
  // An empty (all-NaN) cloud and a box that holds nothing.
  scrubplan::PointCloud<double> empty(64, 48);
  for (auto& p : empty.points) p.setConstant(std::numeric_limits<double>::quiet_NaN());
  scrubplan::AutoRegionRows<double> none(empty);
  CHECK_FALSE(none.ok());
  CHECK(none.message() == scrubplan::auto_region(empty).message);
  const auto& back = scrubplan::test::back_scene();
  scrubplan::AutoRegionOptions<double> o;
  o.box = Eigen::AlignedBox3d(Eigen::Vector3d(5, 5, 5), Eigen::Vector3d(6, 6, 6));
  scrubplan::AutoRegionRows<double> outside(back.render.camera_p, o);
  CHECK_FALSE(outside.ok());
  CHECK(outside.message() == scrubplan::auto_region(back.render.camera_p, o).message);
  // A surface that the inset erodes away entirely.
  o = {};
  o.box = back.crop;
  o.inset = 400;
  o.min_pixels = 1;
  scrubplan::AutoRegionRows<double> eroded(back.render.camera_p, o);
  CHECK_FALSE(eroded.ok());
  CHECK(eroded.message().find("vanishes") != std::string::npos);
  CHECK(eroded.mask().count == 0);
  CHECK(eroded.message() == scrubplan::auto_region(back.render.camera_p, o).message);
}

namespace {

// A depth frame and its intrinsics, as a camera delivers them.
struct DepthFrame {
  const char* name;
  scrubplan::DepthImage image;
  scrubplan::PinholeIntrinsics<double> K;
  double scale;
};

std::vector<DepthFrame> depth_frames() {
  std::vector<DepthFrame> out;
  const auto& back = scrubplan::test::back_scene();
  // The rendered back quantized to 1 mm (a D435's depth unit), and the real Kinect frame.
  out.push_back(
      {"rendered back, 1 mm", back.render.depth_image(0.001), back.render.intrinsics, 0.001});
  const std::string dir = std::string(SCRUBPLAN_DATA_DIR) + "/pcl_kinect/";
  auto tiff = scrubplan::io::read_depth_image(dir + "frame_20121214T142256.332395_depth.tiff");
  auto xml = scrubplan::io::read_intrinsics(dir + "frame_20121214T142256.332395.xml");
  REQUIRE(tiff);
  REQUIRE(xml);
  auto K = xml.value().K;
  K.width = tiff.value().width;
  K.height = tiff.value().height;
  out.push_back({"Kinect depth TIFF", tiff.value(), K, xml.value().depth_scale});
  return out;
}

void require_same_mask(const scrubplan::RegionMask& a, const scrubplan::RegionMask& b) {
  REQUIRE(a.width == b.width);
  REQUIRE(a.height == b.height);
  CHECK(a.count == b.count);
  CHECK(a.bounds.u0 == b.bounds.u0);
  CHECK(a.bounds.v0 == b.bounds.v0);
  CHECK(a.bounds.u1 == b.bounds.u1);
  CHECK(a.bounds.v1 == b.bounds.v1);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < a.mask.size(); ++i) differ += a.mask[i] != b.mask[i] ? 1 : 0;
  CHECK(differ == 0);
}

}  // namespace

TEST_CASE("auto_region on a DepthView is the region of its deprojected cloud, bit for bit") {
  const auto frames = depth_frames();
  const auto& back = scrubplan::test::back_scene();
  // A crop box in a base frame (a quarter turn and a shift) and the seed variant.
  Eigen::Isometry3d base_T_camera = Eigen::Isometry3d::Identity();
  base_T_camera.linear() << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  base_T_camera.translation() << 0.3, -0.2, 0.5;
  for (const auto& f : frames) {
    CAPTURE(f.name);
    const scrubplan::DepthView<double> view(f.image, f.K, f.scale);
    const auto cloud = scrubplan::deproject(f.image, f.K, f.scale);
    const bool rendered = f.name[0] == 'r';
    const Eigen::AlignedBox3d box = rendered ? back.crop
                                             : Eigen::AlignedBox3d(Eigen::Vector3d(-0.4, -0.4, 0.5),
                                                                   Eigen::Vector3d(0.4, 0.4, 1.2));
    int regions = 0;
    for (const int stride : {1, 3, 4}) {
      // Crop: none, in the camera frame, in the base frame, reaching behind the camera (the
      // view reads only the nodes the box projects to, except in the last case).
      for (const int crop : {0, 1, 2, 3}) {
        CAPTURE(stride, crop);
        scrubplan::AutoRegionOptions<double> o;
        o.stride = stride;
        if (crop == 1) o.box = box;
        if (crop == 2) {
          o.box = box.transformed(base_T_camera);
          o.box_frame_T_camera = base_T_camera;
        }
        if (crop == 3) {
          o.box = box;
          o.box->min().z() = -0.5;
        }
        const auto a = scrubplan::auto_region(view, o);
        const auto b = scrubplan::auto_region(cloud, o);
        CHECK(a.message == b.message);
        CHECK(a.components == b.components);
        CHECK(a.median_depth == b.median_depth);
        REQUIRE(bool(a.region) == bool(b.region));
        if (!a.region) continue;
        ++regions;
        require_same_mask(*a.region, *b.region);
        // Rows on demand from the view, bottom row first, then the rest.
        scrubplan::AutoRegionRows<double, scrubplan::DepthView<double>> rows(view, o);
        REQUIRE(rows.ok());
        for (std::size_t v = f.image.height; v-- > 0;) rows.fill_row(v);
        require_same_mask(rows.take(), *b.region);
      }
    }
    // Every case found a region (a test that compares two empty results proves nothing).
    CHECK(regions == 12);
  }
}

TEST_CASE("auto_region on a DepthView: a crop box beside the view finds nothing, as the cloud") {
  const auto frames = depth_frames();
  const auto& f = frames[0];
  const scrubplan::DepthView<double> view(f.image, f.K, f.scale);
  const auto cloud = scrubplan::deproject(f.image, f.K, f.scale);
  // Entirely outside the field of view (left of it), and in front of the camera but empty.
  for (const auto& box :
       {Eigen::AlignedBox3d(Eigen::Vector3d(-9, -0.2, 0.5), Eigen::Vector3d(-8, 0.2, 1)),
        Eigen::AlignedBox3d()}) {
    scrubplan::AutoRegionOptions<double> o;
    o.stride = 4;
    o.box = box;
    const auto a = scrubplan::auto_region(view, o);
    const auto b = scrubplan::auto_region(cloud, o);
    CHECK_FALSE(a.region);
    CHECK_FALSE(b.region);
    CHECK(a.message == b.message);
    CHECK(a.message.find("the box") != std::string::npos);
  }
}

TEST_CASE("region_from_rect and region_from_box on a DepthView equal those of its cloud") {
  for (const auto& f : depth_frames()) {
    CAPTURE(f.name);
    const scrubplan::DepthView<double> view(f.image, f.K, f.scale);
    const auto cloud = scrubplan::deproject(f.image, f.K, f.scale);
    const scrubplan::PixelRect rect{100, 50, 500, 420};
    const auto a = scrubplan::region_from_rect(view, rect);
    CHECK(a.count > 10000);
    require_same_mask(a, scrubplan::region_from_rect(cloud, rect));
    const Eigen::AlignedBox3d box(Eigen::Vector3d(-0.2, -0.3, 0.5), Eigen::Vector3d(0.3, 0.2, 1.5));
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() << 0.05, -0.1, 0.2;
    const auto c = scrubplan::region_from_box(view, box, T);
    CHECK(c.count > 1000);
    require_same_mask(c, scrubplan::region_from_box(cloud, box, T));
  }
}
