// Tests of scrubplan/scene/subdivision.hpp against truth that does not come from the
// implementation: Euler counts (V + E vertices, 4F triangles), hand-computed Loop masks on an
// octahedron, the closed-form limit of a vertex (octahedron corner → (1/2, 0, 0)), convergence of
// volume, area and dihedral angles on an icosahedron, exact reproduction of a regular planar grid
// (affine invariance) with straight boundaries kept straight, the crease rule on a non-manifold
// edge, misuse, and the MakeHuman body (counts, outward, volume, smoothing of the back).
#include "scrubplan/scene/subdivision.hpp"

#include <algorithm>
#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "scrubplan/io/obj.hpp"

using scrubplan::loop_limit_positions;
using scrubplan::loop_subdivide;
using scrubplan::TriangleMesh;

namespace {

template <typename Scalar>
using Vec3 = Eigen::Matrix<Scalar, 3, 1>;

template <typename Scalar>
TriangleMesh<Scalar> octahedron() {
  TriangleMesh<Scalar> m;
  m.vertices = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  // CCW seen from outside: (x, y, z) octant by octant.
  for (std::uint32_t sx : {0u, 1u}) {
    for (std::uint32_t sy : {2u, 3u}) {
      for (std::uint32_t sz : {4u, 5u}) {
        const bool flip = (sx == 1) != (sy == 3) != (sz == 5);
        m.triangles.push_back(flip ? std::array<std::uint32_t, 3>{sx, sz, sy}
                                   : std::array<std::uint32_t, 3>{sx, sy, sz});
      }
    }
  }
  return m;
}

template <typename Scalar>
TriangleMesh<Scalar> icosahedron() {
  TriangleMesh<Scalar> m;
  const double p = (1 + std::sqrt(5.0)) / 2;
  const double raw[12][3] = {{-1, p, 0}, {1, p, 0}, {-1, -p, 0}, {1, -p, 0},
                             {0, -1, p}, {0, 1, p}, {0, -1, -p}, {0, 1, -p},
                             {p, 0, -1}, {p, 0, 1}, {-p, 0, -1}, {-p, 0, 1}};
  for (const auto& r : raw) {
    m.vertices.push_back(Vec3<double>(r[0], r[1], r[2]).normalized().template cast<Scalar>());
  }
  m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                 {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                 {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                 {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  return m;
}

template <typename Scalar>
double signed_volume(const TriangleMesh<Scalar>& m) {
  double v = 0;
  for (const auto& t : m.triangles) {
    const Vec3<double> a = m.vertices[t[0]].template cast<double>();
    const Vec3<double> b = m.vertices[t[1]].template cast<double>();
    const Vec3<double> c = m.vertices[t[2]].template cast<double>();
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

template <typename Scalar>
double area(const TriangleMesh<Scalar>& m) {
  double s = 0;
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    s += 0.5 * m.area_normal(t).template cast<double>().norm();
  }
  return s;
}

/// Edge → triangles using it, built independently of the library (a sorted vector of keys).
template <typename Scalar>
std::vector<std::pair<std::uint64_t, std::uint32_t>> edge_table(const TriangleMesh<Scalar>& m) {
  std::vector<std::pair<std::uint64_t, std::uint32_t>> he;
  he.reserve(3 * m.triangle_count());
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t a = m.triangles[t][k];
      const std::uint64_t b = m.triangles[t][(k + 1) % 3];
      he.emplace_back(std::min(a, b) << 32 | std::max(a, b), static_cast<std::uint32_t>(t));
    }
  }
  std::sort(he.begin(), he.end());
  return he;
}

template <typename Scalar>
std::size_t edge_count(const TriangleMesh<Scalar>& m) {
  const auto he = edge_table(m);
  std::size_t n = 0;
  for (std::size_t i = 0; i < he.size(); ++i) n += i == 0 || he[i].first != he[i - 1].first;
  return n;
}

/// Number of boundary edges (used by exactly one triangle).
template <typename Scalar>
std::size_t boundary_edge_count(const TriangleMesh<Scalar>& m) {
  const auto he = edge_table(m);
  std::size_t n = 0;
  for (std::size_t i = 0; i < he.size();) {
    std::size_t j = i;
    while (j < he.size() && he[j].first == he[i].first) ++j;
    n += j - i == 1;
    i = j;
  }
  return n;
}

/// Largest angle (rad) between the face normals of two triangles sharing an edge, over the
/// edges with exactly two triangles both accepted by `keep`.
template <typename Scalar, typename Keep>
double max_dihedral(const TriangleMesh<Scalar>& m, Keep keep) {
  const auto he = edge_table(m);
  double worst = 0;
  for (std::size_t i = 0; i + 1 < he.size(); ++i) {
    if (he[i].first != he[i + 1].first) continue;
    if (i + 2 < he.size() && he[i + 2].first == he[i].first) continue;
    if (i > 0 && he[i - 1].first == he[i].first) continue;
    const std::size_t s = he[i].second;
    const std::size_t t = he[i + 1].second;
    if (!keep(s) || !keep(t)) continue;
    const Vec3<double> ns = m.face_normal(s).template cast<double>();
    const Vec3<double> nt = m.face_normal(t).template cast<double>();
    worst = std::max(worst, std::atan2(ns.cross(nt).norm(), ns.dot(nt)));
  }
  return worst;
}

/// The distinct neighbours of vertex v.
template <typename Scalar>
std::set<std::uint32_t> neighbours(const TriangleMesh<Scalar>& m, std::uint32_t v) {
  std::set<std::uint32_t> out;
  for (const auto& t : m.triangles) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] == v) {
        out.insert(t[(k + 1) % 3]);
        out.insert(t[(k + 2) % 3]);
      }
    }
  }
  return out;
}

}  // namespace

TEST_CASE("Counts follow Euler (4F triangles and V + E vertices) and orientation is kept",
          "[subdivision]") {
  auto m = octahedron<double>();
  REQUIRE(signed_volume(m) == Approx(4.0 / 3.0));  // the octahedron winds outward
  for (int level = 0; level < 5; ++level) {
    const std::size_t V = m.vertex_count();
    const std::size_t F = m.triangle_count();
    const std::size_t E = edge_count(m);
    CHECK(F == 8u << (2 * level));
    CHECK(V + F == E + 2);  // closed genus 0
    CHECK(boundary_edge_count(m) == 0);
    const auto next = loop_subdivide(m);
    CHECK(next.triangle_count() == 4 * F);
    CHECK(next.vertex_count() == V + E);
    CHECK(signed_volume(next) > 0);
    // Every child triangle 4t + j faces the way its parent t faces.
    std::size_t agree = 0;
    for (std::size_t t = 0; t < next.triangle_count(); ++t) {
      agree += next.face_normal(t).dot(m.face_normal(t / 4)) > 0;
    }
    CHECK(agree == next.triangle_count());
    m = next;
  }
  // levels = 5 is five single levels.
  const auto five = loop_subdivide(octahedron<double>(), 5);
  CHECK(five.vertices == m.vertices);
  CHECK(five.triangles == m.triangles);
}

TEST_CASE("One level on the octahedron matches the hand-computed Loop masks", "[subdivision]") {
  const auto m = octahedron<double>();
  const auto s = loop_subdivide(m);
  REQUIRE(s.vertex_count() == 6 + 12);
  // Even vertex (1, 0, 0), valence 4: β = 3/32, its four neighbours sum to 0 → (1 − 4β) = 5/8.
  CHECK((s.vertices[0] - Eigen::Vector3d(0.625, 0, 0)).norm() < 1e-15);
  CHECK((s.vertices[5] - Eigen::Vector3d(0, 0, -0.625)).norm() < 1e-15);
  // Odd vertex of edge (+x, +y): 3/8 (x + y) + 1/8 (z − z) = (3/8, 3/8, 0). It is vertex 6 + the
  // rank of (0, 2) among the edges sorted by (lower, higher) end: (0,2) is the first edge.
  CHECK((s.vertices[6] - Eigen::Vector3d(0.375, 0.375, 0)).norm() < 1e-15);
  // Every odd vertex sits at 3/8 along two axes; the octahedron's symmetry is kept.
  for (std::size_t i = 6; i < s.vertex_count(); ++i) {
    const Eigen::Vector3d a = s.vertices[i].cwiseAbs();
    std::array<double, 3> c{a.x(), a.y(), a.z()};
    std::sort(c.begin(), c.end());
    CHECK(c[0] == 0.0);
    CHECK(c[1] == 0.375);
    CHECK(c[2] == 0.375);
  }
}

TEST_CASE("Valence 3 uses beta = 3/16 (tetrahedron vertex to v/4 and limit v/5)", "[subdivision]") {
  // A regular tetrahedron centred at 0: the three neighbours of v sum to −v. β = 3/16:
  // v' = (1 − 9/16) v + 3/16 (−v) = v/4; β' = 1/(3/(8β) + 3) = 1/5: v∞ = (2/5) v − v/5 = v/5.
  TriangleMesh<double> m;
  m.vertices = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  m.triangles = {{0, 1, 2}, {0, 3, 1}, {0, 2, 3}, {1, 3, 2}};
  REQUIRE(signed_volume(m) == Approx(8.0 / 3.0));
  const auto s = loop_subdivide(m);
  const auto lim = loop_limit_positions(m);
  for (std::uint32_t v = 0; v < 4; ++v) {
    CHECK((s.vertices[v] - m.vertices[v] / 4).norm() < 1e-15);
    CHECK((lim[v] - m.vertices[v] / 5).norm() < 1e-15);
  }
  // Edge (0, 1): 3/8 (v0 + v1) + 1/8 (v2 + v3) = 3/8 (2, 0, 0) + 1/8 (−2, 0, 0) = (1/2, 0, 0).
  CHECK((s.vertices[4] - Eigen::Vector3d(0.5, 0, 0)).norm() < 1e-15);
}

TEST_CASE("Vertices converge to the closed-form Loop limit", "[subdivision]") {
  // Valence-4 vertex (1, 0, 0): β = 3/32, β' = 1/(3/(8β) + n) = 1/8, neighbours sum to 0, so
  // v∞ = (1 − 4/8) v = (1/2, 0, 0). The odd vertex of edge (+x, +y) after one level is a regular
  // valence-6 vertex: β = 1/16, β' = 1/12, v∞ = v/2 + Σ/12 over its six neighbours.
  const auto m1 = loop_subdivide(octahedron<double>());
  const auto nb = neighbours(m1, 6);
  REQUIRE(nb.size() == 6);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (std::uint32_t j : nb) sum += m1.vertices[j];
  const Eigen::Vector3d odd_limit = 0.5 * m1.vertices[6] + sum / 12.0;
  const Eigen::Vector3d corner_limit(0.5, 0, 0);

  const auto limits = loop_limit_positions(m1);
  CHECK((limits[6] - odd_limit).norm() < 1e-15);
  CHECK((limits[0] - corner_limit).norm() < 1e-15);
  CHECK((loop_limit_positions(octahedron<double>())[0] - corner_limit).norm() < 1e-15);

  // Vertex i of a level is vertex i of the next, so the same index tracks the same point.
  auto m = m1;
  double prev_odd = (m.vertices[6] - odd_limit).norm();
  double prev_corner = (m.vertices[0] - corner_limit).norm();
  const double first_odd = prev_odd;
  for (int level = 2; level <= 9; ++level) {
    m = loop_subdivide(m);
    const double e_odd = (m.vertices[6] - odd_limit).norm();
    const double e_corner = (m.vertices[0] - corner_limit).norm();
    CHECK(e_odd < 0.5 * prev_odd);
    CHECK(e_corner < 0.5 * prev_corner);
    prev_odd = e_odd;
    prev_corner = e_corner;
  }
  CHECK(prev_odd < 1e-4 * first_odd);
  CHECK(prev_corner < 1e-4);
}

TEMPLATE_TEST_CASE("An icosahedron converges to a smooth closed surface", "[subdivision]", float,
                   double) {
  auto m = icosahedron<TestType>();
  std::vector<double> volume{signed_volume(m)}, surface{area(m)};
  std::vector<double> dihedral{max_dihedral(m, [](std::size_t) { return true; })};
  for (int level = 1; level <= 5; ++level) {
    m = loop_subdivide(m);
    volume.push_back(signed_volume(m));
    surface.push_back(area(m));
    dihedral.push_back(max_dihedral(m, [](std::size_t) { return true; }));
  }
  for (std::size_t k = 1; k < volume.size(); ++k) {
    INFO("level " << k << ": volume " << volume[k] << " area " << surface[k] << " max dihedral "
                  << dihedral[k]);
    CHECK(volume[k] > 0);
    CHECK(volume[k] < volume[k - 1]);  // approximating scheme: the surface shrinks inside
    CHECK(surface[k] < surface[k - 1]);
    CHECK(dihedral[k] < 0.65 * dihedral[k - 1]);  // 0.63, 0.58, 0.56, 0.56, 0.55
    if (k >= 2) {
      // Differences fall by about 4 (0.20, 0.23, 0.25, 0.25): second-order convergence.
      CHECK(volume[k - 1] - volume[k] < 0.3 * (volume[k - 2] - volume[k - 1]));
      CHECK(surface[k - 1] - surface[k] < 0.3 * (surface[k - 2] - surface[k - 1]));
    }
  }
  CHECK(dihedral.back() < dihedral.front() / 12);  // 41.8° → 2.65°
}

TEST_CASE("A regular planar grid subdivides to the regular grid with straight boundaries kept",
          "[subdivision]") {
  // An N × N square grid of spacing h, diagonals all one way (a regular valence-6 lattice in the
  // interior), placed on a tilted plane by a rigid motion.
  const int N = 8;
  const double h = 0.02;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())).toRotationMatrix();
  T.translation() << 0.3, -0.2, 0.9;
  TriangleMesh<double> m;
  const auto id = [N](int i, int j) { return static_cast<std::uint32_t>(j * (N + 1) + i); };
  for (int j = 0; j <= N; ++j) {
    for (int i = 0; i <= N; ++i) m.vertices.push_back(T * Eigen::Vector3d(i * h, j * h, 0));
  }
  for (int j = 0; j < N; ++j) {
    for (int i = 0; i < N; ++i) {
      m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  const auto local = [&T](const Eigen::Vector3d& p) { return Eigen::Vector3d(T.inverse() * p); };

  // Level 1: every vertex is on the grid of spacing h/2 where expected, but for the 4 corners.
  const auto s = loop_subdivide(m);
  const std::size_t V = m.vertex_count();
  REQUIRE(s.vertex_count() == V + edge_count(m));
  for (int j = 0; j <= N; ++j) {
    for (int i = 0; i <= N; ++i) {
      const std::uint32_t v = id(i, j);
      const bool corner = (i == 0 || i == N) && (j == 0 || j == N);
      if (!corner) {
        CHECK((s.vertices[v] - m.vertices[v]).norm() < 1e-14);
        continue;
      }
      // A corner is rounded: 3/4 v + 1/8 (its two boundary neighbours) = v + (a − v + b − v)/8.
      const Eigen::Vector3d a = local(m.vertices[id(i == 0 ? 1 : N - 1, j)]);
      const Eigen::Vector3d b = local(m.vertices[id(i, j == 0 ? 1 : N - 1)]);
      const Eigen::Vector3d c = local(m.vertices[v]);
      CHECK((local(s.vertices[v]) - (c + (a - c + b - c) / 8)).norm() < 1e-14);
    }
  }
  std::set<std::pair<long, long>> seen;
  for (std::size_t v = V; v < s.vertex_count(); ++v) {
    const Eigen::Vector3d q = local(s.vertices[v]) / (h / 2);
    const long qi = std::lround(q.x());
    const long qj = std::lround(q.y());
    CHECK(std::abs(q.x() - static_cast<double>(qi)) < 1e-12);
    CHECK(std::abs(q.y() - static_cast<double>(qj)) < 1e-12);
    CHECK((qi % 2 != 0 || qj % 2 != 0));  // an odd vertex is not on the coarse grid
    seen.insert({qi, qj});
  }
  CHECK(seen.size() == s.vertex_count() - V);  // all distinct: the fine grid exactly

  // Three more levels: still planar; the boundary away from the corners stays on its sides.
  auto f = s;
  for (int level = 2; level <= 4; ++level) {
    f = loop_subdivide(f);
    const auto he = edge_table(f);
    std::vector<bool> on_boundary(f.vertex_count(), false);
    for (std::size_t i = 0; i < he.size(); ++i) {
      const bool single = (i == 0 || he[i - 1].first != he[i].first) &&
                          (i + 1 == he.size() || he[i + 1].first != he[i].first);
      if (single) {
        on_boundary[he[i].first >> 32] = true;
        on_boundary[he[i].first & 0xffffffffu] = true;
      }
    }
    double off_plane = 0, off_side = 0;
    std::size_t checked = 0;
    for (std::size_t v = 0; v < f.vertex_count(); ++v) {
      const Eigen::Vector3d q = local(f.vertices[v]);
      off_plane = std::max(off_plane, std::abs(q.z()));
      if (!on_boundary[v]) continue;
      // Which side: the coordinate nearest 0 or N h; "away from the corners" = the other
      // coordinate in [h, (N − 1) h] (the B-spline pieces with four collinear control points).
      for (int axis = 0; axis < 2; ++axis) {
        const double along = q[1 - axis];
        const double across = q[axis];
        if (along < h - 1e-12 || along > (N - 1) * h + 1e-12) continue;
        const double d = std::min(std::abs(across), std::abs(across - N * h));
        if (d > 0.25 * h) continue;
        off_side = std::max(off_side, d);
        ++checked;
      }
    }
    INFO("level " << level);
    CHECK(off_plane < 1e-14);
    CHECK(off_side < 1e-14);
    CHECK(checked >= static_cast<std::size_t>(4 * (N - 2) << level));
  }
}

TEST_CASE("Non-manifold edges are creases (midpoints) and a vertex with 3+ crease edges stays",
          "[subdivision]") {
  // A "book" of three triangles on the edge (0, 1).
  TriangleMesh<double> m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -0.5, 0.8}, {0.5, -0.5, -0.8}};
  m.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  m.vertices.push_back({9, 9, 9});  // unused: kept where it is
  const auto s = loop_subdivide(m);
  REQUIRE(s.vertex_count() == 6 + 7);
  CHECK(s.triangle_count() == 12);
  // Edges in (lower, higher) order: (0,1) (0,2) (0,3) (0,4) (1,2) (1,3) (1,4).
  CHECK(s.vertices[6] == Eigen::Vector3d(0.5, 0, 0));
  CHECK((s.vertices[7] - Eigen::Vector3d(0.25, 0.5, 0)).norm() < 1e-15);
  CHECK((s.vertices[12] - Eigen::Vector3d(0.75, -0.25, -0.4)).norm() < 1e-15);
  CHECK(s.vertices[0] == m.vertices[0]);  // four crease edges: a corner
  CHECK(s.vertices[1] == m.vertices[1]);
  CHECK(s.vertices[5] == m.vertices[5]);
  // Apex 2 has two boundary edges: 3/4 v + 1/8 (v0 + v1).
  CHECK((s.vertices[2] - Eigen::Vector3d(0.5, 0.75, 0)).norm() < 1e-15);
  const auto lim = loop_limit_positions(m);
  CHECK((lim[2] - Eigen::Vector3d(0.5, 2.0 / 3.0, 0)).norm() < 1e-15);  // 2/3 v + 1/6 (v0 + v1)
  CHECK(lim[0] == m.vertices[0]);
}

TEST_CASE("Misuse throws scrubplan::Error and zero levels is a copy", "[subdivision]") {
  auto m = octahedron<float>();
  CHECK(loop_subdivide(m, 0).vertices == m.vertices);
  CHECK(loop_subdivide(m, 0).triangles == m.triangles);
  CHECK_THROWS_AS(loop_subdivide(m, -1), scrubplan::Error);
  auto bad = m;
  bad.triangles.push_back({0, 1, 6});
  CHECK_THROWS_AS(loop_subdivide(bad), scrubplan::Error);
  CHECK_THROWS_AS(loop_limit_positions(bad), scrubplan::Error);
  auto degenerate = m;
  degenerate.triangles.push_back({0, 2, 2});
  CHECK_THROWS_WITH(loop_subdivide(degenerate), Catch::Contains("triangle 8 repeats a vertex"));
}

TEST_CASE("MakeHuman body: 2 levels stay outward and keep the volume and smooth the back",
          "[subdivision][makehuman]") {
  scrubplan::io::ObjOptions opt;
  opt.scale = 0.1;
  opt.groups = {"body"};
  const auto r =
      scrubplan::io::read_obj(std::string(SCRUBPLAN_DATA_DIR) + "/makehuman/base.obj", opt);
  REQUIRE(r);
  const TriangleMesh<double>& m0 = r.value().mesh;
  REQUIRE(m0.triangle_count() == 26756);
  REQUIRE(m0.vertex_count() == 13380);
  const auto m1 = loop_subdivide(m0);
  const auto m2 = loop_subdivide(m0, 2);
  CHECK(m2.triangle_count() == 428096);
  CHECK(m2.vertex_count() == m1.vertex_count() + edge_count(m1));
  CHECK(m2.vertices == loop_subdivide(m1).vertices);

  const double v0 = signed_volume(m0), v1 = signed_volume(m1), v2 = signed_volume(m2);
  const auto b0 = boundary_edge_count(m0);
  INFO("volume " << v0 << " → " << v1 << " → " << v2 << " m³; boundary edges " << b0);
  CHECK(v0 == Approx(0.0549).margin(0.0005));
  CHECK(v2 > 0);
  CHECK(std::abs(v2 - v0) < 0.03 * v0);

  // The back: triangles whose corners all have y ∈ [0.07, 0.52] m and |x| < 0.13 m, facing −Z.
  const auto back = [](const TriangleMesh<double>& m) {
    return [&m](std::size_t t) {
      for (std::uint32_t i : m.triangles[t]) {
        const Eigen::Vector3d& p = m.vertices[i];
        if (p.y() < 0.07 || p.y() > 0.52 || std::abs(p.x()) >= 0.13) return false;
      }
      return m.face_normal(t).z() < -0.3;
    };
  };
  const double a0 = max_dihedral(m0, back(m0));
  const double a1 = max_dihedral(m1, back(m1));
  const double a2 = max_dihedral(m2, back(m2));
  INFO("max dihedral on the back: " << a0 * 180 / M_PI << "° → " << a1 * 180 / M_PI << "° → "
                                    << a2 * 180 / M_PI << "°");
  CHECK(a1 < a0);
  CHECK(a2 < a0 / 3);
  WARN("subdivision figures: volume "
       << v0 << " → " << v1 << " → " << v2 << " m³; boundary edges " << b0 << "; V "
       << m0.vertex_count() << " → " << m1.vertex_count() << " → " << m2.vertex_count()
       << "; max back dihedral " << a0 * 180 / M_PI << " → " << a1 * 180 / M_PI << " → "
       << a2 * 180 / M_PI << " deg");
}
