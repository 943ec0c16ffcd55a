// scrubplan/arm/detail/timing_speed.hpp — time_parameterize's speed along the fine path: the caps
// on σ̇ and |σ̈| at every fine node (the phase speed, the joint speed and acceleration limits ×
// speed_margin), and the forward and backward passes from rest to rest in each phase.
//
// Part of arm/timing.hpp, which includes it after its public types: not a header of its own.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "scrubplan/arm/detail/timing_state.hpp"

namespace scrubplan {
namespace detail {

// st.caps[p], st.accs[p] for every phase p from its fine nodes (st.fine[p], solved): with
// q′ = dq/dσ and q″ by finite differences at node k,
//   σ̇ ≤ the phase speed over the TCP (tool origin) speed, and over rotation_radius × the
//       rotation rate;
//   σ̇ ≤ m·q̇max_j / |q′_j| and σ̇² ≤ m·q̈max_j / (2|q″_j|) (the path-curvature half of q̈);
//   |σ̈| ≤ min(tcp_accel, m·q̈max_j / (2|q′_j|)) (the other half).
template <typename Scalar>
void speed_caps(TimingState<Scalar>& st) {
  using Vec = Eigen::VectorX<Scalar>;
  const auto& o = st.o;
  const auto& f_T_t = st.f_T_t;
  const Vec& qd = st.qd;
  const Vec& qdd = st.qdd;
  st.caps.assign(st.phases.size(), {});
  st.accs.assign(st.phases.size(), {});
  for (std::size_t p = 0; p < st.phases.size(); ++p) {
    const auto& f = st.fine[p];
    const std::size_t n = f.size();
    std::vector<Scalar> cap(n, st.phases[p].speed), acc(n, o.tcp_accel);
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t a = k > 0 ? k - 1 : k, b = k + 1 < n ? k + 1 : k;
      const Scalar ds = f[b].sigma - f[a].sigma;
      if (!(ds > 0)) continue;
      // The phase speed bounds the TCP (tool-origin) speed, and the rotation rate by
      // speed / rotation_radius: σ̇ ≤ v·Δσ/Δp and σ̇ ≤ (v/ρ)·Δσ/Δθ.
      const Scalar dp =
          ((f[b].pose * f_T_t).translation() - (f[a].pose * f_T_t).translation()).norm();
      const Scalar dth = Eigen::Quaternion<Scalar>(f[a].pose.linear())
                             .angularDistance(Eigen::Quaternion<Scalar>(f[b].pose.linear()));
      const Scalar v = st.phases[p].speed;
      cap[k] = std::numeric_limits<Scalar>::infinity();
      if (dp > 0) cap[k] = std::min(cap[k], v * ds / dp);
      if (dth > 0 && o.rotation_radius > 0)
        cap[k] = std::min(cap[k], v / o.rotation_radius * ds / dth);
      if (!std::isfinite(cap[k])) cap[k] = v;
      const Vec q1 = (f[b].q - f[a].q) / ds;
      Vec q2 = Vec::Zero(q1.size());
      if (k > 0 && k + 1 < n) {
        const Scalar h1 = f[k].sigma - f[k - 1].sigma, h2 = f[k + 1].sigma - f[k].sigma;
        if (h1 > 0 && h2 > 0) {
          q2 = Scalar(2) * ((f[k + 1].q - f[k].q) / h2 - (f[k].q - f[k - 1].q) / h1) / (h1 + h2);
        }
      }
      for (Eigen::Index j = 0; j < q1.size(); ++j) {
        const Scalar a1 = std::abs(q1[j]), a2 = std::abs(q2[j]);
        if (a1 > 0) {
          cap[k] = std::min(cap[k], qd[j] / a1);
          acc[k] = std::min(acc[k], qdd[j] / (Scalar(2) * a1));
        }
        if (a2 > 0) cap[k] = std::min(cap[k], std::sqrt(qdd[j] / (Scalar(2) * a2)));
      }
    }
    st.caps[p] = std::move(cap);
    st.accs[p] = std::move(acc);
  }
}

// The speed profile of phase p, st.fine[p][k].v: at rest at both ends, within st.caps[p] and,
// by a forward and a backward pass on σ̇², within st.accs[p].
template <typename Scalar>
void speed_profile(TimingState<Scalar>& st, std::size_t p) {
  auto& f = st.fine[p];
  const auto& cap = st.caps[p];
  const auto& acc = st.accs[p];
  const std::size_t n = f.size();
  for (std::size_t k = 0; k < n; ++k) f[k].v = cap[k];
  f.front().v = 0;
  f.back().v = 0;
  for (std::size_t k = 1; k < n; ++k) {
    const Scalar ds = f[k].sigma - f[k - 1].sigma;
    f[k].v = std::min(
        f[k].v, std::sqrt(f[k - 1].v * f[k - 1].v + Scalar(2) * std::min(acc[k], acc[k - 1]) * ds));
  }
  for (std::size_t k = n - 1; k-- > 0;) {
    const Scalar ds = f[k + 1].sigma - f[k].sigma;
    f[k].v = std::min(
        f[k].v, std::sqrt(f[k + 1].v * f[k + 1].v + Scalar(2) * std::min(acc[k], acc[k + 1]) * ds));
  }
}

// speed_profile() of every phase.
template <typename Scalar>
void speed_profiles(TimingState<Scalar>& st) {
  for (std::size_t p = 0; p < st.phases.size(); ++p) speed_profile(st, p);
}

}  // namespace detail
}  // namespace scrubplan
