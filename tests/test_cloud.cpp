// Tests of scrubplan/surface/cloud.hpp: layout, validity, checks and casts.
#include "scrubplan/surface/cloud.hpp"

#include <catch2/catch.hpp>
#include <cmath>

TEST_CASE("an organized cloud is row-major with NaN for invalid pixels") {
  scrubplan::PointCloud<double> c(4, 3);
  CHECK(c.organized());
  CHECK(c.size() == 12);
  CHECK(c.valid_count() == 0);
  c.at(3, 2) = Eigen::Vector3d(1, 2, 3);
  CHECK(c.points[2 * 4 + 3] == Eigen::Vector3d(1, 2, 3));
  CHECK(c.valid(11));
  CHECK(c.valid_count() == 1);
  CHECK_THROWS_AS(c.at(4, 0), scrubplan::Error);
  CHECK_THROWS_AS(c.at(0, 3), scrubplan::Error);
  c.points[0] = Eigen::Vector3d(0, std::numeric_limits<double>::infinity(), 1);
  CHECK_FALSE(c.valid(0));
  c.check();
  c.normals.resize(5);
  CHECK_THROWS_AS(c.check(), scrubplan::Error);
  c.normals.clear();
  c.width = 5;
  CHECK_THROWS_AS(c.check(), scrubplan::Error);
}

TEST_CASE("unorganized clouds and casts keep values and NaN") {
  scrubplan::PointCloud<double> c(std::vector<Eigen::Vector3d>{{0.1, 0.2, 0.3}, {1, 2, 3}});
  CHECK_FALSE(c.organized());
  CHECK(c.width == 2);
  CHECK(c.height == 1);
  c.points.push_back(Eigen::Vector3d::Constant(std::nan("")));
  c.width = 3;
  c.normals = {{0, 0, 1}, {0, 1, 0}, {1, 0, 0}};
  const auto f = c.cast<float>();
  CHECK(f.width == 3);
  CHECK(f.points[0].x() == 0.1f);
  CHECK(std::isnan(f.points[2].z()));
  CHECK(f.normals[1] == Eigen::Vector3f(0, 1, 0));
  CHECK(f.valid_count() == 2);
}
