// scrubplan/robot/arm_model.hpp — the small kinematic interface the RM-65 simulator runs on.
//
// The simulator needs forward kinematics (to report and log the flange pose), an inverse near
// a reference (movel, movep_canfd), and the joint limits and speeds. rm65_arm() provides them
// from scrubplan/arm/rm65.hpp (the RM-65-B or -6F closed form, datasheet limits and speeds); tests
// or other arms can supply their own implementation.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "scrubplan/frames/pose.hpp"
#include "scrubplan/robot/wire.hpp"

namespace scrubplan::robot {

/// The outcome of ArmModel::inverse: joints, or the controller error code a real controller
/// raises for that target (0x1002 beyond the joint limits, 0x1003 unreachable / singular).
struct IkOutcome {
  std::optional<Joints> q;
  int error_code = 0;
};

class ArmModel {
 public:
  virtual ~ArmModel() = default;
  virtual std::string name() const = 0;
  /// base_T_flange at joints `q` (rad).
  virtual Pose3d forward(const Joints& q) const = 0;
  /// The joints reaching base_T_flange within the limits, nearest to `reference` (the branch
  /// with the smallest largest single-joint change), or the error code.
  virtual IkOutcome inverse(const Pose3d& base_T_flange, const Joints& reference) const = 0;
  virtual Joints lower() const = 0;      ///< rad
  virtual Joints upper() const = 0;      ///< rad
  virtual Joints max_speed() const = 0;  ///< rad/s
  /// The modified-DH table the controller reports (get_DH_data): per joint alpha_{i-1}, a_{i-1},
  /// d_i, offset_i (rad, m, m, rad). Empty when the model has none.
  virtual std::vector<std::array<double, 4>> mdh() const { return {}; }
};

enum class Rm65Variant { b, six_f };

/// The RM-65 (scrubplan/arm/rm65.hpp): MDH closed-form FK and 8-branch IK, datasheet limits
/// (±178, ±130, ±135, ±178, ±128, ±360°) and speeds (180, 180, 225, 225, 225, 225 °/s).
std::shared_ptr<const ArmModel> rm65_arm(Rm65Variant variant = Rm65Variant::b);

}  // namespace scrubplan::robot
