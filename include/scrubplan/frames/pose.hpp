// scrubplan/frames/pose.hpp — rotations, roll-pitch-yaw angles and rigid poses (paper §4.2, eq.
// 16–17), and the SO(3) kit: hat map, exponential, logarithm, angle, nearest rotation.
//
// The RM-65 controller, like the paper, writes an orientation as roll-pitch-yaw angles with
//
//     R = Rz(yaw) · Ry(pitch) · Rx(roll)                                        (eq. 16)
//
// (ZYX intrinsic Euler angles = XYZ extrinsic: the frame is turned about the fixed base X by roll,
// then about the fixed base Y by pitch, then about the fixed base Z by yaw). The inverse map is
// the paper's eq. 17, written with the columns n, o, a of R = [n o a] (n = R.col(0), …):
//
//     yaw   = atan2(n_y, n_x)
//     pitch = atan2(−n_z, n_x·cos yaw + n_y·sin yaw)
//     roll  = atan2(a_x·sin yaw − a_y·cos yaw, o_y·cos yaw − o_x·sin yaw)
//
// This form is backward stable: it reconstructs R to round-off even arbitrarily close to the
// gimbal lock |pitch| = π/2, because roll is computed from R given the yaw actually chosen. At
// the lock itself (n_x = n_y = 0, detected as hypot(n_x, n_y) ≤ 8ε) only roll − yaw (pitch =
// +π/2) or roll + yaw (pitch = −π/2) is defined; eq. 17 would then take yaw = atan2(±0, ±0),
// whose value depends on the signs of zeros. scrubplan's choice, documented in
// docs/TOOL_FRAMES.md: **at the lock roll = 0**, pitch = ±π/2 exactly, yaw = atan2(−o_x, o_y),
// which reconstructs R to ≤ 16ε. rotation_to_rpy_near() instead splits the angle to stay close to
// a reference triple (for continuous angle sequences along a path).
//
// Ranges of rotation_to_rpy(): roll, yaw ∈ [−π, π], pitch ∈ [−π/2, π/2].
// All angles are radians, positions metres. Poses are Eigen::Transform<Scalar, 3, Isometry>
// named a_T_b (maps b-frame coordinates to a-frame coordinates).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>

#include "scrubplan/error.hpp"
#include "scrubplan/frames/detail/atan2.hpp"
#include "scrubplan/math.hpp"

namespace scrubplan {

/// A rigid pose a_T_b (rotation + translation).
template <typename Scalar>
using Pose3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
using Pose3d = Pose3<double>;
using Pose3f = Pose3<float>;
/// A pose as (x, y, z, roll, pitch, yaw): metres and radians, the RM-65 `pose` layout.
template <typename Scalar>
using XyzRpy = Eigen::Matrix<Scalar, 6, 1>;

/// The tolerance used to decide that a matrix is a rotation: max |RᵀR − I| ≤ √ε
/// (1.5e-8 in double, 3.5e-4 in float).
template <typename Scalar>
Scalar rotation_tolerance() {
  return std::sqrt(std::numeric_limits<Scalar>::epsilon());
}

/// True when `R` is finite, orthonormal within `tol` (max-abs element of RᵀR − I) and det R > 0.
template <typename Scalar>
bool is_rotation(const Eigen::Matrix3<Scalar>& R, Scalar tol = rotation_tolerance<Scalar>()) {
  if (!R.allFinite()) {
    return false;
  }
  // RᵀR − I is symmetric: its diagonal and upper triangle, the column dot products; the
  // determinant as the triple product c0 · (c1 × c2).
  const auto c0 = R.col(0), c1 = R.col(1), c2 = R.col(2);
  const Scalar err =
      std::max({std::abs(c0.squaredNorm() - Scalar(1)), std::abs(c1.squaredNorm() - Scalar(1)),
                std::abs(c2.squaredNorm() - Scalar(1)), std::abs(c0.dot(c1)), std::abs(c0.dot(c2)),
                std::abs(c1.dot(c2))});
  return err <= tol && c0.dot(c1.cross(c2)) > Scalar(0);
}

/// True when the pose's linear part is a rotation (is_rotation) and its translation is finite.
template <typename Scalar>
bool is_rigid(const Pose3<Scalar>& a_T_b, Scalar tol = rotation_tolerance<Scalar>()) {
  return is_rotation<Scalar>(a_T_b.linear(), tol) && a_T_b.translation().allFinite();
}

/// Rotation about x by `angle` (rad): [[1,0,0],[0,c,−s],[0,s,c]].
template <typename Scalar>
Eigen::Matrix3<Scalar> rot_x(Scalar angle) {
  const Scalar c = std::cos(angle), s = std::sin(angle);
  Eigen::Matrix3<Scalar> R;
  R << 1, 0, 0, 0, c, -s, 0, s, c;
  return R;
}

/// Rotation about y by `angle` (rad): [[c,0,s],[0,1,0],[−s,0,c]].
template <typename Scalar>
Eigen::Matrix3<Scalar> rot_y(Scalar angle) {
  const Scalar c = std::cos(angle), s = std::sin(angle);
  Eigen::Matrix3<Scalar> R;
  R << c, 0, s, 0, 1, 0, -s, 0, c;
  return R;
}

/// Rotation about z by `angle` (rad): [[c,−s,0],[s,c,0],[0,0,1]].
template <typename Scalar>
Eigen::Matrix3<Scalar> rot_z(Scalar angle) {
  const Scalar c = std::cos(angle), s = std::sin(angle);
  Eigen::Matrix3<Scalar> R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

/// R = Rz(yaw)·Ry(pitch)·Rx(roll) (paper eq. 16; RM-65 `pose` orientation). Angles in radians,
/// any finite value. Written out in closed form (no matrix products).
/// @throws Error if an angle is not finite.
template <typename Scalar>
Eigen::Matrix3<Scalar> rpy_to_rotation(Scalar roll, Scalar pitch, Scalar yaw) {
  detail::require(std::isfinite(roll) && std::isfinite(pitch) && std::isfinite(yaw),
                  "rpy_to_rotation: angles must be finite, got roll ", roll, ", pitch ", pitch,
                  ", yaw ", yaw);
  const Scalar cr = std::cos(roll), sr = std::sin(roll);
  const Scalar cp = std::cos(pitch), sp = std::sin(pitch);
  const Scalar cy = std::cos(yaw), sy = std::sin(yaw);
  Eigen::Matrix3<Scalar> R;
  R << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,  //
      sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,   //
      -sp, cp * sr, cp * cr;
  return R;
}

/// rpy_to_rotation() of a (roll, pitch, yaw) vector.
template <typename Scalar>
Eigen::Matrix3<Scalar> rpy_to_rotation(const Eigen::Vector3<Scalar>& rpy) {
  return rpy_to_rotation<Scalar>(rpy.x(), rpy.y(), rpy.z());
}

namespace detail {

// hypot(n_x, n_y) at or below this is the gimbal lock (n = R.col(0)).
template <typename Scalar>
Scalar gimbal_lock_threshold() {
  return Scalar(8) * std::numeric_limits<Scalar>::epsilon();
}

template <typename Scalar>
void require_rotation(const Eigen::Matrix3<Scalar>& R, const char* who) {
  if (!is_rotation<Scalar>(R)) {
    const Scalar err =
        R.allFinite()
            ? (R.transpose() * R - Eigen::Matrix3<Scalar>::Identity()).cwiseAbs().maxCoeff()
            : std::numeric_limits<Scalar>::quiet_NaN();
    fail(who, ": not a rotation matrix (max |R^T R - I| = ", err, ", det = ", R.determinant(),
         ", tolerance ", rotation_tolerance<Scalar>(), "): ", R.row(0), "; ", R.row(1), "; ",
         R.row(2));
  }
}

// The nearest value to `ref` among angle + 2πk.
template <typename Scalar>
Scalar unwrap_near(Scalar angle, Scalar ref) {
  const Scalar two_pi = Scalar(2 * EIGEN_PI);
  return angle + two_pi * std::round((ref - angle) / two_pi);
}

// angle wrapped to [−π, π].
template <typename Scalar>
Scalar wrap_pi(Scalar angle) {
  return std::remainder(angle, Scalar(2 * EIGEN_PI));
}

}  // namespace detail

/// True when R is at the gimbal lock of the ZYX angles, |pitch| = π/2: hypot(R₀₀, R₁₀) ≤ 8ε.
template <typename Scalar>
bool is_gimbal_lock(const Eigen::Matrix3<Scalar>& R) {
  // √(x² + y²) rather than std::hypot (several times slower; the entries are at most 1).
  return std::sqrt(R(0, 0) * R(0, 0) + R(1, 0) * R(1, 0)) <=
         detail::gimbal_lock_threshold<Scalar>();
}

namespace detail {

// rotation_to_rpy() without the rotation check, for frames built orthonormal (the planner's).
template <typename Scalar>
Eigen::Vector3<Scalar> rotation_to_rpy_unchecked(const Eigen::Matrix3<Scalar>& R) {
  const Scalar horizontal = std::sqrt(R(0, 0) * R(0, 0) + R(1, 0) * R(1, 0));  // |cos pitch|
  if (horizontal <= detail::gimbal_lock_threshold<Scalar>()) {
    const Scalar half_pi = Scalar(EIGEN_PI / 2);
    return Eigen::Vector3<Scalar>(Scalar(0), R(2, 0) < Scalar(0) ? half_pi : -half_pi,
                                  detail::atan2(-R(0, 1), R(1, 1)));
  }
  const Scalar yaw = detail::atan2(R(1, 0), R(0, 0));
  // cos yaw, sin yaw without trigonometry: (n_x, n_y) / hypot(n_x, n_y).
  const Scalar cy = R(0, 0) / horizontal, sy = R(1, 0) / horizontal;
  // Pitch and roll (independent of each other) two at a time, each bit for bit atan2's.
  Scalar pitch, roll;
  detail::atan2_pair<Scalar>(-R(2, 0), R(0, 0) * cy + R(1, 0) * sy, R(0, 2) * sy - R(1, 2) * cy,
                             R(1, 1) * cy - R(0, 1) * sy, pitch, roll);
  return Eigen::Vector3<Scalar>(roll, pitch, yaw);
}

}  // namespace detail

/// (roll, pitch, yaw) with R = Rz(yaw)·Ry(pitch)·Rx(roll): the paper's eq. 17.
/// Away from the lock, the solution with pitch ∈ (−π/2, π/2) (the other one is roll + π,
/// π − pitch, yaw + π). At the gimbal lock (is_gimbal_lock) roll = 0, pitch = ±π/2 exactly and
/// yaw = atan2(−R₀₁, R₁₁). rpy_to_rotation() of the result reproduces R to round-off everywhere
/// (≤ 16ε per element at the lock).
/// @pre R is a rotation (is_rotation: orthonormal within √ε, det > 0).
/// @throws Error if R is not a rotation.
template <typename Scalar>
Eigen::Vector3<Scalar> rotation_to_rpy(const Eigen::Matrix3<Scalar>& R) {
  detail::require_rotation<Scalar>(R, "rotation_to_rpy");
  return detail::rotation_to_rpy_unchecked<Scalar>(R);
}

/// The (roll, pitch, yaw) of R nearest to `reference` (sum of squared differences), for
/// continuous angle sequences along a path: of the two solutions of eq. 17, each angle shifted
/// by the multiple of 2π nearest to the reference. At the gimbal lock, where only roll ∓ yaw is
/// defined, the split closest to the reference's (roll, yaw). The result is not range-limited.
/// @pre R is a rotation; `reference` finite.
/// @throws Error if R is not a rotation or the reference is not finite.
template <typename Scalar>
Eigen::Vector3<Scalar> rotation_to_rpy_near(const Eigen::Matrix3<Scalar>& R,
                                            const Eigen::Vector3<Scalar>& reference) {
  detail::require(reference.allFinite(), "rotation_to_rpy_near: reference must be finite, got ",
                  reference.transpose());
  const Eigen::Vector3<Scalar> a = rotation_to_rpy<Scalar>(R);
  const Scalar pi = Scalar(EIGEN_PI);
  if (is_gimbal_lock<Scalar>(R)) {
    // pitch = +π/2: R depends on δ = roll − yaw only; pitch = −π/2: on σ = roll + yaw.
    // Minimize |roll − r₀|² + |yaw − y₀|² on that line: move both by half the gap.
    const bool up = a.y() > Scalar(0);
    const Scalar combined = up ? a.x() - a.z() : a.x() + a.z();
    const Scalar ref_combined = up ? reference.x() - reference.z() : reference.x() + reference.z();
    const Scalar gap = detail::wrap_pi(combined - ref_combined);
    const Scalar roll = reference.x() + gap / 2;
    const Scalar yaw = up ? reference.z() - gap / 2 : reference.z() + gap / 2;
    return Eigen::Vector3<Scalar>(roll, detail::unwrap_near(a.y(), reference.y()), yaw);
  }
  const Eigen::Vector3<Scalar> b(a.x() + pi, pi - a.y(), a.z() + pi);
  Eigen::Vector3<Scalar> best = a;
  Scalar best_d = std::numeric_limits<Scalar>::infinity();
  for (const Eigen::Vector3<Scalar>& c : {a, b}) {
    Eigen::Vector3<Scalar> u;
    for (int k = 0; k < 3; ++k) {
      u[k] = detail::unwrap_near(c[k], reference[k]);
    }
    const Scalar d = (u - reference).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = u;
    }
  }
  return best;
}

// ---- SO(3): the hat map, exponential and logarithm, angle, nearest rotation -------------------
//
// The rotation vector ω = θ·axis (θ = |ω| rad) of a rotation R = Exp(ω) = exp([ω]×); Log is its
// inverse with θ ∈ [0, π]. The kit of the hand-eye calibration (frames/hand_eye.hpp): the
// refinement's retraction R ← R·Exp(φ) and its Jacobians, the residual angles, the chordal means.

/// The hat map [v]×: skew(v)·w = v × w, [[0, −v_z, v_y], [v_z, 0, −v_x], [−v_y, v_x, 0]].
template <typename Scalar>
Eigen::Matrix3<Scalar> skew(const Eigen::Vector3<Scalar>& v) {
  Eigen::Matrix3<Scalar> S;
  S << Scalar(0), -v.z(), v.y(), v.z(), Scalar(0), -v.x(), -v.y(), v.x(), Scalar(0);
  return S;
}

/// The rotation angle of R in [0, π], atan2 form: accurate at small angles, unlike acos.
/// @pre R is a rotation.
template <typename Scalar>
Scalar rotation_angle(const Eigen::Matrix3<Scalar>& R) {
  const Eigen::Vector3<Scalar> v(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  return std::atan2(v.norm() / Scalar(2), (R.trace() - Scalar(1)) / Scalar(2));
}

/// Log map of SO(3): the rotation vector θ·axis of R, θ ∈ [0, π] (via Eigen's quaternion route,
/// 2·atan2(|v|, |w|), accurate at small angles). @pre R is a rotation.
template <typename Scalar>
Eigen::Vector3<Scalar> so3_log(const Eigen::Matrix3<Scalar>& R) {
  const Eigen::AngleAxis<Scalar> aa(R);
  return aa.angle() * aa.axis();
}

/// Exp map of SO(3): the rotation by |w| rad about w / |w| (the identity for w = 0).
template <typename Scalar>
Eigen::Matrix3<Scalar> so3_exp(const Eigen::Vector3<Scalar>& w) {
  const Scalar theta = w.norm();
  if (theta == Scalar(0)) return Eigen::Matrix3<Scalar>::Identity();
  return Eigen::AngleAxis<Scalar>(theta, w / theta).toRotationMatrix();
}

/// The inverse right Jacobian of SO(3): Log(Exp(r)·Exp(δ)) = r + Jr⁻¹(r)·δ + O(δ²),
/// Jr⁻¹(r) = I + [r]×/2 + c·[r]×², c = 1/θ² − (1 + cos θ)/(2 θ sin θ) (its series below 0.01 rad).
/// @pre |r| < π.
template <typename Scalar>
Eigen::Matrix3<Scalar> so3_right_jacobian_inverse(const Eigen::Vector3<Scalar>& r) {
  const Scalar theta = r.norm();
  const Eigen::Matrix3<Scalar> S = skew<Scalar>(r);
  Scalar c;  // coefficient of S²: 1/θ² − (1 + cos θ)/(2 θ sin θ) → 1/12 + θ²/720
  if (theta < Scalar(1e-2)) {
    c = Scalar(1) / Scalar(12) + theta * theta / Scalar(720);
  } else {
    c = Scalar(1) / (theta * theta) -
        (Scalar(1) + std::cos(theta)) / (Scalar(2) * theta * std::sin(theta));
  }
  return Eigen::Matrix3<Scalar>::Identity() + S / Scalar(2) + c * S * S;
}

/// The rotation nearest to M in the Frobenius norm, U·diag(1, 1, det(UVᵀ))·Vᵀ from the SVD
/// M = U Σ Vᵀ (the polar factor with a det = +1 guard); M need not be invertible.
template <typename Scalar>
Eigen::Matrix3<Scalar> nearest_rotation(const Eigen::Matrix3<Scalar>& M) {
  const Eigen::JacobiSVD<Eigen::Matrix3<Scalar>> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3<Scalar> U = svd.matrixU();
  const Eigen::Matrix3<Scalar> V = svd.matrixV();
  if ((U * V.transpose()).determinant() < Scalar(0)) U.col(2) = -U.col(2);
  return U * V.transpose();
}

// ---- rigid poses ------------------------------------------------------------------------------

namespace detail {

// make_pose() without the checks, for rotations built orthonormal (nearest_rotation's, a
// pose's transpose).
template <typename Scalar>
Pose3<Scalar> pose_unchecked(const Eigen::Matrix3<Scalar>& a_R_b,
                             const Eigen::Vector3<Scalar>& a_p_b) {
  Pose3<Scalar> T = Pose3<Scalar>::Identity();
  T.linear() = a_R_b;
  T.translation() = a_p_b;
  return T;
}

}  // namespace detail

/// The pose a_T_b with rotation `a_R_b` and translation `a_p_b` (metres).
/// @pre a_R_b is a rotation (is_rotation); a_p_b finite.
/// @throws Error otherwise.
template <typename Scalar>
Pose3<Scalar> make_pose(const Eigen::Matrix3<Scalar>& a_R_b, const Eigen::Vector3<Scalar>& a_p_b) {
  detail::require_rotation<Scalar>(a_R_b, "make_pose");
  detail::require(a_p_b.allFinite(), "make_pose: translation must be finite, got ",
                  a_p_b.transpose());
  return detail::pose_unchecked<Scalar>(a_R_b, a_p_b);
}

/// The inverse b_T_a of a rigid pose a_T_b: rotation Rᵀ, translation −Rᵀ·t. (No check; the
/// same as a_T_b.inverse(Eigen::Isometry) up to rounding.)
template <typename Scalar>
Pose3<Scalar> inverse_pose(const Pose3<Scalar>& a_T_b) {
  return detail::pose_unchecked<Scalar>(a_T_b.linear().transpose(),
                                        -(a_T_b.linear().transpose() * a_T_b.translation()));
}

/// The pose with translation (x, y, z) (metres) and rotation Rz(yaw)·Ry(pitch)·Rx(roll)
/// (radians): an RM-65 `pose` in SI units.
/// @throws Error if a value is not finite.
template <typename Scalar>
Pose3<Scalar> pose_from_xyz_rpy(Scalar x, Scalar y, Scalar z, Scalar roll, Scalar pitch,
                                Scalar yaw) {
  return make_pose<Scalar>(rpy_to_rotation<Scalar>(roll, pitch, yaw),
                           Eigen::Vector3<Scalar>(x, y, z));
}

/// pose_from_xyz_rpy() of a 6-vector (x, y, z, roll, pitch, yaw).
template <typename Scalar>
Pose3<Scalar> pose_from_xyz_rpy(const XyzRpy<Scalar>& v) {
  return pose_from_xyz_rpy<Scalar>(v[0], v[1], v[2], v[3], v[4], v[5]);
}

/// (x, y, z, roll, pitch, yaw) of a pose: translation and rotation_to_rpy() of the rotation.
/// @pre the pose is rigid. @throws Error otherwise.
template <typename Scalar>
XyzRpy<Scalar> pose_to_xyz_rpy(const Pose3<Scalar>& a_T_b) {
  detail::require(a_T_b.translation().allFinite(),
                  "pose_to_xyz_rpy: translation must be finite, got ",
                  a_T_b.translation().transpose());
  XyzRpy<Scalar> v;
  v.template head<3>() = a_T_b.translation();
  v.template tail<3>() = rotation_to_rpy<Scalar>(a_T_b.linear());
  return v;
}

}  // namespace scrubplan
