// Tests of scrubplan/scene/virtual_camera.hpp against independent truth: analytic ray–plane,
// ray–sphere and ray–box intersections, a brute-force per-pixel ray cast over all triangles,
// exact fill-rule cases (pixel centres exactly on shared edges and vertices), and the real
// MakeHuman mesh seen from the default back camera.
#include "scrubplan/scene/default_scene.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "support/tolerance.hpp"

using scrubplan::DepthRender;
using scrubplan::PinholeIntrinsics;
using scrubplan::RenderOptions;
using scrubplan::TriangleMesh;
using scrubplan::VirtualCamera;
namespace test = scrubplan::test;

namespace {

template <typename S>
using Vec3 = Eigen::Matrix<S, 3, 1>;
template <typename S>
using Iso = Eigen::Transform<S, 3, Eigen::Isometry>;

// Appends the quad (a, b, c, d) (CCW seen from outside) as two triangles.
template <typename S>
void add_quad(TriangleMesh<S>& m, std::uint32_t a, std::uint32_t b, std::uint32_t c,
              std::uint32_t d, bool other_diagonal = false) {
  if (other_diagonal) {
    m.triangles.push_back({a, b, d});
    m.triangles.push_back({b, c, d});
  } else {
    m.triangles.push_back({a, b, c});
    m.triangles.push_back({a, c, d});
  }
}

// The parallelogram origin + s·e1 + t·e2, s, t ∈ [0, 1], as an n1 × n2 grid of quads with
// alternating diagonals; outward normal along e1 × e2.
template <typename S>
TriangleMesh<S> grid(const Vec3<S>& origin, const Vec3<S>& e1, const Vec3<S>& e2, int n1, int n2) {
  TriangleMesh<S> m;
  for (int j = 0; j <= n2; ++j) {
    for (int i = 0; i <= n1; ++i) {
      m.vertices.push_back(origin + (S(i) / S(n1)) * e1 + (S(j) / S(n2)) * e2);
    }
  }
  const auto id = [&](int i, int j) { return static_cast<std::uint32_t>(j * (n1 + 1) + i); };
  for (int j = 0; j < n2; ++j) {
    for (int i = 0; i < n1; ++i) {
      add_quad(m, id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1), (i + j) % 2 == 1);
    }
  }
  return m;
}

template <typename S>
void append(TriangleMesh<S>& to, const TriangleMesh<S>& from) {
  const auto base = static_cast<std::uint32_t>(to.vertices.size());
  to.vertices.insert(to.vertices.end(), from.vertices.begin(), from.vertices.end());
  for (auto t : from.triangles) to.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
}

// A closed axis-aligned cube [−h, h]³ with each face an n × n grid, outward, then `T` applied.
TriangleMesh<double> cube(double h, int n, const Iso<double>& T) {
  TriangleMesh<double> m;
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign : {-1, 1}) {
      Vec3<double> c = Vec3<double>::Zero();
      c[axis] = sign * h;
      Vec3<double> a = Vec3<double>::Zero(), b = Vec3<double>::Zero();
      a[(axis + 1) % 3] = 2 * h;
      b[(axis + 2) % 3] = 2 * h;
      if (sign < 0) std::swap(a, b);  // keep a × b outward
      append(m, grid<double>(c - 0.5 * a - 0.5 * b, a, b, n, n));
    }
  }
  m.transform(T);
  return m;
}

// An icosphere: the icosahedron subdivided `level` times, vertices projected onto the sphere.
TriangleMesh<double> icosphere(const Vec3<double>& centre, double R, int level) {
  const double p = (1 + std::sqrt(5.0)) / 2;
  std::vector<Vec3<double>> v = {{-1, p, 0}, {1, p, 0}, {-1, -p, 0}, {1, -p, 0},
                                 {0, -1, p}, {0, 1, p}, {0, -1, -p}, {0, 1, -p},
                                 {p, 0, -1}, {p, 0, 1}, {-p, 0, -1}, {-p, 0, 1}};
  for (auto& x : v) x.normalize();
  std::vector<std::array<std::uint32_t, 3>> f = {
      {0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    const auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      const auto id = static_cast<std::uint32_t>(v.size() - 1);
      mid.emplace(key, id);
      return id;
    };
    std::vector<std::array<std::uint32_t, 3>> g;
    for (auto t : f) {
      const auto a = midpoint(t[0], t[1]), b = midpoint(t[1], t[2]), c = midpoint(t[2], t[0]);
      g.push_back({t[0], a, c});
      g.push_back({t[1], b, a});
      g.push_back({t[2], c, b});
      g.push_back({a, b, c});
    }
    f = g;
  }
  TriangleMesh<double> m;
  for (auto& x : v) m.vertices.push_back(centre + R * x);
  m.triangles = f;
  return m;
}

// Brute-force nearest hit of the ray t·d (t > 0) over all triangles (Möller–Trumbore, double),
// with the smallest barycentric coordinate of the hit (its distance to an edge).
struct BruteHit {
  int triangle = -1;
  double t = std::numeric_limits<double>::infinity();
  double min_bary = 0;
  double second_t = std::numeric_limits<double>::infinity();  // next hit, for near ties
};

BruteHit brute_cast(const TriangleMesh<double>& camera_mesh, const Vec3<double>& d, bool cull,
                    double tmin, double tmax) {
  BruteHit best;
  for (std::size_t k = 0; k < camera_mesh.triangles.size(); ++k) {
    const auto& tri = camera_mesh.triangles[k];
    const Vec3<double>& a = camera_mesh.vertices[tri[0]];
    const Vec3<double> e1 = camera_mesh.vertices[tri[1]] - a;
    const Vec3<double> e2 = camera_mesh.vertices[tri[2]] - a;
    const Vec3<double> n = e1.cross(e2);
    if (cull && n.dot(a) >= 0) continue;  // outward normal faces away from the camera
    const Vec3<double> pv = d.cross(e2);
    const double det = e1.dot(pv);
    if (det == 0) continue;
    const Vec3<double> tv = -a;
    const double b = tv.dot(pv) / det;
    const Vec3<double> qv = tv.cross(e1);
    const double c = d.dot(qv) / det;
    const double t = e2.dot(qv) / det;
    if (b < 0 || c < 0 || b + c > 1 || !(t >= tmin) || !(t <= tmax)) continue;
    if (t < best.t) {
      best.second_t = best.t;
      best.t = t;
      best.triangle = static_cast<int>(k);
      best.min_bary = std::min({b, c, 1 - b - c});
    } else if (t < best.second_t) {
      best.second_t = t;
    }
  }
  return best;
}

TriangleMesh<double> to_camera(TriangleMesh<double> m, const Iso<double>& mesh_T_camera) {
  m.transform(Iso<double>(mesh_T_camera.inverse()));
  return m;
}

template <typename S>
Vec3<S> ray(const PinholeIntrinsics<S>& K, std::size_t u, std::size_t v) {
  return {(S(u) - K.cx) / K.fx, (S(v) - K.cy) / K.fy, S(1)};
}

double angle(const Vec3<double>& a, const Vec3<double>& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// ---- test utility: a minimal OBJ reading of data/makehuman/base.obj (group `body` only) ------
// Only `v x y z` lines and the `f` lines of group `body` (quads `f a/t b/t c/t d/t`, 1-based),
// each quad split into (a, b, c), (a, c, d). This is NOT the library's OBJ reader (src/io/obj.cpp
// is another helper's work); it exists so this test can render the real mesh.
TriangleMesh<double> read_makehuman_body_for_test(const std::string& path, double scale) {
  std::ifstream in(path);
  REQUIRE(in.good());
  TriangleMesh<double> m;
  std::string line, group;
  while (std::getline(in, line)) {
    std::istringstream is(line);
    std::string tag;
    is >> tag;
    if (tag == "v") {
      double x, y, z;
      is >> x >> y >> z;
      m.vertices.emplace_back(scale * x, scale * y, scale * z);
    } else if (tag == "g") {
      is >> group;
    } else if (tag == "f" && group == "body") {
      std::vector<std::uint32_t> idx;
      std::string tok;
      while (is >> tok) idx.push_back(static_cast<std::uint32_t>(std::stoul(tok) - 1));
      for (std::size_t k = 1; k + 1 < idx.size(); ++k)
        m.triangles.push_back({idx[0], idx[k], idx[k + 1]});
    }
  }
  return m;
}

}  // namespace

TEMPLATE_TEST_CASE("A plane at a known pose renders its exact depth and normal", "[virtual_camera]",
                   float, double) {
  using S = TestType;
  // A 1.2 m × 0.9 m rectangle, tilted 25° about an oblique axis, centred 0.8 m ahead.
  const Eigen::Matrix3d Rp =
      Eigen::AngleAxisd(0.436, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()).toRotationMatrix();
  const Eigen::Vector3d centre(0.05, -0.03, 0.8);
  const Eigen::Vector3d e1 = Rp * Eigen::Vector3d(1.2, 0, 0), e2 = Rp * Eigen::Vector3d(0, -0.9, 0);
  const Eigen::Vector3d origin = centre - 0.5 * e1 - 0.5 * e2;
  const Eigen::Vector3d n = e1.cross(e2).normalized();  // outward; faces the camera (n_z < 0)
  REQUIRE(n.z() < 0);
  const auto mesh = grid<double>(origin, e1, e2, 12, 9);
  TriangleMesh<S> mesh_s;
  for (auto& v : mesh.vertices) mesh_s.vertices.push_back(v.cast<S>());
  mesh_s.triangles = mesh.triangles;

  const auto K = PinholeIntrinsics<S>::d435_like();
  RenderOptions<S> opt;
  opt.count_fragments = true;
  // The camera is not at the mesh origin: a pose with rotation and translation, and the
  // analytic truth computed in the camera frame.
  Iso<double> mesh_T_camera = Iso<double>::Identity();
  mesh_T_camera.linear() = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()).toRotationMatrix();
  mesh_T_camera.translation() = Eigen::Vector3d(0.01, 0.02, -0.05);
  const Iso<S> pose = mesh_T_camera.cast<S>();
  VirtualCamera<S> cam(mesh_s, K, opt);
  const DepthRender<S> r = cam.render(pose);

  const Iso<double> camera_T_mesh = mesh_T_camera.inverse();
  const Eigen::Vector3d c_o = camera_T_mesh * origin, c_e1 = camera_T_mesh.linear() * e1,
                        c_e2 = camera_T_mesh.linear() * e2, c_n = camera_T_mesh.linear() * n;
  const double rel_tol = std::is_same<S, double>::value ? 1e-9 : 2e-5;
  const double edge_tol = std::is_same<S, double>::value ? 1e-9 : 1e-4;
  const auto Kd = PinholeIntrinsics<double>::d435_like();
  double worst = 0;
  std::size_t hits = 0, skipped = 0;
  for (std::size_t v = 0; v < K.height; ++v) {
    for (std::size_t u = 0; u < K.width; ++u) {
      const std::size_t i = v * K.width + u;
      const Eigen::Vector3d d = ray(Kd, u, v);
      const double t = c_n.dot(c_o) / c_n.dot(d);
      const Eigen::Vector3d p = t * d - c_o;
      // Parallelogram coordinates of the analytic hit.
      Eigen::Matrix<double, 3, 2> E;
      E << c_e1, c_e2;
      const Eigen::Vector2d st = E.colPivHouseholderQr().solve(p);
      const double margin = std::min({st[0], 1 - st[0], st[1], 1 - st[1]});
      if (std::abs(margin) < edge_tol) {
        ++skipped;
        continue;
      }
      const bool inside = margin > 0;
      INFO("pixel " << u << ", " << v);
      REQUIRE(static_cast<bool>(r.valid[i]) == inside);
      if (!inside) {
        CHECK(r.triangle[i] == -1);
        continue;
      }
      ++hits;
      const auto& q = r.camera_p.points[i];
      worst = std::max(worst, std::abs(double(q.z()) - t) / t);
      CHECK(double(q.x()) == Approx((double(u) - Kd.cx) * double(q.z()) / Kd.fx).margin(rel_tol));
      CHECK(int(r.fragments[i]) == 1);
      CHECK_THAT(r.face_normals[i].template cast<double>().eval(), test::IsNear(c_n, rel_tol * 10));
      CHECK_THAT(r.smooth_normals[i].template cast<double>().eval(),
                 test::IsNear(c_n, rel_tol * 10));
    }
  }
  INFO("worst relative depth error " << worst << " over " << hits << " pixels, " << skipped
                                     << " on the boundary skipped");
  CHECK(worst <= rel_tol);
  CHECK(hits > 100000);
  CHECK(skipped < (std::is_same<S, double>::value ? 10U : 1000U));
}

TEMPLATE_TEST_CASE("Pixel centres exactly on shared edges and vertices are covered once",
                   "[virtual_camera]", float, double) {
  using S = TestType;
  // fx = 128, cx = 64, z = 1 or 2: every vertex projects exactly onto a pixel centre, so whole
  // rows and columns of pixel centres lie exactly on shared edges (the axis-aligned ones and the
  // diagonals) and on vertices shared by 4 or 8 triangles. Edge functions are exact here.
  PinholeIntrinsics<S> K{128, 128, 128, 128, 64, 64};
  for (S z : {S(1), S(2)}) {
    for (bool cull : {true, false}) {
      // Vertices at pixel coordinates 8 + 4i (i = 0..28): x = (8 + 4i − 64)·z/128.
      const S a = (8 - 64) * z / 128, b = (120 - 64) * z / 128;
      TriangleMesh<S> m;
      const int n = 28;
      for (int j = 0; j <= n; ++j) {
        for (int i = 0; i <= n; ++i) {
          m.vertices.emplace_back(a + (b - a) * S(i) / S(n), b - (b - a) * S(j) / S(n), z);
        }
      }
      // Rows go up (y decreasing): the outward normal e_x × (−e_y) = −z faces the camera.
      const auto id = [&](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
      for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) {
          add_quad(m, id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1), (i + j) % 2 == 1);
        }
      }
      REQUIRE(m.face_normal(0).z() < 0);
      RenderOptions<S> opt;
      opt.count_fragments = true;
      opt.cull_back_faces = cull;
      const auto r = scrubplan::render_depth(m, K, Iso<S>::Identity(), opt);
      std::size_t on_edges = 0;
      for (std::size_t v = 0; v < 128; ++v) {
        for (std::size_t u = 0; u < 128; ++u) {
          const std::size_t i = v * 128 + u;
          const bool interior = u > 8 && u < 120 && v > 8 && v < 120;
          const bool outside = u < 8 || u > 120 || v < 8 || v > 120;
          INFO("z " << z << " cull " << cull << " pixel " << u << ", " << v);
          if (interior) {
            REQUIRE(int(r.fragments[i]) == 1);
            REQUIRE(r.valid[i] == 1);
            CHECK(r.camera_p.points[i].z() == Approx(z).epsilon(1e-6));
            on_edges += (u % 4 == 0 || v % 4 == 0) ? 1U : 0U;
          } else if (outside) {
            REQUIRE(int(r.fragments[i]) == 0);
          } else {
            REQUIRE(int(r.fragments[i]) <= 1);  // the outer boundary: one side's tie-break
          }
        }
      }
      CHECK(on_edges > 5000);
    }
  }
}

TEST_CASE("A tessellated sphere renders within its tessellation bound", "[virtual_camera]") {
  const Eigen::Vector3d c(0.02, -0.01, 1.0);
  const double R = 0.3;
  const auto mesh = icosphere(c, R, 4);  // 5120 triangles
  // ρ_max: the largest circumradius; every triangle's plane is ≥ √(R² − ρ²) from the centre, so
  // the polyhedron lies between the spheres of radius R − δ and R, δ = R − √(R² − ρ_max²).
  double rho = 0;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    const auto& tri = mesh.triangles[t];
    const Eigen::Vector3d a = mesh.vertices[tri[0]], b = mesh.vertices[tri[1]],
                          cc = mesh.vertices[tri[2]];
    const double la = (b - cc).norm(), lb = (a - cc).norm(), lc = (a - b).norm();
    rho = std::max(rho, la * lb * lc / (2 * (b - a).cross(cc - a).norm()));
  }
  const double Ri = std::sqrt(R * R - rho * rho), delta = R - Ri;
  // The vertex normals' error against the radial direction bounds the smooth normals' error.
  const auto vn = mesh.vertex_normals();
  double vn_err = 0;
  for (std::size_t k = 0; k < vn.size(); ++k)
    vn_err = std::max(vn_err, angle(vn[k], mesh.vertices[k] - c));
  INFO("rho_max " << rho << " delta " << delta << " vertex normal error " << vn_err);

  const PinholeIntrinsics<double> K{320, 240, 300, 300, 159.5, 119.5};
  RenderOptions<double> opt;
  opt.count_fragments = true;
  const auto r = scrubplan::render_depth(mesh, K, Iso<double>::Identity(), opt);
  double face_sum = 0, smooth_sum = 0, face_max = 0, smooth_max = 0;
  std::size_t n = 0;
  for (std::size_t v = 0; v < K.height; ++v) {
    for (std::size_t u = 0; u < K.width; ++u) {
      const std::size_t i = v * K.width + u;
      const Eigen::Vector3d d = ray(K, u, v);
      // |t·d − c|² = r²: t = (b ∓ √(b² − |d|²(|c|² − r²))) / |d|², b = d·c.
      const double bb = d.dot(c), dd = d.squaredNorm();
      const auto enter = [&](double rr) {
        const double disc = bb * bb - dd * (c.squaredNorm() - rr * rr);
        return disc < 0 ? std::numeric_limits<double>::quiet_NaN() : (bb - std::sqrt(disc)) / dd;
      };
      const double t_outer = enter(R), t_inner = enter(Ri);
      INFO("pixel " << u << ", " << v);
      if (std::isnan(t_outer)) {
        REQUIRE(r.valid[i] == 0);
        continue;
      }
      if (std::isnan(t_inner)) continue;  // the silhouette band between the two spheres
      REQUIRE(r.valid[i] == 1);
      CHECK(int(r.fragments[i]) == 1);
      const Eigen::Vector3d p = r.camera_p.points[i];
      CHECK(p.z() >= t_outer - 1e-12);
      CHECK(p.z() <= t_inner + 1e-12);
      const double fe = angle(r.face_normals[i], p - c);
      const double se = angle(r.smooth_normals[i], p - c);
      CHECK(fe <= std::asin(rho / R) + 1e-9);
      CHECK(se <= std::asin(std::min(1.0, 2 * std::sin(vn_err / 2) * R / Ri)) + 1e-9);
      face_sum += fe;
      smooth_sum += se;
      face_max = std::max(face_max, fe);
      smooth_max = std::max(smooth_max, se);
      ++n;
    }
  }
  INFO("face normal error mean " << face_sum / double(n) << " max " << face_max << "; smooth mean "
                                 << smooth_sum / double(n) << " max " << smooth_max);
  CHECK(n > 20000);
  CHECK(smooth_sum < face_sum / 3);  // the smooth normals are the better surface normals
}

TEST_CASE("A cube seen at an edge: every centre ray that hits it is valid, once",
          "[virtual_camera]") {
  const double h = 0.2;
  Iso<double> mesh_T_cube = Iso<double>::Identity();
  mesh_T_cube.linear() = (Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitX()) *
                          Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitY()))
                             .toRotationMatrix();
  mesh_T_cube.translation() = Eigen::Vector3d(0.03, -0.02, 1.2);
  const auto mesh = cube(h, 3, mesh_T_cube);
  const PinholeIntrinsics<double> K{320, 240, 300, 300, 159.5, 119.5};
  const Iso<double> cube_T_camera = mesh_T_cube.inverse();

  for (bool cull : {true, false}) {
    RenderOptions<double> opt;
    opt.count_fragments = true;
    opt.cull_back_faces = cull;
    const auto r = scrubplan::render_depth(mesh, K, Iso<double>::Identity(), opt);
    std::size_t hits = 0, on_edge = 0;
    for (std::size_t v = 0; v < K.height; ++v) {
      for (std::size_t u = 0; u < K.width; ++u) {
        const std::size_t i = v * K.width + u;
        // Slab test in the cube frame.
        const Eigen::Vector3d o = cube_T_camera.translation();
        const Eigen::Vector3d d = cube_T_camera.linear() * ray(K, u, v);
        double t0 = -std::numeric_limits<double>::infinity(), t1 = -t0;
        int axis0 = -1;
        for (int k = 0; k < 3; ++k) {
          const double ta = (-h - o[k]) / d[k], tb = (h - o[k]) / d[k];
          if (std::min(ta, tb) > t0) {
            t0 = std::min(ta, tb);
            axis0 = k;
          }
          t1 = std::min(t1, std::max(ta, tb));
        }
        const bool hit = t0 <= t1 && t0 > 0;
        INFO("cull " << cull << " pixel " << u << ", " << v);
        if (hit) {
          const Eigen::Vector3d q = o + t0 * d;
          double margin = std::numeric_limits<double>::infinity();
          for (int k = 0; k < 3; ++k) {
            if (k != axis0) margin = std::min(margin, h - std::abs(q[k]));
          }
          if (margin < 1e-9) {
            ++on_edge;
            continue;
          }
          ++hits;
          REQUIRE(r.valid[i] == 1);
          REQUIRE(int(r.fragments[i]) == (cull ? 1 : 2));  // no gap, no double hit
          const Eigen::Vector3d p = r.camera_p.points[i];
          CHECK(std::abs(p.z() - t0 * ray(K, u, v).z()) <= 1e-9 * p.z());
          Eigen::Vector3d n_cube = Eigen::Vector3d::Zero();
          n_cube[axis0] = d[axis0] < 0 ? 1 : -1;  // the face the ray enters
          CHECK_THAT(r.face_normals[i],
                     test::IsNear(Eigen::Vector3d(mesh_T_cube.linear() * n_cube), 1e-9));
        } else {
          // A miss by less than 1e-9 of an edge counts as on the edge.
          REQUIRE(r.valid[i] == 0);
          REQUIRE(int(r.fragments[i]) == 0);
        }
      }
    }
    INFO("hits " << hits << ", centre rays within 1e-9 of an edge " << on_edge);
    CHECK(hits > 5000);
    CHECK(on_edge == 0);
  }
}

TEST_CASE("The nearest of two overlapping planes wins, in either order", "[virtual_camera]") {
  const PinholeIntrinsics<double> K{160, 120, 150, 150, 79.5, 59.5};
  // A small square at 0.6 m in front of a large one at 0.9 m.
  const auto near_sq = grid<double>({-0.1, 0.1, 0.6}, {0.2, 0, 0}, {0, -0.2, 0}, 2, 2);
  const auto far_sq = grid<double>({-1, 1, 0.9}, {2, 0, 0}, {0, -2, 0}, 4, 4);
  TriangleMesh<double> a = near_sq, b = far_sq;
  append(a, far_sq);
  append(b, near_sq);
  const auto ra = scrubplan::render_depth(a, K, Iso<double>::Identity());
  const auto rb = scrubplan::render_depth(b, K, Iso<double>::Identity());
  std::size_t near_px = 0;
  for (std::size_t v = 0; v < K.height; ++v) {
    for (std::size_t u = 0; u < K.width; ++u) {
      const std::size_t i = v * K.width + u;
      REQUIRE(ra.valid[i] == 1);
      REQUIRE(rb.valid[i] == 1);
      const Eigen::Vector3d d = ray(K, u, v);
      const double xn = 0.6 * d.x(), yn = 0.6 * d.y();
      const double m = 0.1 - std::max(std::abs(xn), std::abs(yn));
      if (std::abs(m) < 1e-12) continue;
      const double z = m > 0 ? 0.6 : 0.9;
      near_px += m > 0 ? 1U : 0U;
      CHECK(ra.camera_p.points[i].z() == Approx(z).epsilon(1e-12));
      CHECK(rb.camera_p.points[i].z() == ra.camera_p.points[i].z());
      const bool a_near = ra.triangle[i] < static_cast<int>(near_sq.triangle_count());
      const bool b_near = rb.triangle[i] >= static_cast<int>(far_sq.triangle_count());
      CHECK(a_near == (m > 0));
      CHECK(b_near == (m > 0));
    }
  }
  CHECK(near_px > 500);
}

TEST_CASE("Triangles behind or crossing the camera plane", "[virtual_camera]") {
  const PinholeIntrinsics<double> K{160, 120, 100, 100, 79.5, 59.5};
  SECTION("a triangle wholly behind the camera is never seen") {
    TriangleMesh<double> m;
    // Behind (z < 0) and wound to face the camera: its naive projection would fill the image.
    m.vertices = {{-1, -1, -0.5}, {1, -1, -0.5}, {0, 1, -0.5}};
    m.triangles = {{0, 2, 1}};
    for (bool cull : {true, false}) {
      RenderOptions<double> opt;
      opt.cull_back_faces = cull;
      CHECK(scrubplan::render_depth(m, K, Iso<double>::Identity(), opt).valid_count() == 0);
    }
  }
  SECTION("a floor crossing z = 0 and z = min_depth matches the brute-force ray cast") {
    TriangleMesh<double> m;
    // The plane y = 0.15 (below the camera), from 1 m behind to 3 m ahead; normal −y (up,
    // toward the camera). Plus a wall crossing the near plane obliquely.
    m.vertices = {{-2, 0.15, -1},     {2, 0.15, -1},    {0.3, 0.15, 3},
                  {-0.5, -0.3, 0.02}, {-0.1, 0.1, 0.8}, {-0.4, -0.4, 1.5}};
    m.triangles = {{0, 1, 2}, {3, 4, 5}};
    REQUIRE(m.face_normal(0).y() < 0);
    for (double zmin : {0.05, 0.5}) {
      for (bool cull : {true, false}) {
        RenderOptions<double> opt;
        opt.min_depth = zmin;
        opt.cull_back_faces = cull;
        const auto r = scrubplan::render_depth(m, K, Iso<double>::Identity(), opt);
        std::size_t hits = 0;
        for (std::size_t v = 0; v < K.height; ++v) {
          for (std::size_t u = 0; u < K.width; ++u) {
            const std::size_t i = v * K.width + u;
            const auto b = brute_cast(m, ray(K, u, v), cull, zmin, 1e300);
            if (b.triangle >= 0 && (b.min_bary < 1e-9 || b.t - zmin < 1e-9)) continue;
            INFO("min_depth " << zmin << " cull " << cull << " pixel " << u << ", " << v);
            REQUIRE(r.triangle[i] == b.triangle);
            if (b.triangle >= 0) {
              ++hits;
              CHECK(r.camera_p.points[i].z() == Approx(b.t).epsilon(1e-12));
            }
          }
        }
        CHECK(hits > 1000);
      }
    }
  }
}

TEST_CASE("Back-face culling hides the inside of a closed body", "[virtual_camera]") {
  const auto m = cube(0.5, 2, Iso<double>::Identity());
  const PinholeIntrinsics<double> K{80, 60, 40, 40, 39.5, 29.5};
  RenderOptions<double> opt;
  // Inside the cube: every face faces away from the camera.
  const auto culled = scrubplan::render_depth(m, K, Iso<double>::Identity(), opt);
  CHECK(culled.valid_count() == 0);
  opt.cull_back_faces = false;
  const auto two_sided = scrubplan::render_depth(m, K, Iso<double>::Identity(), opt);
  CHECK(two_sided.valid_count() == K.width * K.height);
  for (std::size_t i = 0; i < two_sided.valid.size(); ++i) {
    const Eigen::Vector3d p = two_sided.camera_p.points[i];
    CHECK(two_sided.face_normals[i].dot(p) > 0);  // outward = away from the inside viewer
    CHECK(std::abs(p.cwiseAbs().maxCoeff() - 0.5) < 1e-12);
  }
  // Outside a convex body, culling changes nothing.
  Iso<double> pose = scrubplan::look_at<double>({1.2, -0.8, -2.0}, {0, 0, 0}, {0, 1, 0});
  RenderOptions<double> cull_on, cull_off;
  cull_off.cull_back_faces = false;
  const auto a = scrubplan::render_depth(m, K, pose, cull_on);
  const auto b = scrubplan::render_depth(m, K, pose, cull_off);
  CHECK(a.valid_count() > 300);
  CHECK(a.triangle == b.triangle);
}

TEST_CASE("Only the requested triangle subset is rendered", "[virtual_camera]") {
  const auto m = cube(0.5, 2, Iso<double>::Identity());
  const PinholeIntrinsics<double> K{80, 60, 40, 40, 39.5, 29.5};
  const Iso<double> pose = scrubplan::look_at<double>({1.2, -0.8, -2.0}, {0, 0, 0}, {0, 1, 0});
  RenderOptions<double> opt;
  for (std::uint32_t t = 8; t < 16; ++t) opt.triangles.push_back(t);  // the +x face
  const auto r = scrubplan::render_depth(m, K, pose, opt);
  const auto full = scrubplan::render_depth(m, K, pose);
  std::size_t n = 0;
  for (std::size_t i = 0; i < r.triangle.size(); ++i) {
    CHECK((r.triangle[i] == -1 || (r.triangle[i] >= 8 && r.triangle[i] < 16)));
    if (full.triangle[i] >= 8 && full.triangle[i] < 16) {
      CHECK(r.triangle[i] == full.triangle[i]);
      ++n;
    }
  }
  CHECK(n > 0);
  CHECK(r.valid_count() == n);
}

TEST_CASE("Random triangle soups match the brute-force ray cast", "[virtual_camera]") {
  std::mt19937_64 rng(20240611);
  std::uniform_real_distribution<double> U(-1, 1);
  const PinholeIntrinsics<double> K{64, 48, 60, 60, 31.5, 23.5};
  std::size_t compared = 0;
  for (int trial = 0; trial < 20; ++trial) {
    TriangleMesh<double> m;
    for (int k = 0; k < 60; ++k) {
      const Eigen::Vector3d c(0.8 * U(rng), 0.6 * U(rng), 1.2 + 0.9 * U(rng));
      const auto base = static_cast<std::uint32_t>(m.vertices.size());
      for (int j = 0; j < 3; ++j)
        m.vertices.push_back(c + 0.3 * Eigen::Vector3d(U(rng), U(rng), U(rng)));
      m.triangles.push_back({base, base + 1, base + 2});
    }
    const bool cull = trial % 2 == 0;
    RenderOptions<double> opt;
    opt.cull_back_faces = cull;
    const Iso<double> pose = scrubplan::look_at<double>({0.1 * U(rng), 0.1 * U(rng), 0.1 * U(rng)},
                                                        {0, 0, 1.2}, {0.1 * U(rng), 1, 0});
    const auto r = scrubplan::render_depth(m, K, pose, opt);
    const auto cm = to_camera(m, pose);
    for (std::size_t v = 0; v < K.height; ++v) {
      for (std::size_t u = 0; u < K.width; ++u) {
        const std::size_t i = v * K.width + u;
        const auto b = brute_cast(cm, ray(K, u, v), cull, opt.min_depth, 1e300);
        if (b.triangle >= 0 && (b.min_bary < 1e-9 || b.second_t - b.t < 1e-9)) continue;
        INFO("trial " << trial << " pixel " << u << ", " << v);
        REQUIRE(r.triangle[i] == b.triangle);
        if (b.triangle >= 0) {
          CHECK(r.camera_p.points[i].z() == Approx(b.t).epsilon(1e-10));
          ++compared;
        }
      }
    }
  }
  CHECK(compared > 10000);
}

TEST_CASE("Float and double renders agree", "[virtual_camera]") {
  const auto md = icosphere({0.02, -0.01, 1.0}, 0.3, 3);
  TriangleMesh<float> mf;
  for (auto& v : md.vertices) mf.vertices.push_back(v.cast<float>());
  mf.triangles = md.triangles;
  const auto Kd = PinholeIntrinsics<double>::d435_like();
  const auto Kf = PinholeIntrinsics<float>::d435_like();
  const auto rd = scrubplan::render_depth(md, Kd, Iso<double>::Identity());
  const auto rf = scrubplan::render_depth(mf, Kf, Iso<float>::Identity());
  std::size_t differ = 0, both = 0;
  double worst = 0, sum = 0;
  for (std::size_t i = 0; i < rd.valid.size(); ++i) {
    if (rd.valid[i] != rf.valid[i]) {
      ++differ;
      continue;
    }
    if (!rd.valid[i]) continue;
    ++both;
    const double e = std::abs(double(rf.camera_p.points[i].z()) - rd.camera_p.points[i].z());
    worst = std::max(worst, e);
    sum += e;
  }
  INFO("mask differs at " << differ << " of " << both << " pixels; depth diff worst " << worst
                          << ", mean " << sum / double(both));
  CHECK(differ <= 20);  // silhouette pixels within float round-off of an edge
  CHECK(both > 100000);
  // The float mesh is the double one rounded (≤ 6e-8 m): depth differs by that over the cosine
  // of the incidence angle plus float round-off; the worst pixels are at grazing silhouettes.
  CHECK(worst < 2e-5);
  CHECK(sum / double(both) < 2e-7);
}

TEST_CASE("quantize_depth rounds to the depth unit, 0 means no measurement", "[virtual_camera]") {
  scrubplan::PointCloud<double> c(4, 1);
  c.points[0] = {0.1, 0.2, 0.7004};
  c.points[1] = {0, 0, 0.7006};
  c.points[2] = {0, 0, 70.0};  // beyond 65535 mm
  const auto img = scrubplan::quantize_depth(c, 0.001);
  CHECK(img.data[0] == 700);
  CHECK(img.data[1] == 701);
  CHECK(img.data[2] == 0);
  CHECK(img.data[3] == 0);  // NaN point
  CHECK_THROWS_AS(scrubplan::quantize_depth(c, 0.0), scrubplan::Error);
}

TEST_CASE("The default back camera looks at the MakeHuman back from behind", "[virtual_camera]") {
  const auto T = scrubplan::default_back_camera(0.7);
  Eigen::Matrix3d R_expected;
  R_expected << -1, 0, 0, 0, -1, 0, 0, 0, 1;  // x = −X, y = −Y, z = +Z
  CHECK_THAT(T.linear(), test::IsNear(R_expected, 1e-15));
  CHECK(T.linear().determinant() == Approx(1.0));
  CHECK_THAT(T.translation(), test::IsNear(Eigen::Vector3d(0, 0.476, -0.0477 - 0.7), 1e-15));
  // The body's left (+X) appears on the image's left.
  const auto K = PinholeIntrinsics<double>::d435_like();
  const Eigen::Vector3d left_blade(0.06, 0.476, -0.05);
  CHECK((*K.project(T.inverse() * left_blade)).x() < K.cx);

  const auto body =
      read_makehuman_body_for_test(std::string(SCRUBPLAN_DATA_DIR) + "/makehuman/base.obj", 0.1);
  REQUIRE(body.triangle_count() == 2 * 13378);
  VirtualCamera<double> cam(body, K);
  for (double dist : {0.6, 0.7, 0.8}) {
    const auto r = cam.render(scrubplan::default_back_camera(dist));
    // The optical axis passes between the four central pixels and hits the spine at `dist`.
    double zc = 0;
    for (std::size_t v : {239, 240}) {
      for (std::size_t u : {319, 320}) {
        REQUIRE(r.valid[v * 640 + u] == 1);
        zc += r.camera_p.at(u, v).z() / 4;
      }
    }
    INFO("distance " << dist << ": centre depth " << zc << ", " << r.valid_count() << " pixels");
    CHECK(zc == Approx(dist).margin(0.002));
    CHECK(r.valid_count() > 100000);
    // Every hit is on its triangle, faces the camera, and is on the back (mesh n_z < 0 mostly).
    const Iso<double> mesh_T_camera = scrubplan::default_back_camera(dist);
    std::size_t back = 0;
    for (std::size_t i = 0; i < r.valid.size(); ++i) {
      if (!r.valid[i]) continue;
      const Eigen::Vector3d p = r.camera_p.points[i];
      CHECK(r.face_normals[i].dot(p) < 0);
      const Eigen::Vector3d mp = mesh_T_camera * p;
      const auto& tri = body.triangles[static_cast<std::size_t>(r.triangle[i])];
      const Eigen::Vector3d n = body.face_normal(static_cast<std::size_t>(r.triangle[i]));
      CHECK(std::abs(n.dot(mp - body.vertices[tri[0]])) < 1e-12);
      back += (mesh_T_camera.linear() * r.smooth_normals[i]).z() < 0 ? 1U : 0U;
    }
    CHECK(double(back) > 0.95 * double(r.valid_count()));
  }
}

TEST_CASE("Misuse of the virtual camera throws", "[virtual_camera]") {
  const auto m = cube(0.5, 1, Iso<double>::Identity());
  const auto K = PinholeIntrinsics<double>::d435_like();
  RenderOptions<double> bad;
  bad.min_depth = 0;
  CHECK_THROWS_AS(VirtualCamera<double>(m, K, bad), scrubplan::Error);
  bad.min_depth = 1;
  bad.max_depth = 0.5;
  CHECK_THROWS_AS(VirtualCamera<double>(m, K, bad), scrubplan::Error);
  RenderOptions<double> subset;
  subset.triangles = {12};
  CHECK_THROWS_AS(VirtualCamera<double>(m, K, subset), scrubplan::Error);
  VirtualCamera<double> cam(m, K);
  Eigen::Affine3d scaled = Eigen::Affine3d::Identity();
  scaled.linear() *= 1.1;
  CHECK_THROWS_AS(cam.render(scaled), scrubplan::Error);
  CHECK_THROWS_AS(scrubplan::look_at<double>({0, 0, 0}, {0, 0, 0}, {0, 1, 0}), scrubplan::Error);
  CHECK_THROWS_AS(scrubplan::look_at<double>({0, 0, 0}, {0, 1, 0}, {0, 1, 0}), scrubplan::Error);
  CHECK_THROWS_AS(scrubplan::default_back_camera(-0.7), scrubplan::Error);
  TriangleMesh<double> broken = m;
  broken.triangles.push_back({0, 1, 99});
  CHECK_THROWS_AS(VirtualCamera<double>(broken, K), scrubplan::Error);
}
