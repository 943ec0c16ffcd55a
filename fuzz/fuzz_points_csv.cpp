// libFuzzer target: scrubplan::io::parse_points_csv. Invariant: every parsed point is finite
// (the reader refuses NaN and infinities).
#include "fuzz_check.hpp"
#include "scrubplan/io/csv.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = io::parse_points_csv(fuzz::bytes(data, size), "points.csv");
  if (!r.ok()) return 0;
  fuzz::check(r.value().allFinite(), "finite points");
  return 0;
}
