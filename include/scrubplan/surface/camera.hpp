// scrubplan/surface/camera.hpp — the pinhole camera model, raw depth images, and deprojection.
//
// Frames: the camera optical frame (+x right, +y down, +z forward), metres. Pixel (u, v) is
// column u, row v; its centre is at integer coordinates (the PCL/OpenNI convention:
// x = (u − cx)·z / fx, y = (v − cy)·z / fy).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace scrubplan {

/// Pinhole intrinsics of a W × H image, pixels.
template <typename Scalar = double>
struct PinholeIntrinsics {
  std::size_t width = 0;
  std::size_t height = 0;
  Scalar fx = 0, fy = 0, cx = 0, cy = 0;

  /// Throws scrubplan::Error unless the size is positive and fx, fy > 0, cx, cy finite.
  void check() const {
    detail::require(width > 0 && height > 0, "PinholeIntrinsics: image size ", width, " x ", height,
                    " must be positive");
    detail::require(std::isfinite(fx) && std::isfinite(fy) && fx > 0 && fy > 0,
                    "PinholeIntrinsics: fx, fy must be finite and > 0, got ", fx, ", ", fy);
    detail::require(std::isfinite(cx) && std::isfinite(cy),
                    "PinholeIntrinsics: cx, cy must be finite, got ", cx, ", ", cy);
  }

  /// The point at depth z (m, along +z) seen through pixel coordinates (u, v): z times the
  /// pixel's ray ((u − cx)/fx, (v − cy)/fy, 1) (librealsense's order of operations, so a ray per
  /// column and per row serves a whole image: DepthView).
  Eigen::Matrix<Scalar, 3, 1> deproject(Scalar u, Scalar v, Scalar z) const {
    return {z * ((u - cx) / fx), z * ((v - cy) / fy), z};
  }
  /// Pixel coordinates of `camera_p`; nullopt behind the camera (z ≤ 0) or non-finite.
  std::optional<Eigen::Matrix<Scalar, 2, 1>> project(
      const Eigen::Matrix<Scalar, 3, 1>& camera_p) const {
    if (!(camera_p.z() > Scalar(0)) || !camera_p.allFinite()) return std::nullopt;
    return Eigen::Matrix<Scalar, 2, 1>(fx * camera_p.x() / camera_p.z() + cx,
                                       fy * camera_p.y() / camera_p.z() + cy);
  }

  /// The D435-like default of the virtual camera: 640 × 480, fx = fy = 615, cx = 319.5,
  /// cy = 239.5 (a RealSense D435 colour-aligned depth stream at 640 × 480 reports
  /// fx ≈ fy ≈ 610–620 px with the principal point near the image centre).
  static PinholeIntrinsics d435_like() {
    return {640, 480, 615, 615, Scalar(319.5), Scalar(239.5)};
  }
  /// The Kinect v1 / PrimeSense default that PCL's OpenNI grabber uses: 640 × 480, f = 525.
  static PinholeIntrinsics kinect_v1() {
    return {640, 480, 525, 525, Scalar(319.5), Scalar(239.5)};
  }
};

/// A raw 16-bit depth image as a camera delivers it: row-major, 0 = no measurement. The
/// metric depth of a pixel is value · depth_scale (m per unit; 0.001 for millimetres).
struct DepthImage {
  std::size_t width = 0;
  std::size_t height = 0;
  std::vector<std::uint16_t> data;

  std::uint16_t at(std::size_t u, std::size_t v) const {
    detail::require(u < width && v < height, "DepthImage::at(", u, ", ", v, ") outside ", width,
                    " x ", height);
    return data[v * width + u];
  }
};

namespace detail {

template <typename Scalar>
void check_depth_frame(const DepthImage& image, const PinholeIntrinsics<Scalar>& K,
                       Scalar depth_scale, const char* who) {
  K.check();
  detail::require(image.width == K.width && image.height == K.height, who, ": image ", image.width,
                  " x ", image.height, " but intrinsics for ", K.width, " x ", K.height);
  detail::require(image.data.size() == image.width * image.height, who, ": ", image.data.size(),
                  " depth values for ", image.width, " x ", image.height);
  detail::require(std::isfinite(depth_scale) && depth_scale > Scalar(0), who,
                  ": depth_scale must be > 0, got ", depth_scale);
}

}  // namespace detail

/// A raw depth image seen as an organized cloud in the camera frame, without making the cloud:
/// point(u, v) is deproject()'s point of pixel (u, v) to the bit (z = d · depth_scale times the
/// pixel's ray, NaN for d = 0), computed when read from the 16-bit value and one ray per column
/// and per row. A 640 × 480 frame is 0.6 MB of depth against 7.4 MB of double points, so the
/// planners' passes over it (region, scan lines, normals) read an eighth of the memory and skip
/// the deprojection. Accepted wherever a PointCloud is (auto_region, extract_scan_lines,
/// plan_frame, SegmentedPlanner); the results are those of the deprojected cloud, bit for bit.
/// Keeps a reference to the image (which must outlive the view).
template <typename Scalar = double>
class DepthView {
 public:
  using Point = Eigen::Matrix<Scalar, 3, 1>;

  /// @throws scrubplan::Error if the image and intrinsics sizes differ, the image holds another
  ///         number of values, or depth_scale is not finite and > 0.
  DepthView(const DepthImage& image, const PinholeIntrinsics<Scalar>& K, Scalar depth_scale)
      : width(image.width), height(image.height), image_(&image), K_(K), scale_(depth_scale) {
    detail::check_depth_frame(image, K, depth_scale, "DepthView");
    ray_x_.resize(width);
    ray_y_.resize(height);
    for (std::size_t u = 0; u < width; ++u) ray_x_[u] = (static_cast<Scalar>(u) - K.cx) / K.fx;
    for (std::size_t v = 0; v < height; ++v) ray_y_[v] = (static_cast<Scalar>(v) - K.cy) / K.fy;
  }
  DepthView(DepthImage&&, const PinholeIntrinsics<Scalar>&, Scalar) = delete;  // would dangle

  /// Image columns and rows (as PointCloud's).
  std::size_t width = 0, height = 0;

  std::size_t size() const { return width * height; }
  bool organized() const { return height > 1; }
  /// The depth of pixel i = v·width + u (m); NaN where the camera measured nothing (0).
  Scalar z(std::size_t i) const {
    const std::uint16_t d = image_->data[i];
    return d != 0 ? Scalar(d) * scale_ : std::numeric_limits<Scalar>::quiet_NaN();
  }
  /// The point of pixel (u, v) (unchecked): deproject()'s, NaN where nothing was measured.
  Point point(std::size_t u, std::size_t v) const {
    const Scalar zz = z(v * width + u);
    return {zz * ray_x_[u], zz * ray_y_[v], zz};
  }
  /// A measurement at pixel i (the point is finite: depth > 0, finite rays).
  bool valid(std::size_t i) const { return image_->data[i] != 0; }
  /// The invariants were checked at construction (PointCloud::check()'s counterpart).
  void check() const {}
  const PinholeIntrinsics<Scalar>& intrinsics() const { return K_; }
  Scalar depth_scale() const { return scale_; }
  const DepthImage& image() const { return *image_; }
  /// The ray of column u, (u − cx)/fx, and of row v, (v − cy)/fy.
  Scalar ray_x(std::size_t u) const { return ray_x_[u]; }
  Scalar ray_y(std::size_t v) const { return ray_y_[v]; }
  /// The column rays, width of them.
  const Scalar* rays_x() const { return ray_x_.data(); }

 private:
  const DepthImage* image_;
  PinholeIntrinsics<Scalar> K_;
  Scalar scale_;
  std::vector<Scalar> ray_x_, ray_y_;
};

/// Deprojects a depth image into an organized cloud (camera frame, m): pixel (u, v) with raw
/// value d > 0 becomes intrinsics.deproject(u, v, d · depth_scale); d = 0 becomes a NaN point.
/// @throws scrubplan::Error if the image and intrinsics sizes differ or depth_scale ≤ 0.
template <typename Scalar = double>
PointCloud<Scalar> deproject(const DepthImage& image, const PinholeIntrinsics<Scalar>& K,
                             Scalar depth_scale) {
  detail::check_depth_frame(image, K, depth_scale, "deproject");
  const DepthView<Scalar> view(image, K, depth_scale);
  PointCloud<Scalar> cloud(image.width, image.height);
  for (std::size_t v = 0; v < image.height; ++v) {
    for (std::size_t u = 0; u < image.width; ++u) {
      if (view.valid(v * image.width + u)) cloud.points[v * image.width + u] = view.point(u, v);
    }
  }
  return cloud;
}

/// Organizes a camera-frame cloud (e.g. an unorganized PLY) into a K.width × K.height grid: each
/// valid point goes to the pixel nearest its projection; where several land on one pixel the
/// nearest to the camera (smallest z) wins. Points behind the camera or outside the image are
/// left out; `dropped` (optional) counts them and the hidden ones. Normals travel with points.
template <typename Scalar>
PointCloud<Scalar> organize(const PointCloud<Scalar>& cloud, const PinholeIntrinsics<Scalar>& K,
                            std::size_t* dropped = nullptr) {
  K.check();
  cloud.check();
  PointCloud<Scalar> out(K.width, K.height);
  if (cloud.has_normals()) {
    out.normals.assign(out.size(), Eigen::Matrix<Scalar, 3, 1>::Constant(out.quiet_nan()));
  }
  std::size_t lost = 0, placed = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud.points[i];
    const auto uv = cloud.valid(i) ? K.project(p) : std::nullopt;
    if (!uv) {
      lost += cloud.valid(i) ? 1U : 0U;
      continue;
    }
    const Scalar u = std::round((*uv)(0)), v = std::round((*uv)(1));
    if (!(u >= Scalar(0) && v >= Scalar(0) && u < Scalar(K.width) && v < Scalar(K.height))) {
      ++lost;
      continue;
    }
    const std::size_t at = static_cast<std::size_t>(v) * K.width + static_cast<std::size_t>(u);
    auto& slot = out.points[at];
    if (PointCloud<Scalar>::is_valid(slot)) {
      ++lost;  // one of the two is hidden
      if (slot.z() <= p.z()) continue;
    } else {
      ++placed;
    }
    slot = p;
    if (cloud.has_normals()) out.normals[at] = cloud.normals[i];
  }
  if (dropped) *dropped = lost;
  return out;
}

/// The pinhole intrinsics of an organized cloud, recovered from its own points: fx, cx by least
/// squares on u = fx·x/z + cx over the valid pixels, fy, cy likewise on v (exact for a cloud
/// deprojected from a depth image). nullopt when fewer than two distinct rays, or when the fit
/// leaves an RMS residual above `max_rms_px` (not a pinhole grid).
template <typename Scalar>
std::optional<PinholeIntrinsics<Scalar>> estimate_intrinsics(const PointCloud<Scalar>& cloud,
                                                             double max_rms_px = 0.5) {
  cloud.check();
  if (!cloud.organized()) return std::nullopt;
  // Normal equations in double over (a = x/z, u) and (b = y/z, v).
  double n = 0, sa = 0, saa = 0, su = 0, sau = 0, suu = 0;
  double sb = 0, sbb = 0, sv = 0, sbv = 0, svv = 0;
  for (std::size_t v = 0; v < cloud.height; ++v) {
    for (std::size_t u = 0; u < cloud.width; ++u) {
      const auto& p = cloud.points[v * cloud.width + u];
      if (!PointCloud<Scalar>::is_valid(p) || !(p.z() > Scalar(0))) continue;
      const double a = double(p.x()) / double(p.z()), b = double(p.y()) / double(p.z());
      const double uu = double(u), vv = double(v);
      n += 1;
      sa += a;
      saa += a * a;
      su += uu;
      sau += a * uu;
      suu += uu * uu;
      sb += b;
      sbb += b * b;
      sv += vv;
      sbv += b * vv;
      svv += vv * vv;
    }
  }
  const double da = n * saa - sa * sa, db = n * sbb - sb * sb;
  if (n < 2 || !(da > 0) || !(db > 0)) return std::nullopt;
  const double fx = (n * sau - sa * su) / da, cx = (su - fx * sa) / n;
  const double fy = (n * sbv - sb * sv) / db, cy = (sv - fy * sb) / n;
  // Residual sums of squares from the sums: Σ(u − fx a − cx)².
  const double ru =
      suu + fx * fx * saa + n * cx * cx - 2 * fx * sau - 2 * cx * su + 2 * fx * cx * sa;
  const double rv =
      svv + fy * fy * sbb + n * cy * cy - 2 * fy * sbv - 2 * cy * sv + 2 * fy * cy * sb;
  const double rms = std::sqrt(std::max(0.0, (ru + rv) / (2 * n)));
  if (!(fx > 0) || !(fy > 0) || !(rms <= max_rms_px)) return std::nullopt;
  return PinholeIntrinsics<Scalar>{cloud.width, cloud.height, Scalar(fx),
                                   Scalar(fy),  Scalar(cx),   Scalar(cy)};
}

}  // namespace scrubplan
