// scrubplan/arm/kinematics.hpp — serial chains of revolute joints: forward kinematics, the
// geometric Jacobian and a damped-least-squares inverse (paper eq. 14–15, Γ and Γ⁻¹ for a generic
// arm).
//
// A chain is a list of revolute joints. Joint i turns link i−1 into link i:
//
//     link(i−1)_T_link(i) = origin_i · Rot(axis_i, q_i)
//
// with `origin_i` the fixed pose of joint i's frame in the previous link's frame (at q_i = 0) and
// `axis_i` a unit vector in the joint frame (which, once turned, is the child link's frame). This
// is the URDF form (<origin xyz rpy> + <axis>). A modified-DH (Craig) row
//
//     link(i−1)_T_link(i) = RotX(α_{i−1}) · TransX(a_{i−1}) · RotZ(θ_i) · TransZ(d_i),
//     θ_i = q_i + offset_i        ("model angle = joint angle + offset")
//
// becomes origin_i = RotX(α)·TransX(a)·RotZ(offset)·TransZ(d), axis_i = z (RotZ and TransZ
// commute), so both descriptions share one FK. After the last joint a fixed `last_T_flange`
// (URDF fixed joints, a flange plate) gives the flange: base_T_flange = Π link(i−1)_T_link(i) ·
// last_T_flange. Link 0 is the base.
//
// The geometric Jacobian J (6×N) maps joint speeds to the flange twist in the BASE frame,
// LINEAR ON TOP:  [v; ω] = J·q̇, v = velocity of the flange origin (m/s), ω = angular velocity
// (rad/s). Column i = [z_i × (p_flange − p_i); z_i], with z_i the joint axis and p_i a point on
// it (the joint frame's origin), both in base coordinates.
//
// Units: metres, radians, rad/s. Misuse (wrong joint count, non-finite joints, a non-unit axis,
// lower > upper) throws scrubplan::Error; non-convergence of the inverse is a status.
// forward() and jacobian_into() neither allocate nor throw beyond the size check once sized.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/frames/pose.hpp"

namespace scrubplan {

/// One modified-DH (Craig) row: α_{i−1} (rad), a_{i−1} (m), d_i (m), θ offset_i (rad).
template <typename Scalar>
struct MdhRow {
  Scalar alpha = 0;
  Scalar a = 0;
  Scalar d = 0;
  Scalar offset = 0;
};

/// Position limits (rad) and the maximum speed (rad/s) of a revolute joint. A continuous joint
/// has lower = −∞, upper = +∞; max_speed = +∞ means "no bound known".
template <typename Scalar>
struct JointLimits {
  Scalar lower = -std::numeric_limits<Scalar>::infinity();
  Scalar upper = std::numeric_limits<Scalar>::infinity();
  Scalar max_speed = std::numeric_limits<Scalar>::infinity();
};

/// A revolute joint of a serial chain (see the file comment).
template <typename Scalar>
struct RevoluteJoint {
  std::string name;
  /// Previous link frame → this joint's frame at q = 0.
  Pose3<Scalar> parent_T_joint = Pose3<Scalar>::Identity();
  /// Unit rotation axis in the joint frame.
  Eigen::Vector3<Scalar> axis = Eigen::Vector3<Scalar>::UnitZ();
  JointLimits<Scalar> limits;
};

namespace detail {

// R ← R·Rot(axis, q) with (c, s) = (cos q, sin q); kind 0: +z, 1: −z, 2: general axis.
template <typename Scalar>
void rotate_about(Eigen::Matrix3<Scalar>& R, int kind, const Eigen::Vector3<Scalar>& axis, Scalar c,
                  Scalar s) {
  if (kind == 2) {
    // Rodrigues: Rot(k, q) = c·I + s·[k]× + (1 − c)·k·kᵀ.
    Eigen::Matrix3<Scalar> K;
    K << 0, -axis.z(), axis.y(), axis.z(), 0, -axis.x(), -axis.y(), axis.x(), 0;
    const Eigen::Matrix3<Scalar> rot =
        c * Eigen::Matrix3<Scalar>::Identity() + s * K + (Scalar(1) - c) * axis * axis.transpose();
    R = R * rot;
    return;
  }
  if (kind == 1) s = -s;
  const Eigen::Vector3<Scalar> x = R.col(0), y = R.col(1);
  R.col(0) = c * x + s * y;
  R.col(1) = c * y - s * x;
}

// 2·atan2-free rotation vector (axis·angle) of a rotation matrix, accurate near 0 and π.
template <typename Scalar>
Eigen::Vector3<Scalar> rotation_log(const Eigen::Matrix3<Scalar>& R) {
  Eigen::Quaternion<Scalar> q(R);
  if (q.w() < Scalar(0)) q.coeffs() = -q.coeffs();
  const Scalar n = q.vec().norm();
  if (n == Scalar(0)) return Eigen::Vector3<Scalar>::Zero();
  return (Scalar(2) * std::atan2(n, q.w()) / n) * q.vec();
}

}  // namespace detail

/// The angle (rad, [0, π]) of the rotation a_Rᵀ·b_R, in the atan2 form
/// atan2(|vee(M − Mᵀ)|/2, (tr M − 1)/2): accurate at 1e-16 rad (acos of the trace is not, and
/// KDL's diff() rounds errors below ~1e-6 rad to 0).
template <typename Scalar>
Scalar rotation_angle_between(const Eigen::Matrix3<Scalar>& a_R,
                              const Eigen::Matrix3<Scalar>& b_R) {
  const Eigen::Matrix3<Scalar> M = a_R.transpose() * b_R;
  const Eigen::Vector3<Scalar> v(M(2, 1) - M(1, 2), M(0, 2) - M(2, 0), M(1, 0) - M(0, 1));
  return std::atan2(v.norm() / Scalar(2), (M.trace() - Scalar(1)) / Scalar(2));
}

/// Position error (m) and rotation error (rad, rotation_angle_between) between two poses.
template <typename Scalar>
std::pair<Scalar, Scalar> pose_error(const Pose3<Scalar>& a, const Pose3<Scalar>& b) {
  return {(a.translation() - b.translation()).norm(),
          rotation_angle_between<Scalar>(a.linear(), b.linear())};
}

/// A serial chain of revolute joints from the base link to the flange (see the file comment).
/// Invariants (checked at construction): unit axes (normalized if within 1e-6 of unit, else an
/// Error), rigid origins, lower ≤ upper, max_speed > 0.
template <typename Scalar>
class SerialChain {
 public:
  using Joints = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Jacobian = Eigen::Matrix<Scalar, 6, Eigen::Dynamic>;

  SerialChain() = default;

  /// A chain from explicit joints; `last_T_flange` is the fixed pose of the flange in the last
  /// link's frame. Link names are for reporting only (base link, then one per joint's child).
  /// @throws Error on a violated invariant (the joint's name in the message).
  explicit SerialChain(std::vector<RevoluteJoint<Scalar>> joints,
                       const Pose3<Scalar>& last_T_flange = Pose3<Scalar>::Identity(),
                       std::string base_link = "base", std::string flange_link = "flange")
      : joints_(std::move(joints)),
        last_T_flange_(last_T_flange),
        base_link_(std::move(base_link)),
        flange_link_(std::move(flange_link)) {
    kinds_.reserve(joints_.size());
    const Scalar unit_tol = Scalar(1e-6);
    for (std::size_t i = 0; i < joints_.size(); ++i) {
      RevoluteJoint<Scalar>& j = joints_[i];
      const Scalar n = j.axis.norm();
      detail::require(j.axis.allFinite() && std::abs(n - Scalar(1)) <= unit_tol,
                      "SerialChain: joint ", i, " '", j.name, "': axis must be unit, got ",
                      j.axis.transpose());
      j.axis /= n;
      detail::require(is_rigid<Scalar>(j.parent_T_joint), "SerialChain: joint ", i, " '", j.name,
                      "': origin is not a rigid pose");
      detail::require(!(j.limits.lower > j.limits.upper) && !std::isnan(j.limits.lower) &&
                          !std::isnan(j.limits.upper),
                      "SerialChain: joint ", i, " '", j.name, "': lower limit ", j.limits.lower,
                      " above upper ", j.limits.upper);
      detail::require(j.limits.max_speed > Scalar(0), "SerialChain: joint ", i, " '", j.name,
                      "': max_speed must be > 0, got ", j.limits.max_speed);
      const Scalar exact = std::numeric_limits<Scalar>::epsilon() * 4;
      if ((j.axis - Eigen::Vector3<Scalar>::UnitZ()).cwiseAbs().maxCoeff() <= exact) {
        j.axis = Eigen::Vector3<Scalar>::UnitZ();
        kinds_.push_back(0);
      } else if ((j.axis + Eigen::Vector3<Scalar>::UnitZ()).cwiseAbs().maxCoeff() <= exact) {
        j.axis = -Eigen::Vector3<Scalar>::UnitZ();
        kinds_.push_back(1);
      } else {
        kinds_.push_back(2);
      }
    }
    detail::require(is_rigid<Scalar>(last_T_flange_), "SerialChain: last_T_flange is not rigid");
  }

  /// A chain from modified-DH rows (one per joint) and limits (same count).
  /// @throws Error if the counts differ or a value is not finite.
  static SerialChain from_mdh(const std::vector<MdhRow<Scalar>>& rows,
                              const std::vector<JointLimits<Scalar>>& limits,
                              const Pose3<Scalar>& last_T_flange = Pose3<Scalar>::Identity()) {
    detail::require(rows.size() == limits.size(), "SerialChain::from_mdh: ", rows.size(),
                    " rows but ", limits.size(), " limits");
    std::vector<RevoluteJoint<Scalar>> joints(rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const MdhRow<Scalar>& r = rows[i];
      detail::require(std::isfinite(r.alpha) && std::isfinite(r.a) && std::isfinite(r.d) &&
                          std::isfinite(r.offset),
                      "SerialChain::from_mdh: row ", i, " is not finite");
      Pose3<Scalar> T = Pose3<Scalar>::Identity();
      T.linear() = rot_x<Scalar>(r.alpha) * rot_z<Scalar>(r.offset);
      T.translation() = Eigen::Vector3<Scalar>(r.a, 0, 0) + T.linear().col(2) * r.d;
      joints[i].name = "joint" + std::to_string(i + 1);
      joints[i].parent_T_joint = T;
      joints[i].limits = limits[i];
    }
    return SerialChain(std::move(joints), last_T_flange);
  }

  /// Number of joints.
  int dof() const { return static_cast<int>(joints_.size()); }
  const std::vector<RevoluteJoint<Scalar>>& joints() const { return joints_; }
  const Pose3<Scalar>& last_T_flange() const { return last_T_flange_; }
  const std::string& base_link() const { return base_link_; }
  const std::string& flange_link() const { return flange_link_; }

  Joints lower() const {
    return collect([](const JointLimits<Scalar>& l) { return l.lower; });
  }
  Joints upper() const {
    return collect([](const JointLimits<Scalar>& l) { return l.upper; });
  }
  Joints max_speed() const {
    return collect([](const JointLimits<Scalar>& l) { return l.max_speed; });
  }

  /// True when every joint is within [lower − tol, upper + tol].
  template <typename D>
  bool within_limits(const Eigen::MatrixBase<D>& q, Scalar tol = Scalar(0)) const {
    require_size(q, "within_limits");
    for (int i = 0; i < dof(); ++i) {
      const JointLimits<Scalar>& l = joints_[std::size_t(i)].limits;
      if (!(q[i] >= l.lower - tol && q[i] <= l.upper + tol)) return false;
    }
    return true;
  }

  /// base_T_flange at joint angles `q` (rad, dof() entries). Does not allocate.
  /// @throws Error if q has the wrong size or a non-finite entry.
  template <typename D>
  Pose3<Scalar> forward(const Eigen::MatrixBase<D>& q) const {
    require_size(q, "forward");
    Eigen::Matrix3<Scalar> R = Eigen::Matrix3<Scalar>::Identity();
    Eigen::Vector3<Scalar> p = Eigen::Vector3<Scalar>::Zero();
    for (int i = 0; i < dof(); ++i) step(i, q[i], R, p);
    return finish(R, p);
  }

  /// base_T_link for links 1..dof() (entry i−1 = link i, the child of joint i), then the flange
  /// (entry dof()). Allocates the returned vector.
  template <typename D>
  std::vector<Pose3<Scalar>> forward_links(const Eigen::MatrixBase<D>& q) const {
    require_size(q, "forward_links");
    std::vector<Pose3<Scalar>> out;
    out.reserve(joints_.size() + 1);
    Eigen::Matrix3<Scalar> R = Eigen::Matrix3<Scalar>::Identity();
    Eigen::Vector3<Scalar> p = Eigen::Vector3<Scalar>::Zero();
    for (int i = 0; i < dof(); ++i) {
      step(i, q[i], R, p);
      Pose3<Scalar> T = Pose3<Scalar>::Identity();
      T.linear() = R;
      T.translation() = p;
      out.push_back(T);
    }
    out.push_back(finish(R, p));
    return out;
  }

  /// The geometric Jacobian (6×dof, base frame, linear rows 0–2 on top, angular rows 3–5) of
  /// the flange origin, written into J (a 6×dof matrix, fixed or dynamic; not resized), and
  /// base_T_flange returned. Does not allocate.
  template <typename D, typename DJ>
  Pose3<Scalar> jacobian_into(const Eigen::MatrixBase<D>& q, Eigen::MatrixBase<DJ>& J) const {
    require_size(q, "jacobian");
    detail::require(J.rows() == 6 && J.cols() == dof(), "SerialChain::jacobian: J is ", J.rows(),
                    "x", J.cols(), ", need 6x", dof());
    Eigen::Matrix3<Scalar> R = Eigen::Matrix3<Scalar>::Identity();
    Eigen::Vector3<Scalar> p = Eigen::Vector3<Scalar>::Zero();
    for (int i = 0; i < dof(); ++i) {
      step(i, q[i], R, p);
      // Axis and a point on it (the joint origin, unchanged by the joint's own rotation).
      J.template block<3, 1>(3, i) = R * joints_[std::size_t(i)].axis;
      J.template block<3, 1>(0, i) = p;
    }
    const Pose3<Scalar> T = finish(R, p);
    for (int i = 0; i < dof(); ++i) {
      const Eigen::Vector3<Scalar> z = J.template block<3, 1>(3, i);
      const Eigen::Vector3<Scalar> r = T.translation() - J.template block<3, 1>(0, i);
      J.template block<3, 1>(0, i) = z.cross(r);
    }
    return T;
  }

  /// The geometric Jacobian (see jacobian_into). Allocates the result.
  template <typename D>
  Jacobian jacobian(const Eigen::MatrixBase<D>& q) const {
    Jacobian J(6, dof());
    jacobian_into(q, J);
    return J;
  }

  /// The same chain in another scalar type.
  template <typename Other>
  SerialChain<Other> cast() const {
    std::vector<RevoluteJoint<Other>> js;
    for (const RevoluteJoint<Scalar>& j : joints_) {
      RevoluteJoint<Other> o;
      o.name = j.name;
      o.parent_T_joint = j.parent_T_joint.template cast<Other>();
      o.axis = j.axis.template cast<Other>().normalized();
      o.limits = {Other(j.limits.lower), Other(j.limits.upper), Other(j.limits.max_speed)};
      js.push_back(o);
    }
    return SerialChain<Other>(std::move(js), last_T_flange_.template cast<Other>(), base_link_,
                              flange_link_);
  }

 private:
  template <typename D>
  void require_size(const Eigen::MatrixBase<D>& q, const char* who) const {
    detail::require(q.size() == dof(), "SerialChain::", who, ": ", q.size(), " joint values for ",
                    dof(), " joints");
    detail::require(q.allFinite(), "SerialChain::", who, ": joint values must be finite, got ",
                    q.transpose());
  }

  template <typename F>
  Joints collect(F f) const {
    Joints v(dof());
    for (int i = 0; i < dof(); ++i) v[i] = f(joints_[std::size_t(i)].limits);
    return v;
  }

  // (R, p) ← (R, p) · origin_i · Rot(axis_i, q).
  void step(int i, Scalar q, Eigen::Matrix3<Scalar>& R, Eigen::Vector3<Scalar>& p) const {
    const RevoluteJoint<Scalar>& j = joints_[std::size_t(i)];
    p += R * j.parent_T_joint.translation();
    R = R * j.parent_T_joint.linear();
    detail::rotate_about<Scalar>(R, kinds_[std::size_t(i)], j.axis, std::cos(q), std::sin(q));
  }

  Pose3<Scalar> finish(const Eigen::Matrix3<Scalar>& R, const Eigen::Vector3<Scalar>& p) const {
    Pose3<Scalar> T = Pose3<Scalar>::Identity();
    T.linear() = R * last_T_flange_.linear();
    T.translation() = p + R * last_T_flange_.translation();
    return T;
  }

  std::vector<RevoluteJoint<Scalar>> joints_;
  std::vector<int> kinds_;
  Pose3<Scalar> last_T_flange_ = Pose3<Scalar>::Identity();
  std::string base_link_ = "base";
  std::string flange_link_ = "flange";
};

using SerialChaind = SerialChain<double>;
using SerialChainf = SerialChain<float>;

// ---- damped least squares ----------------------------------------------------------------------

/// Outcome of inverse_dls().
enum class DlsStatus {
  converged,      ///< pose error within both tolerances
  not_converged,  ///< iterations exhausted (or no progress possible) above the tolerances
};

inline const char* to_string(DlsStatus s) {
  return s == DlsStatus::converged ? "converged" : "not converged";
}

/// Options of inverse_dls().
template <typename Scalar>
struct DlsOptions {
  int max_iterations = 200;
  /// Stop when |Δp| ≤ position_tolerance (m) and the rotation angle ≤ rotation_tolerance (rad).
  Scalar position_tolerance = Scalar(1e-10);
  Scalar rotation_tolerance = Scalar(1e-10);
  /// Initial damping λ (the step solves (JJᵀ + λ²I)·y = e, Δq = Jᵀy); adapted per iteration
  /// (÷2 after a step that lowers the error, ×4 after one that does not).
  Scalar damping = Scalar(1e-3);
  /// Largest change of any joint in one iteration (rad).
  Scalar max_step = Scalar(0.3);
  /// Weight of the rotation error (m per rad) against the position error.
  Scalar rotation_weight = Scalar(0.3);
};

/// Result of inverse_dls(): the status, the last iterate (always within the limits), the
/// iterations used and the final errors (m, rad).
template <typename Scalar>
struct DlsResult {
  DlsStatus status = DlsStatus::not_converged;
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> q;
  int iterations = 0;
  Scalar position_error = std::numeric_limits<Scalar>::infinity();
  Scalar rotation_error = std::numeric_limits<Scalar>::infinity();
  bool ok() const { return status == DlsStatus::converged; }
};

/// Damped-least-squares (Levenberg–Marquardt) inverse kinematics for any chain: joint angles
/// q with chain.forward(q) ≈ base_T_flange, starting from `seed` (the previous solution along a
/// path). Each iterate is projected onto the joint limits, so the result never leaves them (a
/// seed outside is clamped first). Non-convergence (an unreachable pose, a limit in the way, a
/// local minimum) is DlsStatus::not_converged with the best iterate, never NaN.
/// Allocates a few small matrices per call.
/// @throws Error if the seed has the wrong size or is not finite, or the pose is not rigid.
template <typename Scalar, typename D>
DlsResult<Scalar> inverse_dls(const SerialChain<Scalar>& chain, const Pose3<Scalar>& base_T_flange,
                              const Eigen::MatrixBase<D>& seed,
                              const DlsOptions<Scalar>& options = {}) {
  detail::require(is_rigid<Scalar>(base_T_flange), "inverse_dls: target pose is not rigid");
  detail::require(seed.size() == chain.dof() && seed.allFinite(), "inverse_dls: seed must be ",
                  chain.dof(), " finite values, got ", seed.transpose());
  using Vec = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Vec6 = Eigen::Matrix<Scalar, 6, 1>;
  const Vec lo = chain.lower(), hi = chain.upper();
  const auto clamp = [&](Vec& q) {
    for (int i = 0; i < q.size(); ++i) q[i] = std::min(std::max(q[i], lo[i]), hi[i]);
  };
  const Scalar w = options.rotation_weight;
  const auto error = [&](const Pose3<Scalar>& T) {
    Vec6 e;
    e.template head<3>() = base_T_flange.translation() - T.translation();
    e.template tail<3>() =
        w * detail::rotation_log<Scalar>(base_T_flange.linear() * T.linear().transpose());
    return e;
  };
  DlsResult<Scalar> r;
  r.q = seed;
  clamp(r.q);
  typename SerialChain<Scalar>::Jacobian J(6, chain.dof());
  Pose3<Scalar> T = chain.jacobian_into(r.q, J);
  Vec6 e = error(T);
  Scalar lambda = options.damping;
  const auto record = [&](const Pose3<Scalar>& Tq) {
    const auto pe = pose_error<Scalar>(Tq, base_T_flange);
    r.position_error = pe.first;
    r.rotation_error = pe.second;
    return r.position_error <= options.position_tolerance &&
           r.rotation_error <= options.rotation_tolerance;
  };
  if (record(T)) {
    r.status = DlsStatus::converged;
    return r;
  }
  Scalar e2 = e.squaredNorm();
  for (r.iterations = 1; r.iterations <= options.max_iterations; ++r.iterations) {
    // Rotation rows carry the weight w: scale J's angular rows to match e.
    Eigen::Matrix<Scalar, 6, Eigen::Dynamic> Jw = J;
    Jw.template bottomRows<3>() *= w;
    Eigen::Matrix<Scalar, 6, 6> A = Jw * Jw.transpose();
    A.diagonal().array() += lambda * lambda;
    Vec dq = Jw.transpose() * A.ldlt().solve(e);
    const Scalar biggest = dq.cwiseAbs().maxCoeff();
    if (biggest > options.max_step) dq *= options.max_step / biggest;
    Vec q_new = r.q + dq;
    clamp(q_new);
    const Pose3<Scalar> T_new = chain.forward(q_new);
    const Vec6 e_new = error(T_new);
    const Scalar e2_new = e_new.squaredNorm();
    if (e2_new < e2) {
      r.q = q_new;
      e = e_new;
      e2 = e2_new;
      T = chain.jacobian_into(r.q, J);
      lambda = std::max(lambda / Scalar(2), Scalar(1e-9));
      if (record(T)) {
        r.status = DlsStatus::converged;
        return r;
      }
    } else {
      lambda *= Scalar(4);
      if (lambda > Scalar(1e6)) break;  // no step lowers the error: stuck
    }
  }
  r.iterations = std::min(r.iterations, options.max_iterations);
  record(T);
  return r;
}

}  // namespace scrubplan
