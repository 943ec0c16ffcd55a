// scrubplan/arm/detail/timing_checks.hpp — time_parameterize's checks on the setpoints: joint
// speed and acceleration against the limits (reported as ratios), scrub time and how much of it
// is slowed, the press depth in contact, and the clearance from the observed scene.
//
// Part of arm/timing.hpp, which includes it after its public types: not a header of its own.
#pragma once

#include <algorithm>
#include <array>
#include <string>
#include <vector>

#include "scrubplan/arm/detail/timing_sample.hpp"
#include "scrubplan/arm/detail/timing_state.hpp"

namespace scrubplan {
namespace detail {

// Fills st.out's figures from its setpoints: max_speed_ratio and max_accel_ratio (finite
// differences; accelerations over accel_window), scrub_time and slowed_fraction, the press range
// in contact and, with a scene, the least clearance of the setpoints out of and in contact.
// false (st.out failed, the figures up to there kept) at the first setpoint too near the scene
// (obstructed, beyond twice the resolution) or with a press outside [0, brush range] in contact
// (above it anywhere).
template <typename Scalar>
bool check_setpoints(TimingState<Scalar>& st) {
  using Vec = Eigen::VectorX<Scalar>;
  using Node = PathNode<Scalar>;
  const auto& o = st.o;
  const auto& limits = st.limits;
  const auto& f_T_t = st.f_T_t;
  const Scalar brush = ToolGeometry<Scalar>::max_press_depth;
  const std::size_t stride = accel_stride(o);
  auto& out = st.out;
  const auto& sps = out.setpoints;
  // Per setpoint: the (line, index) of the next contact (a travel's far end).
  std::vector<std::array<std::size_t, 2>> next_contact(st.scene.on ? sps.size() : 0);
  for (std::size_t k = next_contact.size(), line = 0, index = 0; k-- > 0;) {
    if (sps[k].phase != Phase::travel) line = sps[k].line, index = sps[k].index;
    next_contact[k] = {line, index};
  }
  out.scrub_time = 0;
  Scalar slowed = 0;
  bool have_press = false;
  for (std::size_t k = 0; k < sps.size(); ++k) {
    if (k > 0) {
      const Scalar dt = sps[k].t - sps[k - 1].t;
      if (dt > 0) {
        const Vec v = (sps[k].q - sps[k - 1].q) / dt;
        out.max_speed_ratio = std::max(
            out.max_speed_ratio, (v.cwiseAbs().array() / limits.max_speed.array()).maxCoeff());
        if (sps[k].phase == Phase::scrub && sps[k - 1].phase == Phase::scrub) {
          out.scrub_time += dt;
          const Scalar speed = ((sps[k].base_T_flange * f_T_t).translation() -
                                (sps[k - 1].base_T_flange * f_T_t).translation())
                                   .norm() /
                               dt;
          if (speed < Scalar(0.99) * o.scrub_speed) slowed += dt;
        }
      }
    }
    if (k >= 2 * stride) {
      const Vec a = accel_at(sps, k, stride);
      if (a.size()) {
        out.max_accel_ratio = std::max(
            out.max_accel_ratio, (a.cwiseAbs().array() / limits.max_accel.array()).maxCoeff());
      }
    }
    if (sps[k].phase == Phase::scrub) {
      out.min_press = have_press ? std::min(out.min_press, sps[k].press) : sps[k].press;
      out.max_press = have_press ? std::max(out.max_press, sps[k].press) : sps[k].press;
      have_press = true;
    }
    if (st.scene.on) {
      const Setpoint<Scalar>& sp = sps[k];
      const auto c = st.scene.at(sp.base_T_flange, &sp.q, sp.phase, sp.line, sp.index,
                                 next_contact[k][0], next_contact[k][1]);
      const bool contact = sp.phase == Phase::scrub;
      Scalar& least = contact ? out.min_contact_scene_clearance : out.min_scene_clearance;
      if (c.distance < least) {
        least = c.distance;
        (contact ? out.min_contact_scene_body : out.min_scene_body) = c.body;
      }
      if (st.scene.short_of(c, sp.phase, Scalar(2) * o.resolution)) {
        Node n{sp.base_T_flange, sp.phase, sp.line, sp.index, sp.press};
        st.fail(TimingStatus::obstructed, n, "a setpoint: " + st.scene.obstruction(c, sp.phase));
        return false;
      }
    }
    if (sps[k].press > brush + Scalar(1e-9) ||
        (sps[k].phase == Phase::scrub && sps[k].press < -Scalar(1e-9))) {
      Node n{sps[k].base_T_flange, sps[k].phase, sps[k].line, sps[k].index, sps[k].press};
      st.fail(TimingStatus::press_out_of_range, n,
              "press depth " + std::to_string(double(sps[k].press) * 1e3) + " mm outside [0, " +
                  std::to_string(double(brush) * 1e3) + "] mm");
      return false;
    }
  }
  out.slowed_fraction = out.scrub_time > 0 ? slowed / out.scrub_time : Scalar(0);
  return true;
}

}  // namespace detail
}  // namespace scrubplan
