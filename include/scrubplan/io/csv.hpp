// scrubplan/io/csv.hpp — point lists and arc-length samples as CSV (compiled: scrubplan::io).
//
// points.csv:  header `x,y,z`, then one point per row, metres.
// samples.csv: header `s,u,x,y,z,tx,ty,tz`: arc length from the start (m), curve parameter,
//              point (m), unit tangent. Numbers are written in the shortest form that reads
//              back to the same double.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <string_view>

#include "scrubplan/curve/arc_length.hpp"
#include "scrubplan/io/result.hpp"

namespace scrubplan::io {

/// Largest file the readers accept (bytes); anything larger is reported as absurd.
inline constexpr std::size_t kMaxTextFileBytes = std::size_t{1} << 30;

/// Parses a points CSV held in memory (the fuzzer entry point). `source` names it in errors.
/// Accepts LF or CRLF line ends, surrounding blanks, blank lines and a UTF-8 BOM; rejects a
/// missing or different header, a row without exactly three numbers, and NaN or infinite
/// values, naming the line.
Result<Eigen::Matrix3Xd> parse_points_csv(std::string_view text, std::string_view source);

/// Reads a points CSV file; errors name the path.
Result<Eigen::Matrix3Xd> read_points_csv(const std::string& path);

/// Writes a points CSV (header `x,y,z`).
Status write_points_csv(const std::string& path, const Eigen::Matrix3Xd& points);

/// The samples CSV text (header `s,u,x,y,z,tx,ty,tz`).
std::string format_samples_csv(const ArcLengthSampling<double, 3>& sampling);

/// Writes the samples CSV to `path`.
Status write_samples_csv(const std::string& path, const ArcLengthSampling<double, 3>& sampling);

/// Reads a whole file into memory, refusing a directory and files over kMaxTextFileBytes.
Result<std::string> read_text_file(const std::string& path);

/// Writes `text` to what `path` names, never destroying it (every writer of scrubplan::io and
/// the apps' --out/--json/--ply/... go through this):
///  * `-`: standard output, written directly;
///  * a symbolic link is followed (a relative one against the link's folder) and its target is
///    written as below; a dangling link creates its target;
///  * a character or block device, a FIFO or a socket is opened and written as it is (no
///    temporary, no rename; a FIFO waits for its reader);
///  * a regular file or a new path: written to a uniquely named temporary in the same folder
///    (mkstemp), flushed to the disk (fsync), given the old file's permission bits (a new file:
///    0666 less the umask), then renamed over the path — so two writers of one path never
///    collide and a reader sees the old file or the new one, never half of one.
/// Any failure (cannot create, no space, a short write, close or rename failing, a directory)
/// returns a Status naming the path and the reason and saying that nothing was written (the old
/// file is kept); no temporary is left behind.
Status write_text_file(const std::string& path, std::string_view text);

}  // namespace scrubplan::io
