// scrubplan/arm.hpp — one arm for the planner: the built-in RM-65 models (closed-form IK, the
// branch nearest the previous solution by the largest single-joint change) or any serial chain
// (e.g. from a URDF; damped least squares seeded from the previous solution). It gives what
// time_parameterize() needs: the joint limits (position, speed, acceleration) and an IK callable.
//
// Joint accelerations are not in the RM-65 datasheet (rm65/FACTS.md §6, item 11); RealMan's
// configuration guide asks for acceleration/speed ≥ 1.5 for joints (FACTS.md §3.10). The
// default max_accel is that smallest ratio: 1.5 × the max speed of each joint (rad/s²).
//
// Units: rad, rad/s, rad/s², m.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/kinematics.hpp"
#include "scrubplan/pose.hpp"
#include "scrubplan/rm65.hpp"
#include "scrubplan/timing.hpp"

namespace scrubplan {

/// The joint acceleration / speed ratio used when none is given (FACTS.md §3.10: ≥ 1.5).
template <typename Scalar>
constexpr Scalar default_accel_per_speed() {
  return Scalar(1.5);
}

template <typename Scalar>
class Arm {
 public:
  using Vec = Eigen::VectorX<Scalar>;

  /// A built-in RM-65 (rm65::rm65_b(), rm65::rm65_6f()).
  static Arm from_rm65(rm65::Model<Scalar> model) {
    Arm a;
    a.name_ = model.name();
    a.limits_ = {Vec(model.lower()), Vec(model.upper()), Vec(model.max_speed()),
                 Vec(model.max_speed() * default_accel_per_speed<Scalar>())};
    a.model_ = std::move(model);
    return a;
  }

  /// Any serial chain (a URDF's): IK by damped least squares. Chains without speed limits (0 or
  /// none, i.e. infinite) are rejected: the planner needs them.
  /// @throws Error if a joint has no positive speed limit.
  static Arm from_chain(std::string name, SerialChain<Scalar> chain,
                        DlsOptions<Scalar> dls = DlsOptions<Scalar>()) {
    Arm a;
    a.name_ = std::move(name);
    const Vec speed = chain.max_speed();
    detail::require((speed.array() > Scalar(0)).all() && speed.allFinite(), "Arm: chain '", a.name_,
                    "' needs a finite positive speed limit on every joint, got ",
                    speed.transpose());
    a.limits_ = {chain.lower(), chain.upper(), speed, speed * default_accel_per_speed<Scalar>()};
    dls.position_tolerance = std::max(dls.position_tolerance, Scalar(1e-9));
    dls.rotation_tolerance = std::max(dls.rotation_tolerance, Scalar(1e-9));
    a.dls_ = dls;
    a.model_ = std::move(chain);
    return a;
  }

  const std::string& name() const { return name_; }
  Eigen::Index dof() const { return limits_.dof(); }
  const ArmLimits<Scalar>& limits() const { return limits_; }
  bool closed_form() const { return std::holds_alternative<rm65::Model<Scalar>>(model_); }

  Pose3<Scalar> forward(const Vec& q) const {
    detail::require(q.size() == dof(), "Arm::forward: need ", dof(), " joints, got ", q.size());
    if (const auto* m = std::get_if<rm65::Model<Scalar>>(&model_)) {
      return rm65::forward<Scalar>(*m, rm65::Joints<Scalar>(q));
    }
    return std::get<SerialChain<Scalar>>(model_).forward(q);
  }

  /// Joints within the limits that reach base_T_flange, continuing `previous` (the branch with
  /// the smallest largest joint change, or the DLS seeded from it); without `previous`, the
  /// most central branch (RM-65) or the best of a few seeds (chains). nullopt: unreachable.
  std::optional<Vec> inverse(const Pose3<Scalar>& base_T_flange, const Vec* previous) const {
    if (const auto* m = std::get_if<rm65::Model<Scalar>>(&model_)) {
      const rm65::Joints<Scalar> ref =
          previous ? rm65::Joints<Scalar>(*previous) : rm65::Joints<Scalar>::Zero();
      const auto r = rm65::inverse<Scalar>(*m, base_T_flange, ref);
      if (!r.ok()) return std::nullopt;
      const auto c = previous ? rm65::select_branch<Scalar>(*m, r, ref)
                              : rm65::select_most_central<Scalar>(*m, r);
      if (!c.ok()) return std::nullopt;
      return Vec(c.q);
    }
    const auto& chain = std::get<SerialChain<Scalar>>(model_);
    if (previous) {
      const auto r = inverse_dls(chain, base_T_flange, *previous, dls_);
      if (r.ok()) return r.q;
      return std::nullopt;
    }
    // No reference: the limits' midpoint, then seeded random restarts (deterministic).
    std::mt19937 rng(7);
    Vec seed = (limits_.lower + limits_.upper) / Scalar(2);
    for (int attempt = 0; attempt < 16; ++attempt) {
      const auto r = inverse_dls(chain, base_T_flange, seed, dls_);
      if (r.ok()) return r.q;
      for (Eigen::Index j = 0; j < seed.size(); ++j) {
        std::uniform_real_distribution<double> u(double(limits_.lower[j]),
                                                 double(limits_.upper[j]));
        seed[j] = Scalar(u(rng));
      }
    }
    return std::nullopt;
  }

  /// Every solution of base_T_flange within the limits (RM-65: each branch, unwrapped nearest
  /// zero inside the limits; chains: the DLS solutions from the midpoint and seeded restarts,
  /// with their 2π variants on joints of more than a turn, duplicates removed) — the start
  /// candidates of time_parameterize().
  std::vector<Vec> inverse_all(const Pose3<Scalar>& base_T_flange) const {
    std::vector<Vec> out;
    const auto add = [&](const Vec& q) {
      for (const auto& o : out) {
        if ((o - q).cwiseAbs().maxCoeff() < Scalar(1e-6)) return;
      }
      out.push_back(q);
    };
    if (const auto* m = std::get_if<rm65::Model<Scalar>>(&model_)) {
      const auto r = rm65::inverse<Scalar>(*m, base_T_flange, rm65::Joints<Scalar>::Zero());
      for (int i = 0; i < r.count; ++i) {
        rm65::IkResult<Scalar> one = r;
        one.count = 1;
        one.solutions[0] = r.solutions[std::size_t(i)];
        const auto c = rm65::select_branch<Scalar>(*m, one, rm65::Joints<Scalar>::Zero());
        if (c.ok()) add(Vec(c.q));
      }
      return out;
    }
    const auto& chain = std::get<SerialChain<Scalar>>(model_);
    // A solution and its 2π variants on joints whose range exceeds a turn (a wrist that can
    // wind): the same pose, different room to the limits along the path.
    const Scalar turn = Scalar(2 * EIGEN_PI);
    const auto add_turns = [&](const Vec& q) {
      std::vector<Vec> variants{q};
      for (Eigen::Index j = 0; j < q.size(); ++j) {
        if (limits_.upper[j] - limits_.lower[j] <= turn) continue;
        const std::size_t n = variants.size();
        for (std::size_t v = 0; v < n; ++v) {
          for (const Scalar k : {-turn, turn}) {
            Vec w = variants[v];
            w[j] += k;
            if (w[j] >= limits_.lower[j] && w[j] <= limits_.upper[j]) variants.push_back(w);
          }
        }
      }
      for (const auto& w : variants) add(w);
    };
    std::mt19937 rng(11);
    Vec seed = (limits_.lower + limits_.upper) / Scalar(2);
    for (int attempt = 0; attempt < 16; ++attempt) {
      const auto r = inverse_dls(chain, base_T_flange, seed, dls_);
      if (r.ok()) add_turns(r.q);
      for (Eigen::Index j = 0; j < seed.size(); ++j) {
        std::uniform_real_distribution<double> u(double(limits_.lower[j]),
                                                 double(limits_.upper[j]));
        seed[j] = Scalar(u(rng));
      }
    }
    return out;
  }

  /// The IK as the callable time_parameterize() takes.
  auto ik() const {
    return [this](const Pose3<Scalar>& T, const Vec* previous) { return inverse(T, previous); };
  }

 private:
  Arm() : model_(SerialChain<Scalar>()) {}
  std::string name_;
  ArmLimits<Scalar> limits_;
  DlsOptions<Scalar> dls_;
  std::variant<SerialChain<Scalar>, rm65::Model<Scalar>> model_;
};

}  // namespace scrubplan
