// Tests of scrubplan/io/spline_json.hpp: exact round trip; malformed JSON and invalid splines
// are errors, never exceptions.
#include "scrubplan/io/spline_json.hpp"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <random>

#include "scrubplan/curve/interpolation.hpp"
#include "support/random_curves.hpp"
#include "support/tolerance.hpp"

namespace io = scrubplan::io;
namespace test = scrubplan::test;

TEST_CASE("Spline JSON round trip is exact and has the documented keys", "[io][json]") {
  std::mt19937_64 rng(401);
  const auto fit = scrubplan::interpolate(test::scan_line<double>(rng, 50));
  REQUIRE(fit.ok());
  const auto text = io::format_spline_json(*fit.spline, fit.params);
  const auto j = nlohmann::json::parse(text);
  CHECK(j["degree"] == 3);
  CHECK(j["params"].size() == 50);
  CHECK(j["knots"].size() == 54);
  CHECK(j["control_points"].size() == 50);
  CHECK(j["control_points"][0].size() == 3);
  const auto back = io::parse_spline_json(text, "mem");
  REQUIRE(back);
  CHECK(back.value().params == fit.params);
  CHECK(back.value().spline.knots() == fit.spline->knots());
  CHECK(
      (back.value().spline.control_points().array() == fit.spline->control_points().array()).all());
}

TEST_CASE("Spline JSON errors are values", "[io][json]") {
  const auto bad = [](const std::string& text, const std::string& needle) {
    const auto r = io::parse_spline_json(text, "s.json");
    INFO(text);
    REQUIRE_FALSE(r);
    CHECK_THAT(r.error(), Catch::Contains("s.json") && Catch::Contains(needle));
  };
  bad("", "not valid JSON");
  bad("{\"degree\":3,", "not valid JSON");
  bad("[1,2]", "expected a JSON object");
  bad("{\"params\":[],\"knots\":[],\"control_points\":[]}", "degree");
  bad("{\"degree\":99,\"params\":[],\"knots\":[],\"control_points\":[]}", "out of range");
  bad("{\"degree\":3,\"params\":[],\"knots\":\"x\",\"control_points\":[]}", "knots");
  bad("{\"degree\":3,\"params\":[],\"knots\":[0,0,0,0,1,1,1,1],\"control_points\":[[0,0,0]]}",
      "control points");
  bad("{\"degree\":1,\"params\":[],\"knots\":[0,0,1,1],\"control_points\":[[0,0],[1,1,1]]}",
      "control point 0");
  bad("{\"degree\":1,\"params\":[],\"knots\":[0,0,1,0.5],\"control_points\":[[0,0,0],[1,1,1]]}",
      "non-decreasing");
}
