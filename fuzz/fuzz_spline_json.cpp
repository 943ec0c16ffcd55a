// libFuzzer target: scrubplan::io::parse_spline_json. Invariant: the spline's JSON form parses
// back to the same degree, knots, control points and parameters bit for bit.
#include "fuzz_check.hpp"
#include "scrubplan/io/spline_json.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = io::parse_spline_json(fuzz::bytes(data, size), "spline.json");
  if (!r.ok()) return 0;
  const io::SplineJson& s = r.value();
  const auto again = io::parse_spline_json(io::format_spline_json(s.spline, s.params), "again");
  fuzz::check(again.ok(), "the JSON form parses");
  const io::SplineJson& t = again.value();
  fuzz::check(t.spline.degree() == s.spline.degree(), "same degree");
  fuzz::check(fuzz::same_bits(t.spline.knots(), s.spline.knots()), "same knots");
  fuzz::check(fuzz::same_bits(t.spline.control_points(), s.spline.control_points()),
              "same control points");
  fuzz::check(fuzz::same_bits(t.params, s.params), "same parameters");
  return 0;
}
