// Tests of scrubplan/surface/normals.hpp, dense_normals.hpp and normal_error.hpp: dual
// triangulation (paper eq. 7–9) on scan-line grids and organized clouds, the PCA baselines, and
// the error statistics — against analytic surfaces.
#include "scrubplan/surface/normals.hpp"

#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "scrubplan/math.hpp"
#include "scrubplan/surface/dense_normals.hpp"
#include "scrubplan/surface/normal_error.hpp"
#include "support/analytic_scene.hpp"

using scrubplan::GridNormalOptions;
using Lines = std::vector<Eigen::Matrix3Xd>;

namespace {

using scrubplan::kPi;

double angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// Lines of constant camera y over the front of a sphere (centre c, radius R): x from −w to w at
// step h, line spacing g.
Lines sphere_lines(const Eigen::Vector3d& c, double R, int n_lines, double g, double w, double h) {
  Lines lines;
  for (int i = 0; i < n_lines; ++i) {
    const double y = c.y() + (i - (n_lines - 1) / 2.0) * g;
    const int n = static_cast<int>(std::floor(2 * w / h)) + 1;
    Eigen::Matrix3Xd L(3, n);
    for (int j = 0; j < n; ++j) {
      const double x = c.x() - w + j * h;
      const double dx = x - c.x(), dy = y - c.y();
      L.col(j) = Eigen::Vector3d(x, y, c.z() - std::sqrt(R * R - dx * dx - dy * dy));
    }
    lines.push_back(L);
  }
  return lines;
}

}  // namespace

TEST_CASE("dual triangulation is exact on a plane, oriented toward the viewpoint") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::Vector3d n(U(rng), U(rng), -1.5);  // faces the camera at the origin
    n.normalize();
    const Eigen::Vector3d a = n.unitOrthogonal(), b = n.cross(a);
    const Eigen::Vector3d origin(0.05 * U(rng), 0.05 * U(rng), 0.7);
    Lines lines;
    for (int i = 0; i < 6; ++i) {
      Eigen::Matrix3Xd L(3, 15);
      for (int j = 0; j < 15; ++j) {
        // Irregular spacing and a shift between lines: the estimator must not care.
        L.col(j) =
            origin + (0.004 * j + 0.0007 * (j % 3)) * a + (0.01 * i) * b + 0.001 * (i % 2) * a;
      }
      lines.push_back(L);
    }
    const auto res = scrubplan::dual_triangulation_normals(lines);
    REQUIRE(res.missing == 0);
    for (std::size_t i = 0; i < lines.size(); ++i) {
      for (Eigen::Index j = 0; j < lines[i].cols(); ++j) {
        const Eigen::Vector3d e = res.normals[i].col(j);
        CHECK(e.norm() == Approx(1.0).epsilon(1e-14));
        CHECK(angle(e, n) < 1e-12);  // n faces the origin: same sign expected
      }
    }
    GridNormalOptions<double> behind;
    behind.viewpoint = origin + n * -1.0;  // a viewpoint on the other side flips every normal
    const auto flipped = scrubplan::dual_triangulation_normals(lines, behind);
    CHECK(angle(Eigen::Vector3d(flipped.normals[2].col(7)), -n) < 1e-12);
  }
}

TEST_CASE("triangle counts: 4 inside, 2 on boundary lines, fewer at the line ends") {
  const auto lines = sphere_lines({0, 0, 0.6}, 0.15, 5, 0.01, 0.05, 0.005);
  const auto res = scrubplan::dual_triangulation_normals(lines);
  const auto last = static_cast<std::size_t>(lines[0].cols() - 1);
  CHECK(res.count[2][5] == 4);
  CHECK(res.count[0][5] == 2);  // the paper: boundary lines use their two triangles
  CHECK(res.count[4][5] == 2);
  CHECK(res.count[2][0] == 2);  // line end: (P,U,L),(P,L,D) missing L → (P,D,R),(P,R,U)
  CHECK(res.count[0][0] == 1);  // corner
  CHECK(res.count[4][last] == 1);
  CHECK(res.missing == 0);
}

TEST_CASE("dual triangulation on a sphere converges to the true normal") {
  const Eigen::Vector3d c(0.02, -0.01, 0.6);
  const double R = 0.15;
  for (double h : {0.01, 0.005, 0.0025}) {
    const auto lines = sphere_lines(c, R, 9, h, 0.06, h);
    const auto res = scrubplan::dual_triangulation_normals(lines);
    double worst_inner = 0, worst_all = 0;
    for (std::size_t i = 0; i < lines.size(); ++i) {
      for (Eigen::Index j = 0; j < lines[i].cols(); ++j) {
        const Eigen::Vector3d p = lines[i].col(j);
        const double e = angle(res.normals[i].col(j), (p - c).normalized());
        worst_all = std::max(worst_all, e);
        if (res.count[i][static_cast<std::size_t>(j)] == 4) worst_inner = std::max(worst_inner, e);
      }
    }
    INFO("h " << h << " inner " << worst_inner << " all " << worst_all);
    // One-sided (boundary) estimates are first order in h/R; the symmetric four-triangle
    // estimate cancels the first-order term and is second order.
    CHECK(worst_all < 0.75 * h / R);
    CHECK(worst_inner < 2.0 * (h / R) * (h / R));
  }
}

TEST_CASE("nearest neighbour by linear merge equals the brute-force nearest") {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> U(0, 1);
  for (int trial = 0; trial < 50; ++trial) {
    const int n = 5 + static_cast<int>(U(rng) * 40), m = 5 + static_cast<int>(U(rng) * 40);
    Eigen::Matrix3Xd a(3, n), b(3, m);
    double x = 0;
    for (int j = 0; j < n; ++j) a.col(j) << (x += 0.002 + 0.01 * U(rng)), 0.0, 0.7;
    x = -0.01;
    for (int j = 0; j < m; ++j)
      b.col(j) << (x += 0.002 + 0.01 * U(rng)), 0.012, 0.7 + 0.002 * U(rng);
    const bool reverse = trial % 2 == 1;
    if (reverse) b = b.rowwise().reverse().eval();
    const auto near = scrubplan::detail::nearest_by_merge(a, b);
    for (int j = 0; j < n; ++j) {
      Eigen::Index best = 0;
      (b.colwise() - a.col(j)).colwise().squaredNorm().minCoeff(&best);
      CHECK((b.col(near[static_cast<std::size_t>(j)]) - a.col(j)).squaredNorm() ==
            Approx((b.col(best) - a.col(j)).squaredNorm()).epsilon(1e-12));
    }
  }
}

TEST_CASE("a lone line has no dual-triangulation normal, non-finite input is misuse") {
  Lines one{Eigen::Matrix3Xd::Random(3, 10)};
  one[0].row(2).array() += 2.0;
  const auto res = scrubplan::dual_triangulation_normals(one);
  // One line: every triangle needs a neighbour line. Collinear? No: random points still form
  // triangles only with neighbour lines, so nothing is estimated.
  CHECK(res.missing == 10);
  CHECK(res.normals[0].isZero());
  Lines bad = sphere_lines({0, 0, 0.6}, 0.15, 3, 0.01, 0.03, 0.01);
  bad[1](2, 2) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(scrubplan::dual_triangulation_normals(bad), scrubplan::Error);
}

TEST_CASE("PCA on the grid: exact on a plane, close on a sphere, none on one line") {
  Lines plane;
  for (int i = 0; i < 4; ++i) {
    Eigen::Matrix3Xd L(3, 12);
    for (int j = 0; j < 12; ++j) L.col(j) << 0.005 * j, 0.01 * i, 0.7 + 0.1 * 0.005 * j;
    plane.push_back(L);
  }
  const Eigen::Vector3d n = Eigen::Vector3d(0.1, 0, -1).normalized();
  const auto res = scrubplan::pca_grid_normals(plane);
  REQUIRE(res.missing == 0);
  for (const auto& L : res.normals) {
    for (Eigen::Index j = 0; j < L.cols(); ++j) CHECK(angle(L.col(j), n) < 1e-9);
  }
  const Eigen::Vector3d c(0, 0, 0.6);
  const auto lines = sphere_lines(c, 0.15, 7, 0.005, 0.05, 0.005);
  const auto sph = scrubplan::pca_grid_normals(lines);
  for (std::size_t i = 1; i + 1 < lines.size(); ++i) {
    for (Eigen::Index j = 3; j + 3 < lines[i].cols(); ++j) {
      CHECK(angle(sph.normals[i].col(j), (Eigen::Vector3d(lines[i].col(j)) - c).normalized()) <
            0.01);
    }
  }
  const auto lone = scrubplan::pca_grid_normals(Lines{plane[0]});
  CHECK(lone.missing == 12);  // collinear neighbourhood
}

TEST_CASE("dense dual triangulation on a ray-cast sphere and across a depth edge") {
  const auto K = scrubplan::test::small_camera(160, 120);
  const scrubplan::test::Sphere sphere{{0.0, 0.0, 0.6}, 0.12};
  const scrubplan::test::Plane wall{{0, 0, -1}, -1.0};  // z = 1 m behind it
  const auto scene = scrubplan::test::ray_cast(K, sphere, wall);
  scrubplan::DenseNormalOptions<double> o;
  o.radius = 2;
  const auto res = scrubplan::dense_dual_triangulation_normals(scene.cloud, o);
  const auto stats = scrubplan::compare_normals(res.normals, scene.truth);
  INFO("mean " << stats.mean_deg << " p95 " << stats.p95_deg << " max " << stats.max_deg);
  CHECK(stats.compared > 15000);
  // Every pixel is on the sphere or the wall; neighbours across the silhouette are refused,
  // so the wall's normals stay exact and the sphere's are one- or two-sided estimates.
  for (std::size_t i = 0; i < scene.cloud.size(); ++i) {
    if (res.count[i] == 0) continue;
    if (scene.cloud.points[i].z() > 0.99) {
      CHECK(angle(res.normals[i], scene.truth[i]) < 1e-9);
    }
  }
  CHECK(stats.mean_deg < 0.5);
  CHECK(stats.max_deg < 20.0);  // grazing silhouette pixels on the sphere, one-sided
  // Smoothing keeps a plane exact and the sphere close.
  o.smoothing = 1;
  const auto smooth = scrubplan::dense_dual_triangulation_normals(scene.cloud, o);
  CHECK(scrubplan::compare_normals(smooth.normals, scene.truth).median_deg < 0.5);
}

TEST_CASE("dense PCA normals match the analytic sphere away from the silhouette") {
  const auto K = scrubplan::test::small_camera(120, 100);
  const scrubplan::test::Sphere sphere{{0.0, 0.0, 0.5}, 0.2};
  const auto scene = scrubplan::test::ray_cast(K, sphere);
  scrubplan::DenseNormalOptions<double> o;
  o.radius = 3;
  const auto res = scrubplan::dense_pca_normals(scene.cloud, o);
  const auto stats = scrubplan::compare_normals(res.normals, scene.truth);
  CHECK(stats.compared > 5000);
  CHECK(stats.median_deg < 0.2);
  const auto f = scrubplan::dense_pca_normals(scene.cloud.cast<float>(),
                                              scrubplan::DenseNormalOptions<float>{});
  CHECK(f.normals.size() == scene.cloud.size());
}

TEST_CASE("compare_normals measures known angles and skips missing normals") {
  std::vector<Eigen::Vector3d> est, truth;
  for (int k = 0; k <= 10; ++k) {
    const double a = k * kPi / 180.0;
    est.emplace_back(std::sin(a), 0, std::cos(a));
    truth.emplace_back(0, 0, 1);
  }
  est.emplace_back(0, 0, 0);  // missing
  truth.emplace_back(0, 0, 1);
  const auto s = scrubplan::compare_normals(est, truth);
  CHECK(s.compared == 11);
  CHECK(s.mean_deg == Approx(5.0).epsilon(1e-12));
  CHECK(s.max_deg == Approx(10.0).epsilon(1e-12));
  CHECK(s.median_deg == Approx(5.0).epsilon(1e-12));
  CHECK(s.p95_deg == Approx(10.0).epsilon(1e-12));
  std::vector<Eigen::Vector3d> down{{0, 0, -1}}, up{{0, 0, 1}};
  CHECK(scrubplan::compare_normals(down, up).max_deg == Approx(180.0));
  CHECK(scrubplan::compare_normals(down, up, true).max_deg == Approx(0.0).margin(1e-12));
}

TEST_CASE("four triangles: the one-cross-product path equals the explicit sum of eq. 7") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  const auto rnd = [&] { return Eigen::Vector3d(d(rng), d(rng), d(rng)); };
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d P = rnd();
    const Eigen::Vector3d nb[4] = {rnd(), rnd(), rnd(), rnd()};
    // Independent: the paper's four triangles (P, n_k, n_{k+1}), each (b − a) × (c − b).
    Eigen::Vector3d expected = Eigen::Vector3d::Zero();
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector3d& b = nb[k];
      const Eigen::Vector3d& c = nb[(k + 1) % 4];
      expected += (b - P).cross(c - b);
    }
    const bool all[4] = {true, true, true, true};
    Eigen::Vector3d sum;
    CHECK(scrubplan::detail::four_triangles(P, nb, all, sum) == 4);
    CHECK((sum - expected).norm() <= 1e-14 * (1 + expected.norm()));
    // Three neighbours: two triangles, by the loop.
    const bool three[4] = {true, true, true, false};
    const Eigen::Vector3d two = (nb[0] - P).cross(nb[1] - nb[0]) + (nb[1] - P).cross(nb[2] - nb[1]);
    CHECK(scrubplan::detail::four_triangles(P, nb, three, sum) == 2);
    CHECK((sum - two).norm() <= 1e-14 * (1 + two.norm()));
  }
}

namespace {

// A sphere in front of a tilted wall, with depth noise and 8 % holes: every case of the dense
// estimators (neighbours missing, across the silhouette, image borders).
scrubplan::test::Render noisy_scene(std::size_t w, std::size_t h, std::uint64_t seed) {
  const auto K = scrubplan::test::small_camera(w, h);
  const scrubplan::test::Sphere sphere{{0.02, -0.01, 0.6}, 0.12};
  const scrubplan::test::Plane wall{Eigen::Vector3d(0.2, -0.1, -1).normalized(), -0.9};
  auto scene = scrubplan::test::ray_cast(K, sphere, wall);
  scrubplan::test::add_noise_and_holes(scene.cloud, 0.001, 0.08, seed);
  return scene;
}

// The box mean of the valid points of the (2s+1)² window at each valid pixel, in double: the
// definition of DenseNormalOptions::smoothing, pixel by pixel.
scrubplan::PointCloud<double> box_mean(const scrubplan::PointCloud<double>& c, int s) {
  scrubplan::PointCloud<double> out(c.width, c.height);
  const long W = long(c.width), H = long(c.height);
  for (long v = 0; v < H; ++v) {
    for (long u = 0; u < W; ++u) {
      if (!c.valid(std::size_t(v * W + u))) continue;
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      int n = 0;
      for (long b = std::max(0L, v - s); b <= std::min(H - 1, v + s); ++b) {
        for (long a = std::max(0L, u - s); a <= std::min(W - 1, u + s); ++a) {
          const auto& q = c.points[std::size_t(b * W + a)];
          if (!c.is_valid(q)) continue;
          sum += q;
          ++n;
        }
      }
      out.points[std::size_t(v * W + u)] = sum / n;
    }
  }
  return out;
}

// Dense options of radius r, smoothing s over the window u0 ≤ u < u1, v0 ≤ v < v1.
scrubplan::DenseNormalOptions<double> window_options(std::size_t r, std::size_t s, std::size_t u0,
                                                     std::size_t u1, std::size_t v0,
                                                     std::size_t v1) {
  scrubplan::DenseNormalOptions<double> o;
  o.radius = int(r);
  o.smoothing = int(s);
  o.u_begin = u0;
  o.u_end = u1;
  o.v_begin = v0;
  o.v_end = v1;
  return o;
}

}  // namespace

TEST_CASE("dense dual triangulation without smoothing equals the per-pixel estimator bit for bit") {
  const auto scene = noisy_scene(97, 75, 3);
  const auto& c = scene.cloud;
  scrubplan::DenseNormalWorkspace<double> ws;
  scrubplan::DenseNormals<double> out;
  // A first call on another cloud leaves stale, differently sized contents in `out`.
  scrubplan::dense_dual_triangulation_normals(noisy_scene(40, 30, 4).cloud, {}, ws, out);
  for (const auto& [r, u0, u1, v0, v1] : {std::array<std::size_t, 5>{1, 0, 1000, 0, 1000},
                                          std::array<std::size_t, 5>{4, 0, 1000, 0, 1000},
                                          std::array<std::size_t, 5>{3, 10, 60, 7, 70}}) {
    const auto o = window_options(r, 0, u0, u1, v0, v1);
    scrubplan::dense_dual_triangulation_normals(c, o, ws, out);
    REQUIRE(out.normals.size() == c.size());
    REQUIRE(out.count.size() == c.size());
    std::size_t missing = 0, with = 0;
    for (std::size_t v = 0; v < c.height; ++v) {
      for (std::size_t u = 0; u < c.width; ++u) {
        const std::size_t i = v * c.width + u;
        Eigen::Vector3d n = Eigen::Vector3d::Zero();
        int used = 0;
        if (u >= u0 && u < u1 && v >= v0 && v < v1 && c.valid(i)) {
          used = scrubplan::detail::dual_at_pixel(c.points, c.width, c.height, u, v, r, o, n);
          missing += used == 0 ? 1U : 0U;
          with += used > 0 ? 1U : 0U;
        }
        if (used == 0) n.setZero();
        REQUIRE(int(out.count[i]) == used);
        for (int k = 0; k < 3; ++k) REQUIRE(out.normals[i][k] == n[k]);
      }
    }
    CHECK(out.missing == missing);
    CHECK(with > 1000);
    // The fresh overload gives the same.
    const auto fresh = scrubplan::dense_dual_triangulation_normals(c, o);
    CHECK(fresh.normals == out.normals);
    CHECK(fresh.count == out.count);
  }
}

TEST_CASE("smoothed dense dual triangulation (single precision) agrees with a double reference") {
  const auto scene = noisy_scene(131, 101, 9);
  const auto& c = scene.cloud;
  scrubplan::DenseNormalWorkspace<double> ws;
  scrubplan::DenseNormals<double> out;
  for (const auto& [r, s, u0, u1, v0, v1] : {std::array<std::size_t, 6>{4, 2, 0, 1000, 0, 1000},
                                             std::array<std::size_t, 6>{2, 1, 0, 1000, 0, 1000},
                                             std::array<std::size_t, 6>{8, 4, 0, 1000, 0, 1000},
                                             std::array<std::size_t, 6>{3, 2, 20, 90, 5, 64}}) {
    const auto o = window_options(r, s, u0, u1, v0, v1);
    scrubplan::dense_dual_triangulation_normals(c, o, ws, out);
    const auto smooth = box_mean(c, int(s));
    std::size_t compared = 0, count_differs = 0, missing = 0;
    double worst = 0;
    for (std::size_t v = 0; v < c.height; ++v) {
      for (std::size_t u = 0; u < c.width; ++u) {
        const std::size_t i = v * c.width + u;
        Eigen::Vector3d n = Eigen::Vector3d::Zero();
        int used = 0;
        const bool inside = u >= u0 && u < u1 && v >= v0 && v < v1 && c.valid(i);
        if (inside) {
          used = scrubplan::detail::dual_at_pixel(smooth.points, c.width, c.height, u, v, r, o, n);
          missing += used == 0 ? 1U : 0U;
        }
        if (!inside) {
          REQUIRE(out.count[i] == 0);
          REQUIRE(out.normals[i].isZero(0));
          continue;
        }
        if (int(out.count[i]) != used) {
          ++count_differs;  // a depth-jump test within float rounding of its bound
          continue;
        }
        if (used == 0) {
          CHECK(out.normals[i].isZero(0));
          continue;
        }
        CHECK(out.normals[i].norm() == Approx(1.0).epsilon(1e-6));
        worst = std::max(worst, angle(out.normals[i], n));
        ++compared;
      }
    }
    INFO("r " << r << " s " << s << ": " << compared << " compared, worst " << worst << " rad, "
              << count_differs << " counts differ");
    CHECK(compared > 3000);
    CHECK(count_differs <= compared / 1000);
    CHECK(worst < 1e-4);
    CHECK(out.missing + count_differs >= missing);
    CHECK(out.missing <= missing + count_differs);
  }
}

TEST_CASE("smoothed dense normals of a plane and a cylinder against the analytic truth") {
  const auto K = scrubplan::test::small_camera(160, 120);
  scrubplan::DenseNormalOptions<double> o;
  o.radius = 4;
  o.smoothing = 2;
  // The box mean of coplanar points stays on the plane: exact up to float rounding (an ulp of
  // a coordinate at 0.8 m, 6e-8 m, over the 5 mm half-baseline of r = 4 is 1.2e-5 rad; a few
  // ulps stay below 0.01° = 1.7e-4 rad).
  const scrubplan::test::Plane tilted{Eigen::Vector3d(0.3, 0.2, -1).normalized(), -0.8};
  const auto plane = scrubplan::test::ray_cast(K, tilted);
  const auto p = scrubplan::dense_dual_triangulation_normals(plane.cloud, o);
  const auto ps = scrubplan::compare_normals(p.normals, plane.truth);
  CHECK(ps.compared == plane.cloud.size());
  CHECK(p.missing == 0);
  CHECK(ps.max_deg < 0.01);
  // A cylinder of radius 0.1 m at 0.5 m: the window spans ≈ 8 mm of its surface (≈ 5° of arc)
  // and is symmetric about the pixel, so the normals stay radial away from the silhouette.
  const scrubplan::test::Cylinder cyl{{0, 0, 0.5}, 0.1, 0.5};
  const auto cy = scrubplan::test::ray_cast(K, cyl);
  const auto cn = scrubplan::dense_dual_triangulation_normals(cy.cloud, o);
  std::vector<Eigen::Vector3d> inner(cn.normals.size(), Eigen::Vector3d::Zero());
  for (std::size_t i = 0; i < cn.normals.size(); ++i) {
    const auto& q = cy.cloud.points[i];
    // Away from the silhouette (|x| < 0.06 m of 0.1 m) and the image border.
    const std::size_t u = i % K.width, v = i / K.width;
    if (cy.cloud.valid(i) && std::abs(q.x()) < 0.06 && u >= 6 && v >= 6 && u + 6 < K.width &&
        v + 6 < K.height) {
      inner[i] = cn.normals[i];
    }
  }
  const auto cs = scrubplan::compare_normals(inner, cy.truth);
  INFO("cylinder: mean " << cs.mean_deg << " max " << cs.max_deg);
  CHECK(cs.compared > 5000);
  CHECK(cs.max_deg < 0.5);
}

TEST_CASE("float normals from a double cloud: smoothed equal the double output, unsmoothed round") {
  const auto scene = noisy_scene(131, 101, 11);
  const auto& c = scene.cloud;
  scrubplan::DenseNormalWorkspace<double> ws;
  scrubplan::DenseNormals<double> d;
  scrubplan::DenseNormals<float> f;
  // A first call on another cloud leaves stale, differently sized contents in `f`.
  scrubplan::dense_dual_triangulation_normals(noisy_scene(40, 30, 4).cloud, {}, ws, f);
  for (const auto& [r, s, u0, u1, v0, v1] : {std::array<std::size_t, 6>{4, 2, 0, 1000, 0, 1000},
                                             std::array<std::size_t, 6>{8, 4, 0, 1000, 0, 1000},
                                             std::array<std::size_t, 6>{3, 2, 21, 90, 5, 64},
                                             std::array<std::size_t, 6>{4, 0, 0, 1000, 0, 1000},
                                             std::array<std::size_t, 6>{3, 0, 9, 70, 7, 80}}) {
    const auto o = window_options(r, s, u0, u1, v0, v1);
    scrubplan::dense_dual_triangulation_normals(c, o, ws, d);
    scrubplan::dense_dual_triangulation_normals(c, o, ws, f);
    REQUIRE(f.normals.size() == c.size());
    CHECK(f.width == c.width);
    CHECK(f.height == c.height);
    CHECK(f.count == d.count);
    CHECK(f.missing == d.missing);
    std::size_t with = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
      // Smoothed: both are the same single-precision values (the double output holds them
      // exactly). Unsmoothed: the double estimate rounded to nearest float.
      for (int k = 0; k < 3; ++k) REQUIRE(f.normals[i][k] == static_cast<float>(d.normals[i][k]));
      with += d.count[i] > 0 ? 1U : 0U;
    }
    CHECK(with > 3000);
  }
  // Against independent truth: the analytic normals of a tilted plane, as the double output.
  const auto K = scrubplan::test::small_camera(160, 120);
  const scrubplan::test::Plane tilted{Eigen::Vector3d(0.3, 0.2, -1).normalized(), -0.8};
  const auto plane = scrubplan::test::ray_cast(K, tilted);
  scrubplan::DenseNormalOptions<double> o;
  o.smoothing = 2;
  scrubplan::dense_dual_triangulation_normals(plane.cloud, o, ws, f);
  std::vector<Eigen::Vector3d> as_double(f.normals.size());
  for (std::size_t i = 0; i < f.normals.size(); ++i) as_double[i] = f.normals[i].cast<double>();
  const auto ps = scrubplan::compare_normals(as_double, plane.truth);
  CHECK(ps.compared == plane.cloud.size());
  CHECK(f.missing == 0);
  CHECK(ps.max_deg < 0.01);  // float rounding only (see the double test above)
}

namespace {

// The instruction sets of the smoothed dense path this machine runs.
std::vector<scrubplan::detail::DenseSimd> available_simd() {
  using scrubplan::detail::DenseSimd;
  std::vector<DenseSimd> out;
  for (const auto k : {DenseSimd::scalar, DenseSimd::sse2, DenseSimd::avx2}) {
    if (scrubplan::detail::dense_simd_available(k)) out.push_back(k);
  }
  return out;
}

// The smoothed path of `simd` into `out`, as dense_dual_triangulation_normals calls it.
template <typename Scalar, typename Out>
void smoothed_with(scrubplan::detail::DenseSimd simd, const scrubplan::PointCloud<Scalar>& c,
                   const scrubplan::DenseNormalOptions<Scalar>& o,
                   scrubplan::DenseNormalWorkspace<Scalar>& ws, scrubplan::DenseNormals<Out>& out) {
  scrubplan::detail::prepare_dense_output(out, c.width, c.height);
  scrubplan::detail::dense_dual_smoothed(c, o, ws.rows, out, simd);
}

template <typename Out>
bool same_bits(const scrubplan::DenseNormals<Out>& a, const scrubplan::DenseNormals<Out>& b) {
  return a.missing == b.missing && a.count == b.count && a.normals.size() == b.normals.size() &&
         std::memcmp(a.normals.data(), b.normals.data(), a.normals.size() * sizeof(a.normals[0])) ==
             0;
}

}  // namespace

TEST_CASE("smoothed dense normals: the scalar, SSE2 and AVX2 kernels agree bit for bit") {
  using scrubplan::detail::DenseSimd;
  const auto simd = available_simd();
  INFO(simd.size() << " instruction sets");
  REQUIRE(simd.front() == DenseSimd::scalar);
#if defined(__SSE2__)
  REQUIRE(simd.size() >= 2);
#endif
  // Widths on and off the vector widths (8 and 4 lanes), images smaller than the radius, and a
  // cloud with the awkward inputs: NaN rows at the top and bottom (the first and last rows of the
  // rings), a column of infinities, a double beyond the float range, a negative zero.
  std::vector<scrubplan::PointCloud<double>> clouds = {
      noisy_scene(131, 101, 9).cloud, noisy_scene(37, 23, 5).cloud, noisy_scene(7, 9, 2).cloud,
      noisy_scene(16, 3, 1).cloud};
  auto odd = noisy_scene(45, 40, 13).cloud;
  const double inf = std::numeric_limits<double>::infinity();
  for (std::size_t u = 0; u < odd.width; ++u) {
    odd.points[u].setConstant(std::numeric_limits<double>::quiet_NaN());
    odd.points[(odd.height - 1) * odd.width + u].setConstant(
        std::numeric_limits<double>::quiet_NaN());
  }
  for (std::size_t v = 0; v < odd.height; ++v) odd.points[v * odd.width + 17].x() = inf;
  odd.points[20 * odd.width + 30].y() = 1e39;  // finite in double, infinite in float: invalid
  odd.points[21 * odd.width + 30].x() = -0.0;
  clouds.push_back(odd);
  std::size_t compared = 0;
  for (const auto& c : clouds) {
    const scrubplan::PointCloud<float> cf = c.cast<float>();
    for (const auto& [r, s, u0, u1, v0, v1] :
         {std::array<std::size_t, 6>{1, 1, 0, 1000, 0, 1000},
          std::array<std::size_t, 6>{4, 2, 0, 1000, 0, 1000},
          std::array<std::size_t, 6>{2, 3, 0, 1000, 0, 1000},   // 7 taps: the generic loops
          std::array<std::size_t, 6>{8, 4, 0, 1000, 0, 1000},   // 9 taps
          std::array<std::size_t, 6>{3, 5, 0, 1000, 0, 1000},   // 11 taps
          std::array<std::size_t, 6>{20, 2, 0, 1000, 0, 1000},  // neighbours off the image
          std::array<std::size_t, 6>{3, 2, 5, 36, 3, 21},
          std::array<std::size_t, 6>{4, 1, 1, 10, 2, 9}}) {
      const auto o = window_options(r, s, u0, u1, v0, v1);
      scrubplan::DenseNormalOptions<float> of;
      of.radius = o.radius;
      of.smoothing = o.smoothing;
      of.u_begin = u0;
      of.u_end = u1;
      of.v_begin = v0;
      of.v_end = v1;
      scrubplan::DenseNormalWorkspace<double> ws;
      scrubplan::DenseNormalWorkspace<float> wsf;
      scrubplan::DenseNormals<double> ref_d, d;
      scrubplan::DenseNormals<float> ref_f, f, ref_ff, ff;
      smoothed_with(DenseSimd::scalar, c, o, ws, ref_d);
      smoothed_with(DenseSimd::scalar, c, o, ws, ref_f);
      smoothed_with(DenseSimd::scalar, cf, of, wsf, ref_ff);
      // The scalar reference is sane: unit normals or zero, counts 0..4, none at invalid pixels;
      // `missing` counts the pixels valid in single precision (1e39 is not) without a normal.
      std::size_t with = 0, lost = 0;
      for (std::size_t i = 0; i < c.size(); ++i) {
        const auto& n = ref_d.normals[i];
        REQUIRE(n.allFinite());
        REQUIRE(ref_d.count[i] <= 4);
        if (ref_d.count[i] > 0) {
          REQUIRE(c.valid(i));
          REQUIRE(n.norm() == Approx(1.0).epsilon(1e-6));
          ++with;
        } else {
          REQUIRE(n.isZero(0));
          lost += cf.valid(i) && i % c.width >= u0 && i % c.width < u1 && i / c.width >= v0 &&
                          i / c.width < v1
                      ? 1U
                      : 0U;
        }
      }
      CHECK(ref_d.missing == lost);
      compared += with;
      for (const auto k : simd) {
        INFO("simd " << int(k) << ", " << c.width << " x " << c.height << ", r " << r << " s " << s
                     << ", window " << u0 << ".." << u1 << " x " << v0 << ".." << v1);
        smoothed_with(k, c, o, ws, d);
        CHECK(same_bits(d, ref_d));
        smoothed_with(k, c, o, ws, f);
        CHECK(same_bits(f, ref_f));
        smoothed_with(k, cf, of, wsf, ff);
        CHECK(same_bits(ff, ref_ff));
      }
      // The public overload runs the best of them.
      scrubplan::dense_dual_triangulation_normals(c, o, ws, d);
      CHECK(same_bits(d, ref_d));
    }
  }
  CHECK(compared > 50000);
}

TEST_CASE("smoothed dense normals: no normal and no NaN where single precision overflows") {
  // A plane 1e30 m away: the box means are finite floats, but the triangles' cross products
  // (≈ (5e27)² per component) overflow, so no pixel gets a normal — zero vectors, count 0.
  const auto K = scrubplan::test::small_camera(40, 30);
  const scrubplan::test::Plane tilted{Eigen::Vector3d(0.3, 0.2, -1).normalized(), -0.8};
  auto plane = scrubplan::test::ray_cast(K, tilted);
  for (auto& p : plane.cloud.points) p *= 1.25e30;
  scrubplan::DenseNormalOptions<double> o;
  o.smoothing = 2;
  o.max_depth_jump_rel = 0.5;
  for (const auto k : available_simd()) {
    INFO("simd " << int(k));
    scrubplan::DenseNormalWorkspace<double> ws;
    scrubplan::DenseNormals<double> out;
    smoothed_with(k, plane.cloud, o, ws, out);
    CHECK(out.missing == plane.cloud.valid_count());
    for (std::size_t i = 0; i < out.normals.size(); ++i) {
      REQUIRE(out.count[i] == 0);
      REQUIRE(out.normals[i].isZero(0));
    }
  }
  // The same plane at 0.8 m (the scale is the only difference) has a normal everywhere.
  const auto near = scrubplan::test::ray_cast(K, tilted);
  const auto n = scrubplan::dense_dual_triangulation_normals(near.cloud, o);
  CHECK(n.missing == 0);
}
