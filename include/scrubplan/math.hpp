// scrubplan/math.hpp — the library's mathematical constants (one definition each).
#pragma once

namespace scrubplan {

/// π in double precision (the nearest double to π, as EIGEN_PI and M_PI).
inline constexpr double kPi = 3.14159265358979323846;

}  // namespace scrubplan
