// scrubplan/surface/region.hpp — the scrubbing region of an organized cloud: a pixel mask.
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

#include "scrubplan/error.hpp"
#include "scrubplan/surface/camera.hpp"
#include "scrubplan/surface/cloud.hpp"
#include "scrubplan/surface/dense_normals.hpp"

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

/// The valid pixels inside `rect` (clipped to the image). `cloud`: a PointCloud or a DepthView.
/// @throws scrubplan::Error if the cloud is not organized.
template <typename Source>
RegionMask region_from_rect(const Source& cloud, const PixelRect& rect) {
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
/// `cloud`: a PointCloud or a DepthView.
template <typename Source, typename Scalar>
RegionMask region_from_box(const Source& cloud, const Eigen::AlignedBox<Scalar, 3>& box,
                           const Eigen::Transform<Scalar, 3, Eigen::Isometry>& frame_T_camera =
                               Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity()) {
  cloud.check();
  detail::require(cloud.organized(), "region_from_box: the cloud is not organized");
  RegionMask r{cloud.width, cloud.height, std::vector<std::uint8_t>(cloud.size(), 0), 0, {}};
  for (std::size_t v = 0, i = 0; v < cloud.height; ++v) {
    for (std::size_t u = 0; u < cloud.width; ++u, ++i) {
      if (cloud.valid(i) && box.contains(frame_T_camera * cloud.point(u, v))) r.mask[i] = 1;
    }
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

// Erodes a mask (0/1 bytes) by m pixels with a (2m+1)² square: a pixel survives when the whole
// square around it is inside the image and set. Separable, by counts over sliding windows
// (the rows' by prefix sums, the columns' by one running count per column, row after row):
// no branches on the mask, O(W·H) whatever m.
inline void erode(std::vector<std::uint8_t>& mask, std::size_t W, std::size_t H, std::size_t m) {
  if (m == 0) return;
  const std::size_t n = 2 * m + 1;
  if (W < n || H < n) {
    std::fill(mask.begin(), mask.end(), std::uint8_t(0));
    return;
  }
  // Horizontal: tmp(u) = every pixel of [u − m, u + m] set.
  std::vector<std::uint8_t> tmp(W * H, 0);
  std::vector<std::uint32_t> prefix(W + 1, 0), count(W, 0);
  for (std::size_t v = 0; v < H; ++v) {
    const std::uint8_t* row = &mask[v * W];
    for (std::size_t u = 0; u < W; ++u) prefix[u + 1] = prefix[u] + row[u];
    std::uint8_t* out = &tmp[v * W];
    for (std::size_t u = m; u + m < W; ++u) {
      out[u] = std::uint8_t(prefix[u + m + 1] - prefix[u - m] == n);
    }
  }
  // Vertical: count(u) = the set pixels of tmp in rows [v − m, v + m].
  std::fill(mask.begin(), mask.end(), std::uint8_t(0));
  for (std::size_t v = 0; v < n; ++v) {
    for (std::size_t u = 0; u < W; ++u) count[u] += tmp[v * W + u];
  }
  for (std::size_t v = m;; ++v) {
    std::uint8_t* out = &mask[v * W];
    for (std::size_t u = 0; u < W; ++u) out[u] = std::uint8_t(count[u] == n);
    if (v + m + 1 >= H) break;
    const std::uint8_t *in = &tmp[(v + m + 1) * W], *gone = &tmp[(v - m) * W];
    for (std::size_t u = 0; u < W; ++u) count[u] = count[u] + in[u] - gone[u];
  }
}

// The lattice nodes (u = s·a, v = s·b) of K's image whose pixels a point of `box` (in the frame
// of frame_T_camera) can project to, as a rectangle of node indices: the bounding rectangle of
// the box's eight corners projected (a convex solid in front of the camera projects into the
// hull of its corners), one pixel wider for rounding. Every node when a corner is not in front
// of the camera.
template <typename Scalar>
PixelRect box_nodes(const PinholeIntrinsics<Scalar>& K, const Eigen::AlignedBox<Scalar, 3>& box,
                    const Eigen::Transform<Scalar, 3, Eigen::Isometry>& frame_T_camera,
                    std::size_t s) {
  const std::size_t A = (K.width + s - 1) / s, B = (K.height + s - 1) / s;
  const PixelRect all{0, 0, A, B};
  if (box.isEmpty()) return {0, 0, 0, 0};
  const Eigen::Transform<Scalar, 3, Eigen::Isometry> camera_T_frame = frame_T_camera.inverse();
  double u_lo = std::numeric_limits<double>::infinity(), u_hi = -u_lo, v_lo = u_lo, v_hi = -u_lo;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Matrix<Scalar, 3, 1> p =
        camera_T_frame * box.corner(typename Eigen::AlignedBox<Scalar, 3>::CornerType(c));
    const auto uv = K.project(p);  // nullopt behind the camera or non-finite
    if (!uv) return all;
    const double u = double((*uv)(0)), v = double((*uv)(1));
    u_lo = std::min(u_lo, u);
    u_hi = std::max(u_hi, u);
    v_lo = std::min(v_lo, v);
    v_hi = std::max(v_hi, v);
  }
  // Pixels [⌊lo⌋ − 1, ⌈hi⌉ + 1] → the nodes a with s·a in that range.
  const auto nodes = [s](double lo, double hi, std::size_t count) {
    const double first = std::max(0.0, std::floor(lo) - 1.0), last = std::ceil(hi) + 1.0;
    if (!(last >= 0.0) || !(first < double(count * s)))
      return std::pair<std::size_t, std::size_t>{0, 0};
    const auto p0 = std::size_t(first), p1 = std::size_t(std::min(last, double(count * s)));
    return std::pair<std::size_t, std::size_t>{std::min(count, (p0 + s - 1) / s),
                                               std::min(count, p1 / s + 1)};
  };
  const auto [a0, a1] = nodes(u_lo, u_hi, A);
  const auto [b0, b1] = nodes(v_lo, v_hi, B);
  if (a1 <= a0 || b1 <= b0) return {0, 0, 0, 0};
  return {a0, b0, a1, b1};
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
    return test(_mm_shuffle_pd(a, b, 2), _mm_shuffle_pd(a, c, 1), _mm_shuffle_pd(b, c, 2), zn, thr);
  }
  // The same for two consecutive pixels of a depth image: raw values d (2 × 16 bits), metres per
  // unit, the pixels' column rays and their row's ray — DepthView::point's arithmetic, NaN where
  // d = 0, so each bit is the cloud's.
  int operator()(const std::uint16_t* d, __m128d scale, const double* ray_x, __m128d ray_y,
                 __m128d zn, __m128d thr) const {
    const __m128d raw = _mm_set_pd(double(d[1]), double(d[0]));
    const __m128d none = _mm_cmpeq_pd(raw, _mm_setzero_pd());
    const __m128d z =
        _mm_or_pd(_mm_andnot_pd(none, _mm_mul_pd(raw, scale)),
                  _mm_and_pd(none, _mm_set1_pd(std::numeric_limits<double>::quiet_NaN())));
    return test(_mm_mul_pd(z, _mm_loadu_pd(ray_x)), _mm_mul_pd(z, ray_y), z, zn, thr);
  }
  int test(__m128d x, __m128d y, __m128d z, __m128d zn, __m128d thr) const {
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
///
/// AutoRegionRows is that computation in two steps, for a caller that needs a few rows of the
/// mask before the others (the segmented planner's first command reads the rows of its first
/// scan lines only): the constructor does the lattice work (incidence, components, the nearest,
/// the erosion) and fills the first and the last row of the region, so that its rows are known
/// exactly; fill_row() fills one pixel row on demand, fill_all() the rest. Every pixel is decided
/// by the same tests whatever the order, so the complete mask is auto_region()'s, bit for bit.
/// `Source` is the organized cloud: a PointCloud<Scalar>, or a DepthView<Scalar> (the same
/// region from the depth image itself, bit for bit). Keeps a reference to it.
template <typename Scalar, typename Source = PointCloud<Scalar>>
class AutoRegionRows {
  // A double cloud's fill tests two pixels at a time (SSE2); a depth view reads 16-bit depths.
  static constexpr bool kDepth = std::is_same_v<Source, DepthView<Scalar>>;
  static constexpr bool kPairs = std::is_same_v<Source, PointCloud<double>>;
  static constexpr bool kDepthPairs = std::is_same_v<Source, DepthView<double>>;
  static_assert(kDepth || std::is_same_v<Source, PointCloud<Scalar>>,
                "AutoRegionRows: the source is a PointCloud<Scalar> or a DepthView<Scalar>");

 public:
  /// The lattice work, in the steps below (private): the checks, the candidate nodes, their
  /// incidence test, the edges between them, the nearest component, its erosion, then the first
  /// and the last row of the region.
  /// @throws scrubplan::Error as auto_region().
  AutoRegionRows(const Source& cloud, const AutoRegionOptions<Scalar>& o = {}) : cloud_(cloud) {
    configure(o);
    const Candidates c = candidate_nodes(o);
    const NodeWindow& win = c.win;
    if (win.a1 <= win.a0) {
      message_ = "auto_region: no valid point within the depth range" +
                 std::string(o.box ? " and the box" : "");
      return;
    }
    NodeTests n = incidence_test(o, win, c.node);
    const NodeEdges e = link_nodes(o, win, n.usable);
    const Components k = nearest_component(o, win, n.usable, e.right, e.down, n.depth);
    if (k.best < 0) {
      message_ = "auto_region: no connected camera-facing surface of at least " +
                 std::to_string(o.min_pixels) + " pixels";
      return;
    }
    keep_eroded(o, win, k.label, k.best, std::move(n.depth));
    prepare_fill();
    fill_first_and_last_rows(o);
  }

  /// False when there is no region: message() says why (auto_region()'s messages).
  bool ok() const { return message_.empty(); }
  const std::string& message() const { return message_; }
  /// Candidate components (≥ min_pixels) and the chosen one's median depth (m).
  std::size_t components() const { return components_; }
  double median_depth() const { return median_depth_; }
  /// The mask so far: the rows filled (the first and the last when constructed); the others
  /// are 0. Until complete(), count is the filled rows' pixels and bounds has the region's exact
  /// rows and a column range that holds every row's pixels (the kept nodes' cells); complete:
  /// the exact count and bounds.
  const RegionMask& mask() const { return mask_; }
  bool complete() const { return complete_; }

  /// Fills pixel row v (a row already filled, or outside the region's node rows, is left as it
  /// is). Returns whether the row holds a pixel of the region.
  bool fill_row(std::size_t v) {
    using Point = Eigen::Matrix<Scalar, 3, 1>;
    const std::size_t W = mask_.width, H = mask_.height, s = s_;
    if (v >= H || row_done_[v]) return v < H && row_has_[v];
    row_done_[v] = 1;
    if (!ok_lattice_) return false;
    // The node row whose cells hold row v.
    const std::size_t nb = std::min((v + h_) / s, B_ - 1);
    if (nb < bb0_ || nb >= bb0_ + bh_) return false;
    const std::size_t b = nb - bb0_, vn = nb * s;
    const std::size_t dv = v > vn ? v - vn : vn - v;
    for (std::size_t du = 0; du <= s + 1; ++du) chebyshev_[du] = Scalar(std::max(du, dv));
    // Locals for everything the loops read: the mask's byte stores may alias any member.
    std::uint8_t* const out = mask_.mask.data() + v * W;
    const std::uint8_t* const keep = keep_.data() + b * bw_;
    const Scalar* const depth = depth_.data() + b * bw_;
    const Scalar* const cheb = chebyshev_.data();
    const std::size_t ba0 = ba0_, A = A_;
    std::size_t first = W, last = 0, count = 0;
#if defined(__SSE2__)
    [[maybe_unused]] const double* row_points = nullptr;
    [[maybe_unused]] const std::uint16_t* row_depth = nullptr;
    [[maybe_unused]] const double* rays = nullptr;
    [[maybe_unused]] __m128d scale2 = _mm_setzero_pd(), ray_y2 = _mm_setzero_pd();
    if constexpr (kPairs) row_points = cloud_.points[v * W].data();
    if constexpr (kDepthPairs) {
      row_depth = cloud_.image().data.data() + v * W;
      rays = cloud_.rays_x();
      scale2 = _mm_set1_pd(cloud_.depth_scale());
      ray_y2 = _mm_set1_pd(cloud_.ray_y(v));
    }
#endif
    for (std::size_t a = 0; a < bw_; ++a) {
      if (!keep[a]) continue;
      const std::size_t un = (ba0 + a) * s;
      if (s == 1) {  // the node is the pixel, and it passed every test
        mask_.mask[vn * W + un] = 1;
        ++count;
        first = std::min(first, un);
        last = un + 1;
        continue;
      }
      const Scalar zn = depth[a], per_pixel = jump_abs_ + jump_rel_ * zn;
      const auto cu = cell_of(ba0 + a, A, W);
      std::size_t u = cu.first;
#if defined(__SSE2__)
      if constexpr (kPairs || kDepthPairs) {
        const __m128d zn2 = _mm_set1_pd(zn);
        for (; u + 2 <= cu.second; u += 2) {
          const std::size_t du0 = u > un ? u - un : un - u,
                            du1 = u + 1 > un ? u + 1 - un : un - u - 1;
          const __m128d thr = _mm_set_pd(cheb[du1] * per_pixel, cheb[du0] * per_pixel);
          int bits = 0;
          if constexpr (kPairs) {
            bits = pair_(row_points + 3 * u, zn2, thr);
          } else {
            bits = pair_(row_depth + u, scale2, rays + u, ray_y2, zn2, thr);
          }
          out[u] = std::uint8_t(bits & 1);
          out[u + 1] = std::uint8_t(bits >> 1);
          count += std::size_t((bits & 1) + (bits >> 1));
          if (bits) {
            first = std::min(first, (bits & 1) ? u : u + 1);
            last = std::max(last, (bits & 2) ? u + 2 : u + 1);
          }
        }
      }
#endif
      for (; u < cu.second; ++u) {
        const std::size_t du = u > un ? u - un : un - u;
        const Point p = cloud_.point(u, v);
        // Continuity with the node (NaN fails it) and the cheap tests.
        const bool ok = (std::abs(p.z() - zn) <= cheb[du] * per_pixel) & passes(p);
        out[u] = ok ? 1 : 0;
        count += ok ? 1 : 0;
        first = std::min(first, ok ? u : W);
        last = std::max(last, ok ? u + 1 : 0);
      }
    }
    mask_.count += count;
    if (last == 0) return false;
    row_has_[v] = 1;
    filled_.u0 = std::min(filled_.u0, first);
    filled_.u1 = std::max(filled_.u1, last);
    filled_.v0 = std::min(filled_.v0, v);
    filled_.v1 = std::max(filled_.v1, v + 1);
    return true;
  }

  /// Fills every row not filled yet; then mask() is complete (auto_region()'s mask).
  void fill_all() {
    if (complete_) return;
    for (std::size_t v = rows_.first; v < rows_.second; ++v) fill_row(v);
    complete_ = true;
    if (!ok()) return;
    mask_.bounds = mask_.count > 0 ? filled_ : PixelRect{};
  }

  /// fill_all(), then the mask moved out (this object is left empty).
  RegionMask take() {
    fill_all();
    return std::move(mask_);
  }

 private:
  // The lattice of pass 1: A × B nodes over the image, and the window [a0, a1) × [b0, b1) of
  // the nodes that pass the cheap tests (empty: a1 ≤ a0).
  struct NodeWindow {
    std::size_t A = 0, B = 0, a0 = 0, b0 = 0, a1 = 0, b1 = 0;
    std::size_t w() const { return a1 - a0; }
    std::size_t h() const { return b1 - b0; }
  };
  // The steps' results. (Each step fills vectors of its own, allocated there, and moves them
  // out: the compiler then knows that their bytes alias nothing else, the members in particular,
  // which a vector passed in by reference could.)
  struct Candidates {
    NodeWindow win;
    std::vector<std::uint8_t> node;  // A × B, 1 = the node passes the cheap tests
  };
  struct NodeTests {
    std::vector<std::uint8_t> usable;  // the window's nodes, 1 = passes the incidence test
    std::vector<Scalar> depth;         // their z (0 where no normal)
  };
  struct NodeEdges {
    std::vector<std::uint8_t> right, down;
  };
  struct Components {
    std::vector<std::int32_t> label;  // component of each window node, −1 = none
    std::int32_t best = -1;           // the nearest candidate's label, −1 = none
  };

  // Checks the cloud and the options (auto_region()'s errors, in its order) and keeps what the
  // tests need: the stride, the depth range and jump, the box.
  void configure(const AutoRegionOptions<Scalar>& o) {
    using Point = Eigen::Matrix<Scalar, 3, 1>;
    cloud_.check();
    detail::require(cloud_.organized(), "auto_region: the cloud is not organized");
    detail::require(o.inset >= 0 && o.normal_radius >= 1 && o.stride >= 1,
                    "auto_region: inset must be >= 0, normal_radius and stride >= 1, got ", o.inset,
                    ", ", o.normal_radius, ", ", o.stride);
    const auto s = static_cast<std::size_t>(o.stride);
    s_ = s;
    h_ = (s - 1) / 2;
    // The box test axis by axis in the camera frame (each row of box_frame_T_camera once, and
    // out at the first axis that fails); a box in the camera frame itself compares p directly.
    // The box, depth range and jump as members: pass 1 and the fill share passes().
    near_ = o.near;
    far_ = o.far;
    jump_abs_ = o.max_depth_jump_abs;
    jump_rel_ = o.max_depth_jump_rel;
    has_box_ = o.box.has_value();
    box_in_camera_ = o.box_frame_T_camera.matrix().isIdentity(Scalar(0));
    box_T_ = o.box_frame_T_camera.matrix().template topRows<3>();
    box_lo_ = o.box ? o.box->min() : Point::Zero();
    box_hi_ = o.box ? o.box->max() : Point::Zero();
  }

  // The cheap tests at pixel (u, v) = index i. A depth view's points are finite where the
  // depth is, so without a box the depth range alone decides (as passes() on its point).
  bool cheap(std::size_t u, std::size_t v, std::size_t i) const {
    if constexpr (kDepth) {
      if (!has_box_) {
        const Scalar z = cloud_.z(i);
        return z >= near_ && z <= far_;
      }
      return passes(cloud_.point(u, v));
    } else {
      (void)u;
      (void)v;
      return passes(cloud_.points[i]);
    }
  }

  // Pass 1 over the nodes (u = s·a, v = s·b): `candidate` (A × B, 1 = the node passes the cheap
  // tests) and the window of the candidates; the rest works on that window only. A depth view
  // knows its camera: only the nodes whose pixels the crop box can project to are read (the
  // others cannot pass the box test).
  Candidates candidate_nodes(const AutoRegionOptions<Scalar>& o) const {
    const std::size_t W = cloud_.width, H = cloud_.height, s = s_;
    NodeWindow win;
    win.A = (W + s - 1) / s;
    win.B = (H + s - 1) / s;
    const std::size_t A = win.A, B = win.B;
    std::size_t ba0 = A, bb0 = B, ba1 = 0, bb1 = 0;
    std::vector<std::uint8_t> candidate(A * B, 0);
    PixelRect scan{0, 0, A, B};
    if constexpr (kDepth) {
      if (has_box_) scan = detail::box_nodes(cloud_.intrinsics(), *o.box, o.box_frame_T_camera, s);
    } else {
      (void)o;
    }
    for (std::size_t b = scan.v0; b < scan.v1; ++b) {
      for (std::size_t a = scan.u0; a < scan.u1; ++a) {
        if (!cheap(a * s, b * s, b * s * W + a * s)) continue;
        candidate[b * A + a] = 1;
        ba0 = std::min(ba0, a);
        bb0 = std::min(bb0, b);
        ba1 = std::max(ba1, a + 1);
        bb1 = std::max(bb1, b + 1);
      }
    }
    win.a0 = ba0;
    win.b0 = bb0;
    win.a1 = ba1;
    win.b1 = bb1;
    return Candidates{win, std::move(candidate)};
  }

  // Incidence at the window's candidate nodes: `usable` (bw × bh) where the angle between the
  // normal and the direction back to the camera (−p) is at most max_incidence; cos(incidence) =
  // |p·n| / (|p| |n|) ≥ cos_max, squared: no square roots, and the orientation of n does not
  // matter. `depth` keeps the window's z contiguous (0 where the node has no normal).
  NodeTests incidence_test(const AutoRegionOptions<Scalar>& o, const NodeWindow& win,
                           const std::vector<std::uint8_t>& candidate) const {
    using Point = Eigen::Matrix<Scalar, 3, 1>;
    const Source& cloud = cloud_;
    const std::size_t W = cloud.width, H = cloud.height, s = s_;
    const std::size_t A = win.A, ba0 = win.a0, bb0 = win.b0, bw = win.w(), bh = win.h();
    DenseNormalOptions<Scalar> no;
    no.radius = o.normal_radius;
    no.max_depth_jump_abs = o.max_depth_jump_abs;
    no.max_depth_jump_rel = o.max_depth_jump_rel;
    const Scalar cos_max = std::cos(o.max_incidence), cos2_max = cos_max * cos_max;
    const auto nr = static_cast<std::size_t>(o.normal_radius);
    std::vector<std::uint8_t> usable(bw * bh, 0);
    std::vector<Scalar> depth(bw * bh, Scalar(0));
    for (std::size_t b = 0, k = 0; b < bh; ++b) {
      for (std::size_t a = 0; a < bw; ++a, ++k) {
        if (!candidate[(bb0 + b) * A + ba0 + a]) continue;
        const std::size_t u = (ba0 + a) * s, v = (bb0 + b) * s;
        Point n;
        if constexpr (kDepth) {
          (void)W;
          (void)H;
          if (detail::dual_sum_at(cloud, u, v, nr, no, n) == 0) continue;
        } else {
          if (detail::dual_sum_at_pixel(cloud.points, W, H, u, v, nr, no, n) == 0) continue;
        }
        const Point p = cloud.point(u, v);
        const Scalar pn = p.dot(n), nn = n.squaredNorm();
        if (!(nn > Scalar(0)) || !std::isfinite(nn)) continue;
        usable[k] = (cos_max <= Scalar(0) || pn * pn >= cos2_max * p.squaredNorm() * nn) ? 1 : 0;
        depth[k] = p.z();
      }
    }
    return NodeTests{std::move(usable), std::move(depth)};
  }

  // The lattice edges: right[k] / down[k] = 1 when node k and its right / downward neighbour
  // are both usable and every pixel step between them is valid, in range and within the jump.
  // (The last column's right and the last row's down stay 0.)
  NodeEdges link_nodes(const AutoRegionOptions<Scalar>& o, const NodeWindow& win,
                       const std::vector<std::uint8_t>& usable) const {
    using Point = Eigen::Matrix<Scalar, 3, 1>;
    const Source& cloud = cloud_;
    const std::size_t W = cloud.width, s = s_;
    const std::size_t ba0 = win.a0, bb0 = win.b0, bw = win.w(), bh = win.h();
    // Valid and within the depth range (z first: a z in range is finite, NaN fails it).
    const Scalar near = o.near, far = o.far;
    const auto in_range = [near, far](const Point& p) {
      return p.z() >= near && p.z() <= far && std::isfinite(p.x()) && std::isfinite(p.y());
    };
    const auto jump = [&](Scalar z) { return o.max_depth_jump_abs + o.max_depth_jump_rel * z; };
    const auto chain = [&](std::size_t i, std::size_t step) {
      for (std::size_t t = 0; t < s; ++t, i += step) {
        if constexpr (kDepth) {  // finite x and y where z is
          (void)in_range;
          const Scalar zp = cloud.z(i), zq = cloud.z(i + step);
          if ((s > 1 && !(zq >= near && zq <= far)) || std::abs(zq - zp) > jump(zp)) return false;
        } else {
          const Point &p = cloud.points[i], &q = cloud.points[i + step];
          if ((s > 1 && !in_range(q)) || std::abs(q.z() - p.z()) > jump(p.z())) return false;
        }
      }
      return true;
    };
    std::vector<std::uint8_t> right(usable.size(), 0), down(usable.size(), 0);
    for (std::size_t b = 0, k = 0; b < bh; ++b) {
      for (std::size_t a = 0; a < bw; ++a, ++k) {
        if (!usable[k]) continue;
        const std::size_t i = (bb0 + b) * s * W + (ba0 + a) * s;
        if (a + 1 < bw && usable[k + 1]) right[k] = chain(i, 1) ? 1 : 0;
        if (b + 1 < bh && usable[k + bw]) down[k] = chain(i, W) ? 1 : 0;
      }
    }
    return NodeEdges{std::move(right), std::move(down)};
  }

  // The pixels of each window node's cell (s² but at the image's last row and column, and the
  // first's for s > 2), for the components' areas; empty for s = 1 (one pixel per node).
  std::vector<std::uint32_t> cell_areas(const NodeWindow& win) const {
    std::vector<std::uint32_t> cell_area;
    if (s_ == 1) return cell_area;
    const std::size_t W = cloud_.width, H = cloud_.height, bw = win.w(), bh = win.h();
    cell_area.resize(bw * bh);
    std::vector<std::uint32_t> cell_w(bw);
    for (std::size_t a = 0; a < bw; ++a) {
      const auto cu = cell_of(win.a0 + a, win.A, W);
      cell_w[a] = std::uint32_t(cu.second - cu.first);
    }
    for (std::size_t b = 0, k = 0; b < bh; ++b) {
      const auto cv = cell_of(win.b0 + b, win.B, H);
      const auto cell_h = std::uint32_t(cv.second - cv.first);
      for (std::size_t a = 0; a < bw; ++a, ++k) cell_area[k] = cell_w[a] * cell_h;
    }
    return cell_area;
  }

  // Labels the connected components of the usable nodes (−1 = none) and finds the nearest
  // candidate: the smallest median node depth among the components of at least
  // min_pixels (that contain the seed, if any); −1 when there is none. Counts the candidates
  // (components_) and keeps the chosen median (median_depth_).
  Components nearest_component(const AutoRegionOptions<Scalar>& o, const NodeWindow& win,
                               const std::vector<std::uint8_t>& usable,
                               const std::vector<std::uint8_t>& right,
                               const std::vector<std::uint8_t>& down,
                               const std::vector<Scalar>& depth) {
    const std::size_t s = s_, A = win.A, B = win.B, bw = win.w();
    const std::size_t ba0 = win.a0, bb0 = win.b0, ba1 = win.a1, bb1 = win.b1;
    const std::vector<std::uint32_t> cell_area = cell_areas(win);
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
        for (std::size_t k : queue) area += cell_area[k];
      }
      if (area < o.min_pixels) continue;
      if (o.seed) {
        // The seed's node: the nearest one.
        const std::size_t sa = std::min((o.seed->first + s / 2) / s, A - 1);
        const std::size_t sb = std::min((o.seed->second + s / 2) / s, B - 1);
        if (sa < ba0 || sa >= ba1 || sb < bb0 || sb >= bb1) continue;
        if (label[(sb - bb0) * bw + (sa - ba0)] != id) continue;
      }
      ++components_;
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
    if (best_label >= 0) median_depth_ = best_depth;
    return Components{std::move(label), best_label};
  }

  // The chosen component's nodes, eroded in the window (outside it the mask is 0, as at the
  // image border), into keep_; the window and its node depths into the members fill_row() reads.
  void keep_eroded(const AutoRegionOptions<Scalar>& o, const NodeWindow& win,
                   const std::vector<std::int32_t>& label, std::int32_t best_label,
                   std::vector<Scalar>&& depth) {
    keep_.assign(label.size(), 0);
    for (std::size_t k = 0; k < keep_.size(); ++k) keep_[k] = label[k] == best_label ? 1 : 0;
    detail::erode(keep_, win.w(), win.h(), (static_cast<std::size_t>(o.inset) + s_ - 1) / s_);
    depth_ = std::move(depth);
    A_ = win.A;
    B_ = win.B;
    ba0_ = win.a0;
    bb0_ = win.b0;
    bw_ = win.w();
    bh_ = win.h();
  }

  // The fill's state: the vector tests (a double source), an empty mask, no row filled, the
  // pixel rows of the window's node rows (rows_).
  void prepare_fill() {
    const std::size_t W = cloud_.width, H = cloud_.height, s = s_;
#if defined(__SSE2__)
    if constexpr (kPairs || kDepthPairs) {
      pair_.near = _mm_set1_pd(near_);
      pair_.far = _mm_set1_pd(far_);
      pair_.has_box = has_box_;
      pair_.box_in_camera = box_in_camera_;
      for (int k = 0; k < 3; ++k) {
        pair_.lo[k] = _mm_set1_pd(box_lo_[k]);
        pair_.hi[k] = _mm_set1_pd(box_hi_[k]);
        for (int c = 0; c < 4; ++c) pair_.T[k][c] = _mm_set1_pd(box_T_(k, c));
      }
    }
#endif
    mask_ = RegionMask{W, H, std::vector<std::uint8_t>(cloud_.size(), 0), 0, {W, H, 0, 0}};
    row_done_.assign(H, 0);
    row_has_.assign(H, 0);
    chebyshev_.assign(s + 2, Scalar(0));
    filled_ = {W, H, 0, 0};
    rows_ = {cell_of(bb0_, B_, H).first, cell_of(bb0_ + bh_ - 1, B_, H).second};
    ok_lattice_ = true;
  }

  // The exact first and last rows of the region: filled from the top and from the bottom until
  // a row adds a pixel; the bounds' columns from the kept nodes' columns (a superset of every
  // row's pixels). No row: the region vanished under the inset (message_).
  void fill_first_and_last_rows(const AutoRegionOptions<Scalar>& o) {
    const std::size_t W = cloud_.width, A = A_, ba0 = ba0_, bw = bw_;
    std::size_t a0 = bw, a1 = 0;
    for (std::size_t k = 0; k < keep_.size(); ++k) {
      if (!keep_[k]) continue;
      a0 = std::min(a0, k % bw);
      a1 = std::max(a1, k % bw + 1);
    }
    std::size_t v_top = rows_.second;
    for (std::size_t v = rows_.first; v < rows_.second; ++v) {
      if (fill_row(v)) {
        v_top = v;
        break;
      }
    }
    if (v_top == rows_.second || a1 == 0) {
      message_ = "auto_region: the nearest surface vanishes under an inset of " +
                 std::to_string(o.inset) + " pixels";
      mask_.count = 0;
      mask_.bounds = {};
      return;
    }
    std::size_t v_bottom = v_top;
    for (std::size_t v = rows_.second; v-- > v_top;) {
      if (fill_row(v)) {
        v_bottom = v;
        break;
      }
    }
    mask_.bounds = {cell_of(ba0 + a0, A, W).first, v_top, cell_of(ba0 + a1 - 1, A, W).second,
                    v_bottom + 1};
  }
  // Node a's cell: the pixels [s·a − h, s·a − h + s), h = ⌊(s − 1)/2⌋, the first from 0 and the
  // last to the image border, so that the cells tile the image.
  std::pair<std::size_t, std::size_t> cell_of(std::size_t a, std::size_t nodes,
                                              std::size_t size) const {
    const std::size_t c = a * s_;
    return {a == 0 ? 0 : c - h_, a + 1 == nodes ? size : c + s_ - h_};
  }
  // The fill's per-pixel tests as one 0/1 value, without branches (at the region's edge pixels
  // pass or fail in no pattern a branch predictor learns): valid, in the depth range, in the box;
  // finite x and y written as x − x == 0 (false for ±∞ and NaN).
  bool passes(const Eigen::Matrix<Scalar, 3, 1>& p) const {
    bool ok = (p.z() >= near_) & (p.z() <= far_) & (p.x() - p.x() == Scalar(0)) &
              (p.y() - p.y() == Scalar(0));
    if (!has_box_) return ok;
    if (box_in_camera_) {
      return ok & (p.x() >= box_lo_.x()) & (p.x() <= box_hi_.x()) & (p.y() >= box_lo_.y()) &
             (p.y() <= box_hi_.y()) & (p.z() >= box_lo_.z()) & (p.z() <= box_hi_.z());
    }
    for (int k = 0; k < 3; ++k) {
      const Scalar c =
          box_T_(k, 0) * p.x() + box_T_(k, 1) * p.y() + box_T_(k, 2) * p.z() + box_T_(k, 3);
      ok = bool(ok & (c >= box_lo_[k]) & (c <= box_hi_[k]));
    }
    return ok;
  }

  const Source& cloud_;
  std::string message_;
  std::size_t components_ = 0;
  double median_depth_ = 0;
  bool ok_lattice_ = false, complete_ = false;
  std::size_t s_ = 1, h_ = 0, A_ = 0, B_ = 0, ba0_ = 0, bb0_ = 0, bw_ = 0, bh_ = 0;
  std::vector<std::uint8_t> keep_;  // eroded kept nodes of the window, bw × bh
  std::vector<Scalar> depth_;       // node depths of the window
  Scalar near_ = 0, far_ = 0, jump_abs_ = 0, jump_rel_ = 0;
  bool has_box_ = false, box_in_camera_ = false;
  Eigen::Matrix<Scalar, 3, 4> box_T_ = Eigen::Matrix<Scalar, 3, 4>::Zero();
  Eigen::Matrix<Scalar, 3, 1> box_lo_ = Eigen::Matrix<Scalar, 3, 1>::Zero(),
                              box_hi_ = Eigen::Matrix<Scalar, 3, 1>::Zero();
#if defined(__SSE2__)
  detail::PairTests pair_;
#endif
  RegionMask mask_;
  std::vector<std::uint8_t> row_done_, row_has_;
  std::pair<std::size_t, std::size_t> rows_{0, 0};  // the pixel rows of the window's node rows
  PixelRect filled_;                                // exact bounds of the rows filled
  std::vector<Scalar> chebyshev_;  // Chebyshev distance to the node per column offset, one row
};

namespace detail {

template <typename Scalar, typename Source>
AutoRegion auto_region(const Source& cloud, const AutoRegionOptions<Scalar>& o) {
  AutoRegionRows<Scalar, Source> rows(cloud, o);
  AutoRegion out;
  out.components = rows.components();
  out.median_depth = rows.median_depth();
  if (!rows.ok()) {
    out.message = rows.message();
    return out;
  }
  out.region = rows.take();
  return out;
}

}  // namespace detail

/// The connected surface nearest the camera: AutoRegionRows, every row filled (see there).
template <typename Scalar>
AutoRegion auto_region(const PointCloud<Scalar>& cloud, const AutoRegionOptions<Scalar>& o = {}) {
  return detail::auto_region<Scalar>(cloud, o);
}

/// The same region straight from a depth image (bit for bit that of its deprojected cloud).
template <typename Scalar>
AutoRegion auto_region(const DepthView<Scalar>& depth, const AutoRegionOptions<Scalar>& o = {}) {
  return detail::auto_region<Scalar>(depth, o);
}

}  // namespace scrubplan
