// scrubplan/arm/detail/timing_scene.hpp — time_parameterize's clearance from the observed scene,
// by phase (TimingOptions::clearance, arm/clearance.hpp).
//
// Part of arm/timing.hpp, which includes it after its public types: not a header of its own.
#pragma once

#include <cstdio>
#include <optional>
#include <string>
#include <vector>

namespace scrubplan {
namespace detail {

// What a pose keeps from the observed scene, what its phase needs, and why it falls short.
// Out of contact (travel, and approach and retreat but for their target surface) the bodies keep
// o.clearance.clearance from every observed point; in contact (scrub) they only stay out of the
// cloud outside the target surface. `on` is false without a scene (or with the check off): then
// nothing here is called.
template <typename Scalar>
struct SceneCheck {
  using Vec = Eigen::VectorX<Scalar>;

  const std::vector<PathFrames<Scalar>>& lines;
  const TimingOptions<Scalar>& o;
  const SceneClearance<Scalar>& scene;
  const bool on;

  // @throws scrubplan::Error on invalid clearance options (only when `on`).
  SceneCheck(const std::vector<PathFrames<Scalar>>& frames, const TimingOptions<Scalar>& options,
             const SceneClearance<Scalar>& observed)
      : lines(frames),
        o(options),
        scene(observed),
        on(options.clearance.enabled && observed.active()) {
    if (on) o.clearance.check();
  }

  // The least clearance of the bodies at `pose` (joints `q`, or none: the forearm left out). A
  // contact phase's target is its own contact point (line, index), left out (the brush is meant
  // to touch it); a travel's targets are its two ends' contact points (line, index and line2,
  // index2): their target surfaces must not be entered, every other point keeps the clearance.
  // Distances are only resolved up to 5 mm beyond what the phase needs (the query's cost grows
  // with its reach).
  BodyClearance<Scalar> at(const Pose3<Scalar>& pose, const Vec* q, Phase ph, std::size_t line,
                           std::size_t index, std::size_t line2 = 0, std::size_t index2 = 0) const {
    const Scalar scene_cap_margin = Scalar(0.005);
    std::optional<Forearm<Scalar>> arm;
    if (q && q->size() && scene.forearm) arm = scene.forearm(*q);
    const Eigen::Vector3<Scalar>* second =
        ph == Phase::travel ? &lines[line2].samples[index2].point : nullptr;
    const Scalar cap = (ph == Phase::scrub ? Scalar(0) : o.clearance.clearance) + scene_cap_margin;
    return body_clearance(*scene.map, pose, o.tool.tool_length, o.clearance, cap,
                          arm ? &*arm : nullptr, &lines[line].samples[index].point, second,
                          ph == Phase::travel);
  }

  // The clearance phase `ph` needs (m).
  Scalar need(Phase ph) const { return ph == Phase::scrub ? Scalar(0) : o.clearance.clearance; }

  // True when `c` is short of what `ph` needs by more than `tol` (a travel: or enters a target).
  bool short_of(const BodyClearance<Scalar>& c, Phase ph, Scalar tol = 0) const {
    return c.distance < need(ph) - tol || (ph == Phase::travel && c.target < -tol);
  }

  // Why `c` is short (a message).
  std::string obstruction(const BodyClearance<Scalar>& c, Phase ph) const {
    char why[160];
    if (c.distance < need(ph)) {
      std::snprintf(why, sizeof why,
                    "the %s would come within %.1f mm of the observed scene (at least %.1f mm "
                    "needed)",
                    to_string(c.body), double(c.distance) * 1e3, double(need(ph)) * 1e3);
    } else {
      std::snprintf(why, sizeof why, "the %s would enter the target surface by %.1f mm",
                    to_string(c.target_body), double(-c.target) * 1e3);
    }
    return std::string(why);
  }
};

}  // namespace detail
}  // namespace scrubplan
