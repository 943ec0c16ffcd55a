// libFuzzer target: scrubplan::io::parse_pose_json (key "base_T_camera"). Invariants: the pose is
// finite and rigid (RᵀR = I, det R = +1 within 1e-12); its JSON form parses back to the same
// translation bit for bit and the same rotation within 1e-14 per entry (the SVD
// re-orthonormalization rounds: 1.3e-15 on an input the fuzzer found).
#include <Eigen/Geometry>

#include "fuzz_check.hpp"
#include "scrubplan/io/pose_json.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = io::parse_pose_json(fuzz::bytes(data, size), "fuzz.json", "base_T_camera");
  if (!r.ok()) return 0;
  const Eigen::Isometry3d& T = r.value();
  fuzz::check(T.matrix().allFinite(), "finite pose");
  const Eigen::Matrix3d R = T.linear();
  fuzz::check((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-12,
              "orthonormal rotation");
  fuzz::check(std::abs(R.determinant() - 1.0) < 1e-12, "proper rotation");
  const auto again =
      io::parse_pose_json(io::format_pose_json(T, "base_T_camera"), "again", "base_T_camera");
  fuzz::check(again.ok(), "the JSON form parses");
  fuzz::check(fuzz::same_bits(again.value().translation(), T.translation()), "same translation");
  fuzz::check((again.value().linear() - R).cwiseAbs().maxCoeff() <= 1e-14, "same rotation");
  return 0;
}
