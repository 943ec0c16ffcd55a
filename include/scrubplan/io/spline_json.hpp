// scrubplan/io/spline_json.hpp — a fitted spline as JSON (compiled: scrubplan::io).
//
//   {"degree":3,"params":[…data-point parameters…],"knots":[…],"control_points":[[x,y,z],…]}
//
// Metres for the control points; params and knots are the dimensionless curve parameter.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "scrubplan/curve/bspline.hpp"
#include "scrubplan/io/result.hpp"

namespace scrubplan::io {

struct SplineJson {
  BSpline3d spline;
  std::vector<double> params;
};

/// The JSON text of a spline and its data-point parameters (round-trip exact doubles).
std::string format_spline_json(const BSpline3d& spline, const std::vector<double>& params);

/// Writes it to `path`.
Status write_spline_json(const std::string& path, const BSpline3d& spline,
                         const std::vector<double>& params);

/// Parses the JSON held in memory (fuzzer entry point); a spline violating its invariants is an
/// error naming the invariant, never an exception.
Result<SplineJson> parse_spline_json(std::string_view text, std::string_view source);

/// Reads it from `path`.
Result<SplineJson> read_spline_json(const std::string& path);

}  // namespace scrubplan::io
