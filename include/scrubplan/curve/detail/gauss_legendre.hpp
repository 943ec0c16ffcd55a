// scrubplan/curve/detail/gauss_legendre.hpp — fixed-order Gauss–Legendre rules on [a, b].
#pragma once

#include <array>

namespace scrubplan::detail {

// Abscissae on [-1, 1] and weights (Abramowitz & Stegun, Table 25.4), 16 significant digits.
struct GaussLegendre2 {  // ±1/√3, weights 1
  static constexpr std::array<double, 2> x{-0.5773502691896258, 0.5773502691896258};
  static constexpr std::array<double, 2> w{1.0, 1.0};
};

struct GaussLegendre3 {  // 0, ±√(3/5); 8/9, 5/9
  static constexpr std::array<double, 3> x{-0.7745966692414834, 0.0, 0.7745966692414834};
  static constexpr std::array<double, 3> w{0.5555555555555556, 0.8888888888888889,
                                           0.5555555555555556};
};

struct GaussLegendre5 {
  static constexpr std::array<double, 5> x{-0.9061798459386640, -0.5384693101056831, 0.0,
                                           0.5384693101056831, 0.9061798459386640};
  static constexpr std::array<double, 5> w{0.2369268850561891, 0.4786286704993665,
                                           0.5688888888888889, 0.4786286704993665,
                                           0.2369268850561891};
};

struct GaussLegendre8 {
  static constexpr std::array<double, 8> x{
      -0.9602898564975363, -0.7966664774136267, -0.5255324099163290, -0.1834346424956498,
      0.1834346424956498,  0.5255324099163290,  0.7966664774136267,  0.9602898564975363};
  static constexpr std::array<double, 8> w{
      0.1012285362903763, 0.2223810344533745, 0.3137066458778873, 0.3626837833783620,
      0.3626837833783620, 0.3137066458778873, 0.2223810344533745, 0.1012285362903763};
};

/// ∫_a^b f(u) du by the rule `Rule`. Exact for polynomials of degree < 2·Rule::x.size().
template <typename Rule, typename Scalar, typename F>
Scalar integrate(F&& f, Scalar a, Scalar b) {
  const Scalar half = (b - a) / Scalar(2);
  const Scalar mid = (a + b) / Scalar(2);
  Scalar sum = Scalar(0);
  for (std::size_t i = 0; i < Rule::x.size(); ++i) {
    sum += Scalar(Rule::w[i]) * f(mid + half * Scalar(Rule::x[i]));
  }
  return sum * half;
}

}  // namespace scrubplan::detail
