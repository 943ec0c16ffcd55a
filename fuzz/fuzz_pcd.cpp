// libFuzzer target: scrubplan::io::parse_pcd (ascii, binary, binary_compressed). Invariants: the
// cloud is consistent; written back as binary PCD with doubles and parsed again it gives the same
// points, normals and organization bit for bit.
#include "fuzz_check.hpp"
#include "scrubplan/io/pcd.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace scrubplan;
  const auto r = io::parse_pcd(fuzz::bytes(data, size), "fuzz.pcd");
  if (!r.ok()) return 0;
  const PointCloud<double>& cloud = r.value();
  fuzz::check(cloud.width * cloud.height == cloud.size(), "width * height == points");
  fuzz::check(!cloud.has_normals() || cloud.normals.size() == cloud.size(), "one normal a point");
  io::PcdWriteOptions opt;
  opt.double_precision = true;
  const auto again = io::parse_pcd(io::format_pcd(cloud, io::PcdEncoding::binary, opt), "again");
  fuzz::check(again.ok(), "the re-formatted cloud parses");
  const PointCloud<double>& c2 = again.value();
  fuzz::check(c2.width == cloud.width && c2.height == cloud.height, "same organization");
  fuzz::check(fuzz::same_bits(c2.points, cloud.points), "same points");
  fuzz::check(fuzz::same_bits(c2.normals, cloud.normals), "same normals");
  return 0;
}
