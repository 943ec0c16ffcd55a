// scrubplan/scene/depth_noise.hpp — a depth-camera noise model for the virtual camera: axial noise
// growing with z², optional lateral noise, disparity and depth-unit quantization, and dropouts
// (random, at grazing incidence, at depth edges). Deterministic for a seed and portable.
//
// For each valid input pixel with depth z and incidence angle θ (between the pixel's viewing
// ray and the surface normal; 0 when no normals are given), in this order:
//  1. axial noise along the pixel ray: z' = z + σ_z(z, θ)·n, n ~ N(0, 1), and the point scaled
//     by z'/z, so it stays on its ray (x, y scale with z);
//     σ_z(z, θ) = axial_base + axial_quadratic·(z − axial_z0)²
//                 + [θ > axial_angle_from] axial_angle·θ² / (√z·(π/2 − θ)²)   (m)
//  2. optional lateral noise: the point moved across the ray by σ_L(θ)·(n_u·z'/fx, n_v·z'/fy),
//     σ_L(θ) = lateral_base_px + lateral_angle_px·θ/(π/2 − θ) pixels (the point then leaves its
//     pixel ray by that many pixels);
//  3. optional disparity quantization (structured light / stereo): disparity f·b/z' rounded to
//     disparity_step pixels, z' = f·b / (rounded disparity);
//  4. depth-unit quantization: z' rounded to a multiple of depth_unit (the raw 16-bit value);
//  5. dropout with probability 1 − (1 − p_base)(1 − p_grazing(θ))(1 − p_edge), where
//     p_grazing ramps linearly from 0 at grazing_start to grazing_max at grazing_end (and stays
//     there above it), and p_edge = edge_dropout for a pixel next to a depth discontinuity (a
//     4-neighbour whose depth differs by more than edge_jump, or an invalid 4-neighbour when
//     edge_at_invalid; the image border is not an edge); also a result outside
//     [min_depth, max_depth] or non-finite is dropped.
// A dropped pixel is NaN in the output and 0 in the mask; a kept pixel is always finite.
//
// Randomness: std::mt19937_64 (its output sequence is fixed by the C++ standard) seeded with the
// seed; every pixel, valid or not, consumes exactly five 64-bit draws in row-major order, so a
// pixel's noise depends only on the seed and its index. Uniforms are (k + ½)·2⁻⁵³ from the top
// 53 bits; normals come from the Box–Muller transform (std::log, std::sqrt, std::cos, std::sin:
// the same bits on any standard library whose libm rounds these alike, unlike
// std::normal_distribution, whose algorithm differs between libstdc++, libc++ and MSVC).
//
// Presets (constants and sources in docs/CAMERA.md):
//  * d435_like() (default): Intel's D400 depth RMS error, RMS = z²·subpixel/(f·B) (Grunnet-
//    Jepsen, Sweetser, Woodfill, "Tuning depth cameras for best performance", Intel white
//    paper) with B = 50 mm, subpixel = 0.08, f = ½·848/tan(90°/2) = 424 px (D435 depth at its
//    recommended 848 × 480; the white paper's 90° HFOV) ⇒ σ_z = 0.003774·z² m; 1 mm depth unit.
//  * kinect_v1(): Nguyen, Izadi, Lovell, "Modeling Kinect Sensor Noise for Improved 3D
//    Reconstruction and Tracking", 3DIMPVT 2012: σ_z = 0.0012 + 0.0019·(z − 0.4)² m, plus
//    0.0001/√z · θ²/(π/2 − θ)² above θ = 60°; lateral σ_L = 0.8 + 0.035·θ/(π/2 − θ) px; and the
//    Kinect's 1/8-pixel disparity steps with f·b = 580 px × 0.075 m (Khoshelham & Elberink,
//    Sensors 2012; ROS kinect_calibration technical notes), which give the ≈9 mm steps at 1.8 m
//    and 1–2 mm steps at 0.7 m seen in data/pcl_kinect (data/README.md).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/scene/virtual_camera.hpp"
#include "scrubplan/surface/camera.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace scrubplan {

/// Parameters of the depth noise model (SI: m, rad). See the header comment for the formulas.
template <typename Scalar = double>
struct DepthNoiseModel {
  // ---- axial noise σ_z(z, θ) (m) ----
  Scalar axial_base = 0;        ///< constant term (m)
  Scalar axial_quadratic = 0;   ///< coefficient of (z − axial_z0)² (1/m)
  Scalar axial_z0 = 0;          ///< offset of the quadratic term (m)
  Scalar axial_angle = 0;       ///< coefficient of θ²/(√z·(π/2 − θ)²) (m^1.5)
  Scalar axial_angle_from = 0;  ///< the angle term applies for θ > this (rad)
  // ---- lateral noise σ_L(θ) (pixels); both 0 = none ----
  Scalar lateral_base_px = 0;   ///< constant term (px)
  Scalar lateral_angle_px = 0;  ///< coefficient of θ/(π/2 − θ) (px)
  // ---- quantization ----
  Scalar disparity_focal_baseline = 0;  ///< f·b (px·m) of the disparity quantizer; 0 = none
  Scalar disparity_step = 0;            ///< disparity quantum (px); 0 = none
  Scalar depth_unit = Scalar(0.001);    ///< depth quantum (m); 0 = none
  // ---- dropouts ----
  Scalar base_dropout = 0;      ///< probability for any pixel
  Scalar grazing_start = 0;     ///< θ (rad) where the grazing ramp starts (p = 0)
  Scalar grazing_end = 0;       ///< θ (rad) where it reaches grazing_max
  Scalar grazing_max = 0;       ///< grazing dropout probability at and above grazing_end
  Scalar edge_jump = 0;         ///< depth discontinuity (m) that makes an edge pixel
  Scalar edge_dropout = 0;      ///< dropout probability of an edge pixel
  bool edge_at_invalid = true;  ///< an invalid 4-neighbour also makes an edge pixel
  Scalar min_depth = 0;         ///< results below are dropped (m)
  Scalar max_depth = std::numeric_limits<Scalar>::infinity();  ///< results above are dropped

  /// No noise, no quantization, no dropout: apply_depth_noise returns the input unchanged.
  static DepthNoiseModel none() {
    DepthNoiseModel m;
    m.depth_unit = 0;
    return m;
  }

  /// The default: a RealSense D435-like active stereo camera (constants: header comment).
  /// Dropouts: 0.1 % random; grazing ramp 70° → 85° up to p = 1 (stereo matching fails on
  /// strongly foreshortened surfaces); edge pixels (jump > 2 cm or next to no data) p = 0.5.
  static DepthNoiseModel d435_like() {
    DepthNoiseModel m;
    m.axial_quadratic = Scalar(0.08 / (424.0 * 0.050));  // subpixel / (f·B) = 0.003774 /m
    m.depth_unit = Scalar(0.001);
    m.base_dropout = Scalar(0.001);
    m.grazing_start = deg(70);
    m.grazing_end = deg(85);
    m.grazing_max = 1;
    m.edge_jump = Scalar(0.02);
    m.edge_dropout = Scalar(0.5);
    return m;
  }

  /// A Kinect v1 / PrimeSense-like structured-light camera: Nguyen et al. 2012 axial and
  /// lateral noise, 1/8-px disparity steps, 1 mm units (OpenNI); dropouts as d435_like().
  static DepthNoiseModel kinect_v1() {
    DepthNoiseModel m = d435_like();
    m.axial_quadratic = Scalar(0.0019);
    m.axial_base = Scalar(0.0012);
    m.axial_z0 = Scalar(0.4);
    m.axial_angle = Scalar(0.0001);
    m.axial_angle_from = deg(60);
    m.lateral_base_px = Scalar(0.8);
    m.lateral_angle_px = Scalar(0.035);
    m.disparity_focal_baseline = Scalar(580.0 * 0.075);
    m.disparity_step = Scalar(0.125);
    return m;
  }

  /// σ_z(z, θ) (m) at depth z > 0 (m) and incidence θ ∈ [0, π/2) (rad).
  Scalar axial_sigma(Scalar z, Scalar theta) const {
    const Scalar dz = z - axial_z0;
    Scalar s = axial_base + axial_quadratic * dz * dz;
    if (axial_angle != Scalar(0) && theta > axial_angle_from) {
      const Scalar g = half_pi() - theta;
      s += axial_angle * theta * theta / (std::sqrt(z) * g * g);
    }
    return s;
  }
  /// σ_L(θ) (pixels) at incidence θ ∈ [0, π/2) (rad).
  Scalar lateral_sigma_px(Scalar theta) const {
    if (lateral_base_px == Scalar(0) && lateral_angle_px == Scalar(0)) return 0;
    return lateral_base_px + lateral_angle_px * theta / (half_pi() - theta);
  }
  /// The grazing dropout probability at incidence θ (rad).
  Scalar grazing_probability(Scalar theta) const {
    if (grazing_max == Scalar(0) || theta <= grazing_start) return 0;
    if (theta >= grazing_end) return grazing_max;
    return grazing_max * (theta - grazing_start) / (grazing_end - grazing_start);
  }
  /// The total dropout probability of a pixel at incidence θ, on an edge or not.
  Scalar dropout_probability(Scalar theta, bool edge) const {
    const Scalar keep = (Scalar(1) - base_dropout) * (Scalar(1) - grazing_probability(theta)) *
                        (Scalar(1) - (edge ? edge_dropout : Scalar(0)));
    return Scalar(1) - keep;
  }

  /// @throws scrubplan::Error unless every coefficient is finite and ≥ 0, the probabilities lie
  /// in [0, 1], grazing_start < grazing_end < π/2 when grazing_max > 0, the two disparity
  /// parameters are both 0 or both > 0, and min_depth < max_depth.
  void check() const {
    const auto nonneg = [](Scalar x) { return std::isfinite(x) && x >= Scalar(0); };
    const auto prob = [](Scalar x) { return std::isfinite(x) && x >= Scalar(0) && x <= Scalar(1); };
    detail::require(nonneg(axial_base) && nonneg(axial_quadratic) && std::isfinite(axial_z0) &&
                        nonneg(axial_angle) && nonneg(axial_angle_from),
                    "DepthNoiseModel: axial coefficients must be finite and >= 0, got ", axial_base,
                    ", ", axial_quadratic, ", ", axial_angle, ", ", axial_angle_from);
    detail::require(nonneg(lateral_base_px) && nonneg(lateral_angle_px),
                    "DepthNoiseModel: lateral coefficients must be finite and >= 0, got ",
                    lateral_base_px, ", ", lateral_angle_px);
    detail::require(nonneg(disparity_focal_baseline) && nonneg(disparity_step) &&
                        ((disparity_focal_baseline > 0) == (disparity_step > 0)),
                    "DepthNoiseModel: disparity_focal_baseline and disparity_step must both be 0 "
                    "or both > 0, got ",
                    disparity_focal_baseline, ", ", disparity_step);
    detail::require(nonneg(depth_unit), "DepthNoiseModel: depth_unit must be >= 0, got ",
                    depth_unit);
    detail::require(prob(base_dropout) && prob(grazing_max) && prob(edge_dropout),
                    "DepthNoiseModel: dropout probabilities must lie in [0, 1], got ", base_dropout,
                    ", ", grazing_max, ", ", edge_dropout);
    detail::require(
        grazing_max == Scalar(0) ||
            (nonneg(grazing_start) && grazing_start < grazing_end && grazing_end <= half_pi()),
        "DepthNoiseModel: need 0 <= grazing_start < grazing_end <= pi/2, got ", grazing_start, ", ",
        grazing_end);
    detail::require(nonneg(edge_jump), "DepthNoiseModel: edge_jump must be >= 0, got ", edge_jump);
    detail::require(nonneg(min_depth) && !std::isnan(max_depth) && min_depth < max_depth,
                    "DepthNoiseModel: need 0 <= min_depth < max_depth, got ", min_depth, ", ",
                    max_depth);
  }

  static constexpr Scalar half_pi() { return Scalar(1.57079632679489661923); }
  static constexpr Scalar deg(double d) { return Scalar(d * 3.14159265358979323846 / 180.0); }
};

/// A noisy frame: the organized cloud as the camera would deliver it (no normals) and its mask.
template <typename Scalar = double>
struct NoisyDepth {
  /// Camera frame (m); NaN where there is no measurement.
  PointCloud<Scalar> camera_p;
  /// 1 where camera_p holds a (finite) measurement, 0 elsewhere.
  std::vector<std::uint8_t> valid;

  std::size_t valid_count() const {
    std::size_t n = 0;
    for (std::uint8_t m : valid) n += m;
    return n;
  }
  /// The raw 16-bit depth image (see quantize_depth).
  DepthImage depth_image(Scalar depth_unit = Scalar(0.001)) const {
    return quantize_depth(camera_p, depth_unit);
  }
};

namespace detail {

/// The portable random source of the noise model: std::mt19937_64 raw bits.
class NoiseRandom {
 public:
  explicit NoiseRandom(std::uint64_t seed) : engine_(seed) {}
  /// A uniform double in (0, 1): (top 53 bits + ½)·2⁻⁵³; never 0 or 1.
  double uniform() { return (static_cast<double>(engine_() >> 11) + 0.5) * 0x1.0p-53; }
  /// Two independent N(0, 1) samples from two uniforms (Box–Muller).
  static void box_muller(double u1, double u2, double& n1, double& n2) {
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double a = 6.283185307179586476925 * u2;
    n1 = r * std::cos(a);
    n2 = r * std::sin(a);
  }
  std::mt19937_64& engine() { return engine_; }

 private:
  std::mt19937_64 engine_;
};

}  // namespace detail

/// Applies the noise model to an organized cloud.
/// @param camera_p the true organized cloud (camera frame, m; NaN = no surface).
/// @param camera_n empty (θ = 0 everywhere), or one normal per pixel (camera frame; the sign
///        does not matter; a NaN or zero normal counts as θ = 0).
/// @param K the intrinsics of the cloud (used by the lateral noise only).
/// @param model the noise model (DepthNoiseModel::d435_like() is the default camera).
/// @param seed the seed: the same inputs and seed give bit-identical output.
/// @throws scrubplan::Error if the cloud is not organized as K says (width, height), the
///         normals are mis-sized, or the model is invalid (DepthNoiseModel::check).
template <typename Scalar>
NoisyDepth<Scalar> apply_depth_noise(const PointCloud<Scalar>& camera_p,
                                     const std::vector<Eigen::Matrix<Scalar, 3, 1>>& camera_n,
                                     const PinholeIntrinsics<Scalar>& K,
                                     const DepthNoiseModel<Scalar>& model, std::uint64_t seed) {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  camera_p.check();
  K.check();
  model.check();
  detail::require(camera_p.width == K.width && camera_p.height == K.height,
                  "apply_depth_noise: cloud ", camera_p.width, " x ", camera_p.height,
                  " but intrinsics for ", K.width, " x ", K.height);
  detail::require(camera_n.empty() || camera_n.size() == camera_p.size(),
                  "apply_depth_noise: ", camera_n.size(), " normals for ", camera_p.size(),
                  " points");
  const std::size_t W = camera_p.width, H = camera_p.height;
  const auto valid_in = [&](std::size_t i) {
    return PointCloud<Scalar>::is_valid(camera_p.points[i]);
  };

  NoisyDepth<Scalar> out;
  out.camera_p = PointCloud<Scalar>(W, H);
  out.valid.assign(W * H, 0);
  detail::NoiseRandom rng(seed);
  const bool lateral = model.lateral_base_px > Scalar(0) || model.lateral_angle_px > Scalar(0);
  for (std::size_t v = 0; v < H; ++v) {
    for (std::size_t u = 0; u < W; ++u) {
      const std::size_t i = v * W + u;
      // Five draws per pixel, always (the schedule keeps pixels independent of each other).
      const double r1 = rng.uniform(), r2 = rng.uniform(), r3 = rng.uniform(), r4 = rng.uniform(),
                   r5 = rng.uniform();
      if (!valid_in(i)) continue;
      const Point& p = camera_p.points[i];
      const Scalar z = p.z();
      if (!(z > Scalar(0))) continue;

      // Incidence angle between the viewing ray and the normal.
      Scalar theta = 0;
      if (!camera_n.empty()) {
        const Point& n = camera_n[i];
        const Scalar nn = n.norm(), pn = p.norm();
        if (std::isfinite(nn) && nn > Scalar(0) && pn > Scalar(0)) {
          const Scalar c = std::min(Scalar(1), std::abs(n.dot(p)) / (nn * pn));
          theta = std::acos(c);
        }
      }

      // Edge: a 4-neighbour with a depth jump (or no data).
      bool edge = false;
      if (model.edge_dropout > Scalar(0)) {
        const auto check_nb = [&](std::size_t j) {
          if (!valid_in(j)) {
            if (model.edge_at_invalid) edge = true;
          } else if (std::abs(camera_p.points[j].z() - z) > model.edge_jump) {
            edge = true;
          }
        };
        if (u > 0) check_nb(i - 1);
        if (u + 1 < W) check_nb(i + 1);
        if (v > 0) check_nb(i - W);
        if (v + 1 < H) check_nb(i + W);
      }
      if (r5 < static_cast<double>(model.dropout_probability(theta, edge))) continue;

      double n_axial = 0, n_u = 0, n_v = 0, spare = 0;
      const Scalar sigma = model.axial_sigma(z, theta);
      if (sigma > Scalar(0) || lateral) detail::NoiseRandom::box_muller(r1, r2, n_axial, n_u);
      if (lateral) detail::NoiseRandom::box_muller(r3, r4, n_v, spare);
      Scalar zn = z + sigma * static_cast<Scalar>(n_axial);
      if (model.disparity_step > Scalar(0)) {
        const Scalar d = model.disparity_focal_baseline / zn;
        const Scalar dq = std::round(d / model.disparity_step) * model.disparity_step;
        zn = dq > Scalar(0) ? model.disparity_focal_baseline / dq : Scalar(0);
      }
      if (model.depth_unit > Scalar(0)) zn = std::round(zn / model.depth_unit) * model.depth_unit;
      if (!(zn > Scalar(0)) || zn < model.min_depth || zn > model.max_depth) continue;
      Point q = p * (zn / z);
      q.z() = zn;
      if (lateral) {
        const Scalar sl = model.lateral_sigma_px(theta);
        q.x() += sl * static_cast<Scalar>(n_u) * zn / K.fx;
        q.y() += sl * static_cast<Scalar>(n_v) * zn / K.fy;
      }
      if (!q.allFinite()) continue;
      out.camera_p.points[i] = q;
      out.valid[i] = 1;
    }
  }
  return out;
}

/// Applies the noise model to a rendered frame, with its smooth normals as the surface normals.
/// @throws scrubplan::Error as the general overload.
template <typename Scalar>
NoisyDepth<Scalar> apply_depth_noise(const DepthRender<Scalar>& frame,
                                     const DepthNoiseModel<Scalar>& model, std::uint64_t seed) {
  return apply_depth_noise(frame.camera_p, frame.smooth_normals, frame.intrinsics, model, seed);
}

}  // namespace scrubplan
