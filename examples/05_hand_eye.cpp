// Example 5 — hand-eye calibration from pose pairs (eye-to-hand: the camera fixed at the base).
//
// A known base_T_camera and flange_T_target make 20 pose pairs (the arm at 20 poses, the camera
// seeing the target on the flange), with 0.5 mm / 0.05° of camera noise; calibrate_hand_eye
// (refined) finds base_T_camera back. Prints its error against the truth and the residuals.
#include <cstdio>
#include <random>
#include <vector>

#include "scrubplan/frames/hand_eye.hpp"
#include "scrubplan/frames/pose.hpp"
#include "scrubplan/math.hpp"

int main() {
  using scrubplan::pose_from_xyz_rpy;
  const auto base_T_camera = pose_from_xyz_rpy(-0.20, 0.05, 0.25, -1.6, 0.02, -1.5);
  const auto flange_T_target = pose_from_xyz_rpy(0.0, 0.02, 0.08, 0.1, -0.05, 0.3);
  std::mt19937 rng(7);
  std::normal_distribution<double> mm(0.0, 0.0005), rad(0.0, 0.05 * scrubplan::kPi / 180);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<scrubplan::HandEyePair<double>> pairs;
  for (int i = 0; i < 20; ++i) {
    const auto base_T_flange =
        pose_from_xyz_rpy(0.35 + 0.1 * u(rng), 0.15 * u(rng), 0.30 + 0.1 * u(rng),
                          scrubplan::kPi + 0.4 * u(rng), 0.4 * u(rng), 0.8 * u(rng));
    const auto seen = base_T_camera.inverse() * base_T_flange * flange_T_target;
    const auto noise = pose_from_xyz_rpy(mm(rng), mm(rng), mm(rng), rad(rng), rad(rng), rad(rng));
    pairs.push_back({base_T_flange, seen * noise});
  }
  const auto r = scrubplan::calibrate_hand_eye(pairs, scrubplan::HandEyeSetup::eye_to_hand,
                                               scrubplan::HandEyeMethod::refined);
  if (!r.ok()) {
    std::fprintf(stderr, "calibration failed: %s\n", r.message.c_str());
    return 3;
  }
  const auto error = base_T_camera.inverse() * r.base_T_camera();
  const double t_mm = error.translation().norm() * 1e3;
  const double r_deg = Eigen::AngleAxisd(error.linear()).angle() * 180 / scrubplan::kPi;
  std::printf(
      "base_T_camera from %zu pairs: %.3f mm, %.4f deg from the truth; residuals rms "
      "%.3f mm, %.4f deg\n",
      pairs.size(), t_mm, r_deg, r.residuals.translation_rms * 1e3,
      r.residuals.rotation_rms * 180 / scrubplan::kPi);
  return t_mm < 3.0 && r_deg < 0.2 ? 0 : 1;  // a few times the noise
}
