// scrubplan/scene/subdivision.hpp — Loop subdivision of triangle meshes (a smooth skin for the
// virtual camera instead of the faceted MakeHuman base mesh).
//
// Loop, "Smooth subdivision surfaces based on triangles" (MSc thesis, Utah, 1987), with Warren's
// simplified weights and the boundary/crease rules of Hoppe et al., "Piecewise smooth surface
// reconstruction" (SIGGRAPH 1994):
//
//  * odd (edge) vertices: an edge with exactly two triangles (a, b its ends, c, d the opposite
//    corners) gets 3/8 (a + b) + 1/8 (c + d); any other edge — a boundary edge (one triangle) or a
//    non-manifold edge (three or more) — is a crease and gets the midpoint (a + b)/2;
//  * even (old) vertices, by the number of crease edges at the vertex:
//      0 or 1 (smooth; 1 is Hoppe's "dart"): (1 − nβ) v + β Σ neighbours over its n distinct edge
//        neighbours, β = 3/16 for n = 3, 3/(8n) otherwise;
//      2 (on a boundary or crease curve): 3/4 v + 1/8 (its two crease neighbours);
//      3 or more (a corner, e.g. where a non-manifold edge meets a boundary): v stays.
//    A boundary is thus refined as a uniform cubic B-spline of the boundary polygon: a straight
//    run of boundary stays on its line, but a corner of the boundary polygon is rounded (there
//    is no corner tagging by angle).
//
// Layout of the result (per level): vertex i of the input is vertex i of the output (moved by
// the even rule; a vertex no triangle uses is kept where it is), followed by one vertex per
// distinct edge, numbered in order of (smaller end index, larger end index). So the output has
// V + E vertices and 4F triangles: triangle t = (v0, v1, v2) with edge vertices m01, m12, m20
// becomes triangles 4t … 4t+3 = (v0, m01, m20), (v1, m12, m01), (v2, m20, m12), (m01, m12, m20),
// wound as the parent (outward normals stay outward); triangle 4t + j descends from t.
//
// Cost: O(V + F) per level plus a sort of each vertex's (few) edges; no hashing.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/scene/mesh.hpp"

namespace scrubplan {

namespace detail {

/// The distinct edges of a triangle mesh (an edge = an unordered pair of vertex indices).
struct LoopEdges {
  struct Edge {
    std::uint32_t lo = 0;         ///< smaller end index
    std::uint32_t hi = 0;         ///< larger end index
    std::uint32_t triangles = 0;  ///< number of triangles using the edge
    std::uint32_t opposite[2]{};  ///< opposite corners of the first two of them
  };
  std::vector<Edge> edges;                 ///< sorted by (lo, hi)
  std::vector<std::uint32_t> of_halfedge;  ///< edge of (tri[k], tri[(k+1)%3]) at 3t + k
};

template <typename Scalar>
LoopEdges loop_edges(const TriangleMesh<Scalar>& mesh) {
  mesh.check();
  const std::size_t V = mesh.vertices.size();
  const std::size_t F = mesh.triangles.size();
  require(F <= std::numeric_limits<std::uint32_t>::max() / 3, "loop_subdivide: ", F,
          " triangles are too many for 32-bit half-edge indices");
  for (std::size_t t = 0; t < F; ++t) {
    const auto& tri = mesh.triangles[t];
    require(tri[0] != tri[1] && tri[1] != tri[2] && tri[2] != tri[0], "loop_subdivide: triangle ",
            t, " repeats a vertex (", tri[0], ", ", tri[1], ", ", tri[2], ")");
  }
  // Bucket the half-edges by their smaller end (counting sort), then sort each small bucket by
  // the larger end: equal neighbours in a bucket are one edge.
  std::vector<std::uint32_t> start(V + 1, 0);
  for (const auto& tri : mesh.triangles) {
    for (int k = 0; k < 3; ++k) ++start[std::min(tri[k], tri[(k + 1) % 3]) + 1];
  }
  for (std::size_t v = 0; v < V; ++v) start[v + 1] += start[v];
  std::vector<std::uint32_t> bucket(3 * F);
  {
    std::vector<std::uint32_t> cursor(start.begin(), start.end() - 1);
    for (std::size_t t = 0; t < F; ++t) {
      const auto& tri = mesh.triangles[t];
      for (int k = 0; k < 3; ++k) {
        bucket[cursor[std::min(tri[k], tri[(k + 1) % 3])]++] =
            static_cast<std::uint32_t>(3 * t) + static_cast<std::uint32_t>(k);
      }
    }
  }
  const auto end_of = [&mesh](std::uint32_t h, bool larger) {
    const auto& tri = mesh.triangles[h / 3];
    const std::uint32_t a = tri[h % 3];
    const std::uint32_t b = tri[(h % 3 + 1) % 3];
    return larger ? std::max(a, b) : std::min(a, b);
  };
  LoopEdges out;
  out.of_halfedge.resize(3 * F);
  out.edges.reserve(3 * F / 2 + 1);
  for (std::size_t v = 0; v < V; ++v) {
    const auto first = bucket.begin() + start[v];
    const auto last = bucket.begin() + start[v + 1];
    std::sort(first, last, [&end_of](std::uint32_t x, std::uint32_t y) {
      const std::uint32_t hx = end_of(x, true);
      const std::uint32_t hy = end_of(y, true);
      return hx != hy ? hx < hy : x < y;
    });
    for (auto it = first; it != last; ++it) {
      const std::uint32_t h = *it;
      const std::uint32_t hi = end_of(h, true);
      if (out.edges.empty() || it == first || out.edges.back().hi != hi) {
        LoopEdges::Edge e;
        e.lo = static_cast<std::uint32_t>(v);
        e.hi = hi;
        out.edges.push_back(e);
      }
      LoopEdges::Edge& e = out.edges.back();
      if (e.triangles < 2) e.opposite[e.triangles] = mesh.triangles[h / 3][(h % 3 + 2) % 3];
      ++e.triangles;
      out.of_halfedge[h] = static_cast<std::uint32_t>(out.edges.size() - 1);
    }
  }
  return out;
}

/// Per-vertex sums over the distinct edge neighbours: all of them, and the crease ones.
template <typename Scalar>
struct LoopStars {
  using Point = typename TriangleMesh<Scalar>::Point;
  std::vector<Point> sum, crease_sum;
  std::vector<std::uint32_t> valence, creases;

  LoopStars(const TriangleMesh<Scalar>& mesh, const LoopEdges& edges)
      : sum(mesh.vertices.size(), Point::Zero()),
        crease_sum(mesh.vertices.size(), Point::Zero()),
        valence(mesh.vertices.size(), 0),
        creases(mesh.vertices.size(), 0) {
    for (const auto& e : edges.edges) {
      const Point& a = mesh.vertices[e.lo];
      const Point& b = mesh.vertices[e.hi];
      sum[e.lo] += b;
      sum[e.hi] += a;
      ++valence[e.lo];
      ++valence[e.hi];
      if (e.triangles != 2) {
        crease_sum[e.lo] += b;
        crease_sum[e.hi] += a;
        ++creases[e.lo];
        ++creases[e.hi];
      }
    }
  }
};

/// Warren's β for valence n ≥ 1.
template <typename Scalar>
Scalar loop_beta(std::uint32_t n) {
  return n == 3 ? Scalar(3) / Scalar(16) : Scalar(3) / (Scalar(8) * static_cast<Scalar>(n));
}

template <typename Scalar>
TriangleMesh<Scalar> loop_subdivide_once(const TriangleMesh<Scalar>& mesh) {
  using Point = typename TriangleMesh<Scalar>::Point;
  const LoopEdges edges = loop_edges(mesh);
  const std::size_t V = mesh.vertices.size();
  const std::size_t E = edges.edges.size();
  require(V + E - 1 <= std::numeric_limits<std::uint32_t>::max(), "loop_subdivide: ", V, " + ", E,
          " vertices do not fit 32-bit indices");
  const LoopStars<Scalar> star(mesh, edges);

  TriangleMesh<Scalar> out;
  out.vertices.resize(V + E);
  for (std::size_t v = 0; v < V; ++v) {
    const Point& p = mesh.vertices[v];
    const std::uint32_t n = star.valence[v];
    if (star.creases[v] == 2) {
      out.vertices[v] = Scalar(0.75) * p + Scalar(0.125) * star.crease_sum[v];
    } else if (star.creases[v] >= 3 || n == 0) {
      out.vertices[v] = p;
    } else {
      const Scalar beta = loop_beta<Scalar>(n);
      out.vertices[v] = (Scalar(1) - static_cast<Scalar>(n) * beta) * p + beta * star.sum[v];
    }
  }
  for (std::size_t i = 0; i < E; ++i) {
    const auto& e = edges.edges[i];
    const Point& a = mesh.vertices[e.lo];
    const Point& b = mesh.vertices[e.hi];
    if (e.triangles == 2) {
      out.vertices[V + i] =
          Scalar(0.375) * (a + b) +
          Scalar(0.125) * (mesh.vertices[e.opposite[0]] + mesh.vertices[e.opposite[1]]);
    } else {
      out.vertices[V + i] = Scalar(0.5) * (a + b);
    }
  }
  out.triangles.resize(4 * mesh.triangles.size());
  const auto base = static_cast<std::uint32_t>(V);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    const std::uint32_t m01 = base + edges.of_halfedge[3 * t];
    const std::uint32_t m12 = base + edges.of_halfedge[3 * t + 1];
    const std::uint32_t m20 = base + edges.of_halfedge[3 * t + 2];
    out.triangles[4 * t] = {tri[0], m01, m20};
    out.triangles[4 * t + 1] = {tri[1], m12, m01};
    out.triangles[4 * t + 2] = {tri[2], m20, m12};
    out.triangles[4 * t + 3] = {m01, m12, m20};
  }
  return out;
}

}  // namespace detail

/// Loop subdivision, `levels` times (0 returns a copy). See the file comment for the rules and
/// the layout of the result: V + E vertices (the input's first, in order) and 4F triangles per
/// level, triangle 4t + j descending from t. @throws scrubplan::Error if levels < 0, a triangle
/// indexes past the vertices or repeats a vertex, or the result overflows 32-bit indices.
template <typename Scalar>
TriangleMesh<Scalar> loop_subdivide(const TriangleMesh<Scalar>& mesh, int levels = 1) {
  detail::require(levels >= 0, "loop_subdivide: levels must be >= 0, got ", levels);
  mesh.check();
  if (levels == 0) return mesh;
  TriangleMesh<Scalar> out = detail::loop_subdivide_once(mesh);
  for (int l = 1; l < levels; ++l) out = detail::loop_subdivide_once(out);
  return out;
}

/// Where each vertex goes in the limit of infinitely many Loop levels (Loop 1987 /
/// Hoppe et al. 1994): a smooth vertex of valence n goes to (1 − nβ′) v + β′ Σ neighbours with
/// β′ = 1/(3/(8β) + n); a vertex with two crease edges to 2/3 v + 1/6 (its crease neighbours)
/// (the cubic B-spline limit); a corner or unused vertex stays. Putting these on the vertices
/// of a subdivided mesh gives points on the limit surface. @throws scrubplan::Error as
/// loop_subdivide.
template <typename Scalar>
std::vector<typename TriangleMesh<Scalar>::Point> loop_limit_positions(
    const TriangleMesh<Scalar>& mesh) {
  using Point = typename TriangleMesh<Scalar>::Point;
  const detail::LoopEdges edges = detail::loop_edges(mesh);
  const detail::LoopStars<Scalar> star(mesh, edges);
  std::vector<Point> out(mesh.vertices.size());
  for (std::size_t v = 0; v < out.size(); ++v) {
    const Point& p = mesh.vertices[v];
    const std::uint32_t n = star.valence[v];
    if (star.creases[v] == 2) {
      out[v] = (Scalar(2) * p + Scalar(0.5) * star.crease_sum[v]) / Scalar(3);
    } else if (star.creases[v] >= 3 || n == 0) {
      out[v] = p;
    } else {
      const Scalar beta = detail::loop_beta<Scalar>(n);
      const Scalar b = Scalar(1) / (Scalar(3) / (Scalar(8) * beta) + static_cast<Scalar>(n));
      out[v] = (Scalar(1) - static_cast<Scalar>(n) * b) * p + b * star.sum[v];
    }
  }
  return out;
}

}  // namespace scrubplan
