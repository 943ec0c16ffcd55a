// libFuzzer target: scrubplan::io::parse_intrinsics (JSON and Kinect XML, chosen by the first
// character; both parsers are also called directly). Invariants: fx, fy, depth_scale finite and
// > 0, cx, cy finite; the JSON form of the result parses back to the same values bit for bit.
#include "fuzz_check.hpp"
#include "scrubplan/io/intrinsics.hpp"

namespace {
void check_intrinsics(const scrubplan::io::Result<scrubplan::io::CameraIntrinsics>& r) {
  using namespace scrubplan;
  if (!r.ok()) return;
  const io::CameraIntrinsics& c = r.value();
  fuzz::check(std::isfinite(c.K.fx) && c.K.fx > 0 && std::isfinite(c.K.fy) && c.K.fy > 0,
              "positive finite focal lengths");
  fuzz::check(std::isfinite(c.K.cx) && std::isfinite(c.K.cy), "finite principal point");
  fuzz::check(std::isfinite(c.depth_scale) && c.depth_scale > 0, "positive depth scale");
  fuzz::check(c.has_size == (c.K.width > 0 && c.K.height > 0), "size given or not");
  const auto again = io::parse_intrinsics_json(io::format_intrinsics_json(c), "again");
  fuzz::check(again.ok(), "the JSON form parses");
  const io::CameraIntrinsics& d = again.value();
  fuzz::check(fuzz::same_bits(d.K.fx, c.K.fx) && fuzz::same_bits(d.K.fy, c.K.fy) &&
                  fuzz::same_bits(d.K.cx, c.K.cx) && fuzz::same_bits(d.K.cy, c.K.cy) &&
                  fuzz::same_bits(d.depth_scale, c.depth_scale) && d.has_size == c.has_size &&
                  d.K.width == c.K.width && d.K.height == c.K.height,
              "JSON round trip");
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const std::string_view text = fuzz::bytes(data, size);
  check_intrinsics(io::parse_intrinsics(text, "fuzz"));
  check_intrinsics(io::parse_intrinsics_json(text, "fuzz.json"));
  check_intrinsics(io::parse_kinect_xml(text, "fuzz.xml"));
  return 0;
}
