// scrubplan/arm/timing.hpp — from planned scan lines to joint setpoints at the controller period.
//
// The whole back becomes one motion, a chain of phases (serpentine order is the scan lines'):
//   approach  from the standoff above line i's first sample, along the tool axis K, to contact
//             (the brush pressed by the planned δ);
//   scrub     along the line's samples at the scrub speed (the TCP, i.e. the tool-frame origin);
//   retreat   back along K to the standoff (the brush tip `standoff` above the skin);
//   travel    from that standoff pose to the standoff above line i+1's first sample: positions
//             interpolated, orientation slerped, lifted along the mean outward normal wherever the
//             straight hop would bring the brush tip closer to the body than the standoff.
// The motion starts at the first approach's standoff and ends at the last retreat's.
//
// Time parameterization (a conservative TOPP on a fine path): every phase becomes one C2 pose
// curve through its key poses (a cubic B-spline through the tool-frame origins and
// quaternions; see detail::PoseCurve for why not chords), resampled at `resolution` along σ, the
// arc length of the tool-frame origin plus rotation_radius × the rotation angle (so that a pure
// re-orientation has a length; the phase speed bounds the TCP speed and the rotation rate
// speed/rotation_radius), and solved by IK node by node (branch continuity from the previous
// node). With q′ = dq/dσ and q″ by finite differences, the
// path speed σ̇ is capped by
//   the phase speed (scrub, approach, travel),
//   every joint speed:        |q′_j| σ̇ ≤ m·q̇max_j,
//   every joint acceleration: |q″_j| σ̇² ≤ m·q̈max_j / 2 (the path-curvature half of q̈),
// and its rate by |σ̈| ≤ min(a_tcp, min_j m·q̈max_j / (2|q′_j|)) (the other half), in a forward
// and a backward pass from rest to rest in each phase (every phase starts and ends at rest: the
// corners between approach, scrub and retreat are 90° turns). m = speed_margin. Time follows by
// the constant-acceleration integral over each node interval; setpoints are taken at t = k·T
// over the whole motion (and at its end), each on the phase's pose curve (its parameter a cubic
// Hermite in σ between the fine nodes, detail::hermite_u) and solved by IK from the previous
// setpoint's joints. The result is checked afterwards by finite differences of the setpoints (max
// joint speed against the limits from consecutive setpoints, acceleration over `accel_window`, by
// default consecutive too, reported as ratios) and the press depth at every setpoint (brush tip
// beyond the skin along K) against [0, brush range] while in contact.
//
// The IK is the caller's: any callable
//   std::optional<Eigen::VectorX<Scalar>> (const Pose3<Scalar>& base_T_flange,
//                                          const Eigen::VectorX<Scalar>* previous)
// that returns joints within the limits (nullptr previous: the first pose, no reference), e.g.
// rm65::inverse + rm65::select_branch.
//
// Pieces. Where the IK cannot follow consecutive posed samples of a line — a fine node with no
// solution (SkipReason::unreachable), or a step > max_node_step on the branch being followed
// (SkipReason::branch_flip) — the line is cut: the piece before ends with its retreat from the
// last sample solved, the next starts at the first sample after it whose contact and standoff
// poses are reachable, and a travel joins them in the air. Where the branch carries over, the
// travel is the lifted Cartesian hop above; where it does not (a flip, or a hop the IK cannot
// follow), it is a straight line in joint space from the retreat's joints to the first of a few
// candidate branches (the branch nearest at the next contact pose taken back to its standoff,
// the solver's own choice, the nearest at the standoff) from which the approach and the piece's
// first samples follow — within the joint limits by convexity, its poses the forward
// kinematics' (the optional `fk(q) → base_T_flange` argument; without it a flip is
// `discontinuous` and a hop the IK cannot follow `unreachable`, as before), timed like every
// phase (rest to rest, the travel speed bounding the TCP, the joint speed and acceleration
// limits). A failing approach skips its sample; a failing retreat drops the piece's last sample;
// a piece between cuts below min_piece_samples / min_piece_length is skipped (too_short). Each
// cut rebuilds the phases and re-times from the start (the hops memoized), so k cuts cost about
// k + 1 fine passes; a motion without cuts is timed exactly as before. What is left out is in
// JointTrajectory::skipped by line and sample range ([first, end), merged per reason); the
// motion is `unreachable` only when no piece is left, naming the first failure. Nothing is
// half-returned.
//
// Units: m, rad, s. Violated preconditions (a non-positive period or speed, mismatched limit
// sizes) throw scrubplan::Error.
//
// Code: time_parameterize() runs its stages in order — pieces, phases (key poses and hops) and
// the start, fine nodes and IK (cutting the pieces), speed caps and passes, setpoints at the
// period, checks — each in a header of arm/detail/ (timing_state.hpp lists them and holds what
// they share).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "scrubplan/arm/clearance.hpp"
#include "scrubplan/curve/interpolation.hpp"
#include "scrubplan/error.hpp"
#include "scrubplan/frames/pose.hpp"
#include "scrubplan/frames/tool_frame.hpp"

namespace scrubplan {

/// What a setpoint is doing.
enum class Phase : std::uint8_t { scrub, approach, retreat, travel };

inline const char* to_string(Phase p) {
  switch (p) {
    case Phase::scrub:
      return "scrub";
    case Phase::approach:
      return "approach";
    case Phase::retreat:
      return "retreat";
    case Phase::travel:
      return "travel";
  }
  return "unknown";
}

/// Joint-space limits of an arm (rad, rad/s, rad/s²), one entry per joint.
template <typename Scalar>
struct ArmLimits {
  Eigen::VectorX<Scalar> lower, upper, max_speed, max_accel;
  Eigen::Index dof() const { return lower.size(); }
  void check() const {
    const Eigen::Index n = lower.size();
    detail::require(n > 0 && upper.size() == n && max_speed.size() == n && max_accel.size() == n,
                    "ArmLimits: lower, upper, max_speed, max_accel must have the same size > 0, "
                    "got ",
                    n, ", ", upper.size(), ", ", max_speed.size(), ", ", max_accel.size());
    detail::require(lower.allFinite() && upper.allFinite() && (lower.array() < upper.array()).all(),
                    "ArmLimits: need finite lower < upper");
    detail::require((max_speed.array() > Scalar(0)).all() && (max_accel.array() > Scalar(0)).all(),
                    "ArmLimits: speeds and accelerations must be > 0");
  }
};

/// Options of time_parameterize().
template <typename Scalar>
struct TimingOptions {
  Scalar scrub_speed = Scalar(0.05);     ///< TCP speed along the skin (m/s)
  Scalar approach_speed = Scalar(0.02);  ///< along K, approach and retreat (m/s)
  Scalar travel_speed = Scalar(0.10);    ///< between lines (m/s)
  Scalar tcp_accel = Scalar(0.5);        ///< max |σ̈| (m/s²)
  Scalar period = Scalar(0.01);          ///< controller period T (s)
  Scalar standoff = Scalar(0.03);        ///< brush tip above the skin while travelling (m)
  Scalar rotation_radius = Scalar(0.1);  ///< m of path per rad of rotation (σ)
  Scalar resolution = Scalar(0.0005);    ///< fine-path spacing in σ (m)
  Scalar speed_margin = Scalar(0.9);     ///< fraction of the joint limits used, in (0, 1]
  /// Largest single-joint change between fine-path nodes before the IK is declared
  /// discontinuous (a branch flip) (rad).
  Scalar max_node_step = Scalar(0.2);
  /// Joint accelerations are measured (and bounded) by central differences of setpoints this far
  /// apart in time (s; 0 or anything below a period: consecutive setpoints, the default and the
  /// strictest). The path is C2 (no corners at the key poses), so the consecutive check reads the
  /// motion's own acceleration at any period; a longer window only averages it.
  Scalar accel_window = Scalar(0);
  /// The tool: its length d gives the press depth of every setpoint.
  ToolGeometry<Scalar> tool{};
  /// A piece of a line cut where the arm cannot follow it (see "Pieces" in the file comment) is
  /// scrubbed only with at least this many posed samples and this length along its samples (m);
  /// a shorter one is skipped (SkipReason::too_short): approach and retreat cost seconds for a
  /// few millimetres of skin. A line that is not cut is never dropped by these.
  std::size_t min_piece_samples = 2;
  Scalar min_piece_length = Scalar(0.01);
  /// A joint-space travel (a branch change between pieces) is a straight line in joint space,
  /// so its tool path is not planned: it is taken only if the brush tip stays at least this
  /// fraction of `standoff` above the skin along the whole move (the forward kinematics at every
  /// fine node, against the nearest contact sample's normal); otherwise the next piece's first
  /// sample is skipped (SkipReason::unreachable) and the travel tried to the one after.
  Scalar joint_travel_clearance = Scalar(0.5);
  /// A motion that would take longer than this (s) fails (TimingStatus::too_long, at its slowest
  /// node) instead of allocating its setpoints: where the joint speed limits hold the tool almost
  /// still (near a singularity) the duration, and the setpoint count, have no bound. An hour by
  /// default: no scrubbing pass takes that long.
  Scalar max_duration = Scalar(3600);
  /// Clearance from the observed scene (time_parameterize's `scene`; arm/clearance.hpp): out of
  /// contact — travel, and approach and retreat but for the target surface (the points within
  /// touch_radius of the contact point) — the brush, tool body, wrist and forearm keep at least
  /// `clearance.clearance` (10 mm) from every observed point; in contact (scrub) none of them
  /// enters the cloud outside the target surface. Checked at every fine node (a node that does
  /// not cuts the piece there: SkipReason::obstructed) and at every setpoint (TimingStatus::
  /// obstructed below the bound by more than twice the resolution).
  ClearanceOptions<Scalar> clearance{};
};

/// One joint setpoint at the controller period.
template <typename Scalar>
struct Setpoint {
  Scalar t = 0;      ///< s from the start of the motion
  Scalar sigma = 0;  ///< path parameter σ from the start (m)
  Phase phase = Phase::scrub;
  std::size_t line = 0;   ///< scan line (the current or, while travelling, the previous one)
  std::size_t index = 0;  ///< the sample at or before this setpoint on that line
  Pose3<Scalar> base_T_flange = Pose3<Scalar>::Identity();
  Eigen::VectorX<Scalar> q;  ///< joints (rad)
  /// Brush tip beyond the undeformed skin along K (m): δ while scrubbing, negative in the air.
  Scalar press = 0;
};

enum class TimingStatus {
  ok,
  empty,          ///< no line with a pose
  unreachable,    ///< IK failed at (line, index)
  discontinuous,  ///< the IK jumped between neighbouring nodes (branch flip) near (line, index)
  press_out_of_range,  ///< a setpoint in contact outside [0, brush range]
  too_long,            ///< the motion would take longer than TimingOptions::max_duration
  obstructed,  ///< a setpoint brings the tool or forearm nearer the observed scene than allowed
};

inline const char* to_string(TimingStatus s) {
  switch (s) {
    case TimingStatus::ok:
      return "ok";
    case TimingStatus::empty:
      return "empty";
    case TimingStatus::unreachable:
      return "unreachable";
    case TimingStatus::discontinuous:
      return "discontinuous";
    case TimingStatus::press_out_of_range:
      return "press out of range";
    case TimingStatus::too_long:
      return "too long";
    case TimingStatus::obstructed:
      return "obstructed";
  }
  return "unknown";
}

/// Why samples of a line are not scrubbed.
enum class SkipReason : std::uint8_t {
  unreachable,  ///< no IK solution within the limits (contact, standoff, or on the way)
  branch_flip,  ///< following the IK branch would jump by more than max_node_step
  too_short,    ///< a piece between cuts shorter than min_piece_samples / min_piece_length
  obstructed,   ///< the tool or forearm would come nearer the observed scene than allowed
};

inline const char* to_string(SkipReason r) {
  switch (r) {
    case SkipReason::unreachable:
      return "unreachable";
    case SkipReason::branch_flip:
      return "branch flip";
    case SkipReason::too_short:
      return "piece too short";
    case SkipReason::obstructed:
      return "obstructed";
  }
  return "unknown";
}

/// Samples of a line the motion leaves out: [first, end) by sample index in the line's
/// PathFrames (posed ones counted in `posed`). Empty (first == end): the arm scrubs samples
/// first − 1 and first in two pieces (a branch flip, or an unreachable pose between them), the
/// stretch between them is left out.
struct SkippedRange {
  std::size_t line = 0;
  std::size_t first = 0, end = 0;
  std::size_t posed = 0;
  SkipReason reason = SkipReason::unreachable;
};

inline std::string to_string(const SkippedRange& r) {
  std::string s = "line " + std::to_string(r.line) + ", ";
  if (r.end <= r.first) {
    s += "between samples " + std::to_string(r.first == 0 ? 0 : r.first - 1) + " and " +
         std::to_string(r.first);
  } else if (r.end == r.first + 1) {
    s += "sample " + std::to_string(r.first);
  } else {
    s += "samples " + std::to_string(r.first) + "-" + std::to_string(r.end - 1) + " (" +
         std::to_string(r.posed) + " posed)";
  }
  return s + ": " + to_string(r.reason);
}

/// Totals of a list of skipped ranges.
struct SkipSummary {
  std::size_t ranges = 0, samples = 0;                          ///< posed samples left out
  std::size_t unreachable = 0, branch_flip = 0, too_short = 0;  ///< ranges per reason
  std::size_t obstructed = 0;
};

inline SkipSummary summarize(const std::vector<SkippedRange>& skipped) {
  SkipSummary s;
  for (const auto& r : skipped) {
    ++s.ranges;
    s.samples += r.posed;
    (r.reason == SkipReason::unreachable   ? s.unreachable
     : r.reason == SkipReason::branch_flip ? s.branch_flip
     : r.reason == SkipReason::obstructed  ? s.obstructed
                                           : s.too_short) += 1;
  }
  return s;
}

/// The setpoints and what they respect.
template <typename Scalar>
struct JointTrajectory {
  TimingStatus status = TimingStatus::ok;
  std::string message;
  std::size_t failed_line = 0, failed_index = 0;  ///< where, when status ≠ ok
  Phase failed_phase = Phase::scrub;
  std::vector<Setpoint<Scalar>> setpoints;  ///< at t = k·T (and the end); empty unless ok
  Scalar duration = 0;                      ///< s
  Scalar scrub_time = 0;                    ///< s spent scrubbing
  /// Max over setpoints and joints of |Δq|/(T·q̇max) and |Δ²q|/(T²·q̈max): ≤ 1 means within.
  Scalar max_speed_ratio = 0, max_accel_ratio = 0;
  /// Fraction of scrub time with the TCP below 99 % of the scrub speed (slowed for the joints, or
  /// accelerating at the ends of a line).
  Scalar slowed_fraction = 0;
  /// Min brush-tip clearance above the skin while travelling (m; the height over the nearest
  /// contact sample's tangent plane, a slight underestimate on a convex back), and the press
  /// range in contact (m).
  Scalar min_travel_clearance = std::numeric_limits<Scalar>::infinity();
  Scalar min_press = 0, max_press = 0;
  /// With a scene: the least clearance of any body from the observed points over the setpoints
  /// out of contact and in contact (outside the target surface), capped at what the phase needs
  /// + 5 mm
  /// (∞ without a scene), and the body where each is.
  Scalar min_scene_clearance = std::numeric_limits<Scalar>::infinity();
  Scalar min_contact_scene_clearance = std::numeric_limits<Scalar>::infinity();
  Body min_scene_body = Body::brush, min_contact_scene_body = Body::brush;
  std::size_t ik_calls = 0;
  /// The pieces scrubbed (one per line when the arm follows every line whole) and what was left
  /// out, by line and sample (see "Pieces" in the file comment); empty unless ok.
  std::size_t pieces = 0;
  std::vector<SkippedRange> skipped;
  bool ok() const { return status == TimingStatus::ok; }
};

namespace detail {

// No forward kinematics given: no joint-space travel (a branch change in the air).
struct NoForward {};
template <typename Fk>
constexpr bool has_forward = !std::is_same_v<std::decay_t<Fk>, NoForward>;

template <typename Scalar>
struct PathNode {
  Pose3<Scalar> base_T_flange;
  Phase phase;
  std::size_t line, index;
  Scalar press;
};

// σ-distance between two flange poses: tool-origin travel plus rotation_radius × angle.
template <typename Scalar>
Scalar sigma_distance(const Pose3<Scalar>& a, const Pose3<Scalar>& b, const Pose3<Scalar>& f_T_t,
                      Scalar rotation_radius) {
  const Eigen::Vector3<Scalar> pa = (a * f_T_t).translation(), pb = (b * f_T_t).translation();
  const Eigen::Quaternion<Scalar> qa(a.linear()), qb(b.linear());
  return (pb - pa).norm() + rotation_radius * qa.angularDistance(qb);
}

template <typename Scalar>
Pose3<Scalar> interpolate_pose(const Pose3<Scalar>& a, const Pose3<Scalar>& b, Scalar w) {
  const Eigen::Quaternion<Scalar> qa(a.linear()), qb(b.linear());
  Pose3<Scalar> out = Pose3<Scalar>::Identity();
  out.linear() = qa.slerp(w, qb).toRotationMatrix();
  out.translation() = (Scalar(1) - w) * a.translation() + w * b.translation();
  return out;
}

// A phase's flange poses as one C2 curve of a parameter u ∈ [0, 1] through its key poses.
//
// Why: joined by straight chords (position lerp, orientation slerp), the key poses are corners,
// 2 mm apart along a scan line. The joint velocity jumps at every corner; setpoints at the
// controller period T straddling one see a second difference of |Δq′|·σ̇/T, which grows without
// bound as T shrinks (a corner has no finite acceleration). Bounding it by lowering the speed
// cap made the motion time scale with 1/T below ~10 ms (93.7 s at 2 ms vs 34.9 s at 10 ms on
// the default scene, every violation a setpoint crossing a sample). On a C2 curve q(σ) is C2
// too (the IK of a smooth pose curve away from singularities), so the setpoints' second
// differences converge to the true q̈ = q′σ̈ + q″σ̇² for any T, which the caps bound (q″ from the
// fine nodes measures the real curvature now, not the corners' spikes).
//
// The curve: a cubic B-spline interpolating the tool frame's (origin, unit quaternion) ∈ R⁷ at
// the key poses (the library's global interpolation, averaged knots, the keys' cumulative σ
// distance as parameters), the quaternion normalized on evaluation, the flange pose from the
// tool frame. The tool origin (the contact point while scrubbing) is the splined point, so an
// orientation that bends between samples does not move the contact off the skin. It passes
// through every key pose exactly; two keys (approach, retreat) give degree 1, the straight line.
// Keys with no σ distance between them (a re-orientation with rotation_radius 0) or a singular
// system: the chords, as before.
template <typename Scalar>
struct PoseCurve {
  std::vector<Scalar> u;  ///< parameter of each key pose
  std::optional<BSpline<Scalar, 7>> spline;
  std::vector<Pose3<Scalar>> keys;  ///< the chord fallback
  Pose3<Scalar> t_T_f = Pose3<Scalar>::Identity();

  /// dσ/du at `at`: |p′| + rotation_radius·|ω| (0 without a spline: the chords' σ is linear in u
  /// within a key segment anyway). |ω| = 2|q̂′| for the unit quaternion q̂ = x/|x|.
  Scalar sigma_rate(Scalar at, Scalar rotation_radius) const {
    if (!spline) return Scalar(0);
    const auto d = spline->template derivatives<1>(std::clamp(at, Scalar(0), Scalar(1)));
    const Eigen::Matrix<Scalar, 4, 1> x = d[0].template tail<4>(), dx = d[1].template tail<4>();
    const Scalar n = x.norm();
    if (!(n > 0)) return Scalar(0);
    const Eigen::Matrix<Scalar, 4, 1> qh = x / n;
    const Scalar omega = Scalar(2) * (dx - qh.dot(dx) * qh).norm() / n;
    return d[1].template head<3>().norm() + rotation_radius * omega;
  }

  Pose3<Scalar> operator()(Scalar at) const {
    if (spline) {
      const Eigen::Matrix<Scalar, 7, 1> x = spline->evaluate(std::clamp(at, Scalar(0), Scalar(1)));
      Eigen::Quaternion<Scalar> q(x[6], x[3], x[4], x[5]);
      q.normalize();
      Pose3<Scalar> base_T_tool = Pose3<Scalar>::Identity();
      base_T_tool.linear() = q.toRotationMatrix();
      base_T_tool.translation() = x.template head<3>();
      return base_T_tool * t_T_f;
    }
    // Chords: the key segment holding `at`.
    const auto it = std::upper_bound(u.begin(), u.end(), at);
    std::size_t k = it == u.begin() ? 0 : std::size_t(it - u.begin()) - 1;
    if (k + 1 >= u.size()) return keys.back();
    const Scalar du = u[k + 1] - u[k];
    const Scalar w = du > 0 ? std::clamp((at - u[k]) / du, Scalar(0), Scalar(1)) : Scalar(0);
    return interpolate_pose(keys[k], keys[k + 1], w);
  }
};

template <typename Scalar>
PoseCurve<Scalar> pose_curve(const std::vector<Pose3<Scalar>>& keys, const Pose3<Scalar>& f_T_t,
                             Scalar rotation_radius) {
  PoseCurve<Scalar> c;
  c.keys = keys;
  c.t_T_f = f_T_t.inverse();
  const std::size_t n = keys.size();
  c.u.assign(n, Scalar(0));
  bool distinct = true;
  for (std::size_t k = 1; k < n; ++k) {
    const Scalar ds = sigma_distance(keys[k - 1], keys[k], f_T_t, rotation_radius);
    distinct = distinct && ds > Scalar(1e-12);
    c.u[k] = c.u[k - 1] + ds;
  }
  const Scalar total = n ? c.u.back() : Scalar(0);
  if (!(total > 0)) return c;
  for (auto& x : c.u) x /= total;
  c.u.back() = Scalar(1);
  if (!distinct) return c;
  // The tool frames, their quaternions sign-continuous.
  Eigen::Matrix<Scalar, 7, Eigen::Dynamic> pts(7, Eigen::Index(n));
  Eigen::Quaternion<Scalar> last(1, 0, 0, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const Pose3<Scalar> base_T_tool = keys[k] * f_T_t;
    Eigen::Quaternion<Scalar> q(base_T_tool.linear());
    if (k > 0 && q.dot(last) < 0) q.coeffs() *= Scalar(-1);
    last = q;
    pts.col(Eigen::Index(k)) << base_T_tool.translation(), q.x(), q.y(), q.z(), q.w();
  }
  const int degree = int(std::min<std::size_t>(3, n - 1));
  c.spline = scrubplan::interpolate_with<Scalar, 7>(pts, c.u, scrubplan::average_knots(c.u, degree),
                                                    degree);
  return c;
}

// The curve parameter at the fraction w of the σ interval between fine nodes a and b.
//
// Why not linear: the curve's σ rate dσ/du varies along it (the spline's own parametrization:
// a rotation that speeds up and slows down between samples, keys unevenly spaced). Mapped
// linearly interval by interval, du/dσ would jump at every fine node, and with σ̇ continuous
// the joint velocity with it: a kink of relative size Δ(du/dσ)/(du/dσ) that setpoints at the
// period straddle, again an acceleration ∝ 1/T (up to 13× the limit at 2 ms with the
// orientation in steps, --orientation threshold). A cubic Hermite u(σ) with the curve's own
// du/dσ at both nodes keeps du/dσ continuous, so the setpoints' σ̇ along the real curve is the
// profile's. Slopes are clamped to 3× the secant (Fritsch–Carlson: u stays monotone).
template <typename Fine>
auto hermite_u(const Fine& a, const Fine& b, decltype(a.u) w) {
  using Scalar = decltype(a.u);
  const Scalar du = b.u - a.u, h = b.sigma - a.sigma;
  if (!(du > 0 && h > 0)) return a.u + w * du;
  const Scalar sec = du / h;
  const auto slope = [sec](Scalar m) { return m > 0 ? std::min(m, Scalar(3) * sec) : sec; };
  const Scalar ma = slope(a.du_dsigma) * h, mb = slope(b.du_dsigma) * h;
  const Scalar w2 = w * w, w3 = w2 * w;
  return (Scalar(2) * w3 - Scalar(3) * w2 + Scalar(1)) * a.u + (w3 - Scalar(2) * w2 + w) * ma +
         (Scalar(3) * w2 - Scalar(2) * w3) * b.u + (w3 - w2) * mb;
}

// Press of a flange pose against a contact point: (flange + d·K − contact)·K.
template <typename Scalar>
Scalar press_of(const Pose3<Scalar>& base_T_flange, const Eigen::Vector3<Scalar>& contact,
                Scalar tool_length) {
  const Eigen::Vector3<Scalar> K = base_T_flange.linear().col(2);
  return (base_T_flange.translation() + tool_length * K - contact).dot(K);
}

// Signed height of `tip` above the body: along the normal of the nearest contact sample.
template <typename Scalar>
Scalar clearance(const Eigen::Vector3<Scalar>& tip,
                 const std::vector<const PathSample<Scalar>*>& body) {
  Scalar best = std::numeric_limits<Scalar>::infinity(), h = best;
  for (const auto* s : body) {
    const Scalar d = (tip - s->point).squaredNorm();
    if (d < best) {
      best = d;
      h = (tip - s->point).dot(s->normal);
    }
  }
  return h;
}

}  // namespace detail

/// The posed samples trim_to_reach() took off the two ends of a line.
struct ReachTrim {
  std::size_t front = 0, back = 0;
  std::size_t total() const { return front + back; }
};

/// Trims a planned line to the arm's reach at its ends: from each end inward, a posed sample
/// whose contact pose (base_T_flange) or standoff pose (where the approach starts and the retreat
/// ends) has no IK solution within the joint limits — `ik(pose, nullptr)` is nullopt — loses its
/// pose (has_pose = false; report.with_pose and report.out_of_reach follow), up to the first
/// sample that has both. The line then scrubs its reachable middle (a line entirely out of reach
/// keeps no pose). A pose out of reach between reachable ones is left for time_parameterize to
/// report. Costs 4 IK calls on a line whose ends are within reach.
template <typename Scalar, typename Ik>
ReachTrim trim_to_reach(PathFrames<Scalar>& line, Ik&& ik, const TimingOptions<Scalar>& o) {
  const auto reachable = [&](const PathSample<Scalar>& s) {
    return ik(s.base_T_flange, nullptr) &&
           ik(at_press(s, -o.standoff, o.tool.tool_length), nullptr);
  };
  auto& smp = line.samples;
  ReachTrim trim;
  const auto drop = [&](PathSample<Scalar>& s) {
    s.has_pose = false;
    --line.report.with_pose;
    ++line.report.out_of_reach;
  };
  std::size_t a = 0, b = smp.size();
  for (; a < b; ++a) {
    if (!smp[a].has_pose) continue;
    if (reachable(smp[a])) break;
    drop(smp[a]);
    ++trim.front;
  }
  for (; b > a + 1; --b) {
    if (!smp[b - 1].has_pose) continue;
    if (reachable(smp[b - 1])) break;
    drop(smp[b - 1]);
    ++trim.back;
  }
  return trim;
}

/// What trim_to_reach() did to a whole plan.
struct ReachTrims {
  std::size_t samples = 0;  ///< posed samples trimmed off
  std::size_t lines = 0;    ///< lines that lost some
  std::size_t posed = 0;    ///< posed samples left (0: no line within the arm's reach)
};

/// trim_to_reach() on every line of a plan.
template <typename Scalar, typename Ik>
ReachTrims trim_to_reach(std::vector<PathFrames<Scalar>>& lines, Ik&& ik,
                         const TimingOptions<Scalar>& o) {
  ReachTrims t;
  for (auto& line : lines) {
    const ReachTrim one = trim_to_reach(line, ik, o);
    t.samples += one.total();
    t.lines += one.total() > 0 ? 1 : 0;
    t.posed += line.report.with_pose;
  }
  return t;
}

}  // namespace scrubplan

// time_parameterize's stages, in the order it runs them (detail/timing_state.hpp: what they share).
#include "scrubplan/arm/detail/timing_checks.hpp"
#include "scrubplan/arm/detail/timing_fine.hpp"
#include "scrubplan/arm/detail/timing_phases.hpp"
#include "scrubplan/arm/detail/timing_pieces.hpp"
#include "scrubplan/arm/detail/timing_sample.hpp"
#include "scrubplan/arm/detail/timing_speed.hpp"

namespace scrubplan {

/// Joint setpoints for the planned lines (see the file comment). `lines[i].samples` in the base
/// frame, as plan_tool_frames() returns them; lines without a pose are skipped; a sample
/// without a pose inside a line is skipped. `ik(base_T_flange, previous)` → joints or nullopt.
/// @throws scrubplan::Error on invalid options or limits.
/// `starts`: candidate joint vectors for the first pose (e.g. every IK branch of it,
/// Arm::inverse_all); the one whose pass over the key poses has the smallest largest
/// single-joint step (then the fewest IK failures) is used. Empty: ik(first pose, nullptr).
/// `scene`: the observed scene and the arm's forearm (arm/clearance.hpp) every node and setpoint
/// keeps o.clearance from (see TimingOptions::clearance); none: no such check.
template <typename Scalar, typename Ik, typename Fk = detail::NoForward>
JointTrajectory<Scalar> time_parameterize(const std::vector<PathFrames<Scalar>>& lines, Ik&& ik,
                                          const ArmLimits<Scalar>& limits,
                                          const TimingOptions<Scalar>& o = {},
                                          const std::vector<Eigen::VectorX<Scalar>>& starts = {},
                                          const Fk& fk = Fk{},
                                          const SceneClearance<Scalar>& scene = {}) {
  limits.check();
  detail::require(o.period > 0 && o.scrub_speed > 0 && o.approach_speed > 0 && o.travel_speed > 0 &&
                      o.tcp_accel > 0 && o.standoff > 0 && o.resolution > 0 &&
                      o.rotation_radius >= 0 && o.speed_margin > 0 && o.speed_margin <= 1 &&
                      o.max_node_step > 0 && o.accel_window >= 0 && std::isfinite(o.accel_window),
                  "time_parameterize: period, speeds, accel, standoff, resolution, margin and "
                  "max_node_step must be > 0 (margin ≤ 1), rotation_radius ≥ 0");
  detail::require(std::isfinite(o.period + o.scrub_speed + o.approach_speed + o.travel_speed +
                                o.tcp_accel + o.standoff + o.resolution + o.rotation_radius),
                  "time_parameterize: non-finite option");
  detail::require(o.joint_travel_clearance >= 0 && o.joint_travel_clearance <= 1,
                  "time_parameterize: joint_travel_clearance must be in [0, 1] (a fraction of the "
                  "standoff), got ",
                  o.joint_travel_clearance);
  detail::require(o.max_duration > 0, "time_parameterize: max_duration must be > 0 s, got ",
                  o.max_duration);
  (void)fk;
  JointTrajectory<Scalar> out;

  // 1. Pieces: runs of consecutive posed samples of a line scrubbed in one contact. At first a
  // line is one piece; where the arm cannot follow it (step 3 finds where), it is cut.
  std::vector<const PathSample<Scalar>*> body;
  std::vector<detail::ScrubPiece> pieces = detail::whole_lines(lines, body);
  if (body.empty()) {
    out.status = TimingStatus::empty;
    out.message = "no sample with a pose";
    return out;
  }
  detail::TimingState<Scalar> st(lines, limits, o, scene, std::move(body), std::move(pieces), out);

  // 2. The phases as key poses (travel, approach, scrub, retreat per piece), and the start: the
  // first key pose's joints, judged over every key pose. It holds while the motion still begins
  // at the first pose it was chosen for.
  detail::build_phases(st);
  const std::optional<Eigen::VectorX<Scalar>> chosen = detail::choose_start(st, ik, starts);
  const std::size_t start_line = st.pieces.front().line;
  const std::size_t start_index = st.pieces.front().idx.front();

  // 3. Fine nodes per phase, solved by IK. Where the IK cannot follow a piece (no solution, a
  // step > max_node_step, the scene too near), the piece is cut there and the phases rebuilt (a
  // handful of rounds: each cut removes samples or switches a travel to joint space).
  if (!detail::FinePass<Scalar, std::remove_reference_t<Ik>, Fk>(st, ik, fk)
           .run(chosen, start_line, start_index)) {
    return out;
  }
  // No travel: the motion starts and ends in the air, `standoff` above the skin.
  out.min_travel_clearance = std::isfinite(st.travel_clearance) ? st.travel_clearance : o.standoff;
  out.pieces = st.pieces.size();
  detail::merge_skipped(st);

  // 4. The speed along the fine path: caps per node, rest to rest in each phase.
  detail::speed_caps(st);
  detail::speed_profiles(st);

  // 5. Setpoints at t = k·T, the caps lowered where their acceleration exceeds the margin.
  if (!detail::sample_setpoints(st, ik, fk)) return out;

  // 6. Checks and figures over the setpoints.
  detail::check_setpoints(st);
  return out;
}

}  // namespace scrubplan
