// The RM-65 behind the simulator's ArmModel interface (scrubplan/arm/rm65.hpp).
#include "scrubplan/robot/arm_model.hpp"

#include "scrubplan/arm/rm65.hpp"

namespace scrubplan::robot {
namespace {

class Rm65Arm final : public ArmModel {
 public:
  explicit Rm65Arm(rm65::Model<double> m) : m_(std::move(m)) {}
  std::string name() const override { return m_.name(); }
  Pose3d forward(const Joints& q) const override { return rm65::forward<double>(m_, q); }
  IkOutcome inverse(const Pose3d& base_T_flange, const Joints& reference) const override {
    if (!is_rigid<double>(base_T_flange) || !reference.allFinite()) return {std::nullopt, 0x1003};
    const rm65::IkResult<double> r = rm65::inverse<double>(m_, base_T_flange, reference);
    if (r.status == rm65::IkStatus::unreachable) return {std::nullopt, 0x1003};
    const rm65::BranchChoice<double> c = rm65::select_branch<double>(m_, r, reference);
    if (!c.ok()) return {std::nullopt, 0x1002};
    return {c.q, 0};
  }
  Joints lower() const override { return m_.lower(); }
  Joints upper() const override { return m_.upper(); }
  Joints max_speed() const override { return m_.max_speed(); }
  std::vector<std::array<double, 4>> mdh() const override {
    std::vector<std::array<double, 4>> rows;
    for (const auto& r : m_.mdh()) rows.push_back({r.alpha, r.a, r.d, r.offset});
    return rows;
  }

 private:
  rm65::Model<double> m_;
};

}  // namespace

std::shared_ptr<const ArmModel> rm65_arm(Rm65Variant variant) {
  return std::make_shared<const Rm65Arm>(variant == Rm65Variant::b ? rm65::rm65_b<double>()
                                                                   : rm65::rm65_6f<double>());
}

}  // namespace scrubplan::robot
