// Seeded random stress of interpolation + corrected stepping (STYLE.md §10).
//
// SCRUBPLAN_STRESS_SEED (default 1) and SCRUBPLAN_STRESS_COUNT (default 10000) choose the run;
// a failing case prints its seed, its kind and its points as CSV, so it can be replayed with
//   SCRUBPLAN_STRESS_SEED=<seed> SCRUBPLAN_STRESS_COUNT=1 ./test_stress
#include <catch2/catch.hpp>
#include <random>
#include <string>

#include "scrubplan/curve/arc_length.hpp"
#include "scrubplan/curve/interpolation.hpp"
#include "support/random_curves.hpp"
#include "support/tolerance.hpp"

namespace test = scrubplan::test;

namespace {

enum class Kind { near_duplicates, uneven, collinear, closed_loop, scan_line };

const char* name(Kind k) {
  switch (k) {
    case Kind::near_duplicates:
      return "near-duplicates";
    case Kind::uneven:
      return "very uneven spacing";
    case Kind::collinear:
      return "collinear";
    case Kind::closed_loop:
      return "closed loop";
    case Kind::scan_line:
      return "noisy scan line";
  }
  return "?";
}

Eigen::Matrix3Xd make_case(std::mt19937_64& rng, Kind kind, int n) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Eigen::Matrix3Xd p(3, n);
  switch (kind) {
    case Kind::near_duplicates: {
      p = test::scan_line<double>(rng, n, 0.002, 0.0005);
      // Some points repeated exactly, some within the 1 µm tolerance, some just outside it.
      for (int i = 1; i < n; ++i) {
        const double r = unit(rng);
        if (r < 0.1) {
          p.col(i) = p.col(i - 1);
        } else if (r < 0.2) {
          p.col(i) = p.col(i - 1) + Eigen::Vector3d::Random().normalized() * 5e-7;
        } else if (r < 0.25) {
          p.col(i) = p.col(i - 1) + Eigen::Vector3d::Random().normalized() * 3e-6;
        }
      }
      break;
    }
    case Kind::uneven: {
      // Gaps spanning three orders of magnitude (10 µm … 10 cm) along a smooth curve.
      double t = 0;
      for (int i = 0; i < n; ++i) {
        t += std::pow(10.0, -5 + 4 * unit(rng));
        p.col(i) << t, 0.05 * std::sin(8 * t), 0.7 + 0.03 * std::cos(5 * t);
      }
      break;
    }
    case Kind::collinear: {
      const Eigen::Vector3d o = Eigen::Vector3d::Random();
      const Eigen::Vector3d d = Eigen::Vector3d::Random().normalized();
      double t = 0;
      for (int i = 0; i < n; ++i) {
        t += 0.001 + 0.01 * unit(rng);
        p.col(i) = o + t * d;
      }
      break;
    }
    case Kind::closed_loop: {
      const double r = 0.05 + 0.3 * unit(rng);
      for (int i = 0; i < n; ++i) {
        const double a = 2 * 3.141592653589793 * i / (n - 1);
        p.col(i) << r * std::cos(a), r * std::sin(a), 0.7 + 0.01 * std::sin(3 * a);
      }
      p.col(n - 1) = p.col(0);  // closed: last point equals the first (not consecutive)
      break;
    }
    case Kind::scan_line:
      p = test::scan_line<double>(rng, n, 0.002, 0.003);
      break;
  }
  return p;
}

}  // namespace

TEST_CASE("Stress: interpolation and corrected stepping on hostile point sets", "[stress]") {
  const auto seed = test::env_or("SCRUBPLAN_STRESS_SEED", 1);
  const auto count = test::env_or("SCRUBPLAN_STRESS_COUNT", 10000);
  std::uint64_t failures = 0;
  double worst_residual = 0;
  double worst_fluct = 0;
  for (std::uint64_t c = 0; c < count; ++c) {
    const std::uint64_t case_seed = seed * 1000003ULL + c;
    std::mt19937_64 rng(case_seed);
    const auto kind = static_cast<Kind>(rng() % 5);
    const int n = (kind == Kind::closed_loop ? 4 : 2) + static_cast<int>(rng() % 120);
    const auto pts = make_case(rng, kind, n);
    const auto fit = scrubplan::interpolate(pts);
    bool ok = fit.ok();
    double residual = 0;
    double fluct = 0;
    bool ends = true;
    std::string why = ok ? "" : fit.message;
    if (ok) {
      // Through every kept data point. Near-duplicates (3 µm gaps beside 2 mm ones) make the
      // collocation matrix poorly scaled, so the bound is relative to the extent: 1e-10.
      const double scale = std::max(1.0, pts.cwiseAbs().maxCoeff());
      for (Eigen::Index i = 0; i < fit.points.cols(); ++i) {
        residual = std::max(
            residual,
            (fit.spline->evaluate(fit.params[static_cast<std::size_t>(i)]) - fit.points.col(i))
                    .norm() /
                scale);
      }
      const double length = scrubplan::arc_length(*fit.spline);
      const double l = std::max(length / 40.0, 1e-5);
      const auto smp = scrubplan::sample_arc_length(*fit.spline, l);
      ok = smp.ok() && residual <= 1e-10;
      if (!smp.ok()) {
        why = smp.message;
      }
      if (smp.ok()) {
        fluct = smp.max_fluctuation;
        ends = (smp.samples.back().point - fit.points.col(fit.points.cols() - 1)).norm() <=
               1e-12 * scale;
        ok = ok && fluct <= 1e-9 && ends && smp.samples.front().u == 0.0;
      }
    } else if (kind == Kind::near_duplicates &&
               fit.status == scrubplan::FitStatus::too_few_points) {
      ok = true;  // every point merged into one: the right answer for this input
    }
    worst_residual = std::max(worst_residual, residual);
    worst_fluct = std::max(worst_fluct, fluct);
    if (!ok) {
      ++failures;
      if (failures <= 3) {
        FAIL_CHECK("stress case " << c << " (SCRUBPLAN_STRESS_SEED=" << seed << ", case seed "
                                  << case_seed << ", " << name(kind) << ", n=" << n
                                  << "): residual " << residual << ", fluctuation " << fluct
                                  << ", ends " << ends << " " << why << "\npoints:\n"
                                  << test::to_csv(pts));
      }
    }
  }
  CHECK(failures == 0);
  WARN(count << " stress cases (seed " << seed << "): worst relative residual " << worst_residual
             << ", worst chord fluctuation " << worst_fluct);
}
