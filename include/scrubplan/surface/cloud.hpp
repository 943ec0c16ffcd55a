// scrubplan/surface/cloud.hpp — point clouds: organized (a W × H image of points) or unorganized.
//
// Points are in metres in the frame their name says (a cloud from a camera is `camera_p`:
// optical frame, +x right, +y down, +z forward). An invalid pixel of an organized cloud is a
// point whose coordinates are NaN, as in PCL; unorganized clouds may hold NaN points too (they
// are skipped by every consumer). Normals, when present, are unit vectors, one per point (NaN
// where unknown).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include "scrubplan/error.hpp"

namespace scrubplan {

template <typename Scalar = double>
struct PointCloud {
  using Point = Eigen::Matrix<Scalar, 3, 1>;

  /// Columns (image width) of an organized cloud; the point count of an unorganized one.
  std::size_t width = 0;
  /// Rows (image height); 1 for an unorganized cloud (the PCL convention).
  std::size_t height = 0;
  /// Row-major: the point of pixel (u, v) is points[v * width + u]. NaN = invalid.
  std::vector<Point> points;
  /// Empty, or one unit normal per point (NaN where unknown).
  std::vector<Point> normals;

  PointCloud() = default;
  /// An organized cloud of `w` × `h` invalid points.
  PointCloud(std::size_t w, std::size_t h)
      : width(w), height(h), points(w * h, Point::Constant(quiet_nan())) {}
  /// An unorganized cloud over `pts`.
  explicit PointCloud(std::vector<Point> pts)
      : width(pts.size()), height(1), points(std::move(pts)) {}

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool organized() const { return height > 1; }
  bool has_normals() const { return !normals.empty(); }

  /// The point of pixel (u, v) (column, row). @throws scrubplan::Error outside the image.
  const Point& at(std::size_t u, std::size_t v) const {
    detail::require(u < width && v < height, "PointCloud::at(", u, ", ", v, ") outside ", width,
                    " x ", height);
    return points[v * width + u];
  }
  Point& at(std::size_t u, std::size_t v) {
    detail::require(u < width && v < height, "PointCloud::at(", u, ", ", v, ") outside ", width,
                    " x ", height);
    return points[v * width + u];
  }

  /// The point of pixel (u, v), unchecked (at() checks): the access the organized-cloud
  /// algorithms share with DepthView.
  const Point& point(std::size_t u, std::size_t v) const { return points[v * width + u]; }
  /// The depth (z) of point i.
  Scalar z(std::size_t i) const { return points[i].z(); }

  /// True when all three coordinates of point i are finite.
  bool valid(std::size_t i) const { return is_valid(points[i]); }
  static bool is_valid(const Point& p) {
    return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z());
  }
  /// Number of valid points.
  std::size_t valid_count() const {
    std::size_t n = 0;
    for (const Point& p : points) n += is_valid(p) ? 1U : 0U;
    return n;
  }

  /// Throws scrubplan::Error unless width·height == size() and normals are empty or sized.
  void check() const {
    detail::require(width * height == points.size(), "PointCloud: width ", width, " x height ",
                    height, " != ", points.size(), " points");
    detail::require(normals.empty() || normals.size() == points.size(),
                    "PointCloud: ", normals.size(), " normals for ", points.size(), " points");
  }

  /// The same cloud in another scalar type.
  template <typename Other>
  PointCloud<Other> cast() const {
    PointCloud<Other> out;
    out.width = width;
    out.height = height;
    out.points.reserve(points.size());
    for (const Point& p : points) out.points.push_back(p.template cast<Other>());
    out.normals.reserve(normals.size());
    for (const Point& n : normals) out.normals.push_back(n.template cast<Other>());
    return out;
  }

  static constexpr Scalar quiet_nan() { return std::numeric_limits<Scalar>::quiet_NaN(); }
};

}  // namespace scrubplan
