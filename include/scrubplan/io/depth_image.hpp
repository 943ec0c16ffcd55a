// scrubplan/io/depth_image.hpp — raw 16-bit depth images as PNG or TIFF (compiled: scrubplan::io).
//
// A depth image is read exactly as the camera stored it: one unsigned 16-bit sample per pixel,
// row-major, 0 = no measurement (scrubplan::DepthImage). The unit of a raw value is not in the
// image; it comes from the intrinsics (depth_scale, m per unit: 0.001 for a Kinect's millimetres,
// see scrubplan/io/intrinsics.hpp).
//
//   PNG:  16-bit greyscale (colour type 0, bit depth 16), any interlacing, via libpng.
//   TIFF: BitsPerSample 16, SamplesPerPixel 1, SampleFormat unsigned (or absent), photometric
//         MinIsBlack (or absent), strips or tiles, any compression libtiff decodes (none,
//         PackBits, LZW, Deflate, …, with or without a predictor); only the first directory.
//
// Readers pick the format by the first bytes (the PNG signature or a TIFF byte-order mark), never
// by the file name. Library messages (libpng errors and warnings, libtiff errors and warnings)
// are captured into the one-line error of the Result, never printed.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "scrubplan/io/intrinsics.hpp"
#include "scrubplan/io/result.hpp"
#include "scrubplan/surface/camera.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace scrubplan::io {

/// Largest image the readers accept (pixels: 2^24 = 16.8 M, e.g. 4096 x 4096; a 640 x 480 frame
/// is 0.3 M); larger headers are reported as absurd before any pixel memory is allocated.
inline constexpr std::size_t kMaxDepthPixels = std::size_t{1} << 24;

/// Compression of a written depth TIFF.
enum class TiffCompression { none, packbits, deflate };

/// Decodes a 16-bit greyscale PNG held in memory (the fuzzer entry point). `source` names it in
/// errors. Rejects other colour types and bit depths, sizes of 0 or above kMaxDepthPixels or
/// above what the file's bytes can hold (deflate expands at most 1032:1), bad CRCs, truncated
/// data, garbage after the compressed stream, extra image data and bytes after IEND, naming the
/// problem.
Result<DepthImage> parse_depth_png(std::string_view bytes, std::string_view source);

/// Decodes a 16-bit single-sample unsigned TIFF held in memory (the fuzzer entry point). Rejects
/// float or signed samples, 8-bit or 32-bit samples, several samples per pixel, palette or colour
/// images, sizes of 0 or above kMaxDepthPixels or above what the file's bytes can hold
/// (uncompressed 1:1, PackBits 64:1, Deflate 1032:1) and undecodable strips or tiles, naming the
/// problem and quoting libtiff's own message.
Result<DepthImage> parse_depth_tiff(std::string_view bytes, std::string_view source);

/// Decodes a PNG or TIFF held in memory, chosen by the signature in the first bytes.
Result<DepthImage> parse_depth_image(std::string_view bytes, std::string_view source);

/// Reads a depth PNG or TIFF file (format chosen by content); errors name the path.
Result<DepthImage> read_depth_image(const std::string& path);

/// Encodes `image` as a 16-bit greyscale PNG (the bytes of the file).
/// @throws scrubplan::Error if the image is empty or data.size() != width · height.
Result<std::string> encode_depth_png(const DepthImage& image);

/// Encodes `image` as a 16-bit unsigned MinIsBlack TIFF in strips (Deflate uses the horizontal
/// predictor). @throws scrubplan::Error if the image is empty or data.size() != width · height.
Result<std::string> encode_depth_tiff(const DepthImage& image,
                                      TiffCompression compression = TiffCompression::deflate);

/// Writes `image` as a 16-bit greyscale PNG file. @throws scrubplan::Error as encode_depth_png.
Status write_depth_png(const std::string& path, const DepthImage& image);

/// Writes `image` as a 16-bit TIFF file. @throws scrubplan::Error as encode_depth_tiff.
Status write_depth_tiff(const std::string& path, const DepthImage& image,
                        TiffCompression compression = TiffCompression::deflate);

/// Deprojects a depth image with its intrinsics into an organized cloud (camera optical frame,
/// m; NaN where the raw value is 0), by scrubplan::deproject. Intrinsics without a size take the
/// image's; intrinsics with a size must match it. `source` names the pair in errors.
Result<PointCloud<double>> depth_cloud(const DepthImage& image, const CameraIntrinsics& intrinsics,
                                       std::string_view source);

/// Reads a depth image (PNG or TIFF) and its intrinsics (JSON or Kinect XML, see
/// read_intrinsics) and deprojects them into an organized cloud (camera optical frame, m).
Result<PointCloud<double>> read_depth_cloud(const std::string& depth_path,
                                            const std::string& intrinsics_path);

}  // namespace scrubplan::io
