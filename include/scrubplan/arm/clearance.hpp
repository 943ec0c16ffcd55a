// scrubplan/arm/clearance.hpp — clearance of the tool and the forearm from everything the camera
// sees: the whole observed organized cloud (every valid point, not only the scrubbed region),
// indexed by a uniform grid, against the tool and the arm as capsules.
//
// The scene (ClearanceMap): every valid point of the cloud in the base frame, thinned by blocks
// of `stride` × `stride` pixels: a block's first valid point represents every point of the
// block within `merge` of it, a point farther away (a depth edge: the person's arm in front of
// the back) is kept as its own representative. Each representative carries its spread (the
// largest distance to a point it stands for), so that a distance to the representatives minus
// their spread is a lower bound of the distance to every observed point. The representatives
// are bucketed in a uniform grid of `cell` (counting sort, one pass; cells outside the cloud's
// bounding box are empty).
//
// The bodies (capsules: a segment and a radius; the signed distance of a capsule to a point is
// the point's distance from the segment minus the radius, negative inside):
//   brush     the brush head: the tip (flange + d·K) to brush_length back along K,
//             radius brush_radius;
//   tool      the tool body: the flange to the brush, the capsule's end cap reaching the
//             brush's top (its segment ends body_radius above it), radius body_radius;
//   wrist     the wrist centre C (the J5 axis' crossing of J4 and J6) to the flange,
//             radius wrist_radius;
//   forearm   the elbow (the J3 axis, MDH frame 3's origin) to C, radius forearm_radius.
// The radii are envelopes, not CAD: data/rm65's URDFs give the links' collision geometry as STL
// meshes that are not shipped, and FACTS.md gives the base's φ107 mm only; 40 mm (an 80 mm
// envelope) covers the RM-65's joint housings with room (docs/TIMING.md, "Clearance").
//
// The query (ClearanceMap::distance): the least signed distance between a capsule and the
// observed points, a lower bound (spread subtracted), capped at `cap` (nothing nearer: `cap`),
// optionally leaving out the points within `exclude_radius` of a point (the target surface: the
// skin around the contact point that the brush is meant to touch).
//
// Units: m. Bad options (non-positive sizes) throw scrubplan::Error.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/frames/pose.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace scrubplan {

/// A segment a–b with a radius (m).
template <typename Scalar>
struct Capsule {
  Eigen::Vector3<Scalar> a = Eigen::Vector3<Scalar>::Zero(), b = Eigen::Vector3<Scalar>::Zero();
  Scalar radius = 0;
};

/// What a clearance is measured on (see the file comment).
enum class Body : std::uint8_t { brush, tool, wrist, forearm };

inline const char* to_string(Body b) {
  switch (b) {
    case Body::brush:
      return "brush";
    case Body::tool:
      return "tool body";
    case Body::wrist:
      return "wrist";
    case Body::forearm:
      return "forearm";
  }
  return "unknown";
}

/// The bodies' sizes and the clearance asked of them (m).
template <typename Scalar>
struct ClearanceOptions {
  /// Off: no check at all (the motion is planned as without a scene).
  bool enabled = true;
  /// Out of contact (travel, approach, retreat, joint moves) every body keeps at least this much
  /// from every observed point (approach and retreat: but the target surface).
  Scalar clearance = Scalar(0.010);
  Scalar brush_radius = Scalar(0.010), brush_length = Scalar(0.020);
  Scalar body_radius = Scalar(0.025);
  Scalar wrist_radius = Scalar(0.040), forearm_radius = Scalar(0.040);
  /// The target surface of a contact (approach, scrub, retreat): the observed points within
  /// this distance of the commanded contact point.
  Scalar touch_radius = Scalar(0.050);
  /// The scene's thinning (pixels per block side, merge distance) and grid cell.
  std::size_t stride = 2;
  Scalar merge = Scalar(0.005);
  Scalar cell = Scalar(0.020);

  void check() const {
    detail::require(clearance >= 0 && brush_radius >= 0 && brush_length >= 0 && body_radius >= 0 &&
                        wrist_radius >= 0 && forearm_radius >= 0 && touch_radius >= 0 &&
                        merge >= 0 && cell > 0 && stride >= 1,
                    "ClearanceOptions: sizes must be >= 0 (cell > 0, stride >= 1)");
    detail::require(std::isfinite(clearance + brush_radius + brush_length + body_radius +
                                  wrist_radius + forearm_radius + touch_radius + merge + cell),
                    "ClearanceOptions: non-finite size");
  }
};

/// The observed scene as a grid of representative points (see the file comment).
template <typename Scalar>
class ClearanceMap {
 public:
  using Vec3 = Eigen::Vector3<Scalar>;

  ClearanceMap() = default;

  /// Every valid point of `camera_cloud` (a PointCloud or a DepthView, camera frame), in the
  /// base frame through base_T_camera.
  /// @throws Error on invalid options.
  template <typename Source>
  static ClearanceMap build(const Source& camera_cloud, const Pose3<Scalar>& base_T_camera,
                            const ClearanceOptions<Scalar>& o = {}) {
    o.check();
    ClearanceMap m;
    m.cell_ = o.cell;
    const std::size_t W = camera_cloud.width, H = std::max<std::size_t>(camera_cloud.height, 1);
    const std::size_t s = o.stride, sv = camera_cloud.height > 1 ? o.stride : 1;
    std::vector<Vec3> pts;
    std::vector<Scalar> spread;
    for (std::size_t v0 = 0; v0 < H; v0 += sv) {
      for (std::size_t u0 = 0; u0 < W; u0 += s) {
        const std::size_t first = pts.size();
        for (std::size_t v = v0; v < std::min(H, v0 + sv); ++v) {
          for (std::size_t u = u0; u < std::min(W, u0 + s); ++u) {
            if (!camera_cloud.valid(v * W + u)) continue;
            const Vec3 p = base_T_camera * Vec3(camera_cloud.point(u, v));
            bool covered = false;
            for (std::size_t r = first; r < pts.size() && !covered; ++r) {
              const Scalar d = (p - pts[r]).norm();
              if (d <= o.merge) {
                spread[r] = std::max(spread[r], d);
                covered = true;
              }
            }
            if (!covered) {
              pts.push_back(p);
              spread.push_back(0);
            }
          }
        }
      }
    }
    m.observed_ = 0;
    for (std::size_t i = 0; i < W * H && i < camera_cloud.size(); ++i) {
      m.observed_ += camera_cloud.valid(i) ? 1 : 0;
    }
    m.sort_into_cells(pts, spread);
    return m;
  }

  /// Valid points seen, representatives kept.
  std::size_t observed() const { return observed_; }
  std::size_t size() const { return points_.size(); }
  bool empty() const { return points_.empty(); }
  Scalar max_spread() const { return max_spread_; }

  /// The least signed distance (m) between capsule c and the observed points, a lower bound
  /// (each representative's spread subtracted), capped at `cap`; the points within
  /// exclude_radius of *exclude_center (if given) left out.
  Scalar distance(const Capsule<Scalar>& c, Scalar cap, const Vec3* exclude_center = nullptr,
                  Scalar exclude_radius = 0) const {
    Targets t;
    t.centre[0] = exclude_center;
    t.radius = exclude_radius;
    return distance(c, cap, t).outside;
  }

  /// The target surfaces of a query: the points within `radius` of up to two contact points.
  struct Targets {
    std::array<const Vec3*, 2> centre{nullptr, nullptr};
    Scalar radius = 0;
    bool need_inside = true;  ///< false: the distance inside is not asked for (cells skipped)
    /// The cell of centre c and half-diagonal h lies inside a target.
    bool covers(const Vec3& c, Scalar h) const {
      const Scalar r = radius - h;
      if (!(r > 0)) return false;
      return (centre[0] && (c - *centre[0]).squaredNorm() < r * r) ||
             (centre[1] && (c - *centre[1]).squaredNorm() < r * r);
    }
    bool contains(const Vec3& p) const {
      const Scalar r2 = radius * radius;
      return (centre[0] && (p - *centre[0]).squaredNorm() < r2) ||
             (centre[1] && (p - *centre[1]).squaredNorm() < r2);
    }
  };
  /// A capsule's least signed distance to the points outside the targets and to those inside.
  struct Split {
    Scalar outside, inside;
  };

  /// distance() split by the targets (both capped at `cap`, lower bounds as distance()'s).
  Split distance(const Capsule<Scalar>& c, Scalar cap, const Targets& targets) const {
    Split out{cap, cap};
    if (points_.empty()) return out;
    const Scalar reach = c.radius + std::max(cap, Scalar(0)) + max_spread_;
    const Vec3 lo = c.a.cwiseMin(c.b).array() - reach, hi = c.a.cwiseMax(c.b).array() + reach;
    std::array<long, 3> i0, i1;
    for (int k = 0; k < 3; ++k) {
      i0[k] = std::max(0L, long(std::floor((lo[k] - origin_[k]) / cell_)));
      i1[k] = std::min(long(dims_[k]) - 1, long(std::floor((hi[k] - origin_[k]) / cell_)));
      if (i0[k] > i1[k] || !std::isfinite(lo[k] + hi[k])) return out;
    }
    const Scalar half_diag = cell_ * Scalar(0.8660254037844386);
    const bool any_target = targets.centre[0] || targets.centre[1];
    for (long z = i0[2]; z <= i1[2]; ++z) {
      for (long y = i0[1]; y <= i1[1]; ++y) {
        for (long x = i0[0]; x <= i1[0]; ++x) {
          const std::size_t id = index(std::size_t(x), std::size_t(y), std::size_t(z));
          const std::uint32_t a = start_[id], b = start_[id + 1];
          if (a == b) continue;
          const Vec3 centre =
              origin_ +
              cell_ * (Vec3(Scalar(x), Scalar(y), Scalar(z)).array() + Scalar(0.5)).matrix();
          if (segment_distance(centre, c.a, c.b) - half_diag - c.radius - max_spread_ >=
              (targets.need_inside ? std::max(out.outside, out.inside) : out.outside)) {
            continue;
          }
          if (!targets.need_inside && any_target && targets.covers(centre, half_diag)) continue;
          for (std::uint32_t i = a; i < b; ++i) {
            const Vec3& p = points_[i];
            const Scalar d = segment_distance(p, c.a, c.b) - c.radius - spread_[i];
            Scalar& best = any_target && targets.contains(p) ? out.inside : out.outside;
            best = std::min(best, d);
          }
        }
      }
    }
    return out;
  }

  /// Distance from p to the segment a–b.
  static Scalar segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
    const Vec3 ab = b - a;
    const Scalar len2 = ab.squaredNorm();
    const Scalar t =
        len2 > 0 ? std::clamp((p - a).dot(ab) / len2, Scalar(0), Scalar(1)) : Scalar(0);
    return (p - (a + t * ab)).norm();
  }

 private:
  std::size_t index(std::size_t x, std::size_t y, std::size_t z) const {
    return (z * dims_[1] + y) * dims_[0] + x;
  }

  // Counting sort of the representatives into the grid's cells (the grid coarsened until it
  // has at most 2^22 cells: a far outlier does not make it huge).
  void sort_into_cells(const std::vector<Vec3>& pts, const std::vector<Scalar>& spread) {
    start_.assign(1, 0);
    dims_ = {0, 0, 0};
    if (pts.empty()) return;
    Vec3 lo = pts.front(), hi = pts.front();
    for (const auto& p : pts) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    origin_ = lo;
    const auto dims_at = [&](Scalar c) {
      std::array<std::size_t, 3> d{};
      for (int k = 0; k < 3; ++k) d[std::size_t(k)] = std::size_t((hi[k] - lo[k]) / c) + 1;
      return d;
    };
    dims_ = dims_at(cell_);
    while (double(dims_[0]) * double(dims_[1]) * double(dims_[2]) > double(1 << 22)) {
      cell_ *= Scalar(1.5);
      dims_ = dims_at(cell_);
    }
    const std::size_t n = dims_[0] * dims_[1] * dims_[2];
    std::vector<std::uint32_t> id(pts.size());
    start_.assign(n + 1, 0);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      std::array<std::size_t, 3> c{};
      for (int k = 0; k < 3; ++k) {
        c[std::size_t(k)] =
            std::min(dims_[std::size_t(k)] - 1, std::size_t((pts[i][k] - lo[k]) / cell_));
      }
      id[i] = std::uint32_t(index(c[0], c[1], c[2]));
      ++start_[id[i] + 1];
    }
    for (std::size_t k = 0; k < n; ++k) start_[k + 1] += start_[k];
    std::vector<std::uint32_t> fill(start_.begin(), start_.end() - 1);
    points_.resize(pts.size());
    spread_.resize(pts.size());
    max_spread_ = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const std::uint32_t at = fill[id[i]]++;
      points_[at] = pts[i];
      spread_[at] = spread[i];
      max_spread_ = std::max(max_spread_, spread[i]);
    }
  }

  Scalar cell_ = Scalar(0.02);
  Vec3 origin_ = Vec3::Zero();
  std::array<std::size_t, 3> dims_{0, 0, 0};
  std::vector<std::uint32_t> start_{0};  // per cell: its first point; one past the end last
  std::vector<Vec3> points_;
  std::vector<Scalar> spread_;
  Scalar max_spread_ = 0;
  std::size_t observed_ = 0;
};

/// The arm's forearm in the base frame at joints q: the elbow and the wrist centre.
template <typename Scalar>
struct Forearm {
  Eigen::Vector3<Scalar> elbow, wrist;
};

/// The scene and the arm the planner checks motions against: `map` (nullptr: no check) and the
/// forearm at given joints (empty: only the tool's bodies are checked).
template <typename Scalar>
struct SceneClearance {
  const ClearanceMap<Scalar>* map = nullptr;
  std::function<Forearm<Scalar>(const Eigen::VectorX<Scalar>&)> forearm;
  bool active() const { return map != nullptr && !map->empty(); }
};

/// The least clearance of a configuration and the body where it is: from the points outside
/// the target surfaces (`distance`) and from those inside (`target`).
template <typename Scalar>
struct BodyClearance {
  Scalar distance = std::numeric_limits<Scalar>::infinity();
  Body body = Body::brush;
  Scalar target = std::numeric_limits<Scalar>::infinity();
  Body target_body = Body::brush;
  /// The least distance to the target surface of the bodies but the brush (the brush is meant to
  /// touch it; the others never).
  Scalar target_rest = std::numeric_limits<Scalar>::infinity();
  Body target_rest_body = Body::tool;
};

/// The bodies' capsules at a flange pose (tool length d), with the forearm if given: brush,
/// tool, then wrist and forearm.
template <typename Scalar>
std::vector<std::pair<Body, Capsule<Scalar>>> body_capsules(const Pose3<Scalar>& base_T_flange,
                                                            Scalar tool_length,
                                                            const ClearanceOptions<Scalar>& o,
                                                            const Forearm<Scalar>* arm = nullptr) {
  const Eigen::Vector3<Scalar> f = base_T_flange.translation(), K = base_T_flange.linear().col(2);
  const Eigen::Vector3<Scalar> tip = f + tool_length * K;
  const Scalar brush = std::min(o.brush_length, tool_length);
  const Eigen::Vector3<Scalar> brush_top = tip - brush * K;
  const Scalar body_end = std::max(Scalar(0), tool_length - brush - o.body_radius);
  std::vector<std::pair<Body, Capsule<Scalar>>> out;
  out.reserve(4);
  out.push_back({Body::brush, {tip, brush_top, o.brush_radius}});
  out.push_back({Body::tool, {f, f + body_end * K, o.body_radius}});
  if (arm) {
    out.push_back({Body::wrist, {arm->wrist, f, o.wrist_radius}});
    out.push_back({Body::forearm, {arm->elbow, arm->wrist, o.forearm_radius}});
  }
  return out;
}

/// The least signed clearance over the bodies at a flange pose (see body_capsules), capped at
/// `cap`, split by the target surfaces: the points within o.touch_radius of *contact and of
/// *contact2 (either may be nullptr).
template <typename Scalar>
BodyClearance<Scalar> body_clearance(const ClearanceMap<Scalar>& map,
                                     const Pose3<Scalar>& base_T_flange, Scalar tool_length,
                                     const ClearanceOptions<Scalar>& o, Scalar cap,
                                     const Forearm<Scalar>* arm = nullptr,
                                     const Eigen::Vector3<Scalar>* contact = nullptr,
                                     const Eigen::Vector3<Scalar>* contact2 = nullptr,
                                     bool need_target = true) {
  BodyClearance<Scalar> out;
  out.distance = out.target = cap;
  typename ClearanceMap<Scalar>::Targets t;
  t.centre = {contact, contact2};
  t.radius = o.touch_radius;
  t.need_inside = need_target;
  for (const auto& [body, c] : body_capsules(base_T_flange, tool_length, o, arm)) {
    const auto d =
        map.distance(c, need_target ? std::max(out.distance, out.target) : out.distance, t);
    if (d.outside < out.distance) {
      out.distance = d.outside;
      out.body = body;
    }
    if (d.inside < out.target) {
      out.target = d.inside;
      out.target_body = body;
    }
    if (body != Body::brush && d.inside < out.target_rest) {
      out.target_rest = d.inside;
      out.target_rest_body = body;
    }
  }
  return out;
}

/// The check of a straight joint-space move (the move to the first setpoint, from the joints the
/// controller reports).
template <typename Scalar>
struct JointMoveClearance {
  bool ok = true;
  std::string message;                                             ///< why not, when !ok
  Scalar min_clearance = std::numeric_limits<Scalar>::infinity();  ///< m (capped)
  Scalar at = 0;  ///< where along the move (0 = from, 1 = to) the least clearance is
  Body body = Body::brush;
};

/// Checks the straight joint-space line from `from` to `to` (every joint linear in one
/// parameter, as a controller's movej): every body at least o.clearance from every observed
/// point, at steps of at most `step` rad of the largest joint change (and both ends). `fk(q)` is
/// base_T_flange, `forearm(q)` the elbow and wrist centre (empty: the tool only). `target`: the
/// contact point below the move's end (the first setpoint is the standoff above it): the points
/// within o.touch_radius of it are the target surface, which no body may enter (distance ≥ 0)
/// but which the clearance does not apply to (the standoff is what keeps the brush off it) —
/// except the brush, by at most `brush_into_target` (≥ 0; e.g. the press depth: the brush is
/// compliant and meant to touch that surface, so a touch within the press is not "into the
/// body beyond the press"; a controller's joint-space move ends its swing towards the standoff
/// pose from the side, which on the default scene puts the brush capsule 0.3 mm into it).
/// @throws Error on mismatched sizes, non-finite joints, step ≤ 0 or brush_into_target < 0.
template <typename Scalar, typename Fk>
JointMoveClearance<Scalar> check_joint_move(
    const ClearanceMap<Scalar>& map, const Eigen::VectorX<Scalar>& from,
    const Eigen::VectorX<Scalar>& to, Fk&& fk,
    const std::function<Forearm<Scalar>(const Eigen::VectorX<Scalar>&)>& forearm,
    Scalar tool_length, const ClearanceOptions<Scalar>& o,
    const Eigen::Vector3<Scalar>* target = nullptr, Scalar step = Scalar(0.005),
    Scalar brush_into_target = Scalar(0)) {
  detail::require(brush_into_target >= 0 && std::isfinite(brush_into_target),
                  "check_joint_move: brush_into_target must be finite and >= 0, got ",
                  brush_into_target);
  detail::require(from.size() == to.size() && from.size() > 0 && from.allFinite() && to.allFinite(),
                  "check_joint_move: need two finite joint vectors of one size, got ", from.size(),
                  " and ", to.size());
  detail::require(step > 0 && std::isfinite(step), "check_joint_move: step must be > 0, got ",
                  step);
  o.check();
  JointMoveClearance<Scalar> out;
  const Scalar span = (to - from).cwiseAbs().maxCoeff();
  const long n = std::max(1L, long(std::ceil(span / step)));
  const Scalar cap = o.clearance + Scalar(0.05);
  for (long k = 0; k <= n; ++k) {
    const Scalar w = Scalar(k) / Scalar(n);
    const Eigen::VectorX<Scalar> q = k == n ? to : Eigen::VectorX<Scalar>(from + w * (to - from));
    std::optional<Forearm<Scalar>> arm;
    if (forearm) arm = forearm(q);
    const auto c = body_clearance(map, fk(q), tool_length, o, cap, arm ? &*arm : nullptr, target);
    if (c.distance < out.min_clearance) {
      out.min_clearance = c.distance;
      out.at = w;
      out.body = c.body;
    }
    // The brush within its allowance, every other body outside the target surface.
    const bool rest_in = c.target_rest < 0;
    const bool brush_in = c.target_body == Body::brush && c.target < -brush_into_target;
    if ((rest_in || brush_in) && out.ok) {
      const Body b = rest_in ? c.target_rest_body : Body::brush;
      const Scalar depth = rest_in ? -c.target_rest : -c.target;
      out.ok = false;
      out.body = b;
      out.at = w;
      char what[200];
      std::snprintf(what, sizeof what,
                    "the move to start would take the %s %.1f mm into the target surface (%.0f %% "
                    "of the way)",
                    to_string(b), double(depth) * 1e3, double(w) * 100);
      out.message = what;
    }
  }
  if (out.ok && out.min_clearance < o.clearance) {
    out.ok = false;
    char what[200];
    std::snprintf(what, sizeof what,
                  "the move to start would bring the %s within %.1f mm of the observed scene "
                  "(%.0f %% of the way; at least %.1f mm needed)",
                  to_string(out.body), double(out.min_clearance) * 1e3, double(out.at) * 100,
                  double(o.clearance) * 1e3);
    out.message = what;
  }
  return out;
}

}  // namespace scrubplan
