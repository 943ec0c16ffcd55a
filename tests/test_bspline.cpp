// Tests of scrubplan/curve/bspline.hpp against independent truth: the Cox–de Boor recursion written
// from its definition (eq. 3), central differences, and curve identities.
#include "scrubplan/curve/bspline.hpp"

#include <catch2/catch.hpp>
#include <random>
#include <vector>

#include "support/tolerance.hpp"

using scrubplan::BSpline;
namespace test = scrubplan::test;
using S3 = BSpline<double, 3>;

namespace {

// N_{j,k}(u) straight from eq. 3, recursively, with 0/0 := 0 and the half-open interval rule
// (plus the closed right end of the last non-empty span).
double naive_basis(const std::vector<double>& U, int j, int k, double u) {
  if (k == 0) {
    const bool last = (u == U.back()) && U[static_cast<std::size_t>(j)] < U.back() &&
                      U[static_cast<std::size_t>(j) + 1] == U.back();
    return ((U[static_cast<std::size_t>(j)] <= u && u < U[static_cast<std::size_t>(j) + 1]) || last)
               ? 1.0
               : 0.0;
  }
  double out = 0.0;
  const double d1 = U[static_cast<std::size_t>(j + k)] - U[static_cast<std::size_t>(j)];
  const double d2 = U[static_cast<std::size_t>(j + k + 1)] - U[static_cast<std::size_t>(j + 1)];
  if (d1 > 0) {
    out += (u - U[static_cast<std::size_t>(j)]) / d1 * naive_basis(U, j, k - 1, u);
  }
  if (d2 > 0) {
    out += (U[static_cast<std::size_t>(j + k + 1)] - u) / d2 * naive_basis(U, j + 1, k - 1, u);
  }
  return out;
}

// A random clamped knot vector on [0, 1] with n control points, degree p, some repeated knots.
std::vector<double> random_knots(std::mt19937_64& rng, int n, int p) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<double> interior;
  for (int i = 0; i < n - p - 1; ++i) {
    interior.push_back(unit(rng));
  }
  std::sort(interior.begin(), interior.end());
  // Occasionally repeat a knot (multiplicity ≤ p keeps the invariant).
  if (interior.size() >= 2 && p >= 2 && unit(rng) < 0.5) {
    interior[1] = interior[0];
  }
  std::vector<double> U(static_cast<std::size_t>(p + 1), 0.0);
  U.insert(U.end(), interior.begin(), interior.end());
  U.insert(U.end(), static_cast<std::size_t>(p + 1), 1.0);
  return U;
}

template <typename T>
BSpline<T, 3> random_spline(std::mt19937_64& rng, int n, int p) {
  const auto Ud = random_knots(rng, n, p);
  std::vector<T> U(Ud.begin(), Ud.end());
  Eigen::Matrix<T, 3, Eigen::Dynamic> c = Eigen::Matrix<T, 3, Eigen::Dynamic>::Random(3, n);
  return BSpline<T, 3>(p, U, c);
}

}  // namespace

TEST_CASE("BSpline checks its invariants on construction", "[bspline]") {
  const Eigen::Matrix3Xd c = Eigen::Matrix3Xd::Random(3, 5);
  const std::vector<double> good{0, 0, 0, 0, 0.5, 1, 1, 1, 1};
  CHECK_NOTHROW((S3(3, good, c)));
  CHECK_THROWS_AS((S3(0, good, c)), scrubplan::Error);
  CHECK_THROWS_AS((S3(3, {0, 0, 0, 0, 1, 1, 1, 1}, c)), scrubplan::Error);  // count
  CHECK_THROWS_AS((S3(3, {0, 0, 0, 0, 0.7, 0.5, 1, 1, 1}, c)),
                  scrubplan::Error);  // unsorted (and the count is right)
  CHECK_THROWS_AS((S3(3, {0, 0, 0, 0.1, 0.5, 1, 1, 1, 1}, c)),
                  scrubplan::Error);  // not clamped at the start
  CHECK_THROWS_AS((S3(3, {0, 0, 0, 0, 0, 1, 1, 1, 1}, c)),
                  scrubplan::Error);  // end multiplicity degree+2
  Eigen::Matrix3Xd c6 = Eigen::Matrix3Xd::Random(3, 8);
  CHECK_THROWS_AS((S3(3, {0, 0, 0, 0, 0.5, 0.5, 0.5, 0.5, 1, 1, 1, 1}, c6)),
                  scrubplan::Error);  // interior multiplicity 4 > degree 3
  Eigen::Matrix3Xd bad = c;
  bad(1, 2) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS((S3(3, good, bad)), scrubplan::Error);
  std::vector<double> nan_knots = good;
  nan_knots[4] = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS((S3(3, nan_knots, c)), scrubplan::Error);
  // The message names the values.
  try {
    S3(3, {0, 0, 0, 0, 1, 1, 1, 1}, c);
    FAIL("no throw");
  } catch (const scrubplan::Error& e) {
    CHECK_THAT(e.what(), Catch::Contains("9") && Catch::Contains("8"));
  }
}

TEMPLATE_TEST_CASE("Basis functions match eq. 3 and form a partition of unity", "[bspline]", float,
                   double) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int p = 1; p <= 6; ++p) {
    for (int trial = 0; trial < 20; ++trial) {
      const int n = p + 1 + static_cast<int>(rng() % 12);
      const auto Ud = random_knots(rng, n, p);
      std::vector<TestType> U(Ud.begin(), Ud.end());
      const BSpline<TestType, 3> s(p, U, Eigen::Matrix<TestType, 3, Eigen::Dynamic>::Zero(3, n));
      for (int q = 0; q < 20; ++q) {
        const double ud = q == 0 ? 0.0 : (q == 1 ? 1.0 : unit(rng));
        const auto u = static_cast<TestType>(ud);
        const auto span = s.find_span(u);
        std::vector<TestType> N(static_cast<std::size_t>(p) + 1);
        s.basis_functions(span, u, N.data());
        TestType sum = 0;
        for (int j = 0; j <= p; ++j) {
          sum += N[static_cast<std::size_t>(j)];
          CHECK(N[static_cast<std::size_t>(j)] >= -test::tol<TestType>(8));
          // Against eq. 3 evaluated in double on the same (rounded) knots.
          const std::vector<double> Ur(U.begin(), U.end());
          const double truth =
              naive_basis(Ur, static_cast<int>(span) - p + j, p, static_cast<double>(u));
          CHECK(std::abs(static_cast<double>(N[static_cast<std::size_t>(j)]) - truth) <=
                static_cast<double>(test::tol<TestType>(64)));
        }
        // Σ N = 1: p+1 terms, each rounded, so (p+1)·few ε.
        CHECK(std::abs(sum - TestType(1)) <= test::tol<TestType>(8.0 * (p + 1)));
      }
    }
  }
}

TEMPLATE_TEST_CASE("de Boor evaluation equals the basis-function sum (eq. 1)", "[bspline]", float,
                   double) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int p = 1; p <= 7; ++p) {
    for (int trial = 0; trial < 10; ++trial) {
      const int n = p + 1 + static_cast<int>(rng() % 15);
      const auto s = random_spline<TestType>(rng, n, p);
      const std::vector<double> U(s.knots().begin(), s.knots().end());
      for (int q = 0; q < 25; ++q) {
        // The parameter as the TestType sees it (rounding u itself is not the error under test).
        const double u =
            static_cast<double>(static_cast<TestType>(q == 0 ? 0.0 : (q == 1 ? 1.0 : unit(rng))));
        Eigen::Vector3d truth = Eigen::Vector3d::Zero();
        for (int j = 0; j < n; ++j) {
          truth += naive_basis(U, j, p, u) * s.control_points().col(j).template cast<double>();
        }
        // Control points in [-1, 1]; de Boor is a convex-combination scheme: error ≤ ~p·ε.
        CHECK_THAT(s.evaluate(static_cast<TestType>(u)).template cast<double>().eval(),
                   test::IsNear(truth, static_cast<double>(test::tol<TestType>(32.0 * p))));
      }
    }
  }
}

TEMPLATE_TEST_CASE("Derivatives agree with central differences (eq. 4)", "[bspline]", float,
                   double) {
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int p = 1; p <= 5; ++p) {
    const int n = p + 6;
    const auto s = random_spline<double>(rng, n, p);  // differences are taken in double
    const std::vector<TestType> Ut(s.knots().begin(), s.knots().end());
    const BSpline<TestType, 3> st(p, Ut, s.control_points().template cast<TestType>());
    for (int q = 0; q < 30; ++q) {
      const double u = 0.05 + 0.9 * unit(rng);
      // The spline is a polynomial between knots: difference only away from them (h < gap).
      double gap = 1.0;
      for (double k : s.knots()) {
        gap = std::min(gap, std::abs(k - u));
      }
      if (gap < 1e-3) {
        continue;
      }
      // Between knots p is a polynomial, so the central difference of p^(r−1) has the exact
      // error series h²/6·p^(r+2) + h⁴/120·p^(r+4) + …; round-off adds ≈ ε·|p^(r−1)|/h. The
      // tolerance is that series (with 10 % slack) plus 100× the round-off term.
      const double h = std::min(1e-4, gap / 4);
      const auto d = s.derivatives(u, p + 5);
      for (int r = 1; r <= p; ++r) {
        const Eigen::Vector3d fd =
            (s.derivative(u + h, r - 1) - s.derivative(u - h, r - 1)) / (2 * h);
        const double truncation = 1.1 * (h * h / 6 * d.col(r + 2).cwiseAbs().maxCoeff() +
                                         std::pow(h, 4) / 120 * d.col(r + 4).cwiseAbs().maxCoeff());
        const double roundoff = 100 * test::eps<double>() * d.col(r - 1).norm() / h;
        INFO("degree " << p << " order " << r << " u " << u);
        CHECK(test::max_abs_diff(d.col(r), fd) <= truncation + roundoff);
        // The TestType derivative against the double one: round-off grows with the order by the
        // factors p/Δu of eq. 4, bounded here through |p^(r)| and a 1e3·ε_T margin per order.
        const double scale = std::max(1.0, d.col(r).norm());
        const auto dt = st.derivative(static_cast<TestType>(u), r);
        CHECK(test::max_abs_diff(dt, d.col(r)) <=
              static_cast<double>(test::tol<TestType>(1e3)) * scale * std::pow(10.0, r));
      }
      // Above the degree the derivative is zero.
      CHECK(d.col(p + 1).isZero());
      CHECK(d.col(p + 5).isZero());
    }
  }
}

TEST_CASE("derivatives<K> and derivative_curve agree with derivative()", "[bspline]") {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const auto s = random_spline<double>(rng, 12, 3);
  const auto ds = s.derivative_curve();
  CHECK(ds.degree() == 2);
  CHECK(ds.num_control_points() == 11);
  for (int q = 0; q < 50; ++q) {
    const double u = q == 0 ? 0.0 : (q == 1 ? 1.0 : unit(rng));
    const auto all = s.derivatives<3>(u);
    for (int r = 0; r <= 3; ++r) {
      CHECK_THAT(all[static_cast<std::size_t>(r)], test::IsNear(s.derivative(u, r), 1e-9));
    }
    CHECK_THAT(ds.evaluate(u), test::IsNear(all[1], 1e-9 * std::max(1.0, all[1].norm())));
  }
}

TEMPLATE_TEST_CASE("Knot insertion leaves the curve unchanged", "[bspline]", float, double) {
  std::mt19937_64 rng(19);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int p = 1; p <= 5; ++p) {
    for (int trial = 0; trial < 10; ++trial) {
      const auto s = random_spline<TestType>(rng, p + 4 + static_cast<int>(rng() % 6), p);
      // Insert either a fresh value or an existing interior knot (raising its multiplicity).
      TestType u = static_cast<TestType>(0.02 + 0.96 * unit(rng));
      if (trial % 3 == 0 && s.knots().size() > static_cast<std::size_t>(2 * p + 2)) {
        u = s.knots()[static_cast<std::size_t>(p) + 1];
      }
      int existing = 0;
      for (auto k : s.knots()) {
        existing += (k == u) ? 1 : 0;
      }
      if (existing >= p) {
        continue;
      }
      const int times = 1 + static_cast<int>(rng() % static_cast<unsigned>(p - existing));
      const auto r = s.insert_knot(u, times);
      CHECK(r.num_control_points() == s.num_control_points() + times);
      for (int q = 0; q <= 50; ++q) {
        const auto v = static_cast<TestType>(q / 50.0);
        CHECK_THAT(r.evaluate(v), test::IsNear(s.evaluate(v), test::tol<TestType>(64.0 * p)));
      }
      // Beyond the multiplicity limit: a clear error.
      CHECK_THROWS_AS(r.insert_knot(u, p - existing - times + 1), scrubplan::Error);
    }
  }
  const auto s = random_spline<double>(rng, 6, 3);
  CHECK_THROWS_AS(s.insert_knot(0.0), scrubplan::Error);
  CHECK_THROWS_AS(s.insert_knot(1.5), scrubplan::Error);
}

TEST_CASE("Linear precision: Greville control points give p(u) = u", "[bspline]") {
  std::mt19937_64 rng(23);
  for (int p = 1; p <= 6; ++p) {
    const int n = p + 8;
    const auto U = random_knots(rng, n, p);
    Eigen::Matrix<double, 1, Eigen::Dynamic> c(1, n);
    for (int j = 0; j < n; ++j) {
      double g = 0;
      for (int i = 1; i <= p; ++i) {
        g += U[static_cast<std::size_t>(j + i)];
      }
      c(0, j) = g / p;
    }
    const BSpline<double, 1> s(p, U, c);
    for (int q = 0; q <= 100; ++q) {
      const double u = q / 100.0;
      CHECK(std::abs(s.evaluate(u)(0) - u) <= 1e-14);
      CHECK(std::abs(s.derivative(u, 1)(0) - 1.0) <= 1e-12);
    }
  }
}

TEST_CASE("Span search, hints and the domain", "[bspline]") {
  std::mt19937_64 rng(29);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const auto s = random_spline<double>(rng, 40, 3);
  Eigen::Index hint = 0;
  for (int q = 0; q <= 1000; ++q) {
    const double u = q / 1000.0;
    Eigen::Index span = hint;
    const auto a = s.evaluate(u, span);
    CHECK(span == s.find_span(u));
    CHECK_THAT(a, test::IsNear(s.evaluate(u), 0.0));
    hint = span;
    const auto& k = s.knots();
    CHECK(k[static_cast<std::size_t>(span)] <= u);
    CHECK((u < k[static_cast<std::size_t>(span) + 1] || u == 1.0));
  }
  // Round-off outside the domain is clamped; a real excursion or NaN is misuse.
  CHECK_THAT(s.evaluate(1.0 + 1e-15), test::IsNear(s.evaluate(1.0), 0.0));
  CHECK_THROWS_AS(s.evaluate(1.01), scrubplan::Error);
  CHECK_THROWS_AS(s.evaluate(-0.01), scrubplan::Error);
  CHECK_THROWS_AS(s.evaluate(std::numeric_limits<double>::quiet_NaN()), scrubplan::Error);
  // Clamped ends: the curve starts and ends at the first and last control points.
  CHECK_THAT(s.evaluate(0.0), test::IsNear(s.control_points().col(0), 1e-15));
  CHECK_THAT(s.evaluate(1.0), test::IsNear(s.control_points().col(39), 1e-15));
}

TEST_CASE("derivative_curve refuses knots where the derivative jumps", "[bspline]") {
  Eigen::Matrix3Xd c = Eigen::Matrix3Xd::Random(3, 5);
  const S3 quad(2, {0, 0, 0, 0.5, 0.5, 1, 1, 1}, c);
  CHECK_THROWS_AS(quad.derivative_curve(), scrubplan::Error);
  // A degenerate, tiny domain still finds its spans (no float-to-int overflow).
  const S3 tiny(3, {0, 0, 0, 0, 0.5e-310, 1e-310, 1e-310, 1e-310, 1e-310},
                Eigen::Matrix3Xd::Random(3, 5));
  CHECK(tiny.find_span(0.75e-310) == 4);
  CHECK(tiny.find_span(0.25e-310) == 3);
}

TEMPLATE_TEST_CASE("BSplineEvaluator agrees with de Boor to a few ulp", "[bspline][evaluator]",
                   float, double) {
  using T = TestType;
  using Ev = scrubplan::BSplineEvaluator<T, 3>;
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Ev ev;  // one evaluator re-assigned to every spline (buffer reuse)
  for (int trial = 0; trial < 60; ++trial) {
    const int p = std::array<int, 7>{1, 2, 3, 3, 4, 5, 7}[static_cast<std::size_t>(trial % 7)];
    const int n = p + 1 + static_cast<int>(rng() % 40);
    const auto s = random_spline<T>(rng, n, p);
    ev.assign(s);
    REQUIRE(ev.degree() == p);
    REQUIRE(ev.u_min() == s.u_min());
    REQUIRE(ev.u_max() == s.u_max());
    // Pieces are the non-empty spans, in order.
    Eigen::Index pieces = 0;
    for (Eigen::Index i = p; i < n; ++i) {
      pieces += s.knots()[static_cast<std::size_t>(i + 1)] > s.knots()[static_cast<std::size_t>(i)];
    }
    REQUIRE(ev.num_pieces() == pieces);
    // |control| ≤ 1: position to 4·3^p ulp of the control polygon (the power basis's
    // conditioning), derivatives relative to the largest derivative seen (they scale with 1/h).
    const double scale = static_cast<double>(s.control_points().cwiseAbs().maxCoeff());
    const double cond = 4 * std::pow(3.0, p);
    std::vector<T> us;
    for (int q = 0; q < 200; ++q) {
      us.push_back(static_cast<T>(unit(rng)));
    }
    for (const T k : s.knots()) {
      us.push_back(k);  // every knot, both clamped ends included
    }
    double d1max = 0;
    double d2max = 0;
    for (const T u : us) {
      const auto d = s.template derivatives<2>(u);
      d1max = std::max(d1max, static_cast<double>(d[1].cwiseAbs().maxCoeff()));
      d2max = std::max(d2max, static_cast<double>(d[2].cwiseAbs().maxCoeff()));
    }
    Eigen::Index hint = 0;
    for (const T u : us) {
      INFO("trial " << trial << " degree " << p << " n " << n << " u " << u);
      const auto ref = s.template derivatives<2>(u);
      CHECK_THAT(ev.evaluate(u), test::IsNear(s.evaluate(u), test::tol<T>(cond) * scale));
      const auto d = ev.template derivatives<2>(u);
      CHECK_THAT(d[0], test::IsNear(ref[0], test::tol<T>(cond) * scale));
      CHECK_THAT(d[1], test::IsNear(ref[1], test::tol<T>(4 * cond) * d1max));
      CHECK_THAT(d[2], test::IsNear(ref[2], test::tol<T>(16 * cond) * d2max));
      const Eigen::Index piece = ev.find_piece(u);
      CHECK(ev.piece_start(piece) <= u);
      CHECK((u < ev.piece_end(piece) || (u == ev.u_max() && piece == ev.num_pieces() - 1)));
      Eigen::Index h = hint;
      CHECK_THAT(ev.evaluate(u, h), test::IsNear(ev.evaluate_on(piece, u), 0.0));
      CHECK(h == piece);
      hint = (trial % 2) ? h : 0;
      CHECK_THAT(ev.first_derivative_on(piece, u), test::IsNear(d[1], test::tol<T>(cond) * d1max));
      CHECK(std::abs(static_cast<double>(ev.speed_on(piece, u)) -
                     static_cast<double>(ref[1].norm())) <=
            static_cast<double>(test::tol<T>(4 * cond)) * d1max);
    }
  }
}

TEST_CASE("BSplineEvaluator on fitted scan lines: within 4 ulp of the coordinates",
          "[bspline][evaluator]") {
  // A smooth fitted line (the case the evaluator is for): the power-basis coefficients are
  // differences of nearby points, so p(u) is as accurate as de Boor's.
  std::mt19937_64 rng(37);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  double worst_ulps = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 20 + static_cast<int>(rng() % 500);
    Eigen::Matrix3Xd c(3, n);
    std::vector<double> U(4, 0.0);
    double x = 0;
    for (int i = 0; i < n; ++i) {
      x += 0.002 * (0.8 + 0.4 * unit(rng));
      c.col(i) << x, 0.02 * std::sin(18 * x) + 0.0002 * (unit(rng) - 0.5),
          0.85 + 0.01 * std::sin(10 * x + 0.3) + 0.0002 * (unit(rng) - 0.5);
    }
    for (int i = 0; i < n - 4; ++i) {
      U.push_back((i + 1.0 + 0.3 * (unit(rng) - 0.5)) / (n - 3));
    }
    U.insert(U.end(), 4, 1.0);
    const S3 s(3, U, c);
    const scrubplan::BSplineEvaluator<double, 3> ev(s);
    for (int q = 0; q < 2000; ++q) {
      const double u = unit(rng);
      const Eigen::Vector3d a = ev.evaluate(u);
      const Eigen::Vector3d b = s.evaluate(u);
      const double ulps =
          (a - b).cwiseAbs().maxCoeff() / (test::eps<double>() * b.cwiseAbs().maxCoeff());
      worst_ulps = std::max(worst_ulps, ulps);
    }
  }
  CHECK(worst_ulps <= 4.0);
  WARN("evaluator vs de Boor on smooth lines: worst " << worst_ulps << " ulp of |p|");
}

TEST_CASE("BSplineEvaluator domain, empty state and reuse", "[bspline][evaluator]") {
  std::mt19937_64 rng(41);
  const auto s = random_spline<double>(rng, 30, 3);
  scrubplan::BSplineEvaluator<double, 3> ev;
  CHECK(ev.empty());
  CHECK_THROWS_AS(ev.evaluate(0.5), scrubplan::Error);
  ev.assign(s);
  CHECK_FALSE(ev.empty());
  CHECK_THAT(ev.evaluate(1.0 + 1e-15), test::IsNear(ev.evaluate(1.0), 0.0));
  CHECK_THROWS_AS(ev.evaluate(1.01), scrubplan::Error);
  CHECK_THROWS_AS(ev.evaluate(-0.01), scrubplan::Error);
  CHECK_THROWS_AS(ev.evaluate(std::numeric_limits<double>::quiet_NaN()), scrubplan::Error);
  // Clamped ends: the first and last control points, to round-off.
  CHECK_THAT(ev.evaluate(0.0), test::IsNear(s.control_points().col(0), 1e-15));
  CHECK_THAT(ev.evaluate(1.0), test::IsNear(s.control_points().col(29), 4e-15));
  // Re-assigning a smaller spline reuses the buffers and forgets the old curve.
  const auto small = random_spline<double>(rng, 6, 2);
  ev.assign(small);
  CHECK(ev.degree() == 2);
  for (int q = 0; q <= 50; ++q) {
    CHECK_THAT(ev.evaluate(q / 50.0), test::IsNear(small.evaluate(q / 50.0), 1e-14));
  }
  // A degenerate, tiny domain still finds its pieces.
  const S3 tiny(3, {0, 0, 0, 0, 0.5e-310, 1e-310, 1e-310, 1e-310, 1e-310},
                Eigen::Matrix3Xd::Random(3, 5));
  const scrubplan::BSplineEvaluator<double, 3> et(tiny);
  CHECK(et.num_pieces() == 2);
  CHECK(et.find_piece(0.75e-310) == 1);
  CHECK(et.find_piece(0.25e-310) == 0);
}

TEST_CASE("Spline storage can be released and rebuilt", "[bspline]") {
  std::mt19937_64 rng(43);
  auto s = random_spline<double>(rng, 25, 3);
  const S3 copy = s;
  const double* kdata = s.knots().data();
  const double* cdata = s.control_points().data();
  auto st = std::move(s).release_storage();
  CHECK(st.knots.data() == kdata);  // the very buffers, handed out
  CHECK(st.control_points.data() == cdata);
  const S3 back(3, std::move(st));
  CHECK(back.knots() == copy.knots());
  CHECK(back.control_points() == copy.control_points());
  CHECK(back.knots().data() == kdata);
  for (int q = 0; q <= 20; ++q) {
    CHECK_THAT(back.evaluate(q / 20.0), test::IsNear(copy.evaluate(q / 20.0), 0.0));
  }
  // The Storage constructor checks the same invariants.
  S3::Storage bad{{0, 0, 0.5, 1, 1}, Eigen::Matrix3Xd::Zero(3, 2), {}};
  CHECK_THROWS_AS(S3(3, std::move(bad)), scrubplan::Error);
}
