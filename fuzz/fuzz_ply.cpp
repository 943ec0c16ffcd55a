// libFuzzer target: scrubplan::io::parse_ply (ascii and both binary byte orders). Invariants: the
// cloud is consistent and as many points as the header's vertex count; written back as binary
// PLY with doubles and parsed again it gives the same points and normals bit for bit.
#include "fuzz_check.hpp"
#include "scrubplan/io/ply.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  io::PlyHeader header;
  const auto r = io::parse_ply(fuzz::bytes(data, size), "fuzz.ply", &header);
  if (!r.ok()) return 0;
  const PointCloud<double>& cloud = r.value();
  fuzz::check(cloud.height == 1 && cloud.width == cloud.size(), "unorganized cloud");
  fuzz::check(!cloud.has_normals() || cloud.normals.size() == cloud.size(), "one normal a point");
  for (const auto& e : header.elements) {
    if (e.name == "vertex") fuzz::check(e.count == cloud.size(), "one point a vertex");
  }
  io::PlyWriteOptions opt;
  opt.double_precision = true;
  const auto again =
      io::parse_ply(io::format_ply(cloud, io::PlyEncoding::binary_little_endian, opt), "again");
  fuzz::check(again.ok(), "the re-formatted cloud parses");
  fuzz::check(fuzz::same_bits(again.value().points, cloud.points), "same points");
  fuzz::check(fuzz::same_bits(again.value().normals, cloud.normals), "same normals");
  return 0;
}
