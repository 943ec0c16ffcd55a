// Tests of scrubplan/surface/scan_lines.hpp on analytic scenes: the lines lie on the surface,
// horizontal lines keep their height exactly, the median filter removes spikes, short lines are
// reported.
#include "scrubplan/surface/scan_lines.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "support/analytic_scene.hpp"

namespace {

scrubplan::PinholeIntrinsics<double> camera() {
  return scrubplan::test::small_camera(320, 240);
}

const scrubplan::test::Cylinder kBack{{0.0, 0.0, 0.9}, 0.25, 0.2};

}  // namespace

TEST_CASE("image-row scan lines on a cylinder lie on it and are sampled at the step") {
  const auto scene = scrubplan::test::ray_cast(camera(), kBack);
  const auto region = scrubplan::region_from_rect(scene.cloud, {60, 40, 260, 200});
  scrubplan::ScanLineOptions<double> o;
  o.lines = 8;
  o.point_spacing = 0.01;
  o.step = 0.002;
  const auto s = scrubplan::extract_scan_lines(scene.cloud, region, o);
  REQUIRE(s.lines.size() == 8);
  CHECK(s.dropped.empty());
  for (const auto& line : s.lines) {
    REQUIRE(line.fit.ok());
    REQUIRE(line.samples.ok());
    CHECK(line.samples.max_fluctuation < 1e-9);
    // Data points are on the cylinder; the spline between them deviates by the interpolation
    // error of a cubic through points 1 cm apart on a 25 cm radius (≪ 0.1 mm).
    for (const auto& smp : line.samples.samples) {
      const Eigen::Vector3d d = smp.point - kBack.centre;
      CHECK(std::abs(std::hypot(d.x(), d.z()) - kBack.radius) < 1e-5);
      // An image row is the plane y = k·z through the camera centre; so is the spline.
      const double k = line.data(1, 0) / line.data(2, 0);
      CHECK(std::abs(smp.point.y() - k * smp.point.z()) < 1e-9);
    }
    for (Eigen::Index j = 1; j + 1 < line.data.cols(); ++j) {
      CHECK((line.data.col(j) - line.data.col(j - 1)).norm() >= o.point_spacing);
    }
    CHECK(line.error.max < 1e-5);
  }
  // Lines are spread over the region's rows, first to last.
  CHECK(s.lines.front().level == 40);
  CHECK(s.lines.back().level == 199);
}

TEST_CASE("horizontal lines in a tilted base frame keep their height exactly") {
  const auto scene = scrubplan::test::ray_cast(camera(), kBack);
  const auto region = scrubplan::region_from_rect(scene.cloud, {40, 30, 280, 210});
  scrubplan::ScanLineOptions<double> o;
  o.lines = 6;
  o.orientation = scrubplan::LineOrientation::horizontal;
  // Base: z up = camera −y, tilted by 10° about the camera x axis, shifted.
  Eigen::Isometry3d base_T_camera = Eigen::Isometry3d::Identity();
  base_T_camera.linear() = Eigen::AngleAxisd(0.1745, Eigen::Vector3d::UnitX()).toRotationMatrix() *
                           (Eigen::Matrix3d() << 1, 0, 0, 0, 0, 1, 0, -1, 0).finished();
  base_T_camera.translation() << 0.3, -0.2, 1.1;
  o.frame_T_camera = base_T_camera;
  const auto s = scrubplan::extract_scan_lines(scene.cloud, region, o);
  REQUIRE(s.lines.size() == 6);
  for (std::size_t i = 0; i < s.lines.size(); ++i) {
    const auto& line = s.lines[i];
    if (i > 0) CHECK(line.level < s.lines[i - 1].level);
    for (const auto& smp : line.samples.samples) {
      // All data points are at the level, so is every control point and sample (affine
      // invariance of B-splines).
      CHECK(std::abs((base_T_camera * smp.point).z() - line.level) < 1e-9);
      const Eigen::Vector3d d = smp.point - kBack.centre;
      CHECK(std::abs(std::hypot(d.x(), d.z()) - kBack.radius) < 2e-4);  // linear crossing
    }
  }
}

TEST_CASE("the median filter removes a spike and keeps the ends") {
  Eigen::Matrix3Xd raw(3, 9);
  for (int j = 0; j < 9; ++j) raw.col(j) << 0.01 * j, 0.0, 0.8;
  raw(2, 4) = 0.9;  // a 10 cm spike
  const auto f = scrubplan::detail::median_filter(raw, 5);
  CHECK(f(2, 4) == 0.8);
  CHECK(f.col(0) == raw.col(0));
  CHECK(f.col(8) == raw.col(8));
  CHECK(f(0, 4) == Approx(0.04));
}

TEST_CASE("short lines are dropped with a reason, serpentine reverses every other line") {
  const auto scene = scrubplan::test::ray_cast(camera(), kBack);
  auto region = scrubplan::region_from_rect(scene.cloud, {60, 40, 260, 200});
  // Cut row 40 down to 3 pixels.
  for (std::size_t u = 63; u < 320; ++u) region.mask[40 * 320 + u] = 0;
  region.update();
  scrubplan::ScanLineOptions<double> o;
  o.lines = 5;
  o.serpentine = true;
  const auto s = scrubplan::extract_scan_lines(scene.cloud, region, o);
  REQUIRE(s.dropped.size() == 1);
  CHECK(s.dropped[0].level == 40);
  CHECK(s.dropped[0].reason.find("fewer than") != std::string::npos);
  REQUIRE(s.lines.size() == 4);
  CHECK_FALSE(s.lines[0].reversed);
  CHECK(s.lines[1].reversed);
  CHECK(s.lines[1].samples.samples.front().point.x() > s.lines[1].samples.samples.back().point.x());
  CHECK(s.lines[0].samples.samples.front().point.x() < s.lines[0].samples.samples.back().point.x());
  CHECK_THROWS_AS(scrubplan::extract_scan_lines(
                      scene.cloud, region, scrubplan::ScanLineOptions<double>{5, 0.01, 0.002, 4}),
                  scrubplan::Error);
}

TEST_CASE("the median filter of 3 and 5 points: every ordering, ties included") {
  // All 5⁵ windows over the values 0..4 (every ordering and every pattern of ties), against the
  // middle of a sorted copy; the centre column of 5 points gets the window of 5, its neighbours
  // the window of 3.
  Eigen::Matrix3Xd raw(3, 5);
  for (int code = 0; code < 3125; ++code) {
    for (int k = 0, c = code; k < 5; ++k, c /= 5) raw.col(k).setConstant(double(c % 5));
    raw.row(1) *= -1.0;  // another order in y
    const auto f = scrubplan::detail::median_filter(raw, 5);
    for (int c = 0; c < 3; ++c) {
      std::vector<double> w5;
      for (int k = 0; k < 5; ++k) w5.push_back(raw(c, k));
      std::vector<double> w3(w5.begin(), w5.begin() + 3);
      std::sort(w5.begin(), w5.end());
      std::sort(w3.begin(), w3.end());
      INFO("code " << code << " coordinate " << c);
      REQUIRE(f(c, 2) == w5[2]);
      REQUIRE(f(c, 1) == w3[1]);
      REQUIRE(f(c, 0) == raw(c, 0));
    }
  }
}

TEST_CASE("the median filter is the median of its window, short and long") {
  // Pseudo-random values against a sorted copy of each window (the filter sorts short windows by
  // insertion and selects in long ones).
  Eigen::Matrix3Xd raw(3, 40);
  std::uint32_t x = 12345;
  for (Eigen::Index j = 0; j < raw.cols(); ++j) {
    for (int c = 0; c < 3; ++c) {
      x = x * 1664525U + 1013904223U;
      raw(c, j) = double(x >> 8) / double(1U << 24);
    }
  }
  for (const int w : {3, 5, 15, 17, 21}) {
    CAPTURE(w);
    const auto f = scrubplan::detail::median_filter(raw, w);
    for (Eigen::Index j = 0; j < raw.cols(); ++j) {
      const Eigen::Index r = std::min<Eigen::Index>({w / 2, j, raw.cols() - 1 - j});
      for (int c = 0; c < 3; ++c) {
        std::vector<double> win;
        for (Eigen::Index k = j - r; k <= j + r; ++k) win.push_back(raw(c, k));
        std::sort(win.begin(), win.end());
        CHECK(f(c, j) == win[win.size() / 2]);
      }
    }
  }
}

TEST_CASE("ScanLineExtractor gives extract_scan_lines' lines one at a time") {
  const auto scene = scrubplan::test::ray_cast(camera(), kBack);
  auto region = scrubplan::region_from_rect(scene.cloud, {60, 40, 260, 200});
  for (std::size_t u = 63; u < 320; ++u) region.mask[40 * 320 + u] = 0;  // line 0 too short
  region.update();
  scrubplan::ScanLineOptions<double> o;
  o.lines = 5;
  o.serpentine = true;
  const auto all = scrubplan::extract_scan_lines(scene.cloud, region, o);
  scrubplan::ScanLineExtractor<double> x(scene.cloud, region, o);
  CHECK(x.levels().size() == 5);
  // The first next() passes the dropped level and returns the first kept line.
  auto first = x.next();
  REQUIRE(first);
  CHECK(x.dropped().size() == 1);
  CHECK(x.kept() == 1);
  CHECK_FALSE(x.done());
  std::vector<scrubplan::ScanLine<double>> lines{*first};
  while (auto l = x.next()) lines.push_back(*l);
  CHECK(x.done());
  CHECK_FALSE(x.next());
  REQUIRE(lines.size() == all.lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    CHECK(lines[i].index == i);
    CHECK(lines[i].level == all.lines[i].level);
    CHECK(lines[i].reversed == all.lines[i].reversed);
    CHECK(lines[i].data == all.lines[i].data);
    CHECK(lines[i].samples.samples.size() == all.lines[i].samples.samples.size());
  }
}

TEST_CASE(
    "ScanLineExtractor over AutoRegionRows fills the rows it reads and gives the same lines") {
  auto scene = scrubplan::test::ray_cast(camera(), kBack);
  scrubplan::test::add_noise_and_holes(scene.cloud, 0.0005, 0.002, 3);
  for (const auto orientation :
       {scrubplan::LineOrientation::image_rows, scrubplan::LineOrientation::horizontal}) {
    for (const int stride : {1, 4}) {
      CAPTURE(int(orientation), stride);
      scrubplan::AutoRegionOptions<double> ao;
      ao.stride = stride;
      const auto ref = scrubplan::auto_region(scene.cloud, ao);
      INFO(ref.message);
      REQUIRE(ref.region);
      scrubplan::ScanLineOptions<double> o;
      o.lines = 6;
      o.serpentine = true;
      o.orientation = orientation;
      // Horizontal: z up (−y of the camera).
      o.frame_T_camera = Eigen::Isometry3d(Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()));
      const auto all = scrubplan::extract_scan_lines(scene.cloud, *ref.region, o);
      REQUIRE(all.lines.size() >= 4);
      scrubplan::AutoRegionRows<double> rows(scene.cloud, ao);
      scrubplan::ScanLineExtractor<double> x(scene.cloud, rows, o);
      auto first = x.next();
      REQUIRE(first);
      // Image rows: line 0 has read its own row only (and the region's first and last row).
      const bool by_rows = orientation == scrubplan::LineOrientation::image_rows;
      CHECK(rows.complete() == !by_rows);
      if (by_rows) CHECK(rows.mask().count < ref.region->count);
      std::vector<scrubplan::ScanLine<double>> lines{*first};
      while (auto l = x.next()) lines.push_back(*l);
      REQUIRE(lines.size() == all.lines.size());
      for (std::size_t i = 0; i < lines.size(); ++i) {
        CHECK(lines[i].level == all.lines[i].level);
        CHECK(lines[i].reversed == all.lines[i].reversed);
        CHECK(lines[i].raw == all.lines[i].raw);
        CHECK(lines[i].data == all.lines[i].data);
        REQUIRE(lines[i].samples.samples.size() == all.lines[i].samples.samples.size());
        CHECK(lines[i].samples.samples.back().point == all.lines[i].samples.samples.back().point);
      }
      CHECK(x.dropped().size() == all.dropped.size());
      // What the rows read equals the complete region there; filling the rest gives it all.
      const auto done = rows.take();
      CHECK(done.mask == ref.region->mask);
      CHECK(done.count == ref.region->count);
    }
  }
  // No region: misuse.
  scrubplan::PointCloud<double> empty(32, 24);
  for (auto& p : empty.points) p.setConstant(std::numeric_limits<double>::quiet_NaN());
  scrubplan::AutoRegionRows<double> none(empty);
  CHECK_THROWS_AS(scrubplan::ScanLineExtractor<double>(empty, none), scrubplan::Error);
}

TEST_CASE("scan lines from a DepthView are those of its deprojected cloud, bit for bit") {
  // The analytic back quantized to 0.1 mm, as a depth camera delivers it.
  const auto K = camera();
  const auto scene = scrubplan::test::ray_cast(K, kBack);
  scrubplan::DepthImage image{K.width, K.height, std::vector<std::uint16_t>(K.width * K.height, 0)};
  for (std::size_t i = 0; i < image.data.size(); ++i) {
    if (scene.cloud.valid(i))
      image.data[i] = std::uint16_t(std::lround(scene.cloud.points[i].z() / 1e-4));
  }
  const scrubplan::DepthView<double> view(image, K, 1e-4);
  const auto cloud = scrubplan::deproject(image, K, 1e-4);
  const auto region = scrubplan::region_from_rect(cloud, {60, 40, 260, 200});
  REQUIRE(region.count > 20000);
  Eigen::Isometry3d base_T_camera = Eigen::Isometry3d::Identity();
  base_T_camera.linear() = Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()).matrix();
  for (const auto orientation :
       {scrubplan::LineOrientation::image_rows, scrubplan::LineOrientation::horizontal}) {
    CAPTURE(int(orientation));
    scrubplan::ScanLineOptions<double> o;
    o.lines = 7;
    o.serpentine = true;
    o.orientation = orientation;
    o.frame_T_camera = base_T_camera;
    const auto a = scrubplan::extract_scan_lines(view, region, o);
    const auto b = scrubplan::extract_scan_lines(cloud, region, o);
    REQUIRE(a.lines.size() == 7);
    REQUIRE(b.lines.size() == a.lines.size());
    CHECK(a.dropped.size() == b.dropped.size());
    for (std::size_t i = 0; i < a.lines.size(); ++i) {
      const auto &x = a.lines[i], &y = b.lines[i];
      CHECK(x.level == y.level);
      CHECK(x.reversed == y.reversed);
      CHECK(x.raw == y.raw);
      CHECK(x.data == y.data);
      REQUIRE(x.samples.samples.size() == y.samples.samples.size());
      for (std::size_t k = 0; k < x.samples.samples.size(); ++k) {
        CHECK(x.samples.samples[k].point == y.samples.samples[k].point);
        CHECK(x.samples.samples[k].s == y.samples.samples[k].s);
      }
      CHECK(x.error.max == y.error.max);
    }
  }
}

TEST_CASE("the sample budget stops extraction before the lines pass it") {
  const auto scene = scrubplan::test::ray_cast(camera(), kBack);
  const auto region = scrubplan::region_from_rect(scene.cloud, {60, 40, 260, 200});
  scrubplan::ScanLineOptions<double> o;
  o.lines = 8;
  const auto all = scrubplan::extract_scan_lines(scene.cloud, region, o);
  REQUIRE(all.lines.size() == 8);
  REQUIRE(all.too_many_samples.empty());
  const std::size_t first_two =
      all.lines[0].samples.samples.size() + all.lines[1].samples.samples.size();
  // A budget of the first two lines and half the third: two lines kept, then a stop that says
  // so; the count kept is never above the budget.
  o.max_samples = first_two + all.lines[2].samples.samples.size() / 2;
  const auto some = scrubplan::extract_scan_lines(scene.cloud, region, o);
  CHECK(some.lines.size() == 2);
  CHECK(some.samples() == first_two);
  CHECK(some.samples() <= o.max_samples);
  CHECK_THAT(some.too_many_samples,
             Catch::Contains("too many samples: " + std::to_string(first_two) + " on 2 line(s)") &&
                 Catch::Contains("pass the maximum of " + std::to_string(o.max_samples)));
  // Exactly the samples of all the lines: every line kept.
  o.max_samples = all.samples();
  CHECK(scrubplan::extract_scan_lines(scene.cloud, region, o).lines.size() == 8);
}
