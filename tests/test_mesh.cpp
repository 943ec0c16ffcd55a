// Tests of scrubplan/scene/mesh.hpp: outward normals, areas and vertex normals on a closed cube.
#include "scrubplan/scene/mesh.hpp"

#include <catch2/catch.hpp>

namespace {

// The unit cube [0,1]³ as 12 CCW-from-outside triangles.
scrubplan::TriangleMesh<double> cube() {
  scrubplan::TriangleMesh<double> m;
  for (int i = 0; i < 8; ++i) m.vertices.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  const std::uint32_t quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                     {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.triangles.push_back({q[0], q[1], q[2]});
    m.triangles.push_back({q[0], q[2], q[3]});
  }
  return m;
}

}  // namespace

TEST_CASE("face normals of a closed CCW cube point outward, areas sum to 6") {
  const auto m = cube();
  m.check();
  double area = 0, volume = 0;
  const Eigen::Vector3d centre(0.5, 0.5, 0.5);
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    const Eigen::Vector3d n = m.face_normal(t);
    const Eigen::Vector3d a = m.vertices[m.triangles[t][0]];
    CHECK(n.dot(a - centre) > 0);
    area += 0.5 * m.area_normal(t).norm();
    volume += a.dot(m.area_normal(t)) / 6.0;  // divergence theorem
  }
  CHECK(area == Approx(6.0));
  CHECK(volume == Approx(1.0));
  const auto vn = m.vertex_normals();
  CHECK((vn[7] - Eigen::Vector3d(1, 1, 1).normalized()).norm() < 0.2);  // corner: between faces
  CHECK(vn[0].dot(Eigen::Vector3d(-1, -1, -1)) > 0);
}

TEST_CASE("transform moves vertices, a bad index is misuse, degenerate faces have no normal") {
  auto m = cube();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() << 1, 2, 3;
  m.transform(T);
  CHECK(m.vertices[7] == Eigen::Vector3d(2, 3, 4));
  m.triangles.push_back({0, 0, 1});
  CHECK(m.face_normal(m.triangle_count() - 1).isZero());
  m.triangles.push_back({0, 1, 8});
  CHECK_THROWS_AS(m.check(), scrubplan::Error);
}
