// scrubplan/io/ply.hpp — PLY (Stanford polygon) point clouds (compiled: scrubplan::io).
//
// Reads `format ascii 1.0`, `binary_little_endian 1.0` and `binary_big_endian 1.0`:
//
//  * `element vertex N` with `property float|double x`, `y`, `z` (float32/float64 spellings
//    too) becomes an unorganized PointCloud<double> (width N, height 1) in file order; `nx ny nz`,
//    when all three are present (float or double), fill PointCloud::normals;
//  * every other vertex property (colours, alpha, intensity, …, list properties too) and every
//    other element (faces with `property list uchar int vertex_indices`, edges, …) is parsed and
//    skipped by its type, before or after the vertices;
//  * `comment` and `obj_info` lines are kept in PlyHeader::comments; LF or CRLF header lines.
//
// Hostile input never crashes nor reads out of bounds: every failure is one line naming the
// source and the problem (no `ply` magic, unknown format/type/keyword, missing x/y/z, a vertex
// count above kMaxPcdPoints, truncated data, negative list counts, a non-number or a missing
// value in ascii data). The memory allocated (the cloud) is bounded by a small multiple of the
// input size (at most 2× for binary, 4× for ascii).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "scrubplan/io/pcd.hpp"  // kMaxPcdPoints
#include "scrubplan/io/result.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace scrubplan::io {

/// The `format` of a PLY file.
enum class PlyEncoding { ascii, binary_little_endian, binary_big_endian };

/// "ascii", "binary_little_endian" or "binary_big_endian".
const char* to_string(PlyEncoding encoding);

/// The scalar types of PLY properties.
enum class PlyType { int8, uint8, int16, uint16, int32, uint32, float32, float64 };

/// One property of an element: a scalar, or a list (a count, then that many items).
struct PlyProperty {
  std::string name;
  PlyType type = PlyType::float32;  ///< the scalar type, or the item type of a list
  bool is_list = false;
  PlyType count_type = PlyType::uint8;  ///< lists only: the type of the item count
};

/// One element (vertex, face, …) and its properties, in file order.
struct PlyElement {
  std::string name;
  std::size_t count = 0;
  std::vector<PlyProperty> properties;
};

/// What the header of a PLY file says.
struct PlyHeader {
  PlyEncoding encoding = PlyEncoding::ascii;
  std::vector<PlyElement> elements;
  /// The text of the `comment` and `obj_info` lines (after the keyword), in order.
  std::vector<std::string> comments;
  std::size_t data_offset = 0;  ///< byte offset of the data (just after the end_header line)
};

/// Options of the PLY writers.
struct PlyWriteOptions {
  /// Store x y z (and nx ny nz) as `double` instead of `float` (the default, what MeshLab and
  /// CloudCompare expect; doubles are rounded to the nearest float).
  bool double_precision = false;
  /// Leave out points with a NaN or infinite coordinate (otherwise they are written, as NaN,
  /// and come back in place).
  bool drop_invalid = false;
  /// Extra `comment` lines (each must be one line).
  std::vector<std::string> comments;
};

/// Parses the header of a PLY file held in memory, up to `end_header`; `source` names the buffer
/// in errors. Checks everything the header alone can tell (types, counts, a vertex element with
/// x y z of type float or double).
Result<PlyHeader> parse_ply_header(std::string_view bytes, std::string_view source);

/// Parses a whole PLY file held in memory (the fuzzer entry point) into an unorganized cloud,
/// vertices in file order. When `header` is not null and parsing succeeds, it receives the
/// header. Allocates the cloud only.
Result<PointCloud<double>> parse_ply(std::string_view bytes, std::string_view source,
                                     PlyHeader* header = nullptr);

/// Reads a PLY file; errors name the path. `header` as in parse_ply.
Result<PointCloud<double>> read_ply(const std::string& path, PlyHeader* header = nullptr);

/// The bytes of a PLY file holding the points of `cloud` (row-major order; the organization is
/// not stored) as `element vertex` with `x y z` and, when the cloud has normals, `nx ny nz`.
/// ascii numbers are written in the shortest form that reads back to the same float/double
/// (NaN as `nan`), so every encoding round-trips bit for bit at the stored precision.
/// @throws scrubplan::Error if the cloud is inconsistent (PointCloud::check), holds more than
///         kMaxPcdPoints points, or a comment holds a line break.
std::string format_ply(const PointCloud<double>& cloud,
                       PlyEncoding encoding = PlyEncoding::binary_little_endian,
                       const PlyWriteOptions& options = {});

/// Writes `cloud` to `path` as format_ply does, atomically (a temporary file renamed into place,
/// see write_text_file). @throws scrubplan::Error as format_ply.
Status write_ply(const std::string& path, const PointCloud<double>& cloud,
                 PlyEncoding encoding = PlyEncoding::binary_little_endian,
                 const PlyWriteOptions& options = {});

}  // namespace scrubplan::io
