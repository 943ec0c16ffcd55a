// scrubplan/arm/detail/timing_fine.hpp — time_parameterize's fine nodes: every phase resampled at
// `resolution` along σ on its pose curve and solved by IK node by node (branch continuity from
// the previous node); a joint-space travel is a straight line in joint space. Where the IK cannot
// follow (no solution, a step > max_node_step, too near the scene), the pieces are cut there
// (timing_pieces.hpp) and the phases rebuilt, until the arm follows every phase.
//
// Part of arm/timing.hpp, which includes it after its public types: not a header of its own.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "scrubplan/arm/detail/timing_phases.hpp"
#include "scrubplan/arm/detail/timing_pieces.hpp"
#include "scrubplan/arm/detail/timing_state.hpp"

namespace scrubplan {
namespace detail {

// How a phase's fine pass ended: followed, the pieces cut (rebuild and start over), or the
// motion failed (JointTrajectory set).
enum class FineResult { done, cut, failed };

// The fine pass over st.phases: st.fine, st.curves and st.start (see the file comment). `ik` as
// time_parameterize's; `fk` its forward kinematics (NoForward: no joint-space travel).
template <typename Scalar, typename Ik, typename Fk>
class FinePass {
 public:
  using Vec = Eigen::VectorX<Scalar>;
  using Node = PathNode<Scalar>;
  static constexpr bool has_fk = has_forward<Fk>;

  FinePass(TimingState<Scalar>& st, Ik& ik, const Fk& fk) : st_(st), ik_(ik), fk_(fk) {}

  // Passes until the arm follows every phase of the pieces left (true), cutting and rebuilding
  // after each failure; false (st.out failed) where no cut helps, or once no piece is left
  // (unreachable, naming the first failure). `chosen` starts the motion while it still begins
  // at the first pose it was chosen for, (start_line, start_index).
  bool run(const std::optional<Vec>& chosen, std::size_t start_line, std::size_t start_index) {
    for (;;) {
      if (st_.pieces.empty()) {
        const auto ff = *first_failure_;
        st_.fail(TimingStatus::unreachable, ff.first,
                 "no piece of any line within the arm's reach; first: " + ff.second);
        return false;
      }
      st_.start =
          (st_.pieces.front().line == start_line && st_.pieces.front().idx.front() == start_index)
              ? chosen
              : std::nullopt;
      const FineResult r = pass();
      if (r == FineResult::failed) return false;
      if (r == FineResult::done) return true;
      build_phases(st_);
    }
  }

 private:
  // One pass over every phase, from the start.
  FineResult pass() {
    prev_.reset();
    st_.fine.assign(st_.phases.size(), {});
    st_.curves.assign(st_.phases.size(), {});
    Scalar sigma0 = 0;
    for (std::size_t p = 0; p < st_.phases.size(); ++p) {
      const FineResult r = st_.phases[p].joint ? joint_travel(p, sigma0) : along_keys(p, sigma0);
      if (r != FineResult::done) return r;
      sigma0 = st_.fine[p].back().sigma;
    }
    return FineResult::done;
  }

  // Both poses of a sample within reach (2 IK calls, no reference).
  bool reachable(const PathSample<Scalar>& s) {
    st_.out.ik_calls += 2;
    return ik_(s.base_T_flange, nullptr) && ik_(at_press(s, -st_.o.standoff, st_.d), nullptr);
  }

  // The arm cannot follow phase p at `at`: cut the pieces (FineResult::cut) or fail.
  FineResult failed(std::size_t p, const FineNode<Scalar>& at, bool flip, const std::string& what,
                    bool obstructed = false) {
    if (!first_failure_) first_failure_.emplace(*at.key, what);
    const auto can_reach = [this](const PathSample<Scalar>& s) { return reachable(s); };
    if (!cut_pieces(st_, p, at, flip, obstructed, has_fk, can_reach)) {
      st_.fail(flip ? TimingStatus::discontinuous : TimingStatus::unreachable, *at.key, what);
      return FineResult::failed;
    }
    return FineResult::cut;
  }

  // The candidate branches at the standoff pose `air` for a joint-space travel from `from`: the
  // branch nearest `from` at the contact pose taken back to the standoff, the solver's own choice
  // there, the branch nearest `from` there (duplicates left out).
  std::vector<Vec> branch_candidates(const Pose3<Scalar>& air, const Pose3<Scalar>& contact,
                                     const Vec& from) {
    std::vector<Vec> cands;
    const auto add = [&](std::optional<Vec> c) {
      ++st_.out.ik_calls;
      if (!c) return;
      for (const auto& x : cands) {
        if ((x - *c).cwiseAbs().maxCoeff() <= Scalar(1e-9)) return;
      }
      cands.push_back(std::move(*c));
    };
    if (auto qc = ik_(contact, &from)) add(ik_(air, &*qc));
    ++st_.out.ik_calls;
    add(ik_(air, nullptr));
    add(ik_(air, &from));
    return cands;
  }

  // Whether the IK follows, from joints q0 at `air`, the approach of travel p (straight along K
  // to `contact`, at the fine resolution) and the first samples of its piece without a jump.
  bool follows(std::size_t p, const Vec& q0, const Pose3<Scalar>& air,
               const Pose3<Scalar>& contact) {
    const auto& o = st_.o;
    const auto& phases = st_.phases;
    Vec q = q0;
    const auto step_to = [&](const Pose3<Scalar>& T) {
      auto qn = ik_(T, &q);
      ++st_.out.ik_calls;
      if (!qn || (*qn - q).cwiseAbs().maxCoeff() > o.max_node_step) return false;
      q = std::move(*qn);
      return true;
    };
    const Scalar len = detail::sigma_distance(air, contact, st_.f_T_t, o.rotation_radius);
    const int m = std::max(1, int(std::ceil(len / o.resolution)));
    for (int j = 1; j <= m; ++j) {
      if (!step_to(detail::interpolate_pose(air, contact, Scalar(j) / Scalar(m)))) {
        return false;
      }
    }
    if (p + 2 < phases.size() && phases[p + 2].piece == phases[p].piece &&
        phases[p + 2].nodes.front().phase == Phase::scrub) {
      const auto& sk = phases[p + 2].nodes;
      for (std::size_t k = 1; k < std::min<std::size_t>(sk.size(), 9); ++k) {
        if (!step_to(sk[k].base_T_flange)) return false;
      }
    }
    return true;
  }

  // Phase p, a joint-space travel: from where the arm is (the previous piece's retreat) to the
  // branch that continues into the next piece's first contact pose (the first candidate from
  // which its approach and first samples follow, else the first), taken back to its standoff
  // pose. A straight line in joint space: within the limits, q″ = 0; the poses on the way are
  // the forward kinematics'. Cut where the brush tip would come below joint_travel_clearance ×
  // the standoff or too near the scene.
  FineResult joint_travel(std::size_t p, Scalar sigma0) {
    if constexpr (has_fk) {
      const auto& o = st_.o;
      const auto& keys = st_.phases[p].nodes;
      auto& f = st_.fine[p];
      const PhaseKeys<Scalar>& next = st_.phases[p + 1];  // its approach
      const Vec from = *prev_;
      const Pose3<Scalar>& air = next.nodes.front().base_T_flange;
      const Pose3<Scalar>& contact = next.nodes.back().base_T_flange;
      const std::vector<Vec> cands = branch_candidates(air, contact, from);
      std::optional<Vec> to;
      for (const auto& c : cands) {
        if (follows(p, c, air, contact)) {
          to = c;
          break;
        }
      }
      if (!to && !cands.empty()) to = cands.front();
      if (!to) {
        FineNode<Scalar> at{keys.back().base_T_flange, Vec(), 0, 0, 0,
                            &next.nodes.front(),       0,     0, 0, true};
        return failed(p + 1, at, false, "unreachable pose");
      }
      // σ per rad of a joint-space travel (its largest joint change).
      const Scalar joint_radius = o.rotation_radius > 0 ? o.rotation_radius : Scalar(0.1);
      const Scalar span = (*to - from).cwiseAbs().maxCoeff();
      const Scalar len = std::max(span * joint_radius, o.resolution);
      const int m = std::max(1, int(std::ceil(len / o.resolution)));
      Scalar lowest = std::numeric_limits<Scalar>::infinity();
      std::optional<BodyClearance<Scalar>> blocked;
      for (int j = 0; j <= m; ++j) {
        const Scalar w = Scalar(j) / Scalar(m);
        Vec q = j == m ? *to : Vec(from + w * (*to - from));
        Pose3<Scalar> pose = fk_(q);
        const Eigen::Vector3<Scalar> tip = pose.translation() + st_.d * pose.linear().col(2);
        lowest = std::min(lowest, detail::clearance(tip, st_.body));
        st_.travel_clearance = std::min(st_.travel_clearance, lowest);
        if (st_.scene.on && !blocked) {
          const Node& n0 = keys.front();
          const Node& n1 = next.nodes.front();
          const auto c =
              st_.scene.at(pose, &q, Phase::travel, n0.line, n0.index, n1.line, n1.index);
          if (st_.scene.short_of(c, Phase::travel)) blocked = c;
        }
        f.push_back({pose, std::move(q), sigma0 + w * len, Scalar(0), -o.standoff,
                     &keys[j == m ? 1 : 0], w, Scalar(0), std::size_t(j == m ? 1 : 0),
                     j == 0 || j == m});
      }
      if (lowest < o.joint_travel_clearance * o.standoff) {
        char why[160];
        std::snprintf(why, sizeof why,
                      "a joint-space travel (branch change) would take the brush tip %.1f mm "
                      "above the skin (below %.1f mm)",
                      double(lowest) * 1e3, double(o.joint_travel_clearance * o.standoff) * 1e3);
        FineNode<Scalar> at{keys.back().base_T_flange, Vec(), 0, 0, 0,
                            &next.nodes.front(),       0,     0, 0, true};
        return failed(p + 1, at, false, why);
      }
      if (blocked) {
        FineNode<Scalar> at{keys.back().base_T_flange, Vec(), 0, 0, 0,
                            &next.nodes.front(),       0,     0, 0, true};
        return failed(p + 1, at, false,
                      "a joint-space travel: " + st_.scene.obstruction(*blocked, Phase::travel),
                      true);
      }
      prev_ = *to;
      st_.curves[p] = detail::pose_curve(std::vector<Pose3<Scalar>>{f.front().pose, f.back().pose},
                                         st_.f_T_t, o.rotation_radius);
    } else {
      (void)p;
      (void)sigma0;
    }
    return FineResult::done;
  }

  // Phase p along its key poses: the pose curve through them, fine nodes every `resolution`
  // of σ (at least one per key interval, every key pose a node), each solved by IK from the
  // previous node's joints (the first from st.start, if any). Cut at the first node without a
  // solution, with a step > max_node_step, or too near the scene.
  FineResult along_keys(std::size_t p, Scalar sigma0) {
    const auto& o = st_.o;
    const auto& phases = st_.phases;
    const auto& keys = phases[p].nodes;
    auto& f = st_.fine[p];
    auto& curve = st_.curves[p];
    const auto& f_T_t = st_.f_T_t;
    std::vector<Pose3<Scalar>> key_poses;
    key_poses.reserve(keys.size());
    for (const auto& kn : keys) key_poses.push_back(kn.base_T_flange);
    curve = detail::pose_curve(key_poses, f_T_t, o.rotation_radius);
    const auto& cu = curve.u;
    for (std::size_t k = 0; k + 1 < keys.size(); ++k) {
      const Scalar len = detail::sigma_distance(keys[k].base_T_flange, keys[k + 1].base_T_flange,
                                                f_T_t, o.rotation_radius);
      const int m = std::max(1, int(std::ceil(len / o.resolution)));
      for (int j = 0; j < m; ++j) {
        const Scalar w = Scalar(j) / Scalar(m);
        const Scalar u = (1 - w) * cu[k] + w * cu[k + 1];
        f.push_back({j == 0 ? keys[k].base_T_flange : curve(u), Vec(), Scalar(0), Scalar(0),
                     (1 - w) * keys[k].press + w * keys[k + 1].press, &keys[k], u, Scalar(0), k,
                     j == 0});
      }
    }
    f.push_back({keys.back().base_T_flange, Vec(), Scalar(0), Scalar(0), keys.back().press,
                 &keys.back(), cu.back(), Scalar(0), keys.size() - 1, true});
    const std::optional<Vec>& start = st_.start;
    for (std::size_t k = 0; k < f.size(); ++k) {
      f[k].sigma = k == 0 ? sigma0
                          : f[k - 1].sigma + detail::sigma_distance(f[k - 1].pose, f[k].pose, f_T_t,
                                                                    o.rotation_radius);
      auto q = (!prev_ && start) ? std::optional<Vec>(*start)
                                 : ik_(f[k].pose, prev_ ? &*prev_ : nullptr);
      ++st_.out.ik_calls;
      if (!q) return failed(p, f[k], false, "unreachable pose");
      if (prev_ && ((*q - *prev_).cwiseAbs().maxCoeff() > o.max_node_step)) {
        return failed(p, f[k], true,
                      "IK jumps by " + std::to_string(double((*q - *prev_).cwiseAbs().maxCoeff())) +
                          " rad between neighbouring path nodes");
      }
      if (st_.scene.on) {
        const Node& kn = *f[k].key;
        const Node& to =
            kn.phase == Phase::travel && p + 1 < phases.size() ? phases[p + 1].nodes.front() : kn;
        const auto c = st_.scene.at(f[k].pose, &*q, kn.phase, kn.line, kn.index, to.line, to.index);
        if (st_.scene.short_of(c, kn.phase)) {
          return failed(p, f[k], false, st_.scene.obstruction(c, kn.phase), true);
        }
      }
      f[k].q = *q;
      prev_ = std::move(q);
      const Scalar rate = curve.sigma_rate(f[k].u, o.rotation_radius);
      f[k].du_dsigma = rate > 0 ? Scalar(1) / rate : Scalar(0);
    }
    return FineResult::done;
  }

  TimingState<Scalar>& st_;
  Ik& ik_;
  const Fk& fk_;
  std::optional<Vec> prev_;  ///< the joints of the last node solved
  /// The first failure seen (the message when no piece is left).
  std::optional<std::pair<Node, std::string>> first_failure_;
};

}  // namespace detail
}  // namespace scrubplan
