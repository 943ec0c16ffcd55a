// libFuzzer target: scrubplan::io::parse_hand_eye_pairs_json. Invariants: every pose is finite
// and rigid; the pairs' JSON form parses back to as many pairs with the same translations bit for
// bit and rotations within 1e-14 per entry (the SVD re-orthonormalization rounds).
#include <Eigen/Geometry>

#include "fuzz_check.hpp"
#include "scrubplan/io/hand_eye_json.hpp"

namespace {
bool rigid(const scrubplan::Pose3d& T) {
  const Eigen::Matrix3d R = T.linear();
  return T.matrix().allFinite() &&
         (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-12 &&
         std::abs(R.determinant() - 1.0) < 1e-12;
}
bool same(const scrubplan::Pose3d& a, const scrubplan::Pose3d& b) {
  return scrubplan::fuzz::same_bits(a.translation(), b.translation()) &&
         (a.linear() - b.linear()).cwiseAbs().maxCoeff() <= 1e-14;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = io::parse_hand_eye_pairs_json(fuzz::bytes(data, size), "pairs.json");
  if (!r.ok()) return 0;
  const auto& pairs = r.value();
  for (const auto& p : pairs) {
    fuzz::check(rigid(p.base_T_flange) && rigid(p.camera_T_target), "rigid poses");
  }
  const auto again = io::parse_hand_eye_pairs_json(io::format_hand_eye_pairs_json(pairs), "again");
  fuzz::check(again.ok() && again.value().size() == pairs.size(), "the JSON form parses");
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    fuzz::check(same(again.value()[i].base_T_flange, pairs[i].base_T_flange) &&
                    same(again.value()[i].camera_T_target, pairs[i].camera_T_target),
                "same pairs");
  }
  return 0;
}
