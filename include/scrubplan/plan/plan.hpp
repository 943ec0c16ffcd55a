// scrubplan/plan/plan.hpp — one depth frame to a tool path: region → scan lines → normals → tool
// frames in the base frame (the data flow of DESIGN.md, paper §3.2 and §4.2).
//
//   plan_frame(camera_cloud, options)
//     1. the region: automatic (nearest camera-facing surface), a pixel rectangle, or a box in
//        the base or camera frame (surface/region.hpp);
//     2. N scan lines with median filter, point spacing s, cubic interpolation and constant
//        arc-length samples at step l (surface/scan_lines.hpp);
//     3. normals at the samples by the paper's dual triangulation over neighbouring lines (or
//        the PCA baseline), oriented toward the camera (surface/normals.hpp; or read from the
//        dense estimate over the cloud, surface/dense_normals.hpp);
//     4. tool frames (K = −n, I along the tangent), the contour-angle threshold or the smooth
//        mode, flange poses behind the contact point, RPY — all in the base frame through
//        base_T_camera (frames/tool_frame.hpp).
// Each stage is timed. Expected failures (no region, no line kept) come back as a status with
// a message; misuse (bad options) throws scrubplan::Error from the stage that checks it.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "scrubplan/frames/pose.hpp"
#include "scrubplan/frames/tool_frame.hpp"
#include "scrubplan/surface/camera.hpp"
#include "scrubplan/surface/cloud.hpp"
#include "scrubplan/surface/dense_normals.hpp"
// Not used here: for apps/scrubplan_plan.cpp, which grades the plan's normals with
// compare_normals() and had it through this header (until it includes normal_error.hpp itself).
#include "scrubplan/surface/normal_error.hpp"
#include "scrubplan/surface/normals.hpp"
#include "scrubplan/surface/region.hpp"
#include "scrubplan/surface/scan_lines.hpp"

namespace scrubplan {

/// automatic: auto_region (optionally cropped by `box`); rect: the pixel ROI; box: the points
/// inside `box`.
enum class RegionMode { automatic, rect, box };
/// dual_triangulation: the paper's estimator on the sampled scan-line grid; pca: the PCA
/// baseline on the same grid; dense: the dense dual triangulation of the organized cloud
/// (radius and box smoothing from `dense`), read at each sample's pixel.
enum class GridNormalMethod { dual_triangulation, pca, dense };

inline const char* to_string(GridNormalMethod m) {
  switch (m) {
    case GridNormalMethod::pca:
      return "pca";
    case GridNormalMethod::dense:
      return "dense-dual-triangulation";
    case GridNormalMethod::dual_triangulation:
      break;
  }
  return "dual-triangulation";
}

template <typename Scalar>
struct PlanOptions {
  RegionMode region = RegionMode::automatic;
  PixelRect roi{};  ///< RegionMode::rect
  /// RegionMode::box: the region; RegionMode::automatic: a crop (empty box = none).
  Eigen::AlignedBox<Scalar, 3> box{};
  bool box_in_base = false;  ///< the box is in the base frame (else the camera frame)
  AutoRegionOptions<Scalar> auto_region{};  ///< RegionMode::automatic
  ScanLineOptions<Scalar> scan{};           ///< lines, s, l, w, serpentine, orientation
  GridNormalMethod normals = GridNormalMethod::dual_triangulation;
  GridNormalOptions<Scalar> normal_options{};
  /// GridNormalMethod::dense: the estimator's options (radius 8 px, 9 × 9 box smoothing by
  /// default), and the intrinsics that map samples to pixels (estimated from the cloud when
  /// not given; see estimate_intrinsics).
  DenseNormalOptions<Scalar> dense = [] {
    DenseNormalOptions<Scalar> d;
    d.radius = 8;
    d.smoothing = 4;
    return d;
  }();
  std::optional<PinholeIntrinsics<Scalar>> intrinsics;
  /// Mode, θ̄, flange_T_tool. Default: the deviation threshold (the tool axis stays within θ̄
  /// of −n; see frames/tool_frame.hpp), θ̄ = 5°, the 0.10 m brush.
  PathFrameOptions<Scalar> frames = [] {
    PathFrameOptions<Scalar> f;
    f.mode = OrientationMode::deviation_threshold;
    return f;
  }();
  /// The camera in the robot base (hand-eye result); identity: the base frame is the camera's.
  Pose3<Scalar> base_T_camera = Pose3<Scalar>::Identity();
  /// The brush is symmetric about its axis K: on lines that run backwards (serpentine) the
  /// frames are turned by π about K (I → −I, J → −J), so that the tool keeps its roll about K
  /// from line to line instead of the wrist spinning half a turn at every line change. The
  /// contact points, K and the flange positions are unchanged.
  bool symmetric_tool = false;
};

enum class PlanStatus { ok, no_region, no_lines, no_intrinsics, too_many_samples };

inline const char* to_string(PlanStatus s) {
  switch (s) {
    case PlanStatus::ok:
      return "ok";
    case PlanStatus::no_region:
      return "no region";
    case PlanStatus::no_lines:
      return "no scan line";
    case PlanStatus::no_intrinsics:
      return "no intrinsics";
    case PlanStatus::too_many_samples:
      return "too many samples";
  }
  return "unknown";
}

/// Wall-clock seconds of each stage.
struct PlanTimings {
  double region = 0, scan_lines = 0, normals = 0, frames = 0, total = 0;
};

template <typename Scalar>
struct Plan {
  PlanStatus status = PlanStatus::ok;
  std::string message;
  RegionMask region;
  ScanLines<Scalar> lines;
  GridNormals<Scalar> normals;             ///< camera frame, one column per sample
  std::vector<PathFrames<Scalar>> frames;  ///< base frame, one per kept line
  PlanTimings timings;

  bool ok() const { return status == PlanStatus::ok; }
  std::size_t samples() const { return lines.samples(); }
  /// Max over lines of the Fig. 4 interpolation error (m).
  Scalar max_interpolation_error() const {
    Scalar e = 0;
    for (const auto& l : lines.lines) e = std::max(e, l.error.max);
    return e;
  }
  /// Samples with a commanded pose / orientation updates made / held (threshold skips).
  std::size_t with_pose() const { return sum(&PathReport<Scalar>::with_pose); }
  std::size_t updates() const { return sum(&PathReport<Scalar>::updates); }
  std::size_t held() const { return sum(&PathReport<Scalar>::held); }
  /// Max angle between the commanded tool axis and −n (rad).
  Scalar max_axis_error() const {
    Scalar e = 0;
    for (const auto& f : frames) e = std::max(e, f.report.max_axis_error);
    return e;
  }

 private:
  std::size_t sum(std::size_t PathReport<Scalar>::*field) const {
    std::size_t n = 0;
    for (const auto& f : frames) n += f.report.*field;
    return n;
  }
};

namespace detail {

// The normal of each sample's pixel (the nearest pixel; its 3 × 3 neighbourhood when that one
// has none): `at(u, v, n)` gives pixel (u, v)'s normal in n and its triangle count (0: none).
template <typename Scalar, typename At>
GridNormals<Scalar> read_at_samples(
    const std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>>& grid,
    const PinholeIntrinsics<Scalar>& K, At&& at) {
  GridNormals<Scalar> out;
  out.normals.resize(grid.size());
  out.count.resize(grid.size());
  for (std::size_t i = 0; i < grid.size(); ++i) {
    const Eigen::Index n = grid[i].cols();
    out.normals[i].setZero(3, n);
    out.count[i].assign(static_cast<std::size_t>(n), 0);
    for (Eigen::Index j = 0; j < n; ++j) {
      const auto uv = K.project(grid[i].col(j));
      bool found = false;
      if (uv) {
        const long u0 = std::lround(double((*uv)(0))), v0 = std::lround(double((*uv)(1)));
        for (int ring = 0; ring <= 1 && !found; ++ring) {
          for (long dv = -ring; dv <= ring && !found; ++dv) {
            for (long du = -ring; du <= ring && !found; ++du) {
              Eigen::Matrix<Scalar, 3, 1> nrm;
              const int used = at(u0 + du, v0 + dv, nrm);
              if (used == 0) continue;
              out.normals[i].col(j) = nrm;
              out.count[i][static_cast<std::size_t>(j)] = static_cast<std::uint8_t>(used);
              found = true;
            }
          }
        }
      }
      if (!found) ++out.missing;
    }
  }
  return out;
}

// Dense dual-triangulation normals over `bounds` (the region's bounding box, or a band of it),
// read at each sample's pixel (read_at_samples). Without smoothing each normal depends on its
// pixel's neighbours alone, so it is computed at the pixels read only (the same arithmetic as
// over the whole bounds, a few pixels per sample instead of every pixel of the bounds).
template <typename Scalar, typename Source>
GridNormals<Scalar> dense_at_samples(
    const Source& cloud, const PixelRect& bounds,
    const std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>>& grid,
    const PinholeIntrinsics<Scalar>& K, DenseNormalOptions<Scalar> d) {
  d.viewpoint.setZero();
  if (d.smoothing == 0) {
    detail::require(d.radius >= 1, "dense normals: radius must be >= 1, got ", d.radius);
    const std::size_t W = cloud.width, H = cloud.height;
    const auto r = static_cast<std::size_t>(d.radius);
    return read_at_samples(grid, K, [&](long u, long v, Eigen::Matrix<Scalar, 3, 1>& n) {
      if (u < long(bounds.u0) || v < long(bounds.v0) || u >= long(bounds.u1) ||
          v >= long(bounds.v1) || u >= long(W) || v >= long(H)) {
        return 0;
      }
      const std::size_t at = std::size_t(v) * W + std::size_t(u);
      if constexpr (std::is_same_v<Source, PointCloud<Scalar>>) {
        if (!PointCloud<Scalar>::is_valid(cloud.points[at])) return 0;
        return dual_at_pixel(cloud.points, W, H, std::size_t(u), std::size_t(v), r, d, n);
      } else {
        if (!cloud.valid(at)) return 0;
        return dual_at(cloud, std::size_t(u), std::size_t(v), r, d, n);
      }
    });
  }
  // Work on a crop: the bounds and the margin its pixels' neighbours and
  // smoothing windows reach (small arrays: no pass over, or page faults on, the whole image).
  const std::size_t margin = static_cast<std::size_t>(d.radius + d.smoothing) + 2;
  const std::size_t cu0 = bounds.u0 > margin ? bounds.u0 - margin : 0;
  const std::size_t cv0 = bounds.v0 > margin ? bounds.v0 - margin : 0;
  const std::size_t cu1 = std::min(cloud.width, bounds.u1 + margin);
  const std::size_t cv1 = std::min(cloud.height, bounds.v1 + margin);
  PointCloud<Scalar> crop(cu1 - cu0, cv1 - cv0);
  for (std::size_t v = cv0; v < cv1; ++v) {
    for (std::size_t u = cu0; u < cu1; ++u) {
      crop.points[(v - cv0) * crop.width + (u - cu0)] = cloud.point(u, v);
    }
  }
  d.u_begin = bounds.u0 - cu0;
  d.v_begin = bounds.v0 - cv0;
  d.u_end = bounds.u1 - cu0;
  d.v_end = bounds.v1 - cv0;
  const DenseNormals<Scalar> dense = dense_dual_triangulation_normals(crop, d);
  return read_at_samples(grid, K, [&](long u, long v, Eigen::Matrix<Scalar, 3, 1>& n) {
    u -= long(cu0);
    v -= long(cv0);
    if (u < 0 || v < 0 || u >= long(crop.width) || v >= long(crop.height)) return 0;
    const std::size_t at = std::size_t(v) * crop.width + std::size_t(u);
    if (dense.count[at] == 0) return 0;
    n = dense.normals[at];
    return int(dense.count[at]);
  });
}

}  // namespace detail

/// PlanOptions::symmetric_tool on one line that runs backwards: every pose turned by π about its
/// own K (I → −I, J → −J); the contact points, K and the flange positions are unchanged.
template <typename Scalar>
void turn_symmetric_tool(PathFrames<Scalar>& frames) {
  const Pose3<Scalar> half_turn(
      Eigen::AngleAxis<Scalar>(Scalar(EIGEN_PI), Eigen::Vector3<Scalar>::UnitZ()));
  for (auto& smp : frames.samples) {
    if (!smp.has_pose) continue;
    // Rotating the tool about its own z keeps its origin and K; the flange follows.
    const Pose3<Scalar> flange_T_tool = smp.base_T_flange.inverse() * smp.base_T_tool;
    smp.base_T_tool = smp.base_T_tool * half_turn;
    smp.base_T_flange = smp.base_T_tool * flange_T_tool.inverse();
    smp.tool_rpy = rotation_to_rpy(Eigen::Matrix3<Scalar>(smp.base_T_tool.linear()));
  }
}

namespace detail {

// The automatic region's options of `o`: its auto_region options, cropped by o.box if set.
template <typename Scalar>
AutoRegionOptions<Scalar> auto_region_options(const PlanOptions<Scalar>& o) {
  AutoRegionOptions<Scalar> ao = o.auto_region;
  if (!o.box.isEmpty()) {
    ao.box = o.box;
    ao.box_frame_T_camera =
        o.box_in_base ? o.base_T_camera : Pose3<Scalar>(Pose3<Scalar>::Identity());
  }
  return ao;
}

// The intrinsics the dense normals read samples with: the options', else a depth view's own,
// else estimated from the cloud.
template <typename Scalar>
std::optional<PinholeIntrinsics<Scalar>> intrinsics_of(const PointCloud<Scalar>& cloud,
                                                       const PlanOptions<Scalar>& o) {
  return o.intrinsics ? o.intrinsics : estimate_intrinsics(cloud);
}
template <typename Scalar>
std::optional<PinholeIntrinsics<Scalar>> intrinsics_of(const DepthView<Scalar>& depth,
                                                       const PlanOptions<Scalar>& o) {
  return o.intrinsics ? o.intrinsics : depth.intrinsics();
}

}  // namespace detail

/// Step 1 of plan_frame: the region of `o` (automatic, rect or box) over the cloud (a
/// PointCloud or a DepthView); nullopt with `why` set when there is none or it holds no valid
/// point.
template <typename Scalar, typename Source>
std::optional<RegionMask> plan_region(const Source& camera_cloud, const PlanOptions<Scalar>& o,
                                      std::string& why) {
  RegionMask region;
  switch (o.region) {
    case RegionMode::automatic: {
      AutoRegion a = detail::auto_region<Scalar>(camera_cloud, detail::auto_region_options(o));
      if (!a.region) {
        why = a.message;
        return std::nullopt;
      }
      region = std::move(*a.region);
      break;
    }
    case RegionMode::rect:
      region = region_from_rect(camera_cloud, o.roi);
      break;
    case RegionMode::box:
      region = o.box_in_base ? region_from_box(camera_cloud, o.box, o.base_T_camera)
                             : region_from_box(camera_cloud, o.box);
      break;
  }
  if (region.count == 0) {
    why = "the region holds no valid point";
    return std::nullopt;
  }
  return region;
}

namespace detail {

template <typename Scalar, typename Source>
Plan<Scalar> plan_frame(const Source& camera_cloud, const PlanOptions<Scalar>& o) {
  using clock = std::chrono::steady_clock;
  const auto seconds = [](clock::time_point a, clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  };
  Plan<Scalar> plan;
  const auto t0 = clock::now();
  std::optional<RegionMask> region = plan_region(camera_cloud, o, plan.message);
  if (region) {
    plan.region = std::move(*region);
  } else {
    plan.status = PlanStatus::no_region;
  }
  const auto t1 = clock::now();
  plan.timings.region = seconds(t0, t1);
  if (!plan.ok()) {
    plan.timings.total = plan.timings.region;
    return plan;
  }

  ScanLineOptions<Scalar> scan = o.scan;
  if (scan.orientation == LineOrientation::horizontal) scan.frame_T_camera = o.base_T_camera;
  plan.lines = extract_scan_lines(camera_cloud, plan.region, scan);
  const auto t2 = clock::now();
  plan.timings.scan_lines = seconds(t1, t2);
  if (!plan.lines.too_many_samples.empty()) {  // ScanLineOptions::max_samples
    plan.status = PlanStatus::too_many_samples;
    plan.message = plan.lines.too_many_samples;
    plan.timings.total = seconds(t0, t2);
    return plan;
  }
  if (plan.lines.lines.empty()) {
    plan.status = PlanStatus::no_lines;
    plan.message = "no scan line kept (" + std::to_string(plan.lines.dropped.size()) + " dropped";
    if (!plan.lines.dropped.empty()) plan.message += ", first: " + plan.lines.dropped[0].reason;
    plan.message += ")";
    plan.timings.total = seconds(t0, t2);
    return plan;
  }

  const auto grid = sample_grid(plan.lines);
  GridNormalOptions<Scalar> no = o.normal_options;
  no.viewpoint.setZero();  // camera-frame data: the camera centre is the origin
  if (o.normals == GridNormalMethod::dense) {
    const auto K = detail::intrinsics_of(camera_cloud, o);
    if (!K) {
      plan.status = PlanStatus::no_intrinsics;
      plan.message =
          "dense normals need the camera intrinsics, and the cloud is not a pinhole grid";
      plan.timings.total = seconds(t0, clock::now());
      return plan;
    }
    plan.normals = detail::dense_at_samples(camera_cloud, plan.region.bounds, grid, *K, o.dense);
  } else {
    plan.normals = o.normals == GridNormalMethod::pca ? pca_grid_normals(grid, no)
                                                      : dual_triangulation_normals(grid, no);
  }
  const auto t3 = clock::now();
  plan.timings.normals = seconds(t2, t3);

  plan.frames.reserve(grid.size());
  for (std::size_t i = 0; i < grid.size(); ++i) {
    const auto& smp = plan.lines.lines[i].samples.samples;
    Eigen::Matrix<Scalar, 3, Eigen::Dynamic> tangents(3, static_cast<Eigen::Index>(smp.size()));
    for (std::size_t k = 0; k < smp.size(); ++k) {
      tangents.col(static_cast<Eigen::Index>(k)) = smp[k].tangent;
    }
    plan.frames.push_back(
        plan_tool_frames(grid[i], tangents, plan.normals.normals[i], o.frames, o.base_T_camera));
  }
  if (o.symmetric_tool) {
    for (std::size_t i = 0; i < plan.frames.size(); ++i) {
      if (plan.lines.lines[i].reversed) turn_symmetric_tool(plan.frames[i]);
    }
  }
  const auto t4 = clock::now();
  plan.timings.frames = seconds(t3, t4);
  plan.timings.total = seconds(t0, t4);
  return plan;
}

}  // namespace detail

/// Plans one frame (see the file comment). `camera_cloud` is organized, in the camera frame.
template <typename Scalar>
Plan<Scalar> plan_frame(const PointCloud<Scalar>& camera_cloud, const PlanOptions<Scalar>& o) {
  return detail::plan_frame<Scalar>(camera_cloud, o);
}

/// Plans one frame straight from the camera's depth image: the plan of its deprojected cloud,
/// bit for bit, without making the cloud (see DepthView). Dense normals use the view's
/// intrinsics unless the options give others.
template <typename Scalar>
Plan<Scalar> plan_frame(const DepthView<Scalar>& depth, const PlanOptions<Scalar>& o) {
  return detail::plan_frame<Scalar>(depth, o);
}

}  // namespace scrubplan
