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
  using Vec = Eigen::VectorX<Scalar>;
  using Node = detail::PathNode<Scalar>;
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
  const Scalar d = o.tool.tool_length;
  const Scalar brush = ToolGeometry<Scalar>::max_press_depth;
  JointTrajectory<Scalar> out;

  // 1. Pieces: runs of consecutive posed samples of a line scrubbed in one contact. At first a
  // line is one piece; where the arm cannot follow it (step 2 finds where), it is cut.
  struct Piece {
    std::size_t line;
    std::vector<std::size_t> idx;  ///< posed samples, in order
    bool cut = false;              ///< bounded by a cut at either end (the minimum applies)
    bool joint_travel = false;     ///< reached by a joint-space travel (a branch change)
  };
  std::vector<Piece> pieces;
  std::vector<const PathSample<Scalar>*> body;
  for (std::size_t li = 0; li < lines.size(); ++li) {
    Piece pc{li, {}, false, false};
    for (std::size_t k = 0; k < lines[li].samples.size(); ++k) {
      if (lines[li].samples[k].has_pose) {
        body.push_back(&lines[li].samples[k]);
        pc.idx.push_back(k);
      }
    }
    if (!pc.idx.empty()) pieces.push_back(std::move(pc));
  }
  if (body.empty()) {
    out.status = TimingStatus::empty;
    out.message = "no sample with a pose";
    return out;
  }
  const Pose3<Scalar> f_T_t = flange_T_tool(o.tool);
  // The scene: the least clearance of the bodies at a pose (joints q: the forearm too), the
  // target surface left out in contact phases, and what each phase needs.
  const bool use_scene = o.clearance.enabled && scene.active();
  if (use_scene) o.clearance.check();
  // Distances are only resolved up to 5 mm beyond what a phase needs (the query's cost grows with
  // its reach).
  const Scalar scene_cap_margin = Scalar(0.005);
  // A travel's targets are its two ends' contact points (line, index and line2, index2): their
  // target surfaces must not be entered, every other point is kept the clearance from; a contact
  // phase's target is its own contact point, left out (the brush is meant to touch it).
  const auto scene_at = [&](const Pose3<Scalar>& pose, const Vec* q, Phase ph, std::size_t line,
                            std::size_t index, std::size_t line2 = 0, std::size_t index2 = 0) {
    std::optional<Forearm<Scalar>> arm;
    if (q && q->size() && scene.forearm) arm = scene.forearm(*q);
    const Eigen::Vector3<Scalar>* second =
        ph == Phase::travel ? &lines[line2].samples[index2].point : nullptr;
    const Scalar cap = (ph == Phase::scrub ? Scalar(0) : o.clearance.clearance) + scene_cap_margin;
    return body_clearance(*scene.map, pose, d, o.clearance, cap, arm ? &*arm : nullptr,
                          &lines[line].samples[index].point, second, ph == Phase::travel);
  };
  const auto scene_need = [&](Phase ph) {
    return ph == Phase::scrub ? Scalar(0) : o.clearance.clearance;
  };
  const auto scene_short = [&](const BodyClearance<Scalar>& c, Phase ph, Scalar tol = 0) {
    return c.distance < scene_need(ph) - tol || (ph == Phase::travel && c.target < -tol);
  };
  const auto obstruction = [&](const BodyClearance<Scalar>& c, Phase ph) {
    char why[160];
    if (c.distance < scene_need(ph)) {
      std::snprintf(why, sizeof why,
                    "the %s would come within %.1f mm of the observed scene (at least %.1f mm "
                    "needed)",
                    to_string(c.body), double(c.distance) * 1e3, double(scene_need(ph)) * 1e3);
    } else {
      std::snprintf(why, sizeof why, "the %s would enter the target surface by %.1f mm",
                    to_string(c.target_body), double(-c.target) * 1e3);
    }
    return std::string(why);
  };

  // The phases as pose polylines (key poses), in order: per piece, the travel to it (Cartesian
  // at the standoff, or joint-space), its approach, scrub and retreat.
  struct Key {
    std::vector<Node> nodes;
    Scalar speed;
    std::size_t piece = 0;
    bool joint = false;  ///< a joint-space travel: the nodes are its end poses only
  };
  std::vector<Key> phases;
  Scalar travel_clearance = std::numeric_limits<Scalar>::infinity();
  // Travel, lifted until the tip keeps the standoff (checked every 2 mm), from the standoff pose
  // above (line, index) to `air_in`; the nodes and the lowest clearance seen. Memoized by its
  // ends: a cut rebuilds the phases, and the hops it does not touch stay as they were.
  struct Hop {
    std::vector<Node> nodes;
    Scalar worst;
  };
  std::map<std::array<std::size_t, 4>, Hop> hops;
  const auto hop = [&](const Pose3<Scalar>& last_air_pose, std::size_t last_line,
                       std::size_t last_index, const Pose3<Scalar>& air_in, std::size_t to_line,
                       std::size_t to_index) -> const Hop& {
    const std::array<std::size_t, 4> id{last_line, last_index, to_line, to_index};
    if (const auto it = hops.find(id); it != hops.end()) return it->second;
    Hop h{{}, std::numeric_limits<Scalar>::infinity()};
    const Eigen::Vector3<Scalar> n_mean =
        (last_air_pose.linear().col(2) + air_in.linear().col(2)).normalized() * Scalar(-1);
    // The end points are `standoff` above their own samples; the clearance estimate (height
    // over the nearest sample's tangent plane) reads a little less there on a convex back. The
    // hop must stay at least as high as the blend of its end points' clearances (capped at
    // the standoff): lift it by a sine bump along the mean outward normal until it does.
    const Eigen::Vector3<Scalar> tip0 =
        last_air_pose.translation() + d * last_air_pose.linear().col(2);
    const Eigen::Vector3<Scalar> tip1 = air_in.translation() + d * air_in.linear().col(2);
    const Scalar c0 = detail::clearance(tip0, body), c1 = detail::clearance(tip1, body);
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
        const Scalar c = detail::clearance(tip, body);
        worst = std::min(worst, c);
        const Scalar target = std::min(o.standoff, (1 - w) * c0 + w * c1);
        shortfall = std::max(shortfall, target - c);
        if (use_scene) {
          const auto cs =
              scene_at(p, nullptr, Phase::travel, last_line, last_index, to_line, to_index);
          shortfall =
              std::max(shortfall, std::max(o.clearance.clearance - cs.distance, -cs.target));
        }
      }
      h.worst = std::min(h.worst, worst);
      if (shortfall <= o.standoff * Scalar(1e-3)) break;
      lift += shortfall * Scalar(1.5) + Scalar(0.001);
    }
    return hops.emplace(id, std::move(h)).first->second;
  };
  const auto build = [&]() {
    phases.clear();
    travel_clearance = std::numeric_limits<Scalar>::infinity();
    for (std::size_t pi = 0; pi < pieces.size(); ++pi) {
      const Piece& pc = pieces[pi];
      const auto& smp = lines[pc.line].samples;
      const auto& first = smp[pc.idx.front()];
      const auto& last = smp[pc.idx.back()];
      const Pose3<Scalar> air_in = at_press(first, -o.standoff, d);
      const Pose3<Scalar> air_out = at_press(last, -o.standoff, d);
      if (pi > 0) {
        const Piece& from = pieces[pi - 1];
        const std::size_t fl = from.line, fi = from.idx.back();
        const Pose3<Scalar> last_air_pose = at_press(lines[fl].samples[fi], -o.standoff, d);
        Key travel{{}, o.travel_speed, pi, pc.joint_travel};
        if (pc.joint_travel) {
          travel.nodes.push_back({last_air_pose, Phase::travel, fl, fi, -o.standoff});
          travel.nodes.push_back({air_in, Phase::travel, fl, fi, -o.standoff});
        } else {
          const Hop& h = hop(last_air_pose, fl, fi, air_in, pc.line, pc.idx.front());
          travel.nodes = h.nodes;
          travel_clearance = std::min(travel_clearance, h.worst);
        }
        phases.push_back(std::move(travel));
      }
      Key approach{{}, o.approach_speed, pi, false};
      approach.nodes.push_back({air_in, Phase::approach, pc.line, pc.idx.front(), -o.standoff});
      approach.nodes.push_back({first.base_T_flange, Phase::approach, pc.line, pc.idx.front(),
                                detail::press_of(first.base_T_flange, first.point, d)});
      phases.push_back(std::move(approach));
      Key scrub{{}, o.scrub_speed, pi, false};
      for (std::size_t k : pc.idx) {
        const auto& s = smp[k];
        scrub.nodes.push_back({s.base_T_flange, Phase::scrub, pc.line, k,
                               detail::press_of(s.base_T_flange, s.point, d)});
      }
      if (scrub.nodes.size() >= 2) phases.push_back(std::move(scrub));
      Key retreat{{}, o.approach_speed, pi, false};
      retreat.nodes.push_back({last.base_T_flange, Phase::retreat, pc.line, pc.idx.back(),
                               detail::press_of(last.base_T_flange, last.point, d)});
      retreat.nodes.push_back({air_out, Phase::retreat, pc.line, pc.idx.back(), -o.standoff});
      phases.push_back(std::move(retreat));
    }
  };
  build();

  // The start: the first key pose's joints, judged over every key pose.
  std::optional<Vec> prev;
  const auto fail = [&](TimingStatus st, const Node& n, const std::string& what) {
    out.status = st;
    out.failed_line = n.line;
    out.failed_index = n.index;
    out.failed_phase = n.phase;
    const Eigen::Vector3<Scalar> f = n.base_T_flange.translation();
    char where[96];
    std::snprintf(where, sizeof where, "; flange at (%.4f, %.4f, %.4f) m", double(f.x()),
                  double(f.y()), double(f.z()));
    out.message = what + " at line " + std::to_string(n.line) + ", sample " +
                  std::to_string(n.index) + " (" + to_string(n.phase) + ")" + where;
    out.setpoints.clear();
    out.skipped.clear();
    return out;
  };
  // The key-pose pass from a start (nullopt: the solver's own choice): the largest single-joint
  // step, or the first unreachable node.
  struct Pass {
    Scalar max_step = 0;
    const Node* failed = nullptr;
    std::size_t reached = 0;  ///< key poses solved
  };
  const auto key_pass = [&](const std::optional<Vec>& start) {
    Pass r;
    std::optional<Vec> q_prev = start;
    bool first = true;
    for (const auto& ph : phases) {
      for (const auto& n : ph.nodes) {
        auto q = (first && start) ? std::optional<Vec>(*start)
                                  : ik(n.base_T_flange, q_prev ? &*q_prev : nullptr);
        first = false;
        ++out.ik_calls;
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
  };
  std::optional<Vec> chosen;
  Pass best = key_pass(std::nullopt);
  for (const auto& cand : starts) {
    detail::require(cand.size() == limits.dof(), "time_parameterize: a start has ", cand.size(),
                    " joints, the arm ", limits.dof());
    const Pass r = key_pass(cand);
    const bool better = best.failed ? (!r.failed || r.reached > best.reached)
                                    : (!r.failed && r.max_step < best.max_step);
    if (better) {
      best = r;
      chosen = cand;
    }
  }
  // The start holds while the motion still begins at the first pose it was chosen for.
  const std::size_t start_line = pieces.front().line, start_index = pieces.front().idx.front();
  std::optional<Vec> start;

  // 2. Fine nodes per phase, IK, speed profile. Where the IK cannot follow a piece (no
  // solution, or a step > max_node_step), the piece is cut there and the phases rebuilt
  // (a handful of rounds: each cut removes samples or switches a travel to joint space).
  struct Fine {
    Pose3<Scalar> pose;
    Vec q;
    Scalar sigma, v, press;
    const Node* key;
    Scalar u;                 ///< on the phase's pose curve
    Scalar du_dsigma;         ///< its rate along σ (0: unknown, the interval's secant)
    std::size_t key_pos = 0;  ///< the key's position in its phase
    bool on_key = false;      ///< the node is the key pose itself
  };
  const Vec qd = limits.max_speed * o.speed_margin;
  const Vec qdd = limits.max_accel * o.speed_margin;
  std::vector<std::vector<Fine>> fine;
  std::vector<detail::PoseCurve<Scalar>> curves;
  std::vector<std::vector<Scalar>> caps, accs;
  constexpr bool has_fk = detail::has_forward<Fk>;
  // σ per rad of a joint-space travel (its largest joint change).
  const Scalar joint_radius = o.rotation_radius > 0 ? o.rotation_radius : Scalar(0.1);

  // Pieces: what a cut does to them, and what it skips (out.skipped).
  const auto posed_in = [&](std::size_t line, std::size_t a, std::size_t b) {
    std::size_t n = 0;
    for (std::size_t k = a; k < b && k < lines[line].samples.size(); ++k) {
      n += lines[line].samples[k].has_pose ? 1 : 0;
    }
    return n;
  };
  const auto report = [&](std::size_t line, std::size_t a, std::size_t b, SkipReason why) {
    out.skipped.push_back({line, a, b, posed_in(line, a, b), why});
  };
  const auto reachable = [&](const PathSample<Scalar>& s) {
    out.ik_calls += 2;
    return ik(s.base_T_flange, nullptr) && ik(at_press(s, -o.standoff, d), nullptr);
  };
  // Erases piece pi if it is empty, or cut and shorter than the minimum (reported).
  const auto keep_or_drop = [&](std::size_t pi) {
    const Piece& pc = pieces[pi];
    bool drop = pc.idx.empty();
    if (!drop && pc.cut) {
      Scalar len = 0;
      const auto& smp = lines[pc.line].samples;
      for (std::size_t k = 1; k < pc.idx.size(); ++k) {
        len += (smp[pc.idx[k]].point - smp[pc.idx[k - 1]].point).norm();
      }
      drop =
          pc.idx.size() < std::max<std::size_t>(o.min_piece_samples, 1) || len < o.min_piece_length;
      if (drop) report(pc.line, pc.idx.front(), pc.idx.back() + 1, SkipReason::too_short);
    }
    if (drop) {
      // Whatever reached the dropped piece in joint space reaches the next one so.
      if (pi + 1 < pieces.size() && pc.joint_travel && pieces[pi + 1].line == pc.line) {
        pieces[pi + 1].joint_travel = true;
      }
      pieces.erase(pieces.begin() + std::ptrdiff_t(pi));
    }
  };
  // Piece pi starts at its sample at position `pos` or the first reachable one after it; the
  // samples from `gap_first` (a sample index) to there are skipped for `why`.
  const auto start_at = [&](std::size_t pi, std::size_t pos, std::size_t gap_first,
                            SkipReason why) {
    Piece& pc = pieces[pi];
    const std::size_t pos0 = pos;
    while (pos < pc.idx.size() && !reachable(lines[pc.line].samples[pc.idx[pos]])) ++pos;
    if (pos > pos0) why = SkipReason::unreachable;
    const std::size_t gap_end = pos < pc.idx.size() ? pc.idx[pos] : pc.idx.back() + 1;
    report(pc.line, gap_first, gap_end, why);
    pc.idx.erase(pc.idx.begin(), pc.idx.begin() + std::ptrdiff_t(pos));
    pc.cut = true;
    keep_or_drop(pi);
  };
  std::optional<std::pair<Node, std::string>> first_failure;
  // A failure at fine node k of phase p: cuts the pieces (true) or cannot (false: the motion
  // fails as it did before pieces, e.g. a branch flip without forward kinematics).
  // `obstructed`: the node is too near the observed scene (TimingOptions::clearance).
  const auto cut = [&](std::size_t p, const Fine& at, bool flip, bool obstructed) {
    const Key& ph = phases[p];
    const std::size_t pi = ph.piece;
    Piece& pc = pieces[pi];
    const SkipReason why = obstructed ? SkipReason::obstructed
                           : flip     ? SkipReason::branch_flip
                                      : SkipReason::unreachable;
    const Phase kind = ph.nodes.front().phase;
    if (kind == Phase::travel && obstructed) {
      // A Cartesian hop through the scene: joint space; a joint-space travel (or none without
      // forward kinematics): the next piece starts a sample later.
      if (has_fk && !ph.joint) {
        pc.joint_travel = true;
        return true;
      }
      start_at(pi, 1, pc.idx.front(), why);
      return true;
    }
    if (kind == Phase::travel) {
      // The next piece's first sample out of reach: it starts at the first within.
      if (!reachable(lines[pc.line].samples[pc.idx.front()])) {
        start_at(pi, 0, pc.idx.front(), SkipReason::unreachable);
        return true;
      }
      // A Cartesian hop the arm cannot follow: joint space (a joint-space travel calls no IK
      // between its ends).
      if (!has_fk || ph.joint) return false;
      pc.joint_travel = true;
      return true;
    }
    if (kind == Phase::approach) {
      if (flip && pi > 0) {
        if (!has_fk) return false;
        if (!pc.joint_travel) {
          pc.joint_travel = true;
          return true;
        }
      }
      start_at(pi, 1, pc.idx.front(), why);
      return true;
    }
    if (kind == Phase::retreat) {
      const std::size_t last = pc.idx.back();
      pc.idx.pop_back();
      pc.cut = true;
      report(pc.line, last, last + 1, why);
      keep_or_drop(pi);
      return true;
    }
    // Scrub: the piece ends at the last key solved; the next starts after it.
    if (flip && !has_fk) return false;
    const std::size_t m = at.key_pos;
    if (at.on_key && m == 0) {
      start_at(pi, 1, pc.idx.front(), why);
      return true;
    }
    const std::size_t e = at.on_key ? m - 1 : m;  // last position kept
    Piece next{pc.line,
               std::vector<std::size_t>(pc.idx.begin() + std::ptrdiff_t(e + 1), pc.idx.end()), true,
               flip && has_fk};
    const std::size_t gap_first = pc.idx[e] + 1;
    pc.idx.resize(e + 1);
    pc.cut = true;
    if (!next.idx.empty()) {
      pieces.insert(pieces.begin() + std::ptrdiff_t(pi + 1), std::move(next));
      start_at(pi + 1, 0, gap_first, why);
    } else {
      report(pieces[pi].line, gap_first, gap_first, why);
    }
    keep_or_drop(pi);
    return true;
  };

  for (;;) {
    if (pieces.empty()) {
      const auto ff = *first_failure;
      fail(TimingStatus::unreachable, ff.first,
           "no piece of any line within the arm's reach; first: " + ff.second);
      return out;
    }
    start = (pieces.front().line == start_line && pieces.front().idx.front() == start_index)
                ? chosen
                : std::nullopt;
    prev.reset();
    fine.assign(phases.size(), {});
    curves.assign(phases.size(), {});
    caps.assign(phases.size(), {});
    accs.assign(phases.size(), {});
    Scalar sigma0 = 0;
    bool again = false;
    const auto failed = [&](std::size_t p, const Fine& at, bool flip, const std::string& what,
                            bool obstructed = false) {
      if (!first_failure) first_failure.emplace(*at.key, what);
      if (!cut(p, at, flip, obstructed)) {
        fail(flip ? TimingStatus::discontinuous : TimingStatus::unreachable, *at.key, what);
        return false;
      }
      again = true;
      return true;
    };
    for (std::size_t p = 0; p < phases.size() && !again; ++p) {
      const auto& keys = phases[p].nodes;
      auto& f = fine[p];
      if (phases[p].joint) {
        // Joint space, from where the arm is (the previous piece's retreat) to the branch that
        // continues into the next piece's first contact pose (nearest the current joints),
        // taken back to its standoff pose. A straight line in joint space: within the limits,
        // q″ = 0; the poses on the way are the forward kinematics'.
        if constexpr (has_fk) {
          const Key& next = phases[p + 1];  // its approach
          const Vec from = *prev;
          const Pose3<Scalar>& air = next.nodes.front().base_T_flange;
          const Pose3<Scalar>& contact = next.nodes.back().base_T_flange;
          // Candidates: the branch nearest the current joints at the first contact pose, taken
          // back to the standoff; the solver's own choice there; the branch nearest the current
          // joints there. The first from which the approach (straight along K, at the fine
          // resolution) and the piece's first samples follow without a jump is taken, else the
          // first (its approach then fails and the sample is skipped).
          std::vector<Vec> cands;
          const auto add = [&](std::optional<Vec> c) {
            ++out.ik_calls;
            if (!c) return;
            for (const auto& x : cands) {
              if ((x - *c).cwiseAbs().maxCoeff() <= Scalar(1e-9)) return;
            }
            cands.push_back(std::move(*c));
          };
          if (auto qc = ik(contact, &from)) add(ik(air, &*qc));
          ++out.ik_calls;
          add(ik(air, nullptr));
          add(ik(air, &from));
          const auto follows = [&](const Vec& q0) {
            Vec q = q0;
            const auto step_to = [&](const Pose3<Scalar>& T) {
              auto qn = ik(T, &q);
              ++out.ik_calls;
              if (!qn || (*qn - q).cwiseAbs().maxCoeff() > o.max_node_step) return false;
              q = std::move(*qn);
              return true;
            };
            const Scalar len = detail::sigma_distance(air, contact, f_T_t, o.rotation_radius);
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
          };
          std::optional<Vec> to;
          for (const auto& c : cands) {
            if (follows(c)) {
              to = c;
              break;
            }
          }
          if (!to && !cands.empty()) to = cands.front();
          if (!to) {
            Fine at{keys.back().base_T_flange, Vec(), 0, 0, 0, &next.nodes.front(), 0, 0, 0, true};
            if (!failed(p + 1, at, false, "unreachable pose")) return out;
            break;
          }
          const Scalar span = (*to - from).cwiseAbs().maxCoeff();
          const Scalar len = std::max(span * joint_radius, o.resolution);
          const int m = std::max(1, int(std::ceil(len / o.resolution)));
          Scalar lowest = std::numeric_limits<Scalar>::infinity();
          std::optional<BodyClearance<Scalar>> blocked;
          for (int j = 0; j <= m; ++j) {
            const Scalar w = Scalar(j) / Scalar(m);
            Vec q = j == m ? *to : Vec(from + w * (*to - from));
            Pose3<Scalar> pose = fk(q);
            const Eigen::Vector3<Scalar> tip = pose.translation() + d * pose.linear().col(2);
            lowest = std::min(lowest, detail::clearance(tip, body));
            travel_clearance = std::min(travel_clearance, lowest);
            if (use_scene && !blocked) {
              const Node& n0 = keys.front();
              const Node& n1 = next.nodes.front();
              const auto c =
                  scene_at(pose, &q, Phase::travel, n0.line, n0.index, n1.line, n1.index);
              if (scene_short(c, Phase::travel)) blocked = c;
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
                          double(lowest) * 1e3,
                          double(o.joint_travel_clearance * o.standoff) * 1e3);
            Fine at{keys.back().base_T_flange, Vec(), 0, 0, 0, &next.nodes.front(), 0, 0, 0, true};
            if (!failed(p + 1, at, false, why)) return out;
            break;
          }
          if (blocked) {
            Fine at{keys.back().base_T_flange, Vec(), 0, 0, 0, &next.nodes.front(), 0, 0, 0, true};
            if (!failed(p + 1, at, false,
                        "a joint-space travel: " + obstruction(*blocked, Phase::travel), true)) {
              return out;
            }
            break;
          }
          prev = *to;
          curves[p] = detail::pose_curve(std::vector<Pose3<Scalar>>{f.front().pose, f.back().pose},
                                         f_T_t, o.rotation_radius);
        }
      } else {
        std::vector<Pose3<Scalar>> key_poses;
        key_poses.reserve(keys.size());
        for (const auto& kn : keys) key_poses.push_back(kn.base_T_flange);
        curves[p] = detail::pose_curve(key_poses, f_T_t, o.rotation_radius);
        const auto& cu = curves[p].u;
        for (std::size_t k = 0; k + 1 < keys.size(); ++k) {
          const Scalar len = detail::sigma_distance(
              keys[k].base_T_flange, keys[k + 1].base_T_flange, f_T_t, o.rotation_radius);
          const int m = std::max(1, int(std::ceil(len / o.resolution)));
          for (int j = 0; j < m; ++j) {
            const Scalar w = Scalar(j) / Scalar(m);
            const Scalar u = (1 - w) * cu[k] + w * cu[k + 1];
            f.push_back({j == 0 ? keys[k].base_T_flange : curves[p](u), Vec(), Scalar(0), Scalar(0),
                         (1 - w) * keys[k].press + w * keys[k + 1].press, &keys[k], u, Scalar(0), k,
                         j == 0});
          }
        }
        f.push_back({keys.back().base_T_flange, Vec(), Scalar(0), Scalar(0), keys.back().press,
                     &keys.back(), cu.back(), Scalar(0), keys.size() - 1, true});
        for (std::size_t k = 0; k < f.size(); ++k) {
          f[k].sigma = k == 0 ? sigma0
                              : f[k - 1].sigma + detail::sigma_distance(f[k - 1].pose, f[k].pose,
                                                                        f_T_t, o.rotation_radius);
          auto q = (!prev && start) ? std::optional<Vec>(*start)
                                    : ik(f[k].pose, prev ? &*prev : nullptr);
          ++out.ik_calls;
          if (!q) {
            if (!failed(p, f[k], false, "unreachable pose")) return out;
            break;
          }
          if (prev && ((*q - *prev).cwiseAbs().maxCoeff() > o.max_node_step)) {
            if (!failed(p, f[k], true,
                        "IK jumps by " +
                            std::to_string(double((*q - *prev).cwiseAbs().maxCoeff())) +
                            " rad between neighbouring path nodes")) {
              return out;
            }
            break;
          }
          if (use_scene) {
            const Node& kn = *f[k].key;
            const Node& to = kn.phase == Phase::travel && p + 1 < phases.size()
                                 ? phases[p + 1].nodes.front()
                                 : kn;
            const auto c = scene_at(f[k].pose, &*q, kn.phase, kn.line, kn.index, to.line, to.index);
            if (scene_short(c, kn.phase)) {
              if (!failed(p, f[k], false, obstruction(c, kn.phase), true)) return out;
              break;
            }
          }
          f[k].q = *q;
          prev = std::move(q);
          const Scalar rate = curves[p].sigma_rate(f[k].u, o.rotation_radius);
          f[k].du_dsigma = rate > 0 ? Scalar(1) / rate : Scalar(0);
        }
        if (again) break;
      }
      sigma0 = f.back().sigma;
      // Caps.
      const std::size_t n = f.size();
      std::vector<Scalar> cap(n, phases[p].speed), acc(n, o.tcp_accel);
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
        const Scalar v = phases[p].speed;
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
      caps[p] = std::move(cap);
      accs[p] = std::move(acc);
    }
    if (!again) break;
    build();
  }
  // No travel: the motion starts and ends in the air, `standoff` above the skin.
  out.min_travel_clearance = std::isfinite(travel_clearance) ? travel_clearance : o.standoff;
  out.pieces = pieces.size();
  // By line and sample; neighbouring ranges for the same reason as one (a stretch skipped
  // sample by sample, each approach failing in turn).
  std::sort(out.skipped.begin(), out.skipped.end(),
            [](const SkippedRange& a, const SkippedRange& b) {
              return a.line != b.line ? a.line < b.line : a.first < b.first;
            });
  std::vector<SkippedRange> merged;
  for (const auto& r : out.skipped) {
    if (!merged.empty() && merged.back().line == r.line && merged.back().reason == r.reason &&
        r.first <= merged.back().end) {
      auto& m = merged.back();
      m.end = std::max(m.end, r.end);
      m.posed = posed_in(m.line, m.first, m.end);
    } else {
      merged.push_back(r);
    }
  }
  out.skipped = std::move(merged);
  // Rest to rest, forward and backward passes on σ̇².
  const auto profile = [&](std::size_t p) {
    auto& f = fine[p];
    const auto& cap = caps[p];
    const auto& acc = accs[p];
    const std::size_t n = f.size();
    for (std::size_t k = 0; k < n; ++k) f[k].v = cap[k];
    f.front().v = 0;
    f.back().v = 0;
    for (std::size_t k = 1; k < n; ++k) {
      const Scalar ds = f[k].sigma - f[k - 1].sigma;
      f[k].v = std::min(f[k].v, std::sqrt(f[k - 1].v * f[k - 1].v +
                                          Scalar(2) * std::min(acc[k], acc[k - 1]) * ds));
    }
    for (std::size_t k = n - 1; k-- > 0;) {
      const Scalar ds = f[k + 1].sigma - f[k].sigma;
      f[k].v = std::min(f[k].v, std::sqrt(f[k + 1].v * f[k + 1].v +
                                          Scalar(2) * std::min(acc[k], acc[k + 1]) * ds));
    }
  };
  for (std::size_t p = 0; p < phases.size(); ++p) profile(p);

  // Joint acceleration at setpoint k − stride by central differences over `stride` setpoints
  // (accel_window); empty where the times do not increase.
  const std::size_t stride =
      std::max<std::size_t>(1, std::size_t(std::lround(double(o.accel_window / o.period))));
  const auto accel_at = [stride](const std::vector<Setpoint<Scalar>>& sp, std::size_t k) {
    const std::size_t b = k - stride, a = k - 2 * stride;
    const Scalar dt1 = sp[b].t - sp[a].t, dt2 = sp[k].t - sp[b].t;
    if (!(dt1 > 0 && dt2 > 0)) return Vec();
    return Vec(Scalar(2) * ((sp[k].q - sp[b].q) / dt2 - (sp[b].q - sp[a].q) / dt1) / (dt1 + dt2));
  };

  // 3. Time along the fine nodes, setpoints at k·T. The caps bound q″ at the fine nodes and σ̈
  // by halves of the margin; between nodes the curve's q″ and the sum of the two halves can
  // exceed it by a few per cent. Where the setpoints' finite-difference acceleration exceeds the
  // margin, the caps around the node are lowered by √(ratio) and the profile redone (a few
  // rounds; on the C2 curve at most a couple at any period, and the motion time no longer
  // depends on the period: default scene, 4 lines, 27.3 s at 2, 5, 10 and 20 ms).
  for (int round = 0;; ++round) {
    out.setpoints.clear();
    struct Timed {
      std::size_t phase, node;
      Scalar t;
    };
    std::vector<Timed> clock;
    std::vector<std::size_t> origin;  // per setpoint: its clock entry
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
    out.duration = t;
    if (!(t <= o.max_duration)) {
      // Where the motion crawls: the node interval that takes longest.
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
                    double(t), double(o.max_duration), double(t / o.period), double(speed));
      return fail(TimingStatus::too_long, *fine[sp][sk].key, what);
    }
    prev.reset();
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
      if (phases[clock[c].phase].joint) {
        // Joint space: the joints on the straight line, the pose theirs.
        if constexpr (has_fk) {
          sp.q = w > 0 ? Vec(A.q + w * (B.q - A.q)) : A.q;
          sp.base_T_flange = fk(sp.q);
          prev = sp.q;
        }
      } else {
        sp.base_T_flange = w > 0 ? curves[clock[c].phase](detail::hermite_u(A, B, w)) : A.pose;
        auto q = (!prev && start)
                     ? std::optional<Vec>(*start)
                     : ik(sp.base_T_flange, prev ? &*prev : (A.q.size() ? &A.q : nullptr));
        ++out.ik_calls;
        if (!q) return fail(TimingStatus::unreachable, *A.key, "unreachable setpoint");
        sp.q = *q;
        prev = std::move(q);
      }
      out.setpoints.push_back(std::move(sp));
      origin.push_back(c);
    }

    // Acceleration check against the margin; lower the caps where it is exceeded. Each node is
    // lowered once per round, by the strongest factor any violation near it asks for (applied
    // once per violating setpoint, the factors would compound wherever several setpoints share
    // a node — at short periods every node — and crawl the motion).
    bool over = false;
    const auto& sps = out.setpoints;
    std::vector<std::vector<Scalar>> node_scale(phases.size());
    for (std::size_t p = 0; p < phases.size(); ++p) node_scale[p].assign(caps[p].size(), Scalar(1));
    for (std::size_t k = 2 * stride; k < sps.size() && round < 12; ++k) {
      const Vec a = accel_at(sps, k);
      if (!a.size()) continue;
      const Scalar ratio = (a.cwiseAbs().array() / qdd.array()).maxCoeff();
      if (!(ratio > 1)) continue;
      over = true;
      // √ratio with 3 % to spare: the excess left on the C2 curve is a few per cent between
      // fine nodes, and every extra per cent taken here costs motion time where it is found,
      // which at short periods (more setpoints between the nodes) is more often (0.9 before).
      const Scalar scale = Scalar(0.97) / std::sqrt(ratio);
      for (std::size_t j = k - 2 * stride; j <= k; ++j) {
        const Timed& at = clock[origin[j]];
        auto& ns = node_scale[at.phase];
        const std::size_t lo = at.node >= 4 ? at.node - 4 : 0;
        const std::size_t hi = std::min(ns.size(), at.node + 6);
        for (std::size_t m = lo; m < hi; ++m) ns[m] = std::min(ns[m], scale);
      }
    }
    for (std::size_t p = 0; p < phases.size() && over; ++p) {
      for (std::size_t m = 0; m < caps[p].size(); ++m) {
        const Scalar sc = node_scale[p][m];
        if (!(sc < 1)) continue;
        caps[p][m] = std::min(caps[p][m], std::max(fine[p][m].v, o.resolution) * sc);
        accs[p][m] *= sc * sc;
      }
    }
    if (!over) break;
    for (std::size_t p = 0; p < phases.size(); ++p) profile(p);
  }

  // 4. Checks on the setpoints.
  const auto& sps = out.setpoints;
  // Per setpoint: the (line, index) of the next contact (a travel's far end).
  std::vector<std::array<std::size_t, 2>> next_contact(use_scene ? sps.size() : 0);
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
      const Vec a = accel_at(sps, k);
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
    if (use_scene) {
      const Setpoint<Scalar>& sp = sps[k];
      const auto c = scene_at(sp.base_T_flange, &sp.q, sp.phase, sp.line, sp.index,
                              next_contact[k][0], next_contact[k][1]);
      const bool contact = sp.phase == Phase::scrub;
      Scalar& least = contact ? out.min_contact_scene_clearance : out.min_scene_clearance;
      if (c.distance < least) {
        least = c.distance;
        (contact ? out.min_contact_scene_body : out.min_scene_body) = c.body;
      }
      if (scene_short(c, sp.phase, Scalar(2) * o.resolution)) {
        Node n{sp.base_T_flange, sp.phase, sp.line, sp.index, sp.press};
        return fail(TimingStatus::obstructed, n, "a setpoint: " + obstruction(c, sp.phase));
      }
    }
    if (sps[k].press > brush + Scalar(1e-9) ||
        (sps[k].phase == Phase::scrub && sps[k].press < -Scalar(1e-9))) {
      Node n{sps[k].base_T_flange, sps[k].phase, sps[k].line, sps[k].index, sps[k].press};
      return fail(TimingStatus::press_out_of_range, n,
                  "press depth " + std::to_string(double(sps[k].press) * 1e3) + " mm outside [0, " +
                      std::to_string(double(brush) * 1e3) + "] mm");
    }
  }
  out.slowed_fraction = out.scrub_time > 0 ? slowed / out.scrub_time : Scalar(0);
  return out;
}

}  // namespace scrubplan
