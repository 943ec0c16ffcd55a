// Tests of scrubplan/curve/detail/gauss_legendre.hpp: the N-point rules integrate polynomials of
// degree < 2N exactly (to round-off) and not degree 2N — so the tabulated nodes are right.
#include "scrubplan/curve/detail/gauss_legendre.hpp"

#include <catch2/catch.hpp>
#include <cmath>

namespace gl = scrubplan::detail;

namespace {
// ∫_a^b x^k dx.
double exact(int k, double a, double b) {
  return (std::pow(b, k + 1) - std::pow(a, k + 1)) / (k + 1);
}
}  // namespace

TEST_CASE("Gauss-Legendre rules are exact up to degree 2N-1", "[gauss_legendre]") {
  const double a = -0.3;
  const double b = 1.7;
  for (int k = 0; k <= 16; ++k) {
    const auto f = [k](double x) { return std::pow(x, k); };
    const double g5 = gl::integrate<gl::GaussLegendre5>(f, a, b);
    const double g8 = gl::integrate<gl::GaussLegendre8>(f, a, b);
    const double e = exact(k, a, b);
    INFO("degree " << k);
    // 16-digit nodes and weights: ~1e-15 relative on these magnitudes (|e| ≤ 1e4).
    if (k <= 9) {
      CHECK(g5 == Approx(e).epsilon(1e-13));
    }
    if (k == 10) {
      CHECK(std::abs(g5 - e) > 1e-9 * std::abs(e));  // first degree the 5-point rule misses
    }
    if (k <= 15) {
      CHECK(g8 == Approx(e).epsilon(1e-13));
    }
    if (k == 16) {
      CHECK(std::abs(g8 - e) > 1e-9 * std::abs(e));
    }
  }
  // Weights sum to 2 on [-1, 1].
  CHECK(gl::integrate<gl::GaussLegendre8>([](double) { return 1.0; }, -1.0, 1.0) ==
        Approx(2.0).epsilon(1e-15));
}
