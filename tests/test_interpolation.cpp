// Tests of scrubplan/curve/interpolation.hpp: the fit passes through its data, reproduces cubic
// polynomials, matches a dense solve and SciPy's make_interp_spline, and reports bad input.
#include "scrubplan/curve/interpolation.hpp"

#include <Eigen/Dense>
#include <array>
#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "support/random_curves.hpp"
#include "support/tolerance.hpp"

using scrubplan::DuplicatePolicy;
using scrubplan::FitStatus;
using scrubplan::InterpolationOptions;
using scrubplan::Parametrization;
namespace test = scrubplan::test;

namespace {

// Scale of a point set: the interpolation tolerance is relative to it.
template <typename Derived>
double extent(const Eigen::MatrixBase<Derived>& p) {
  return std::max(1.0, static_cast<double>(p.cwiseAbs().maxCoeff()));
}

// A cubic polynomial space curve c(t).
Eigen::Vector3d cubic(double t) {
  return {0.3 - 1.2 * t + 0.5 * t * t + 2.0 * t * t * t, 1.0 + 0.25 * t - 3.0 * t * t * t,
          -0.5 + 2.0 * t * t};
}

}  // namespace

TEMPLATE_TEST_CASE("Interpolation passes through its data points", "[interpolation]", float,
                   double) {
  std::mt19937_64 rng(101);
  for (const auto method :
       {Parametrization::chord_length, Parametrization::centripetal, Parametrization::uniform}) {
    for (int trial = 0; trial < 40; ++trial) {
      const int n = 2 + static_cast<int>(rng() % 300);
      const auto pts =
          trial % 2 ? test::scan_line<TestType>(rng, n) : test::space_curve<TestType>(rng, n);
      InterpolationOptions<TestType> opt;
      opt.parametrization = method;
      const auto fit = scrubplan::interpolate(pts, opt);
      INFO("method " << scrubplan::to_string(method) << " n " << n);
      REQUIRE(fit.ok());
      REQUIRE(fit.params.size() == static_cast<std::size_t>(n));
      CHECK(fit.params.front() == 0);
      CHECK(fit.params.back() == 1);
      CHECK(fit.spline->degree() == std::min(3, n - 1));
      // ≤ 1e-12 relative in double (the bound; the banded LU of a totally positive,
      // well-conditioned collocation matrix loses a few digits at most); float: 1e-4 relative.
      const double bound = (std::is_same_v<TestType, double> ? 1e-12 : 1e-4) * extent(pts);
      for (int i = 0; i < n; ++i) {
        CHECK(test::max_abs_diff(fit.spline->evaluate(fit.params[static_cast<std::size_t>(i)]),
                                 pts.col(i)) <= bound);
      }
    }
  }
}

TEST_CASE("A cubic polynomial is reproduced exactly", "[interpolation]") {
  std::mt19937_64 rng(103);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // (a) uniform data on t ∈ [0, 1]: the parameters equal t, and the cubic spline space contains
  //     the polynomial, so the unique interpolant *is* the polynomial everywhere.
  for (int n : {4, 5, 9, 40}) {
    Eigen::Matrix3Xd pts(3, n);
    for (int i = 0; i < n; ++i) {
      pts.col(i) = cubic(static_cast<double>(i) / (n - 1));
    }
    InterpolationOptions<double> opt;
    opt.parametrization = Parametrization::uniform;
    const auto fit = scrubplan::interpolate(pts, opt);
    REQUIRE(fit.ok());
    for (int q = 0; q <= 200; ++q) {
      const double u = q / 200.0;
      CHECK_THAT(fit.spline->evaluate(u), test::IsNear(cubic(u), 1e-13));
      CHECK_THAT(fit.spline->derivative(u, 3), test::IsNear(Eigen::Vector3d(12, -18, 0), 1e-9));
    }
  }
  // (b) uneven parameters with averaged knots through interpolate_with().
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 4 + static_cast<int>(rng() % 60);
    std::vector<double> t(static_cast<std::size_t>(n));
    t[0] = 0;
    for (int i = 1; i < n; ++i) {
      t[static_cast<std::size_t>(i)] = t[static_cast<std::size_t>(i - 1)] + 0.05 + unit(rng);
    }
    for (auto& v : t) {
      v /= t.back();
    }
    Eigen::Matrix3Xd pts(3, n);
    for (int i = 0; i < n; ++i) {
      pts.col(i) = cubic(t[static_cast<std::size_t>(i)]);
    }
    const auto knots = scrubplan::average_knots(t, 3);
    const auto s = scrubplan::interpolate_with<double, 3>(pts, t, knots, 3);
    REQUIRE(s);
    for (int q = 0; q <= 100; ++q) {
      CHECK_THAT(s->evaluate(q / 100.0), test::IsNear(cubic(q / 100.0), 1e-11));
    }
  }
}

TEST_CASE("The banded solve matches a dense solve of the same collocation system",
          "[interpolation]") {
  std::mt19937_64 rng(107);
  for (int trial = 0; trial < 10; ++trial) {
    const int n = 4 + static_cast<int>(rng() % 80);
    const auto pts = test::scan_line<double>(rng, n, 0.002, 0.002);
    const auto fit = scrubplan::interpolate(pts);
    REQUIRE(fit.ok());
    const auto& s = *fit.spline;
    // Dense N(ū_i)_j with the library's own basis (validated in test_bspline against eq. 3),
    // solved by Eigen's full-pivoting LU: an independent linear solver.
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
    for (int i = 0; i < n; ++i) {
      const double u = fit.params[static_cast<std::size_t>(i)];
      const auto span = s.find_span(u);
      double N[4];
      s.basis_functions(span, u, N);
      for (int j = 0; j <= 3; ++j) {
        A(i, span - 3 + j) = N[j];
      }
    }
    const Eigen::MatrixXd dense = A.fullPivLu().solve(pts.transpose()).transpose();
    CHECK_THAT(Eigen::MatrixXd(s.control_points()), test::IsNear(dense, 1e-11));
  }
}

TEST_CASE("End tangents are imposed as t̂·L", "[interpolation]") {
  std::mt19937_64 rng(109);
  for (int n : {2, 3, 4, 10, 100}) {
    const auto pts = test::scan_line<double>(rng, n);
    double polygon = 0;
    for (int i = 1; i < n; ++i) {
      polygon += (pts.col(i) - pts.col(i - 1)).norm();
    }
    const Eigen::Vector3d t0 = Eigen::Vector3d(1, 0.2, -0.1);
    const Eigen::Vector3d t1 = Eigen::Vector3d(0.9, -0.3, 0.2);
    for (int which = 0; which < 3; ++which) {
      InterpolationOptions<double> opt;
      if (which != 1) {
        opt.start_tangent = t0;
      }
      if (which != 0) {
        opt.end_tangent = t1;
      }
      const auto fit = scrubplan::interpolate(pts, opt);
      INFO("n " << n << " which " << which);
      REQUIRE(fit.ok());
      const int extra = (which == 2) ? 2 : 1;
      CHECK(fit.spline->degree() == std::min(3, n + extra - 1));
      CHECK(fit.spline->num_control_points() == n + extra);
      if (opt.start_tangent) {
        CHECK_THAT(fit.spline->derivative(0.0, 1), test::IsNear(t0.normalized() * polygon, 1e-9));
      }
      if (opt.end_tangent) {
        CHECK_THAT(fit.spline->derivative(1.0, 1), test::IsNear(t1.normalized() * polygon, 1e-9));
      }
      for (int i = 0; i < n; ++i) {
        CHECK(test::max_abs_diff(fit.spline->evaluate(fit.params[static_cast<std::size_t>(i)]),
                                 pts.col(i)) <= 1e-12);
      }
    }
  }
  InterpolationOptions<double> bad;
  bad.start_tangent = Eigen::Vector3d::Zero();
  CHECK_THROWS_AS(scrubplan::interpolate(Eigen::Matrix3Xd::Random(3, 5), bad), scrubplan::Error);
}

TEST_CASE("Bad input is reported as a status, misuse throws", "[interpolation]") {
  Eigen::Matrix3Xd pts = Eigen::Matrix3Xd::Random(3, 6);
  SECTION("non-finite coordinate") {
    pts(2, 4) = std::numeric_limits<double>::quiet_NaN();
    const auto fit = scrubplan::interpolate(pts);
    CHECK(fit.status == FitStatus::non_finite_point);
    CHECK_FALSE(fit.spline);
    CHECK_THAT(fit.message, Catch::Contains("point 4"));
    pts(2, 4) = std::numeric_limits<double>::infinity();
    CHECK(scrubplan::interpolate(pts).status == FitStatus::non_finite_point);
  }
  SECTION("too few points") {
    CHECK(scrubplan::interpolate(Eigen::Matrix3Xd(3, 0)).status == FitStatus::too_few_points);
    CHECK(scrubplan::interpolate(Eigen::Matrix3Xd::Random(3, 1)).status ==
          FitStatus::too_few_points);
    const auto two = scrubplan::interpolate(Eigen::Matrix3Xd::Random(3, 2));
    REQUIRE(two.ok());
    CHECK(two.spline->degree() == 1);
    const auto three = scrubplan::interpolate(Eigen::Matrix3Xd::Random(3, 3));
    REQUIRE(three.ok());
    CHECK(three.spline->degree() == 2);
  }
  SECTION("duplicates merged and reported, or rejected") {
    pts.col(2) = pts.col(1);                                // exact repeat
    pts.col(4) = pts.col(3) + Eigen::Vector3d(4e-7, 0, 0);  // near repeat (0.4 µm)
    const auto fit = scrubplan::interpolate(pts);
    REQUIRE(fit.ok());
    REQUIRE(fit.merged.size() == 2);
    CHECK(fit.merged[0].dropped == 2);
    CHECK(fit.merged[0].kept == 1);
    CHECK(fit.merged[0].distance == 0);
    CHECK(fit.merged[1].dropped == 4);
    CHECK(fit.merged[1].kept == 3);
    CHECK(fit.merged[1].distance == Approx(4e-7));
    CHECK(fit.kept == std::vector<Eigen::Index>{0, 1, 3, 5});
    InterpolationOptions<double> strict;
    strict.duplicates = DuplicatePolicy::reject;
    const auto rej = scrubplan::interpolate(pts, strict);
    CHECK(rej.status == FitStatus::duplicate_points);
    CHECK_THAT(rej.message, Catch::Contains("point 2") && Catch::Contains("point 1"));
    // With a zero tolerance only the exact repeat is merged.
    InterpolationOptions<double> exact;
    exact.duplicate_tolerance = 0;
    CHECK(scrubplan::interpolate(pts, exact).merged.size() == 1);
  }
  SECTION("duplicates only") {
    Eigen::Matrix3Xd same(3, 5);
    same.colwise() = Eigen::Vector3d(0.1, 0.2, 0.7);
    const auto fit = scrubplan::interpolate(same);
    CHECK(fit.status == FitStatus::too_few_points);
    CHECK(fit.merged.size() == 4);
    CHECK_THAT(fit.message, Catch::Contains("4 duplicate"));
  }
  SECTION("misuse") {
    InterpolationOptions<double> opt;
    opt.degree = 0;
    CHECK_THROWS_AS(scrubplan::interpolate(pts, opt), scrubplan::Error);
    opt.degree = 3;
    opt.duplicate_tolerance = -1;
    CHECK_THROWS_AS(scrubplan::interpolate(pts, opt), scrubplan::Error);
    opt.duplicate_tolerance = std::numeric_limits<double>::quiet_NaN();
    CHECK_THROWS_AS(scrubplan::interpolate(pts, opt), scrubplan::Error);
  }
}

TEST_CASE("Knot averaging follows eq. 9.8 / 9.21", "[interpolation]") {
  const std::vector<double> u{0, 0.1, 0.3, 0.6, 0.7, 1.0};
  const auto k = scrubplan::average_knots(u, 3);
  REQUIRE(k.size() == 10);
  CHECK(k[4] == Approx((0.1 + 0.3 + 0.6) / 3));
  CHECK(k[5] == Approx((0.3 + 0.6 + 0.7) / 3));
  const auto kd = scrubplan::average_knots(u, 3, true, true);
  REQUIRE(kd.size() == 12);
  for (int j = 0; j <= 3; ++j) {  // 9.21: u_{j+4} = (ū_j + ū_{j+1} + ū_{j+2}) / 3
    CHECK(kd[static_cast<std::size_t>(j + 4)] ==
          Approx((u[static_cast<std::size_t>(j)] + u[static_cast<std::size_t>(j + 1)] +
                  u[static_cast<std::size_t>(j + 2)]) /
                 3));
  }
}

#ifdef SCRUBPLAN_SCIPY_PYTHON
TEST_CASE("Control points match SciPy make_interp_spline on the same parameters and knots",
          "[interpolation][scipy]") {
  const auto seed = test::env_or("SCRUBPLAN_SCIPY_SEED", 2024);
  const auto count = test::env_or("SCRUBPLAN_SCIPY_COUNT", 60);
  std::mt19937_64 rng(seed);
  nlohmann::json spec;
  spec["cases"] = nlohmann::json::array();
  std::vector<Eigen::Matrix3Xd> ours;
  std::vector<std::vector<double>> our_params;
  std::vector<Parametrization> param_of;
  std::vector<std::string> labels;
  for (std::uint64_t c = 0; c < count; ++c) {
    // 5–2000 points; smooth and rough (noisy, uneven) lines — a smooth line cannot tell end
    // conditions or solvers apart, a rough one can.
    const int n = c < 4 ? (5 + static_cast<int>(c)) : 5 + static_cast<int>(rng() % 1996);
    const double noise = (c % 3 == 0) ? 0.0 : (c % 3 == 1 ? 0.0005 : 0.004);
    const auto pts = (c % 4 == 3) ? test::space_curve<double>(rng, n)
                                  : test::scan_line<double>(rng, n, 0.002, noise);
    InterpolationOptions<double> opt;
    opt.parametrization = static_cast<Parametrization>(c % 3);
    if (c % 5 == 4) {
      opt.start_tangent = Eigen::Vector3d(1, 0.1, 0);
      opt.end_tangent = Eigen::Vector3d(1, -0.1, 0.05);
    }
    const auto fit = scrubplan::interpolate(pts, opt);
    REQUIRE(fit.ok());
    nlohmann::json cs;
    cs["params"] = fit.params;
    cs["knots"] = fit.spline->knots();
    cs["degree"] = fit.spline->degree();
    cs["parametrization"] = scrubplan::to_string(opt.parametrization);
    nlohmann::json p = nlohmann::json::array();
    for (Eigen::Index i = 0; i < fit.points.cols(); ++i) {
      p.push_back({fit.points(0, i), fit.points(1, i), fit.points(2, i)});
    }
    cs["points"] = p;
    double polygon = 0;
    for (Eigen::Index i = 1; i < fit.points.cols(); ++i) {
      polygon += (fit.points.col(i) - fit.points.col(i - 1)).norm();
    }
    cs["d0"] = nullptr;
    cs["d1"] = nullptr;
    if (opt.start_tangent) {
      const Eigen::Vector3d d0 = opt.start_tangent->normalized() * polygon;
      const Eigen::Vector3d d1 = opt.end_tangent->normalized() * polygon;
      cs["d0"] = {d0.x(), d0.y(), d0.z()};
      cs["d1"] = {d1.x(), d1.y(), d1.z()};
    }
    spec["cases"].push_back(cs);
    ours.push_back(fit.spline->control_points());
    our_params.push_back(fit.params);
    param_of.push_back(opt.parametrization);
    labels.push_back("case " + std::to_string(c) + " n=" + std::to_string(n) +
                     " param=" + scrubplan::to_string(opt.parametrization) +
                     (opt.start_tangent ? " tangents" : ""));
  }
  const std::string dir = SCRUBPLAN_TEST_TMPDIR;
  const std::string in = dir + "/scipy_in_" + std::to_string(seed) + ".json";
  const std::string out = dir + "/scipy_out_" + std::to_string(seed) + ".json";
  std::ofstream(in) << spec.dump();
  const std::string cmd = std::string("\"") + SCRUBPLAN_SCIPY_PYTHON + "\" \"" +
                          SCRUBPLAN_SCIPY_SCRIPT + "\" \"" + in + "\" \"" + out + "\"";
  INFO("running " << cmd);
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::ifstream res(out);
  const auto j = nlohmann::json::parse(res);
  REQUIRE(j["cases"].size() == ours.size());
  double worst = 0, worst_param = 0;
  std::array<std::size_t, 3> compared_by{};
  for (std::size_t c = 0; c < ours.size(); ++c) {
    const auto& cp = j["cases"][c]["control_points"];
    REQUIRE(static_cast<Eigen::Index>(cp.size()) == ours[c].cols());
    double diff = 0;
    for (Eigen::Index i = 0; i < ours[c].cols(); ++i) {
      for (int d = 0; d < 3; ++d) {
        diff = std::max(
            diff,
            std::abs(cp[static_cast<std::size_t>(i)][static_cast<std::size_t>(d)].get<double>() -
                     ours[c](d, i)));
      }
    }
    worst = std::max(worst, diff);
    INFO(labels[c] << " (seed " << seed << ")");
    CHECK(diff <= 1e-9);  // metres: the bound
    // The parameters SciPy was given against the script's own from the points (numpy): sums of
    // up to 2,000 gaps divided by their total, both in double: a few hundred ulp of 1 at most.
    const auto& ref = j["cases"][c]["params"];
    REQUIRE(ref.size() == our_params[c].size());
    double pdiff = 0;
    for (std::size_t i = 0; i < ref.size(); ++i) {
      pdiff = std::max(pdiff, std::abs(ref[i].get<double>() - our_params[c][i]));
    }
    worst_param = std::max(worst_param, pdiff);
    CHECK(pdiff <= 1e-12);
    ++compared_by[static_cast<std::size_t>(param_of[c])];
  }
  // Each parametrization was compared (the cases cycle through chord, centripetal, uniform).
  CHECK(compared_by[static_cast<std::size_t>(Parametrization::chord_length)] >= 1);
  CHECK(compared_by[static_cast<std::size_t>(Parametrization::centripetal)] >= 1);
  WARN("SciPy " << j["scipy"].get<std::string>() << ": worst control-point difference " << worst
                << " m, worst parameter difference " << worst_param << " over " << ours.size()
                << " cases");
  std::remove(in.c_str());
  std::remove(out.c_str());
}
#else
TEST_CASE("SciPy comparison", "[interpolation][scipy]") {
  FAIL(
      "SciPy was not found at configure time: install python3-scipy (see README) and rerun "
      "cmake; the comparison must run in the suite");
}
#endif

TEST_CASE("interpolate_with validates its inputs", "[interpolation]") {
  const auto iw = [](const Eigen::Matrix3Xd& p, const std::vector<double>& u,
                     const std::vector<double>& k,
                     int d) { return scrubplan::interpolate_with<double, 3>(p, u, k, d); };
  Eigen::Matrix3Xd two = Eigen::Matrix3Xd::Random(3, 2);
  CHECK_THROWS_AS((iw)(two, {0, 1}, {0, 0, 0, 0, 0, 1, 1, 1}, 5), scrubplan::Error);
  CHECK_THROWS_AS((iw)(two, {0, 1}, {0, 1}, -1), scrubplan::Error);
  Eigen::Matrix3Xd five = Eigen::Matrix3Xd::Random(3, 5);
  const std::vector<double> knots{0, 0, 0, 0, 0.5, 1, 1, 1, 1};
  CHECK_THROWS_AS((iw)(five, {-0.5, 0.2, 0.5, 0.8, 1.5}, knots, 3), scrubplan::Error);
  CHECK_THROWS_AS((iw)(five, {0, 0.5, 0.2, 0.8, 1}, knots, 3), scrubplan::Error);
  CHECK((iw)(five, {0, 0.2, 0.5, 0.8, 1}, knots, 3));
  InterpolationOptions<double> lin;
  lin.degree = 1;
  lin.start_tangent = Eigen::Vector3d::UnitX();
  CHECK_THROWS_AS(scrubplan::interpolate(five, lin), scrubplan::Error);
}

TEST_CASE("The workspace overload gives exactly the fresh result and reuses its buffers",
          "[interpolation][workspace]") {
  std::mt19937_64 rng(113);
  scrubplan::InterpolationWorkspace<double, 3> ws;
  scrubplan::Interpolation<double, 3> out;  // reused across very different fits
  for (int c = 0; c < 40; ++c) {
    const int n = 1 + static_cast<int>(rng() % 300);
    Eigen::Matrix3Xd pts = (c % 4 == 3) ? test::space_curve<double>(rng, n)
                                        : test::scan_line<double>(rng, n, 0.002, 0.001);
    InterpolationOptions<double> opt;
    opt.parametrization = static_cast<Parametrization>(c % 3);
    opt.degree = 1 + c % 5;
    if (c % 6 == 5 && opt.degree >= 2) {
      opt.start_tangent = Eigen::Vector3d(1, 0.1, 0);
      opt.end_tangent = Eigen::Vector3d(1, -0.1, 0.05);
    }
    if (c % 7 == 2 && n > 3) {
      pts.col(2) = pts.col(1);  // a duplicate, merged (or rejected)
      opt.duplicates = (c % 2) ? DuplicatePolicy::reject : DuplicatePolicy::merge;
    }
    if (c % 11 == 10) {
      pts(1, n / 2) = std::numeric_limits<double>::quiet_NaN();
    }
    const auto fresh = scrubplan::interpolate(pts, opt);
    const FitStatus st = scrubplan::interpolate(pts, opt, ws, out);
    INFO("case " << c << " n " << n << " degree " << opt.degree << ": " << fresh.message);
    CHECK(st == fresh.status);
    CHECK(out.status == fresh.status);
    CHECK(out.message == fresh.message);
    CHECK(out.params == fresh.params);
    CHECK(out.kept == fresh.kept);
    REQUIRE(out.merged.size() == fresh.merged.size());
    REQUIRE(out.spline.has_value() == fresh.spline.has_value());
    if (fresh.ok()) {
      CHECK(out.points == fresh.points);
      CHECK(out.spline->degree() == fresh.spline->degree());
      CHECK(out.spline->knots() == fresh.spline->knots());  // bit-identical
      CHECK(out.spline->control_points() == fresh.spline->control_points());
    }
  }
  // The same line again: every buffer is reused (same addresses, nothing reallocated).
  const auto pts = test::scan_line<double>(rng, 500, 0.002, 0.001);
  REQUIRE(scrubplan::interpolate(pts, {}, ws, out) == FitStatus::ok);
  const double* knots = out.spline->knots().data();
  const double* ctrl = out.spline->control_points().data();
  const double* params = out.params.data();
  const double* points = out.points.data();
  for (int rep = 0; rep < 3; ++rep) {
    REQUIRE(scrubplan::interpolate(pts, {}, ws, out) == FitStatus::ok);
    CHECK(out.spline->knots().data() == knots);
    CHECK(out.spline->control_points().data() == ctrl);
    CHECK(out.params.data() == params);
    CHECK(out.points.data() == points);
  }
  // A shorter line: the vectors keep their storage (the Eigen matrices are resized).
  const auto shorter = test::scan_line<double>(rng, 200, 0.002, 0.001);
  REQUIRE(scrubplan::interpolate(shorter, {}, ws, out) == FitStatus::ok);
  CHECK(out.spline->knots().data() == knots);
  CHECK(out.params.data() == params);
  const auto fresh = scrubplan::interpolate(shorter);
  CHECK(out.spline->control_points() == fresh.spline->control_points());
}
