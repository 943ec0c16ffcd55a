// scrubplan/io/obj.hpp — Wavefront OBJ meshes as triangle meshes (compiled: scrubplan::io).
//
// Parsing is done by tinyobjloader; this layer validates what it cannot (numbers that are not
// numbers, vertex indices out of range or before the first vertex, faces of fewer than 3 or more
// than 255 corners, non-finite coordinates), triangulates, keeps the wanted groups and scales.
//
// Groups: the name of a face's group is tinyobjloader's shape name: the names of the last `g`
// line joined by one space (or the name of the last `o` line), "" before any. Triangulation:
// a triangle is kept as it is, a quad is split along its shorter diagonal (tinyobjloader's rule),
// a polygon of n ≥ 5 corners becomes a fan from its first corner (right for convex polygons).
// Winding is kept: an OBJ wound counter-clockwise seen from outside gives outward
// TriangleMesh::area_normal. Normals (`vn`), texture coordinates (`vt`), lines, points and
// materials are ignored. Coordinates pass through tinyobjloader's float (about 7 significant
// digits) before the scale is applied in double.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "scrubplan/io/result.hpp"
#include "scrubplan/scene/mesh.hpp"

namespace scrubplan::io {

/// What to take from an OBJ file.
struct ObjOptions {
  /// Factor from file units to metres (0.1 for decimetres); finite and > 0.
  double scale = 1.0;
  /// Groups to keep, by exact name; empty = all faces.
  std::vector<std::string> groups;
};

/// A mesh read from OBJ, with the way back to the file.
struct ObjMesh {
  /// The kept faces, triangulated; only the vertices they use, in file order, scaled to metres.
  TriangleMesh<double> mesh;
  /// For each mesh vertex, the 0-based index of its `v` line in the file (the OBJ index − 1).
  std::vector<std::uint32_t> source_vertex;
  /// For each triangle, the 0-based index of the OBJ face (`f` line) it comes from.
  std::vector<std::uint32_t> source_face;
  /// For each triangle, its group as an index into group_names.
  std::vector<std::uint32_t> triangle_group;
  /// Names of the groups that contributed triangles, in order of first appearance.
  std::vector<std::string> group_names;
  /// tinyobjloader's warnings (empty when none), lines joined by "; ".
  std::string warnings;
};

/// Parses an OBJ held in memory (the fuzzer entry point); `source` names it in errors. An empty
/// file, a file without faces (after group filtering), a requested group the file does not
/// have, a malformed `v` or `f` line (naming the line) or a NUL byte are errors; `mtllib` is not
/// followed. @throws scrubplan::Error if options.scale is not finite and > 0.
Result<ObjMesh> parse_obj(std::string_view text, std::string_view source,
                          const ObjOptions& options = {});

/// Reads an OBJ file; errors name the path. @throws scrubplan::Error as parse_obj.
Result<ObjMesh> read_obj(const std::string& path, const ObjOptions& options = {});

}  // namespace scrubplan::io
