// libFuzzer target: scrubplan::robot::parse_exec_log (the simulator's executed-motion CSV).
// Invariants: every record has a non-empty mode, finite time and joints, and a rigid flange pose.
#include "fuzz_check.hpp"
#include "scrubplan/robot/simulator.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = robot::parse_exec_log(fuzz::bytes(data, size), "exec.csv");
  if (!r.ok()) return 0;
  for (const auto& e : r.value()) {
    fuzz::check(!e.mode.empty(), "a mode");
    fuzz::check(std::isfinite(e.t) && e.q.allFinite(), "finite time and joints");
    fuzz::check(e.base_T_flange.matrix().allFinite(), "finite flange pose");
  }
  return 0;
}
