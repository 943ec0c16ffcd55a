// scrubplan/frames/tool_frame.hpp — tool frames from skin normals and path tangents, the flange
// offset, frame changes by the hand-eye result, and the contour-angle threshold (paper §4.2, eq.
// 10–18).
//
// The tool frame {H} at a contact point P (paper Fig. 9, eq. 10):
//   K = −n            the brush axis, pressing into the skin (n: outward unit skin normal, which
//                     points toward the camera; the paper's K = [−a_x −a_y −a_z]ᵀ);
//   I = t⊥ / |t⊥|     t⊥ = t − (t·K)K, the path tangent made orthogonal to K (Gram–Schmidt; the
//                     paper's I = [o_x o_y o_z]ᵀ, "the tangent direction at P");
//   J = K × I         (the paper's J = [n_x n_y n_z]ᵀ);
//   R = [I J K]       a proper rotation (det +1): the tool's x, y, z axes; z = K.
// The paper's eq. 10 writes the pose matrix with Paul's columns [n o a p] = [J I a P]: z along
// the outward normal a = −K. That matrix is [I J K] turned by π about (x + y)/√2 — the same
// brush placement with the tool's x/y labels swapped and z reversed. scrubplan uses [I J K] with
// z = K (into the skin) throughout (DESIGN.md); the RPY it reports are of that R.
//
// The flange (eq. 11–15): the tool frame coincides with the contact frame (ᴴT_P = I); the flange
// has the tool's orientation and sits behind the contact point along the brush axis,
//   base_p_flange = P − (d − δ)·K = P + (d − δ)·a,                              (eq. 15)
// with d the tool length (0.10 m, flange face to brush tip) and δ ∈ [0, 10 mm] the press depth
// (the brush tip is δ beyond the undeformed skin, inside the bristles' 10 mm compliance). As a
// transform: flange_T_tool = translation (0, 0, d − δ) (the paper's ᴱT_H, eq. 12, with d − δ for
// d), base_T_flange = base_T_tool · flange_T_tool⁻¹ (eq. 13–14). A general flange_T_tool (a
// calibrated, possibly tilted tool) is accepted too.
//
// The contour-angle threshold (eq. 18): along the samples P(0..m) of a scan line, the turning
// angle θ_i between P(i−1)P(i) and P(i)P(i+1), i = 1..m−1. The paper updates the tool orientation
// only where θ_i ≥ θ̄ (θ̄ = 5°) and otherwise keeps the previous one. plan_tool_frames() does
// that (OrientationMode::contour_threshold) or, instead, a zero-phase moving average of the
// sample frames (OrientationMode::smooth; half-window 0 = the exact frame at every sample). Both
// report the updates and the max tool-axis error: the angle between the commanded K and the
// sample's true −n. See docs/TOOL_FRAMES.md.
//
// Units: metres and radians. Degenerate input (zero, non-finite or parallel vectors) gives a
// FrameStatus, never NaN; violated preconditions (press depth out of range, a non-rigid
// base_T_camera, mismatched sizes) throw scrubplan::Error.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <type_traits>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/frames/pose.hpp"

namespace scrubplan {

/// Why a tool frame could not be built from a sample (ok when it could).
enum class FrameStatus {
  ok,
  non_finite_point,            ///< the contact point has a NaN/inf coordinate
  non_finite_normal,           ///< the normal has a NaN/inf component
  zero_normal,                 ///< |n| = 0 (or below the smallest normal number)
  non_finite_tangent,          ///< the tangent has a NaN/inf component
  zero_tangent,                ///< |t| = 0
  tangent_parallel_to_normal,  ///< |t⊥| ≤ min_tangent_sine·|t|: no direction for I
};

inline const char* to_string(FrameStatus s) {
  switch (s) {
    case FrameStatus::ok:
      return "ok";
    case FrameStatus::non_finite_point:
      return "non-finite point";
    case FrameStatus::non_finite_normal:
      return "non-finite normal";
    case FrameStatus::zero_normal:
      return "zero normal";
    case FrameStatus::non_finite_tangent:
      return "non-finite tangent";
    case FrameStatus::zero_tangent:
      return "zero tangent";
    case FrameStatus::tangent_parallel_to_normal:
      return "tangent parallel to the normal";
  }
  return "unknown";
}

/// The default limit on sin∠(t, K) below which the tangent is parallel to the normal:
/// √ε (1.5e-8 in double, 3.5e-4 in float). Above it, I is accurate to ε after two
/// Gram–Schmidt passes.
template <typename Scalar>
Scalar default_min_tangent_sine() {
  return std::sqrt(std::numeric_limits<Scalar>::epsilon());
}

/// The paper's contour-angle threshold θ̄ = 5° (eq. 18), in radians.
template <typename Scalar>
Scalar default_contour_threshold() {
  return Scalar(5 * EIGEN_PI / 180);
}

/// A tool frame: R = [I J K] (columns: tool x, y, z; z = K = −n, the brush axis). R is
/// frame_R_tool in the frame of the normal and tangent it was built from. When status is not
/// ok, R is the identity and means nothing.
template <typename Scalar>
struct ToolFrame {
  FrameStatus status = FrameStatus::ok;
  Eigen::Matrix3<Scalar> R = Eigen::Matrix3<Scalar>::Identity();

  bool ok() const { return status == FrameStatus::ok; }
  /// I: the tangent made orthogonal to K (tool x).
  Eigen::Vector3<Scalar> I() const { return R.col(0); }
  /// J = K × I (tool y).
  Eigen::Vector3<Scalar> J() const { return R.col(1); }
  /// K = −n (tool z, into the skin).
  Eigen::Vector3<Scalar> K() const { return R.col(2); }
};

namespace detail {

// n made unit, or a status. A normal whose squared norm is within 8ε of 1 is used as given, so
// that K = −n holds bit for bit for unit input; others are divided by their norm.
template <typename Scalar>
FrameStatus unit_normal(const Eigen::Vector3<Scalar>& n, Eigen::Vector3<Scalar>& out) {
  if (!n.allFinite()) {
    return FrameStatus::non_finite_normal;
  }
  const Scalar n2 = n.squaredNorm();
  if (!(n2 >= std::numeric_limits<Scalar>::min()) || !std::isfinite(n2)) {
    // Tiny or huge vectors (the squared norm under- or overflows): rescale before normalizing.
    const Scalar m = n.cwiseAbs().maxCoeff();
    if (m == Scalar(0)) {
      return FrameStatus::zero_normal;
    }
    out = (n / m).normalized();
    return FrameStatus::ok;
  }
  if (std::abs(n2 - Scalar(1)) <= Scalar(8) * std::numeric_limits<Scalar>::epsilon()) {
    out = n;
  } else {
    out = n / std::sqrt(n2);
  }
  return FrameStatus::ok;
}

}  // namespace detail

/// The tool frame from an outward skin normal `n` and a path tangent `t` (paper eq. 10):
/// K = −n̂, I = the normalized component of t orthogonal to K (two Gram–Schmidt passes),
/// J = K × I, R = [I J K] with det R = +1 and RᵀR = I to a few ε.
/// @param n  outward skin normal (toward the camera); need not be unit (a unit n gives K = −n
///           exactly); any frame, R is expressed in it.
/// @param t  path tangent (any length), same frame; its component along n is discarded.
/// @param min_tangent_sine  t is treated as parallel to n when |t⊥| ≤ min_tangent_sine·|t|.
/// @return the frame, or a status (non_finite_*, zero_*, tangent_parallel_to_normal) — never NaN.
/// Does not allocate or throw.
template <typename Scalar>
ToolFrame<Scalar> tool_frame(const Eigen::Vector3<Scalar>& n, const Eigen::Vector3<Scalar>& t,
                             Scalar min_tangent_sine = default_min_tangent_sine<Scalar>()) {
  ToolFrame<Scalar> f;
  Eigen::Vector3<Scalar> nh;
  f.status = detail::unit_normal<Scalar>(n, nh);
  if (f.status != FrameStatus::ok) {
    return f;
  }
  if (!t.allFinite()) {
    f.status = FrameStatus::non_finite_tangent;
    return f;
  }
  const Scalar tmax = t.cwiseAbs().maxCoeff();
  if (tmax == Scalar(0)) {
    f.status = FrameStatus::zero_tangent;
    return f;
  }
  const Eigen::Vector3<Scalar> K = -nh;
  const Eigen::Vector3<Scalar> ts = t / tmax;  // scaled: no overflow/underflow in the norms
  Eigen::Vector3<Scalar> tp = ts - ts.dot(K) * K;
  const Scalar tp_norm = tp.norm();
  if (!(tp_norm > min_tangent_sine * ts.norm())) {
    f.status = FrameStatus::tangent_parallel_to_normal;
    return f;
  }
  tp /= tp_norm;
  tp -= tp.dot(K) * K;  // second pass ("twice is enough"): I·K at round-off
  const Eigen::Vector3<Scalar> I = tp.normalized();
  f.R.col(0) = I;
  f.R.col(1) = K.cross(I);
  f.R.col(2) = K;
  return f;
}

/// The angle (rad, in [0, π]) between two non-zero vectors: atan2(|a × b|, a·b), accurate for
/// small and near-π angles alike (unlike the arccos of eq. 18). 0 if either vector is zero.
template <typename Scalar>
Scalar angle_between(const Eigen::Vector3<Scalar>& a, const Eigen::Vector3<Scalar>& b) {
  return detail::atan2(a.cross(b).norm(), a.dot(b));
}

/// Tool length and press depth (metres). Defaults: the scrubbing brush, d = 0.10 m, δ = 0.
template <typename Scalar>
struct ToolGeometry {
  Scalar tool_length = Scalar(0.10);  ///< d: flange face to brush tip along K, > 0
  Scalar press_depth = Scalar(0);     ///< δ: brush tip beyond the skin, in [0, max_press_depth]
  /// The brush's bristle compliance: 10 mm.
  static constexpr Scalar max_press_depth = Scalar(0.010);
};

namespace detail {

// Whether the rotation angle θ ∈ [0, π] of a_Rᵀ·b_R reaches θ̄ (given as cos θ̄, sin θ̄,
// θ̄ ∈ [0, π]) — Eigen::AngleAxis(a_Rᵀ·b_R).angle() ≥ θ̄ without trigonometry. With
// R = a_Rᵀ·b_R, 2 cos θ = tr R − 1 and 2 sin θ = |vee(R − Rᵀ)| (both read off the elementwise
// products of a_R and b_R, no matrix product); θ ≥ θ̄ ⟺ sin(θ − θ̄) ≥ 0 for θ, θ̄ ∈ [0, π],
// except at the ends, where that sign says nothing: θ̄ = 0 (sin θ̄ = 0, cos θ̄ > 0) holds always;
// θ̄ = π (sin θ̄ rounds to 0 or below, as sin(float(π)) does) only for cos θ = −1.
template <typename Scalar>
bool rotation_angle_at_least(const Eigen::Matrix3<Scalar>& a_R, const Eigen::Matrix3<Scalar>& b_R,
                             Scalar cos_bar, Scalar sin_bar) {
  // R(i, j) = a_R.col(i) · b_R.col(j).
  const auto r = [&](int i, int j) { return a_R.col(i).dot(b_R.col(j)); };
  const Scalar c2 = r(0, 0) + r(1, 1) + r(2, 2) - Scalar(1);
  if (!(sin_bar > Scalar(0))) return cos_bar > Scalar(0) || c2 <= Scalar(-2);
  const Eigen::Vector3<Scalar> v(r(2, 1) - r(1, 2), r(0, 2) - r(2, 0), r(1, 0) - r(0, 1));
  return v.norm() * cos_bar - c2 * sin_bar >= Scalar(0);
}

template <typename Scalar>
void require_geometry(const ToolGeometry<Scalar>& g, const char* who) {
  require(std::isfinite(g.tool_length) && g.tool_length > Scalar(0), who,
          ": tool length must be finite and > 0 m, got ", g.tool_length);
  require(g.press_depth >= Scalar(0) && g.press_depth <= ToolGeometry<Scalar>::max_press_depth, who,
          ": press depth must be in [0, ", ToolGeometry<Scalar>::max_press_depth,
          "] m (the brush compliance), got ", g.press_depth);
  require(g.press_depth < g.tool_length, who, ": press depth ", g.press_depth,
          " m must be below the tool length ", g.tool_length, " m");
}

template <typename Scalar>
void require_rigid(const Pose3<Scalar>& T, const char* who, const char* name) {
  if (!is_rigid<Scalar>(T)) {
    fail(who, ": ", name, " must be a rigid transform (rotation within ",
         rotation_tolerance<Scalar>(), ", finite translation), got linear part ", T.linear().row(0),
         "; ", T.linear().row(1), "; ", T.linear().row(2), " and translation ",
         T.translation().transpose());
  }
}

}  // namespace detail

/// flange_T_tool of the brush: no rotation, translation (0, 0, d − δ) along the flange z axis
/// (the paper's ᴱT_H of eq. 12, with the press depth; the tool frame's origin is the contact
/// point on the undeformed skin).
/// @throws Error if d ≤ 0, δ ∉ [0, 10 mm] or δ ≥ d.
template <typename Scalar>
Pose3<Scalar> flange_T_tool(const ToolGeometry<Scalar>& geometry) {
  detail::require_geometry(geometry, "flange_T_tool");
  Pose3<Scalar> T = Pose3<Scalar>::Identity();
  T.translation().z() = geometry.tool_length - geometry.press_depth;
  return T;
}

/// The flange origin behind a contact point: P − (d − δ)·K (paper eq. 15), K = base_R_tool.col(2).
/// Exactly the translation of flange_pose(make_pose(base_R_tool, P), flange_T_tool(geometry)).
/// @throws Error on a bad geometry (see flange_T_tool).
template <typename Scalar>
Eigen::Vector3<Scalar> flange_position(const Eigen::Vector3<Scalar>& base_p_contact,
                                       const Eigen::Matrix3<Scalar>& base_R_tool,
                                       const ToolGeometry<Scalar>& geometry) {
  detail::require_geometry(geometry, "flange_position");
  const Scalar offset = geometry.tool_length - geometry.press_depth;
  return base_p_contact - offset * base_R_tool.col(2);
}

/// base_T_flange = base_T_tool · flange_T_tool⁻¹ (paper eq. 13–14), for any rigid flange_T_tool.
/// Does not validate (hot path); see plan_tool_frames() for a validated whole-path call.
template <typename Scalar>
Pose3<Scalar> flange_pose(const Pose3<Scalar>& base_T_tool, const Pose3<Scalar>& flange_T_tool) {
  return base_T_tool * flange_T_tool.inverse(Eigen::Isometry);
}

/// a_p = a_T_b · b_p: a point (e.g. a camera-frame contact point) in frame a (e.g. the base,
/// with a_T_b = base_T_camera from the hand-eye calibration).
template <typename Scalar>
Eigen::Vector3<Scalar> transform_point(const Pose3<Scalar>& a_T_b,
                                       const Eigen::Vector3<Scalar>& b_p) {
  return a_T_b * b_p;
}

/// a_v = a_R_b · b_v: a direction (normal, tangent) in frame a; the translation does not act.
template <typename Scalar>
Eigen::Vector3<Scalar> transform_direction(const Pose3<Scalar>& a_T_b,
                                           const Eigen::Vector3<Scalar>& b_v) {
  return a_T_b.linear() * b_v;
}

/// a_R_tool = a_R_b · b_R_tool: a tool orientation in frame a.
template <typename Scalar>
Eigen::Matrix3<Scalar> transform_rotation(const Pose3<Scalar>& a_T_b,
                                          const Eigen::Matrix3<Scalar>& b_R_tool) {
  return a_T_b.linear() * b_R_tool;
}

/// a_T_tool = a_T_b · b_T_tool: a tool pose in frame a.
template <typename Scalar>
Pose3<Scalar> transform_pose(const Pose3<Scalar>& a_T_b, const Pose3<Scalar>& b_T_tool) {
  return a_T_b * b_T_tool;
}

// ---- whole scan lines ------------------------------------------------------------------------

/// How plan_tool_frames() chooses the commanded orientation along a path.
enum class OrientationMode {
  /// The paper (eq. 18): the sample's own frame where the turning angle θ_i ≥ θ̄, else the
  /// previous commanded orientation. The first sample with a valid frame sets the initial
  /// orientation (earlier samples take it too); the last sample, which has no θ, keeps it.
  contour_threshold,
  /// The paper's θ̄ applied to what the tool must follow: the orientation is set to the sample's
  /// own frame where it differs from the held orientation by a rotation of at least θ̄, else
  /// held. The commanded tool axis is then never more than θ̄ from −n (where n is valid), and
  /// the updates are as sparse as the surface allows. (contour_threshold, the literal eq. 18,
  /// compares consecutive chords: along a smoothly curving line sampled every few millimetres
  /// they turn far less than θ̄, so it rarely updates and the error grows with the bend.)
  deviation_threshold,
  /// A zero-phase moving average of the sample frames: at sample i the chordal mean (sign-aligned
  /// quaternion average, normalized) of the valid frames i−k..i+k, k = min(w, i, m−i), w =
  /// smooth_half_window. Symmetric at every sample (no lag, the ends are not smoothed), exact for
  /// frames turning at a constant rate about a fixed axis; w = 0 commands each sample's exact
  /// frame (K = −n, zero tool-axis error).
  smooth,
};

inline const char* to_string(OrientationMode m) {
  switch (m) {
    case OrientationMode::contour_threshold:
      return "contour-threshold";
    case OrientationMode::deviation_threshold:
      return "deviation-threshold";
    case OrientationMode::smooth:
      return "smooth";
  }
  return "unknown";
}

/// Options of plan_tool_frames().
template <typename Scalar>
struct PathFrameOptions {
  OrientationMode mode = OrientationMode::contour_threshold;
  /// θ̄ of eq. 18 (rad, in [0, π]); contour_threshold only. 0 updates at every interior sample.
  Scalar contour_threshold = default_contour_threshold<Scalar>();
  /// w of OrientationMode::smooth (samples, ≥ 0).
  int smooth_half_window = 3;
  /// See tool_frame().
  Scalar min_tangent_sine = default_min_tangent_sine<Scalar>();
  /// The tool in the flange frame (rigid); default: the brush, d = 0.10 m, δ = 0.
  Pose3<Scalar> flange_T_tool = scrubplan::flange_T_tool(ToolGeometry<Scalar>{});
  /// RPY of each sample nearest to the previous sample's (rotation_to_rpy_near) instead of the
  /// canonical ranges of rotation_to_rpy().
  bool continuous_rpy = false;
};

/// One sample of a planned scan line; every vector in the base frame (the frame of base_T_input).
template <typename Scalar>
struct PathSample {
  /// The sample's own frame, from its point, normal and tangent (ok or why not).
  FrameStatus status = FrameStatus::ok;
  /// A commanded pose exists: the point is finite and some sample of the line has a valid frame
  /// (and, after trim_to_reach(), the arm reaches it). When false the fields below are
  /// zero/identity, or the pose the arm could not reach.
  bool has_pose = false;
  /// The commanded orientation was set at this sample (its own frame, or a new average) rather
  /// than held from the previous sample.
  bool orientation_updated = false;
  /// θ_i of eq. 18 (rad); 0 at the ends and where a neighbour is missing or coincident.
  Scalar turning_angle = Scalar(0);
  /// Angle (rad) between the commanded K and −n of this sample; 0 when the normal is invalid.
  Scalar axis_error = Scalar(0);
  /// Contact point (m) and the unit normal used (zero when invalid).
  Eigen::Vector3<Scalar> point = Eigen::Vector3<Scalar>::Zero();
  Eigen::Vector3<Scalar> normal = Eigen::Vector3<Scalar>::Zero();
  /// The commanded tool pose: rotation [I J K] (z = K) and origin at the contact point.
  Pose3<Scalar> base_T_tool = Pose3<Scalar>::Identity();
  /// base_T_tool · flange_T_tool⁻¹ (eq. 14).
  Pose3<Scalar> base_T_flange = Pose3<Scalar>::Identity();
  /// (roll, pitch, yaw) of base_T_tool's rotation, R = Rz·Ry·Rx (eq. 16–17).
  Eigen::Vector3<Scalar> tool_rpy = Eigen::Vector3<Scalar>::Zero();

  /// The flange origin (m): the fx, fy, fz of a trajectory row.
  Eigen::Vector3<Scalar> flange_position() const { return base_T_flange.translation(); }
};

/// Counts and worst case over a planned scan line.
template <typename Scalar>
struct PathReport {
  std::size_t samples = 0;            ///< input samples
  std::size_t with_pose = 0;          ///< samples with a commanded pose
  std::size_t updates = 0;            ///< samples where the orientation was set (incl. the first)
  std::size_t held = 0;               ///< samples that kept the previous orientation
  std::size_t degenerate = 0;         ///< samples whose own frame failed (status ≠ ok)
  std::size_t out_of_reach = 0;       ///< posed samples trimmed off by trim_to_reach()
  Scalar max_axis_error = Scalar(0);  ///< max over samples of axis_error (rad)
  std::size_t max_axis_error_index = 0;  ///< where it occurs
  Scalar max_turning_angle = Scalar(0);  ///< max θ_i (rad)
};

/// A planned scan line: one PathSample per input sample, and the report.
template <typename Scalar>
struct PathFrames {
  std::vector<PathSample<Scalar>> samples;
  PathReport<Scalar> report;
  /// Every sample has a pose.
  bool ok() const { return report.with_pose == report.samples; }
};

namespace detail {

template <typename Scalar>
Eigen::Quaternion<Scalar> quaternion_of(const Eigen::Matrix3<Scalar>& R) {
  return Eigen::Quaternion<Scalar>(R).normalized();
}

// plan_tool_frames()'s preconditions (see there): 3 × N inputs of one N, a rigid base_T_input
// and flange_T_tool, θ̄ ∈ [0, π], half-window ≥ 0, min_tangent_sine ∈ [0, 1).
// @throws Error otherwise.
template <typename DP, typename DT, typename DN>
void require_path_inputs(const Eigen::MatrixBase<DP>& points, const Eigen::MatrixBase<DT>& tangents,
                         const Eigen::MatrixBase<DN>& normals,
                         const PathFrameOptions<typename DP::Scalar>& options,
                         const Pose3<typename DP::Scalar>& base_T_input) {
  using Scalar = typename DP::Scalar;
  require(points.rows() == 3 && tangents.rows() == 3 && normals.rows() == 3,
          "plan_tool_frames: points, tangents and normals must have 3 rows, got ", points.rows(),
          ", ", tangents.rows(), ", ", normals.rows());
  require(points.cols() == tangents.cols() && points.cols() == normals.cols(),
          "plan_tool_frames: points, tangents and normals must have the same number of "
          "columns, got ",
          points.cols(), ", ", tangents.cols(), ", ", normals.cols());
  require_rigid(base_T_input, "plan_tool_frames", "base_T_input");
  require_rigid(options.flange_T_tool, "plan_tool_frames", "options.flange_T_tool");
  require(options.contour_threshold >= Scalar(0) && options.contour_threshold <= Scalar(EIGEN_PI),
          "plan_tool_frames: contour threshold must be in [0, pi] rad, got ",
          options.contour_threshold);
  require(options.smooth_half_window >= 0,
          "plan_tool_frames: smooth half-window must be >= 0, got ", options.smooth_half_window);
  require(options.min_tangent_sine >= Scalar(0) && options.min_tangent_sine < Scalar(1),
          "plan_tool_frames: min tangent sine must be in [0, 1), got ", options.min_tangent_sine);
}

// The per-sample scratch of plan_tool_frames(): each sample's own frame (identity where it has
// none), whether its point is finite, the first sample with a frame (−1: none); then the
// commanded orientation, whether it was set at the sample, and whether it is the sample's own
// frame exactly (so that its axis error is 0).
template <typename Scalar>
struct PathScratch {
  std::vector<Eigen::Matrix3<Scalar>> own;
  std::vector<bool> point_ok;
  std::ptrdiff_t first_valid = -1;
  std::vector<Eigen::Matrix3<Scalar>> commanded;
  std::vector<bool> updated, own_frame;
};

// The samples' own frames in the base frame: out.samples' point, status and unit normal (a
// valid normal with a bad tangent still measures the axis error), out.report.degenerate, and
// w.own, w.point_ok, w.first_valid. Samples with a non-finite point get only their status.
template <typename DP, typename DT, typename DN, typename Scalar = typename DP::Scalar>
void own_frames(const Eigen::MatrixBase<DP>& points, const Eigen::MatrixBase<DT>& tangents,
                const Eigen::MatrixBase<DN>& normals, const PathFrameOptions<Scalar>& options,
                const Pose3<Scalar>& base_T_input, PathFrames<Scalar>& out,
                PathScratch<Scalar>& w) {
  using Vec = Eigen::Vector3<Scalar>;
  using Mat = Eigen::Matrix3<Scalar>;
  const std::size_t n = out.samples.size();
  w.own.assign(n, Mat::Identity());
  w.point_ok.assign(n, false);
  const Mat base_R_input = base_T_input.linear();
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<Eigen::Index>(i);
    PathSample<Scalar>& s = out.samples[i];
    const Vec p(points.col(c));
    if (!p.allFinite()) {
      s.status = FrameStatus::non_finite_point;
      ++out.report.degenerate;
      continue;
    }
    w.point_ok[i] = true;
    s.point = base_T_input * p;
    const Vec nb = base_R_input * Vec(normals.col(c));
    const Vec tb = base_R_input * Vec(tangents.col(c));
    const ToolFrame<Scalar> f = tool_frame<Scalar>(nb, tb, options.min_tangent_sine);
    s.status = f.status;
    if (f.ok()) {
      w.own[i] = f.R;
      s.normal = -f.K();
      if (w.first_valid < 0) {
        w.first_valid = static_cast<std::ptrdiff_t>(i);
      }
    } else {
      ++out.report.degenerate;
      Vec nh;
      if (unit_normal<Scalar>(nb, nh) == FrameStatus::ok) {
        s.normal = nh;  // a valid normal with a bad tangent still measures the axis error
      }
    }
  }
}

// The turning angles θ_i (eq. 18) between P(i−1)P(i) and P(i)P(i+1) into out.samples and
// out.report.max_turning_angle; 0 where a neighbour is missing or coincident, and at the ends.
template <typename Scalar>
void turning_angles(PathFrames<Scalar>& out, const std::vector<bool>& point_ok) {
  using Vec = Eigen::Vector3<Scalar>;
  const std::size_t n = out.samples.size();
  for (std::size_t i = 1; i + 1 < n; ++i) {
    if (!point_ok[i - 1] || !point_ok[i] || !point_ok[i + 1]) {
      continue;
    }
    const Vec a = out.samples[i].point - out.samples[i - 1].point;
    const Vec b = out.samples[i + 1].point - out.samples[i].point;
    if (a.cwiseAbs().maxCoeff() == Scalar(0) || b.cwiseAbs().maxCoeff() == Scalar(0)) {
      continue;
    }
    const Scalar theta = angle_between<Scalar>(a, b);
    out.samples[i].turning_angle = theta;
    out.report.max_turning_angle = std::max(out.report.max_turning_angle, theta);
  }
}

// The commanded orientations of contour_threshold and deviation_threshold (see
// OrientationMode) into w.commanded, w.updated, w.own_frame. @pre w.first_valid ≥ 0.
template <typename Scalar>
void threshold_orientations(const PathFrameOptions<Scalar>& options, const PathFrames<Scalar>& out,
                            PathScratch<Scalar>& w) {
  using Mat = Eigen::Matrix3<Scalar>;
  const std::size_t n = out.samples.size();
  const bool deviation = options.mode == OrientationMode::deviation_threshold;
  const Scalar cos_bar = std::cos(options.contour_threshold),
               sin_bar = std::sin(options.contour_threshold);
  Mat held = w.own[static_cast<std::size_t>(w.first_valid)];
  for (std::size_t i = 0; i < n; ++i) {
    if (!w.point_ok[i]) {
      continue;
    }
    const bool valid = out.samples[i].status == FrameStatus::ok;
    const bool first = static_cast<std::ptrdiff_t>(i) == w.first_valid;
    // Interior samples only (the last has no θ); θ̄ = 0 updates every one (θ_i ≥ 0).
    // deviation_threshold: the rotation angle θ from the held orientation to the own frame,
    // θ ≥ θ̄ tested without trigonometry (rotation_angle_at_least).
    const bool turn =
        deviation ? valid && rotation_angle_at_least<Scalar>(held, w.own[i], cos_bar, sin_bar)
                  : i > 0 && i + 1 < n && out.samples[i].turning_angle >= options.contour_threshold;
    if (valid && (first || turn)) {
      held = w.own[i];
      w.updated[i] = w.own_frame[i] = true;
    }
    w.commanded[i] = held;
  }
}

// The commanded orientations of OrientationMode::smooth (see there) into w.commanded,
// w.updated, w.own_frame. @pre w.first_valid ≥ 0.
template <typename Scalar>
void smoothed_orientations(const PathFrameOptions<Scalar>& options, const PathFrames<Scalar>& out,
                           PathScratch<Scalar>& w) {
  using Mat = Eigen::Matrix3<Scalar>;
  using V4 = Eigen::Matrix<Scalar, 4, 1>;
  const std::size_t n = out.samples.size();
  const auto hw = static_cast<std::size_t>(options.smooth_half_window);
  std::vector<Eigen::Quaternion<Scalar>> q(hw > 0 ? n : 0);
  for (std::size_t i = 0; i < q.size(); ++i) {
    if (out.samples[i].status == FrameStatus::ok) {
      q[i] = quaternion_of<Scalar>(w.own[i]);
    }
  }
  Mat held = w.own[static_cast<std::size_t>(w.first_valid)];
  for (std::size_t i = 0; i < n; ++i) {
    if (!w.point_ok[i]) {
      continue;
    }
    const std::size_t k = std::min({hw, i, n - 1 - i});
    if (k == 0) {  // a window of one sample: its exact frame (K = −n bit for bit) or held
      if (out.samples[i].status == FrameStatus::ok) {
        held = w.own[i];
        w.updated[i] = w.own_frame[i] = true;
      }
      w.commanded[i] = held;
      continue;
    }
    V4 sum = V4::Zero();
    V4 ref = V4::Zero();
    std::size_t count = 0;
    for (std::size_t j = i - k; j <= i + k; ++j) {
      if (out.samples[j].status != FrameStatus::ok) {
        continue;
      }
      V4 v = q[j].coeffs();
      if (count == 0) {
        ref = out.samples[i].status == FrameStatus::ok ? q[i].coeffs() : v;
      }
      if (v.dot(ref) < Scalar(0)) {
        v = -v;
      }
      sum += v;
      ++count;
    }
    const Scalar sn = sum.norm();
    if (count > 0 && sn > Scalar(0)) {
      Eigen::Quaternion<Scalar> avg;
      avg.coeffs() = sum / sn;
      held = avg.toRotationMatrix();
      w.updated[i] = true;
    }
    w.commanded[i] = held;
  }
}

// The samples' commanded poses from w.commanded: base_T_tool, base_T_flange, the RPY (the
// commanded rotations are orthonormal by construction: unchecked), the axis errors, and the
// report's counts and worst axis error. Samples with a non-finite point get none.
template <typename Scalar>
void commanded_poses(const PathFrameOptions<Scalar>& options, const PathScratch<Scalar>& w,
                     PathFrames<Scalar>& out) {
  using Vec = Eigen::Vector3<Scalar>;
  const std::size_t n = out.samples.size();
  const Pose3<Scalar> tool_T_flange = options.flange_T_tool.inverse(Eigen::Isometry);
  bool have_prev_rpy = false;
  Vec prev_rpy = Vec::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    if (!w.point_ok[i]) {
      continue;
    }
    PathSample<Scalar>& s = out.samples[i];
    s.has_pose = true;
    ++out.report.with_pose;
    s.orientation_updated = w.updated[i];
    if (w.updated[i]) {
      ++out.report.updates;
    } else {
      ++out.report.held;
    }
    s.base_T_tool = Pose3<Scalar>::Identity();
    s.base_T_tool.linear() = w.commanded[i];
    s.base_T_tool.translation() = s.point;
    s.base_T_flange = s.base_T_tool * tool_T_flange;  // flange_pose(), the inverse once
    s.tool_rpy = options.continuous_rpy && have_prev_rpy
                     ? rotation_to_rpy_near<Scalar>(w.commanded[i], prev_rpy)
                     : rotation_to_rpy_unchecked<Scalar>(w.commanded[i]);
    prev_rpy = s.tool_rpy;
    have_prev_rpy = true;
    if (s.normal.cwiseAbs().maxCoeff() > Scalar(0)) {
      // Its own frame: K = −n bit for bit, an error of exactly 0.
      s.axis_error = w.own_frame[i]
                         ? Scalar(0)
                         : angle_between<Scalar>(Vec(w.commanded[i].col(2)), Vec(-s.normal));
      if (s.axis_error > out.report.max_axis_error) {
        out.report.max_axis_error = s.axis_error;
        out.report.max_axis_error_index = i;
      }
    }
  }
}

}  // namespace detail

/// Tool frames, flange poses and RPY along one scan line (paper eq. 10–18).
///
/// Sample i is (points.col(i), tangents.col(i), normals.col(i)), all in the input frame (the
/// camera frame, say); base_T_input maps them to the base frame first (points by the full
/// transform, tangents and normals by its rotation), and every output is in the base frame.
/// Each sample's own frame is tool_frame(n_i, t_i); the commanded orientation follows
/// options.mode (see OrientationMode); the commanded K is the commanded rotation's z column,
/// the flange pose is base_T_tool · flange_T_tool⁻¹. Samples with a non-finite point get no
/// pose; samples with a bad normal or tangent keep the orientation held (or averaged) from their
/// neighbours and report their status.
/// @param points    3×N contact points (m).
/// @param tangents  3×N path tangents (any length; e.g. ArcSample::tangent).
/// @param normals   3×N outward skin normals (toward the camera; normalized if not unit).
/// @param options   mode, θ̄, smoothing window, flange_T_tool.
/// @param base_T_input  rigid; identity when the input is already in the base frame.
/// @throws Error if the column counts differ, base_T_input or options.flange_T_tool is not
/// rigid, θ̄ ∉ [0, π], the half-window is negative or min_tangent_sine ∉ [0, 1).
/// Allocates the result (one PathSample per sample) and O(N) scratch (the own frames; in smooth
/// mode with w > 0 also N quaternions).
template <typename DP, typename DT, typename DN>
PathFrames<typename DP::Scalar> plan_tool_frames(
    const Eigen::MatrixBase<DP>& points, const Eigen::MatrixBase<DT>& tangents,
    const Eigen::MatrixBase<DN>& normals, const PathFrameOptions<typename DP::Scalar>& options = {},
    const Pose3<typename DP::Scalar>& base_T_input = Pose3<typename DP::Scalar>::Identity()) {
  using Scalar = typename DP::Scalar;
  using Mat = Eigen::Matrix3<Scalar>;
  static_assert(DP::RowsAtCompileTime == 3 || DP::RowsAtCompileTime == Eigen::Dynamic,
                "points must be 3×N");
  static_assert(std::is_same<Scalar, typename DT::Scalar>::value &&
                    std::is_same<Scalar, typename DN::Scalar>::value,
                "points, tangents and normals must have the same scalar type");
  detail::require_path_inputs(points, tangents, normals, options, base_T_input);

  const std::size_t n = static_cast<std::size_t>(points.cols());
  PathFrames<Scalar> out;
  out.report.samples = n;
  out.samples.resize(n);
  detail::PathScratch<Scalar> w;
  detail::own_frames(points, tangents, normals, options, base_T_input, out, w);
  detail::turning_angles(out, w.point_ok);
  if (w.first_valid < 0) {
    return out;  // no sample has a frame: no poses at all
  }
  w.commanded.assign(n, Mat::Identity());
  w.updated.assign(n, false);
  w.own_frame.assign(n, false);
  if (options.mode == OrientationMode::contour_threshold ||
      options.mode == OrientationMode::deviation_threshold) {
    detail::threshold_orientations(options, out, w);
  } else {
    detail::smoothed_orientations(options, out, w);
  }
  detail::commanded_poses(options, w, out);
  return out;
}

/// plan_tool_frames() on std::vector samples (viewed in place, not copied).
template <typename Scalar>
PathFrames<Scalar> plan_tool_frames(const std::vector<Eigen::Vector3<Scalar>>& points,
                                    const std::vector<Eigen::Vector3<Scalar>>& tangents,
                                    const std::vector<Eigen::Vector3<Scalar>>& normals,
                                    const PathFrameOptions<Scalar>& options = {},
                                    const Pose3<Scalar>& base_T_input = Pose3<Scalar>::Identity()) {
  using Map = Eigen::Map<const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>>;
  const auto cols = [](const std::vector<Eigen::Vector3<Scalar>>& v) {
    return static_cast<Eigen::Index>(v.size());
  };
  const Scalar* none = nullptr;
  return plan_tool_frames(Map(points.empty() ? none : points.front().data(), 3, cols(points)),
                          Map(tangents.empty() ? none : tangents.front().data(), 3, cols(tangents)),
                          Map(normals.empty() ? none : normals.front().data(), 3, cols(normals)),
                          options, base_T_input);
}

/// The flange pose of sample `s` (its orientation) with the brush tip `press` beyond the contact
/// point along the tool axis K (m; negative: above the skin, e.g. −standoff), for a tool of
/// `tool_length` (flange to brush tip, m): base_T_flange with its origin at point − (d − press)·K.
template <typename Scalar>
Pose3<Scalar> at_press(const PathSample<Scalar>& s, Scalar press, Scalar tool_length) {
  Pose3<Scalar> p = s.base_T_flange;
  const Eigen::Vector3<Scalar> K = s.base_T_tool.linear().col(2);
  p.translation() = s.point - (tool_length - press) * K;
  return p;
}

}  // namespace scrubplan
