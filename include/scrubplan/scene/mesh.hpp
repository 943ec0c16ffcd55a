// scrubplan/scene/mesh.hpp — triangle meshes (the ground-truth surfaces the virtual camera
// renders).
//
// Vertices in metres. Triangles are counter-clockwise seen from outside, so the cross product
// (b − a) × (c − a) points outward.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "scrubplan/error.hpp"

namespace scrubplan {

template <typename Scalar = double>
struct TriangleMesh {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  using Triangle = std::array<std::uint32_t, 3>;

  std::vector<Point> vertices;
  std::vector<Triangle> triangles;

  std::size_t vertex_count() const { return vertices.size(); }
  std::size_t triangle_count() const { return triangles.size(); }

  /// (b − a) × (c − a) of triangle t: outward, with length twice the area.
  Point area_normal(std::size_t t) const {
    const Triangle& tri = triangles[t];
    const Point& a = vertices[tri[0]];
    return (vertices[tri[1]] - a).cross(vertices[tri[2]] - a);
  }
  /// Unit outward normal of triangle t (zero for a degenerate triangle).
  Point face_normal(std::size_t t) const {
    const Point n = area_normal(t);
    const Scalar len = n.norm();
    return len > Scalar(0) ? Point(n / len) : Point(Point::Zero());
  }

  /// Area-weighted unit vertex normals (zero for a vertex on no non-degenerate triangle).
  std::vector<Point> vertex_normals() const {
    std::vector<Point> acc(vertices.size(), Point::Zero());
    for (std::size_t t = 0; t < triangles.size(); ++t) {
      const Point n = area_normal(t);
      for (std::uint32_t i : triangles[t]) acc[i] += n;
    }
    for (Point& n : acc) {
      const Scalar len = n.norm();
      if (len > Scalar(0)) n /= len;
    }
    return acc;
  }

  /// Throws scrubplan::Error if a triangle indexes past the vertices.
  void check() const {
    for (std::size_t t = 0; t < triangles.size(); ++t) {
      for (std::uint32_t i : triangles[t]) {
        detail::require(i < vertices.size(), "TriangleMesh: triangle ", t, " uses vertex ", i,
                        " of ", vertices.size());
      }
    }
  }

  /// Applies `T` (a rigid or scaling transform) to every vertex.
  template <int Mode>
  void transform(const Eigen::Transform<Scalar, 3, Mode>& T) {
    for (Point& p : vertices) p = T * p;
  }
};

}  // namespace scrubplan
