// scrubplan/scene/virtual_camera.hpp — the virtual depth camera: a triangle mesh rendered into an
// organized cloud with the true surface normals (the default scene: scene/default_scene.hpp).
//
// Model (docs/CAMERA.md): an ideal pinhole (PinholeIntrinsics; pixel centres at integer
// coordinates, x = (u − cx)·z/fx) at the pose mesh_T_camera (the optical frame, +z forward,
// +x right, +y down, expressed in the mesh frame). Each pixel measures the nearest surface hit
// by the ray through its centre, exactly: there is no anti-aliasing and no blend at depth
// edges, so a silhouette pixel takes the depth of the surface its centre ray actually hits.
//
// Algorithm: a z-buffer rasterizer decides, per pixel centre, which triangle is nearest; then
// the exact ray–triangle intersection (Möller–Trumbore) of the winning triangle gives the point,
// which lies on the mesh to round-off (the truth the tests compare against).
//  * Coverage: 2D edge functions on the projected vertices, evaluated in a canonical vertex
//    order (so the two triangles sharing an edge compute bit-identical values with opposite
//    signs) with a tie-break for centres exactly on an edge (a symbolic perturbation of the
//    sample point by (ε, ε²)): triangles sharing an edge leave no gap and never both cover a
//    pixel, and a centre exactly on a shared vertex goes to exactly one triangle of the fan.
//  * Near plane: triangles crossing z = min_depth are clipped in 3D against it before
//    projection; the clip point of an edge is computed from its two end points in canonical
//    order, so neighbours get the same point. Pixels whose hit lies outside
//    [min_depth, max_depth] are rejected per pixel, so nothing behind the camera is ever seen.
//  * Depth test on 1/z, which is affine in the pixel ray: 1/z = (n·d)/(n·a) for the triangle's
//    plane n·p = n·a and the ray d = ((u − cx)/fx, (v − cy)/fy, 1). Nearest wins; an exact tie
//    keeps the triangle rendered first (the lower index, or the earlier one in the subset).
//  * Back-face culling (default on): a triangle whose projected winding is clockwise in the
//    image as seen from the camera — its outward normal faces away — is skipped, so a back
//    view of a closed body never sees inner faces.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/scene/mesh.hpp"
#include "scrubplan/surface/camera.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace scrubplan {

/// Options of VirtualCamera.
template <typename Scalar = double>
struct RenderOptions {
  /// Nearest depth seen (m along +z, > 0): geometry closer than this is clipped away.
  Scalar min_depth = Scalar(0.05);
  /// Farthest depth seen (m along +z, > min_depth; may be infinite).
  Scalar max_depth = std::numeric_limits<Scalar>::infinity();
  /// Skip triangles whose outward normal faces away from the camera (default). Off: two-sided.
  bool cull_back_faces = true;
  /// Fill DepthRender::fragments (how many triangles cover each pixel centre; a testing aid).
  bool count_fragments = false;
  /// Render only these triangle indices (empty: all triangles).
  std::vector<std::uint32_t> triangles;

  /// @throws scrubplan::Error unless 0 < min_depth < max_depth and every index in `triangles`
  /// is < triangle_count.
  void check(std::size_t triangle_count) const {
    detail::require(std::isfinite(min_depth) && min_depth > Scalar(0),
                    "RenderOptions: min_depth must be finite and > 0, got ", min_depth);
    detail::require(!std::isnan(max_depth) && max_depth > min_depth,
                    "RenderOptions: max_depth must be > min_depth = ", min_depth, ", got ",
                    max_depth);
    for (std::uint32_t t : triangles) {
      detail::require(t < triangle_count, "RenderOptions: triangle index ", t, " but the mesh has ",
                      triangle_count, " triangles");
    }
  }
};

/// Quantizes the depth of an organized cloud into a raw 16-bit image as a camera delivers it:
/// value = round(z / depth_unit), 0 (no measurement) for an invalid point, a depth that rounds
/// to 0, or one beyond 65535 units (65.535 m at 1 mm).
/// @param depth_unit metres per unit (> 0): 0.001 is the D435 / OpenNI default (millimetres).
/// @throws scrubplan::Error if depth_unit is not finite and > 0.
template <typename Scalar>
DepthImage quantize_depth(const PointCloud<Scalar>& camera_p, Scalar depth_unit) {
  camera_p.check();
  detail::require(std::isfinite(depth_unit) && depth_unit > Scalar(0),
                  "quantize_depth: depth_unit must be finite and > 0, got ", depth_unit);
  DepthImage image;
  image.width = camera_p.width;
  image.height = camera_p.height;
  image.data.assign(camera_p.points.size(), 0);
  for (std::size_t i = 0; i < camera_p.points.size(); ++i) {
    const auto& p = camera_p.points[i];
    if (!PointCloud<Scalar>::is_valid(p)) continue;
    const double units = std::round(static_cast<double>(p.z()) / static_cast<double>(depth_unit));
    if (units >= 1.0 && units <= 65535.0) image.data[i] = static_cast<std::uint16_t>(units);
  }
  return image;
}

/// One frame of the virtual camera. All per-pixel vectors are row-major, W·H long (pixel (u, v)
/// at index v·W + u), in the camera optical frame.
template <typename Scalar = double>
struct DepthRender {
  using Point = Eigen::Matrix<Scalar, 3, 1>;

  /// The intrinsics the frame was rendered with.
  PinholeIntrinsics<Scalar> intrinsics;
  /// The organized cloud (m): the exact hit of each pixel's centre ray on the nearest visible
  /// surface, on the mesh to round-off; NaN where nothing is hit. No normals attached.
  PointCloud<Scalar> camera_p;
  /// Unit outward normal of the hit triangle (its face normal); NaN where nothing is hit.
  std::vector<Point> face_normals;
  /// Unit smooth normal: the barycentric interpolation of the area-weighted vertex normals
  /// (TriangleMesh::vertex_normals), renormalized; outward; NaN where nothing is hit.
  std::vector<Point> smooth_normals;
  /// Index of the hit triangle in the mesh, −1 where nothing is hit.
  std::vector<std::int32_t> triangle;
  /// 1 where a surface is hit, 0 elsewhere.
  std::vector<std::uint8_t> valid;
  /// With RenderOptions::count_fragments: the number of rendered triangles whose coverage test
  /// accepted the pixel centre with a hit inside [min_depth, max_depth]; empty otherwise.
  std::vector<std::uint16_t> fragments;

  std::size_t width() const { return camera_p.width; }
  std::size_t height() const { return camera_p.height; }
  /// Number of pixels that hit a surface.
  std::size_t valid_count() const {
    std::size_t n = 0;
    for (std::uint8_t m : valid) n += m;
    return n;
  }
  /// The raw 16-bit depth image of the frame (see quantize_depth).
  DepthImage depth_image(Scalar depth_unit = Scalar(0.001)) const {
    return quantize_depth(camera_p, depth_unit);
  }
};

namespace detail {

/// Throws unless `R` is a rotation (orthonormal within √ε·10, det > 0) and `t` is finite.
template <typename Scalar>
void require_rigid(const Eigen::Matrix<Scalar, 3, 3>& R, const Eigen::Matrix<Scalar, 3, 1>& t,
                   const char* who) {
  const Scalar tol = Scalar(10) * std::sqrt(std::numeric_limits<Scalar>::epsilon());
  const Scalar err = (R.transpose() * R - Eigen::Matrix<Scalar, 3, 3>::Identity()).norm();
  detail::require(R.allFinite() && t.allFinite() && err <= tol && R.determinant() > Scalar(0), who,
                  ": mesh_T_camera must be a finite rigid transform (|RᵀR − I| = ", err,
                  ", det R = ", R.determinant(), ")");
}

/// Lexicographic order on (x, y, z): the canonical order of the two ends of an edge.
template <typename V>
bool lex_less(const V& a, const V& b) {
  for (Eigen::Index k = 0; k < a.size(); ++k) {
    if (a[k] < b[k]) return true;
    if (b[k] < a[k]) return false;
  }
  return false;
}

}  // namespace detail

/// The virtual depth camera: a mesh and intrinsics, rendered from any pose.
///
/// Construction copies the mesh and computes its area-weighted vertex normals once. render()
/// reuses the camera's scratch buffers and the output's storage, so once both are sized a
/// frame allocates nothing; for the same reason render() is not const and one VirtualCamera
/// must not render from two threads at once (use one camera per thread).
template <typename Scalar = double>
class VirtualCamera {
 public:
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  using Pixel = Eigen::Matrix<Scalar, 2, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

  /// @param mesh the surface (m), CCW seen from outside; copied.
  /// @param K intrinsics of the W × H image.
  /// @throws scrubplan::Error if the mesh indexes past its vertices, has 2³¹ triangles or more,
  /// or if K or the options are invalid (PinholeIntrinsics::check, RenderOptions::check).
  VirtualCamera(TriangleMesh<Scalar> mesh, const PinholeIntrinsics<Scalar>& K,
                RenderOptions<Scalar> options = {})
      : mesh_(std::move(mesh)), K_(K), opt_(std::move(options)) {
    mesh_.check();
    detail::require(
        mesh_.triangle_count() < static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()),
        "VirtualCamera: ", mesh_.triangle_count(), " triangles exceed int32 ids");
    K_.check();
    opt_.check(mesh_.triangle_count());
    vertex_normals_ = mesh_.vertex_normals();
  }

  const TriangleMesh<Scalar>& mesh() const { return mesh_; }
  const PinholeIntrinsics<Scalar>& intrinsics() const { return K_; }
  const RenderOptions<Scalar>& options() const { return opt_; }
  /// @throws scrubplan::Error as RenderOptions::check.
  void set_options(RenderOptions<Scalar> options) {
    options.check(mesh_.triangle_count());
    opt_ = std::move(options);
  }
  /// The area-weighted unit vertex normals of the mesh (mesh frame).
  const std::vector<Point>& vertex_normals() const { return vertex_normals_; }

  /// Renders one frame from `mesh_T_camera` (the optical frame in the mesh frame; rigid).
  /// @throws scrubplan::Error if the pose is not a finite rigid transform.
  template <int Mode>
  DepthRender<Scalar> render(const Eigen::Transform<Scalar, 3, Mode>& mesh_T_camera) {
    DepthRender<Scalar> out;
    render(mesh_T_camera, out);
    return out;
  }

  /// As render(mesh_T_camera), into `out`, reusing its storage.
  template <int Mode>
  void render(const Eigen::Transform<Scalar, 3, Mode>& mesh_T_camera, DepthRender<Scalar>& out) {
    static_assert(Mode != int(Eigen::Projective), "mesh_T_camera must be rigid, not projective");
    const Matrix3 mesh_R_camera = mesh_T_camera.linear();
    const Point mesh_t_camera = mesh_T_camera.translation();
    detail::require_rigid(mesh_R_camera, mesh_t_camera, "VirtualCamera::render");
    const Matrix3 camera_R_mesh = mesh_R_camera.transpose();

    const std::size_t W = K_.width, H = K_.height, N = W * H;
    const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
    const Point nan3 = Point::Constant(nan);

    // Pixel rays d = (xs[u], ys[v], 1).
    xs_.resize(W);
    ys_.resize(H);
    for (std::size_t u = 0; u < W; ++u) xs_[u] = (static_cast<Scalar>(u) - K_.cx) / K_.fx;
    for (std::size_t v = 0; v < H; ++v) ys_[v] = (static_cast<Scalar>(v) - K_.cy) / K_.fy;

    // Vertices in the camera frame, and projected where in front of the near plane.
    const std::size_t nv = mesh_.vertex_count();
    camera_v_.resize(nv);
    camera_n_.resize(nv);
    pixel_v_.resize(nv);
    for (std::size_t i = 0; i < nv; ++i) {
      const Point c = camera_R_mesh * (mesh_.vertices[i] - mesh_t_camera);
      camera_v_[i] = c;
      camera_n_[i] = camera_R_mesh * vertex_normals_[i];
      pixel_v_[i] = project(c);
    }

    inv_depth_.assign(N, Scalar(0));
    out.triangle.assign(N, -1);
    if (opt_.count_fragments) {
      out.fragments.assign(N, 0);
    } else {
      out.fragments.clear();
    }

    const Scalar inv_near = Scalar(1) / opt_.min_depth;
    const Scalar inv_far = std::isinf(opt_.max_depth) ? Scalar(0) : Scalar(1) / opt_.max_depth;
    if (opt_.triangles.empty()) {
      for (std::size_t t = 0; t < mesh_.triangle_count(); ++t) {
        rasterize(t, inv_near, inv_far, out);
      }
    } else {
      for (std::uint32_t t : opt_.triangles) rasterize(t, inv_near, inv_far, out);
    }

    // Resolve: the exact ray–triangle intersection of each pixel's winner. Möller–Trumbore
    // with the ray origin at the camera centre, its terms regrouped so that the per-triangle
    // part is computed once per run of pixels of the same triangle: with e1 = b − a,
    // e2 = c − a, n = e1 × e2, q = e1 × a: det = −n·d, β = (a × e2)·d / det, γ = q·d / det,
    // z = (e2·q) / det.
    out.intrinsics = K_;
    out.camera_p.width = W;
    out.camera_p.height = H;
    out.camera_p.points.resize(N);
    out.camera_p.normals.clear();
    out.face_normals.resize(N);
    out.smooth_normals.resize(N);
    out.valid.assign(N, 0);
    std::int32_t cached = -1;
    Point n_t = Point::Zero(), fn = Point::Zero(), b_t = Point::Zero(), q_t = Point::Zero();
    Scalar z_num = 0;
    bool degenerate = true;
    const std::array<std::uint32_t, 3>* tri = nullptr;
    for (std::size_t v = 0; v < H; ++v) {
      for (std::size_t u = 0; u < W; ++u) {
        const std::size_t i = v * W + u;
        const std::int32_t t = out.triangle[i];
        if (t < 0) {
          out.camera_p.points[i] = nan3;
          out.face_normals[i] = nan3;
          out.smooth_normals[i] = nan3;
          continue;
        }
        if (t != cached) {
          cached = t;
          tri = &mesh_.triangles[static_cast<std::size_t>(t)];
          const Point& a = camera_v_[(*tri)[0]];
          const Point e1 = camera_v_[(*tri)[1]] - a;
          const Point e2 = camera_v_[(*tri)[2]] - a;
          n_t = e1.cross(e2);
          b_t = a.cross(e2);
          q_t = e1.cross(a);
          z_num = e2.dot(q_t);
          const Scalar len = n_t.norm();
          degenerate = !(len > Scalar(0));
          fn = degenerate ? Point(Point::Zero()) : Point(n_t / len);
        }
        const Point d(xs_[u], ys_[v], Scalar(1));
        const Scalar inv_det = Scalar(-1) / n_t.dot(d);
        const Scalar z = z_num * inv_det;
        const Point p = z * d;
        if (degenerate || !(z > Scalar(0)) || !p.allFinite()) {
          out.triangle[i] = -1;  // numerically degenerate: treated as no hit
          out.camera_p.points[i] = nan3;
          out.face_normals[i] = nan3;
          out.smooth_normals[i] = nan3;
          continue;
        }
        // Barycentrics clamped to the triangle (they leave it only by round-off).
        Scalar lb = std::clamp(b_t.dot(d) * inv_det, Scalar(0), Scalar(1));
        Scalar lc = std::clamp(q_t.dot(d) * inv_det, Scalar(0), Scalar(1));
        if (lb + lc > Scalar(1)) {
          const Scalar s = lb + lc;
          lb /= s;
          lc /= s;
        }
        const Scalar la = Scalar(1) - lb - lc;
        Point sn =
            la * camera_n_[(*tri)[0]] + lb * camera_n_[(*tri)[1]] + lc * camera_n_[(*tri)[2]];
        const Scalar sn_len = sn.norm();
        out.camera_p.points[i] = p;
        out.face_normals[i] = fn;
        out.smooth_normals[i] = sn_len > Scalar(0) ? Point(sn / sn_len) : fn;
        out.valid[i] = 1;
      }
    }
  }

 private:
  static constexpr int kMaxPolygon = 4;  // a triangle clipped by one plane

  Pixel project(const Point& c) const {
    if (!(c.z() >= opt_.min_depth))
      return Pixel::Constant(std::numeric_limits<Scalar>::quiet_NaN());
    return Pixel(K_.fx * c.x() / c.z() + K_.cx, K_.fy * c.y() / c.z() + K_.cy);
  }

  // The point of edge (p, q) on the near plane, from its ends in canonical order.
  Pixel near_clip(const Point& p, const Point& q) const {
    const bool swap = detail::lex_less(q, p);
    const Point& a = swap ? q : p;
    const Point& b = swap ? p : q;
    const Scalar s = (opt_.min_depth - a.z()) / (b.z() - a.z());
    Point x = a + s * (b - a);
    x.z() = opt_.min_depth;
    return Pixel(K_.fx * x.x() / x.z() + K_.cx, K_.fy * x.y() / x.z() + K_.cy);
  }

  void rasterize(std::size_t t, Scalar inv_near, Scalar inv_far, DepthRender<Scalar>& out) {
    const auto& tri = mesh_.triangles[t];
    const std::array<const Point*, 3> cv = {&camera_v_[tri[0]], &camera_v_[tri[1]],
                                            &camera_v_[tri[2]]};
    const Scalar zn = opt_.min_depth;
    const std::array<bool, 3> in = {cv[0]->z() >= zn, cv[1]->z() >= zn, cv[2]->z() >= zn};
    if (!in[0] && !in[1] && !in[2]) return;
    if (cv[0]->z() > opt_.max_depth && cv[1]->z() > opt_.max_depth && cv[2]->z() > opt_.max_depth) {
      return;
    }

    // The visible polygon in pixel coordinates (Sutherland–Hodgman against z = min_depth).
    std::array<Pixel, kMaxPolygon> P;
    int n = 0;
    for (int k = 0; k < 3; ++k) {
      const int k1 = (k + 1) % 3;
      if (in[k]) P[n++] = pixel_v_[tri[k]];
      if (in[k] != in[k1]) P[n++] = near_clip(*cv[k], *cv[k1]);
    }
    if (n < 3) return;

    // Orientation: twice the signed area in pixel coordinates. < 0: the outward normal faces
    // the camera (CCW seen from outside appears CW in an image whose y axis points down).
    Scalar area = 0;
    for (int k = 1; k + 1 < n; ++k) {
      const Pixel e1 = P[k] - P[0], e2 = P[k + 1] - P[0];
      area += e1.x() * e2.y() - e1.y() * e2.x();
    }
    if (!std::isfinite(area) || area == Scalar(0)) return;
    if (opt_.cull_back_faces && area > Scalar(0)) return;
    const Scalar orient = area > Scalar(0) ? Scalar(1) : Scalar(-1);

    // Plane of the triangle: 1/z = (n·d)/(n·a) = wa·x + wb·y + wc on the ray d = (x, y, 1).
    const Point normal = (*cv[1] - *cv[0]).cross(*cv[2] - *cv[0]);
    const Scalar rho = normal.dot(*cv[0]);
    if (!(std::abs(rho) > Scalar(0)) || !std::isfinite(rho)) return;
    const Scalar wa = normal.x() / rho, wb = normal.y() / rho, wc = normal.z() / rho;

    // Edge functions in canonical order: E(x, y) = dx·(y − py) − dy·(x − px) from the
    // lexicographically smaller end p; F = sign·E > 0 inside. On F = 0 the tie-break accepts
    // iff the gradient of F, sign·(−dy, dx), points to +x (or, if vertical, to +y).
    std::array<Scalar, kMaxPolygon> px, py, dx, dy, sg, row;
    std::array<bool, kMaxPolygon> tie;
    Scalar minx = P[0].x(), maxx = P[0].x(), miny = P[0].y(), maxy = P[0].y();
    for (int k = 0; k < n; ++k) {
      const Pixel& a = P[k];
      const Pixel& b = P[(k + 1) % n];
      const bool swap = detail::lex_less(b, a);
      const Pixel& p = swap ? b : a;
      const Pixel& q = swap ? a : b;
      px[k] = p.x();
      py[k] = p.y();
      dx[k] = q.x() - p.x();
      dy[k] = q.y() - p.y();
      sg[k] = swap ? -orient : orient;
      const Scalar gx = -sg[k] * dy[k], gy = sg[k] * dx[k];
      tie[k] = gx > Scalar(0) || (gx == Scalar(0) && gy > Scalar(0));
      minx = std::min(minx, a.x());
      maxx = std::max(maxx, a.x());
      miny = std::min(miny, a.y());
      maxy = std::max(maxy, a.y());
    }

    const Scalar wmax = static_cast<Scalar>(K_.width - 1),
                 hmax = static_cast<Scalar>(K_.height - 1);
    if (!(maxx >= Scalar(0) && minx <= wmax && maxy >= Scalar(0) && miny <= hmax)) return;
    const auto u0 = static_cast<std::size_t>(std::ceil(std::max(minx, Scalar(0))));
    const auto u1 = static_cast<std::size_t>(std::floor(std::min(maxx, wmax)));
    const auto v0 = static_cast<std::size_t>(std::ceil(std::max(miny, Scalar(0))));
    const auto v1 = static_cast<std::size_t>(std::floor(std::min(maxy, hmax)));
    if (u0 > u1 || v0 > v1) return;

    const auto id = static_cast<std::int32_t>(t);
    const std::size_t W = K_.width;
    const bool count = opt_.count_fragments;
    for (std::size_t v = v0; v <= v1; ++v) {
      const Scalar y = static_cast<Scalar>(v);
      // The span of the row: F_k(x) = sg·(row − dy·(x − px)) is linear in x; bound x by each
      // edge's root, widened by one pixel (every pixel of the span still gets the exact test).
      Scalar xl = static_cast<Scalar>(u0), xr = static_cast<Scalar>(u1);
      for (int k = 0; k < n; ++k) {
        row[k] = dx[k] * (y - py[k]);
        const Scalar slope = -sg[k] * dy[k];
        if (slope == Scalar(0)) continue;
        const Scalar root = px[k] + row[k] / dy[k];
        if (slope > Scalar(0)) {
          xl = std::max(xl, root - Scalar(1));
        } else {
          xr = std::min(xr, root + Scalar(1));
        }
      }
      if (!(xl <= xr)) continue;
      const auto ul = static_cast<std::size_t>(std::ceil(xl));
      const auto ur = static_cast<std::size_t>(std::floor(xr));
      const Scalar wrow = wb * ys_[v] + wc;
      for (std::size_t u = ul; u <= ur; ++u) {
        const Scalar x = static_cast<Scalar>(u);
        bool inside = true;
        for (int k = 0; k < n; ++k) {
          const Scalar f = sg[k] * (row[k] - dy[k] * (x - px[k]));
          if (f < Scalar(0) || (f == Scalar(0) && !tie[k])) {
            inside = false;
            break;
          }
        }
        if (!inside) continue;
        const Scalar w = wa * xs_[u] + wrow;
        if (!(w > Scalar(0) && w >= inv_far && w <= inv_near)) continue;
        const std::size_t i = v * W + u;
        if (count && out.fragments[i] < std::numeric_limits<std::uint16_t>::max()) {
          ++out.fragments[i];
        }
        if (out.triangle[i] < 0 || w > inv_depth_[i]) {
          inv_depth_[i] = w;
          out.triangle[i] = id;
        }
      }
    }
  }

  TriangleMesh<Scalar> mesh_;
  PinholeIntrinsics<Scalar> K_;
  RenderOptions<Scalar> opt_;
  std::vector<Point> vertex_normals_;
  // Scratch, reused across frames.
  std::vector<Point> camera_v_;
  std::vector<Point> camera_n_;
  std::vector<Pixel> pixel_v_;
  std::vector<Scalar> inv_depth_;
  std::vector<Scalar> xs_, ys_;
};

/// Renders one frame of `mesh` (a convenience over VirtualCamera; allocates its scratch).
/// @throws scrubplan::Error as VirtualCamera's constructor and VirtualCamera::render.
template <typename Scalar, int Mode>
DepthRender<Scalar> render_depth(const TriangleMesh<Scalar>& mesh,
                                 const PinholeIntrinsics<Scalar>& K,
                                 const Eigen::Transform<Scalar, 3, Mode>& mesh_T_camera,
                                 const RenderOptions<Scalar>& options = {}) {
  VirtualCamera<Scalar> camera(mesh, K, options);
  return camera.render(mesh_T_camera);
}

/// The camera pose looking from `eye` at `target`: the optical +z axis along target − eye,
/// +y (image down) along the part of `down` orthogonal to it, +x = y × z (right-handed).
/// All three in the mesh frame (m). Returns mesh_T_camera.
/// @throws scrubplan::Error if eye == target, `down` is parallel to the view direction, or an
/// input is not finite.
template <typename Scalar = double>
Eigen::Transform<Scalar, 3, Eigen::Isometry> look_at(const Eigen::Matrix<Scalar, 3, 1>& eye,
                                                     const Eigen::Matrix<Scalar, 3, 1>& target,
                                                     const Eigen::Matrix<Scalar, 3, 1>& down) {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  detail::require(eye.allFinite() && target.allFinite() && down.allFinite(),
                  "look_at: eye, target and down must be finite");
  const Point forward = target - eye;
  detail::require(forward.norm() > Scalar(0), "look_at: eye and target coincide");
  const Point z = forward.normalized();
  const Point y_raw = down - down.dot(z) * z;
  detail::require(y_raw.norm() > Scalar(1e-3) * down.norm() && down.norm() > Scalar(0),
                  "look_at: `down` is (nearly) parallel to the view direction");
  const Point y = y_raw.normalized();
  const Point x = y.cross(z);
  Eigen::Transform<Scalar, 3, Eigen::Isometry> mesh_T_camera =
      Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity();
  mesh_T_camera.linear().col(0) = x;
  mesh_T_camera.linear().col(1) = y;
  mesh_T_camera.linear().col(2) = z;
  mesh_T_camera.translation() = eye;
  return mesh_T_camera;
}

}  // namespace scrubplan
