// libFuzzer target: scrubplan::io::parse_urdf (tinyxml2 plus the chain builder). Invariants: a
// parsed chain has at least one joint; every joint has a finite origin, a unit axis and limits
// lower <= upper with a speed > 0; the link list runs from the chain's base to its flange.
#include "fuzz_check.hpp"
#include "scrubplan/io/urdf.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = io::parse_urdf(fuzz::bytes(data, size), "fuzz.urdf");
  if (!r.ok()) return 0;
  const io::UrdfChain& c = r.value();
  fuzz::check(c.chain.dof() >= 1, "a moving joint");
  for (const auto& j : c.chain.joints()) {
    fuzz::check(j.parent_T_joint.matrix().allFinite(), "finite joint origin");
    fuzz::check(std::abs(j.axis.norm() - 1.0) < 1e-12, "unit axis");
    fuzz::check(!(j.limits.lower > j.limits.upper), "lower <= upper");
    fuzz::check(j.limits.max_speed > 0, "positive speed");
  }
  fuzz::check(c.chain.last_T_flange().matrix().allFinite(), "finite flange pose");
  fuzz::check(!c.links.empty() && c.links.front() == c.chain.base_link() &&
                  c.links.back() == c.chain.flange_link(),
              "links from base to flange");
  return 0;
}
