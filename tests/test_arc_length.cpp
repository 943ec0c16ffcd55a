// Tests of scrubplan/curve/arc_length.hpp: lengths against closed forms, the paper's first-order
// step re-derived here from eq. 5–6, the corrected stepper's chord measured independently, and the
// Fig. 4 report against the sagitta bound.
#include "scrubplan/curve/arc_length.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "support/random_curves.hpp"
#include "support/tolerance.hpp"

using scrubplan::InterpolationOptions;
using scrubplan::Parametrization;
using scrubplan::Stepper;
using scrubplan::StepperOptions;
namespace test = scrubplan::test;

namespace {

// The parabola (t, a·t², 0), t ∈ [0, 1], as an exact quadratic B-spline (Bézier).
scrubplan::BSpline3d parabola(double a) {
  Eigen::Matrix3Xd c(3, 3);
  c << 0, 0.5, 1, 0, 0, a, 0, 0, 0;
  return scrubplan::BSpline3d(2, {0, 0, 0, 1, 1, 1}, c);
}

// ∫_0^t sqrt(1 + 4a²τ²) dτ in closed form.
double parabola_length(double a, double t) {
  const double k = 2 * a * t;
  return (k * std::sqrt(1 + k * k) + std::asinh(k)) / (4 * a);
}

scrubplan::BSpline3d fit(const Eigen::Matrix3Xd& pts) {
  auto f = scrubplan::interpolate(pts);
  REQUIRE(f.ok());
  return *f.spline;
}

}  // namespace

TEST_CASE("Arc length matches closed forms", "[arc_length]") {
  for (double a : {0.1, 1.0, 3.0}) {
    const auto s = parabola(a);
    CHECK(scrubplan::arc_length(s) == Approx(parabola_length(a, 1.0)).epsilon(1e-14));
    CHECK(scrubplan::arc_length_between(s, 0.2, 0.25) ==
          Approx(parabola_length(a, 0.25) - parabola_length(a, 0.2)).epsilon(1e-13));
  }
  // A straight line with a non-uniform parametrization: length = distance.
  Eigen::Matrix3Xd line(3, 7);
  for (int i = 0; i < 7; ++i) {
    const double t = std::pow(i / 6.0, 2);
    line.col(i) = Eigen::Vector3d(0.1, 0.2, 0.7) + t * Eigen::Vector3d(0.3, -0.1, 0.05);
  }
  CHECK(scrubplan::arc_length(fit(line)) ==
        Approx(Eigen::Vector3d(0.3, -0.1, 0.05).norm()).epsilon(1e-14));
}

TEMPLATE_TEST_CASE("The corrected stepper keeps every chord at l", "[arc_length]", float, double) {
  std::mt19937_64 rng(201);
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 4 + static_cast<int>(rng() % 200);
    const auto pts = trial % 2 ? test::scan_line<TestType>(rng, n, 0.002, 0.001)
                               : test::space_curve<TestType>(rng, n);
    const auto f = scrubplan::interpolate(pts);
    REQUIRE(f.ok());
    const TestType l = trial % 3 == 0 ? TestType(0.002) : TestType(0.0005 + 0.01 * (trial % 5));
    const auto out = scrubplan::sample_arc_length(*f.spline, l);
    REQUIRE(out.ok());
    const auto& sm = out.samples;
    REQUIRE(sm.size() >= 2);
    // Start at the first data point, end exactly at the last one.
    CHECK(sm.front().u == f.spline->u_min());
    CHECK(sm.back().u == f.spline->u_max());
    CHECK_THAT(sm.front().point, test::IsNear(pts.col(0), test::tol<TestType>(16)));
    CHECK_THAT(sm.back().point, test::IsNear(pts.col(n - 1), test::tol<TestType>(64)));
    // Every chord but the last is l: ≤ 1e-9·l in double (the bound). In float a point
    // with coordinates up to |P| is only known to ε_f·|P|, so a chord to ~64·ε_f·|P| / l relative.
    const double bound = std::is_same_v<TestType, double>
                             ? 1e-9
                             : 64 * static_cast<double>(test::eps<float>()) *
                                   static_cast<double>(pts.cwiseAbs().maxCoeff()) /
                                   static_cast<double>(l);
    double worst = 0;
    for (std::size_t i = 1; i + 1 < sm.size(); ++i) {
      const double chord = (sm[i].point - sm[i - 1].point).template cast<double>().norm();
      worst = std::max(worst, std::abs(chord - static_cast<double>(l)) / static_cast<double>(l));
      CHECK(sm[i].u > sm[i - 1].u);
      CHECK(sm[i].s > sm[i - 1].s);
    }
    INFO("trial " << trial << " n " << n << " l " << l);
    CHECK(worst <= bound);
    CHECK(static_cast<double>(out.max_fluctuation) == Approx(worst).margin(1e-6));
    // The final step lies in (0, l].
    const double last = (sm.back().point - sm[sm.size() - 2].point).template cast<double>().norm();
    CHECK(last > 0);
    CHECK(last <= static_cast<double>(l) * (1 + bound));
    CHECK(static_cast<double>(out.final_step) == Approx(last).margin(1e-6));
    // s at the end is the total arc length.
    CHECK(static_cast<double>(sm.back().s) ==
          Approx(static_cast<double>(scrubplan::arc_length(*f.spline)))
              .epsilon(std::is_same_v<TestType, double> ? 1e-7 : 2e-4));  // length_tolerance
  }
}

TEST_CASE("The first-order stepper is the paper's eq. 5-6 to round-off", "[arc_length]") {
  std::mt19937_64 rng(203);
  const auto pts = test::scan_line<double>(rng, 60, 0.004, 0.002);
  const auto s = fit(pts);
  StepperOptions<double> opt;
  opt.method = Stepper::first_order;
  const double l = 0.002;
  const auto out = scrubplan::sample_arc_length(s, l, opt);
  REQUIRE(out.ok());
  // Re-derive the sequence: Δu_i = l / sqrt((dx/du)² + (dy/du)² + (dz/du)²), u_i = Σ Δu.
  double u = 0;
  std::size_t i = 0;
  for (; u < 1.0; ++i) {
    REQUIRE(i < out.samples.size());
    CHECK(out.samples[i].u == Approx(u).margin(1e-15));
    const Eigen::Vector3d d = s.derivative(out.samples[i].u, 1);
    u = out.samples[i].u + l / std::sqrt(d.x() * d.x() + d.y() * d.y() + d.z() * d.z());
  }
  // The loop consumed every sample but the final one, which sits exactly at u = 1.
  CHECK(i == out.samples.size() - 1);
  CHECK(out.samples.back().u == 1.0);
}

TEST_CASE("The second-order step is l/σ − l²(p′·p″)/(2σ⁴)", "[arc_length]") {
  std::mt19937_64 rng(205);
  const auto s = fit(test::space_curve<double>(rng, 30));
  StepperOptions<double> opt;
  opt.method = Stepper::second_order;
  const double l = 0.01;
  const auto out = scrubplan::sample_arc_length(s, l, opt);
  REQUIRE(out.ok());
  for (std::size_t i = 0; i + 2 < out.samples.size(); ++i) {
    const double u = out.samples[i].u;
    const Eigen::Vector3d d1 = s.derivative(u, 1);
    const Eigen::Vector3d d2 = s.derivative(u, 2);
    const double sg = d1.norm();
    const double expected = u + l / sg - l * l * d1.dot(d2) / (2 * std::pow(sg, 4));
    CHECK(out.samples[i + 1].u == Approx(expected).epsilon(1e-13));
  }
  // The second-order chord error is O(l³): much smaller than first-order's O(l²) at small l.
  opt.method = Stepper::first_order;
  const auto first = scrubplan::sample_arc_length(s, 0.001, opt);
  opt.method = Stepper::second_order;
  const auto second = scrubplan::sample_arc_length(s, 0.001, opt);
  CHECK(second.max_fluctuation < first.max_fluctuation);
}

TEST_CASE("All steppers are exact on a uniformly parametrized straight line", "[arc_length]") {
  Eigen::Matrix3Xd line(3, 11);
  for (int i = 0; i <= 10; ++i) {
    line.col(i) = Eigen::Vector3d(0.2, 0.0, 0.8) + (i / 10.0) * Eigen::Vector3d(0.3, 0.04, 0);
  }
  const auto s = fit(line);
  const double L = Eigen::Vector3d(0.3, 0.04, 0).norm();
  for (auto m : {Stepper::first_order, Stepper::second_order, Stepper::corrected}) {
    StepperOptions<double> opt;
    opt.method = m;
    const auto out = scrubplan::sample_arc_length(s, 0.007, opt);
    REQUIRE(out.ok());
    CHECK(out.max_fluctuation <= 1e-12);
    CHECK(out.samples.size() == static_cast<std::size_t>(std::ceil(L / 0.007)) + 1);
    CHECK(out.final_step == Approx(L - 0.007 * std::floor(L / 0.007)).margin(1e-12));
    for (const auto& sm : out.samples) {
      CHECK_THAT(sm.tangent, test::IsNear(Eigen::Vector3d(0.3, 0.04, 0).normalized(), 1e-12));
    }
  }
}

TEST_CASE("Sample tangents are unit and match the curve direction", "[arc_length]") {
  std::mt19937_64 rng(207);
  const auto s = fit(test::space_curve<double>(rng, 40));
  const auto out = scrubplan::sample_arc_length(s, 0.005);
  REQUIRE(out.ok());
  for (const auto& sm : out.samples) {
    CHECK(sm.tangent.norm() == Approx(1.0).epsilon(1e-14));
    // Central difference of position in u (h = 1e-6: error h²|p'''|/6 ≲ 1e-9 relative).
    const double h = 1e-6;
    const double a = std::max(0.0, sm.u - h);
    const double b = std::min(1.0, sm.u + h);
    const Eigen::Vector3d fd = (s.evaluate(b) - s.evaluate(a)).normalized();
    CHECK_THAT(sm.tangent, test::IsNear(fd, 1e-5));
  }
}

TEST_CASE("Fig. 4 report: deviation of the sampled path from the data", "[arc_length]") {
  // Data on a circle of radius R: the sampled polyline deviates by at most the sagitta
  // l²/(8R) of a chord l (plus the spline's own, far smaller, deviation from the circle).
  const double R = 0.25;
  Eigen::Matrix3Xd arc(3, 40);
  for (int i = 0; i < 40; ++i) {
    const double t = 1.2 * i / 39.0;
    arc.col(i) << R * std::cos(t), R * std::sin(t), 0.7;
  }
  auto f = scrubplan::interpolate(arc);
  REQUIRE(f.ok());
  for (double l : {0.002, 0.01, 0.03}) {
    const auto out = scrubplan::sample_arc_length(*f.spline, l);
    const auto err = scrubplan::interpolation_error(f, out);
    REQUIRE(err.per_point.size() == 40);
    CHECK(err.max <= l * l / (8 * R) * 1.01 + 1e-7);
    CHECK(err.max_at_params <= 1e-15);
    CHECK(err.mean <= err.max);
  }
  // On a straight line the polyline contains the data exactly.
  Eigen::Matrix3Xd line(3, 5);
  line << 0, 1, 2, 3, 4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0;
  auto fl = scrubplan::interpolate(line);
  const auto err =
      scrubplan::interpolation_error(fl, scrubplan::sample_arc_length(*fl.spline, 0.3));
  CHECK(err.max <= 1e-12);
}

TEST_CASE("Stepper misuse throws, limits come back as a status", "[arc_length]") {
  const auto s = parabola(1.0);
  CHECK_THROWS_AS(scrubplan::sample_arc_length(s, 0.0), scrubplan::Error);
  CHECK_THROWS_AS(scrubplan::sample_arc_length(s, -0.1), scrubplan::Error);
  CHECK_THROWS_AS(scrubplan::sample_arc_length(s, std::numeric_limits<double>::quiet_NaN()),
                  scrubplan::Error);
  StepperOptions<double> opt;
  opt.max_samples = 100;
  const auto out = scrubplan::sample_arc_length(s, 1e-6, opt);
  CHECK(out.status == scrubplan::StepStatus::too_many_samples);
  CHECK(out.samples.size() == 100);
  // A cusp (all control points but one equal → zero derivative at the start).
  Eigen::Matrix3Xd c(3, 4);
  c << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0;
  const scrubplan::BSpline3d cusp(3, {0, 0, 0, 0, 1, 1, 1, 1}, c);
  const auto cu = scrubplan::sample_arc_length(cusp, 0.01);
  CHECK(cu.status == scrubplan::StepStatus::degenerate_tangent);
  // A step longer than the curve: just the two ends.
  const auto big = scrubplan::sample_arc_length(s, 10.0);
  REQUIRE(big.ok());
  CHECK(big.samples.size() == 2);
  CHECK(big.final_step == Approx(std::sqrt(2.0)));
}

TEST_CASE("Steps below the parameter resolution fail instead of looping", "[arc_length]") {
  // A line on the parameter domain [1, 2]: a step of 1e-17 m cannot move u in double.
  Eigen::Matrix3Xd c(3, 2);
  c << 0, 1, 0, 0, 0, 0;
  const scrubplan::BSpline3d line(1, {1, 1, 2, 2}, c);
  for (auto m : {Stepper::first_order, Stepper::second_order, Stepper::corrected}) {
    StepperOptions<double> opt;
    opt.method = m;
    opt.max_samples = 1000;
    const auto out = scrubplan::sample_arc_length(line, 1e-17, opt);
    CHECK(out.status == scrubplan::StepStatus::step_too_small);
    CHECK(out.samples.size() == 1);
  }
  // A step so small that l/σ underflows at u = 0 still terminates (reported, no hang).
  const scrubplan::BSpline3d line0(1, {0, 0, 1, 1}, c * 2.0);
  StepperOptions<double> opt;
  opt.max_samples = 100;
  const auto tiny =
      scrubplan::sample_arc_length(line0, std::numeric_limits<double>::denorm_min(), opt);
  CHECK_FALSE(tiny.ok());
}

TEST_CASE("Low-order Gauss rules are exact to degree 2N-1", "[arc_length][gauss]") {
  using scrubplan::detail::GaussLegendre2;
  using scrubplan::detail::GaussLegendre3;
  using scrubplan::detail::integrate;
  // ∫_{0.2}^{1.7} of t^3 and t^5 in closed form.
  const auto cube = [](double t) { return t * t * t - 2 * t; };
  const auto quint = [](double t) { return t * t * t * t * t + t * t; };
  const double a = 0.2;
  const double b = 1.7;
  CHECK(integrate<GaussLegendre2>(cube, a, b) ==
        Approx((std::pow(b, 4) - std::pow(a, 4)) / 4 - (b * b - a * a)).epsilon(1e-14));
  CHECK(integrate<GaussLegendre3>(quint, a, b) ==
        Approx((std::pow(b, 6) - std::pow(a, 6)) / 6 + (b * b * b - a * a * a) / 3).epsilon(1e-14));
}

TEST_CASE("Evaluator sampling: reuse, points on the spline, per-step lengths", "[arc_length]") {
  std::mt19937_64 rng(211);
  scrubplan::BSplineEvaluator<double, 3> ev;
  scrubplan::ArcLengthSampling<double, 3> out;
  for (int trial = 0; trial < 12; ++trial) {
    const int n = 5 + static_cast<int>(rng() % 150);
    const auto pts = trial % 2 ? test::scan_line<double>(rng, n, 0.006, 0.0005)
                               : test::space_curve<double>(rng, n);
    const auto f = scrubplan::interpolate(pts);
    REQUIRE(f.ok());
    const auto& s = *f.spline;
    ev.assign(s);
    // A large step on the wiggly space curves makes the per-step quadrature bisect.
    const double l = trial % 2 ? 0.002 : 0.05 + 0.02 * (trial % 3);
    REQUIRE(scrubplan::sample_arc_length(ev, l, {}, out) == scrubplan::StepStatus::ok);
    const auto by_spline = scrubplan::sample_arc_length(s, l);
    REQUIRE(by_spline.samples.size() == out.samples.size());
    INFO("trial " << trial << " n " << n << " l " << l);
    CHECK(out.max_newton_iterations == by_spline.max_newton_iterations);
    for (std::size_t i = 0; i < out.samples.size(); ++i) {
      const auto& a = out.samples[i];
      CHECK(a.u == by_spline.samples[i].u);  // same evaluator, same arithmetic
      CHECK(a.s == by_spline.samples[i].s);
      // The samples lie on the spline (de Boor) to round-off.
      CHECK_THAT(a.point, test::IsNear(s.evaluate(a.u), 64 * test::eps<double>()));
      if (i > 0) {
        // Each step's length against the adaptive G8/G5 quadrature of arc_length_between.
        const auto& b = out.samples[i - 1];
        const double ref = scrubplan::arc_length_between(s, b.u, a.u, 1e-12);
        CHECK(a.s - b.s == Approx(ref).epsilon(1e-7));
      }
    }
    CHECK(out.samples.back().s == Approx(scrubplan::arc_length(s)).epsilon(1e-7));
  }
  // The sample buffer is reused: sampling the same curve again keeps its storage.
  const auto* data = out.samples.data();
  REQUIRE(scrubplan::sample_arc_length(ev, 0.05, {}, out) == scrubplan::StepStatus::ok);
  REQUIRE(scrubplan::sample_arc_length(ev, 0.05, {}, out) == scrubplan::StepStatus::ok);
  CHECK(out.samples.data() == data);
  // An empty evaluator is misuse.
  const scrubplan::BSplineEvaluator<double, 3> empty;
  CHECK_THROWS_AS(scrubplan::sample_arc_length(empty, 0.01), scrubplan::Error);
}
