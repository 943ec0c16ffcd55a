// scrubplan/region.hpp — the scrubbing region of an organized cloud: a pixel mask.
//
// From a pixel rectangle, from a 3-D box (in the camera frame, or in another frame such as the
// robot base given `frame_T_camera`), or automatically: the connected surface nearest the camera,
// bounded by depth discontinuities, with an inset margin. Connected means 4-connected through
// valid pixels whose depths differ by at most max_depth_jump_abs + max_depth_jump_rel·z;
// surfaces seen at grazing incidence (the floor, a wall side-on) are left out first, so that a
// person standing or sitting on the floor is not joined to it through the feet or the chair.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "scrubplan/cloud.hpp"
#include "scrubplan/error.hpp"
#include "scrubplan/normals.hpp"

namespace scrubplan {

/// Columns u0 ≤ u < u1, rows v0 ≤ v < v1.
struct PixelRect {
  std::size_t u0 = 0, v0 = 0, u1 = 0, v1 = 0;
  bool empty() const { return u1 <= u0 || v1 <= v0; }
};

/// A pixel mask over an organized cloud: 1 = in the region (always a valid point).
struct RegionMask {
  std::size_t width = 0, height = 0;
  std::vector<std::uint8_t> mask;
  std::size_t count = 0;  ///< pixels in the region
  PixelRect bounds;       ///< bounding rectangle of the region (empty if count == 0)

  bool contains(std::size_t u, std::size_t v) const {
    return u < width && v < height && mask[v * width + u] != 0;
  }
  /// Recomputes count and bounds from mask.
  void update() {
    count = 0;
    bounds = {width, height, 0, 0};
    for (std::size_t v = 0; v < height; ++v) {
      for (std::size_t u = 0; u < width; ++u) {
        if (!mask[v * width + u]) continue;
        ++count;
        bounds.u0 = std::min(bounds.u0, u);
        bounds.v0 = std::min(bounds.v0, v);
        bounds.u1 = std::max(bounds.u1, u + 1);
        bounds.v1 = std::max(bounds.v1, v + 1);
      }
    }
    if (count == 0) bounds = {};
  }
};

/// The valid pixels inside `rect` (clipped to the image).
/// @throws scrubplan::Error if the cloud is not organized.
template <typename Scalar>
RegionMask region_from_rect(const PointCloud<Scalar>& cloud, const PixelRect& rect) {
  cloud.check();
  detail::require(cloud.organized(), "region_from_rect: the cloud is not organized");
  RegionMask r{cloud.width, cloud.height, std::vector<std::uint8_t>(cloud.size(), 0), 0, {}};
  const std::size_t u1 = std::min(rect.u1, cloud.width), v1 = std::min(rect.v1, cloud.height);
  for (std::size_t v = rect.v0; v < v1; ++v) {
    for (std::size_t u = rect.u0; u < u1; ++u) {
      r.mask[v * cloud.width + u] = cloud.valid(v * cloud.width + u) ? 1 : 0;
    }
  }
  r.update();
  return r;
}

/// The valid pixels whose point, mapped by `frame_T_camera`, lies in `box` (that frame, m).
template <typename Scalar>
RegionMask region_from_box(const PointCloud<Scalar>& cloud, const Eigen::AlignedBox<Scalar, 3>& box,
                           const Eigen::Transform<Scalar, 3, Eigen::Isometry>& frame_T_camera =
                               Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity()) {
  cloud.check();
  detail::require(cloud.organized(), "region_from_box: the cloud is not organized");
  RegionMask r{cloud.width, cloud.height, std::vector<std::uint8_t>(cloud.size(), 0), 0, {}};
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (cloud.valid(i) && box.contains(frame_T_camera * cloud.points[i])) r.mask[i] = 1;
  }
  r.update();
  return r;
}

/// Options of the automatic region.
template <typename Scalar>
struct AutoRegionOptions {
  /// Neighbours are connected when their depths differ by at most abs + rel·z (m).
  Scalar max_depth_jump_abs = Scalar(0.015);
  Scalar max_depth_jump_rel = Scalar(0.01);
  /// Pixels whose surface is seen at more than this incidence (rad; between the viewing ray and
  /// the normal) are left out: grazing floors and walls, silhouettes.
  Scalar max_incidence = Scalar(1.22);  // 70°
  /// Radius (px) of the normal estimate used for the incidence test.
  int normal_radius = 3;
  /// Only points with near ≤ z ≤ far (m) are considered.
  Scalar near = Scalar(0.2), far = Scalar(4.0);
  /// Components smaller than this are ignored.
  std::size_t min_pixels = 1500;
  /// The region is eroded by this many pixels (square structuring element), away from its
  /// borders where depth is least reliable.
  int inset = 4;
  /// Optional: only components that contain this pixel (u, v) are candidates.
  std::optional<std::pair<std::size_t, std::size_t>> seed;
  /// Optional crop: only points inside this box (in the frame of box_frame_T_camera, e.g. the
  /// base) are usable, so the region is the nearest surface within the box, inset from the
  /// box's faces as from depth edges.
  std::optional<Eigen::AlignedBox<Scalar, 3>> box;
  Eigen::Transform<Scalar, 3, Eigen::Isometry> box_frame_T_camera =
      Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity();
};

/// The automatic region, or why there is none.
struct AutoRegion {
  std::optional<RegionMask> region;
  std::string message;         ///< empty on success
  std::size_t components = 0;  ///< candidate components (≥ min_pixels)
  double median_depth = 0;     ///< of the chosen component (m)
};

namespace detail {

// Erodes a mask by m pixels with a (2m+1)² square: separable, by run lengths. O(W·H).
inline void erode(std::vector<std::uint8_t>& mask, std::size_t W, std::size_t H, std::size_t m) {
  if (m == 0) return;
  std::vector<std::uint8_t> tmp(mask.size(), 0);
  // Horizontal: a pixel survives when the run of ones around it reaches m each side.
  std::vector<std::size_t> left(W), right(W);
  for (std::size_t v = 0; v < H; ++v) {
    const std::uint8_t* row = &mask[v * W];
    for (std::size_t u = 0; u < W; ++u) left[u] = row[u] ? (u > 0 ? left[u - 1] + 1 : 1) : 0;
    for (std::size_t u = W; u-- > 0;) right[u] = row[u] ? (u + 1 < W ? right[u + 1] + 1 : 1) : 0;
    for (std::size_t u = 0; u < W; ++u) {
      tmp[v * W + u] = (row[u] && left[u] > m && right[u] > m) ? 1 : 0;
    }
  }
  std::vector<std::size_t> up(H), down(H);
  for (std::size_t u = 0; u < W; ++u) {
    for (std::size_t v = 0; v < H; ++v) {
      up[v] = tmp[v * W + u] ? (v > 0 ? up[v - 1] + 1 : 1) : 0;
    }
    for (std::size_t v = H; v-- > 0;) {
      down[v] = tmp[v * W + u] ? (v + 1 < H ? down[v + 1] + 1 : 1) : 0;
    }
    for (std::size_t v = 0; v < H; ++v) {
      mask[v * W + u] = (tmp[v * W + u] && up[v] > m && down[v] > m) ? 1 : 0;
    }
  }
}

}  // namespace detail

/// The connected surface nearest the camera (smallest median depth among the components of at
/// least min_pixels), bounded by depth discontinuities, eroded by `inset`.
template <typename Scalar>
AutoRegion auto_region(const PointCloud<Scalar>& cloud, const AutoRegionOptions<Scalar>& o = {}) {
  cloud.check();
  detail::require(cloud.organized(), "auto_region: the cloud is not organized");
  detail::require(o.inset >= 0 && o.normal_radius >= 1,
                  "auto_region: inset must be >= 0 and "
                  "normal_radius >= 1");
  const std::size_t W = cloud.width, H = cloud.height;
  DenseNormalOptions<Scalar> no;
  no.radius = o.normal_radius;
  no.max_depth_jump_abs = o.max_depth_jump_abs;
  no.max_depth_jump_rel = o.max_depth_jump_rel;
  const Scalar cos_max = std::cos(o.max_incidence), cos2_max = cos_max * cos_max;
  const auto nr = static_cast<std::size_t>(o.normal_radius);
  // Pass 1 over the image: the cheap tests (valid, depth range, box) and their bounding box; the
  // rest works on that window only (labels, normals, erosion: O(window), not O(image)).
  std::vector<std::uint8_t> candidate(cloud.size(), 0);
  std::size_t bu0 = W, bv0 = H, bu1 = 0, bv1 = 0;
  for (std::size_t v = 0; v < H; ++v) {
    for (std::size_t u = 0; u < W; ++u) {
      const std::size_t i = v * W + u;
      const auto& p = cloud.points[i];
      if (!cloud.valid(i) || p.z() < o.near || p.z() > o.far) continue;
      if (o.box && !o.box->contains(o.box_frame_T_camera * p)) continue;
      candidate[i] = 1;
      bu0 = std::min(bu0, u);
      bv0 = std::min(bv0, v);
      bu1 = std::max(bu1, u + 1);
      bv1 = std::max(bv1, v + 1);
    }
  }
  AutoRegion out;
  if (bu1 <= bu0) {
    out.message = "auto_region: no valid point within the depth range" +
                  std::string(o.box ? " and the box" : "");
    return out;
  }
  const std::size_t bw = bu1 - bu0, bh = bv1 - bv0;
  // Incidence: angle between the normal and the direction back to the camera (−p); the normal
  // only where the cheaper tests passed. Neighbours outside the window still count. `depth`
  // keeps the window's z contiguous for the connectivity test.
  std::vector<std::uint8_t> usable(bw * bh, 0);
  std::vector<Scalar> depth(bw * bh, Scalar(0));
  for (std::size_t v = 0; v < bh; ++v) {
    for (std::size_t u = 0; u < bw; ++u) {
      const std::size_t i = (bv0 + v) * W + bu0 + u, k = v * bw + u;
      if (!candidate[i]) continue;
      // cos(incidence) = |p·n| / (|p| |n|) ≥ cos_max, squared: no square roots, and the
      // orientation of n does not matter.
      Eigen::Matrix<Scalar, 3, 1> n;
      if (detail::dual_sum_at_pixel(cloud.points, W, H, bu0 + u, bv0 + v, nr, no, n) == 0) continue;
      const auto& p = cloud.points[i];
      const Scalar pn = p.dot(n), nn = n.squaredNorm();
      if (!(nn > Scalar(0)) || !std::isfinite(nn)) continue;
      usable[k] = (cos_max <= Scalar(0) || pn * pn >= cos2_max * p.squaredNorm() * nn) ? 1 : 0;
      depth[k] = p.z();
    }
  }
  const auto connected = [&](std::size_t a, std::size_t b) {
    return usable[b] &&
           std::abs(depth[a] - depth[b]) <= o.max_depth_jump_abs + o.max_depth_jump_rel * depth[a];
  };
  std::vector<std::int32_t> label(usable.size(), -1);
  std::vector<std::size_t> queue;
  std::int32_t best_label = -1;
  double best_depth = 0;
  std::int32_t next = 0;
  std::vector<Scalar> depths;
  for (std::size_t start = 0; start < usable.size(); ++start) {
    if (!usable[start] || label[start] >= 0) continue;
    const std::int32_t id = next++;
    queue.clear();
    queue.push_back(start);
    label[start] = id;
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const std::size_t k = queue[q];
      const std::size_t u = k % bw, v = k / bw;
      const std::size_t nbs[4] = {u + 1 < bw ? k + 1 : k, u > 0 ? k - 1 : k,
                                  v + 1 < bh ? k + bw : k, v > 0 ? k - bw : k};
      for (std::size_t j : nbs) {
        if (j != k && label[j] < 0 && connected(k, j)) {
          label[j] = id;
          queue.push_back(j);
        }
      }
    }
    if (queue.size() < o.min_pixels) continue;
    if (o.seed) {
      const std::size_t su = o.seed->first, sv = o.seed->second;
      if (su < bu0 || su >= bu1 || sv < bv0 || sv >= bv1) continue;
      if (label[(sv - bv0) * bw + (su - bu0)] != id) continue;
    }
    ++out.components;
    depths.clear();
    depths.reserve(queue.size());
    for (std::size_t k : queue) depths.push_back(depth[k]);
    std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
    const double med = double(depths[depths.size() / 2]);
    if (best_label < 0 || med < best_depth) {
      best_label = id;
      best_depth = med;
    }
  }
  if (best_label < 0) {
    out.message = "auto_region: no connected camera-facing surface of at least " +
                  std::to_string(o.min_pixels) + " pixels";
    return out;
  }
  // Erode in the window (outside it the mask is 0, as at the image border), then place it.
  std::vector<std::uint8_t> window(usable.size(), 0);
  for (std::size_t k = 0; k < window.size(); ++k) window[k] = label[k] == best_label ? 1 : 0;
  detail::erode(window, bw, bh, static_cast<std::size_t>(o.inset));
  RegionMask r{W, H, std::vector<std::uint8_t>(cloud.size(), 0), 0, {}};
  for (std::size_t v = 0; v < bh; ++v) {
    std::copy_n(&window[v * bw], bw, &r.mask[(bv0 + v) * W + bu0]);
  }
  r.update();
  out.median_depth = best_depth;
  if (r.count == 0) {
    out.message = "auto_region: the nearest surface vanishes under an inset of " +
                  std::to_string(o.inset) + " pixels";
    return out;
  }
  out.region = std::move(r);
  return out;
}

}  // namespace scrubplan
