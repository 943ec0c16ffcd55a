// Example 4 — inverse kinematics along a path: the RM-65-B follows a straight 20 cm stroke.
//
// Flange poses every 5 mm along a line in front of the arm, the brush pointing down; Arm::inverse
// continues each solution from the previous one (no branch jumps); the forward kinematics of
// every solution must give its pose back. Prints the joint travel and the round-trip error.
#include <algorithm>
#include <cstdio>
#include <optional>

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/frames/pose.hpp"
#include "scrubplan/math.hpp"

int main() {
  const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  const Eigen::Matrix3d down = scrubplan::rpy_to_rotation(scrubplan::kPi, 0.0, 0.0);  // tool z down
  std::optional<Eigen::VectorXd> previous;
  Eigen::VectorXd first, last;
  double worst_position = 0, worst_angle = 0, largest_step = 0;
  const int n = 41;
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d p(0.35, -0.10 + 0.20 * k / (n - 1), 0.25);
    const auto pose = scrubplan::make_pose(down, p);
    const auto q = arm.inverse(pose, previous ? &*previous : nullptr);
    if (!q) {
      std::fprintf(stderr, "pose %d out of reach\n", k);
      return 3;
    }
    const auto back = arm.forward(*q);
    worst_position = std::max(worst_position, (back.translation() - p).norm());
    worst_angle =
        std::max(worst_angle, Eigen::AngleAxisd(back.linear().transpose() * down).angle());
    if (previous) largest_step = std::max(largest_step, (*q - *previous).cwiseAbs().maxCoeff());
    if (k == 0) first = *q;
    last = *q;
    previous = q;
  }
  std::printf("%s: %d poses over 0.20 m; joint travel J1 %.2f deg, largest step %.3f deg\n",
              arm.name().c_str(), n, (last[0] - first[0]) * 180 / scrubplan::kPi,
              largest_step * 180 / scrubplan::kPi);
  std::printf("FK(IK(pose)) error: max %.2e m, %.2e rad\n", worst_position, worst_angle);
  return worst_position < 1e-9 && worst_angle < 1e-9 && largest_step < 0.1 ? 0 : 1;
}
