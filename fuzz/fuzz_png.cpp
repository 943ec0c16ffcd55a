// libFuzzer target: scrubplan::io::parse_depth_png. Invariants: a parsed image has width · height
// samples within kMaxDepthPixels; encoded again as PNG and parsed it gives the same samples.
#include "fuzz_check.hpp"
#include "scrubplan/io/depth_image.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = io::parse_depth_png(fuzz::bytes(data, size), "fuzz.png");
  if (!r.ok()) return 0;
  const DepthImage& im = r.value();
  fuzz::check(im.width > 0 && im.height > 0, "positive size");
  fuzz::check(im.width * im.height <= io::kMaxDepthPixels, "size within the bound");
  fuzz::check(im.data.size() == im.width * im.height, "width * height samples");
  const auto encoded = io::encode_depth_png(im);
  fuzz::check(encoded.ok(), "a parsed image encodes");
  const auto again = io::parse_depth_png(encoded.value(), "again");
  fuzz::check(again.ok(), "the re-encoded image parses");
  fuzz::check(again.value().width == im.width && again.value().height == im.height, "same size");
  fuzz::check(again.value().data == im.data, "same samples");
  return 0;
}
