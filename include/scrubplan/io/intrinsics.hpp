// scrubplan/io/intrinsics.hpp — depth-camera intrinsics as JSON or Kinect XML (compiled:
// scrubplan::io).
//
// JSON (read and written):
//   {"width":640,"height":480,"fx":525,"fy":525,"cx":320,"cy":240,"depth_scale":0.001}
//   fx, fy, cx, cy in pixels (the PCL/OpenNI convention of scrubplan/surface/camera.hpp: pixel
//   centres at integer coordinates); depth_scale in metres per raw depth unit. width and height are
//   optional (both or neither): without them the size comes from the depth image. Other keys
//   are ignored.
// Kinect XML (read only; PCL's ImageGrabber files): the top-level <depth> element's
//   focal_length_x, focal_length_y, principal_point_x, principal_point_y and
//   z_multiplication_factor (→ depth_scale); no size; every other element (<rgb>, …) is ignored.
#pragma once

#include <string>
#include <string_view>

#include "scrubplan/io/result.hpp"
#include "scrubplan/surface/camera.hpp"

namespace scrubplan::io {

/// What a depth camera's intrinsics file says.
struct CameraIntrinsics {
  /// Focal lengths and principal point (px). K.width and K.height are the image size when
  /// has_size, else 0 (to be taken from the depth image).
  PinholeIntrinsics<double> K;
  /// Metres per raw depth unit (0.001 for millimetres); finite and > 0 in every parsed result.
  double depth_scale = 0.001;
  /// True when the file gave width and height.
  bool has_size = false;
};

/// Parses the JSON form held in memory (fuzzer entry point); `source` names it in errors.
/// A missing key, a value that is not a number, a non-finite value, fx or fy ≤ 0,
/// depth_scale ≤ 0, only one of width/height, or a size that is not a positive integer
/// (at most 2^28 pixels) is an error naming the source and the key.
Result<CameraIntrinsics> parse_intrinsics_json(std::string_view text, std::string_view source);

/// Parses the Kinect XML form held in memory (fuzzer entry point); the same checks as the
/// JSON form, plus: not XML, no top-level <depth> element, an element without a number.
Result<CameraIntrinsics> parse_kinect_xml(std::string_view text, std::string_view source);

/// Parses either form, chosen by content: JSON if the first non-blank character is '{', XML
/// if it is '<'.
Result<CameraIntrinsics> parse_intrinsics(std::string_view text, std::string_view source);

/// Reads an intrinsics file of either form (chosen by content, not by extension).
Result<CameraIntrinsics> read_intrinsics(const std::string& path);

/// The JSON form (round-trip exact doubles; width and height only when has_size).
/// @throws scrubplan::Error if fx, fy or depth_scale are not finite and > 0 or cx, cy not finite.
std::string format_intrinsics_json(const CameraIntrinsics& intrinsics);

/// Writes the JSON form to `path`. @throws scrubplan::Error as format_intrinsics_json.
Status write_intrinsics_json(const std::string& path, const CameraIntrinsics& intrinsics);

}  // namespace scrubplan::io
