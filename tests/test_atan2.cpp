// detail::atan2 against long double atan2l (the x87 extended precision: 11 more bits than
// double, so it measures double ulps): random directions over many magnitudes, the points where
// the kernel switches (t = tan(π/8), t = 1), the axes, and the standard's special cases.
#include "scrubplan/frames/detail/atan2.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <utility>

namespace {

// |r − ref| in units of the last place of the double nearest ref.
double ulp_error(double r, long double ref) {
  const double d = static_cast<double>(ref);
  const double ulp =
      std::nextafter(std::abs(d), std::numeric_limits<double>::infinity()) - std::abs(d);
  return static_cast<double>(std::abs(static_cast<long double>(r) - ref) / ulp);
}

double worst_on(const std::vector<std::pair<double, double>>& yx) {
  double worst = 0;
  for (const auto& [y, x] : yx) {
    worst = std::max(
        worst, ulp_error(scrubplan::detail::atan2(y, x),
                         std::atan2(static_cast<long double>(y), static_cast<long double>(x))));
  }
  return worst;
}

}  // namespace

TEST_CASE("atan2 is within 2 ulp of the exact value on random directions and magnitudes") {
  std::mt19937_64 rng(20261215);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  std::uniform_int_distribution<int> exponent(-300, 300);
  std::vector<std::pair<double, double>> yx;
  yx.reserve(2'000'000);
  for (int i = 0; i < 2'000'000; ++i) {
    const double th = angle(rng);
    const double r = std::ldexp(1.0, exponent(rng)) * (1 + angle(rng) / 8);
    yx.emplace_back(r * std::sin(th), r * std::cos(th));
  }
  const double worst = worst_on(yx);
  INFO("worst error " << worst << " ulp");
  CHECK(worst <= 2.0);
}

TEST_CASE("atan2 is within 2 ulp where its kernel switches and near the axes") {
  std::vector<std::pair<double, double>> yx;
  const double t8 = std::tan(M_PI / 8);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> jitter(-1e-6, 1e-6);
  for (double t : {t8, 1.0, 0.0, 1e-300, 1e-20, 1e-8, 0.5, 2.0, 1 / t8, 1e8, 1e20}) {
    for (int i = 0; i < 20'000; ++i) {
      const double tt = std::max(0.0, t * (1 + jitter(rng)));
      for (double sy : {1.0, -1.0}) {
        for (double sx : {1.0, -1.0}) {
          yx.emplace_back(sy * tt, sx * 1.0);
          yx.emplace_back(sy * 1.0, sx * tt);  // the swapped octants
        }
      }
    }
  }
  // Exactly on the switch and one ulp either side.
  for (double t : {t8, std::nextafter(t8, 0.0), std::nextafter(t8, 1.0), 1.0,
                   std::nextafter(1.0, 0.0), std::nextafter(1.0, 2.0)}) {
    yx.emplace_back(t, 1.0);
    yx.emplace_back(1.0, t);
    yx.emplace_back(-t, -1.0);
  }
  const double worst = worst_on(yx);
  INFO("worst error " << worst << " ulp");
  CHECK(worst <= 2.0);
}

TEST_CASE("atan2 keeps the standard's special cases") {
  using scrubplan::detail::atan2;
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double big = std::numeric_limits<double>::max();
  const double tiny = std::numeric_limits<double>::denorm_min();
  const double cases[][2] = {{0.0, 1.0},  {-0.0, 1.0}, {0.0, -1.0}, {-0.0, -1.0}, {1.0, 0.0},
                             {1.0, -0.0}, {-1.0, 0.0}, {0.0, 0.0},  {-0.0, -0.0}, {0.0, -0.0},
                             {inf, 1.0},  {1.0, inf},  {1.0, -inf}, {-inf, -inf}, {inf, inf},
                             {big, big},  {-big, big}, {big, -1.0}, {tiny, 1.0},  {tiny, -tiny},
                             {1.0, tiny}, {tiny, big}};
  for (const auto& c : cases) {
    const double r = atan2(c[0], c[1]), ref = std::atan2(c[0], c[1]);
    INFO("atan2(" << c[0] << ", " << c[1] << ") = " << r << ", std " << ref);
    CHECK(std::signbit(r) == std::signbit(ref));
    CHECK(ulp_error(r, std::atan2(static_cast<long double>(c[0]),
                                  static_cast<long double>(c[1]))) <= 2.0);
  }
  CHECK(std::isnan(atan2(nan, 1.0)));
  CHECK(std::isnan(atan2(1.0, nan)));
  // Other scalars use std::atan2.
  CHECK(scrubplan::detail::atan2<float>(1.0f, 2.0f) == std::atan2(1.0f, 2.0f));
}

TEST_CASE("atan2_pair is atan2 on each pair, bit for bit, special cases included") {
  std::mt19937_64 rng(20261216);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  std::uniform_int_distribution<int> exponent(-300, 300);
  const double inf = std::numeric_limits<double>::infinity(), nan = std::nan("");
  const double special[] = {0.0, -0.0, inf, -inf, nan, 1e-310, -1e-310, 1.0, -1.0};
  std::uniform_int_distribution<int> pick(0, 40);
  const auto draw = [&](double& y, double& x) {
    const int k = pick(rng);
    if (k < 9) {  // one coordinate special, about one pair in four
      y = special[k];
      x = std::ldexp(1.0, exponent(rng)) * std::cos(angle(rng));
      if (k % 2) std::swap(x, y);
      return;
    }
    const double th = angle(rng), r = std::ldexp(1.0, exponent(rng)) * (1 + angle(rng) / 8);
    y = r * std::sin(th);
    x = r * std::cos(th);
  };
  const auto same = [](double a, double b) {
    std::uint64_t ua, ub;
    std::memcpy(&ua, &a, 8);
    std::memcpy(&ub, &b, 8);
    return ua == ub || (std::isnan(a) && std::isnan(b));
  };
  std::size_t differ = 0, special_lanes = 0;
  for (int i = 0; i < 1'000'000; ++i) {
    double y0, x0, y1, x1, r0, r1;
    draw(y0, x0);
    draw(y1, x1);
    scrubplan::detail::atan2_pair(y0, x0, y1, x1, r0, r1);
    differ += same(r0, scrubplan::detail::atan2(y0, x0)) ? 0 : 1;
    differ += same(r1, scrubplan::detail::atan2(y1, x1)) ? 0 : 1;
    special_lanes += !std::isfinite(y0 + x0) || y0 == 0 || x0 == 0 ? 1 : 0;
  }
  CHECK(differ == 0);
  CHECK(special_lanes > 100'000);  // the scalar fallback was exercised
  // Other scalars: std::atan2 on each pair.
  float f0, f1;
  scrubplan::detail::atan2_pair(1.0f, 2.0f, -3.0f, -0.5f, f0, f1);
  CHECK(f0 == std::atan2(1.0f, 2.0f));
  CHECK(f1 == std::atan2(-3.0f, -0.5f));
}
