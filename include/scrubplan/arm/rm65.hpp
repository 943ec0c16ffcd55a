// scrubplan/arm/rm65.hpp — the RealMan RM-65 arm: built-in models, fast forward kinematics, the
// closed-form inverse (all 8 branches) and continuous branch selection along a path (paper
// eq. 14–15: Γ⁻¹ from the flange pose to joint angles; Fig. 13: smooth joint curves).
//
// Model (modified DH, Craig; DOCS RM65OntologyParameters, see docs/KINEMATICS.md):
//
//   i | α_{i−1} | a_{i−1} | d_i   | offset_i        θ_i = q_i + offset_i (model = joint + offset)
//   1 |    0    |   0     | d1    |   0             d1 = 0.2405 m, a2 = 0.256 m, d4 = 0.210 m,
//   2 |  +90°   |   0     |  0    | +90°            d6 = 0.144 m (RM-65-B) or 0.1725 m (RM-65-6F)
//   3 |    0    |   a2    |  0    | +90°
//   4 |  +90°   |   0     | d4    |   0
//   5 |  −90°   |   0     |  0    |   0
//   6 |  +90°   |   0     | d6    |   0
//
// Base frame = URDF base_link (mounting face), flange = URDF link_6 / MDH frame 6. At q = 0 the
// arm stands straight up, flange at (0, 0, d1 + a2 + d4 + d6) with R = Rz(π).
//
// Closed form (Pieper; spherical wrist, J2 ∥ J3, no shoulder/elbow offsets):
//   wrist centre C = p − d6·z6; in the plane of J1, u = ±ρ (ρ = hypot(Cx, Cy)), h = Cz − d1:
//     u = a2·cos θ2 + d4·sin(θ2 + θ3),   h = a2·sin θ2 − d4·cos(θ2 + θ3)
//   so cos q3 = (u² + h² − a2² − d4²)/(2·a2·d4) and θ2 = atan2(h, u) − atan2(d4 sin q3, a2 + d4 cos
//   q3) (one atan2 of the difference angle, θ2's cosine and sine with it: θ2 + θ3's come from the
//   angle sum, no further trigonometry); the wrist: M = (R03·RotX(90°))ᵀ·R06 = Rz(q4)·Ry(q5)·Rz(q6)
//   (a ZYZ triple).
// Branch number b = shoulder + 2·elbow + 4·wrist with
//   shoulder = 1 when u = +ρ (θ1 = atan2(Cy, Cx)), 0 when u = −ρ (θ1 = atan2(−Cy, −Cx): the
//              side the arm leans to for q2 > 0 at q1 = 0, where every FACTS.md test pose lies);
//   elbow    = 1 when q3 < 0, 0 when q3 ≥ 0;
//   wrist    = 1 when q5 < 0, 0 when q5 ≥ 0.
// Singular configurations (flags in IkSolution::singular; the free split is defined):
//   shoulder: C within `singular_tolerance` (m) of the J1 axis — q1 is taken from the reference;
//   elbow:    |sin q3| ≤ tolerance (arm stretched, q3 = 0) — q3 = 0 exactly, both elbow branches
//   equal; wrist:    |sin q5| ≤ tolerance (J4 ∥ J6) — q4 is taken from the reference, q6 carries
//   the rest.
// The pose error introduced by a forced split is at most the tolerance (m or rad).
//
// Joint limits and speeds: the datasheet (FACTS.md §1.3): ±178°, ±130°, ±135°, ±178°, ±128°,
// ±360°; 180, 180, 225, 225, 225, 225 °/s. Each solution is moved by multiples of 2π, joint by
// joint, to the value inside the limits nearest to the reference (J6 has two such values);
// `within_limits` says whether that was possible for all six joints.
//
// Units: metres, radians, seconds. A pose that is not rigid is misuse (scrubplan::Error); an
// unreachable pose is IkStatus::unreachable, never NaN. inverse() does not allocate.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "scrubplan/arm/kinematics.hpp"
#include "scrubplan/error.hpp"
#include "scrubplan/frames/detail/atan2.hpp"
#include "scrubplan/frames/pose.hpp"

namespace scrubplan::rm65 {

/// Six joint angles (rad) or speeds (rad/s).
template <typename Scalar>
using Joints = Eigen::Matrix<Scalar, 6, 1>;
using Jointsd = Joints<double>;

namespace detail {
template <typename T>
struct identity {
  using type = T;
};
}  // namespace detail

/// Joints<Scalar> as a parameter that does not take part in deduction (Scalar comes from the
/// Model), so that expressions such as Joints<double>::Zero() can be passed.
template <typename Scalar>
using JointsIn = typename detail::identity<Joints<Scalar>>::type;

/// An RM-65 variant: link lengths, limits, speeds, and the same arm as a generic SerialChain.
template <typename Scalar>
class Model {
 public:
  /// @param d1, a2, d4, d6  the MDH lengths (m), > 0.
  /// @param lower, upper    joint limits (rad), lower < upper.
  /// @param max_speed       joint speed limits (rad/s), > 0.
  /// @throws Error on a violated precondition.
  Model(std::string name, Scalar d1, Scalar a2, Scalar d4, Scalar d6, const Joints<Scalar>& lower,
        const Joints<Scalar>& upper, const Joints<Scalar>& max_speed)
      : name_(std::move(name)),
        d1_(d1),
        a2_(a2),
        d4_(d4),
        d6_(d6),
        lower_(lower),
        upper_(upper),
        max_speed_(max_speed) {
    scrubplan::detail::require(
        d1 > 0 && a2 > 0 && d4 > 0 && d6 > 0 && std::isfinite(d1 + a2 + d4 + d6),
        "rm65::Model: lengths must be finite and > 0, got d1 ", d1, ", a2 ", a2, ", d4 ", d4,
        ", d6 ", d6);
    scrubplan::detail::require(
        lower.allFinite() && upper.allFinite() && (lower.array() < upper.array()).all(),
        "rm65::Model: need finite lower < upper, got ", lower.transpose(), " / ",
        upper.transpose());
    scrubplan::detail::require((max_speed.array() > Scalar(0)).all(),
                               "rm65::Model: max speeds must be > 0, got ", max_speed.transpose());
    const Scalar h = Scalar(EIGEN_PI / 2);
    mdh_ = {
        {{0, 0, d1, 0}, {h, 0, 0, h}, {0, a2, 0, h}, {h, 0, d4, 0}, {-h, 0, 0, 0}, {h, 0, d6, 0}}};
    std::vector<JointLimits<Scalar>> limits(6);
    for (int i = 0; i < 6; ++i) limits[std::size_t(i)] = {lower[i], upper[i], max_speed[i]};
    chain_ = SerialChain<Scalar>::from_mdh({mdh_.begin(), mdh_.end()}, limits);
  }

  const std::string& name() const { return name_; }
  Scalar d1() const { return d1_; }
  Scalar a2() const { return a2_; }
  Scalar d4() const { return d4_; }
  Scalar d6() const { return d6_; }
  const Joints<Scalar>& lower() const { return lower_; }
  const Joints<Scalar>& upper() const { return upper_; }
  const Joints<Scalar>& max_speed() const { return max_speed_; }
  /// The MDH rows (alpha_{i-1}, a_{i-1}, d_i, offset_i; rad, m), joint 1 first.
  const std::array<MdhRow<Scalar>, 6>& mdh() const { return mdh_; }
  /// The MDH table as a generic chain (for jacobian(), inverse_dls(), cross-checks).
  const SerialChain<Scalar>& chain() const { return chain_; }

  /// True when every joint is within [lower − tol, upper + tol].
  bool within_limits(const Joints<Scalar>& q, Scalar tol = Scalar(0)) const {
    return ((q.array() >= lower_.array() - tol) && (q.array() <= upper_.array() + tol)).all();
  }

 private:
  std::string name_;
  Scalar d1_, a2_, d4_, d6_;
  Joints<Scalar> lower_, upper_, max_speed_;
  std::array<MdhRow<Scalar>, 6> mdh_;
  SerialChain<Scalar> chain_;
};

namespace detail {
template <typename Scalar>
Model<Scalar> datasheet_model(std::string name, Scalar d6) {
  const Scalar deg = Scalar(EIGEN_PI / 180);
  Joints<Scalar> range, speed;
  range << 178, 130, 135, 178, 128, 360;
  speed << 180, 180, 225, 225, 225, 225;
  return Model<Scalar>(std::move(name), Scalar(0.2405), Scalar(0.256), Scalar(0.210), d6,
                       -range * deg, range * deg, speed * deg);
}
}  // namespace detail

/// RM-65-B: d6 = 0.144 m (flange at z = 0.8505 m for q = 0), datasheet limits and speeds.
template <typename Scalar = double>
Model<Scalar> rm65_b() {
  return detail::datasheet_model<Scalar>("RM65-B", Scalar(0.144));
}

/// RM-65-6F (six-axis force sensor): d6 = 0.1725 m (z = 0.879 m at q = 0), same limits.
template <typename Scalar = double>
Model<Scalar> rm65_6f() {
  return detail::datasheet_model<Scalar>("RM65-6F", Scalar(0.1725));
}

namespace detail {

// cos/sin of the joint-model angles and the (C, M) pieces shared by forward() and inverse():
// A = R03·RotX(90°) = [(cψc1, cψs1, sψ) | (s1, −c1, 0) | (sψc1, sψs1, −cψ)], ψ = θ2 + θ3.
template <typename Scalar>
Eigen::Matrix3<Scalar> wrist_base(Scalar c1, Scalar s1, Scalar cpsi, Scalar spsi) {
  Eigen::Matrix3<Scalar> A;
  A << cpsi * c1, s1, spsi * c1,  //
      cpsi * s1, -c1, spsi * s1,  //
      spsi, 0, -cpsi;
  return A;
}

// Rz(a)·Ry(b)·Rz(c) from cosines and sines.
template <typename Scalar>
Eigen::Matrix3<Scalar> zyz(Scalar ca, Scalar sa, Scalar cb, Scalar sb, Scalar cc, Scalar sc) {
  Eigen::Matrix3<Scalar> M;
  M << ca * cb * cc - sa * sc, -ca * cb * sc - sa * cc, ca * sb,  //
      sa * cb * cc + ca * sc, -sa * cb * sc + ca * cc, sa * sb,   //
      -sb * cc, sb * sc, cb;
  return M;
}

}  // namespace detail

/// base_T_flange of the RM-65 at joint angles q (rad), in closed form (the MDH product written
/// out: C from the planar 2R, R06 = R03·RotX(90°)·Rz(q4)Ry(q5)Rz(q6)). Does not allocate.
/// @throws Error if q is not finite.
template <typename Scalar>
Pose3<Scalar> forward(const Model<Scalar>& m, const JointsIn<Scalar>& q) {
  scrubplan::detail::require(q.allFinite(), "rm65::forward: joints must be finite, got ",
                             q.transpose());
  // θ2 = q2 + π/2 (sin θ2 = cos q2, cos θ2 = −sin q2); ψ = θ2 + θ3 = q2 + q3 + π.
  const Scalar c1 = std::cos(q[0]), s1 = std::sin(q[0]);
  const Scalar c2 = -std::sin(q[1]), s2 = std::cos(q[1]);
  const Scalar cpsi = -std::cos(q[1] + q[2]), spsi = -std::sin(q[1] + q[2]);
  const Scalar u = m.a2() * c2 + m.d4() * spsi;
  const Scalar h = m.a2() * s2 - m.d4() * cpsi;
  const Eigen::Matrix3<Scalar> A = detail::wrist_base<Scalar>(c1, s1, cpsi, spsi);
  const Eigen::Matrix3<Scalar> M =
      detail::zyz<Scalar>(std::cos(q[3]), std::sin(q[3]), std::cos(q[4]), std::sin(q[4]),
                          std::cos(q[5]), std::sin(q[5]));
  Pose3<Scalar> T = Pose3<Scalar>::Identity();
  T.linear() = A * M;
  T.translation() = Eigen::Vector3<Scalar>(u * c1, u * s1, m.d1() + h) + m.d6() * T.linear().col(2);
  return T;
}

/// The geometric Jacobian (base frame, linear rows on top; see arm/kinematics.hpp) at q.
template <typename Scalar>
Eigen::Matrix<Scalar, 6, 6> jacobian(const Model<Scalar>& m, const JointsIn<Scalar>& q) {
  Eigen::Matrix<Scalar, 6, 6> J;
  m.chain().jacobian_into(q, J);
  return J;
}

/// Singular configuration flags (bits of IkSolution::singular).
enum Singularity : unsigned {
  none = 0,
  shoulder = 1,  ///< wrist centre on the J1 axis: q1 free
  elbow = 2,     ///< q3 = 0: arm stretched, boundary of the workspace
  wrist = 4,     ///< q5 = 0: J4 ∥ J6, only q4 + q6 defined
};

/// Whether the pose could be solved.
enum class IkStatus {
  ok,              ///< at least one solution within the joint limits
  outside_limits,  ///< reachable, but every branch breaks a joint limit
  unreachable,     ///< the wrist centre is out of the arm's reach
};

inline const char* to_string(IkStatus s) {
  switch (s) {
    case IkStatus::ok:
      return "ok";
    case IkStatus::outside_limits:
      return "every solution outside the joint limits";
    case IkStatus::unreachable:
      return "unreachable";
  }
  return "unknown";
}

/// Options of inverse().
template <typename Scalar>
struct IkOptions {
  /// The singular cases (see the file comment): distance of C from the J1 axis (m),
  /// 1 − |cos q3| and |sin q5| at or below which the split is forced. Default 64ε (1.4e-14 in
  /// double, 7.6e-6 in float: a few times the rounding of these quantities); the pose error a
  /// forced split introduces is of the order of this value.
  Scalar singular_tolerance = Scalar(64) * std::numeric_limits<Scalar>::epsilon();
  /// A joint value at most this far beyond a limit (rad) is put on the limit (the pose then
  /// moves by at most this angle times the reach). Default 64ε (1.4e-14 in double).
  Scalar limit_tolerance = Scalar(64) * std::numeric_limits<Scalar>::epsilon();
};

/// One branch of the inverse.
template <typename Scalar>
struct IkSolution {
  Joints<Scalar> q = Joints<Scalar>::Zero();
  std::uint8_t branch = 0;  ///< shoulder + 2·elbow + 4·wrist (see the file comment)
  unsigned singular = Singularity::none;
  bool within_limits = false;  ///< q (after 2π moves) inside every joint limit
};

/// All 8 branches of the inverse (duplicates at singular configurations) — empty
/// (count = 0) when unreachable.
template <typename Scalar>
struct IkResult {
  IkStatus status = IkStatus::unreachable;
  int count = 0;
  std::array<IkSolution<Scalar>, 8> solutions{};
  bool ok() const { return status == IkStatus::ok; }
  int count_within_limits() const {
    int n = 0;
    for (int i = 0; i < count; ++i) n += solutions[std::size_t(i)].within_limits ? 1 : 0;
    return n;
  }
};

namespace detail {

// a + 2πk nearest to ref within [lo, hi] (values within tol beyond a limit are put on it);
// returns false (and the unconstrained nearest) when no such k exists.
template <typename Scalar>
bool unwrap_into(Scalar a, Scalar ref, Scalar lo, Scalar hi, Scalar tol, Scalar& out) {
  const Scalar two_pi = Scalar(2 * EIGEN_PI);
  // Within 3 rad of ref (the usual case along a path) the nearest 2π value is a itself: the
  // division and rounding below would give k = 0 (3 < π, away from the rounding tie at π).
  Scalar c = std::abs(ref - a) < Scalar(3) ? a : a + two_pi * std::round((ref - a) / two_pi);
  if (c > hi + tol) {
    c -= two_pi * std::ceil((c - hi - tol) / two_pi);
  } else if (c < lo - tol) {
    c += two_pi * std::ceil((lo - tol - c) / two_pi);
  }
  if (c >= lo - tol && c <= hi + tol) {
    out = std::min(std::max(c, lo), hi);
    return true;
  }
  out = a + two_pi * std::round((ref - a) / two_pi);
  return false;
}

// What inverse() computes once per pose: the wrist centre C, its height above J2 and distance
// from the J1 axis, and shoulder = 1's θ1 with its cosine and sine.
template <typename Scalar>
struct IkPose {
  Eigen::Matrix3<Scalar> R;
  Eigen::Vector3<Scalar> C;
  Scalar h = 0, rho = 0, theta1_plus = 0, c1_plus = 0, s1_plus = 0;
  bool shoulder_singular = false;
};

template <typename Scalar>
IkPose<Scalar> ik_pose(const Model<Scalar>& m, const Pose3<Scalar>& base_T_flange,
                       const JointsIn<Scalar>& reference, Scalar tol) {
  IkPose<Scalar> p;
  p.R = base_T_flange.linear();
  p.C = base_T_flange.translation() - m.d6() * p.R.col(2);
  p.h = p.C.z() - m.d1();
  // √(x² + y²), not std::hypot (several times slower; no overflow at robot scales).
  p.rho = std::sqrt(p.C.x() * p.C.x() + p.C.y() * p.C.y());
  p.shoulder_singular = p.rho <= tol;
  // θ1 of shoulder = 1 (u = +ρ); shoulder = 0 is θ1 ± π (u = −ρ). Away from the J1 axis the
  // cosine and sine are C's direction itself (no trigonometry).
  p.theta1_plus = p.shoulder_singular ? reference[0] : scrubplan::detail::atan2(p.C.y(), p.C.x());
  p.c1_plus = p.shoulder_singular ? std::cos(p.theta1_plus) : p.C.x() / p.rho;
  p.s1_plus = p.shoulder_singular ? std::sin(p.theta1_plus) : p.C.y() / p.rho;
  return p;
}

template <typename Scalar>
Scalar flip(Scalar a) {
  return a > Scalar(0) ? a - Scalar(EIGEN_PI) : a + Scalar(EIGEN_PI);
}

// What one shoulder shares between its two elbows.
template <typename Scalar>
struct IkShoulder {
  int sh = 0;
  Scalar theta1 = 0, c1 = 0, s1 = 0, u = 0, c3 = 0, s3_abs = 0, q3_abs = 0;
  unsigned flags = 0;
};

// Shoulder `sh`'s θ1 and |q3|; false when the wrist centre is out of reach.
template <typename Scalar>
bool ik_shoulder(const Model<Scalar>& m, const IkPose<Scalar>& p, int sh,
                 const IkOptions<Scalar>& options, IkShoulder<Scalar>& out) {
  const Scalar tol = options.singular_tolerance;
  const Scalar a2 = m.a2(), d4 = m.d4();
  out.sh = sh;
  out.theta1 = sh == 1 ? p.theta1_plus : flip(p.theta1_plus);
  out.c1 = sh == 1 ? p.c1_plus : -p.c1_plus;
  out.s1 = sh == 1 ? p.s1_plus : -p.s1_plus;
  out.u = p.C.x() * out.c1 + p.C.y() * out.s1;
  // cos q3 (the same for both shoulders: u² = ρ², or the projection in the singular case; the
  // two shoulders' u are exact negatives, so D is bit-identical).
  const Scalar D = (out.u * out.u + p.h * p.h - a2 * a2 - d4 * d4) / (Scalar(2) * a2 * d4);
  if (!(std::abs(D) <= Scalar(1) + tol)) return false;
  out.c3 = std::min(std::max(D, Scalar(-1)), Scalar(1));
  // |sin q3| = √((1 − c3)(1 + c3)) is √ε-sensitive to D's rounding: the elbow test is on
  // 1 − |cos q3| instead (the stretched arm's D is 1 − O(ε)).
  const bool elbow_singular = Scalar(1) - std::abs(out.c3) <= tol;
  out.s3_abs = elbow_singular
                   ? Scalar(0)
                   : std::sqrt(std::max(Scalar(0), (Scalar(1) - out.c3) * (Scalar(1) + out.c3)));
  out.q3_abs = scrubplan::detail::atan2(out.s3_abs, out.c3);
  out.flags = (p.shoulder_singular ? Singularity::shoulder : 0u) |
              (elbow_singular ? Singularity::elbow : 0u);
  return true;
}

// The two wrist solutions (wrist = 0, 1) of shoulder `sa.sh` and elbow `el`, into
// out[sh + 2·el] and out[sh + 2·el + 4]; `wrists` (bit w: wrist w) says which to fill.
template <typename Scalar>
void ik_arm(const Model<Scalar>& m, const IkPose<Scalar>& p, const IkShoulder<Scalar>& sa, int el,
            const JointsIn<Scalar>& reference, const IkOptions<Scalar>& options,
            std::array<IkSolution<Scalar>, 8>& out, unsigned wrists = 3u) {
  const Scalar tol = options.singular_tolerance;
  const Scalar half_pi = Scalar(EIGEN_PI / 2);
  const Scalar a2 = m.a2(), d4 = m.d4();
  const int sh = sa.sh;
  const Scalar theta1 = sa.theta1, c1 = sa.c1, s1 = sa.s1, c3 = sa.c3, s3_abs = sa.s3_abs;
  const Scalar q3_abs = sa.q3_abs, u = sa.u, h = p.h;
  const unsigned flags_elbow = sa.flags;
  const Scalar s3 = el == 1 ? -s3_abs : s3_abs;
  const Scalar q3 = el == 1 ? -q3_abs : q3_abs;
  // θ2 = atan2(h, u) − atan2(Y, X), (X, Y) = (a2 + d4 cos q3, d4 sin q3), as one atan2 of the
  // difference: (x, y) = (u X + h Y, h X − u Y) = |(u, h)|·|(X, Y)|·(cos θ2, sin θ2). ψ = θ2 + θ3
  // (θ3 = q3 + π/2): cos ψ = −sin(θ2 + q3), sin ψ = cos(θ2 + q3) by the angle sum.
  const Scalar X = a2 + d4 * c3, Y = d4 * s3;
  const Scalar x = u * X + h * Y, y = h * X - u * Y;
  const Scalar r = std::sqrt(x * x + y * y);
  const Scalar c2 = r > Scalar(0) ? x / r : Scalar(1), s2 = r > Scalar(0) ? y / r : Scalar(0);
  const Scalar cpsi = -(s2 * c3 + c2 * s3), spsi = c2 * c3 - s2 * s3;
  const Eigen::Matrix3<Scalar> M = wrist_base<Scalar>(c1, s1, cpsi, spsi).transpose() * p.R;
  const Scalar s5_abs = std::sqrt(M(0, 2) * M(0, 2) + M(1, 2) * M(1, 2));
  const bool wrist_singular = s5_abs <= tol;
  // The six angles are independent of one another: θ2 with q5 here, q4 with q6 below, two at a
  // time (each bit for bit the single atan2).
  Scalar theta2, q5_abs;
  scrubplan::detail::atan2_pair<Scalar>(y, x, s5_abs, M(2, 2), theta2, q5_abs);
  // wrist = 0: q5 ≥ 0, (cos q4, sin q4) = (M02, M12)/sin q5; wrist = 1 is (q4 ± π, −q5,
  // q6 ± π), the same M. At the singularity q4 comes from the reference.
  Scalar q4, q6, q6_turned = 0;
  if (wrist_singular) {
    q4 = reference[3];
    const Scalar c4 = std::cos(q4), s4 = std::sin(q4);
    const Scalar c5 = std::cos(q5_abs), s5 = std::sin(q5_abs);
    const Scalar n10 = -s4 * M(0, 0) + c4 * M(1, 0), a = c4 * M(0, 0) + s4 * M(1, 0);
    // q5 → −q5 with the same q4 turns q6 into q6_turned.
    scrubplan::detail::atan2_pair<Scalar>(n10, c5 * a - s5 * M(2, 0), n10, c5 * a + s5 * M(2, 0),
                                          q6, q6_turned);
  } else {
    const Scalar c4 = M(0, 2) / s5_abs, s4 = M(1, 2) / s5_abs;
    // q6 from Ry(q5)ᵀ·Rz(q4)ᵀ·M = Rz(q6): consistent with the q4, q5 actually chosen.
    scrubplan::detail::atan2_pair<Scalar>(
        M(1, 2), M(0, 2), -s4 * M(0, 0) + c4 * M(1, 0),
        M(2, 2) * (c4 * M(0, 0) + s4 * M(1, 0)) - s5_abs * M(2, 0), q4, q6);
  }
  const unsigned flags = flags_elbow | (wrist_singular ? Singularity::wrist : 0u);
  for (int wr = 0; wr < 2; ++wr) {
    if (!(wrists & (1u << wr))) continue;
    IkSolution<Scalar>& s = out[std::size_t(sh + 2 * el + 4 * wr)];
    const bool turn = wr == 1 && !wrist_singular;
    const Scalar q6_w = wr == 0 ? q6 : wrist_singular ? q6_turned : flip(q6);
    const Scalar raw[6] = {
        theta1, theta2 - half_pi, q3, turn ? flip(q4) : q4, wr == 1 ? -q5_abs : q5_abs, q6_w};
    s.within_limits = true;
    for (int j = 0; j < 6; ++j) {
      s.within_limits &= unwrap_into<Scalar>(raw[j], reference[j], m.lower()[j], m.upper()[j],
                                             options.limit_tolerance, s.q[j]);
    }
    s.branch = std::uint8_t(sh + 2 * el + 4 * wr);
    s.singular = flags;
  }
}

}  // namespace detail

/// All closed-form solutions of base_T_flange (see the file comment for the branch numbering,
/// singular splits and limits). `reference` (rad) supplies the free splits and the 2π choice:
/// the previous joint angles along a path, or the zero vector.
/// @throws Error if base_T_flange is not rigid or the reference not finite.
template <typename Scalar>
IkResult<Scalar> inverse(const Model<Scalar>& m, const Pose3<Scalar>& base_T_flange,
                         const JointsIn<Scalar>& reference,
                         const IkOptions<Scalar>& options = IkOptions<Scalar>()) {
  scrubplan::detail::require(is_rigid<Scalar>(base_T_flange),
                             "rm65::inverse: base_T_flange is not a rigid pose");
  scrubplan::detail::require(reference.allFinite(), "rm65::inverse: reference must be finite, got ",
                             reference.transpose());
  IkResult<Scalar> out;
  const auto p = detail::ik_pose<Scalar>(m, base_T_flange, reference, options.singular_tolerance);
  for (int sh = 0; sh < 2; ++sh) {
    detail::IkShoulder<Scalar> a;
    if (!detail::ik_shoulder<Scalar>(m, p, sh, options, a)) {
      out.count = 0;
      out.status = IkStatus::unreachable;
      return out;
    }
    for (int el = 0; el < 2; ++el) {
      detail::ik_arm<Scalar>(m, p, a, el, reference, options, out.solutions);
    }
  }
  out.count = 8;
  out.status = out.count_within_limits() > 0 ? IkStatus::ok : IkStatus::outside_limits;
  return out;
}

/// inverse() with the zero vector as the reference.
template <typename Scalar>
IkResult<Scalar> inverse(const Model<Scalar>& m, const Pose3<Scalar>& base_T_flange,
                         const IkOptions<Scalar>& options = IkOptions<Scalar>()) {
  return inverse<Scalar>(m, base_T_flange, Joints<Scalar>::Zero(), options);
}

/// The branch chosen by select_branch().
template <typename Scalar>
struct BranchChoice {
  int index = -1;  ///< into IkResult::solutions; −1 when no solution is within the limits
  Joints<Scalar> q = Joints<Scalar>::Zero();  ///< unwrapped within the limits near `previous`
  Scalar max_step = std::numeric_limits<Scalar>::infinity();  ///< max_j |q_j − previous_j| (rad)
  int max_step_joint = -1;                                    ///< the joint of max_step (0-based)
  bool ok() const { return index >= 0; }
};

/// The solution within the limits with the smallest LARGEST single-joint change from
/// `previous` (each joint moved by 2π to the value nearest `previous` inside its limits) —
/// the minimax criterion, never the summed distance (a sum would trade one big joint jump
/// for several small ones). Ties go to the lower index.
template <typename Scalar>
BranchChoice<Scalar> select_branch(const Model<Scalar>& m, const IkResult<Scalar>& result,
                                   const JointsIn<Scalar>& previous,
                                   const IkOptions<Scalar>& options = IkOptions<Scalar>()) {
  BranchChoice<Scalar> best;
  for (int i = 0; i < result.count; ++i) {
    const IkSolution<Scalar>& s = result.solutions[std::size_t(i)];
    Joints<Scalar> q;
    bool inside = true;
    Scalar worst = 0;
    int worst_j = 0;
    for (int j = 0; j < 6 && inside; ++j) {
      // Already the nearest 2π value and inside the limits (the usual case when inverse() had
      // `previous` as its reference): no unwrapping needed.
      Scalar d = std::abs(s.q[j] - previous[j]);
      if (d <= Scalar(EIGEN_PI) && s.q[j] >= m.lower()[j] && s.q[j] <= m.upper()[j]) {
        q[j] = s.q[j];
      } else {
        inside = detail::unwrap_into<Scalar>(s.q[j], previous[j], m.lower()[j], m.upper()[j],
                                             options.limit_tolerance, q[j]);
        d = std::abs(q[j] - previous[j]);
      }
      if (d >= best.max_step) inside = false;  // cannot beat the best: prune
      if (d > worst) {
        worst = d;
        worst_j = j;
      }
    }
    if (inside && worst < best.max_step) {
      best.index = i;
      best.q = q;
      best.max_step = worst;
      best.max_step_joint = worst_j;
    }
  }
  return best;
}

/// select_branch(m, inverse(m, base_T_flange, previous, options), previous, options), the same
/// choice to the last bit, cheaper along a path: it first solves `previous`'s own branch alone
/// (shoulder: the one whose q1 is nearer, elbow from q3, wrist from q5) and keeps it when no other
/// branch can be nearer — every other branch differs from it by π in q1 (shoulder) or q4 (wrist),
/// or by 2|q3| in q3 (elbow), so a step below half of min(π, 2|q3|) wins outright. Otherwise (a
/// large step, near the elbow, shoulder or wrist singularity, a branch leaving the limits) it
/// solves all 8 branches. index is the branch number.
/// @throws Error if base_T_flange is not rigid or previous not finite.
template <typename Scalar>
BranchChoice<Scalar> inverse_nearest(const Model<Scalar>& m, const Pose3<Scalar>& base_T_flange,
                                     const JointsIn<Scalar>& previous,
                                     const IkOptions<Scalar>& options = IkOptions<Scalar>()) {
  scrubplan::detail::require(is_rigid<Scalar>(base_T_flange),
                             "rm65::inverse: base_T_flange is not a rigid pose");
  scrubplan::detail::require(previous.allFinite(), "rm65::inverse: reference must be finite, got ",
                             previous.transpose());
  const auto p = detail::ik_pose<Scalar>(m, base_T_flange, previous, options.singular_tolerance);
  detail::IkShoulder<Scalar> a;
  // The shoulder whose θ1 is nearer previous q1 (the two differ by π; without trigonometry):
  // where the step passes the test below (< π/2 in every joint) that is previous's own.
  Scalar d1 = p.theta1_plus - previous[0];
  if (std::abs(d1) > Scalar(EIGEN_PI)) d1 = scrubplan::detail::wrap_pi(d1);  // rare: no libm call
  const int sh = std::abs(d1) <= Scalar(EIGEN_PI / 2) ? 1 : 0;
  if (!p.shoulder_singular && detail::ik_shoulder<Scalar>(m, p, sh, options, a)) {
    const int el = previous[2] < Scalar(0) ? 1 : 0, wr = previous[4] < Scalar(0) ? 1 : 0;
    std::array<IkSolution<Scalar>, 8> sol;
    detail::ik_arm<Scalar>(m, p, a, el, previous, options, sol, 1u << wr);
    const int b = sh + 2 * el + 4 * wr;
    const IkSolution<Scalar>& s = sol[std::size_t(b)];
    if (s.within_limits && !(s.singular & Singularity::wrist)) {
      BranchChoice<Scalar> c;
      c.max_step = 0;
      for (int j = 0; j < 6; ++j) {  // select_branch's worst joint: the first largest
        const Scalar d = std::abs(s.q[j] - previous[j]);
        if (d > c.max_step || j == 0) {
          c.max_step = d;
          c.max_step_joint = j;
        }
      }
      // Half the smallest distance to another branch, less the limit tolerance's clamping.
      const Scalar half_gap =
          std::min(Scalar(EIGEN_PI / 2), std::abs(s.q[2])) *
              (Scalar(1) - Scalar(64) * std::numeric_limits<Scalar>::epsilon()) -
          Scalar(2) * options.limit_tolerance;
      if (c.max_step < half_gap) {
        c.index = b;
        c.q = s.q;
        return c;
      }
    }
  }
  return select_branch<Scalar>(m, inverse<Scalar>(m, base_T_flange, previous, options), previous,
                               options);
}

/// The solution within the limits farthest from them: the largest min_j distance of q_j to
/// [lower_j, upper_j] (rad) — a start configuration for a path, with the most room on every
/// joint (select_branch() then follows it). max_step holds that margin, max_step_joint the
/// joint that sets it; index = −1 when no solution is within the limits.
template <typename Scalar>
BranchChoice<Scalar> select_most_central(const Model<Scalar>& m, const IkResult<Scalar>& result) {
  BranchChoice<Scalar> best;
  Scalar best_margin = -std::numeric_limits<Scalar>::infinity();
  for (int i = 0; i < result.count; ++i) {
    const IkSolution<Scalar>& s = result.solutions[std::size_t(i)];
    if (!s.within_limits) continue;
    int j = 0;
    const Scalar margin = (s.q - m.lower()).cwiseMin(m.upper() - s.q).minCoeff(&j);
    if (margin > best_margin) {
      best_margin = margin;
      best.index = i;
      best.q = s.q;
      best.max_step = margin;
      best.max_step_joint = j;
    }
  }
  return best;
}

/// The largest ratio |Δq_j| / (max_speed_j · period) of a step: > 1 means some joint would
/// exceed its speed limit moving from `from` to `to` in `period` seconds.
/// @throws Error if period ≤ 0.
template <typename Scalar>
Scalar speed_ratio(const Model<Scalar>& m, const JointsIn<Scalar>& from, const JointsIn<Scalar>& to,
                   Scalar period) {
  scrubplan::detail::require(period > Scalar(0), "rm65::speed_ratio: period must be > 0, got ",
                             period);
  return ((to - from).cwiseAbs().array() / (m.max_speed().array() * period)).maxCoeff();
}

/// A step of solve_path() that exceeds a joint-speed bound.
template <typename Scalar>
struct SpeedViolation {
  std::size_t index = 0;  ///< the sample reached by the step (from index − 1, or the start)
  int joint = 0;          ///< the joint with the largest ratio (0-based)
  Scalar ratio = 0;       ///< |Δq| / (max_speed · period) of that joint, > 1
};

/// Joint angles along a sampled flange path.
template <typename Scalar>
struct PathSolution {
  IkStatus status = IkStatus::ok;  ///< ok, or the failure at sample `failed_index`
  std::size_t failed_index = 0;
  std::vector<Joints<Scalar>> q;     ///< one per sample solved (all when ok)
  std::vector<std::uint8_t> branch;  ///< the branch of each sample
  std::size_t branch_changes = 0;    ///< samples whose branch differs from the previous one
  Scalar max_step = 0;               ///< largest single-joint change of any step (rad)
  std::size_t max_step_index = 0;    ///< the sample reached by that step
  std::vector<SpeedViolation<Scalar>> over_speed;  ///< steps above a joint-speed bound
  bool ok() const { return status == IkStatus::ok; }
};

/// Solves a path sample by sample: each sample's branch by select_branch() against the
/// previous sample's solution (the first against `q_start`, the arm's current joints), with
/// free splits taken from the previous solution. Steps whose joint change exceeds
/// max_speed·period are reported in over_speed (the path is still solved: timing is the
/// caller's job). Stops at the first sample that is unreachable or outside the limits.
/// @throws Error if period ≤ 0, q_start is not finite, or a pose is not rigid.
template <typename Scalar>
PathSolution<Scalar> solve_path(const Model<Scalar>& m,
                                const std::vector<Pose3<Scalar>>& base_T_flange,
                                const JointsIn<Scalar>& q_start, Scalar period,
                                const IkOptions<Scalar>& options = IkOptions<Scalar>()) {
  scrubplan::detail::require(period > Scalar(0), "rm65::solve_path: period must be > 0, got ",
                             period);
  scrubplan::detail::require(q_start.allFinite(), "rm65::solve_path: q_start must be finite");
  PathSolution<Scalar> out;
  out.q.reserve(base_T_flange.size());
  out.branch.reserve(base_T_flange.size());
  Joints<Scalar> prev = q_start;
  for (std::size_t i = 0; i < base_T_flange.size(); ++i) {
    const BranchChoice<Scalar> c = inverse_nearest<Scalar>(m, base_T_flange[i], prev, options);
    if (!c.ok()) {
      out.status = inverse<Scalar>(m, base_T_flange[i], prev, options).status;
      out.failed_index = i;
      return out;
    }
    const auto b = std::uint8_t(c.index);
    if (!out.branch.empty() && out.branch.back() != b) ++out.branch_changes;
    if (c.max_step > out.max_step) {
      out.max_step = c.max_step;
      out.max_step_index = i;
    }
    const Joints<Scalar> ratio = (c.q - prev).cwiseAbs().cwiseQuotient(m.max_speed() * period);
    int j = 0;
    if (ratio.maxCoeff(&j) > Scalar(1)) out.over_speed.push_back({i, j, ratio[j]});
    out.q.push_back(c.q);
    out.branch.push_back(b);
    prev = c.q;
  }
  return out;
}

}  // namespace scrubplan::rm65
