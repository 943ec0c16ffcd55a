// libFuzzer target: scrubplan::io::parse_trajectory_csv (traj.csv without joints). Invariant: the
// rows formatted again by format_trajectory_csv parse back to the same rows bit for bit.
#include "fuzz_check.hpp"
#include "scrubplan/io/trajectory.hpp"

namespace {
bool same(const scrubplan::io::TrajectoryRow& a, const scrubplan::io::TrajectoryRow& b) {
  using scrubplan::fuzz::same_bits;
  return a.line == b.line && a.index == b.index && same_bits(a.s, b.s) &&
         same_bits(a.point, b.point) && same_bits(a.normal, b.normal) && same_bits(a.rpy, b.rpy) &&
         same_bits(a.flange, b.flange);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = io::parse_trajectory_csv(fuzz::bytes(data, size), "traj.csv");
  if (!r.ok()) return 0;
  const auto& rows = r.value();
  const auto again = io::parse_trajectory_csv(io::format_trajectory_csv(rows), "again");
  fuzz::check(again.ok() && again.value().size() == rows.size(), "the CSV form parses");
  for (std::size_t i = 0; i < rows.size(); ++i) {
    fuzz::check(same(again.value()[i], rows[i]), "same rows");
  }
  return 0;
}
