// Tests of scrubplan/scene/depth_noise.hpp: sample statistics of the axial error against σ(z) at
// several depths (and its z² growth), points kept on their rays, determinism and the standard's
// fixed mt19937_64 sequence, quantization steps (depth unit and disparity), and dropout rates
// against the stated probabilities (binomial tolerances), at grazing incidence and at edges.
#include "scrubplan/scene/depth_noise.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "scrubplan/math.hpp"
#include "scrubplan/scene/virtual_camera.hpp"

using scrubplan::DepthNoiseModel;
using scrubplan::PinholeIntrinsics;
using scrubplan::PointCloud;

namespace {

using Vec3 = Eigen::Vector3d;
using Normals = std::vector<Vec3>;
using scrubplan::kPi;
double deg(double d) {
  return d * kPi / 180;
}

// A fronto-parallel plane at depth z filling the image.
PointCloud<double> plane_cloud(const PinholeIntrinsics<double>& K, double z) {
  PointCloud<double> c(K.width, K.height);
  for (std::size_t v = 0; v < K.height; ++v) {
    for (std::size_t u = 0; u < K.width; ++u) {
      c.at(u, v) = K.deproject(double(u), double(v), z);
    }
  }
  return c;
}

// The model with only the axial noise of `m` (no quantization, no dropout).
DepthNoiseModel<double> axial_only(DepthNoiseModel<double> m) {
  m.depth_unit = 0;
  m.disparity_focal_baseline = m.disparity_step = 0;
  m.lateral_base_px = m.lateral_angle_px = 0;
  m.base_dropout = m.grazing_max = m.edge_dropout = 0;
  return m;
}

struct Stats {
  double mean = 0, std = 0;
  std::size_t n = 0;
};

Stats axial_error(const PointCloud<double>& truth, const scrubplan::NoisyDepth<double>& noisy) {
  Stats s;
  double sum = 0, sum2 = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (!noisy.valid[i]) continue;
    const double e = noisy.camera_p.points[i].z() - truth.points[i].z();
    sum += e;
    sum2 += e * e;
    ++s.n;
  }
  s.mean = sum / double(s.n);
  s.std = std::sqrt(sum2 / double(s.n) - s.mean * s.mean);
  return s;
}

// |observed − expected| count within 4σ of a sum of Bernoulli(p_i) draws.
void check_binomial(double observed, double expected, double variance) {
  INFO("observed " << observed << ", expected " << expected << " ± " << std::sqrt(variance));
  CHECK(std::abs(observed - expected) <= 4 * std::sqrt(variance) + 1);
}

}  // namespace

TEST_CASE("The presets state their published constants", "[depth_noise]") {
  const auto d = DepthNoiseModel<double>::d435_like();
  // RMS = z²·subpixel/(f·B), subpixel 0.08, f = ½·848/tan(45°) = 424 px, B = 0.050 m.
  CHECK(d.axial_sigma(1.0, 0) == Approx(0.08 / (0.5 * 848 / std::tan(deg(45)) * 0.050)));
  CHECK(d.axial_sigma(0.7, deg(50)) == Approx(0.49 * 0.0037735849).epsilon(1e-7));
  CHECK(d.depth_unit == 0.001);
  const auto k = DepthNoiseModel<double>::kinect_v1();
  // Nguyen et al. 2012: 0.0012 + 0.0019·(z − 0.4)², + 0.0001/√z·θ²/(π/2 − θ)² above 60°.
  CHECK(k.axial_sigma(1.0, deg(30)) == Approx(0.0012 + 0.0019 * 0.36));
  const double t = deg(70);
  CHECK(k.axial_sigma(2.25, t) ==
        Approx(0.0012 + 0.0019 * 1.85 * 1.85 + 0.0001 / 1.5 * t * t / std::pow(kPi / 2 - t, 2)));
  CHECK(k.lateral_sigma_px(t) == Approx(0.8 + 0.035 * t / (kPi / 2 - t)));
  // The Kinect's disparity step at 1.8 m: z²·(1/8 px)/(f·b) ≈ 9.3 mm (data/README.md: 9–10 mm).
  CHECK(1.8 * 1.8 * k.disparity_step / k.disparity_focal_baseline == Approx(0.00931).epsilon(0.01));
  // Dropout ramp.
  CHECK(d.grazing_probability(deg(70)) == 0);
  CHECK(d.grazing_probability(deg(77.5)) == Approx(0.5));
  CHECK(d.grazing_probability(deg(89)) == 1);
  CHECK(d.dropout_probability(0, true) == Approx(1 - 0.999 * 0.5));
}

TEST_CASE("The axial error has mean 0 and standard deviation σ(z), growing with z²",
          "[depth_noise]") {
  const auto K = PinholeIntrinsics<double>::d435_like();
  for (const auto& preset :
       {DepthNoiseModel<double>::d435_like(), DepthNoiseModel<double>::kinect_v1()}) {
    const auto model = axial_only(preset);
    std::vector<double> stds;
    for (double z : {0.5, 1.0, 2.0}) {
      const auto truth = plane_cloud(K, z);
      const auto noisy = scrubplan::apply_depth_noise(truth, {}, K, model, 7);
      const Stats s = axial_error(truth, noisy);
      const double sigma = model.axial_sigma(z, 0);
      INFO("z " << z << ": mean " << s.mean << ", std " << s.std << ", sigma " << sigma);
      REQUIRE(s.n == K.width * K.height);
      CHECK(std::abs(s.mean) < 4 * sigma / std::sqrt(double(s.n)));
      CHECK(s.std == Approx(sigma).epsilon(0.01));  // 1/√(2N) = 0.13 % sampling error
      stds.push_back(s.std);
    }
    if (preset.axial_base == 0) {  // the D435 model: pure z²
      CHECK(stds[1] / stds[0] == Approx(4).epsilon(0.02));
      CHECK(stds[2] / stds[1] == Approx(4).epsilon(0.02));
    }
  }
}

TEST_CASE("Noise on a rendered frame keeps every point on its pixel ray", "[depth_noise]") {
  // A large fronto-parallel plane at 0.7 m, rendered by the virtual camera.
  scrubplan::TriangleMesh<double> m;
  m.vertices = {{-2, -2, 0.7}, {2, -2, 0.7}, {2, 2, 0.7}, {-2, 2, 0.7}};
  m.triangles = {{0, 3, 2}, {0, 2, 1}};
  const auto K = PinholeIntrinsics<double>::d435_like();
  const auto frame = scrubplan::render_depth(m, K, Eigen::Isometry3d::Identity());
  REQUIRE(frame.valid_count() == K.width * K.height);
  const auto model = DepthNoiseModel<double>::d435_like();
  const auto noisy = scrubplan::apply_depth_noise(frame, model, 11);
  std::size_t n = 0;
  double sum2 = 0;
  for (std::size_t v = 0; v < K.height; ++v) {
    for (std::size_t u = 0; u < K.width; ++u) {
      const std::size_t i = v * K.width + u;
      const Vec3 q = noisy.camera_p.points[i];
      REQUIRE(bool(noisy.valid[i]) == PointCloud<double>::is_valid(q));  // no NaN-poisoning
      if (!noisy.valid[i]) continue;
      ++n;
      CHECK(q.x() == Approx((double(u) - K.cx) * q.z() / K.fx).margin(1e-12));
      CHECK(q.y() == Approx((double(v) - K.cy) * q.z() / K.fy).margin(1e-12));
      CHECK(std::abs(q.z() / 0.001 - std::round(q.z() / 0.001)) < 1e-9);  // whole millimetres
      sum2 += std::pow(q.z() - 0.7, 2);
    }
  }
  // The quantized error variance is σ² + unit²/12 (Sheppard's correction) to within sampling.
  const double sigma = model.axial_sigma(0.7, 0);
  CHECK(std::sqrt(sum2 / double(n)) == Approx(std::sqrt(sigma * sigma + 1e-6 / 12)).epsilon(0.02));
  // Only the base rate drops pixels here (no edges, incidence ≤ 33°).
  check_binomial(double(K.width * K.height - n), 0.001 * double(K.width * K.height),
                 0.001 * 0.999 * double(K.width * K.height));
}

TEST_CASE("The noise is deterministic for a seed and built on the standard mt19937_64",
          "[depth_noise]") {
  // [rand.predef]: the 10000th invocation of a default-constructed mt19937_64 is fixed.
  scrubplan::detail::NoiseRandom r(5489u);
  for (int k = 1; k < 10000; ++k) r.engine()();
  CHECK(r.engine()() == 9981545732273789042ull);
  // Box–Muller moments over 10⁶ samples: mean 0, variance 1, kurtosis 3.
  scrubplan::detail::NoiseRandom g(1);
  double s1 = 0, s2 = 0, s4 = 0;
  const int N = 1000000;
  for (int k = 0; k < N / 2; ++k) {
    double a, b;
    scrubplan::detail::NoiseRandom::box_muller(g.uniform(), g.uniform(), a, b);
    for (double x : {a, b}) {
      s1 += x;
      s2 += x * x;
      s4 += x * x * x * x;
    }
  }
  CHECK(std::abs(s1 / N) < 0.005);
  CHECK(s2 / N == Approx(1).epsilon(0.005));
  CHECK(s4 / N == Approx(3).epsilon(0.02));

  const auto K = PinholeIntrinsics<double>::d435_like();
  auto truth = plane_cloud(K, 0.9);
  const auto model = DepthNoiseModel<double>::d435_like();
  const auto a = scrubplan::apply_depth_noise(truth, {}, K, model, 42);
  const auto b = scrubplan::apply_depth_noise(truth, {}, K, model, 42);
  const auto c = scrubplan::apply_depth_noise(truth, {}, K, model, 43);
  std::size_t differ = 0, valid = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    REQUIRE(a.valid[i] == b.valid[i]);
    if (a.valid[i]) {
      REQUIRE(a.camera_p.points[i] == b.camera_p.points[i]);
      ++valid;
      differ += (c.valid[i] && c.camera_p.points[i] == a.camera_p.points[i]) ? 0U : 1U;
    }
  }
  // With σ = 3.1 mm and 1 mm units, two seeds give the same value at ≈ 13 % of the pixels.
  CHECK(double(differ) > 0.8 * double(valid));
  // A pixel's noise depends only on the seed and its index: removing a pixel changes no other
  // value; only its four neighbours may now drop out (they become edge pixels).
  const std::size_t gone = 1000 + 100 * K.width;
  truth.points[gone] = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
  const auto d = scrubplan::apply_depth_noise(truth, {}, K, model, 42);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (i == gone) {
      CHECK(d.valid[i] == 0);
      continue;
    }
    const bool neighbour =
        i + 1 == gone || i == gone + 1 || i + K.width == gone || i == gone + K.width;
    if (!neighbour) REQUIRE(d.valid[i] == a.valid[i]);
    if (a.valid[i] && d.valid[i]) REQUIRE(d.camera_p.points[i] == a.camera_p.points[i]);
  }
}

TEST_CASE("Quantization: depth units and disparity steps", "[depth_noise]") {
  const PinholeIntrinsics<double> K{400, 10, 400, 400, 199.5, 4.5};
  // A slanted strip: z from 1.7 to 1.9 m across the columns.
  PointCloud<double> truth(K.width, K.height);
  for (std::size_t v = 0; v < K.height; ++v) {
    for (std::size_t u = 0; u < K.width; ++u) {
      truth.at(u, v) = K.deproject(double(u), double(v), 1.7 + 0.2 * double(u) / 399);
    }
  }
  SECTION("depth unit only: round to the nearest millimetre") {
    auto model = DepthNoiseModel<double>::none();
    model.depth_unit = 0.001;
    const auto noisy = scrubplan::apply_depth_noise(truth, {}, K, model, 1);
    REQUIRE(noisy.valid_count() == truth.size());
    for (std::size_t i = 0; i < truth.size(); ++i) {
      const double z = noisy.camera_p.points[i].z(), z0 = truth.points[i].z();
      CHECK(std::abs(z / 0.001 - std::round(z / 0.001)) < 1e-9);
      CHECK(std::abs(z - z0) <= 0.0005 + 1e-12);
    }
  }
  SECTION("Kinect disparity steps of 1/8 px: ≈ 9.3 mm apart at 1.8 m") {
    auto model = DepthNoiseModel<double>::kinect_v1();
    model.axial_base = model.axial_quadratic = model.axial_angle = 0;
    model.lateral_base_px = model.lateral_angle_px = 0;
    model.base_dropout = model.grazing_max = model.edge_dropout = 0;
    const auto noisy = scrubplan::apply_depth_noise(truth, {}, K, model, 1);
    REQUIRE(noisy.valid_count() == truth.size());
    std::vector<double> levels;
    const double fb = model.disparity_focal_baseline, q = model.disparity_step;
    for (std::size_t u = 0; u < K.width; ++u) {
      const double z = noisy.camera_p.at(u, 5).z();
      // z is fb/(k·q) for the integer k nearest to fb/(z0·q), rounded to the millimetre.
      const double k = std::round(fb / (truth.at(u, 5).z() * q));
      CHECK(z == Approx(std::round(fb / (k * q) / 0.001) * 0.001).margin(1e-12));
      if (levels.empty() || z != levels.back()) levels.push_back(z);
    }
    REQUIRE(levels.size() > 15);
    for (std::size_t j = 1; j < levels.size(); ++j) {
      const double zm = 0.5 * (levels[j] + levels[j - 1]);
      CHECK(levels[j] - levels[j - 1] == Approx(zm * zm * q / fb).margin(0.0011));
    }
  }
}

TEST_CASE("Grazing dropouts follow the stated ramp of the incidence angle", "[depth_noise]") {
  SECTION("prescribed normals, one incidence angle per column block") {
    const std::vector<double> angles = {50, 72, 76, 80, 84, 87};
    const PinholeIntrinsics<double> K{600, 100, 500, 500, 299.5, 49.5};
    const auto truth = plane_cloud(K, 1.0);
    Normals normals(truth.size());
    for (std::size_t v = 0; v < K.height; ++v) {
      for (std::size_t u = 0; u < K.width; ++u) {
        const Vec3 r = truth.at(u, v).normalized();
        const Vec3 axis = r.cross(Vec3::UnitX()).normalized();
        normals[v * K.width + u] = Eigen::AngleAxisd(deg(angles[u / 100]), axis) * (-r);
      }
    }
    auto model = DepthNoiseModel<double>::d435_like();
    model.depth_unit = 0;
    const auto noisy = scrubplan::apply_depth_noise(truth, normals, K, model, 3);
    for (std::size_t b = 0; b < angles.size(); ++b) {
      std::size_t dropped = 0;
      for (std::size_t v = 0; v < K.height; ++v) {
        for (std::size_t u = 100 * b; u < 100 * (b + 1); ++u)
          dropped += noisy.valid[v * K.width + u] ? 0U : 1U;
      }
      const double p = model.dropout_probability(deg(angles[b]), false);
      // The test's own ramp: 0 up to 70°, linear to 1 at 85°, times the 0.1 % base rate.
      const double ramp = std::clamp((angles[b] - 70) / 15, 0.0, 1.0);
      CHECK(p == Approx(1 - 0.999 * (1 - ramp)));
      INFO("incidence " << angles[b] << " deg");
      check_binomial(double(dropped), 1e4 * p, 1e4 * p * (1 - p));
    }
  }
  SECTION("a rendered plane tilted toward grazing incidence") {
    // Normal 75° from the optical axis: incidences from ≈ 50° to 90° across the image.
    const Vec3 n = Eigen::AngleAxisd(deg(75), Vec3::UnitY()) * Vec3(0, 0, -1);
    const Vec3 c(0, 0, 1);
    const Vec3 e1 = n.unitOrthogonal() * 20, e2 = n.cross(e1.normalized()) * 20;
    scrubplan::TriangleMesh<double> m;
    m.vertices = {c - e1 - e2, c + e1 - e2, c + e1 + e2, c - e1 + e2};
    m.triangles = {{0, 1, 2}, {0, 2, 3}};
    if (m.face_normal(0).dot(n) < 0) m.triangles = {{0, 2, 1}, {0, 3, 2}};
    const auto K = PinholeIntrinsics<double>::d435_like();
    const auto frame = scrubplan::render_depth(m, K, Eigen::Isometry3d::Identity());
    auto model = DepthNoiseModel<double>::d435_like();
    model.edge_dropout = 0;
    const auto noisy = scrubplan::apply_depth_noise(frame, model, 5);
    double expected = 0, variance = 0, observed = 0;
    std::size_t grazing = 0;
    for (std::size_t i = 0; i < frame.valid.size(); ++i) {
      if (!frame.valid[i]) continue;
      const Vec3 p = frame.camera_p.points[i];
      const double theta = std::acos(std::abs(n.dot(p.normalized())));
      const double pd = model.dropout_probability(theta, false);
      expected += pd;
      variance += pd * (1 - pd);
      observed += noisy.valid[i] ? 0 : 1;
      grazing += theta > deg(70) ? 1U : 0U;
    }
    CHECK(grazing > 50000);
    check_binomial(observed, expected, variance);
  }
}

TEST_CASE("Pixels next to a depth discontinuity drop out", "[depth_noise]") {
  const PinholeIntrinsics<double> K{200, 100, 200, 200, 99.5, 49.5};
  // Left half at 0.6 m, right half at 0.8 m (a 0.2 m step between columns 99 and 100), and a
  // hole (no data) at rows 40..59, columns 20..39; a 1 cm step (below the threshold) at column 150.
  PointCloud<double> truth(K.width, K.height);
  for (std::size_t v = 0; v < K.height; ++v) {
    for (std::size_t u = 0; u < K.width; ++u) {
      const double z = u < 100 ? 0.6 : (u < 150 ? 0.8 : 0.81);
      if (!(v >= 40 && v < 60 && u >= 20 && u < 40))
        truth.at(u, v) = K.deproject(double(u), double(v), z);
    }
  }
  auto model = DepthNoiseModel<double>::none();
  model.edge_jump = 0.02;
  model.edge_dropout = 1;
  const auto is_step = [](std::size_t u) { return u == 99 || u == 100; };
  const auto is_rim = [](std::size_t u, std::size_t v) {
    const bool in_hole = v >= 40 && v < 60 && u >= 20 && u < 40;
    const bool near_hole =
        (v >= 39 && v < 61 && u >= 20 && u < 40) || (v >= 40 && v < 60 && u >= 19 && u < 41);
    return near_hole && !in_hole;
  };
  for (bool at_invalid : {true, false}) {
    model.edge_at_invalid = at_invalid;
    const auto noisy = scrubplan::apply_depth_noise(truth, {}, K, model, 9);
    for (std::size_t v = 0; v < K.height; ++v) {
      for (std::size_t u = 0; u < K.width; ++u) {
        const bool hole = !truth.valid(v * K.width + u);
        const bool expect_drop = hole || is_step(u) || (at_invalid && is_rim(u, v));
        INFO("edge_at_invalid " << at_invalid << " pixel " << u << ", " << v);
        REQUIRE(bool(noisy.valid[v * K.width + u]) == !expect_drop);
      }
    }
  }
  model.edge_dropout = 0.5;
  model.edge_at_invalid = false;
  const auto noisy = scrubplan::apply_depth_noise(truth, {}, K, model, 10);
  std::size_t dropped = 0;
  for (std::size_t v = 0; v < K.height; ++v) {
    for (std::size_t u : {99, 100}) dropped += noisy.valid[v * K.width + u] ? 0U : 1U;
  }
  check_binomial(double(dropped), 100, 50);
  CHECK(noisy.valid_count() == truth.valid_count() - dropped);
}

TEST_CASE("Base dropouts, exact pass-through and lateral noise", "[depth_noise]") {
  const auto K = PinholeIntrinsics<double>::d435_like();
  auto truth = plane_cloud(K, 0.8);
  for (std::size_t i = 0; i < 5000; ++i) truth.points[i] = Vec3::Constant(std::nan(""));
  // none(): the input unchanged, NaN where it was NaN.
  const auto same = scrubplan::apply_depth_noise(truth, {}, K, DepthNoiseModel<double>::none(), 1);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    REQUIRE(bool(same.valid[i]) == truth.valid(i));
    if (truth.valid(i)) REQUIRE(same.camera_p.points[i] == truth.points[i]);
  }
  auto model = DepthNoiseModel<double>::none();
  model.base_dropout = 0.05;
  const auto dropped = scrubplan::apply_depth_noise(truth, {}, K, model, 2);
  const double n = double(truth.valid_count());
  check_binomial(n - double(dropped.valid_count()), 0.05 * n, 0.05 * 0.95 * n);
  // Kinect lateral noise: at θ = 0, σ_L = 0.8 px, so (u − u_ray) has std 0.8 px.
  auto lat = DepthNoiseModel<double>::none();
  lat.lateral_base_px = 0.8;
  const auto moved = scrubplan::apply_depth_noise(truth, {}, K, lat, 4);
  double s2 = 0;
  std::size_t m = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (!moved.valid[i]) continue;
    const Vec3 q = moved.camera_p.points[i];
    const double du = q.x() * K.fx / q.z() - truth.points[i].x() * K.fx / truth.points[i].z();
    s2 += du * du;
    ++m;
    REQUIRE(q.z() == truth.points[i].z());
  }
  CHECK(std::sqrt(s2 / double(m)) == Approx(0.8).epsilon(0.01));
}

TEST_CASE("Misuse of the noise model throws", "[depth_noise]") {
  const auto K = PinholeIntrinsics<double>::d435_like();
  const auto truth = plane_cloud(K, 0.8);
  auto bad = DepthNoiseModel<double>::d435_like();
  bad.base_dropout = 1.5;
  CHECK_THROWS_AS(scrubplan::apply_depth_noise(truth, {}, K, bad, 1), scrubplan::Error);
  bad = DepthNoiseModel<double>::d435_like();
  bad.grazing_end = bad.grazing_start;
  CHECK_THROWS_AS(scrubplan::apply_depth_noise(truth, {}, K, bad, 1), scrubplan::Error);
  bad = DepthNoiseModel<double>::d435_like();
  bad.disparity_step = 0.125;  // without f·b
  CHECK_THROWS_AS(scrubplan::apply_depth_noise(truth, {}, K, bad, 1), scrubplan::Error);
  const auto good = DepthNoiseModel<double>::d435_like();
  CHECK_THROWS_AS(scrubplan::apply_depth_noise(truth, Normals(3), K, good, 1), scrubplan::Error);
  const auto K2 = PinholeIntrinsics<double>::kinect_v1();
  PointCloud<double> small(320, 240);
  CHECK_THROWS_AS(scrubplan::apply_depth_noise(small, {}, K2, good, 1), scrubplan::Error);
}

TEST_CASE("The noise model runs in float", "[depth_noise]") {
  const auto K = PinholeIntrinsics<float>::d435_like();
  PointCloud<float> truth(K.width, K.height);
  for (std::size_t v = 0; v < K.height; ++v) {
    for (std::size_t u = 0; u < K.width; ++u)
      truth.at(u, v) = K.deproject(float(u), float(v), 1.0f);
  }
  auto model = DepthNoiseModel<float>::d435_like();
  model.depth_unit = 0;
  model.base_dropout = 0;
  const auto noisy = scrubplan::apply_depth_noise(truth, {}, K, model, 7);
  double s2 = 0;
  for (std::size_t i = 0; i < truth.size(); ++i)
    s2 += std::pow(double(noisy.camera_p.points[i].z()) - 1.0, 2);
  CHECK(std::sqrt(s2 / double(truth.size())) ==
        Approx(double(model.axial_sigma(1.0f, 0.0f))).epsilon(0.01));
}
