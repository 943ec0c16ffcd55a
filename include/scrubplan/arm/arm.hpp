// scrubplan/arm/arm.hpp — one arm for the planner: the built-in RM-65 models (closed-form IK, the
// branch nearest the previous solution by the largest single-joint change) or any serial chain
// (e.g. from a URDF; damped least squares seeded from the previous solution, and where that
// fails the nearest of its start candidates, like the closed form's branch switch; see
// docs/KINEMATICS.md, "The planner's chain arm"). It gives what time_parameterize() needs: the
// joint limits (position, speed, acceleration) and an IK callable.
//
// Joint accelerations are not in the RM-65 datasheet (rm65/FACTS.md §6, item 11); RealMan's
// configuration guide asks for acceleration/speed ≥ 1.5 for joints (FACTS.md §3.10). The
// default max_accel is that smallest ratio: 1.5 × the max speed of each joint (rad/s²).
//
// Units: rad, rad/s, rad/s², m.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "scrubplan/arm/clearance.hpp"
#include "scrubplan/arm/kinematics.hpp"
#include "scrubplan/arm/rm65.hpp"
#include "scrubplan/arm/timing.hpp"
#include "scrubplan/error.hpp"
#include "scrubplan/frames/pose.hpp"
#include "scrubplan/frames/tool_frame.hpp"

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
    // The reach bound (triangle inequality): joint 1's origin is fixed in the base; every later
    // origin and the flange are at most their origin offsets further.
    if (chain.dof() > 0) {
      a.shoulder_ = chain.joints().front().parent_T_joint.translation();
      a.reach_ = chain.last_T_flange().translation().norm();
      for (std::size_t i = 1; i < chain.joints().size(); ++i) {
        a.reach_ += chain.joints()[i].parent_T_joint.translation().norm();
      }
    }
    a.model_ = std::move(chain);
    return a;
  }

  /// This arm with narrower limits (e.g. the tighter of the model's and a controller's,
  /// robot::tighter_limits): the planner, the timing and (RM-65) the closed-form IK's branch
  /// choice all use them. A chain's DLS IK keeps its chain's own limits.
  /// @throws Error if `limits` are malformed (ArmLimits::check) or of another size.
  Arm with_limits(const ArmLimits<Scalar>& limits) const {
    limits.check();
    detail::require(limits.dof() == dof(), "Arm::with_limits: need ", dof(), " joints, got ",
                    limits.dof());
    Arm a = *this;
    a.limits_ = limits;
    if (const auto* m = std::get_if<rm65::Model<Scalar>>(&model_)) {
      a.model_ = rm65::Model<Scalar>(
          m->name(), m->d1(), m->a2(), m->d4(), m->d6(), rm65::Joints<Scalar>(limits.lower),
          rm65::Joints<Scalar>(limits.upper), rm65::Joints<Scalar>(limits.max_speed));
    }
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

  /// The forearm at q (base frame, m): the elbow (the J3 axis: MDH frame 3's origin, link 3 of a
  /// chain) and the wrist centre (frame 4's origin, where J4, J5 and J6 cross on the RM-65) — the
  /// capsule arm/clearance.hpp checks. A chain: the origins of its links dof − 3 and dof − 2
  /// (1-based; the same links for a 6-joint arm); fewer than 4 joints: both at the flange.
  /// @throws Error if q has the wrong size.
  Forearm<Scalar> forearm(const Vec& q) const {
    detail::require(q.size() == dof(), "Arm::forearm: need ", dof(), " joints, got ", q.size());
    if (const auto* m = std::get_if<rm65::Model<Scalar>>(&model_)) {
      // θ2 = q2 + π/2, ψ = θ2 + θ3 (rm65::forward): the elbow a2 along the upper arm from J2, the
      // wrist centre d4 further along the forearm.
      const Scalar c1 = std::cos(q[0]), s1 = std::sin(q[0]);
      const Scalar c2 = -std::sin(q[1]), s2 = std::cos(q[1]);
      const Scalar cpsi = -std::cos(q[1] + q[2]), spsi = -std::sin(q[1] + q[2]);
      const Scalar ue = m->a2() * c2, u = ue + m->d4() * spsi;
      const Scalar h = m->a2() * s2 - m->d4() * cpsi;
      return {Eigen::Vector3<Scalar>(ue * c1, ue * s1, m->d1() + m->a2() * s2),
              Eigen::Vector3<Scalar>(u * c1, u * s1, m->d1() + h)};
    }
    const auto links = std::get<SerialChain<Scalar>>(model_).forward_links(q);
    if (links.size() < 5) return {links.back().translation(), links.back().translation()};
    const std::size_t n = links.size() - 1;  // the flange is last
    return {links[n - 4].translation(), links[n - 3].translation()};
  }

  /// The forearm as the callable SceneClearance takes.
  std::function<Forearm<Scalar>(const Vec&)> forearm_fn() const {
    return [this](const Vec& q) { return forearm(q); };
  }

  /// The joints of `q`'s flange lifted back along its own z (the tool axis, towards the arm) by
  /// the first of `lifts` (m) that the IK reaches, continuing `q`; nullopt when none is reached.
  /// The via point of a move to a pose near the skin: the last leg a short move along the tool
  /// axis, not a joint-space swing across the surface.
  std::optional<Vec> lifted(const Vec& q, std::initializer_list<Scalar> lifts) const {
    for (const Scalar lift : lifts) {
      auto pose = forward(q);
      pose.translation() -= lift * pose.linear().col(2);
      if (auto via = inverse(pose, &q)) return via;
    }
    return std::nullopt;
  }

  /// Joints within the limits that reach base_T_flange, continuing `previous`: the branch with
  /// the smallest largest joint change (RM-65), or the DLS seeded from it (chains; where that
  /// fails — the branch leaves the limits — the candidate of inverse_all() with the smallest
  /// largest joint change, each joint moved by 2π nearest `previous`, like the RM-65's branch
  /// switch). Without `previous`, the most central solution (RM-65: the largest smallest
  /// distance to a limit; chains: inverse_all()'s first). nullopt: unreachable (never NaN).
  std::optional<Vec> inverse(const Pose3<Scalar>& base_T_flange, const Vec* previous) const {
    if (const auto* m = std::get_if<rm65::Model<Scalar>>(&model_)) {
      if (previous) {
        const auto c = rm65::inverse_nearest<Scalar>(*m, base_T_flange, *previous);
        if (!c.ok()) return std::nullopt;
        return Vec(c.q);
      }
      const auto r = rm65::inverse<Scalar>(*m, base_T_flange);
      if (!r.ok()) return std::nullopt;
      const auto c = rm65::select_most_central<Scalar>(*m, r);
      if (!c.ok()) return std::nullopt;
      return Vec(c.q);
    }
    const auto& chain = std::get<SerialChain<Scalar>>(model_);
    if (out_of_reach(base_T_flange)) return std::nullopt;
    if (previous) {
      const auto r = inverse_dls(chain, base_T_flange, *previous, dls_);
      if (r.ok()) return r.q;
      // The branch of `previous` leaves the limits here (or the solve stalled): as the closed
      // form does, take the solution with the smallest largest joint change from `previous`
      // among every start candidate, each joint moved by 2π to its value nearest `previous`
      // inside the limits (a jump: time_parameterize() reports it as a discontinuity).
      std::optional<Vec> best;
      Scalar best_step = std::numeric_limits<Scalar>::infinity();
      for (const Vec& c : inverse_all(base_T_flange)) {
        Vec q = c;
        for (Eigen::Index j = 0; j < q.size(); ++j) {
          rm65::detail::unwrap_into<Scalar>(c[j], (*previous)[j], limits_.lower[j],
                                            limits_.upper[j], Scalar(0), q[j]);
        }
        const Scalar step = (q - *previous).cwiseAbs().maxCoeff();
        if (step < best_step) {
          best_step = step;
          best = std::move(q);
        }
      }
      return best;
    }
    // No reference: the most central solution (inverse_all() puts it first), as for the RM-65.
    auto all = inverse_all(base_T_flange);
    if (all.empty()) return std::nullopt;
    return std::move(all.front());
  }

  /// The start candidates of time_parameterize() for a plan: every solution (inverse_all()) of
  /// the flange pose `standoff` (m) above the first sample with a pose, for a tool of
  /// `tool_length` (m, flange to brush tip); empty when no sample has a pose or none is reached.
  std::vector<Vec> start_candidates(const std::vector<PathFrames<Scalar>>& frames, Scalar standoff,
                                    Scalar tool_length) const {
    for (const auto& f : frames) {
      for (const auto& s : f.samples) {
        if (s.has_pose) return inverse_all(at_press(s, -standoff, tool_length));
      }
    }
    return {};
  }

  /// Every solution of base_T_flange within the limits, each joint unwrapped nearest zero
  /// inside its limits (RM-65: each branch; chains: the DLS solutions from the seeds — the
  /// middle of the limits, every quarter-point corner, uniform points — duplicates removed,
  /// most central first: the distances to the limits compared smallest first, then the next
  /// smallest, …) — the start candidates of time_parameterize(). A chain's list can
  /// miss a branch the seeds do not lead to (measured on the RM-65-B URDF: 2038 of 2050
  /// branches over 300 random poses, most misses near the wrist singularity or a limit).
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
    if (out_of_reach(base_T_flange)) return out;
    for (const Vec& seed : seeds()) {
      const auto r = inverse_dls(chain, base_T_flange, seed, dls_);
      if (!r.ok()) continue;
      // As for the RM-65: each joint moved by 2π to its value nearest zero inside the limits
      // (one representative per solution; the winding ones follow along the path).
      Vec q = r.q;
      for (Eigen::Index j = 0; j < q.size(); ++j) {
        rm65::detail::unwrap_into<Scalar>(r.q[j], Scalar(0), limits_.lower[j], limits_.upper[j],
                                          Scalar(0), q[j]);
      }
      add(q);
    }
    // Most central first: the distances to the limits compared smallest first, then the next
    // smallest, … (on a 1e-6 rad grid; two branches often share the joint nearest a limit —
    // shoulder and elbow set it, the wrist does not — and the next joint decides).
    const auto room = [&](const Vec& q) {
      const Vec m = (q - limits_.lower).cwiseMin(limits_.upper - q);
      std::vector<long long> r(std::size_t(m.size()));
      for (Eigen::Index j = 0; j < m.size(); ++j) {
        r[std::size_t(j)] = std::llround(std::min(double(m[j]), 1e6) * 1e6);  // ∞: continuous
      }
      std::sort(r.begin(), r.end());
      return r;
    };
    std::vector<std::pair<std::vector<long long>, std::size_t>> order;
    for (std::size_t i = 0; i < out.size(); ++i) order.push_back({room(out[i]), i});
    std::stable_sort(order.begin(), order.end(),
                     [](const auto& a, const auto& b) { return a.first > b.first; });
    std::vector<Vec> sorted;
    sorted.reserve(out.size());
    for (const auto& o : order) sorted.push_back(std::move(out[o.second]));
    return sorted;
  }

  /// inverse() written into `q` (dof() values, e.g. a column of a joint matrix), continuing
  /// `previous` (dof() values, or nullptr for none) — the same joints to the last bit, without
  /// the Vec that inverse() allocates (RM-65 with a previous solution). False, and q unchanged,
  /// where inverse() gives nullopt.
  /// @throws Error if q does not have dof() rows.
  bool inverse_into(const Pose3<Scalar>& base_T_flange, const Scalar* previous,
                    Eigen::Ref<Vec> q) const {
    detail::require(q.size() == dof(), "Arm::inverse_into: need ", dof(), " joints, got ",
                    q.size());
    if (const auto* m = std::get_if<rm65::Model<Scalar>>(&model_); m && previous) {
      const auto c = rm65::inverse_nearest<Scalar>(
          *m, base_T_flange,
          rm65::Joints<Scalar>(Eigen::Map<const rm65::Joints<Scalar>>(previous)));
      if (!c.ok()) return false;
      q = c.q;
      return true;
    }
    const Vec prev = previous ? Vec(Eigen::Map<const Vec>(previous, dof())) : Vec();
    const auto r = inverse(base_T_flange, previous ? &prev : nullptr);
    if (!r) return false;
    q = *r;
    return true;
  }

  /// The IK as the callable time_parameterize() takes.
  auto ik() const {
    return [this](const Pose3<Scalar>& T, const Vec* previous) { return inverse(T, previous); };
  }

 private:
  Arm() : model_(SerialChain<Scalar>()) {}

  // Farther from joint 1 than any configuration reaches (no DLS run needed: the planner asks
  // every sample of an out-of-reach scene for its start candidates).
  bool out_of_reach(const Pose3<Scalar>& base_T_flange) const {
    return (base_T_flange.translation() - shoulder_).norm() >
           reach_ * (Scalar(1) + Scalar(1e-9)) + Scalar(1e-9);
  }

  // DLS start points without a reference (deterministic): the middle of the joint box, its
  // quarter-point corners (every joint at middle ± range/4 — the sign patterns in which the
  // branches of a 6R arm differ: shoulder, elbow, wrist; all 2^n for n ≤ 7, else 128 drawn
  // patterns), then 64 uniform points. Joints without finite limits use a turn around 0 (or
  // next to their one finite limit).
  std::vector<Vec> seeds() const {
    const Eigen::Index n = dof();
    const Scalar turn = Scalar(2 * EIGEN_PI);
    Vec lo = limits_.lower, hi = limits_.upper;
    for (Eigen::Index j = 0; j < n; ++j) {
      if (!std::isfinite(lo[j]) && !std::isfinite(hi[j])) {
        lo[j] = -turn / 2;
        hi[j] = turn / 2;
      } else if (!std::isfinite(lo[j])) {
        lo[j] = hi[j] - turn;
      } else if (!std::isfinite(hi[j])) {
        hi[j] = lo[j] + turn;
      }
    }
    const Vec mid = (lo + hi) / Scalar(2), quarter = (hi - lo) / Scalar(4);
    std::vector<Vec> out{mid};
    std::mt19937 rng(11);
    const bool all_corners = n <= 7;
    const std::uint32_t corners = all_corners ? (std::uint32_t(1) << n) : 128u;
    for (std::uint32_t c = 0; c < corners; ++c) {
      Vec s = mid;
      for (Eigen::Index j = 0; j < n; ++j) {
        const bool up = all_corners ? ((c >> j) & 1u) != 0 : (rng() & 1u) != 0;
        s[j] += up ? quarter[j] : -quarter[j];
      }
      out.push_back(s);
    }
    for (int k = 0; k < 64; ++k) {
      Vec s(n);
      for (Eigen::Index j = 0; j < n; ++j) {
        s[j] = Scalar(std::uniform_real_distribution<double>(double(lo[j]), double(hi[j]))(rng));
      }
      out.push_back(s);
    }
    return out;
  }

  std::string name_;
  ArmLimits<Scalar> limits_;
  DlsOptions<Scalar> dls_;
  // Chains: no solution exists beyond `reach_` from joint 1's origin `shoulder_` (base frame).
  Eigen::Vector3<Scalar> shoulder_ = Eigen::Vector3<Scalar>::Zero();
  Scalar reach_ = std::numeric_limits<Scalar>::infinity();
  std::variant<SerialChain<Scalar>, rm65::Model<Scalar>> model_;
};

/// The joints of one planned line (solve_joints()): column k for sample k.
template <typename Scalar>
struct LineJoints {
  /// dof() × samples (rad); NaN in the columns of samples not solved.
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> q;
  /// 1 where sample k has a pose and the arm reaches it.
  std::vector<std::uint8_t> solved;
  std::size_t solved_count = 0;
};

/// The frame → joint path of a plan, before time parameterization: for each line, its first
/// reachable posed sample by inverse(pose, nullptr) (the most central solution), each later one
/// by inverse(pose, the last solved joints) — Arm::inverse() sample to sample, without a
/// per-sample allocation (RM-65). Samples without a pose, or out of reach (trim_to_reach() takes
/// those off line ends), are left unsolved and the next one continues from the last solved.
template <typename Scalar>
std::vector<LineJoints<Scalar>> solve_joints(const std::vector<PathFrames<Scalar>>& lines,
                                             const Arm<Scalar>& arm) {
  std::vector<LineJoints<Scalar>> out(lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto& samples = lines[i].samples;
    LineJoints<Scalar>& lj = out[i];
    lj.q.setConstant(arm.dof(), static_cast<Eigen::Index>(samples.size()),
                     std::numeric_limits<Scalar>::quiet_NaN());
    lj.solved.assign(samples.size(), 0);
    const Scalar* previous = nullptr;
    for (std::size_t k = 0; k < samples.size(); ++k) {
      if (!samples[k].has_pose) continue;
      const auto c = static_cast<Eigen::Index>(k);
      if (!arm.inverse_into(samples[k].base_T_flange, previous, lj.q.col(c))) continue;
      lj.solved[k] = 1;
      ++lj.solved_count;
      previous = lj.q.col(c).data();
    }
  }
  return out;
}

}  // namespace scrubplan
