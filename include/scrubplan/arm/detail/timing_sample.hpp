// scrubplan/arm/detail/timing_sample.hpp — time_parameterize's setpoints: time along the fine
// nodes (the constant-acceleration integral over each node interval), setpoints at t = k·T (and
// at the end) on each phase's pose curve, solved by IK from the previous setpoint's joints; where
// their finite-difference acceleration exceeds the margin, the caps around the node are lowered
// and the profile redone.
//
// Part of arm/timing.hpp, which includes it after its public types: not a header of its own.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <vector>

#include "scrubplan/arm/detail/timing_speed.hpp"
#include "scrubplan/arm/detail/timing_state.hpp"

namespace scrubplan {
namespace detail {

// Accelerations are taken by central differences over this many setpoints (accel_window / T,
// at least 1).
template <typename Scalar>
std::size_t accel_stride(const TimingOptions<Scalar>& o) {
  return std::max<std::size_t>(1, std::size_t(std::lround(double(o.accel_window / o.period))));
}

// Joint acceleration at setpoint k − stride by central differences over `stride` setpoints
// (k ≥ 2·stride); empty where the times do not increase.
template <typename Scalar>
Eigen::VectorX<Scalar> accel_at(const std::vector<Setpoint<Scalar>>& sp, std::size_t k,
                                std::size_t stride) {
  using Vec = Eigen::VectorX<Scalar>;
  const std::size_t b = k - stride, a = k - 2 * stride;
  const Scalar dt1 = sp[b].t - sp[a].t, dt2 = sp[k].t - sp[b].t;
  if (!(dt1 > 0 && dt2 > 0)) return Vec();
  return Vec(Scalar(2) * ((sp[k].q - sp[b].q) / dt2 - (sp[b].q - sp[a].q) / dt1) / (dt1 + dt2));
}

// A fine node (phase, node) and the time the profile reaches it.
template <typename Scalar>
struct TimedNode {
  std::size_t phase, node;
  Scalar t;
};

// The time of every fine node, in order over the phases; returns the motion's duration.
template <typename Scalar>
Scalar clock_of(const TimingState<Scalar>& st, std::vector<TimedNode<Scalar>>& clock) {
  const auto& fine = st.fine;
  Scalar t = 0;
  for (std::size_t p = 0; p < fine.size(); ++p) {
    for (std::size_t k = 0; k < fine[p].size(); ++k) {
      if (k > 0) {
        const Scalar ds = fine[p][k].sigma - fine[p][k - 1].sigma;
        const Scalar vs = fine[p][k].v + fine[p][k - 1].v;
        if (ds > 0) t += vs > 0 ? Scalar(2) * ds / vs : Scalar(0);
      }
      clock.push_back({p, k, t});
    }
  }
  return t;
}

// Fails the motion as too_long (duration t > max_duration) at the node interval that takes
// longest: where the motion crawls.
template <typename Scalar>
void fail_too_long(TimingState<Scalar>& st, Scalar t) {
  const auto& fine = st.fine;
  std::size_t sp = 0, sk = 0;
  Scalar longest = -1, speed = 0;
  for (std::size_t p = 0; p < fine.size(); ++p) {
    for (std::size_t k = 1; k < fine[p].size(); ++k) {
      const Scalar ds = fine[p][k].sigma - fine[p][k - 1].sigma;
      const Scalar vs = fine[p][k].v + fine[p][k - 1].v;
      const Scalar dt = ds > 0 && vs > 0 ? Scalar(2) * ds / vs : Scalar(0);
      if (dt > longest || longest < 0) {
        longest = dt;
        speed = vs / Scalar(2);
        sp = p;
        sk = k;
      }
    }
  }
  char what[200];
  std::snprintf(what, sizeof what,
                "the motion would take %.4g s (more than max_duration, %.4g s: %.3g setpoints "
                "at the period); the joint speed limits hold the tool to %.3g m/s here",
                double(t), double(st.o.max_duration), double(t / st.o.period), double(speed));
  st.fail(TimingStatus::too_long, *fine[sp][sk].key, what);
}

// st.out.setpoints at t = k·T over the motion of duration t (and at its end), by `clock`;
// origin[s]: setpoint s's clock entry (the node interval it is in). Each setpoint's σ follows
// the constant-acceleration profile over its node interval; its pose is the phase's pose curve
// there (its parameter detail::hermite_u) solved by IK from the previous setpoint's joints, or on
// a joint-space travel the joints on the straight line and their forward kinematics. false
// (st.out failed) at a setpoint without an IK solution.
template <typename Scalar, typename Ik, typename Fk>
bool setpoints_at_period(TimingState<Scalar>& st, Ik& ik, const Fk& fk,
                         const std::vector<TimedNode<Scalar>>& clock,
                         std::vector<std::size_t>& origin, Scalar t) {
  using Vec = Eigen::VectorX<Scalar>;
  const auto& o = st.o;
  const auto& fine = st.fine;
  const std::optional<Vec>& start = st.start;
  auto& out = st.out;
  (void)fk;
  std::optional<Vec> prev;
  std::size_t c = 0;
  const std::size_t steps = static_cast<std::size_t>(std::floor(t / o.period));
  for (std::size_t s = 0; s <= steps + 1; ++s) {
    Scalar ts = s <= steps ? Scalar(s) * o.period : t;
    if (s == steps + 1 && (t - Scalar(steps) * o.period) <= Scalar(1e-9)) break;
    while (c + 1 < clock.size() && clock[c + 1].t <= ts) ++c;
    const std::size_t c1 = std::min(c + 1, clock.size() - 1);
    const auto& A = fine[clock[c].phase][clock[c].node];
    const auto& B = fine[clock[c1].phase][clock[c1].node];
    Setpoint<Scalar> sp;
    sp.t = ts;
    Scalar w = 0;
    if (c1 != c && clock[c1].phase == clock[c].phase) {
      const Scalar ds = B.sigma - A.sigma, dt = clock[c1].t - clock[c].t;
      if (ds > 0 && dt > 0) {
        // Constant acceleration over the node interval: σ(τ) = v_A τ + ½ a τ².
        const Scalar tau = std::clamp(ts - clock[c].t, Scalar(0), dt);
        const Scalar a = (B.v * B.v - A.v * A.v) / (Scalar(2) * ds);
        w = std::clamp((A.v * tau + Scalar(0.5) * a * tau * tau) / ds, Scalar(0), Scalar(1));
      }
    }
    sp.sigma = A.sigma + w * (B.sigma - A.sigma);
    sp.press = (1 - w) * A.press + w * B.press;
    sp.phase = A.key->phase;
    sp.line = A.key->line;
    sp.index = A.key->index;
    if (st.phases[clock[c].phase].joint) {
      // Joint space: the joints on the straight line, the pose theirs.
      if constexpr (has_forward<Fk>) {
        sp.q = w > 0 ? Vec(A.q + w * (B.q - A.q)) : A.q;
        sp.base_T_flange = fk(sp.q);
        prev = sp.q;
      }
    } else {
      sp.base_T_flange = w > 0 ? st.curves[clock[c].phase](detail::hermite_u(A, B, w)) : A.pose;
      auto q = (!prev && start)
                   ? std::optional<Vec>(*start)
                   : ik(sp.base_T_flange, prev ? &*prev : (A.q.size() ? &A.q : nullptr));
      ++out.ik_calls;
      if (!q) {
        st.fail(TimingStatus::unreachable, *A.key, "unreachable setpoint");
        return false;
      }
      sp.q = *q;
      prev = std::move(q);
    }
    out.setpoints.push_back(std::move(sp));
    origin.push_back(c);
  }
  return true;
}

// Acceleration check of st.out.setpoints against the margin: where a setpoint's exceeds it,
// the caps of the fine nodes around it are lowered (each node once, by the strongest factor any
// violation near it asks for: applied once per violating setpoint, the factors would compound
// wherever several setpoints share a node — at short periods every node — and crawl the
// motion). True when any was exceeded (none is looked for from round 12 on).
template <typename Scalar>
bool lower_caps(TimingState<Scalar>& st, const std::vector<TimedNode<Scalar>>& clock,
                const std::vector<std::size_t>& origin, int round, std::size_t stride) {
  using Vec = Eigen::VectorX<Scalar>;
  bool over = false;
  const auto& sps = st.out.setpoints;
  const std::size_t phases = st.phases.size();
  std::vector<std::vector<Scalar>> node_scale(phases);
  for (std::size_t p = 0; p < phases; ++p) node_scale[p].assign(st.caps[p].size(), Scalar(1));
  for (std::size_t k = 2 * stride; k < sps.size() && round < 12; ++k) {
    const Vec a = accel_at(sps, k, stride);
    if (!a.size()) continue;
    const Scalar ratio = (a.cwiseAbs().array() / st.qdd.array()).maxCoeff();
    if (!(ratio > 1)) continue;
    over = true;
    // √ratio with 3 % to spare: the excess left on the C2 curve is a few per cent between
    // fine nodes, and every extra per cent taken here costs motion time where it is found,
    // which at short periods (more setpoints between the nodes) is more often (0.9 before).
    const Scalar scale = Scalar(0.97) / std::sqrt(ratio);
    for (std::size_t j = k - 2 * stride; j <= k; ++j) {
      const TimedNode<Scalar>& at = clock[origin[j]];
      auto& ns = node_scale[at.phase];
      const std::size_t lo = at.node >= 4 ? at.node - 4 : 0;
      const std::size_t hi = std::min(ns.size(), at.node + 6);
      for (std::size_t m = lo; m < hi; ++m) ns[m] = std::min(ns[m], scale);
    }
  }
  for (std::size_t p = 0; p < phases && over; ++p) {
    for (std::size_t m = 0; m < st.caps[p].size(); ++m) {
      const Scalar sc = node_scale[p][m];
      if (!(sc < 1)) continue;
      st.caps[p][m] = std::min(st.caps[p][m], std::max(st.fine[p][m].v, st.o.resolution) * sc);
      st.accs[p][m] *= sc * sc;
    }
  }
  return over;
}

// The setpoints (st.out.setpoints, duration), from the profiled fine nodes. The caps bound q″
// at the fine nodes and σ̈ by halves of the margin; between nodes the curve's q″ and the sum of
// the two halves can exceed it by a few per cent. Where the setpoints' finite-difference
// acceleration exceeds the margin, the caps around the node are lowered by √(ratio) and the
// profile redone (a few rounds; on the C2 curve at most a couple at any period, and the motion
// time no longer depends on the period: default scene, 4 lines, 27.3 s at 2, 5, 10 and 20 ms).
// false (st.out failed): too long, or a setpoint without an IK solution.
template <typename Scalar, typename Ik, typename Fk>
bool sample_setpoints(TimingState<Scalar>& st, Ik& ik, const Fk& fk) {
  const std::size_t stride = accel_stride(st.o);
  for (int round = 0;; ++round) {
    st.out.setpoints.clear();
    std::vector<TimedNode<Scalar>> clock;
    std::vector<std::size_t> origin;  // per setpoint: its clock entry
    const Scalar t = clock_of(st, clock);
    st.out.duration = t;
    if (!(t <= st.o.max_duration)) {
      fail_too_long(st, t);
      return false;
    }
    if (!setpoints_at_period(st, ik, fk, clock, origin, t)) return false;
    if (!lower_caps(st, clock, origin, round, stride)) return true;
    speed_profiles(st);
  }
}

}  // namespace detail
}  // namespace scrubplan
