// Tests of scrubplan/io/pcd.hpp: the three real Kinect clouds against the figures of
// data/README.md and the pinhole model, hand-built files (ascii, binary, binary_compressed)
// with known values and odd layouts, bit-exact round trips of every encoding, and hostile input
// (every prefix, mutations, each malformed header) reported as one line, never a crash.
#include "scrubplan/io/pcd.hpp"

#include <lzf.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "scrubplan/io/csv.hpp"

namespace io = scrubplan::io;
using Cloud = scrubplan::PointCloud<double>;
using V3 = Eigen::Vector3d;

namespace {

std::string data_path(const std::string& name) {
  return std::string(SCRUBPLAN_DATA_DIR) + "/pcl_kinect/" + name;
}
std::string tmp_path(const std::string& name) {
  return std::string(SCRUBPLAN_TEST_TMPDIR) + "/" + name;
}

/// Bit-identical doubles, or both NaN.
bool same_value(double a, double b) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return std::memcmp(&a, &b, sizeof a) == 0;
}
bool same_points(const std::vector<V3>& a, const std::vector<V3>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (!same_value(a[i][k], b[i][k])) return false;
    }
  }
  return true;
}
bool same_cloud(const Cloud& a, const Cloud& b) {
  return a.width == b.width && a.height == b.height && same_points(a.points, b.points) &&
         same_points(a.normals, b.normals);
}

template <typename T>
void put(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s.append(b, sizeof(T));
}

/// The checks every error message must pass: it names the source and is one line.
void check_error(const io::Result<Cloud>& r, const std::string& source, const std::string& needle) {
  REQUIRE_FALSE(r);
  CHECK_THAT(r.error(), Catch::StartsWith(source) && Catch::Contains(needle));
  CHECK(r.error().find('\n') == std::string::npos);
}

/// A small organized cloud with NaN pixels and normals (some NaN), values not float-exact.
Cloud small_cloud(bool normals, std::uint64_t seed = 7) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  Cloud c(4, 3);
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (i % 5 == 2) continue;  // NaN pixel
    c.points[i] = V3(u(rng), u(rng), 0.5 + std::abs(u(rng)));
  }
  c.points[1] = V3(0.0, -0.0, 1e-30);  // signed zero and a tiny value survive
  if (normals) {
    c.normals.resize(c.size());
    for (std::size_t i = 0; i < c.size(); ++i) {
      c.normals[i] =
          i % 4 == 3 ? V3::Constant(std::nan("")) : V3(u(rng), u(rng), u(rng)).normalized();
    }
  }
  return c;
}

/// x rounded to float. Through a volatile: g++ 12.2 -O2 drops a double -> float -> double round
/// trip of three neighbouring values (an SLP-vectorizer wrong-code bug; -fno-tree-slp-vectorize
/// keeps it).
double to_f4(double x) {
  volatile float f = static_cast<float>(x);
  return static_cast<double>(f);
}

/// The same cloud rounded to float, as an F4 file stores it.
Cloud rounded(const Cloud& c) {
  Cloud r = c;
  for (auto* v : {&r.points, &r.normals}) {
    for (auto& p : *v) p = V3(to_f4(p.x()), to_f4(p.y()), to_f4(p.z()));
  }
  return r;
}

const io::PcdEncoding kEncodings[] = {io::PcdEncoding::ascii, io::PcdEncoding::binary,
                                      io::PcdEncoding::binary_compressed};

}  // namespace

// ---- the real clouds -------------------------------------------------------------------------

TEST_CASE("five_people.pcd: size, NaN share, viewpoint and the pinhole model", "[io][pcd][data]") {
  io::PcdHeader h;
  const auto r = io::read_pcd(data_path("five_people.pcd"), &h);
  REQUIRE(r);
  const Cloud& c = r.value();
  CHECK(c.width == 640);
  CHECK(c.height == 480);
  CHECK(c.size() == 307200);
  CHECK_FALSE(c.has_normals());
  CHECK(h.encoding == io::PcdEncoding::binary_compressed);
  REQUIRE(h.fields.size() == 4);
  CHECK(h.fields[3].name == "rgba");
  CHECK(h.point_step == 16);
  CHECK(h.viewpoint.origin == V3::Zero());
  CHECK(h.viewpoint.orientation.coeffs() == Eigen::Quaterniond::Identity().coeffs());
  // data/README.md: 22% of the pixels are NaN; /work/shared/PEERS.md: 239,075 points.
  CHECK(c.valid_count() == 239075);
  const double nan_share = 1.0 - static_cast<double>(c.valid_count()) / 307200.0;
  CHECK(nan_share == Approx(0.22).margin(0.005));
  // Invalid pixels are NaN in all three coordinates (PCL's convention), never half-valid.
  std::size_t partial = 0;
  for (const V3& p : c.points) partial += (p.array().isNaN().any() && !p.array().isNaN().all());
  CHECK(partial == 0);
  // The intrinsics recovered in data/README.md (fx = fy = 525, cx = 319.5, cy = 239.5) hold for
  // every valid pixel to float round-off: the grid is in row-major (u, v) order.
  double du = 0.0, dv = 0.0;
  for (std::size_t v = 0; v < c.height; ++v) {
    for (std::size_t u = 0; u < c.width; ++u) {
      const V3& p = c.at(u, v);
      if (!Cloud::is_valid(p)) continue;
      du = std::max(du, std::abs(525.0 * p.x() / p.z() + 319.5 - static_cast<double>(u)));
      dv = std::max(dv, std::abs(525.0 * p.y() / p.z() + 239.5 - static_cast<double>(v)));
    }
  }
  CHECK(du < 1e-3);
  CHECK(dv < 1e-3);
  // The background reaches about 9.8 m (data/README.md).
  double zmax = 0.0;
  for (const V3& p : c.points) {
    if (Cloud::is_valid(p)) zmax = std::max(zmax, p.z());
  }
  CHECK(zmax == Approx(9.8).margin(0.3));
}

TEST_CASE("five_people.pcd row 220 equals the independently extracted scan line",
          "[io][pcd][data]") {
  // data/five_people_row.csv was written by a Python/ctypes-liblzf tool (data/tools) with %.9g
  // from the float32 values of row v = 220, u = 509..596.
  const auto r = io::read_pcd(data_path("five_people.pcd"));
  REQUIRE(r);
  const auto row = io::read_points_csv(std::string(SCRUBPLAN_DATA_DIR) + "/five_people_row.csv");
  REQUIRE(row);
  REQUIRE(row.value().cols() == 88);
  for (Eigen::Index i = 0; i < 88; ++i) {
    const V3& p = r.value().at(509 + static_cast<std::size_t>(i), 220);
    INFO("u = " << 509 + i);
    for (int k = 0; k < 3; ++k) {
      CHECK(static_cast<float>(row.value()(k, i)) == static_cast<float>(p[k]));
    }
  }
  CHECK_FALSE(Cloud::is_valid(r.value().at(597, 220)));  // "the pixel at u = 597 is NaN"
}

TEST_CASE("person.pcd: organized xyz, NaN share, pinhole model", "[io][pcd][data]") {
  io::PcdHeader h;
  const auto r = io::read_pcd(data_path("person.pcd"), &h);
  REQUIRE(r);
  const Cloud& c = r.value();
  CHECK(c.width == 640);
  CHECK(c.height == 480);
  CHECK(h.fields.size() == 3);
  CHECK(h.encoding == io::PcdEncoding::binary_compressed);
  const double nan_share = 1.0 - static_cast<double>(c.valid_count()) / 307200.0;
  CHECK(nan_share == Approx(0.21).margin(0.005));
  double du = 0.0, dv = 0.0, zmin = 1e9;
  for (std::size_t v = 0; v < c.height; ++v) {
    for (std::size_t u = 0; u < c.width; ++u) {
      const V3& p = c.at(u, v);
      if (!Cloud::is_valid(p)) continue;
      du = std::max(du, std::abs(525.0 * p.x() / p.z() + 319.5 - static_cast<double>(u)));
      dv = std::max(dv, std::abs(525.0 * p.y() / p.z() + 239.5 - static_cast<double>(v)));
      zmin = std::min(zmin, p.z());
    }
  }
  CHECK(du < 1e-3);
  CHECK(dv < 1e-3);
  CHECK(zmin == Approx(0.6).margin(0.05));  // "head, shoulder, upper torso at 0.6-1 m"
}

TEST_CASE("frame_20121214T142256.332395.pcd: 271,328 valid points, XML intrinsics",
          "[io][pcd][data]") {
  io::PcdHeader h;
  const auto r = io::read_pcd(data_path("frame_20121214T142256.332395.pcd"), &h);
  REQUIRE(r);
  const Cloud& c = r.value();
  CHECK(c.width == 640);
  CHECK(c.height == 480);
  CHECK(c.valid_count() == 271328);  // data/README.md
  // This file's VIEWPOINT is "0 0 0 0 1 0 0": qw = 0, qx = 1.
  CHECK(h.viewpoint.orientation.w() == 0.0);
  CHECK(h.viewpoint.orientation.x() == 1.0);
  // Deprojected with the XML intrinsics fx = fy = 525, cx = 320, cy = 240 (data/README.md).
  double du = 0.0, dv = 0.0, zmin = 1e9, zmax = 0.0;
  for (std::size_t v = 0; v < c.height; ++v) {
    for (std::size_t u = 0; u < c.width; ++u) {
      const V3& p = c.at(u, v);
      if (!Cloud::is_valid(p)) continue;
      du = std::max(du, std::abs(525.0 * p.x() / p.z() + 320.0 - static_cast<double>(u)));
      dv = std::max(dv, std::abs(525.0 * p.y() / p.z() + 240.0 - static_cast<double>(v)));
      zmin = std::min(zmin, p.z());
      zmax = std::max(zmax, p.z());
    }
  }
  CHECK(du < 1e-3);
  CHECK(dv < 1e-3);
  CHECK(zmin == Approx(0.67).margin(0.01));  // "at 0.67-1.71 m"
  CHECK(zmax == Approx(1.71).margin(0.01));
}

TEST_CASE("Real clouds round-trip bit for bit through every encoding", "[io][pcd][data]") {
  for (const char* name : {"five_people.pcd", "person.pcd"}) {
    const auto r = io::read_pcd(data_path(name));
    REQUIRE(r);
    for (const auto enc : kEncodings) {
      for (const bool f8 : {false, true}) {
        INFO(name << " " << io::to_string(enc) << (f8 ? " F8" : " F4"));
        io::PcdWriteOptions opt;
        opt.double_precision = f8;
        const auto path = tmp_path(std::string("rt_") + io::to_string(enc) + ".pcd");
        REQUIRE(io::write_pcd(path, r.value(), enc, opt));
        io::PcdHeader h;
        const auto back = io::read_pcd(path, &h);
        REQUIRE(back);
        CHECK(h.encoding == enc);
        CHECK(same_cloud(back.value(), r.value()));
        CHECK(back.value().valid_count() == r.value().valid_count());
        std::remove(path.c_str());
      }
    }
  }
}

// ---- round trips -------------------------------------------------------------------------------

TEST_CASE("PCD round trips: normals, NaN, signed zero, viewpoint, F4 and F8", "[io][pcd]") {
  for (const bool normals : {false, true}) {
    const Cloud c = small_cloud(normals);
    for (const auto enc : kEncodings) {
      for (const bool f8 : {false, true}) {
        INFO(io::to_string(enc) << (f8 ? " F8" : " F4") << (normals ? " normals" : ""));
        io::PcdWriteOptions opt;
        opt.double_precision = f8;
        opt.viewpoint.origin = V3(0.1, -2.5, 3.0);
        opt.viewpoint.orientation = Eigen::Quaterniond(0.5, 0.5, -0.5, 0.5);
        const std::string bytes = io::format_pcd(c, enc, opt);
        io::PcdHeader h;
        const auto back = io::parse_pcd(bytes, "mem", &h);
        REQUIRE(back);
        CHECK(same_cloud(back.value(), f8 ? c : rounded(c)));
        CHECK(back.value().has_normals() == normals);
        CHECK(h.viewpoint.origin == opt.viewpoint.origin);
        CHECK(h.viewpoint.orientation.coeffs() == opt.viewpoint.orientation.coeffs());
        CHECK(h.fields.size() == (normals ? 6U : 3U));
        CHECK(h.fields[0].size == (f8 ? 8U : 4U));
      }
    }
  }
}

TEST_CASE("PCD round trips: empty and unorganized clouds, write errors", "[io][pcd]") {
  Cloud empty;
  empty.height = 1;
  Cloud line(std::vector<V3>{V3(1, 2, 3), V3(4, 5, 6)});
  for (const auto enc : kEncodings) {
    for (const Cloud* c : {&empty, &line}) {
      const auto back = io::parse_pcd(io::format_pcd(*c, enc), "mem");
      REQUIRE(back);
      CHECK(same_cloud(back.value(), *c));
      CHECK_FALSE(back.value().organized());
    }
  }
  Cloud bad(3, 2);
  bad.points.pop_back();
  CHECK_THROWS_AS(io::format_pcd(bad, io::PcdEncoding::binary), scrubplan::Error);
  const auto st = io::write_pcd(tmp_path("no/such/dir/x.pcd"), line);
  CHECK_FALSE(st);
  CHECK_THAT(st.error, Catch::Contains("cannot open for writing"));
  // Values beyond the float range become +-inf in F4, without undefined conversion.
  Cloud big(std::vector<V3>{V3(1e300, -1e300, 1.0)});
  const auto back = io::parse_pcd(io::format_pcd(big, io::PcdEncoding::binary), "mem");
  REQUIRE(back);
  CHECK(back.value().points[0].x() == HUGE_VAL);
  CHECK(back.value().points[0].y() == -HUGE_VAL);
}

TEST_CASE("PCD writer: the header PCL expects", "[io][pcd]") {
  const Cloud c = small_cloud(true);
  const std::string s = io::format_pcd(c, io::PcdEncoding::binary);
  CHECK_THAT(s, Catch::StartsWith("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
                                  "FIELDS x y z normal_x normal_y normal_z\n"
                                  "SIZE 4 4 4 4 4 4\nTYPE F F F F F F\nCOUNT 1 1 1 1 1 1\n"
                                  "WIDTH 4\nHEIGHT 3\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 12\n"
                                  "DATA binary\n"));
  CHECK(s.size() == s.find("DATA binary\n") + 12 + 12 * 24);
}

// ---- hand-built files ------------------------------------------------------------------------

TEST_CASE("PCD ascii: comments, CRLF, extra and COUNT>1 fields, F8 x, organized NaN", "[io][pcd]") {
  const std::string text =
      "# .PCD v0.7 - hand-written\r\n"
      "VERSION .7\r\n"
      "\r\n"
      "FIELDS rgb x y z _ hist normal_x normal_y normal_z curvature label\r\n"
      "SIZE 4 8 4 4 1 4 4 4 4 4 4\r\n"
      "TYPE F F F F U F F F F F U\r\n"
      "COUNT 1 1 1 1 1 3 1 1 1 1 1\r\n"
      "WIDTH 2\r\n"
      "HEIGHT 2\r\n"
      "# a comment inside the header\r\n"
      "VIEWPOINT 0.5 0 -1 0.7071 0 0.7071 0\r\n"
      "POINTS 4\r\n"
      "DATA ascii\r\n"
      "4.2108e+06 0.1 -2.5 3e-1 0 1 2 3 0 0 1 0.25 7\r\n"
      "  0\t1.0000000000000002  2  3  255  -1 -2 -3  1 0 0  0 4294967295\r\n"
      "0 nan nan nan 0 0 0 0 nan nan nan nan 0\r\n"
      "\r\n"
      "1 +4 5 6 0 0 0 0 0 1 0 0 0\r\n";
  io::PcdHeader h;
  const auto r = io::parse_pcd(text, "hand.pcd", &h);
  REQUIRE(r);
  const Cloud& c = r.value();
  CHECK(c.width == 2);
  CHECK(c.height == 2);
  CHECK(c.organized());
  REQUIRE(c.has_normals());
  CHECK(c.points[0].x() == 0.1);  // F8: the double nearest 0.1
  CHECK(c.points[0].y() == static_cast<double>(-2.5F));
  CHECK(c.points[0].z() == static_cast<double>(0.3F));  // F4: the float nearest 0.3
  CHECK(c.points[1].x() == 1.0000000000000002);
  CHECK(c.points[1] == V3(1.0000000000000002, 2, 3));
  CHECK(c.normals[0] == V3(0, 0, 1));
  CHECK(c.normals[1] == V3(1, 0, 0));
  CHECK(c.points[2].array().isNaN().all());
  CHECK(c.normals[2].array().isNaN().all());
  CHECK(c.at(1, 1) == V3(4, 5, 6));
  CHECK(c.normals[3] == V3(0, 1, 0));
  CHECK(h.version == ".7");
  CHECK(h.point_step == 4 + 8 + 4 + 4 + 1 + 12 + 12 + 4 + 4);
  CHECK(h.fields[5].count == 3);
  CHECK(h.fields[5].offset == 21);
  CHECK(h.viewpoint.origin == V3(0.5, 0, -1));
  CHECK(h.viewpoint.orientation.y() == 0.7071);
}

namespace {

/// A hand-built binary / binary_compressed file with an awkward layout: x is F8 after a U4
/// colour, a U2 field of COUNT 2 sits between y and z, three padding bytes, F8 normals, an I1.
struct Odd {
  std::vector<V3> p{V3(0.1, 0.2F, 0.3F), V3(-1e10, 1.5F, -0.0F), V3(std::nan(""), 7.0F, 8.0F)};
  std::vector<V3> n{V3(0, 0, 1), V3(0.6, 0.8, 0), V3(1, 0, 0)};
  static constexpr const char* kHeader =
      "VERSION 0.7\nFIELDS rgba x y idx z _ normal_x normal_y normal_z flag\n"
      "SIZE 4 8 4 2 4 1 8 8 8 1\nTYPE U F F U F U F F F I\nCOUNT 1 1 1 2 1 3 1 1 1 1\n"
      "WIDTH 3\nHEIGHT 1\nPOINTS 3\n";
  void field(std::string& s, std::size_t f, std::size_t i) const {
    switch (f) {
      case 0:
        put(s, std::uint32_t{0xff102030u});
        break;
      case 1:
        put(s, p[i].x());
        break;
      case 2:
        put(s, static_cast<float>(p[i].y()));
        break;
      case 3:
        put(s, std::uint16_t{1});
        put(s, std::uint16_t{2});
        break;
      case 4:
        put(s, static_cast<float>(p[i].z()));
        break;
      case 5:
        s.append(3, '\x7f');
        break;
      case 6:
        put(s, n[i].x());
        break;
      case 7:
        put(s, n[i].y());
        break;
      case 8:
        put(s, n[i].z());
        break;
      default:
        put(s, std::int8_t{-3});
        break;
    }
  }
  std::string binary() const {
    std::string s = std::string(kHeader) + "DATA binary\n";
    for (std::size_t i = 0; i < 3; ++i) {
      for (std::size_t f = 0; f < 10; ++f) field(s, f, i);
    }
    return s;
  }
  std::string raw_field_major() const {
    std::string raw;
    for (std::size_t f = 0; f < 10; ++f) {
      for (std::size_t i = 0; i < 3; ++i) field(raw, f, i);
    }
    return raw;
  }
  std::string compressed() const {
    const std::string raw = raw_field_major();
    std::vector<char> out(raw.size() * 2 + 64);
    const unsigned cs = lzf_compress(raw.data(), static_cast<unsigned>(raw.size()), out.data(),
                                     static_cast<unsigned>(out.size()));
    REQUIRE(cs > 0);
    std::string s = std::string(kHeader) + "DATA binary_compressed\n";
    put(s, std::uint32_t{cs});
    put(s, static_cast<std::uint32_t>(raw.size()));
    s.append(out.data(), cs);
    return s;
  }
  void check(const Cloud& c) const {
    REQUIRE(c.size() == 3);
    REQUIRE(c.has_normals());
    CHECK(same_points(c.points, p));
    CHECK(same_points(c.normals, n));
    CHECK_FALSE(c.organized());
  }
};

}  // namespace

TEST_CASE("PCD binary and binary_compressed: odd layouts read by offset and by field block",
          "[io][pcd]") {
  const Odd odd;
  io::PcdHeader h;
  const auto b = io::parse_pcd(odd.binary(), "odd.pcd", &h);
  REQUIRE(b);
  odd.check(b.value());
  CHECK(h.point_step == 4 + 8 + 4 + 4 + 4 + 3 + 24 + 1);
  const auto c = io::parse_pcd(odd.compressed(), "odd.pcd");
  REQUIRE(c);
  odd.check(c.value());
  // Trailing bytes after the binary data are ignored, as PCL does.
  const auto t = io::parse_pcd(odd.binary() + "junk", "odd.pcd");
  REQUIRE(t);
  odd.check(t.value());
}

TEST_CASE("PCD binary_compressed: only the prefix holding x y z is decoded", "[io][pcd]") {
  // A cloud whose skipped trailing field is large: the result is the same as the full decode,
  // and an LZF stream corrupted inside the x y z blocks is still reported.
  const std::size_t n = 2000;
  std::string raw;
  for (std::size_t f = 0; f < 4; ++f) {
    for (std::size_t i = 0; i < n; ++i) {
      put(raw, f < 3 ? static_cast<float>(static_cast<double>(i) * 0.001 + static_cast<double>(f))
                     : static_cast<float>(std::sin(static_cast<double>(i))));
    }
  }
  std::vector<char> out(raw.size() * 2);
  const unsigned cs = lzf_compress(raw.data(), static_cast<unsigned>(raw.size()), out.data(),
                                   static_cast<unsigned>(out.size()));
  REQUIRE(cs > 0);
  std::string s = "FIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nWIDTH " + std::to_string(n) +
                  "\nDATA binary_compressed\n";
  const std::size_t payload = s.size() + 8;
  put(s, std::uint32_t{cs});
  put(s, static_cast<std::uint32_t>(raw.size()));
  s.append(out.data(), cs);
  const auto r = io::parse_pcd(s, "big.pcd");
  REQUIRE(r);
  for (std::size_t i = 0; i < n; i += 97) {
    CHECK(r.value().points[i].z() ==
          static_cast<double>(static_cast<float>(static_cast<double>(i) * 0.001 + 2.0)));
  }
  std::string bad = s;
  bad[payload + 1] = '\x1f';  // a literal-run length that runs past the real data
  bad[payload] = '\xff';      // and a back reference before the start of the output
  check_error(io::parse_pcd(bad, "big.pcd"), "big.pcd", "corrupt LZF data");
}

// ---- hostile input ---------------------------------------------------------------------------

TEST_CASE("PCD: every prefix of a valid file is an error, one line naming the source",
          "[io][pcd][hostile]") {
  const Cloud c = small_cloud(true);
  for (const auto enc : kEncodings) {
    const std::string full = io::format_pcd(c, enc);
    REQUIRE(io::parse_pcd(full, "p.pcd"));
    // An ascii file cut inside its last row can still be a valid file (a shorter last number);
    // every shorter cut must fail.
    const std::size_t last_row = full.rfind('\n', full.size() - 2) + 1;
    const std::size_t must_fail = enc == io::PcdEncoding::ascii ? last_row : full.size();
    INFO(io::to_string(enc));
    for (std::size_t len = 0; len < full.size(); ++len) {
      const auto r = io::parse_pcd(std::string_view(full).substr(0, len), "p.pcd");
      if (len < must_fail) {
        INFO("prefix of " << len << " bytes");
        REQUIRE_FALSE(r);
        REQUIRE_THAT(r.error(), Catch::StartsWith("p.pcd"));
        REQUIRE(r.error().find('\n') == std::string::npos);
      }
    }
  }
}

TEST_CASE("PCD: prefixes of five_people.pcd are errors", "[io][pcd][hostile][data]") {
  const auto bytes = io::read_text_file(data_path("five_people.pcd"));
  REQUIRE(bytes);
  const std::string& full = bytes.value();
  // PCL pads the file to a page boundary after the LZF data: the file ends at the header, the
  // two sizes and the compressed bytes; any longer prefix is a complete file.
  const std::size_t data = full.find("DATA binary_compressed\n") + 23;
  std::uint32_t csize = 0;
  std::memcpy(&csize, full.data() + data, 4);
  const std::size_t end = data + 8 + csize;
  REQUIRE(end == 2003724);
  REQUIRE(full.size() == 2007625);
  for (std::size_t len = 0; len < end; len += (len < 400 ? 1 : 4099)) {
    const auto r = io::parse_pcd(std::string_view(full).substr(0, len), "fp");
    INFO(len);
    REQUIRE_FALSE(r);
  }
  check_error(io::parse_pcd(std::string_view(full).substr(0, end - 1), "fp"), "fp",
              "compressed size 2003521 exceeds the 2003520 bytes after the header");
  const auto whole = io::parse_pcd(full, "fp");
  const auto cut = io::parse_pcd(std::string_view(full).substr(0, end), "fp");
  REQUIRE(whole);
  REQUIRE(cut);
  CHECK(same_cloud(whole.value(), cut.value()));
}

TEST_CASE("PCD: random byte mutations never crash, errors stay one line", "[io][pcd][hostile]") {
  std::mt19937_64 rng(2024);
  const Odd odd;
  const std::vector<std::string> seeds = {
      io::format_pcd(small_cloud(true), io::PcdEncoding::ascii),
      io::format_pcd(small_cloud(true), io::PcdEncoding::binary),
      io::format_pcd(small_cloud(false), io::PcdEncoding::binary_compressed), odd.binary(),
      odd.compressed()};
  const char* env = std::getenv("SCRUBPLAN_STRESS_COUNT");
  const int count = env != nullptr ? std::max(1, std::atoi(env)) : 3000;
  std::size_t failures = 0;
  for (int k = 0; k < count; ++k) {
    std::string s = seeds[static_cast<std::size_t>(k) % seeds.size()];
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      const std::size_t at = rng() % s.size();
      switch (rng() % 4) {
        case 0:
          s[at] = static_cast<char>(rng());
          break;
        case 1:
          s.erase(at, 1 + rng() % 8);
          break;
        case 2:
          s.insert(at, 1, "0123456789 \n-.e"[rng() % 15]);
          break;
        default:
          s[at] = static_cast<char>(s[at] ^ (1 << (rng() % 8)));
          break;
      }
      if (s.empty()) s = "x";
    }
    const auto r = io::parse_pcd(s, "fuzz");
    if (!r) {
      ++failures;
      INFO("mutation " << k);
      REQUIRE_THAT(r.error(), Catch::StartsWith("fuzz"));
      REQUIRE(r.error().find('\n') == std::string::npos);
    } else {
      REQUIRE_NOTHROW(r.value().check());
    }
  }
  CHECK(failures > static_cast<std::size_t>(count) / 4);  // the mutations do reach the checks
}

TEST_CASE("PCD: each malformed header or body is named", "[io][pcd][hostile]") {
  const std::string ok_fields = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";
  const auto err = [](const std::string& text, const std::string& needle) {
    INFO(text);
    check_error(io::parse_pcd(text, "bad.pcd"), "bad.pcd", needle);
  };
  err("", "empty file");
  err(ok_fields + "WIDTH 1\nHEIGHT 1\nPOINTS 1\n", "no DATA line");
  err(ok_fields + "WIDTH 1\nDATA mystery\n", "unknown DATA 'mystery'");
  err(ok_fields + "WIDTH 1\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\n",
      "POINTS 2 != WIDTH 1 x HEIGHT 1");
  err(ok_fields + "WIDTH 1099511627776\nDATA binary\n", "exceeds the maximum");
  err(ok_fields + "WIDTH 65536\nHEIGHT 65536\nDATA binary\n",
      "WIDTH 65536 x HEIGHT 65536 exceeds the maximum");
  // Declared sizes against the documented bounds, before anything is allocated: 2^24 points,
  // 2^30 bytes of decompressed data (here 2^24 points of a 128-byte record, 2 GiB).
  err(ok_fields + "WIDTH 16777217\nDATA binary\n", "exceeds the maximum of 16777216 points");
  {
    std::string lzf =
        "FIELDS x y z pad\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 29\n"
        "WIDTH 16777216\nDATA binary_compressed\n";
    lzf += std::string("\x00\x00\x00\x00\x00\x00\x00\x80", 8);  // csize 0, usize 2^31
    err(lzf, "uncompressed size 2147483648 exceeds the maximum of 1073741824 bytes");
  }
  err(ok_fields + "WIDTH 18446744073709551616\nDATA binary\n", "WIDTH needs one unsigned integer");
  err(ok_fields + "WIDTH -1\nDATA binary\n", "WIDTH needs one unsigned integer");
  err(ok_fields + "HEIGHT 2\nDATA binary\n", "HEIGHT given without WIDTH");
  err(ok_fields + "DATA binary\n", "neither WIDTH nor POINTS");
  err("FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n",
      "bad.pcd:2: SIZE has 2 values for 3 FIELDS");
  err("FIELDS x y z\nSIZE 4 4 4\nTYPE F F\nWIDTH 1\nDATA ascii\n1 2 3\n", "TYPE has 2 values");
  err("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1 1\nWIDTH 1\nDATA ascii\n1 2 3\n",
      "COUNT has 4 values");
  err("FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nWIDTH 1\nDATA ascii\n1 2 3\n", "unknown TYPE 'Q'");
  err("FIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n", "is not 1, 2, 4 or 8");
  err("FIELDS x y z\nSIZE 4 4 2\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n", "expected 4 or 8");
  err("FIELDS x y z\nSIZE 4 4 4\nTYPE F F U\nWIDTH 1\nDATA ascii\n1 2 3\n",
      "field z must be TYPE F");
  err("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 2\nWIDTH 1\nDATA ascii\n1 2 3 4\n",
      "COUNT 1");
  err("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 0\nWIDTH 1\nDATA ascii\n1 2\n", "COUNT '0'");
  err("FIELDS x y rgb\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n", "no field z");
  err("FIELDS x y z x\nSIZE 4 4 4 4\nTYPE F F F F\nWIDTH 1\nDATA ascii\n1 2 3 4\n",
      "field x appears twice");
  err(ok_fields + "FIELDS x y z\n", "second FIELDS line");
  err(ok_fields + "WIDTH 1\nWIDTH 1\n", "second WIDTH line");
  err(ok_fields + "VIEWPOINT 0 0 0 1 0 0\nWIDTH 1\nDATA ascii\n1 2 3\n", "VIEWPOINT needs 7");
  err(ok_fields + "VIEWPOINT 0 0 0 1 0 0 nan\nWIDTH 1\nDATA ascii\n1 2 3\n", "VIEWPOINT needs 7");
  err(ok_fields + "BOGUS 1\nWIDTH 1\nDATA ascii\n1 2 3\n",
      "bad.pcd:5: unknown header line 'BOGUS 1'");
  err("SIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n", "no FIELDS line");
  // ascii bodies
  err(ok_fields + "WIDTH 2\nDATA ascii\n1 2 3\n4      5\n", "bad.pcd:8: expected 3 values, got 2");
  err(ok_fields + "WIDTH 2\nDATA ascii\n1 2 3 4\n4 5 6\n", "bad.pcd:7: more than 3 values");
  err(ok_fields + "WIDTH 2\nDATA ascii\n1 2 3\n4 five 6\n", "'five' (value 2) is not a number");
  err(ok_fields + "WIDTH 2\nDATA ascii\n1 2 3\n4 5 0x6\n", "is not a number");
  err(ok_fields + "WIDTH 2\nDATA ascii\n1 2 3\n4 5 6\n7 8 9\n", "bad.pcd:9: more rows than POINTS");
  err(ok_fields + "WIDTH 3\nDATA ascii\n1 2 3\n4 5 6\n   \n\n\n\n\n", "2 rows, POINTS says 3");
  err(ok_fields + "WIDTH 1000\nDATA ascii\n1 2 3\n", "ascii data too short for 1000 points");
  // binary bodies
  err(ok_fields + "WIDTH 2\nDATA binary\n01234567890", "binary data has 11 bytes, expected 24");
  std::string comp = ok_fields + "WIDTH 2\nDATA binary_compressed\n";
  err(comp + "1234", "less than its 8-byte size header");
  std::string s = comp;
  put(s, std::uint32_t{100});
  put(s, std::uint32_t{24});
  err(s + "short", "compressed size 100 exceeds the 5 bytes after the header");
  s = comp;
  put(s, std::uint32_t{4});
  put(s, std::uint32_t{25});
  err(s + "abcd", "uncompressed size 25 != 24 expected");
  s = comp;
  put(s, std::uint32_t{0});
  put(s, std::uint32_t{24});
  err(s, "cannot come from 0 bytes");
  s = ok_fields + "WIDTH 100000\nDATA binary_compressed\n";
  put(s, std::uint32_t{3});
  put(s, std::uint32_t{1200000});
  err(s + "abc", "cannot come from 3 bytes");
  s = comp;
  put(s, std::uint32_t{3});
  put(s, std::uint32_t{24});
  err(s + "\x05"
          "ab",
      "corrupt LZF data");
  // files
  check_error(io::read_pcd(tmp_path("does_not_exist.pcd")), tmp_path("does_not_exist.pcd"),
              "cannot open");
}

TEST_CASE("parse_pcd_header reads the header alone", "[io][pcd]") {
  const auto bytes = io::read_text_file(data_path("frame_20121214T142256.332395.pcd"));
  REQUIRE(bytes);
  // The header is complete in the first 195 bytes; the data is not needed.
  const auto h = io::parse_pcd_header(std::string_view(bytes.value()).substr(0, 195), "f");
  REQUIRE(h);
  CHECK(h.value().data_offset == 195);
  CHECK(h.value().points == 307200);
  CHECK(h.value().point_step == 16);
  CHECK(h.value().fields[3].type == 'U');
  CHECK(h.value().version == "0.7");
  const auto bad =
      io::parse_pcd_header("FIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 1\nDATA ascii\n", "h");
  REQUIRE_FALSE(bad);
  CHECK_THAT(bad.error(), Catch::Contains("no field z"));
}
