// scrubplan/io/pcd.hpp — PCL's PCD v0.7 point-cloud files (compiled: scrubplan::io).
//
// Reads `DATA ascii`, `binary` and `binary_compressed` (LZF, field-major payload) into a
// PointCloud<double>, and writes all three. The semantics are those of
// https://pointclouds.org/documentation/tutorials/pcd_file_format.html:
//
//  * header lines VERSION, FIELDS (or the older COLUMNS), SIZE, TYPE, COUNT, WIDTH, HEIGHT,
//    VIEWPOINT, POINTS, DATA (the last header line), blank lines and `#` comments; LF or CRLF;
//  * fields `x y z` are required (TYPE F, SIZE 4 or 8, COUNT 1); `normal_x normal_y normal_z`,
//    when all three are present (F4/F8, COUNT 1), fill PointCloud::normals; every other field
//    (rgb, rgba, curvature, label, padding `_`, COUNT > 1 fields, I/U types of 1/2/4/8 bytes) is
//    skipped by its size;
//  * an organized file (HEIGHT > 1) gives an organized cloud (same width × height, row-major),
//    an unorganized one a cloud of height 1; NaN points stay NaN, in place.
//
// Hostile input never crashes nor reads out of bounds: every failure is one line naming the
// source and the problem (truncated data, POINTS ≠ WIDTH·HEIGHT, more than kMaxPcdPoints points,
// SIZE/TYPE/COUNT lengths ≠ FIELDS, unknown TYPE or DATA, missing x/y/z, compressed sizes that do
// not fit the file or the header, ascii rows with a wrong column count or a non-number). The
// memory allocated is bounded by the input size: at most 4× for ascii, 2× for binary, and
// 3 × 88× the LZF bytes for binary_compressed (88 is LZF's largest expansion ratio, checked
// before decoding).
//
// binary_compressed is decoded only as far as the fields returned need (x y z, normals): the
// payload is field-major, so the trailing blocks of skipped fields (e.g. rgba after x y z) are
// never decompressed, and damage confined to them goes unnoticed.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "scrubplan/io/result.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace scrubplan::io {

/// Largest point count (WIDTH × HEIGHT, a PLY vertex count) the PCD and PLY readers accept:
/// 2^24 = 16.8 M (a 640 × 480 frame is 0.3 M; the cloud then takes at most 800 MB with
/// normals). The declared count is also checked against the bytes the file holds before any
/// point is allocated.
inline constexpr std::size_t kMaxPcdPoints = std::size_t{1} << 24;
/// Largest declared uncompressed size of binary_compressed PCD data (bytes, 1 GiB, as
/// kMaxTextFileBytes); it must also equal POINTS × the point record and be reachable from the
/// compressed bytes (LZF expands at most 88:1).
inline constexpr std::size_t kMaxPcdLzfBytes = std::size_t{1} << 30;

/// The `DATA` encoding of a PCD file.
enum class PcdEncoding {
  ascii,             ///< one point per line, blank-separated numbers
  binary,            ///< point-major raw little-endian records, SIZE·COUNT bytes per field
  binary_compressed  ///< uint32 compressed size, uint32 uncompressed size, LZF field-major data
};

/// "ascii", "binary" or "binary_compressed".
const char* to_string(PcdEncoding encoding);

/// One field (column) of a PCD file.
struct PcdField {
  std::string name;        ///< e.g. "x", "rgba", "_" (padding)
  std::size_t size = 4;    ///< bytes per element: 1, 2, 4 or 8
  char type = 'F';         ///< 'F' float, 'I' signed, 'U' unsigned integer
  std::size_t count = 1;   ///< elements per point (e.g. 33 for an FPFH histogram)
  std::size_t offset = 0;  ///< byte offset of the field inside one binary point record
};

/// The acquisition viewpoint (`VIEWPOINT tx ty tz qw qx qy qz`): the pose of the sensor in the
/// frame of the cloud, `cloud_T_sensor`. Kept as stored (the quaternion is not normalized).
struct PcdViewpoint {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();                 ///< tx ty tz, metres
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< qw qx qy qz
};

/// What the header of a PCD file says.
struct PcdHeader {
  std::string version;           ///< the VERSION value ("0.7", ".7"), empty when absent
  std::vector<PcdField> fields;  ///< in file order
  std::size_t width = 0;         ///< columns; the point count of an unorganized file
  std::size_t height = 1;        ///< rows; 1 when unorganized
  std::size_t points = 0;        ///< POINTS (= width · height)
  PcdViewpoint viewpoint;        ///< identity when VIEWPOINT is absent
  PcdEncoding encoding = PcdEncoding::ascii;
  std::size_t point_step = 0;   ///< bytes of one binary point record (Σ size · count)
  std::size_t data_offset = 0;  ///< byte offset of the data section (just after the DATA line)
};

/// Options of the PCD writers.
struct PcdWriteOptions {
  /// Store x y z (and normals) as F8 instead of F4. F4 (the default) is what PCL's point types
  /// (pcl::PointXYZ, pcl::PointNormal) hold; doubles are rounded to the nearest float.
  bool double_precision = false;
  /// Written as the VIEWPOINT line.
  PcdViewpoint viewpoint;
};

/// Parses the header of a PCD file held in memory; stops after the DATA line. `source` names
/// the buffer in errors. Checks everything the header alone can tell (lengths, types, sizes,
/// x y z present, POINTS = WIDTH·HEIGHT ≤ kMaxPcdPoints).
Result<PcdHeader> parse_pcd_header(std::string_view bytes, std::string_view source);

/// Parses a whole PCD file held in memory (the fuzzer entry point). `source` names it in
/// errors. When `header` is not null and parsing succeeds, it receives the header (e.g. the
/// VIEWPOINT). Allocates the cloud and, for binary_compressed, one buffer of the uncompressed
/// size.
Result<PointCloud<double>> parse_pcd(std::string_view bytes, std::string_view source,
                                     PcdHeader* header = nullptr);

/// Reads a PCD file; errors name the path. `header` as in parse_pcd.
Result<PointCloud<double>> read_pcd(const std::string& path, PcdHeader* header = nullptr);

/// The bytes of a PCD v0.7 file holding `cloud`: FIELDS x y z, plus normal_x normal_y normal_z
/// when the cloud has normals; WIDTH/HEIGHT from the cloud (organized clouds stay organized).
/// ascii numbers are written in the shortest form that reads back to the same float/double
/// (NaN as `nan`), so every encoding round-trips bit for bit (at the stored precision).
/// @throws scrubplan::Error if the cloud is inconsistent (PointCloud::check) or larger than
///         kMaxPcdPoints.
std::string format_pcd(const PointCloud<double>& cloud, PcdEncoding encoding,
                       const PcdWriteOptions& options = {});

/// Writes `cloud` to `path` as format_pcd does, atomically (a temporary file renamed into
/// place, see write_text_file). @throws scrubplan::Error as format_pcd.
Status write_pcd(const std::string& path, const PointCloud<double>& cloud,
                 PcdEncoding encoding = PcdEncoding::binary, const PcdWriteOptions& options = {});

}  // namespace scrubplan::io
