// scrubplan/arm/detail/timing_phases.hpp — time_parameterize's phases as key poses: per piece,
// the travel to it (a Cartesian hop lifted to keep the standoff, or joint space), its approach,
// scrub and retreat; and the start branch, judged over every key pose.
//
// Part of arm/timing.hpp, which includes it after its public types: not a header of its own.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include "scrubplan/arm/detail/timing_state.hpp"

namespace scrubplan {
namespace detail {

// The travel from the standoff pose above (last_line, last_index) to `air_in` (the standoff above
// (to_line, to_index)), lifted until the tip keeps the standoff (checked every 2 mm) and, with a
// scene, the clearance: its nodes and the lowest clearance seen. Memoized in st.hops by its ends.
template <typename Scalar>
const TravelHop<Scalar>& hop(TimingState<Scalar>& st, const Pose3<Scalar>& last_air_pose,
                             std::size_t last_line, std::size_t last_index,
                             const Pose3<Scalar>& air_in, std::size_t to_line,
                             std::size_t to_index) {
  const auto& o = st.o;
  const Scalar d = st.d;
  const std::array<std::size_t, 4> id{last_line, last_index, to_line, to_index};
  if (const auto it = st.hops.find(id); it != st.hops.end()) return it->second;
  TravelHop<Scalar> h{{}, std::numeric_limits<Scalar>::infinity()};
  const Eigen::Vector3<Scalar> n_mean =
      (last_air_pose.linear().col(2) + air_in.linear().col(2)).normalized() * Scalar(-1);
  // The end points are `standoff` above their own samples; the clearance estimate (height
  // over the nearest sample's tangent plane) reads a little less there on a convex back. The
  // hop must stay at least as high as the blend of its end points' clearances (capped at
  // the standoff): lift it by a sine bump along the mean outward normal until it does.
  const Eigen::Vector3<Scalar> tip0 =
      last_air_pose.translation() + d * last_air_pose.linear().col(2);
  const Eigen::Vector3<Scalar> tip1 = air_in.translation() + d * air_in.linear().col(2);
  const Scalar c0 = detail::clearance(tip0, st.body), c1 = detail::clearance(tip1, st.body);
  Scalar lift = 0;
  for (int attempt = 0; attempt < 16; ++attempt) {
    const Scalar len = (air_in.translation() - last_air_pose.translation()).norm();
    const int m = std::max(2, int(std::ceil(len / Scalar(0.002))) + 1);
    h.nodes.clear();
    Scalar worst = std::numeric_limits<Scalar>::infinity(), shortfall = 0;
    for (int k = 0; k <= m; ++k) {
      const Scalar w = Scalar(k) / Scalar(m);
      Pose3<Scalar> p = detail::interpolate_pose(last_air_pose, air_in, w);
      p.translation() += lift * std::sin(Scalar(EIGEN_PI) * w) * n_mean;
      h.nodes.push_back({p, Phase::travel, last_line, last_index, -o.standoff});
      const Eigen::Vector3<Scalar> tip = p.translation() + d * p.linear().col(2);
      const Scalar c = detail::clearance(tip, st.body);
      worst = std::min(worst, c);
      const Scalar target = std::min(o.standoff, (1 - w) * c0 + w * c1);
      shortfall = std::max(shortfall, target - c);
      if (st.scene.on) {
        const auto cs =
            st.scene.at(p, nullptr, Phase::travel, last_line, last_index, to_line, to_index);
        shortfall = std::max(shortfall, std::max(o.clearance.clearance - cs.distance, -cs.target));
      }
    }
    h.worst = std::min(h.worst, worst);
    if (shortfall <= o.standoff * Scalar(1e-3)) break;
    lift += shortfall * Scalar(1.5) + Scalar(0.001);
  }
  return st.hops.emplace(id, std::move(h)).first->second;
}

// st.phases from st.pieces, in order: per piece, the travel to it (but for the first), its
// approach (standoff → contact along K), scrub (its posed samples; left out with fewer than two)
// and retreat (contact → standoff). st.travel_clearance: the lowest of the Cartesian hops.
template <typename Scalar>
void build_phases(TimingState<Scalar>& st) {
  const auto& o = st.o;
  const Scalar d = st.d;
  auto& phases = st.phases;
  phases.clear();
  st.travel_clearance = std::numeric_limits<Scalar>::infinity();
  for (std::size_t pi = 0; pi < st.pieces.size(); ++pi) {
    const ScrubPiece& pc = st.pieces[pi];
    const auto& smp = st.lines[pc.line].samples;
    const auto& first = smp[pc.idx.front()];
    const auto& last = smp[pc.idx.back()];
    const Pose3<Scalar> air_in = at_press(first, -o.standoff, d);
    const Pose3<Scalar> air_out = at_press(last, -o.standoff, d);
    if (pi > 0) {
      const ScrubPiece& from = st.pieces[pi - 1];
      const std::size_t fl = from.line, fi = from.idx.back();
      const Pose3<Scalar> last_air_pose = at_press(st.lines[fl].samples[fi], -o.standoff, d);
      PhaseKeys<Scalar> travel{{}, o.travel_speed, pi, pc.joint_travel};
      if (pc.joint_travel) {
        travel.nodes.push_back({last_air_pose, Phase::travel, fl, fi, -o.standoff});
        travel.nodes.push_back({air_in, Phase::travel, fl, fi, -o.standoff});
      } else {
        const TravelHop<Scalar>& h =
            hop(st, last_air_pose, fl, fi, air_in, pc.line, pc.idx.front());
        travel.nodes = h.nodes;
        st.travel_clearance = std::min(st.travel_clearance, h.worst);
      }
      phases.push_back(std::move(travel));
    }
    PhaseKeys<Scalar> approach{{}, o.approach_speed, pi, false};
    approach.nodes.push_back({air_in, Phase::approach, pc.line, pc.idx.front(), -o.standoff});
    approach.nodes.push_back({first.base_T_flange, Phase::approach, pc.line, pc.idx.front(),
                              detail::press_of(first.base_T_flange, first.point, d)});
    phases.push_back(std::move(approach));
    PhaseKeys<Scalar> scrub{{}, o.scrub_speed, pi, false};
    for (std::size_t k : pc.idx) {
      const auto& s = smp[k];
      scrub.nodes.push_back({s.base_T_flange, Phase::scrub, pc.line, k,
                             detail::press_of(s.base_T_flange, s.point, d)});
    }
    if (scrub.nodes.size() >= 2) phases.push_back(std::move(scrub));
    PhaseKeys<Scalar> retreat{{}, o.approach_speed, pi, false};
    retreat.nodes.push_back({last.base_T_flange, Phase::retreat, pc.line, pc.idx.back(),
                             detail::press_of(last.base_T_flange, last.point, d)});
    retreat.nodes.push_back({air_out, Phase::retreat, pc.line, pc.idx.back(), -o.standoff});
    phases.push_back(std::move(retreat));
  }
}

// A pass over every key pose from a start: the largest single-joint step, or the first node
// without an IK solution, and how many key poses were solved.
template <typename Scalar>
struct KeyPass {
  Scalar max_step = 0;
  const PathNode<Scalar>* failed = nullptr;
  std::size_t reached = 0;  ///< key poses solved
};

// The key-pose pass from `start` (nullopt: the solver's own choice at the first pose).
template <typename Scalar, typename Ik>
KeyPass<Scalar> key_pass(TimingState<Scalar>& st, Ik& ik,
                         const std::optional<typename TimingState<Scalar>::Vec>& start) {
  using Vec = Eigen::VectorX<Scalar>;
  KeyPass<Scalar> r;
  std::optional<Vec> q_prev = start;
  bool first = true;
  for (const auto& ph : st.phases) {
    for (const auto& n : ph.nodes) {
      auto q = (first && start) ? std::optional<Vec>(*start)
                                : ik(n.base_T_flange, q_prev ? &*q_prev : nullptr);
      first = false;
      ++st.out.ik_calls;
      if (!q) {
        r.failed = &n;
        return r;
      }
      if (q_prev) r.max_step = std::max(r.max_step, (*q - *q_prev).cwiseAbs().maxCoeff());
      q_prev = std::move(q);
      ++r.reached;
    }
  }
  return r;
}

// The start joints: of the solver's own choice (nullopt) and `starts`, the one whose key-pose
// pass solves every key pose with the smallest largest step (or, if none does, solves the most);
// ties keep the earlier. @throws scrubplan::Error on a start of the wrong size.
template <typename Scalar, typename Ik>
std::optional<Eigen::VectorX<Scalar>> choose_start(
    TimingState<Scalar>& st, Ik& ik, const std::vector<Eigen::VectorX<Scalar>>& starts) {
  std::optional<Eigen::VectorX<Scalar>> chosen;
  KeyPass<Scalar> best = key_pass(st, ik, std::nullopt);
  for (const auto& cand : starts) {
    require(cand.size() == st.limits.dof(), "time_parameterize: a start has ", cand.size(),
            " joints, the arm ", st.limits.dof());
    const KeyPass<Scalar> r = key_pass(st, ik, cand);
    const bool better = best.failed ? (!r.failed || r.reached > best.reached)
                                    : (!r.failed && r.max_step < best.max_step);
    if (better) {
      best = r;
      chosen = cand;
    }
  }
  return chosen;
}

}  // namespace detail
}  // namespace scrubplan
