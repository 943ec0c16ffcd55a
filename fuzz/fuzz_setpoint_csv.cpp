// libFuzzer target: scrubplan::io::parse_setpoint_csv (traj.csv with joints). Invariants: every
// row has the same number of joints; formatted again by format_setpoint_csv the rows parse back
// to the same rows (pose, t, phase, press, joints) bit for bit.
#include "fuzz_check.hpp"
#include "scrubplan/io/trajectory.hpp"

namespace {
bool same(const scrubplan::io::SetpointRow& a, const scrubplan::io::SetpointRow& b) {
  using scrubplan::fuzz::same_bits;
  const auto& p = a.pose;
  const auto& q = b.pose;
  return p.line == q.line && p.index == q.index && same_bits(p.s, q.s) &&
         same_bits(p.point, q.point) && same_bits(p.normal, q.normal) && same_bits(p.rpy, q.rpy) &&
         same_bits(p.flange, q.flange) && same_bits(a.t, b.t) && a.phase == b.phase &&
         same_bits(a.press, b.press) && same_bits(a.q, b.q);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = io::parse_setpoint_csv(fuzz::bytes(data, size), "traj.csv");
  if (!r.ok()) return 0;
  const auto& rows = r.value();
  for (const auto& row : rows) {
    fuzz::check(row.q.size() == rows.front().q.size(), "same joint count on every row");
  }
  if (rows.empty()) return 0;
  const auto again = io::parse_setpoint_csv(io::format_setpoint_csv(rows), "again");
  fuzz::check(again.ok() && again.value().size() == rows.size(), "the CSV form parses");
  for (std::size_t i = 0; i < rows.size(); ++i) {
    fuzz::check(same(again.value()[i], rows[i]), "same rows");
  }
  return 0;
}
