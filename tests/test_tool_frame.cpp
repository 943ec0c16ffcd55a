// Tests of scrubplan/frames/tool_frame.hpp: the frame of eq. 10 (orthonormal, det 1, K = −n
// exactly, I along the tangent's projection computed by an independent formula), degenerate
// statuses, the flange offset of eq. 15, base_T_camera composition done by hand, and the
// contour-angle threshold of eq. 18 on analytic paths (a circle arc: constant turning angle; a
// polyline with known corners; a straight line whose normal twists at a known rate) in both modes.
#include "scrubplan/frames/tool_frame.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <random>
#include <type_traits>
#include <vector>

#include "scrubplan/math.hpp"
#include "support/random_curves.hpp"
#include "support/tolerance.hpp"

namespace test = scrubplan::test;
using scrubplan::FrameStatus;
using scrubplan::OrientationMode;
using scrubplan::PathFrameOptions;
using scrubplan::Pose3;

namespace {

using scrubplan::kPi;
constexpr double kDeg = kPi / 180;

template <typename T>
Eigen::Vector3<T> random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Vector3d v(g(rng), g(rng), g(rng));
  return v.normalized().cast<T>();
}

template <typename T>
Pose3<T> random_pose(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  Pose3<T> X = Pose3<T>::Identity();
  X.linear() = q.normalized().toRotationMatrix().cast<T>();
  X.translation() = Eigen::Vector3d(g(rng), g(rng), g(rng)).cast<T>();
  return X;
}

template <typename T>
using Cols = Eigen::Matrix<T, 3, Eigen::Dynamic>;

// A path: points, tangents, normals.
template <typename T>
struct Path {
  Cols<T> p, t, n;
  explicit Path(int count) : p(3, count), t(3, count), n(3, count) {}
};

// A circle arc of radius r in the plane z = z0, step dphi, normals radial outward (a cylinder
// seen from its axis' side): the polyline turns by exactly dphi at every interior sample and
// the normal turns by dphi per sample.
template <typename T>
Path<T> circle_arc(int count, double r, double dphi, double z0 = 0.7) {
  Path<T> a(count);
  for (int i = 0; i < count; ++i) {
    const double phi = i * dphi;
    a.p.col(i) = Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z0).cast<T>();
    a.t.col(i) = Eigen::Vector3d(-std::sin(phi), std::cos(phi), 0).cast<T>();
    a.n.col(i) = Eigen::Vector3d(std::cos(phi), std::sin(phi), 0).cast<T>();
  }
  return a;
}

// A straight line along x, step h, whose normal twists about x at omega rad/m (a helicoid):
// turning angles are 0, the normal at sample i is omega·i·h from the first.
template <typename T>
Path<T> twisted_line(int count, double h, double omega) {
  Path<T> a(count);
  for (int i = 0; i < count; ++i) {
    const double s = i * h;
    a.p.col(i) = Eigen::Vector3d(s, 0.05, 0.7).cast<T>();
    a.t.col(i) = Eigen::Vector3d::UnitX().cast<T>();
    a.n.col(i) = Eigen::Vector3d(0, std::sin(omega * s), -std::cos(omega * s)).cast<T>();
  }
  return a;
}

}  // namespace

TEMPLATE_TEST_CASE("Tool frame: orthonormal, det 1, K = -n, I along the projected tangent",
                   "[tool_frame]", float, double) {
  using T = TestType;
  using V = Eigen::Vector3<T>;
  std::mt19937_64 rng(test::env_or("SCRUBPLAN_SEED", 1701));
  std::uniform_real_distribution<double> len(0.01, 100.0);
  const int count = static_cast<int>(test::env_or("SCRUBPLAN_COUNT", 20000));
  for (int k = 0; k < count; ++k) {
    const V n = random_unit<T>(rng);
    V t = random_unit<T>(rng) * static_cast<T>(len(rng));
    if (std::abs(t.normalized().dot(n)) > T(0.999)) {
      continue;  // near-parallel cases are below
    }
    const scrubplan::ToolFrame<T> f = scrubplan::tool_frame<T>(n, t);
    INFO("case " << k << " n = " << n.transpose() << " t = " << t.transpose());
    REQUIRE(f.ok());
    CHECK_THAT(f.K(), test::IsNear(V(-n), 0.0));  // bit for bit
    CHECK_THAT(Eigen::Matrix3<T>(f.R.transpose() * f.R),
               test::IsNear(Eigen::Matrix3<T>::Identity(), test::tol<T>(8)));
    CHECK(std::abs(f.R.determinant() - T(1)) <= test::tol<T>(8));
    CHECK(std::abs(f.I().dot(f.K())) <= test::tol<T>(4));
    CHECK_THAT(f.J(), test::IsNear(V(f.K().cross(f.I())), 0.0));
    // The projection by the triple product K × (t × K) (= t − (t·K)K for unit K), normalized.
    const V K = -n;
    const V ref = K.cross(t.cross(K)).normalized();
    // Its error is ~ε/sin∠(t, K) ≤ 45ε here (|t·n| ≤ 0.999).
    CHECK_THAT(f.I(), test::IsNear(ref, test::tol<T>(64)));
    CHECK(f.I().dot(t) > T(0));
  }
}

TEMPLATE_TEST_CASE("Tool frame: non-unit normals, scale-free tangents", "[tool_frame]", float,
                   double) {
  using T = TestType;
  using V = Eigen::Vector3<T>;
  const V n(T(0.3), T(-0.4), T(-1.2));  // |n| = 1.3
  const V t(T(1), T(0.5), T(0));
  const auto f = scrubplan::tool_frame<T>(n, t);
  REQUIRE(f.ok());
  CHECK_THAT(f.K(), test::IsNear(V(-n / T(1.3)), test::tol<T>(2)));
  // The tangent's length and any component along n do not matter.
  const auto g = scrubplan::tool_frame<T>(n, V(T(1e-20) * t + T(1e-20) * n));
  const auto h = scrubplan::tool_frame<T>(n, V(T(1e20) * t));
  const auto k = scrubplan::tool_frame<T>(n, V(t + T(7) * n));
  REQUIRE(g.ok());
  REQUIRE(h.ok());
  REQUIRE(k.ok());
  CHECK_THAT(g.R, test::IsNear(f.R, test::tol<T>(16)));
  CHECK_THAT(h.R, test::IsNear(f.R, test::tol<T>(16)));
  CHECK_THAT(k.R, test::IsNear(f.R, test::tol<T>(64)));
  // Tiny and huge normals (squared norms that under- or overflow: 1e-30 in float, max/4) are
  // rescaled, not rejected.
  for (T scale : {T(1e-30), std::numeric_limits<T>::max() / T(4)}) {
    INFO("scale " << scale);
    const auto g2 = scrubplan::tool_frame<T>(V(scale * n / T(1.3)), t);
    REQUIRE(g2.ok());
    CHECK_THAT(g2.R, test::IsNear(f.R, test::tol<T>(16)));
  }
  // The surface plane's own tangent comes back unchanged (n = −z, t in the xy plane).
  const auto p = scrubplan::tool_frame<T>(V(0, 0, -1), V(T(0.6), T(0.8), 0));
  CHECK_THAT(p.I(), test::IsNear(V(T(0.6), T(0.8), 0), test::tol<T>(1)));
  CHECK_THAT(p.K(), test::IsNear(V(0, 0, 1), 0.0));
  CHECK_THAT(p.J(), test::IsNear(V(T(-0.8), T(0.6), 0), test::tol<T>(1)));
}

TEMPLATE_TEST_CASE("Tool frame: degenerate input gives a status, never NaN", "[tool_frame]", float,
                   double) {
  using T = TestType;
  using V = Eigen::Vector3<T>;
  const T nan = std::numeric_limits<T>::quiet_NaN();
  const T inf = std::numeric_limits<T>::infinity();
  const V n(0, 0, -1);
  const V t(1, 0, 0);
  struct Case {
    V n, t;
    FrameStatus expected;
  };
  const T small = T(0.1) * scrubplan::default_min_tangent_sine<T>();
  const T large = T(10) * scrubplan::default_min_tangent_sine<T>();
  const std::vector<Case> cases = {
      {V(0, 0, 0), t, FrameStatus::zero_normal},
      {V(nan, 0, -1), t, FrameStatus::non_finite_normal},
      {V(0, inf, -1), t, FrameStatus::non_finite_normal},
      {n, V(0, 0, 0), FrameStatus::zero_tangent},
      {n, V(nan, 0, 0), FrameStatus::non_finite_tangent},
      {n, V(1, -inf, 0), FrameStatus::non_finite_tangent},
      {n, n, FrameStatus::tangent_parallel_to_normal},
      {n, V(T(-3) * n), FrameStatus::tangent_parallel_to_normal},
      {n, V(small, 0, 1), FrameStatus::tangent_parallel_to_normal},
      {n, V(large, 0, 1), FrameStatus::ok},
  };
  for (const Case& c : cases) {
    const auto f = scrubplan::tool_frame<T>(c.n, c.t);
    INFO("n = " << c.n.transpose() << " t = " << c.t.transpose() << ": "
                << scrubplan::to_string(f.status));
    CHECK(f.status == c.expected);
    CHECK(f.R.allFinite());
    if (!f.ok()) {
      CHECK_THAT(f.R, test::IsNear(Eigen::Matrix3<T>::Identity(), 0.0));
    } else {
      CHECK_THAT(f.I(), test::IsNear(V(1, 0, 0), test::tol<T>(4)));
    }
  }
  CHECK(std::string(scrubplan::to_string(FrameStatus::tangent_parallel_to_normal)) ==
        "tangent parallel to the normal");
}

TEMPLATE_TEST_CASE("Flange offset (eq. 15) and general flange_T_tool", "[tool_frame]", float,
                   double) {
  using T = TestType;
  using V = Eigen::Vector3<T>;
  std::mt19937_64 rng(1702);
  for (int k = 0; k < 200; ++k) {
    const V n = random_unit<T>(rng);
    const auto f = scrubplan::tool_frame<T>(n, random_unit<T>(rng));
    if (!f.ok()) {
      continue;
    }
    const V P = random_unit<T>(rng) * T(0.7);
    for (T press : {T(0), T(0.004), T(0.010)}) {
      const scrubplan::ToolGeometry<T> g{T(0.10), press};
      const T d = T(0.10) - press;
      // P + (d − δ)·a with a = n the outward normal, exactly.
      const V expected = P + d * n;
      CHECK_THAT(scrubplan::flange_position<T>(P, f.R, g), test::IsNear(expected, 0.0));
      const Pose3<T> base_T_flange = scrubplan::flange_pose<T>(scrubplan::make_pose<T>(f.R, P),
                                                               scrubplan::flange_T_tool<T>(g));
      CHECK_THAT(base_T_flange.translation(), test::IsNear(expected, 0.0));
      CHECK_THAT(base_T_flange.linear(), test::IsNear(f.R, 0.0));
      // The flange is d − δ from the contact point, on the skin's outer side.
      CHECK(std::abs((base_T_flange.translation() - P).norm() - d) <= test::tol<T>(4));
      CHECK((base_T_flange.translation() - P).dot(n) > T(0));
    }
  }
  // A tilted, offset tool: base_T_flange · flange_T_tool gives back base_T_tool.
  const Pose3<T> flange_T_tool = random_pose<T>(rng);
  const Pose3<T> base_T_tool = random_pose<T>(rng);
  const Pose3<T> base_T_flange = scrubplan::flange_pose<T>(base_T_tool, flange_T_tool);
  CHECK_THAT((base_T_flange * flange_T_tool).matrix(),
             test::IsNear(base_T_tool.matrix(), test::tol<T>(32)));
  // Misuse: the press depth is bounded by the 10 mm bristle compliance.
  using G = scrubplan::ToolGeometry<T>;
  CHECK_THROWS_WITH(scrubplan::flange_T_tool<T>(G{T(0.10), T(0.011)}),
                    Catch::Contains("press depth must be in [0, "));
  CHECK_THROWS_AS(scrubplan::flange_T_tool<T>(G{T(0.10), T(-0.001)}), scrubplan::Error);
  CHECK_THROWS_AS(scrubplan::flange_T_tool<T>(G{T(0.10), std::numeric_limits<T>::quiet_NaN()}),
                  scrubplan::Error);
  CHECK_THROWS_WITH(scrubplan::flange_T_tool<T>(G{T(0), T(0)}),
                    Catch::Contains("tool length must be finite and > 0"));
  CHECK_THROWS_AS(scrubplan::flange_T_tool<T>(G{T(0.005), T(0.006)}), scrubplan::Error);
  CHECK_THROWS_AS(
      scrubplan::flange_position<T>(V::Zero(), Eigen::Matrix3<T>::Identity(), G{T(0.10), T(0.02)}),
      scrubplan::Error);
  // Defaults: d = 0.10 m, δ = 0.
  CHECK(scrubplan::flange_T_tool<T>(G{}).translation().z() == T(0.10));
}

TEMPLATE_TEST_CASE("base_T_camera composition equals transforming by hand", "[tool_frame]", float,
                   double) {
  using T = TestType;
  using V = Eigen::Vector3<T>;
  std::mt19937_64 rng(1703);
  const Pose3<T> base_T_camera = random_pose<T>(rng);
  const Eigen::Matrix3<T> R = base_T_camera.linear();
  const V t = base_T_camera.translation();
  const V camera_p(T(0.1), T(-0.05), T(0.72));
  const V camera_n = V(T(0.1), T(0.2), T(-1)).normalized();
  const V camera_t = V(T(1), T(0.1), T(0.05));
  V by_hand_p;
  for (int r = 0; r < 3; ++r) {
    by_hand_p[r] = R(r, 0) * camera_p[0] + R(r, 1) * camera_p[1] + R(r, 2) * camera_p[2] + t[r];
  }
  CHECK_THAT(scrubplan::transform_point<T>(base_T_camera, camera_p),
             test::IsNear(by_hand_p, test::tol<T>(8)));
  CHECK_THAT(scrubplan::transform_direction<T>(base_T_camera, camera_n),
             test::IsNear(V(R * camera_n), test::tol<T>(2)));
  // Frames are equivariant: the frame of the transformed vectors is the transformed frame.
  const auto camera_f = scrubplan::tool_frame<T>(camera_n, camera_t);
  const auto base_f = scrubplan::tool_frame<T>(V(R * camera_n), V(R * camera_t));
  REQUIRE(camera_f.ok());
  REQUIRE(base_f.ok());
  CHECK_THAT(scrubplan::transform_rotation<T>(base_T_camera, camera_f.R),
             test::IsNear(base_f.R, test::tol<T>(16)));
  const Pose3<T> camera_T_tool = scrubplan::make_pose<T>(camera_f.R, camera_p);
  const Pose3<T> base_T_tool = scrubplan::transform_pose<T>(base_T_camera, camera_T_tool);
  CHECK_THAT(base_T_tool.translation(), test::IsNear(by_hand_p, test::tol<T>(8)));
  CHECK_THAT(base_T_tool.linear(), test::IsNear(base_f.R, test::tol<T>(16)));

  // The whole-path call with base_T_input equals planning the hand-transformed samples.
  auto arc = circle_arc<T>(15, 0.2, 7 * kDeg);
  Path<T> moved(15);
  for (int i = 0; i < 15; ++i) {
    moved.p.col(i) = R * arc.p.col(i) + t;
    moved.t.col(i) = R * arc.t.col(i);
    moved.n.col(i) = R * arc.n.col(i);
  }
  const auto a = scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, {}, base_T_camera);
  const auto b = scrubplan::plan_tool_frames(moved.p, moved.t, moved.n);
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  CHECK(a.report.updates == b.report.updates);
  for (int i = 0; i < 15; ++i) {
    CHECK_THAT(a.samples[i].base_T_flange.matrix(),
               test::IsNear(b.samples[i].base_T_flange.matrix(), test::tol<T>(16)));
  }
}

TEMPLATE_TEST_CASE("Contour threshold on a circle arc: all or no updates", "[tool_frame]", float,
                   double) {
  using T = TestType;
  const int m = 21;  // 20 steps of 3°: 60° of arc
  const double dphi = 3 * kDeg;
  const auto arc = circle_arc<T>(m, 0.2, dphi);
  PathFrameOptions<T> opt;
  REQUIRE(opt.contour_threshold == static_cast<T>(5 * kDeg));  // the paper's θ̄ = 5°

  // θ̄ = 5° > 3°: the first orientation is kept all along; the axis error at sample i is i·3°.
  const auto none = scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, opt);
  REQUIRE(none.ok());
  CHECK(none.report.updates == 1);
  CHECK(none.report.held == m - 1);
  CHECK(none.report.max_turning_angle == Approx(dphi).epsilon(test::tol<T>(1e6)));
  for (int i = 0; i < m; ++i) {
    const auto& s = none.samples[i];
    INFO("sample " << i);
    CHECK(s.orientation_updated == (i == 0));
    CHECK(s.axis_error == Approx(i * dphi).margin(test::tol<T>(64)));
    if (i > 0 && i < m - 1) {
      CHECK(s.turning_angle == Approx(dphi).epsilon(test::tol<T>(1e6)));
    } else {
      CHECK(s.turning_angle == T(0));
    }
    CHECK_THAT(s.base_T_tool.linear(), test::IsNear(none.samples[0].base_T_tool.linear(), 0.0));
  }
  CHECK(none.report.max_axis_error == Approx((m - 1) * dphi).margin(test::tol<T>(64)));
  CHECK(none.report.max_axis_error_index == static_cast<std::size_t>(m - 1));

  // θ̄ = 2° < 3°: every interior sample updates; the last (no θ) keeps sample m−2's frame.
  opt.contour_threshold = static_cast<T>(2 * kDeg);
  const auto all = scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, opt);
  REQUIRE(all.ok());
  CHECK(all.report.updates == m - 1);
  CHECK(all.report.held == 1);
  for (int i = 0; i < m - 1; ++i) {
    CHECK(all.samples[i].orientation_updated);
    CHECK(all.samples[i].axis_error == T(0));
    CHECK_THAT(Eigen::Vector3<T>(all.samples[i].base_T_tool.linear().col(2)),
               test::IsNear(Eigen::Vector3<T>(-arc.n.col(i)), 0.0));
  }
  CHECK(all.report.max_axis_error == Approx(dphi).margin(test::tol<T>(64)));
  CHECK(all.report.max_axis_error_index == static_cast<std::size_t>(m - 1));

  // θ̄ = 0 updates at every interior sample too, even where the path is straight.
  opt.contour_threshold = T(0);
  const auto line = twisted_line<T>(9, 0.01, 0.0);
  CHECK(scrubplan::plan_tool_frames(line.p, line.t, line.n, opt).report.updates == 8);
}

TEMPLATE_TEST_CASE("Contour threshold on a polyline with known corners", "[tool_frame]", float,
                   double) {
  using T = TestType;
  using V = Eigen::Vector3<T>;
  // Headings (deg) of the segments leaving samples 0..24; corners of 10°, 3°, 7° and −6° at
  // samples 5, 10, 15, 20. The plane z = 0.7 faces the camera: n = −z.
  const int m = 26;
  auto heading = [](int i) {
    return i < 5 ? 0.0 : i < 10 ? 10.0 : i < 15 ? 13.0 : i < 20 ? 20.0 : 14.0;
  };
  Path<T> path(m);
  Eigen::Vector3d p(0.1, -0.1, 0.7);
  for (int i = 0; i < m; ++i) {
    const double h = heading(std::min(i, m - 2)) * kDeg;
    path.p.col(i) = p.cast<T>();
    path.t.col(i) = Eigen::Vector3d(std::cos(h), std::sin(h), 0).cast<T>();
    path.n.col(i) = V(0, 0, -1);
    p += 0.004 * Eigen::Vector3d(std::cos(h), std::sin(h), 0);
  }
  const auto r = scrubplan::plan_tool_frames(path.p, path.t, path.n);
  REQUIRE(r.ok());
  // θ̄ = 5°: updates at sample 0 and the 10°, 7° and 6° corners; the 3° corner is skipped.
  CHECK(r.report.updates == 4);
  CHECK(r.report.held == static_cast<std::size_t>(m - 4));
  CHECK(r.report.degenerate == 0);
  CHECK(r.report.max_axis_error == T(0));  // the normal never changes
  CHECK(r.report.max_turning_angle == Approx(10 * kDeg).epsilon(test::tol<T>(1e6)));
  std::size_t last_update = 0;
  for (int i = 0; i < m; ++i) {
    const auto& s = r.samples[static_cast<std::size_t>(i)];
    INFO("sample " << i);
    const double corner = i == 5 ? 10 : i == 10 ? 3 : i == 15 ? 7 : i == 20 ? 6 : 0;
    CHECK(s.turning_angle == Approx(corner * kDeg).margin(test::tol<T>(1e6)));
    const bool expect_update = i == 0 || i == 5 || i == 15 || i == 20;
    CHECK(s.orientation_updated == expect_update);
    if (expect_update) {
      last_update = static_cast<std::size_t>(i);
      // I is the tangent at the update: the heading of the outgoing segment.
      CHECK_THAT(Eigen::Vector3<T>(s.base_T_tool.linear().col(0)),
                 test::IsNear(Eigen::Vector3<T>(path.t.col(i)), test::tol<T>(4)));
    }
    CHECK_THAT(s.base_T_tool.linear(),
               test::IsNear(r.samples[last_update].base_T_tool.linear(), 0.0));
    CHECK_THAT(s.base_T_tool.translation(), test::IsNear(V(path.p.col(i)), 0.0));
    // Tool z = K = +z (into the plane), I = the held heading h: R = [I J K] = Rz(h), so the
    // RPY are (0, 0, h).
    CHECK(std::abs(s.tool_rpy.x()) <= test::tol<T>(8));
    CHECK(std::abs(s.tool_rpy.y()) <= test::tol<T>(8));
    CHECK(s.tool_rpy.z() ==
          Approx(heading(static_cast<int>(last_update)) * kDeg).margin(test::tol<T>(64)));
    CHECK_THAT(s.flange_position(),
               test::IsNear(V(path.p.col(i) - T(0.10) * V(0, 0, 1)), test::tol<T>(2)));
  }
}

TEMPLATE_TEST_CASE("Max tool-axis error on a normal twisting at a known rate", "[tool_frame]",
                   float, double) {
  using T = TestType;
  const int m = 41;
  const double h = 0.005, omega = 2.0;  // 0.2 m of line, 2 rad/m: 0.4 rad in all
  const auto line = twisted_line<T>(m, h, omega);
  PathFrameOptions<T> opt;
  // Threshold mode: the line is straight, θ_i = 0 < θ̄: never updated; error = ω·s_i.
  const auto held = scrubplan::plan_tool_frames(line.p, line.t, line.n, opt);
  REQUIRE(held.ok());
  CHECK(held.report.updates == 1);
  for (int i = 0; i < m; ++i) {
    CHECK(held.samples[i].axis_error == Approx(omega * i * h).margin(test::tol<T>(64)));
  }
  CHECK(held.report.max_axis_error == Approx(omega * (m - 1) * h).margin(test::tol<T>(64)));
  CHECK(held.report.max_axis_error_index == static_cast<std::size_t>(m - 1));

  // Smooth mode, w = 0: the exact frame everywhere, zero error.
  opt.mode = OrientationMode::smooth;
  opt.smooth_half_window = 0;
  const auto exact = scrubplan::plan_tool_frames(line.p, line.t, line.n, opt);
  CHECK(exact.report.updates == m);
  CHECK(exact.report.max_axis_error == T(0));
  // w = 5: a symmetric window over frames turning at a constant rate about a fixed axis
  // averages to the centre frame, so the error stays at round-off (quaternion conversions).
  opt.smooth_half_window = 5;
  const auto smooth = scrubplan::plan_tool_frames(line.p, line.t, line.n, opt);
  CHECK(smooth.report.updates == m);
  CHECK(smooth.report.max_axis_error <= test::tol<T>(64));
  for (int i = 0; i < m; ++i) {
    CHECK_THAT(smooth.samples[i].base_T_tool.linear(),
               test::IsNear(exact.samples[i].base_T_tool.linear(), test::tol<T>(64)));
  }
  // A circle drawn on a plane facing +z, travelled counter-clockwise from (0, −r): the frames
  // are Rz(φ)·Rx(π), whose quaternions (0, cos φ/2, sin φ/2, 0) change their largest component
  // at φ = 270° from y > 0 to x < 0, where Eigen's matrix → quaternion conversion flips the
  // sign. The average is exact only with the signs aligned.
  {
    const int count = 73;
    const double step = 5 * kDeg;
    Path<T> flat(count);
    for (int i = 0; i < count; ++i) {
      const double phi = i * step;
      flat.p.col(i) = Eigen::Vector3d(0.1 * std::sin(phi), -0.1 * std::cos(phi), 0.7).cast<T>();
      flat.t.col(i) = Eigen::Vector3d(std::cos(phi), std::sin(phi), 0).cast<T>();
      flat.n.col(i) = Eigen::Vector3<T>::UnitZ();
    }
    const auto r = scrubplan::plan_tool_frames(flat.p, flat.t, flat.n, opt);
    for (int i = 0; i < count; ++i) {
      INFO("sample " << i);
      const Eigen::Matrix3<T> expected =
          (scrubplan::rot_z(i * step) * scrubplan::rot_x(kPi)).cast<T>();
      CHECK_THAT(r.samples[i].base_T_tool.linear(), test::IsNear(expected, test::tol<T>(64)));
    }
  }
  // The same on a full turn of the cylinder (rotation about z at a constant rate).
  const auto arc = circle_arc<T>(73, 0.15, 5 * kDeg);
  const auto full = scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, opt);
  CHECK(full.report.max_axis_error <= test::tol<T>(64));
  for (int i = 0; i < 73; ++i) {
    const auto own =
        scrubplan::tool_frame<T>(Eigen::Vector3<T>(arc.n.col(i)), Eigen::Vector3<T>(arc.t.col(i)));
    CHECK_THAT(full.samples[i].base_T_tool.linear(), test::IsNear(own.R, test::tol<T>(64)));
  }
}

TEST_CASE("Smooth mode suppresses normal noise", "[tool_frame]") {
  // A plane z = 0.7 facing the camera (true n = −z), a straight path along x, normals with
  // 2° of seeded tangential noise. The window average is closer to the true normal.
  std::mt19937_64 rng(test::env_or("SCRUBPLAN_SEED", 1704));
  std::normal_distribution<double> noise(0.0, 2 * kDeg);
  const int m = 400;
  Path<double> path(m);
  for (int i = 0; i < m; ++i) {
    path.p.col(i) = Eigen::Vector3d(0.002 * i, 0, 0.7);
    path.t.col(i) = Eigen::Vector3d::UnitX();
    path.n.col(i) = Eigen::Vector3d(noise(rng), noise(rng), -1).normalized();
  }
  auto rms_to_truth = [&](const scrubplan::PathFrames<double>& r) {
    double sum = 0;
    int count = 0;
    for (int i = 10; i < m - 10; ++i) {
      const Eigen::Vector3d K = r.samples[i].base_T_tool.linear().col(2);
      sum += std::pow(scrubplan::angle_between<double>(K, Eigen::Vector3d::UnitZ()), 2);
      ++count;
    }
    return std::sqrt(sum / count);
  };
  PathFrameOptions<double> opt;
  opt.mode = OrientationMode::smooth;
  opt.smooth_half_window = 0;
  const double raw = rms_to_truth(scrubplan::plan_tool_frames(path.p, path.t, path.n, opt));
  opt.smooth_half_window = 5;
  const auto smoothed_frames = scrubplan::plan_tool_frames(path.p, path.t, path.n, opt);
  const double smoothed = rms_to_truth(smoothed_frames);
  INFO("raw rms " << raw / kDeg << " deg, smoothed " << smoothed / kDeg << " deg");
  // Raw: the noise itself, 2°·√2 (two components). Averaging 11 frames: ~1/√11 of it.
  CHECK(raw == Approx(2 * kDeg * std::sqrt(2.0)).epsilon(0.1));
  CHECK(smoothed < raw / 2.5);
  // The reported error is against each sample's own (noisy) normal: about the raw noise.
  CHECK(smoothed_frames.report.max_axis_error > 2 * kDeg);
  CHECK(smoothed_frames.report.max_axis_error < 15 * kDeg);
}

TEMPLATE_TEST_CASE("Whole path: degenerate samples, statuses and misuse", "[tool_frame]", float,
                   double) {
  using T = TestType;
  using V = Eigen::Vector3<T>;
  const T nan = std::numeric_limits<T>::quiet_NaN();
  for (OrientationMode mode : {OrientationMode::contour_threshold, OrientationMode::smooth}) {
    INFO(scrubplan::to_string(mode));
    auto arc = circle_arc<T>(12, 0.2, 6 * kDeg);
    arc.p(1, 3) = nan;            // a hole in the cloud: no pose
    arc.n.col(6) = V::Zero();     // no normal: the orientation is held
    arc.t.col(8) = arc.n.col(8);  // tangent along the normal: held, but the error is measured
    arc.n.col(0) = V(nan, 0, 0);  // the first sample is bad: sample 1 sets the orientation
    PathFrameOptions<T> opt;
    opt.mode = mode;
    const auto r = scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, opt);
    CHECK_FALSE(r.ok());
    CHECK(r.report.samples == 12);
    CHECK(r.report.with_pose == 11);
    CHECK(r.report.degenerate == 4);
    CHECK(r.report.updates + r.report.held == 11);
    CHECK(r.samples[3].status == FrameStatus::non_finite_point);
    CHECK_FALSE(r.samples[3].has_pose);
    CHECK(r.samples[6].status == FrameStatus::zero_normal);
    CHECK(r.samples[8].status == FrameStatus::tangent_parallel_to_normal);
    CHECK(r.samples[0].status == FrameStatus::non_finite_normal);
    for (std::size_t i : {std::size_t(0), std::size_t(6), std::size_t(8)}) {
      CHECK(r.samples[i].has_pose);
      // Threshold mode holds the previous orientation at a bad sample; smooth mode averages
      // the valid neighbours in the window (not at the end sample 0, whose window is itself).
      const bool averaged = mode == OrientationMode::smooth && i != 0;
      CHECK(r.samples[i].orientation_updated == averaged);
    }
    CHECK(r.samples[8].axis_error > T(0));
    CHECK(r.samples[6].axis_error == T(0));
    for (const auto& s : r.samples) {
      CHECK(s.base_T_flange.matrix().allFinite());
      CHECK(s.tool_rpy.allFinite());
      CHECK(std::isfinite(s.axis_error));
    }
    // The first sample takes the first valid frame (sample 1) in threshold mode.
    if (mode == OrientationMode::contour_threshold) {
      CHECK_THAT(r.samples[0].base_T_tool.linear(),
                 test::IsNear(r.samples[1].base_T_tool.linear(), 0.0));
      CHECK(r.samples[1].orientation_updated);
      // θ is undefined next to the hole (samples 2, 4): held there; 5° < 6° elsewhere.
      CHECK_FALSE(r.samples[2].orientation_updated);
      CHECK_FALSE(r.samples[4].orientation_updated);
      CHECK(r.samples[5].orientation_updated);
      CHECK(r.report.updates == 5);  // samples 1, 5, 7, 9, 10
    }
  }
  // No valid frame at all: no poses, no NaN.
  Path<T> flat(5);
  flat.p.setZero();
  flat.t.setZero();
  flat.n.setZero();
  const auto empty = scrubplan::plan_tool_frames(flat.p, flat.t, flat.n);
  CHECK(empty.report.with_pose == 0);
  CHECK(empty.report.degenerate == 5);
  // Zero samples is not an error.
  const Cols<T> none(3, 0);
  const auto zero = scrubplan::plan_tool_frames(none, none, none);
  CHECK(zero.samples.empty());
  CHECK(zero.ok());
  // Misuse.
  const auto arc = circle_arc<T>(6, 0.2, 6 * kDeg);
  CHECK_THROWS_WITH(scrubplan::plan_tool_frames(arc.p, Cols<T>(arc.t.leftCols(5)), arc.n),
                    Catch::Contains("same number of columns, got 6, 5, 6"));
  Pose3<T> scaled = Pose3<T>::Identity();
  scaled.linear() *= T(2);
  CHECK_THROWS_WITH(scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, {}, scaled),
                    Catch::Contains("base_T_input must be a rigid transform"));
  PathFrameOptions<T> bad;
  bad.contour_threshold = T(-0.1);
  CHECK_THROWS_WITH(scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, bad),
                    Catch::Contains("contour threshold must be in [0, pi]"));
  bad = {};
  bad.smooth_half_window = -1;
  CHECK_THROWS_AS(scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, bad), scrubplan::Error);
  bad = {};
  bad.flange_T_tool.linear()(0, 0) = nan;
  CHECK_THROWS_WITH(scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, bad),
                    Catch::Contains("options.flange_T_tool"));
}

TEMPLATE_TEST_CASE("Whole path: std::vector input, continuous RPY, flange_T_tool", "[tool_frame]",
                   float, double) {
  using T = TestType;
  using V = Eigen::Vector3<T>;
  // A full turn of the circle: the tool yaw sweeps through ±π.
  const int m = 73;
  const auto arc = circle_arc<T>(m, 0.2, 5 * kDeg);
  std::vector<V> p, t, n;
  for (int i = 0; i < m; ++i) {
    p.push_back(arc.p.col(i));
    t.push_back(arc.t.col(i));
    n.push_back(arc.n.col(i));
  }
  PathFrameOptions<T> opt;
  opt.mode = OrientationMode::smooth;
  opt.smooth_half_window = 0;
  opt.flange_T_tool = scrubplan::flange_T_tool<T>({T(0.12), T(0.005)});
  const auto a = scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, opt);
  const auto b = scrubplan::plan_tool_frames<T>(p, t, n, opt);
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  int canonical_jumps = 0;
  for (int i = 0; i < m; ++i) {
    CHECK_THAT(a.samples[i].base_T_flange.matrix(),
               test::IsNear(b.samples[i].base_T_flange.matrix(), 0.0));
    // Flange 0.115 m behind the contact point, along +n.
    CHECK_THAT(a.samples[i].flange_position(),
               test::IsNear(V(arc.p.col(i) + T(0.115) * arc.n.col(i)), test::tol<T>(4)));
    CHECK_THAT(scrubplan::rpy_to_rotation<T>(a.samples[i].tool_rpy),
               test::IsNear(a.samples[i].base_T_tool.linear(), test::tol<T>(32)));
    if (i > 0) {
      canonical_jumps +=
          (a.samples[i].tool_rpy - a.samples[i - 1].tool_rpy).cwiseAbs().maxCoeff() > T(1);
    }
  }
  CHECK(canonical_jumps >= 1);
  // A tilted, offset tool: base_T_flange · flange_T_tool = base_T_tool at every sample.
  std::mt19937_64 rng(1705);
  PathFrameOptions<T> tilted = opt;
  tilted.flange_T_tool = random_pose<T>(rng);
  const auto d = scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, tilted);
  for (int i = 0; i < m; ++i) {
    CHECK_THAT((d.samples[i].base_T_flange * tilted.flange_T_tool).matrix(),
               test::IsNear(d.samples[i].base_T_tool.matrix(), test::tol<T>(64)));
  }
  opt.continuous_rpy = true;
  const auto c = scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, opt);
  for (int i = 1; i < m; ++i) {
    INFO("sample " << i);
    CHECK((c.samples[i].tool_rpy - c.samples[i - 1].tool_rpy).cwiseAbs().maxCoeff() <=
          T(5 * kDeg * 1.001));
    CHECK_THAT(scrubplan::rpy_to_rotation<T>(c.samples[i].tool_rpy),
               test::IsNear(c.samples[i].base_T_tool.linear(), test::tol<T>(64)));
  }
}

TEMPLATE_TEST_CASE("Deviation threshold: updates every ceil(θ̄/Δ) samples, error below θ̄",
                   "[tool_frame]", float, double) {
  using T = TestType;
  // The circle arc turns the frame by 3° a sample about a fixed axis: with θ̄ = 5° the own frame
  // reaches 6° ≥ θ̄ two samples after each update; the held error is then at most 3° < θ̄.
  const int m = 21;
  const double dphi = 3 * kDeg;
  const auto arc = circle_arc<T>(m, 0.2, dphi);
  PathFrameOptions<T> opt;
  opt.mode = OrientationMode::deviation_threshold;
  const auto r = scrubplan::plan_tool_frames(arc.p, arc.t, arc.n, opt);
  REQUIRE(r.ok());
  for (int i = 0; i < m; ++i) {
    INFO("sample " << i);
    CHECK(r.samples[i].orientation_updated == (i % 2 == 0));
    CHECK(r.samples[i].axis_error == Approx((i % 2) * dphi).margin(test::tol<T>(1e4)));
  }
  CHECK(r.report.updates == 11);
  CHECK(r.report.max_axis_error < static_cast<T>(5 * kDeg));
  // The twisting normal (straight line, no contour turn at all): the literal rule never
  // updates, the deviation rule keeps the error below θ̄ = 5° over 0.4 rad (23°) of twist.
  const double h = 0.005, omega = 2.0;
  const auto line = twisted_line<T>(41, h, omega);
  const auto t = scrubplan::plan_tool_frames(line.p, line.t, line.n, opt);
  CHECK(t.report.max_axis_error < static_cast<T>(5 * kDeg));
  // A step of ω·h = 0.01 rad: an update every ceil(5° / 0.573°) = 9 samples.
  CHECK(t.report.updates == 5);
  opt.mode = OrientationMode::contour_threshold;
  CHECK(scrubplan::plan_tool_frames(line.p, line.t, line.n, opt).report.max_axis_error ==
        Approx(omega * 40 * h).margin(test::tol<T>(64)));
}

TEMPLATE_TEST_CASE("rotation_angle_at_least agrees with the angle of a known relative rotation",
                   "[tool_frame]", float, double) {
  using T = TestType;
  using Mat = Eigen::Matrix3<T>;
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> angle(0.0, kPi);
  // b_R = a_R · AngleAxis(θ, axis): the relative rotation's angle is θ by construction. θ̄ on
  // either side of θ, at least a rounding margin away (float ~1e-6 rad, double ~1e-14 rad: the
  // tested sin(θ − θ̄) is of the order of θ − θ̄, against rounding of order ε).
  const double margin = std::is_same_v<T, float> ? 1e-3 : 1e-7;
  int checked = 0;
  for (int k = 0; k < 4000; ++k) {
    const Eigen::Matrix3d a_Rd = random_pose<double>(rng).linear();
    const double theta = k < 40 ? double(k) * kPi / 39 : angle(rng);
    const Eigen::Vector3d axis = random_unit<double>(rng);
    const Eigen::Matrix3d b_Rd = a_Rd * Eigen::AngleAxisd(theta, axis).toRotationMatrix();
    const Mat a_R = a_Rd.cast<T>(), b_R = b_Rd.cast<T>();
    for (const double bar : {theta - 10 * margin, theta + 10 * margin, 0.0, kPi, 5 * kDeg}) {
      if (bar < 0 || bar > kPi || std::abs(bar - theta) < margin) continue;
      const bool expect = theta >= bar;
      INFO("theta " << theta << " bar " << bar);
      CHECK(scrubplan::detail::rotation_angle_at_least<T>(a_R, b_R, T(std::cos(bar)),
                                                          T(std::sin(bar))) == expect);
      ++checked;
    }
  }
  CHECK(checked > 12000);
  // θ̄ = 0 holds for every rotation, the identity included; θ̄ = π (its cosine and sine as the
  // caller computes them in T: sin(float(π)) < 0) only for a half turn.
  const Mat I = Mat::Identity();
  CHECK(scrubplan::detail::rotation_angle_at_least<T>(I, I, T(1), T(0)));
  const T pi = T(kPi);
  CHECK_FALSE(scrubplan::detail::rotation_angle_at_least<T>(I, I, std::cos(pi), std::sin(pi)));
  const Mat small = Eigen::AngleAxis<T>(T(0.3), Eigen::Vector3<T>::UnitX()).toRotationMatrix();
  CHECK_FALSE(scrubplan::detail::rotation_angle_at_least<T>(I, small, std::cos(pi), std::sin(pi)));
  const Mat half = Eigen::Vector3<T>(1, -1, -1).asDiagonal();  // a half turn about x, exactly
  CHECK(scrubplan::detail::rotation_angle_at_least<T>(I, half, std::cos(pi), std::sin(pi)));
}
