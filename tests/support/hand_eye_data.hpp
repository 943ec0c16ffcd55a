// tests/support/hand_eye_data.hpp — simulated hand-eye pose pairs (tests and benches).
//
// The protocol of OpenCV's own calibrateHandEye test (modules/calib3d/test/
// test_calibration_hand_eye.cpp), re-implemented on std::mt19937_64: a random pose has a
// rotation vector θ·a with a uniform in [−1, 1]³ (not normalized) and θ uniform in a range with a
// random sign, and each translation component uniform in a positive range with a random sign.
//   X (camera link → camera): θ ∈ [10°, 50°], t ∈ [0.05, 0.5] m
//   Y (target link → target): θ ∈ [5°, 85°],  t ∈ [0.5, 3.5] m
//   G_i, the robot pose in OpenCV's "gripper2base" role: θ ∈ [5°, 45°], t ∈ [0.5, 1.5] m
// and camera_T_target_i = X⁻¹ G_i⁻¹ Y. Eye-in-hand: G_i = base_T_flange_i (OpenCV's test as is).
// Eye-to-hand: OpenCV's documented use swaps the roles (gripper2base ← flange_T_base), so
// G_i = flange_T_base_i and base_T_flange_i = G_i⁻¹. Noise (when asked): N(0, σ) added to each
// component of the rotation vector and of the translation, σ = 2 mrad and 5 mm on
// camera_T_target, 1 mrad and 1 mm on the robot pose as reported (base_T_flange).
#pragma once

#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "scrubplan/frames/hand_eye.hpp"

namespace scrubplan::test {

struct HandEyeNoise {
  double camera_rotation = 0.002;     // rad per rotation-vector component
  double camera_translation = 0.005;  // m per component
  double robot_rotation = 0.001;
  double robot_translation = 0.001;
};

struct HandEyeScene {
  Pose3d X;  // camera_link_T_camera (truth)
  Pose3d Y;  // target_link_T_target (truth)
  std::vector<HandEyePair<double>> pairs;
};

inline Pose3d random_protocol_pose(std::mt19937_64& rng, double min_theta, double max_theta,
                                   double min_t, double max_t) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const auto sign = [&] { return unit(rng) < 0 ? -1.0 : 1.0; };
  Eigen::Vector3d axis(unit(rng), unit(rng), unit(rng));
  const double theta = std::uniform_real_distribution<double>(min_theta, max_theta)(rng) * sign();
  std::uniform_real_distribution<double> tr(min_t, max_t);
  Eigen::Vector3d t;
  for (int k = 0; k < 3; ++k) t[k] = tr(rng);
  for (int k = 0; k < 3; ++k) t[k] *= sign();
  const Eigen::Vector3d w = theta * axis;
  Pose3d T = Pose3d::Identity();
  T.linear() = scrubplan::so3_exp<double>(w);
  T.translation() = t;
  return T;
}

// The pose with N(0, σ_r) added to each rotation-vector component and N(0, σ_t) to each
// translation component.
inline Pose3d perturb(std::mt19937_64& rng, const Pose3d& T, double sigma_r, double sigma_t) {
  std::normal_distribution<double> nr(0.0, sigma_r), nt(0.0, sigma_t);
  Eigen::Vector3d w = scrubplan::so3_log<double>(T.linear());
  for (int k = 0; k < 3; ++k) w[k] += nr(rng);
  Pose3d out = T;
  out.linear() = scrubplan::so3_exp<double>(w);
  for (int k = 0; k < 3; ++k) out.translation()[k] += nt(rng);
  return out;
}

inline HandEyeScene opencv_protocol_scene(std::mt19937_64& rng, int n, HandEyeSetup setup,
                                          bool noisy, const HandEyeNoise& noise = {}) {
  constexpr double deg = 3.14159265358979323846 / 180.0;
  HandEyeScene s;
  s.X = random_protocol_pose(rng, 10 * deg, 50 * deg, 0.05, 0.5);
  s.Y = random_protocol_pose(rng, 5 * deg, 85 * deg, 0.5, 3.5);
  for (int i = 0; i < n; ++i) {
    const Pose3d G = random_protocol_pose(rng, 5 * deg, 45 * deg, 0.5, 1.5);
    HandEyePair<double> p;
    p.base_T_flange = setup == HandEyeSetup::eye_in_hand ? G : Pose3d(G.inverse());
    p.camera_T_target = s.X.inverse() * G.inverse() * s.Y;
    if (noisy) {
      p.camera_T_target =
          perturb(rng, p.camera_T_target, noise.camera_rotation, noise.camera_translation);
      p.base_T_flange =
          perturb(rng, p.base_T_flange, noise.robot_rotation, noise.robot_translation);
    }
    s.pairs.push_back(p);
  }
  return s;
}

// Rotation error (rad) and translation error (m) of an estimate against the truth; the angle by
// Eigen's quaternion route (2·atan2), accurate at small angles.
struct PoseError {
  double rotation;
  double translation;
};

inline PoseError pose_error(const Pose3d& estimate, const Pose3d& truth) {
  const Eigen::Matrix3d dR = truth.linear().transpose() * estimate.linear();
  return {Eigen::AngleAxisd(dR).angle(), (estimate.translation() - truth.translation()).norm()};
}

}  // namespace scrubplan::test
