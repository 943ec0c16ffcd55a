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
#include <type_traits>
#include <vector>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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
    // Row by row: the first and last set pixel, the count between them.
    for (std::size_t v = 0; v < height; ++v) {
      const std::uint8_t* row = mask.data() + v * width;
      const std::uint8_t* first = std::find_if(row, row + width, [](std::uint8_t m) { return m; });
      if (first == row + width) continue;
      const std::uint8_t* last = row + width;
      while (!last[-1]) --last;
      count += std::size_t(std::count_if(first, last, [](std::uint8_t m) { return m != 0; }));
      bounds.u0 = std::min(bounds.u0, std::size_t(first - row));
      bounds.u1 = std::max(bounds.u1, std::size_t(last - row));
      bounds.v0 = std::min(bounds.v0, v);
      bounds.v1 = v + 1;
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
  /// Lattice stride (px) of the incidence test, the labelling and the erosion (see
  /// auto_region); 1 = every pixel. 4 is about 5× faster on a 640 × 480 frame; its region is
  /// fuller on noisy depth (single pixels whose normal fails the incidence test neither leave
  /// the region nor erode holes around them): IoU 0.98 with stride 1 on a noise-free render,
  /// 0.92 on a real Kinect cloud (tests/test_region.cpp), so a robot placement tuned to the
  /// stride-1 region may find the fuller one's ends out of reach.
  int stride = 1;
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

#if defined(__SSE2__)
// The automatic region's per-pixel tests (auto_region's fill: continuity with the node, depth
// range, finite x and y, the crop box) on two consecutive pixels of a double cloud at once.
struct PairTests {
  __m128d near, far, lo[3], hi[3], T[3][4];
  bool has_box = false, box_in_camera = false;

  // Bit i set: pixel i of the pair at p (x0 y0 z0 x1 y1 z1) passes; thr: the continuity bound of
  // each pixel, zn the node's depth.
  int operator()(const double* p, __m128d zn, __m128d thr) const {
    const __m128d a = _mm_loadu_pd(p), b = _mm_loadu_pd(p + 2), c = _mm_loadu_pd(p + 4);
    const __m128d x = _mm_shuffle_pd(a, b, 2), y = _mm_shuffle_pd(a, c, 1),
                  z = _mm_shuffle_pd(b, c, 2);
    const __m128d sign = _mm_set1_pd(-0.0), zero = _mm_setzero_pd();
    __m128d ok = _mm_cmple_pd(_mm_andnot_pd(sign, _mm_sub_pd(z, zn)), thr);
    ok = _mm_and_pd(ok, _mm_and_pd(_mm_cmpge_pd(z, near), _mm_cmple_pd(z, far)));
    ok = _mm_and_pd(
        ok, _mm_and_pd(_mm_cmpeq_pd(_mm_sub_pd(x, x), zero), _mm_cmpeq_pd(_mm_sub_pd(y, y), zero)));
    if (has_box) {
      const __m128d xyz[3] = {x, y, z};
      for (int k = 0; k < 3; ++k) {
        const __m128d ck =
            box_in_camera ? xyz[k]
                          : _mm_add_pd(_mm_add_pd(_mm_mul_pd(T[k][0], x), _mm_mul_pd(T[k][1], y)),
                                       _mm_add_pd(_mm_mul_pd(T[k][2], z), T[k][3]));
        ok = _mm_and_pd(ok, _mm_and_pd(_mm_cmpge_pd(ck, lo[k]), _mm_cmple_pd(ck, hi[k])));
      }
    }
    return _mm_movemask_pd(ok);
  }
};
#endif

}  // namespace detail

/// The connected surface nearest the camera (smallest median depth among the components of at
/// least min_pixels), bounded by depth discontinuities, eroded by `inset`.
///
/// The incidence test, the labelling and the erosion run on a lattice of nodes, every
/// `stride`-th pixel of every `stride`-th row: two neighbouring nodes are connected when both
/// pass the incidence test and every full-resolution step between them (the `stride` pixels of
/// the row or column that joins them) is a valid point within the depth range and within the
/// depth jump, so a discontinuity that crosses the lattice is found exactly as at full
/// resolution. The region is then the pixels of the kept nodes' cells (the pixels nearest each
/// node) that pass the cheap tests (valid, depth range, box) and are continuous in depth with
/// their node (within the jump per pixel of Chebyshev distance): a cell's pixels beyond a
/// discontinuity inside the cell belong to no region, never to the wrong one. Components are
/// measured in pixels (nodes × stride²) and eroded by ⌈inset / stride⌉ nodes. stride = 1 is the
/// plain per-pixel algorithm; a discontinuity that stays inside one cell (narrower than the stride)
/// is not seen, which the inset margin covers.
template <typename Scalar>
AutoRegion auto_region(const PointCloud<Scalar>& cloud, const AutoRegionOptions<Scalar>& o = {}) {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  cloud.check();
  detail::require(cloud.organized(), "auto_region: the cloud is not organized");
  detail::require(o.inset >= 0 && o.normal_radius >= 1 && o.stride >= 1,
                  "auto_region: inset must be >= 0, normal_radius and stride >= 1, got ", o.inset,
                  ", ", o.normal_radius, ", ", o.stride);
  const std::size_t W = cloud.width, H = cloud.height;
  const auto s = static_cast<std::size_t>(o.stride);
  DenseNormalOptions<Scalar> no;
  no.radius = o.normal_radius;
  no.max_depth_jump_abs = o.max_depth_jump_abs;
  no.max_depth_jump_rel = o.max_depth_jump_rel;
  const Scalar cos_max = std::cos(o.max_incidence), cos2_max = cos_max * cos_max;
  const auto nr = static_cast<std::size_t>(o.normal_radius);
  const auto& pts = cloud.points;
  // Valid and within the depth range (z first: a z in range is finite, NaN fails it).
  const Scalar near = o.near, far = o.far;
  const auto in_range = [near, far](const Point& p) {
    return p.z() >= near && p.z() <= far && std::isfinite(p.x()) && std::isfinite(p.y());
  };
  // The box test axis by axis in the camera frame (each row of box_frame_T_camera once, and
  // out at the first axis that fails); a box in the camera frame itself compares p directly.
  const Eigen::Matrix<Scalar, 3, 4> box_T = o.box_frame_T_camera.matrix().template topRows<3>();
  const Point box_lo = o.box ? o.box->min() : Point::Zero(),
              box_hi = o.box ? o.box->max() : Point::Zero();
  const bool has_box = o.box.has_value();
  const bool box_in_camera = o.box_frame_T_camera.matrix().isIdentity(Scalar(0));
  const auto in_box = [&box_T, &box_lo, &box_hi, box_in_camera](const Point& p) {
    if (box_in_camera) {
      return p.x() >= box_lo.x() && p.x() <= box_hi.x() && p.y() >= box_lo.y() &&
             p.y() <= box_hi.y() && p.z() >= box_lo.z() && p.z() <= box_hi.z();
    }
    for (int k = 0; k < 3; ++k) {
      const Scalar c =
          box_T(k, 0) * p.x() + box_T(k, 1) * p.y() + box_T(k, 2) * p.z() + box_T(k, 3);
      if (!(c >= box_lo[k] && c <= box_hi[k])) return false;
    }
    return true;
  };
  const auto cheap = [&](const Point& p) { return in_range(p) && (!has_box || in_box(p)); };
  const auto jump = [&](Scalar z) { return o.max_depth_jump_abs + o.max_depth_jump_rel * z; };
  // Pass 1 over the nodes (u = s·a, v = s·b): the cheap tests and their bounding box of nodes;
  // the rest works on that window only.
  const std::size_t A = (W + s - 1) / s, B = (H + s - 1) / s;
  std::size_t ba0 = A, bb0 = B, ba1 = 0, bb1 = 0;
  std::vector<std::uint8_t> candidate(A * B, 0);
  for (std::size_t b = 0; b < B; ++b) {
    for (std::size_t a = 0; a < A; ++a) {
      if (!cheap(pts[b * s * W + a * s])) continue;
      candidate[b * A + a] = 1;
      ba0 = std::min(ba0, a);
      bb0 = std::min(bb0, b);
      ba1 = std::max(ba1, a + 1);
      bb1 = std::max(bb1, b + 1);
    }
  }
  AutoRegion out;
  if (ba1 <= ba0) {
    out.message = "auto_region: no valid point within the depth range" +
                  std::string(o.box ? " and the box" : "");
    return out;
  }
  const std::size_t bw = ba1 - ba0, bh = bb1 - bb0;
  // Node a's cell: the pixels [s·a − h, s·a − h + s), h = ⌊(s − 1)/2⌋, the first from 0 and the
  // last to the image border, so that the cells tile the image.
  const std::size_t h = (s - 1) / 2;
  const auto cell = [h, s](std::size_t a, std::size_t nodes, std::size_t size) {
    const std::size_t c = a * s;
    return std::make_pair(a == 0 ? 0 : c - h, a + 1 == nodes ? size : c + s - h);
  };
  // Incidence at the nodes: angle between the normal and the direction back to the camera (−p);
  // cos(incidence) = |p·n| / (|p| |n|) ≥ cos_max, squared: no square roots, and the orientation
  // of n does not matter. `depth` keeps the window's z contiguous.
  std::vector<std::uint8_t> usable(bw * bh, 0);
  std::vector<Scalar> depth(bw * bh, Scalar(0));
  for (std::size_t b = 0, k = 0; b < bh; ++b) {
    for (std::size_t a = 0; a < bw; ++a, ++k) {
      if (!candidate[(bb0 + b) * A + ba0 + a]) continue;
      const std::size_t u = (ba0 + a) * s, v = (bb0 + b) * s;
      Point n;
      if (detail::dual_sum_at_pixel(pts, W, H, u, v, nr, no, n) == 0) continue;
      const Point& p = pts[v * W + u];
      const Scalar pn = p.dot(n), nn = n.squaredNorm();
      if (!(nn > Scalar(0)) || !std::isfinite(nn)) continue;
      usable[k] = (cos_max <= Scalar(0) || pn * pn >= cos2_max * p.squaredNorm() * nn) ? 1 : 0;
      depth[k] = p.z();
    }
  }
  // Edges to the right and downward neighbour: both nodes usable and every pixel step between
  // them valid, in range and within the jump.
  const Point* P = pts.data();
  const auto chain = [&](std::size_t i, std::size_t step) {
    for (std::size_t t = 0; t < s; ++t, i += step) {
      const Point &p = P[i], &q = P[i + step];
      if ((s > 1 && !in_range(q)) || std::abs(q.z() - p.z()) > jump(p.z())) return false;
    }
    return true;
  };
  // (The last column's right and the last row's down stay 0.)
  std::vector<std::uint8_t> right(usable.size(), 0), down(usable.size(), 0);
  for (std::size_t b = 0, k = 0; b < bh; ++b) {
    for (std::size_t a = 0; a < bw; ++a, ++k) {
      if (!usable[k]) continue;
      const std::size_t i = (bb0 + b) * s * W + (ba0 + a) * s;
      if (a + 1 < bw && usable[k + 1]) right[k] = chain(i, 1) ? 1 : 0;
      if (b + 1 < bh && usable[k + bw]) down[k] = chain(i, W) ? 1 : 0;
    }
  }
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
    const auto visit = [&](std::size_t j) {
      if (label[j] < 0) {
        label[j] = id;
        queue.push_back(j);
      }
    };
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const std::size_t k = queue[q];
      if (right[k]) visit(k + 1);
      if (down[k]) visit(k + bw);
      if (k > 0 && right[k - 1]) visit(k - 1);  // right is 0 at the last column
      if (k >= bw && down[k - bw]) visit(k - bw);
    }
    std::size_t area = queue.size();  // pixels of the component's cells
    if (s > 1) {
      area = 0;
      for (std::size_t k : queue) {
        const auto cu = cell(ba0 + k % bw, A, W), cv = cell(bb0 + k / bw, B, H);
        area += (cu.second - cu.first) * (cv.second - cv.first);
      }
    }
    if (area < o.min_pixels) continue;
    if (o.seed) {
      // The seed's node: the nearest one.
      const std::size_t sa = std::min((o.seed->first + s / 2) / s, A - 1);
      const std::size_t sb = std::min((o.seed->second + s / 2) / s, B - 1);
      if (sa < ba0 || sa >= ba1 || sb < bb0 || sb >= bb1) continue;
      if (label[(sb - bb0) * bw + (sa - ba0)] != id) continue;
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
  // Erode the nodes in the window (outside it the mask is 0, as at the image border), then fill
  // the kept nodes' cells.
  std::vector<std::uint8_t> keep(usable.size(), 0);
  for (std::size_t k = 0; k < keep.size(); ++k) keep[k] = label[k] == best_label ? 1 : 0;
  detail::erode(keep, bw, bh, (static_cast<std::size_t>(o.inset) + s - 1) / s);
  RegionMask r{W, H, std::vector<std::uint8_t>(cloud.size(), 0), 0, {W, H, 0, 0}};
  // Pixels u_first ≤ u < u_last of row v hold the row's added pixels (the bounds once per row).
  const auto added = [&r](std::size_t v, std::size_t u_first, std::size_t u_last) {
    r.bounds.u0 = std::min(r.bounds.u0, u_first);
    r.bounds.u1 = std::max(r.bounds.u1, u_last);
    r.bounds.v0 = std::min(r.bounds.v0, v);
    r.bounds.v1 = std::max(r.bounds.v1, v + 1);
  };
  // The fill's per-pixel tests as one 0/1 value, without branches (at the region's edge pixels
  // pass or fail in no pattern a branch predictor learns): the same tests as `cheap`, finite x
  // and y written as x − x == 0 (false for ±∞ and NaN).
  const auto passes = [&](const Point& p) -> bool {
    bool ok = (p.z() >= near) & (p.z() <= far) & (p.x() - p.x() == Scalar(0)) &
              (p.y() - p.y() == Scalar(0));
    if (!has_box) return ok;
    if (box_in_camera) {
      return ok & (p.x() >= box_lo.x()) & (p.x() <= box_hi.x()) & (p.y() >= box_lo.y()) &
             (p.y() <= box_hi.y()) & (p.z() >= box_lo.z()) & (p.z() <= box_hi.z());
    }
    for (int k = 0; k < 3; ++k) {
      const Scalar c =
          box_T(k, 0) * p.x() + box_T(k, 1) * p.y() + box_T(k, 2) * p.z() + box_T(k, 3);
      ok = bool(ok & (c >= box_lo[k]) & (c <= box_hi[k]));
    }
    return ok;
  };
  // Chebyshev distance to the node as a Scalar, per column offset, for the current row.
  std::vector<Scalar> chebyshev(s + 2);
#if defined(__SSE2__)
  detail::PairTests pair;
  if constexpr (std::is_same_v<Scalar, double>) {
    pair.near = _mm_set1_pd(near);
    pair.far = _mm_set1_pd(far);
    pair.has_box = has_box;
    pair.box_in_camera = box_in_camera;
    for (int k = 0; k < 3; ++k) {
      pair.lo[k] = _mm_set1_pd(box_lo[k]);
      pair.hi[k] = _mm_set1_pd(box_hi[k]);
      for (int c = 0; c < 4; ++c) pair.T[k][c] = _mm_set1_pd(box_T(k, c));
    }
  }
#endif
  // Row by row of pixels (the cloud is read in memory order), each row through the cells of its
  // row of nodes.
  for (std::size_t b = 0; b < bh; ++b) {
    const std::size_t vn = (bb0 + b) * s;
    const auto cv = cell(bb0 + b, B, H);
    for (std::size_t v = cv.first; v < cv.second; ++v) {
      const std::size_t dv = v > vn ? v - vn : vn - v;
      for (std::size_t du = 0; du <= s + 1; ++du) chebyshev[du] = Scalar(std::max(du, dv));
      std::size_t first = W, last = 0;
      for (std::size_t a = 0, k = b * bw; a < bw; ++a, ++k) {
        if (!keep[k]) continue;
        const std::size_t un = (ba0 + a) * s;
        if (s == 1) {  // the node is the pixel, and it passed every test
          r.mask[vn * W + un] = 1;
          ++r.count;
          first = std::min(first, un);
          last = un + 1;
          continue;
        }
        const Scalar zn = depth[k], per_pixel = jump(zn);
        const auto cu = cell(ba0 + a, A, W);
        std::size_t u = cu.first;
#if defined(__SSE2__)
        if constexpr (std::is_same_v<Scalar, double>) {
          const __m128d zn2 = _mm_set1_pd(zn);
          for (; u + 2 <= cu.second; u += 2) {
            const std::size_t du0 = u > un ? u - un : un - u,
                              du1 = u + 1 > un ? u + 1 - un : un - u - 1;
            const std::size_t j = v * W + u;
            const int bits =
                pair(P[j].data(), zn2,
                     _mm_set_pd(chebyshev[du1] * per_pixel, chebyshev[du0] * per_pixel));
            r.mask[j] = std::uint8_t(bits & 1);
            r.mask[j + 1] = std::uint8_t(bits >> 1);
            r.count += std::size_t((bits & 1) + (bits >> 1));
            if (bits) {
              first = std::min(first, (bits & 1) ? u : u + 1);
              last = std::max(last, (bits & 2) ? u + 2 : u + 1);
            }
          }
        }
#endif
        for (; u < cu.second; ++u) {
          const std::size_t du = u > un ? u - un : un - u, j = v * W + u;
          const Point& p = P[j];
          // Continuity with the node (NaN fails it) and the cheap tests.
          const bool ok = (std::abs(p.z() - zn) <= chebyshev[du] * per_pixel) & passes(p);
          r.mask[j] = ok ? 1 : 0;
          r.count += ok ? 1 : 0;
          first = std::min(first, ok ? u : W);
          last = std::max(last, ok ? u + 1 : 0);
        }
      }
      if (last > 0) added(v, first, last);
    }
  }
  if (r.count == 0) r.bounds = {};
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
