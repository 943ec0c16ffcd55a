// scrubplan/frames/hand_eye.hpp — hand-eye calibration, AX = XB (paper §3.1), eye-to-hand and
// eye-in-hand.
//
// Input: n pose pairs (base_T_flange_i from the robot, camera_T_target_i from the camera), taken
// with the arm at n different poses. Two rigid transforms are constant and unknown:
//
//   setup         X = camera_link_T_camera     Y = target_link_T_target
//   eye_to_hand   base_T_camera (the result)   flange_T_target (nuisance; target on the flange)
//   eye_in_hand   flange_T_camera (the result) base_T_target   (nuisance; target on the table)
//
// Both setups are one model. With D_i = base_T_flange_i (eye-to-hand) or its inverse
// flange_T_base_i (eye-in-hand), every pair obeys
//
//   camera_T_target_i = X⁻¹ · D_i · Y                                             (1)
//
// and two pairs i, j eliminate Y: A_ij X = X B_ij with A_ij = D_j D_i⁻¹ (the robot motion) and
// B_ij = B_j B_i⁻¹ (the camera motion, B_i = camera_T_target_i)  — the paper's ʳT·ᶜᵉT = ᶜᵉT·ʷT.
//
// Solvers (see docs/HAND_EYE.md for the equations):
//  * park_martin — rotation from the log maps α = log R_A, β = log R_B of ALL n(n−1)/2 motion
//    pairs: R_X = argmin Σ|α − Rβ|², the polar factor (MᵀM)^(−1/2)Mᵀ of M = Σ βαᵀ of Park &
//    Martin (1994), computed by SVD with a det = +1 guard.
//  * tsai_lenz — rotation from the Gibbs vector g = tan(θ_X/2)·axis of R_X, least squares over
//    all pairs of skew(P_A + P_B)·g = P_B − P_A with P = 2 sin(θ/2)·axis (Tsai & Lenz 1989). The
//    Gibbs vector is infinite at θ_X = π, so the system is solved for R_X·Qᵀ (B → Q B Qᵀ) with
//    Q the best-conditioned of the identity and the half-turns about x, y, z (one of which
//    leaves a rotation of at most 2π/3).
//  * daniilidis — rotation and translation together from the dual quaternions (q, q') of the
//    motions (Daniilidis 1999): the 6 equations (a − b)·x₀ + [a + b]×·x = 0 and
//    (a' − b')·x₀ + [a' + b']×·x + (a − b)·x'₀ + [a + b]×·x' = 0 per motion (a, b, a', b' the
//    vector parts of q_A, q_B, q'_A, q'_B with q_A, q_B of non-negative scalar part) in the 8
//    unknowns of X's dual quaternion; the two eigenvectors of the 8 × 8 normal matrix with the
//    smallest eigenvalues, combined to satisfy |q| = 1 and q·q' = 0.
//  * park_martin, tsai_lenz — translation by least squares over all pairs of (R_A − I)·t_X = R_X
//  t_B − t_A, then
//    Y as the chordal mean (SVD projection) of D_i⁻¹ X B_i's rotations and the mean of their
//    translations.
//  * refined — nonlinear least squares on SE(3) × SE(3), jointly over X and Y, seeded by a closed
//    form (park_martin by default): Levenberg–Marquardt on the 12 increments of the retraction
//    R ← R·Exp(φ), t ← t + R·ρ of X and of Y, minimizing over the pairs
//        Σ |Log(R_Bᵢᵀ R_Pᵢ)|² / σ_R² + |t_Pᵢ − t_Bᵢ|² / σ_t²,   Pᵢ = X⁻¹ D_i Y (predicted B_i),
//    i.e. the camera measurement errors. σ_R (rad) and σ_t (m) weight rotation against
//    translation: given in the options, or (0, the default) estimated from the residuals —
//    σ² = mean squared residual component of the seed, then re-estimated from the refined
//    solution and solved again (reweight_rounds rounds), floored at √ε.
//
// Residuals (every method): per pair, the rotation angle (rad, atan2 form, accurate at small
// angles) and the translation distance (m) between the measured camera_T_target_i and the
// predicted X⁻¹ D_i Y; rms and max over the pairs.
//
// Degenerate sets come back as a status (HandEyeStatus), never as a guess: fewer than 3 pairs
// (two motions), no motion rotating by at least min_rotation, all such motions' axes within
// min_axis_separation of one another (the rotation about the common axis is then undetermined),
// and sets inconsistent with rigid motion (a robot motion and its camera motion must rotate by
// the same angle and translate by the same amount along their axes: the screw invariants).
// Misuse — a non-rotation matrix or a non-finite translation in a pair, bad options — throws
// scrubplan::Error. On a status other than ok and not_converged the poses are the identity and
// carry no information; on not_converged they are the last refinement iterate.
//
// Cost: the closed forms use all motion pairs, O(n²) small 3×3 work (as OpenCV's
// calibrateHandEye); the refinement is O(n) per iteration. Every call allocates (the motion list).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/frames/pose.hpp"

namespace scrubplan {

/// Where the camera and the calibration target are mounted.
enum class HandEyeSetup {
  eye_to_hand,  ///< camera fixed at the base, target on the flange: X = base_T_camera
  eye_in_hand,  ///< camera on the flange, target fixed in the base frame: X = flange_T_camera
};

/// The solver.
enum class HandEyeMethod {
  park_martin,  ///< closed form, log-map rotation (Park & Martin 1994)
  tsai_lenz,    ///< closed form, Gibbs-vector rotation (Tsai & Lenz 1989)
  daniilidis,   ///< closed form, dual quaternions: rotation and translation at once (1999)
  refined,      ///< nonlinear least squares on SE(3) × SE(3), seeded by a closed form
};

/// Outcome of a calibration.
enum class HandEyeStatus {
  ok,
  too_few_pairs,    ///< fewer than 3 pose pairs (two motions)
  small_rotations,  ///< no robot motion rotates by min_rotation or more
  parallel_axes,    ///< all rotating motions have (nearly) parallel axes
  inconsistent,     ///< a robot motion and its camera motion differ in a screw invariant
  not_converged,    ///< the refinement hit max_iterations (poses: the last iterate)
};

inline const char* to_string(HandEyeSetup s) {
  return s == HandEyeSetup::eye_to_hand ? "eye-to-hand" : "eye-in-hand";
}

inline const char* to_string(HandEyeMethod m) {
  switch (m) {
    case HandEyeMethod::park_martin:
      return "park";
    case HandEyeMethod::tsai_lenz:
      return "tsai";
    case HandEyeMethod::daniilidis:
      return "daniilidis";
    case HandEyeMethod::refined:
      return "refine";
  }
  return "?";
}

inline const char* to_string(HandEyeStatus s) {
  switch (s) {
    case HandEyeStatus::ok:
      return "ok";
    case HandEyeStatus::too_few_pairs:
      return "too few pairs";
    case HandEyeStatus::small_rotations:
      return "rotations too small";
    case HandEyeStatus::parallel_axes:
      return "parallel rotation axes";
    case HandEyeStatus::inconsistent:
      return "inconsistent with rigid motion";
    case HandEyeStatus::not_converged:
      return "not converged";
  }
  return "?";
}

/// One observation: the flange pose reported by the robot and the target pose seen by the
/// camera at the same instant (metres).
template <typename Scalar>
struct HandEyePair {
  Pose3<Scalar> base_T_flange;
  Pose3<Scalar> camera_T_target;
};

/// Thresholds and refinement settings. Angles in radians, lengths in metres.
template <typename Scalar>
struct HandEyeOptions {
  /// A robot motion rotating by less than this does not count toward the degeneracy test.
  Scalar min_rotation = Scalar(0.05);
  /// Two rotating motions must have axes at least this far apart (rad; see check_hand_eye_pairs).
  Scalar min_axis_separation = Scalar(0.05);
  /// Largest |θ_A − θ_B| of a motion pair before the set is called inconsistent.
  Scalar max_angle_mismatch = Scalar(0.05);
  /// Largest |n_A·t_A − n_B·t_B| (translation along the screw axis) of a rotating motion pair,
  /// m, plus max_angle_mismatch/θ·|t| for the uncertainty of the axis.
  Scalar max_pitch_mismatch = Scalar(0.1);
  /// The closed form that seeds the refinement.
  HandEyeMethod seed = HandEyeMethod::park_martin;
  /// Rotation / translation residual scales of the refinement (rad, m); 0 = estimate.
  Scalar rotation_sigma = Scalar(0);
  Scalar translation_sigma = Scalar(0);
  /// Rounds of (estimate σ, solve) when a σ is estimated (≥ 1).
  int reweight_rounds = 2;
  /// Levenberg–Marquardt iterations per round.
  int max_iterations = 100;
};

/// The residual of one pair: measured camera_T_target vs predicted X⁻¹ D Y.
template <typename Scalar>
struct HandEyePairResidual {
  Scalar rotation = Scalar(0);     ///< rad, angle of R_measuredᵀ R_predicted
  Scalar translation = Scalar(0);  ///< m, |t_predicted − t_measured|
};

template <typename Scalar>
struct HandEyeResiduals {
  std::vector<HandEyePairResidual<Scalar>> per_pair;
  Scalar rotation_rms = Scalar(0), rotation_max = Scalar(0);        ///< rad
  Scalar translation_rms = Scalar(0), translation_max = Scalar(0);  ///< m
};

template <typename Scalar>
struct HandEyeResult {
  HandEyeStatus status = HandEyeStatus::ok;
  std::string message;  ///< why, when not ok
  HandEyeSetup setup = HandEyeSetup::eye_to_hand;
  HandEyeMethod method = HandEyeMethod::park_martin;
  /// X: base_T_camera (eye-to-hand) or flange_T_camera (eye-in-hand).
  Pose3<Scalar> camera_link_T_camera = Pose3<Scalar>::Identity();
  /// Y: flange_T_target (eye-to-hand) or base_T_target (eye-in-hand).
  Pose3<Scalar> target_link_T_target = Pose3<Scalar>::Identity();
  HandEyeResiduals<Scalar> residuals;
  std::size_t motions = 0;  ///< motion pairs used by the closed form
  int iterations = 0;       ///< refinement iterations (all rounds)
  Scalar rotation_sigma = Scalar(0), translation_sigma = Scalar(0);  ///< weights used (refined)

  bool ok() const { return status == HandEyeStatus::ok; }

  /// X of an eye-to-hand calibration. @throws Error for another setup.
  const Pose3<Scalar>& base_T_camera() const {
    detail::require(setup == HandEyeSetup::eye_to_hand,
                    "HandEyeResult::base_T_camera: the calibration is eye-in-hand");
    return camera_link_T_camera;
  }
  /// X of an eye-in-hand calibration. @throws Error for another setup.
  const Pose3<Scalar>& flange_T_camera() const {
    detail::require(setup == HandEyeSetup::eye_in_hand,
                    "HandEyeResult::flange_T_camera: the calibration is eye-to-hand");
    return camera_link_T_camera;
  }
};

// (Nested namespaces spelled out: pmccabe, the function-size check, does not parse
// `namespace a::b {` and would take everything up to the next function for one.)
namespace detail {
namespace hand_eye {

// The SO(3) kit (skew, so3_exp, so3_log, rotation_angle, so3_right_jacobian_inverse,
// nearest_rotation) and inverse_pose, detail::pose_unchecked are those of frames/pose.hpp.

template <typename Scalar>
using M3 = Eigen::Matrix<Scalar, 3, 3>;
template <typename Scalar>
using V3 = Eigen::Matrix<Scalar, 3, 1>;

// D_i of equation (1): base_T_flange (eye-to-hand) or flange_T_base (eye-in-hand).
template <typename Scalar>
Pose3<Scalar> robot_pose(const HandEyePair<Scalar>& p, HandEyeSetup setup) {
  return setup == HandEyeSetup::eye_to_hand ? p.base_T_flange
                                            : inverse_pose<Scalar>(p.base_T_flange);
}

template <typename Scalar>
void require_pairs(const std::vector<HandEyePair<Scalar>>& pairs, const char* who) {
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const auto check = [&](const Pose3<Scalar>& T, const char* name) {
      if (!is_rigid<Scalar>(T)) {
        const M3<Scalar> R = T.linear();
        fail(who, ": pair ", i, ": ", name, " is not rigid (a rotation matrix and a finite ",
             "translation; max |R^T R - I| = ",
             (R.transpose() * R - M3<Scalar>::Identity()).cwiseAbs().maxCoeff(), ", det ",
             R.determinant(), ", t = ", T.translation().transpose(), ")");
      }
    };
    check(pairs[i].base_T_flange, "base_T_flange");
    check(pairs[i].camera_T_target, "camera_T_target");
  }
}

template <typename Scalar>
void require_options(const HandEyeOptions<Scalar>& o) {
  const auto positive = [](Scalar v) { return std::isfinite(v) && v > Scalar(0); };
  require(positive(o.min_rotation) && positive(o.min_axis_separation) &&
              positive(o.max_angle_mismatch) && positive(o.max_pitch_mismatch),
          "HandEyeOptions: thresholds must be finite and > 0, got min_rotation ", o.min_rotation,
          ", min_axis_separation ", o.min_axis_separation, ", max_angle_mismatch ",
          o.max_angle_mismatch, ", max_pitch_mismatch ", o.max_pitch_mismatch);
  require(std::isfinite(o.rotation_sigma) && o.rotation_sigma >= Scalar(0) &&
              std::isfinite(o.translation_sigma) && o.translation_sigma >= Scalar(0),
          "HandEyeOptions: sigmas must be finite and >= 0 (0 = estimate), got ", o.rotation_sigma,
          ", ", o.translation_sigma);
  require(o.reweight_rounds >= 1 && o.max_iterations >= 1,
          "HandEyeOptions: reweight_rounds and max_iterations must be >= 1, got ",
          o.reweight_rounds, ", ", o.max_iterations);
  require(o.seed != HandEyeMethod::refined, "HandEyeOptions: the seed must be a closed form");
}

// One motion pair A X = X B.
template <typename Scalar>
struct Motion {
  M3<Scalar> RA, RB;
  V3<Scalar> tA, tB;
  V3<Scalar> alpha, beta;  // log maps
};

// All motions i < j: A = D_j D_i⁻¹, B = B_j B_i⁻¹.
template <typename Scalar>
std::vector<Motion<Scalar>> motions(const std::vector<Pose3<Scalar>>& D,
                                    const std::vector<Pose3<Scalar>>& B) {
  std::vector<Motion<Scalar>> m;
  const std::size_t n = D.size();
  m.reserve(n * (n - 1) / 2);
  for (std::size_t i = 0; i < n; ++i) {
    const Pose3<Scalar> Di_inv = inverse_pose<Scalar>(D[i]);
    const Pose3<Scalar> Bi_inv = inverse_pose<Scalar>(B[i]);
    for (std::size_t j = i + 1; j < n; ++j) {
      Motion<Scalar> k;
      const Pose3<Scalar> A = D[j] * Di_inv;
      const Pose3<Scalar> Bm = B[j] * Bi_inv;
      k.RA = A.linear();
      k.tA = A.translation();
      k.RB = Bm.linear();
      k.tB = Bm.translation();
      k.alpha = so3_log<Scalar>(k.RA);
      k.beta = so3_log<Scalar>(k.RB);
      m.push_back(k);
    }
  }
  return m;
}

struct Check {
  HandEyeStatus status = HandEyeStatus::ok;
  std::string message;
};

template <typename Scalar>
std::string num(Scalar v) {
  std::ostringstream os;
  os.precision(4);
  os << v;
  return os.str();
}

// The degeneracy and rigidity tests over the motions (all i < j, in that order) of n_pairs poses.
template <typename Scalar>
Check check_motions(const std::vector<Motion<Scalar>>& m, std::size_t n_pairs,
                    const HandEyeOptions<Scalar>& o) {
  Check c;
  if (n_pairs < 3) {
    c.status = HandEyeStatus::too_few_pairs;
    c.message = std::to_string(n_pairs) + " pose pair(s); at least 3 (two motions) are needed";
    return c;
  }
  const Scalar pi = Scalar(EIGEN_PI);
  // Motion (i, j) from its index k in the i < j enumeration, for messages.
  const auto name = [n_pairs](std::size_t k) {
    std::size_t i = 0, row = n_pairs - 1;
    while (k >= row) {
      k -= row;
      ++i;
      --row;
    }
    return "(" + std::to_string(i) + ", " + std::to_string(i + 1 + k) + ")";
  };
  // Screw invariants: θ_A = θ_B, and n_A·t_A = n_B·t_B for a rotating motion (with the axis
  // sign of the log map; near θ = π, where the sign is arbitrary, the magnitudes are compared).
  for (std::size_t k = 0; k < m.size(); ++k) {
    const Scalar ta = m[k].alpha.norm(), tb = m[k].beta.norm();
    if (std::abs(ta - tb) > o.max_angle_mismatch) {
      c.status = HandEyeStatus::inconsistent;
      c.message = "motion " + name(k) + " rotates the flange by " + num(ta) +
                  " rad but the target by " + num(tb) + " rad (max_angle_mismatch " +
                  num(o.max_angle_mismatch) + "): frames or pairing mixed up?";
      return c;
    }
    if (std::min(ta, tb) >= o.min_rotation) {
      const Scalar da = m[k].alpha.dot(m[k].tA) / ta, db = m[k].beta.dot(m[k].tB) / tb;
      const bool near_pi = std::max(ta, tb) > pi - o.min_rotation;
      const Scalar gap = near_pi ? std::abs(std::abs(da) - std::abs(db)) : std::abs(da - db);
      // An axis known to ±δ/θ (δ: the angle noise, bounded by max_angle_mismatch) moves n·t by
      // up to that times |t|: the allowance grows for small rotations and long translations.
      const Scalar allowance = o.max_pitch_mismatch + o.max_angle_mismatch / std::min(ta, tb) *
                                                          std::max(m[k].tA.norm(), m[k].tB.norm());
      if (gap > allowance) {
        c.status = HandEyeStatus::inconsistent;
        c.message = "motion " + name(k) + " translates the flange by " + num(da) +
                    " m along its axis but the target by " + num(db) + " m (allowed " +
                    num(allowance) + "): units or frames mixed up?";
        return c;
      }
    }
  }
  // Degeneracy on the robot motions: the reference axis is that of the largest rotation; if two
  // axes are s apart, one of them is ≥ s/2 from the reference, so "all within
  // min_axis_separation of the reference" means all pairwise within 2·min_axis_separation.
  std::size_t ref = m.size();
  Scalar largest = Scalar(0);
  for (std::size_t k = 0; k < m.size(); ++k) {
    const Scalar t = m[k].alpha.norm();
    if (t >= o.min_rotation && t > largest) {
      largest = t;
      ref = k;
    }
  }
  if (ref == m.size()) {
    c.status = HandEyeStatus::small_rotations;
    c.message = "no robot motion rotates by " + num(o.min_rotation) +
                " rad or more: the rotation of X is undetermined";
    return c;
  }
  const V3<Scalar> axis = m[ref].alpha / largest;
  Scalar widest = Scalar(0);
  for (const auto& k : m) {
    const Scalar t = k.alpha.norm();
    if (t < o.min_rotation) continue;
    const V3<Scalar> a = k.alpha / t;
    widest = std::max(widest, std::atan2(a.cross(axis).norm(), std::abs(a.dot(axis))));
  }
  if (widest < o.min_axis_separation) {
    c.status = HandEyeStatus::parallel_axes;
    c.message = "all rotating robot motions have axes within " + num(widest) +
                " rad of each other (min_axis_separation " + num(o.min_axis_separation) +
                "): the rotation about that axis is undetermined";
    return c;
  }
  return c;
}

// Least-squares translation of X given R_X: Σ (R_A − I)ᵀ(R_A − I) t = Σ (R_A − I)ᵀ(R_X t_B − t_A).
template <typename Scalar>
V3<Scalar> solve_translation(const std::vector<Motion<Scalar>>& m, const M3<Scalar>& RX) {
  M3<Scalar> N = M3<Scalar>::Zero();
  V3<Scalar> b = V3<Scalar>::Zero();
  for (const auto& k : m) {
    const M3<Scalar> C = k.RA - M3<Scalar>::Identity();
    N.noalias() += C.transpose() * C;
    b.noalias() += C.transpose() * (RX * k.tB - k.tA);
  }
  return N.ldlt().solve(b);
}

template <typename Scalar>
M3<Scalar> park_rotation(const std::vector<Motion<Scalar>>& m) {
  M3<Scalar> M = M3<Scalar>::Zero();  // Σ α βᵀ; R = argmin Σ |α − R β|²
  for (const auto& k : m) M.noalias() += k.alpha * k.beta.transpose();
  return nearest_rotation<Scalar>(M);
}

// Tsai–Lenz for the rotation R' = R_X·Qᵀ given the camera rotations conjugated by Q:
// skew(P_A + Q P_B)·g = Q P_B − P_A, g = tan(ψ/2)·axis of R'. Returns the normal equations.
template <typename Scalar>
void tsai_normal_equations(const std::vector<Motion<Scalar>>& m, const M3<Scalar>& Q, M3<Scalar>& N,
                           V3<Scalar>& b) {
  N.setZero();
  b.setZero();
  for (const auto& k : m) {
    // P = 2 sin(θ/2)·axis from the log map θ·axis.
    const auto modified = [](const V3<Scalar>& w) -> V3<Scalar> {
      const Scalar t = w.norm();
      return t == Scalar(0) ? V3<Scalar>::Zero()
                            : V3<Scalar>((Scalar(2) * std::sin(t / 2) / t) * w);
    };
    const V3<Scalar> PA = modified(k.alpha), PB = Q * modified(k.beta);
    const M3<Scalar> S = skew<Scalar>(PA + PB);
    N.noalias() += S.transpose() * S;
    b.noalias() += S.transpose() * (PB - PA);
  }
}

// Tsai–Lenz rotation. The Gibbs vector of R_X is infinite at a half-turn (there every
// P_A + P_B is parallel to the axis and the normal matrix is singular), so the problem is solved
// for R_X·Qᵀ with Q the one of {I, half-turns about x, y, z} whose normal matrix is best
// conditioned (smallest eigenvalue / trace). One of the four R_X·Qᵀ always turns by ≤ 2π/3: the
// quaternion components of R_X·Qᵀ are ±(w, v_x, v_y, v_z) of R_X's, and one is ≥ 1/2.
template <typename Scalar>
M3<Scalar> tsai_rotation(const std::vector<Motion<Scalar>>& m) {
  M3<Scalar> best_N, best_Q = M3<Scalar>::Identity();
  V3<Scalar> best_b;
  Scalar best_score = -Scalar(1);
  for (int c = 0; c < 4; ++c) {
    M3<Scalar> Q = M3<Scalar>::Identity();
    if (c > 0) Q = Scalar(2) * V3<Scalar>::Unit(c - 1) * V3<Scalar>::Unit(c - 1).transpose() - Q;
    M3<Scalar> N;
    V3<Scalar> b;
    tsai_normal_equations<Scalar>(m, Q, N, b);
    const Eigen::SelfAdjointEigenSolver<M3<Scalar>> eig(N, Eigen::EigenvaluesOnly);
    const Scalar trace = N.trace();
    const Scalar score = trace > Scalar(0) ? eig.eigenvalues()(0) / trace : Scalar(0);
    if (score > best_score) {
      best_score = score;
      best_N = N;
      best_b = b;
      best_Q = Q;
    }
  }
  const V3<Scalar> g = best_N.ldlt().solve(best_b);  // tan(ψ/2)·axis
  const Scalar gn = g.norm();
  const M3<Scalar> R =
      gn == Scalar(0)
          ? M3<Scalar>::Identity()
          : M3<Scalar>(
                Eigen::AngleAxis<Scalar>(Scalar(2) * std::atan(gn), g / gn).toRotationMatrix());
  return R * best_Q;
}

// Daniilidis (1999): X's unit dual quaternion (q, q'), q' = ½·t·q, from all motions at once.
// Returns false when the two-dimensional null space cannot be combined into a unit dual
// quaternion (no real root of the constraint; not seen on sets that pass check_motions).
template <typename Scalar>
bool daniilidis(const std::vector<Motion<Scalar>>& m, M3<Scalar>& RX, V3<Scalar>& tX) {
  using M8 = Eigen::Matrix<Scalar, 8, 8>;
  using Q = Eigen::Quaternion<Scalar>;
  M8 N = M8::Zero();
  Eigen::Matrix<Scalar, 6, 8> S;
  for (const auto& k : m) {
    Q qa(k.RA), qb(k.RB);
    if (qa.w() < Scalar(0)) qa.coeffs() = -qa.coeffs();
    if (qb.w() < Scalar(0)) qb.coeffs() = -qb.coeffs();
    // q' = ½ (0, t) ⊗ q.
    const Q da = Q(Scalar(0), k.tA.x(), k.tA.y(), k.tA.z()) * qa;
    const Q db = Q(Scalar(0), k.tB.x(), k.tB.y(), k.tB.z()) * qb;
    const V3<Scalar> a = qa.vec(), b = qb.vec();
    const V3<Scalar> a1 = da.vec() / Scalar(2), b1 = db.vec() / Scalar(2);
    S.setZero();
    S.template block<3, 1>(0, 0) = a - b;
    S.template block<3, 3>(0, 1) = skew<Scalar>(a + b);
    S.template block<3, 1>(3, 0) = a1 - b1;
    S.template block<3, 3>(3, 1) = skew<Scalar>(a1 + b1);
    S.template block<3, 1>(3, 4) = a - b;
    S.template block<3, 3>(3, 5) = skew<Scalar>(a + b);
    N.noalias() += S.transpose() * S;
  }
  const Eigen::SelfAdjointEigenSolver<M8> eig(N);
  const Eigen::Matrix<Scalar, 8, 1> v1 = eig.eigenvectors().col(0), v2 = eig.eigenvectors().col(1);
  const auto u1 = v1.template head<4>(), w1 = v1.template tail<4>();
  const auto u2 = v2.template head<4>(), w2 = v2.template tail<4>();
  // x = λ₁ v1 + λ₂ v2 with q·q' = 0: c₂ λ₁² + c₁ λ₁λ₂ + c₀ λ₂² = 0, two roots (λ₁ : λ₂) written
  // homogeneously, (r : c₂) and (c₀ : r) with r = −(c₁ + sign(c₁)·√disc)/2 (no cancellation, no
  // division). The null space also holds the spurious (0, q) whose rotation part vanishes, so
  // the root with the larger share |q|² / (λ₁² + λ₂²) is taken; then |q| = 1 fixes the scale.
  const Scalar c2 = u1.dot(w1), c1 = u1.dot(w2) + u2.dot(w1), c0 = u2.dot(w2);
  const auto norm_q = [&](Scalar a1, Scalar a2) {
    return a1 * a1 * u1.squaredNorm() + Scalar(2) * a1 * a2 * u1.dot(u2) +
           a2 * a2 * u2.squaredNorm();
  };
  const Scalar disc = c1 * c1 - Scalar(4) * c2 * c0;
  if (disc < Scalar(0)) return false;
  const Scalar r = -(c1 + std::copysign(std::sqrt(disc), c1)) / Scalar(2);
  Scalar l1 = Scalar(0), l2 = Scalar(0), best = -Scalar(1);
  for (const auto& [a1, a2] :
       {std::pair<Scalar, Scalar>(r, c2), std::pair<Scalar, Scalar>(c0, r)}) {
    const Scalar len2 = a1 * a1 + a2 * a2;
    if (!(len2 > Scalar(0))) continue;
    const Scalar share = norm_q(a1, a2) / len2;
    if (share > best) {
      best = share;
      l1 = a1;
      l2 = a2;
    }
  }
  const Scalar n2 = norm_q(l1, l2);
  if (!(n2 > Scalar(0))) return false;
  const Scalar l = Scalar(1) / std::sqrt(n2);
  const Eigen::Matrix<Scalar, 4, 1> q4 = l * (l1 * u1 + l2 * u2), d4 = l * (l1 * w1 + l2 * w2);
  const Q q(q4[0], q4[1], q4[2], q4[3]), d(d4[0], d4[1], d4[2], d4[3]);
  RX = q.normalized().toRotationMatrix();
  tX = (Q(Scalar(2) * d.coeffs()) * q.conjugate()).vec();  // t = 2 q' q*
  return true;
}

// Y given X: the chordal mean of the rotations of D_i⁻¹ X B_i and the mean translation.
template <typename Scalar>
Pose3<Scalar> target_pose(const std::vector<Pose3<Scalar>>& D, const std::vector<Pose3<Scalar>>& B,
                          const Pose3<Scalar>& X) {
  M3<Scalar> Rsum = M3<Scalar>::Zero();
  V3<Scalar> tsum = V3<Scalar>::Zero();
  for (std::size_t i = 0; i < D.size(); ++i) {
    const Pose3<Scalar> Yi = inverse_pose<Scalar>(D[i]) * X * B[i];
    Rsum += Yi.linear();
    tsum += Yi.translation();
  }
  return pose_unchecked<Scalar>(nearest_rotation<Scalar>(Rsum), tsum / Scalar(D.size()));
}

// Residual of one pair and its Jacobian with respect to (φx, ρx, φy, ρy) of the retraction
// R ← R·Exp(φ), t ← t + R·ρ. r = (Log(R_Bᵀ R_P), t_P − t_B), P = X⁻¹ D Y:
//   ∂r_R/∂φx = −Jr⁻¹(r_R)·R_Pᵀ   ∂r_R/∂φy = Jr⁻¹(r_R)
//   ∂r_t/∂φx = [t_P]×   ∂r_t/∂ρx = −I   ∂r_t/∂ρy = R_P
template <typename Scalar>
void residual_and_jacobian(const Pose3<Scalar>& D, const Pose3<Scalar>& B, const Pose3<Scalar>& X,
                           const Pose3<Scalar>& Y, Eigen::Matrix<Scalar, 6, 1>& r,
                           Eigen::Matrix<Scalar, 6, 12>* J) {
  const M3<Scalar> RXt = X.linear().transpose();
  const M3<Scalar> RP = RXt * D.linear() * Y.linear();
  const V3<Scalar> tP = RXt * (D.linear() * Y.translation() + D.translation() - X.translation());
  const V3<Scalar> rR = so3_log<Scalar>(M3<Scalar>(B.linear().transpose() * RP));
  r.template head<3>() = rR;
  r.template tail<3>() = tP - B.translation();
  if (J == nullptr) return;
  const M3<Scalar> Jinv = so3_right_jacobian_inverse<Scalar>(rR);
  J->setZero();
  J->template block<3, 3>(0, 0) = -Jinv * RP.transpose();
  J->template block<3, 3>(0, 6) = Jinv;
  J->template block<3, 3>(3, 0) = skew<Scalar>(tP);
  J->template block<3, 3>(3, 3) = -M3<Scalar>::Identity();
  J->template block<3, 3>(3, 9) = RP;
}

// X, Y moved by a 12-vector (φx, ρx, φy, ρy) through the retraction.
template <typename Scalar>
void retract(Pose3<Scalar>& X, Pose3<Scalar>& Y, const Eigen::Matrix<Scalar, 12, 1>& d) {
  const auto move = [](Pose3<Scalar>& T, const V3<Scalar>& phi, const V3<Scalar>& rho) {
    const M3<Scalar> R = T.linear();
    T.translation() += R * rho;
    // Re-project: keeps the rotation exactly orthonormal over many steps.
    T.linear() = nearest_rotation<Scalar>(R * so3_exp<Scalar>(phi));
  };
  move(X, d.template segment<3>(0), d.template segment<3>(3));
  move(Y, d.template segment<3>(6), d.template segment<3>(9));
}

template <typename Scalar>
HandEyeResiduals<Scalar> residuals(const std::vector<Pose3<Scalar>>& D,
                                   const std::vector<Pose3<Scalar>>& B, const Pose3<Scalar>& X,
                                   const Pose3<Scalar>& Y) {
  HandEyeResiduals<Scalar> out;
  out.per_pair.reserve(D.size());
  Scalar sr = Scalar(0), st = Scalar(0);
  const Pose3<Scalar> X_inv = inverse_pose<Scalar>(X);
  for (std::size_t i = 0; i < D.size(); ++i) {
    const Pose3<Scalar> P = X_inv * D[i] * Y;
    HandEyePairResidual<Scalar> p;
    p.rotation = rotation_angle<Scalar>(M3<Scalar>(B[i].linear().transpose() * P.linear()));
    p.translation = (P.translation() - B[i].translation()).norm();
    sr += p.rotation * p.rotation;
    st += p.translation * p.translation;
    out.rotation_max = std::max(out.rotation_max, p.rotation);
    out.translation_max = std::max(out.translation_max, p.translation);
    out.per_pair.push_back(p);
  }
  if (!D.empty()) {
    out.rotation_rms = std::sqrt(sr / Scalar(D.size()));
    out.translation_rms = std::sqrt(st / Scalar(D.size()));
  }
  return out;
}

template <typename Scalar>
void split(const std::vector<HandEyePair<Scalar>>& pairs, HandEyeSetup setup,
           std::vector<Pose3<Scalar>>& D, std::vector<Pose3<Scalar>>& B) {
  D.clear();
  B.clear();
  D.reserve(pairs.size());
  B.reserve(pairs.size());
  for (const auto& p : pairs) {
    D.push_back(robot_pose<Scalar>(p, setup));
    B.push_back(p.camera_T_target);
  }
}

// Levenberg–Marquardt over X and Y with fixed weights; returns the iterations used and whether
// it converged (step below tolerance or no further decrease possible).
template <typename Scalar>
bool levenberg_marquardt(const std::vector<Pose3<Scalar>>& D, const std::vector<Pose3<Scalar>>& B,
                         Pose3<Scalar>& X, Pose3<Scalar>& Y, Scalar w_rot, Scalar w_trans,
                         int max_iterations, int& iterations) {
  using V12 = Eigen::Matrix<Scalar, 12, 1>;
  using M12 = Eigen::Matrix<Scalar, 12, 12>;
  const auto cost_of = [&](const Pose3<Scalar>& Xc, const Pose3<Scalar>& Yc) {
    Scalar c = Scalar(0);
    Eigen::Matrix<Scalar, 6, 1> r;
    for (std::size_t i = 0; i < D.size(); ++i) {
      residual_and_jacobian<Scalar>(D[i], B[i], Xc, Yc, r, nullptr);
      c += w_rot * w_rot * r.template head<3>().squaredNorm() +
           w_trans * w_trans * r.template tail<3>().squaredNorm();
    }
    return c;
  };
  // Step tolerance: relative to the problem's length scale for the ρ parts.
  Scalar scale = Scalar(1);
  for (const auto& b : B) scale = std::max(scale, b.translation().norm());
  const Scalar step_tol = Scalar(64) * std::numeric_limits<Scalar>::epsilon();
  Scalar cost = cost_of(X, Y);
  Scalar lambda = Scalar(1e-6);
  Eigen::Matrix<Scalar, 6, 1> r;
  Eigen::Matrix<Scalar, 6, 12> J;
  for (int it = 0; it < max_iterations; ++it) {
    ++iterations;
    M12 H = M12::Zero();
    V12 g = V12::Zero();
    for (std::size_t i = 0; i < D.size(); ++i) {
      residual_and_jacobian<Scalar>(D[i], B[i], X, Y, r, &J);
      J.template topRows<3>() *= w_rot;
      J.template bottomRows<3>() *= w_trans;
      r.template head<3>() *= w_rot;
      r.template tail<3>() *= w_trans;
      H.noalias() += J.transpose() * J;
      g.noalias() += J.transpose() * r;
    }
    // Try steps with growing damping until the cost decreases or the step vanishes.
    while (true) {
      M12 Hd = H;
      for (int k = 0; k < 12; ++k) Hd(k, k) += lambda * std::max(H(k, k), Scalar(1e-30));
      const V12 d = Hd.ldlt().solve(-g);
      V12 scaled = d;
      scaled.template segment<3>(3) /= scale;
      scaled.template segment<3>(9) /= scale;
      const bool tiny = !(scaled.norm() > step_tol);  // also catches a NaN step
      if (tiny) return true;
      Pose3<Scalar> Xn = X, Yn = Y;
      retract<Scalar>(Xn, Yn, d);
      const Scalar c = cost_of(Xn, Yn);
      if (c < cost) {
        X = Xn;
        Y = Yn;
        const bool small_gain =
            cost - c <= Scalar(4) * std::numeric_limits<Scalar>::epsilon() * cost;
        cost = c;
        lambda = std::max(lambda / Scalar(10), Scalar(1e-12));
        if (small_gain || scaled.norm() <= Scalar(1e3) * step_tol) return true;
        break;
      }
      lambda *= Scalar(10);
      if (lambda > Scalar(1e12)) return true;  // no descent left: at the minimum to round-off
    }
  }
  return false;
}

}  // namespace hand_eye
}  // namespace detail

/// The degeneracy and rigidity tests of the calibration (see the header comment) without
/// solving: status ok, or the reason the set cannot determine X, with a message naming the
/// offending motion (pose indices i, j).
/// @throws Error if a pose is not rigid or the options are invalid.
template <typename Scalar>
HandEyeStatus check_hand_eye_pairs(const std::vector<HandEyePair<Scalar>>& pairs,
                                   HandEyeSetup setup, const HandEyeOptions<Scalar>& options = {},
                                   std::string* message = nullptr) {
  namespace he = detail::hand_eye;
  he::require_pairs<Scalar>(pairs, "check_hand_eye_pairs");
  he::require_options<Scalar>(options);
  std::vector<Pose3<Scalar>> D, B;
  he::split<Scalar>(pairs, setup, D, B);
  const auto c = he::check_motions<Scalar>(he::motions<Scalar>(D, B), pairs.size(), options);
  if (message != nullptr) *message = c.message;
  return c.status;
}

/// Per-pair and aggregate residuals of a calibration (X, Y) on `pairs` (see the header comment).
/// @throws Error if a pose is not rigid.
template <typename Scalar>
HandEyeResiduals<Scalar> hand_eye_residuals(const std::vector<HandEyePair<Scalar>>& pairs,
                                            HandEyeSetup setup,
                                            const Pose3<Scalar>& camera_link_T_camera,
                                            const Pose3<Scalar>& target_link_T_target) {
  namespace he = detail::hand_eye;
  he::require_pairs<Scalar>(pairs, "hand_eye_residuals");
  detail::require(is_rigid<Scalar>(camera_link_T_camera) && is_rigid<Scalar>(target_link_T_target),
                  "hand_eye_residuals: X and Y must be rigid");
  std::vector<Pose3<Scalar>> D, B;
  he::split<Scalar>(pairs, setup, D, B);
  return he::residuals<Scalar>(D, B, camera_link_T_camera, target_link_T_target);
}

/// The refinement alone from a given (X, Y) (see the header comment). Does not run the
/// degeneracy tests (call check_hand_eye_pairs for that); status ok or not_converged.
/// @throws Error if a pose (pairs, X0, Y0) is not rigid, the options are invalid, or pairs is
/// empty.
template <typename Scalar>
HandEyeResult<Scalar> refine_hand_eye(const std::vector<HandEyePair<Scalar>>& pairs,
                                      HandEyeSetup setup,
                                      const Pose3<Scalar>& camera_link_T_camera0,
                                      const Pose3<Scalar>& target_link_T_target0,
                                      const HandEyeOptions<Scalar>& options = {}) {
  namespace he = detail::hand_eye;
  he::require_pairs<Scalar>(pairs, "refine_hand_eye");
  he::require_options<Scalar>(options);
  detail::require(!pairs.empty(), "refine_hand_eye: no pairs");
  detail::require(
      is_rigid<Scalar>(camera_link_T_camera0) && is_rigid<Scalar>(target_link_T_target0),
      "refine_hand_eye: the initial X and Y must be rigid");
  std::vector<Pose3<Scalar>> D, B;
  he::split<Scalar>(pairs, setup, D, B);
  HandEyeResult<Scalar> out;
  out.setup = setup;
  out.method = HandEyeMethod::refined;
  Pose3<Scalar> X = camera_link_T_camera0, Y = target_link_T_target0;
  const bool estimate =
      options.rotation_sigma == Scalar(0) || options.translation_sigma == Scalar(0);
  const int rounds = estimate ? options.reweight_rounds : 1;
  const Scalar floor = std::sqrt(std::numeric_limits<Scalar>::epsilon());
  bool converged = true;
  Scalar sr = options.rotation_sigma, st = options.translation_sigma;
  for (int round = 0; round < rounds; ++round) {
    if (estimate) {
      // σ² = mean squared residual component (3 per pair and kind).
      Scalar er = Scalar(0), et = Scalar(0);
      Eigen::Matrix<Scalar, 6, 1> r;
      for (std::size_t i = 0; i < D.size(); ++i) {
        he::residual_and_jacobian<Scalar>(D[i], B[i], X, Y, r, nullptr);
        er += r.template head<3>().squaredNorm();
        et += r.template tail<3>().squaredNorm();
      }
      const Scalar m = Scalar(3 * D.size());
      if (options.rotation_sigma == Scalar(0)) sr = std::max(std::sqrt(er / m), floor);
      if (options.translation_sigma == Scalar(0)) st = std::max(std::sqrt(et / m), floor);
    }
    converged = he::levenberg_marquardt<Scalar>(D, B, X, Y, Scalar(1) / sr, Scalar(1) / st,
                                                options.max_iterations, out.iterations);
  }
  out.camera_link_T_camera = X;
  out.target_link_T_target = Y;
  out.rotation_sigma = sr;
  out.translation_sigma = st;
  out.residuals = he::residuals<Scalar>(D, B, X, Y);
  if (!converged) {
    out.status = HandEyeStatus::not_converged;
    out.message = "the refinement did not converge in " + std::to_string(options.max_iterations) +
                  " iterations";
  }
  return out;
}

/// Hand-eye calibration from pose pairs (see the header comment): X = base_T_camera
/// (eye-to-hand) or flange_T_camera (eye-in-hand) and the nuisance Y, with residuals.
/// Degenerate or inconsistent sets give a status (result.ok() false) and identity poses.
/// @throws Error if a pose is not rigid (rotation within √ε, finite translation) or the
/// options are invalid.
template <typename Scalar>
HandEyeResult<Scalar> calibrate_hand_eye(const std::vector<HandEyePair<Scalar>>& pairs,
                                         HandEyeSetup setup, HandEyeMethod method,
                                         const HandEyeOptions<Scalar>& options = {}) {
  namespace he = detail::hand_eye;
  he::require_pairs<Scalar>(pairs, "calibrate_hand_eye");
  he::require_options<Scalar>(options);
  HandEyeResult<Scalar> out;
  out.setup = setup;
  out.method = method;
  std::vector<Pose3<Scalar>> D, B;
  he::split<Scalar>(pairs, setup, D, B);
  const std::vector<he::Motion<Scalar>> m = he::motions<Scalar>(D, B);
  out.motions = m.size();
  const auto c = he::check_motions<Scalar>(m, pairs.size(), options);
  if (c.status != HandEyeStatus::ok) {
    out.status = c.status;
    out.message = c.message;
    return out;
  }
  const HandEyeMethod closed = method == HandEyeMethod::refined ? options.seed : method;
  he::M3<Scalar> RX;
  he::V3<Scalar> tX;
  if (closed == HandEyeMethod::daniilidis) {
    if (!he::daniilidis<Scalar>(m, RX, tX)) {
      // Fall back on Park–Martin's rotation (documented; not seen on sets that pass the checks).
      RX = he::park_rotation<Scalar>(m);
      tX = he::solve_translation<Scalar>(m, RX);
    }
  } else {
    RX = closed == HandEyeMethod::tsai_lenz ? he::tsai_rotation<Scalar>(m)
                                            : he::park_rotation<Scalar>(m);
    tX = he::solve_translation<Scalar>(m, RX);
  }
  const Pose3<Scalar> X = detail::pose_unchecked<Scalar>(RX, tX);
  const Pose3<Scalar> Y = he::target_pose<Scalar>(D, B, X);
  if (method != HandEyeMethod::refined) {
    out.camera_link_T_camera = X;
    out.target_link_T_target = Y;
    out.residuals = he::residuals<Scalar>(D, B, X, Y);
    return out;
  }
  HandEyeResult<Scalar> r = refine_hand_eye<Scalar>(pairs, setup, X, Y, options);
  r.motions = m.size();
  return r;
}

}  // namespace scrubplan
