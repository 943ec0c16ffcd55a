// Tests of scrubplan/surface/camera.hpp: projection round trips and deprojection of depth images.
#include "scrubplan/surface/camera.hpp"

#include <catch2/catch.hpp>
#include <random>

TEST_CASE("project inverts deproject, points behind the camera do not project") {
  const auto K = scrubplan::PinholeIntrinsics<double>::d435_like();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(-50, 700), Z(0.2, 3);
  for (int i = 0; i < 1000; ++i) {
    const double u = U(rng), v = U(rng), z = Z(rng);
    const auto p = K.deproject(u, v, z);
    CHECK(p.z() == z);
    const auto uv = K.project(p);
    REQUIRE(uv);
    CHECK((*uv)(0) == Approx(u).margin(1e-9));
    CHECK((*uv)(1) == Approx(v).margin(1e-9));
  }
  CHECK_FALSE(K.project(Eigen::Vector3d(0, 0, -1)));
  CHECK_FALSE(K.project(Eigen::Vector3d(0, 0, 0)));
  CHECK_FALSE(K.project(Eigen::Vector3d(std::nan(""), 0, 1)));
}

TEST_CASE("deproject turns raw depth into an organized cloud, 0 into NaN") {
  scrubplan::PinholeIntrinsics<double> K{4, 3, 525, 525, 320, 240};
  scrubplan::DepthImage im{4, 3, std::vector<std::uint16_t>(12, 0)};
  im.data[1 * 4 + 2] = 1500;  // (u, v) = (2, 1)
  const auto c = scrubplan::deproject(im, K, 0.001);
  CHECK(c.valid_count() == 1);
  const Eigen::Vector3d p = c.at(2, 1);
  CHECK(p.z() == Approx(1.5));
  CHECK(p.x() == Approx((2 - 320.0) * 1.5 / 525));
  CHECK(p.y() == Approx((1 - 240.0) * 1.5 / 525));
  CHECK_FALSE(c.valid(0));
  CHECK(im.at(2, 1) == 1500);
  CHECK_THROWS_AS(im.at(4, 0), scrubplan::Error);
  CHECK_THROWS_AS(scrubplan::deproject(im, K, 0.0), scrubplan::Error);
  K.width = 5;
  CHECK_THROWS_AS(scrubplan::deproject(im, K, 0.001), scrubplan::Error);
  K.width = 4;
  K.fx = 0;
  CHECK_THROWS_AS(scrubplan::deproject(im, K, 0.001), scrubplan::Error);
}

TEST_CASE("organize puts points back on their pixels, the nearest wins") {
  scrubplan::PinholeIntrinsics<double> K{8, 6, 100, 100, 3.5, 2.5};
  scrubplan::PointCloud<double> flat;
  flat.points = {K.deproject(2, 1, 0.5),
                 K.deproject(7, 5, 1.0),
                 K.deproject(2, 1, 0.4),
                 K.deproject(2.3, 1.2, 0.6),
                 Eigen::Vector3d(0, 0, -1),
                 K.deproject(20, 1, 1),
                 Eigen::Vector3d::Constant(std::nan(""))};
  flat.width = flat.points.size();
  flat.height = 1;
  std::size_t dropped = 0;
  const auto c = scrubplan::organize(flat, K, &dropped);
  CHECK(c.organized());
  CHECK(c.valid_count() == 2);
  CHECK(c.at(2, 1).z() == Approx(0.4));  // nearest of three on pixel (2, 1)
  CHECK(c.at(7, 5).z() == Approx(1.0));
  CHECK(dropped == 4);  // two hidden, one behind, one outside (NaN is not counted)
}

TEST_CASE("estimate_intrinsics recovers the camera of a deprojected cloud") {
  scrubplan::PinholeIntrinsics<double> K{64, 48, 525, 530, 31.5, 24.25};
  scrubplan::DepthImage im{64, 48, std::vector<std::uint16_t>(64 * 48, 0)};
  for (std::size_t i = 0; i < im.data.size(); ++i) {
    im.data[i] = static_cast<std::uint16_t>(i % 5 == 0 ? 0 : 700 + (i * 37) % 900);
  }
  const auto c = scrubplan::deproject(im, K, 0.001);
  const auto e = scrubplan::estimate_intrinsics(c);
  REQUIRE(e);
  CHECK(e->width == 64);
  CHECK(e->fx == Approx(525).epsilon(1e-9));
  CHECK(e->fy == Approx(530).epsilon(1e-9));
  CHECK(e->cx == Approx(31.5).epsilon(1e-9));
  CHECK(e->cy == Approx(24.25).epsilon(1e-9));
  // A cloud that is not a pinhole grid is refused.
  auto shuffled = c;
  std::swap(shuffled.points[1], shuffled.points[47 * 64 + 60]);
  std::swap(shuffled.points[2], shuffled.points[40 * 64 + 3]);
  CHECK_FALSE(scrubplan::estimate_intrinsics(shuffled, 0.05));
  CHECK_FALSE(scrubplan::estimate_intrinsics(scrubplan::PointCloud<double>(8, 6)));
}

TEST_CASE("DepthView reads a depth image as deproject's cloud, to the bit, without making it") {
  const scrubplan::PinholeIntrinsics<double> K{64, 48, 525, 530, 31.5, 24.25};
  scrubplan::DepthImage im{64, 48, std::vector<std::uint16_t>(64 * 48, 0)};
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> D(0, 4000);
  for (auto& d : im.data) d = std::uint16_t(D(rng) < 300 ? 0 : D(rng) + 1);
  const double scale = 0.00025;
  const scrubplan::DepthView<double> view(im, K, scale);
  const auto cloud = scrubplan::deproject(im, K, scale);
  CHECK(view.width == 64);
  CHECK(view.height == 48);
  CHECK(view.size() == cloud.size());
  CHECK(view.organized());
  std::size_t invalid = 0;
  for (std::size_t v = 0; v < 48; ++v) {
    for (std::size_t u = 0; u < 64; ++u) {
      const std::size_t i = v * 64 + u;
      const Eigen::Vector3d p = view.point(u, v), q = cloud.points[i];
      CHECK(view.valid(i) == cloud.valid(i));
      if (!cloud.valid(i)) {
        ++invalid;
        CHECK(std::isnan(p.x()));
        CHECK(std::isnan(p.y()));
        CHECK(std::isnan(view.z(i)));
        continue;
      }
      // Bit for bit, and the pinhole model itself (an independent formula, to rounding).
      CHECK(p.x() == q.x());
      CHECK(p.y() == q.y());
      CHECK(p.z() == q.z());
      CHECK(view.z(i) == q.z());
      const double z = im.data[i] * scale;
      CHECK(p.x() == Approx((double(u) - 31.5) * z / 525).margin(1e-15));
      CHECK(p.y() == Approx((double(v) - 24.25) * z / 530).margin(1e-15));
    }
  }
  CHECK(invalid > 100);
  CHECK(view.ray_x(0) == (0 - 31.5) / 525);
  // Float views deproject in float, as deproject<float> does.
  const scrubplan::PinholeIntrinsics<float> Kf{64, 48, 525, 530, 31.5f, 24.25f};
  const scrubplan::DepthView<float> fview(im, Kf, 0.00025f);
  const auto fcloud = scrubplan::deproject(im, Kf, 0.00025f);
  CHECK(fview.point(10, 20).x() == fcloud.at(10, 20).x());
  // Bad frames are errors, as deproject's.
  auto bad = K;
  bad.width = 65;
  CHECK_THROWS_AS(scrubplan::DepthView<double>(im, bad, scale), scrubplan::Error);
  CHECK_THROWS_AS(scrubplan::DepthView<double>(im, K, 0.0), scrubplan::Error);
  CHECK_THROWS_AS(scrubplan::DepthView<double>(im, K, std::nan("")), scrubplan::Error);
  scrubplan::DepthImage short_image{64, 48, std::vector<std::uint16_t>(10, 0)};
  CHECK_THROWS_AS(scrubplan::DepthView<double>(short_image, K, scale), scrubplan::Error);
}
