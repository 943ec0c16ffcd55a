// Tests of scrubplan/io/depth_image.hpp: the real Kinect depth TIFF against an independent decode,
// exact PNG/TIFF round trips, hand-made PNGs (byte order), TIFF variants written with libtiff
// directly (tiles, LZW, big-endian, float, 8-bit, RGB), hostile bytes (never a crash, never a
// message on stderr), and the depth + intrinsics → organized cloud step.
#include "scrubplan/io/depth_image.hpp"

#include <tiffio.h>
#include <unistd.h>
#include <zlib.h>

#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "scrubplan/io/csv.hpp"

namespace io = scrubplan::io;
using scrubplan::DepthImage;

namespace {

const std::string kDataDir = SCRUBPLAN_DATA_DIR;
const std::string kTmpDir = SCRUBPLAN_TEST_TMPDIR;
const std::string kTiff = kDataDir + "/pcl_kinect/frame_20121214T142256.332395_depth.tiff";
const std::string kXml = kDataDir + "/pcl_kinect/frame_20121214T142256.332395.xml";

// Hand-made PNGs, written once by a Python script with only the standard library (zlib.compress,
// struct.pack('>H'), zlib.crc32; no libpng): IHDR, one IDAT of filter-0 rows, IEND.
// kGray16: 3 x 2, 16-bit grey, rows {0x0102, 0x0304, 0xFFFF}, {0, 1, 0x8000} (big-endian in the
// file). kGray8: 3 x 2 8-bit grey. kRgb16: 1 x 1 16-bit RGB. kHuge: a 16-bit grey header of
// 100000 x 10000 (1e9 pixels > 2^24). kZeroWidth: a header of width 0.
// kGray16 (77 bytes)
const std::string kGray16(
    "\x89\x50\x4e\x47\x0d\x0a\x1a\x0a\x00\x00\x00\x0d\x49\x48\x44\x52\x00\x00\x00\x03\x00\x00"
    "\x00\x02\x10\x00\x00\x00\x00\xe8\x8f\xe5\x85\x00\x00\x00\x14\x49\x44\x41\x54\x78\x9c\x63"
    "\x60\x64\x62\x66\xf9\xff\x9f\x01\x08\x18\x1b\x18\x00\x12\x6e\x02\x8a\x82\x22\xfd\x1c\x00"
    "\x00\x00\x00\x49\x45\x4e\x44\xae\x42\x60\x82",
    77);
// kGray8 (71 bytes)
const std::string kGray8(
    "\x89\x50\x4e\x47\x0d\x0a\x1a\x0a\x00\x00\x00\x0d\x49\x48\x44\x52\x00\x00\x00\x03\x00\x00"
    "\x00\x02\x08\x00\x00\x00\x00\xb8\x1f\x39\xc6\x00\x00\x00\x0e\x49\x44\x41\x54\x78\x9c\x63"
    "\x60\x64\x62\x66\x00\x62\x00\x00\x34\x00\x0d\x73\x23\x87\xf0\x00\x00\x00\x00\x49\x45\x4e"
    "\x44\xae\x42\x60\x82",
    71);
// kRgb16 (72 bytes)
const std::string kRgb16(
    "\x89\x50\x4e\x47\x0d\x0a\x1a\x0a\x00\x00\x00\x0d\x49\x48\x44\x52\x00\x00\x00\x01\x00\x00"
    "\x00\x01\x10\x02\x00\x00\x00\xc0\xe7\x8f\x9d\x00\x00\x00\x0f\x49\x44\x41\x54\x78\x9c\x63"
    "\x60\x60\x64\x60\x62\x60\x06\x00\x00\x15\x00\x07\x3c\x77\xf4\x28\x00\x00\x00\x00\x49\x45"
    "\x4e\x44\xae\x42\x60\x82",
    72);
// kHuge (65 bytes)
const std::string kHuge(
    "\x89\x50\x4e\x47\x0d\x0a\x1a\x0a\x00\x00\x00\x0d\x49\x48\x44\x52\x00\x01\x86\xa0\x00\x00"
    "\x27\x10\x10\x00\x00\x00\x00\xea\x15\x43\x66\x00\x00\x00\x08\x49\x44\x41\x54\x78\x9c\x03"
    "\x00\x00\x00\x00\x01\x48\x06\x89\xd2\x00\x00\x00\x00\x49\x45\x4e\x44\xae\x42\x60\x82",
    65);
// kZeroWidth (67 bytes)
const std::string kZeroWidth(
    "\x89\x50\x4e\x47\x0d\x0a\x1a\x0a\x00\x00\x00\x0d\x49\x48\x44\x52\x00\x00\x00\x00\x00\x00"
    "\x00\x02\x10\x00\x00\x00\x00\x03\xb8\x5e\x86\x00\x00\x00\x0a\x49\x44\x41\x54\x78\x9c\x63"
    "\x60\x00\x00\x00\x02\x00\x01\x48\xaf\xa4\x71\x00\x00\x00\x00\x49\x45\x4e\x44\xae\x42\x60"
    "\x82",
    67);

DepthImage pattern(std::size_t w, std::size_t h, unsigned seed) {
  DepthImage im;
  im.width = w;
  im.height = h;
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> any(0, 65535);
  for (std::size_t i = 0; i < w * h; ++i) {
    // Extremes, byte-order witnesses and noise; runs of equal values exercise PackBits.
    const std::size_t k = i % 11;
    int v = any(rng);
    if (k == 0) v = 0;
    if (k == 1) v = 65535;
    if (k == 2) v = 0x0102;
    if (k >= 6 && k <= 9) v = 1234;
    im.data.push_back(static_cast<std::uint16_t>(v));
  }
  return im;
}

std::string file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

/// Writes a TIFF with libtiff directly (the test's own writer, not the one under test).
template <typename Sample>
std::string libtiff_file(const std::string& name, std::uint32_t w, std::uint32_t h, int bps,
                         int spp, int sample_format, int compression, bool tiled,
                         const char* mode = "w", int photometric = PHOTOMETRIC_MINISBLACK) {
  const std::string path = kTmpDir + "/" + name;
  TIFF* t = TIFFOpen(path.c_str(), mode);
  REQUIRE(t != nullptr);
  TIFFSetField(t, TIFFTAG_IMAGEWIDTH, w);
  TIFFSetField(t, TIFFTAG_IMAGELENGTH, h);
  TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, bps);
  TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, spp);
  TIFFSetField(t, TIFFTAG_SAMPLEFORMAT, sample_format);
  TIFFSetField(t, TIFFTAG_PHOTOMETRIC, photometric);
  TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  TIFFSetField(t, TIFFTAG_COMPRESSION, compression);
  std::vector<Sample> px(std::size_t{w} * h * spp);
  for (std::size_t i = 0; i < px.size(); ++i) px[i] = static_cast<Sample>((i * 37) % 60000);
  if (tiled) {
    TIFFSetField(t, TIFFTAG_TILEWIDTH, 16);
    TIFFSetField(t, TIFFTAG_TILELENGTH, 16);
    std::vector<Sample> tile(16 * 16 * spp);
    for (std::uint32_t y0 = 0; y0 < h; y0 += 16) {
      for (std::uint32_t x0 = 0; x0 < w; x0 += 16) {
        std::fill(tile.begin(), tile.end(), Sample(0));
        for (std::uint32_t r = 0; r < 16 && y0 + r < h; ++r) {
          for (std::uint32_t c = 0; c < 16 && x0 + c < w; ++c) {
            tile[r * 16 + c] = px[(y0 + r) * w + x0 + c];
          }
        }
        REQUIRE(TIFFWriteTile(t, tile.data(), x0, y0, 0, 0) > 0);
      }
    }
  } else {
    TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, 3);
    std::vector<Sample> row(std::size_t{w} * spp);
    for (std::uint32_t r = 0; r < h; ++r) {
      std::copy_n(px.begin() + static_cast<std::ptrdiff_t>(r * w * spp), row.size(), row.begin());
      REQUIRE(TIFFWriteScanline(t, row.data(), r, 0) == 1);
    }
  }
  TIFFClose(t);
  return file_bytes(path);
}

/// Runs `f` with stderr redirected to a file; returns what was written to stderr.
template <typename F>
std::string stderr_of(F&& f) {
  const std::string path = kTmpDir + "/depth_stderr.txt";
  std::fflush(stderr);
  const int saved = dup(2);
  std::FILE* sink = std::fopen(path.c_str(), "w");
  REQUIRE(sink != nullptr);
  dup2(fileno(sink), 2);
  f();
  std::fflush(stderr);
  dup2(saved, 2);
  close(saved);
  std::fclose(sink);
  return file_bytes(path);
}

}  // namespace

TEST_CASE("The real Kinect depth TIFF decodes to the independently decoded values", "[io][depth]") {
  const auto r = io::read_depth_image(kTiff);
  REQUIRE(r);
  const DepthImage& im = r.value();
  CHECK(im.width == 640);
  CHECK(im.height == 480);
  REQUIRE(im.data.size() == 640 * 480);
  // 271,328 valid pixels: the reference PCD's valid count (data/README.md), and the count of a
  // second, independent decode: a pure-Python reader (struct-parsed IFD, PackBits expanded by
  // hand, no libtiff) run once on the file. The pixel values below come from that decode too.
  std::size_t valid = 0;
  for (const auto d : im.data) valid += d != 0 ? 1U : 0U;
  CHECK(valid == 271328);
  CHECK(im.at(320, 240) == 869);
  CHECK(im.at(100, 400) == 739);
  CHECK(im.at(500, 100) == 1169);
  CHECK(im.at(200, 300) == 849);
  CHECK(im.at(320, 100) == 1328);
  CHECK(im.at(0, 0) == 0);
  CHECK(im.at(639, 479) == 0);
  const auto [lo, hi] = std::minmax_element(im.data.begin(), im.data.end());
  CHECK(*lo == 0);
  CHECK(*hi == 1713);  // 0.67–1.71 m (data/README.md)
}

TEST_CASE("Depth PNG and TIFF round trips are exact", "[io][depth]") {
  for (const auto& [w, h] :
       std::vector<std::pair<std::size_t, std::size_t>>{{1, 1}, {3, 7}, {641, 3}, {64, 130}}) {
    const DepthImage im = pattern(w, h, static_cast<unsigned>(w * 1000 + h));
    INFO(w << " x " << h);
    const auto png = io::encode_depth_png(im);
    REQUIRE(png);
    const auto back_png = io::parse_depth_png(png.value(), "mem.png");
    REQUIRE(back_png);
    CHECK(back_png.value().width == w);
    CHECK(back_png.value().height == h);
    CHECK(back_png.value().data == im.data);
    for (const auto c :
         {io::TiffCompression::none, io::TiffCompression::packbits, io::TiffCompression::deflate}) {
      const auto tif = io::encode_depth_tiff(im, c);
      REQUIRE(tif);
      const auto back = io::parse_depth_tiff(tif.value(), "mem.tiff");
      REQUIRE(back);
      CHECK(back.value().width == w);
      CHECK(back.value().height == h);
      CHECK(back.value().data == im.data);
    }
  }
  // The real frame through both writers and files, dispatched by content, not by name: the
  // PNG is saved under a .tiff name and the TIFF under a .png name.
  const auto real = io::read_depth_image(kTiff);
  REQUIRE(real);
  const std::string as_png = kTmpDir + "/depth_is_png.tiff";
  const std::string as_tiff = kTmpDir + "/depth_is_tiff.png";
  REQUIRE(io::write_depth_png(as_png, real.value()));
  REQUIRE(io::write_depth_tiff(as_tiff, real.value(), io::TiffCompression::packbits));
  const auto p = io::read_depth_image(as_png);
  const auto t = io::read_depth_image(as_tiff);
  REQUIRE(p);
  REQUIRE(t);
  CHECK(p.value().data == real.value().data);
  CHECK(t.value().data == real.value().data);
  CHECK(file_bytes(as_png).substr(1, 3) == "PNG");
  CHECK(file_bytes(as_tiff).substr(0, 2) == "II");
}

TEST_CASE("PNG samples are big-endian in the file and native in the image", "[io][depth]") {
  const auto r = io::parse_depth_png(kGray16, "g16.png");
  REQUIRE(r);
  CHECK(r.value().width == 3);
  CHECK(r.value().height == 2);
  CHECK(r.value().data == std::vector<std::uint16_t>{0x0102, 0x0304, 0xFFFF, 0, 1, 0x8000});
  // Our writer stores them big-endian too. For a 1 x 1 image every PNG row filter leaves the
  // bytes unchanged (no left or upper neighbour), so the inflated IDAT is the filter byte and
  // then the sample, most significant byte first.
  DepthImage one;
  one.width = 1;
  one.height = 1;
  one.data = {0x0102};
  const auto enc = io::encode_depth_png(one);
  REQUIRE(enc);
  const std::string& b = enc.value();
  CHECK(b.substr(24, 2) == std::string("\x10\x00", 2));  // IHDR: bit depth 16, colour type 0
  const std::size_t idat = b.find("IDAT");
  REQUIRE(idat != std::string::npos);
  const std::size_t len =
      static_cast<unsigned char>(b[idat - 2]) * 256U + static_cast<unsigned char>(b[idat - 1]);
  std::array<unsigned char, 16> raw{};
  uLongf raw_len = raw.size();
  REQUIRE(uncompress(raw.data(), &raw_len, reinterpret_cast<const Bytef*>(b.data() + idat + 4),
                     static_cast<uLong>(len)) == Z_OK);
  REQUIRE(raw_len == 3);
  CHECK(raw[1] == 0x01);
  CHECK(raw[2] == 0x02);
}

TEST_CASE("PNGs that are not 16-bit grey, absurd or corrupt are errors", "[io][depth]") {
  const auto bad = [](const std::string& bytes, const std::string& needle) {
    const auto r = io::parse_depth_png(bytes, "x.png");
    REQUIRE_FALSE(r);
    CHECK_THAT(r.error(), Catch::Contains("x.png") && Catch::Contains(needle));
    CHECK(r.error().find('\n') == std::string::npos);
  };
  bad(kGray8, "8-bit grey");
  bad(kRgb16, "16-bit RGB");
  bad(kHuge, "absurd PNG size 100000 x 10000");
  bad(kZeroWidth, "width");
  bad("", "not a PNG");
  bad("GIF89a....", "not a PNG");
  bad(kGray16.substr(0, 40), "truncated");
  std::string crc = kGray16;
  const std::size_t idat_crc = crc.size() - 12 - 4;  // the IDAT's CRC, just before IEND
  crc[idat_crc] = static_cast<char>(crc[idat_crc] ^ 0x40);
  bad(crc, "CRC");
}

TEST_CASE("TIFF variants (tiles, LZW, Deflate, big-endian) are read, wrong sample types rejected",
          "[io][depth]") {
  // Reference values: the test writer's pattern (i * 37) % 60000 at pixel i.
  const auto expect_pattern = [](const io::Result<DepthImage>& r, std::size_t w, std::size_t h) {
    REQUIRE(r);
    CHECK(r.value().width == w);
    CHECK(r.value().height == h);
    bool same = r.value().data.size() == w * h;
    for (std::size_t i = 0; same && i < w * h; ++i) {
      same = r.value().data[i] == (i * 37) % 60000;
    }
    CHECK(same);
  };
  expect_pattern(
      io::parse_depth_tiff(libtiff_file<std::uint16_t>("t_tiles.tiff", 37, 21, 16, 1,
                                                       SAMPLEFORMAT_UINT, COMPRESSION_NONE, true),
                           "tiles"),
      37, 21);
  expect_pattern(
      io::parse_depth_tiff(libtiff_file<std::uint16_t>("t_lzw.tiff", 50, 13, 16, 1,
                                                       SAMPLEFORMAT_UINT, COMPRESSION_LZW, false),
                           "lzw"),
      50, 13);
  expect_pattern(io::parse_depth_tiff(libtiff_file<std::uint16_t>("t_zip_tiles.tiff", 33, 40, 16, 1,
                                                                  SAMPLEFORMAT_UINT,
                                                                  COMPRESSION_ADOBE_DEFLATE, true),
                                      "zip tiles"),
                 33, 40);
  const std::string big = libtiff_file<std::uint16_t>("t_be.tiff", 9, 8, 16, 1, SAMPLEFORMAT_UINT,
                                                      COMPRESSION_PACKBITS, false, "wb");
  CHECK(big.substr(0, 2) == "MM");
  expect_pattern(io::read_depth_image(kTmpDir + "/t_be.tiff"), 9, 8);

  const auto bad = [](const std::string& bytes, const std::string& needle) {
    const auto r = io::parse_depth_image(bytes, "x.tiff");
    REQUIRE_FALSE(r);
    CHECK_THAT(r.error(), Catch::Contains("x.tiff") && Catch::Contains(needle));
  };
  bad(libtiff_file<float>("t_float.tiff", 8, 8, 32, 1, SAMPLEFORMAT_IEEEFP, COMPRESSION_NONE,
                          false),
      "32-bit floating point samples");
  bad(libtiff_file<std::uint8_t>("t_u8.tiff", 8, 8, 8, 1, SAMPLEFORMAT_UINT, COMPRESSION_NONE,
                                 false),
      "8-bit unsigned integer samples");
  bad(libtiff_file<std::int16_t>("t_s16.tiff", 8, 8, 16, 1, SAMPLEFORMAT_INT, COMPRESSION_NONE,
                                 false),
      "16-bit signed integer samples");
  bad(libtiff_file<std::uint16_t>("t_rgb.tiff", 8, 8, 16, 3, SAMPLEFORMAT_UINT, COMPRESSION_NONE,
                                  false, "w", PHOTOMETRIC_RGB),
      "3 samples per pixel");
  bad(libtiff_file<std::uint16_t>("t_white.tiff", 8, 8, 16, 1, SAMPLEFORMAT_UINT, COMPRESSION_NONE,
                                  false, "w", PHOTOMETRIC_MINISWHITE),
      "MinIsBlack");
  bad(std::string("II*\0", 4), "not a readable TIFF");
  bad("BM junk", "neither a PNG nor a TIFF");
  // An IFD claiming 100000 x 10000 pixels: patch ImageWidth/ImageLength of a valid small file.
  std::string huge = io::encode_depth_tiff(pattern(4, 4, 1), io::TiffCompression::none).value();
  // Find the ImageWidth (256) and ImageLength (257) entries (SHORT or LONG) and rewrite them as
  // LONG values.
  const auto ifd = static_cast<std::size_t>(static_cast<unsigned char>(huge[4])) |
                   static_cast<std::size_t>(static_cast<unsigned char>(huge[5])) << 8 |
                   static_cast<std::size_t>(static_cast<unsigned char>(huge[6])) << 16 |
                   static_cast<std::size_t>(static_cast<unsigned char>(huge[7])) << 24;
  const std::size_t n = static_cast<unsigned char>(huge[ifd]);
  int patched = 0;
  for (std::size_t e = 0; e < n; ++e) {
    const std::size_t at = ifd + 2 + 12 * e;
    const int tag = static_cast<unsigned char>(huge[at]) | static_cast<unsigned char>(huge[at + 1])
                                                               << 8;
    if (tag != 256 && tag != 257) continue;
    const std::uint32_t value = tag == 256 ? 100000U : 10000U;
    const char entry[10] = {4,
                            0,
                            1,
                            0,
                            0,
                            0,
                            static_cast<char>(value & 0xFF),
                            static_cast<char>((value >> 8) & 0xFF),
                            static_cast<char>((value >> 16) & 0xFF),
                            0};
    huge.replace(at + 2, 10, entry, 10);
    ++patched;
  }
  REQUIRE(patched == 2);
  bad(huge, "absurd TIFF size 100000 x 10000");
}

TEST_CASE("Hostile depth bytes are errors, never crashes, never stderr", "[io][depth][fuzz]") {
  const std::string tiff = file_bytes(kTiff);
  const std::string png = io::encode_depth_png(pattern(40, 30, 7)).value();
  const std::string small_tiff =
      io::encode_depth_tiff(pattern(40, 30, 8), io::TiffCompression::deflate).value();
  std::size_t failures = 0;
  std::size_t runs = 0;
  const std::string err = stderr_of([&] {
    // Every truncation of the PNG and of the small TIFF: a shorter file is never a valid image
    // of the same content.
    for (std::size_t len = 0; len < png.size(); len += 3) {
      const auto r = io::parse_depth_image(png.substr(0, len), "cut.png");
      ++runs;
      failures += r ? 0U : 1U;
      CHECK_FALSE(r);
    }
    // Only the trailing next-directory pointer (4 bytes after the last directory) may go.
    const DepthImage small = io::parse_depth_tiff(small_tiff, "small").value();
    for (std::size_t len = 0; len < small_tiff.size();
         len += (len + 40 < small_tiff.size() ? 5 : 1)) {
      const auto r = io::parse_depth_image(small_tiff.substr(0, len), "cut.tiff");
      ++runs;
      failures += r ? 0U : 1U;
      if (len + 4 < small_tiff.size()) {
        CHECK_FALSE(r);
      } else if (r) {
        CHECK(r.value().data == small.data);
      }
    }
    // Random byte corruptions: any result, but a failed one names the source on one line.
    std::mt19937 rng(2024);
    for (const std::string* base : {&png, &small_tiff, &tiff}) {
      const std::size_t count = base == &tiff ? 60 : 400;
      for (std::size_t k = 0; k < count; ++k) {
        std::string b = *base;
        const std::size_t flips = 1 + rng() % 8;
        for (std::size_t f = 0; f < flips; ++f) {
          // Bias toward the header and the directory, where the structure is.
          const std::size_t limit =
              (rng() % 2 == 0) ? std::min<std::size_t>(b.size(), 200) : b.size();
          b[rng() % limit] = static_cast<char>(rng() % 256);
        }
        if (base == &tiff && rng() % 2 == 0) b.resize(b.size() - 8);
        const auto r = io::parse_depth_image(b, "fuzz");
        ++runs;
        if (!r) {
          ++failures;
          CHECK_THAT(r.error(), Catch::StartsWith("fuzz: "));
          CHECK(r.error().find('\n') == std::string::npos);
        } else {
          CHECK(r.value().data.size() == r.value().width * r.value().height);
        }
      }
    }
  });
  CHECK(err.empty());
  INFO(failures << " of " << runs << " hostile inputs rejected");
  CHECK(failures > runs / 2);
}

TEST_CASE("read_depth_cloud deprojects the real frame as x = (u-320)z/525, z = d/1000",
          "[io][depth][cloud]") {
  const auto r = io::read_depth_cloud(kTiff, kXml);
  REQUIRE(r);
  const auto& cloud = r.value();
  CHECK(cloud.width == 640);
  CHECK(cloud.height == 480);
  CHECK(cloud.valid_count() == 271328);
  // Hand-computed from the raw values of the independent decode (see the first test).
  struct Pixel {
    std::size_t u, v;
    double d;
  };
  for (const Pixel& p : {Pixel{320, 240, 869}, Pixel{100, 400, 739}, Pixel{500, 100, 1169},
                         Pixel{200, 300, 849}, Pixel{320, 100, 1328}}) {
    const double z = p.d * 0.001;
    const double x = (static_cast<double>(p.u) - 320.0) * z / 525.0;
    const double y = (static_cast<double>(p.v) - 240.0) * z / 525.0;
    const auto& q = cloud.at(p.u, p.v);
    INFO(p.u << ", " << p.v);
    CHECK(q.x() == Approx(x).margin(1e-12));
    CHECK(q.y() == Approx(y).margin(1e-12));
    CHECK(q.z() == Approx(z).margin(1e-12));
  }
  CHECK(std::isnan(cloud.at(0, 0).z()));
  CHECK(std::isnan(cloud.at(639, 479).x()));

  // JSON intrinsics with a size: a matching size is accepted, a different one is an error.
  const std::string json640 = kTmpDir + "/k640.json";
  const std::string json320 = kTmpDir + "/k320.json";
  io::CameraIntrinsics k;
  k.K = {640, 480, 525, 525, 320, 240};
  k.depth_scale = 0.001;
  k.has_size = true;
  REQUIRE(io::write_intrinsics_json(json640, k));
  k.K.width = 320;
  REQUIRE(io::write_intrinsics_json(json320, k));
  const auto same = io::read_depth_cloud(kTiff, json640);
  REQUIRE(same);
  CHECK(same.value().points[100 * 640 + 500] == cloud.points[100 * 640 + 500]);
  const auto wrong = io::read_depth_cloud(kTiff, json320);
  REQUIRE_FALSE(wrong);
  CHECK_THAT(wrong.error(),
             Catch::Contains("intrinsics for 320 x 480 but the depth image is 640 x 480"));
  const auto missing = io::read_depth_cloud(kTmpDir + "/no_such.tiff", kXml);
  REQUIRE_FALSE(missing);
  CHECK_THAT(missing.error(), Catch::Contains("no_such.tiff: cannot open"));
}

TEST_CASE("Depth writers reject inconsistent images as misuse", "[io][depth]") {
  DepthImage im;
  CHECK_THROWS_AS(io::encode_depth_png(im), scrubplan::Error);
  im.width = 2;
  im.height = 2;
  im.data = {1, 2, 3};
  CHECK_THROWS_AS(io::encode_depth_tiff(im), scrubplan::Error);
  im.data.push_back(4);
  CHECK(io::encode_depth_tiff(im));
}

namespace {

// A PNG's chunks (type, data), and back to bytes with each CRC recomputed.
using Chunk = std::pair<std::string, std::string>;

std::uint32_t be32(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  for (std::size_t k = 0; k < 4; ++k) v = (v << 8) | static_cast<unsigned char>(s[at + k]);
  return v;
}

std::vector<Chunk> png_chunks(const std::string& png) {
  std::vector<Chunk> out;
  for (std::size_t pos = 8; pos + 12 <= png.size();) {
    const std::uint32_t len = be32(png, pos);
    out.emplace_back(png.substr(pos + 4, 4), png.substr(pos + 8, len));
    pos += 12 + len;
  }
  return out;
}

std::string png_bytes(const std::vector<Chunk>& chunks) {
  std::string out = "\x89PNG\r\n\x1a\n";
  const auto put32 = [&out](std::uint32_t v) {
    for (int k = 3; k >= 0; --k) out += static_cast<char>((v >> (8 * k)) & 0xFF);
  };
  for (const auto& [type, data] : chunks) {
    put32(static_cast<std::uint32_t>(data.size()));
    const std::string body = type + data;
    out += body;
    put32(static_cast<std::uint32_t>(
        crc32(0L, reinterpret_cast<const Bytef*>(body.data()), static_cast<uInt>(body.size()))));
  }
  return out;
}

std::string zlib_compress(const std::string& raw) {
  uLongf n = compressBound(static_cast<uLong>(raw.size()));
  std::string out(n, '\0');
  REQUIRE(compress(reinterpret_cast<Bytef*>(out.data()), &n,
                   reinterpret_cast<const Bytef*>(raw.data()),
                   static_cast<uLong>(raw.size())) == Z_OK);
  out.resize(n);
  return out;
}

}  // namespace

TEST_CASE("PNGs with data beyond the image are refused", "[io][depth]") {
  const DepthImage im = pattern(16, 8, 3);
  const std::string png = io::encode_depth_png(im).value();
  auto chunks = png_chunks(png);
  REQUIRE(chunks.size() == 3);  // IHDR, IDAT, IEND
  REQUIRE(chunks[1].first == "IDAT");
  REQUIRE(png_bytes(chunks) == png);  // the rebuilt file is the encoder's, CRCs and all
  REQUIRE(io::parse_depth_png(png, "x.png"));
  const auto bad = [](const std::string& bytes, const std::string& needle) {
    const auto r = io::parse_depth_png(bytes, "x.png");
    REQUIRE_FALSE(r);
    CHECK_THAT(r.error(), Catch::Contains("x.png: ") && Catch::Contains(needle));
    CHECK(r.error().find('\n') == std::string::npos);
  };
  SECTION("bytes after IEND") {
    bad(png + "junk", "4 bytes after the PNG's IEND");
  }
  SECTION("garbage after the compressed stream, inside the IDAT") {
    auto c = chunks;
    c[1].second += "garbage!";
    bad(png_bytes(c), "corrupt PNG data");
  }
  SECTION("a second IDAT after the image's stream") {
    auto c = chunks;
    c.insert(c.begin() + 2, Chunk{"IDAT", zlib_compress(std::string(33, '\0'))});
    bad(png_bytes(c), "corrupt PNG data");
  }
  SECTION("extra image data: one row more in the stream than the header has") {
    // The stream's rows (filter byte + 16 samples of 2 bytes each), plus one more.
    std::string raw(std::size_t(9) * 33, '\0');
    uLongf n = static_cast<uLongf>(raw.size());
    REQUIRE(uncompress(reinterpret_cast<Bytef*>(raw.data()), &n,
                       reinterpret_cast<const Bytef*>(chunks[1].second.data()),
                       static_cast<uLong>(chunks[1].second.size())) == Z_OK);
    REQUIRE(n == 8 * 33);
    raw.resize(n);
    auto c = chunks;
    c[1].second = zlib_compress(raw + std::string(33, '\0'));
    bad(png_bytes(c), "corrupt PNG data");
    // The same stream without the extra row decodes to the image (the test's own re-encoding).
    c[1].second = zlib_compress(raw);
    const auto back = io::parse_depth_png(png_bytes(c), "x.png");
    REQUIRE(back);
    CHECK(back.value().data == im.data);
  }
  SECTION("more pixels than the file's bytes can hold") {
    auto c = chunks;
    const std::string size("\x00\x00\x10\x00\x00\x00\x10\x00", 8);  // 4096 x 4096, big-endian
    c[0].second.replace(0, 8, size);
    bad(png_bytes(c), "absurd PNG size 4096 x 4096 for a file of");
  }
}

TEST_CASE("A TIFF declaring more pixels than its bytes can hold is refused before decoding",
          "[io][depth]") {
  // 4096 x 4096 uncompressed (32 MiB of samples) with only its first row written: a small file.
  const std::string path = kTmpDir + "/sparse_4096.tiff";
  TIFF* tif = TIFFOpen(path.c_str(), "w");
  REQUIRE(tif != nullptr);
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, 4096);
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, 4096);
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 16);
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 1);
  TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_UINT);
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
  TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_NONE);
  TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, 1);
  std::vector<std::uint16_t> row(4096, 1000);
  REQUIRE(TIFFWriteEncodedStrip(tif, 0, row.data(), tmsize_t(row.size() * 2)) > 0);
  TIFFClose(tif);
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  REQUIRE(bytes.size() < std::size_t(4096) * 4096 * 2);
  const auto r = io::parse_depth_tiff(bytes, "sparse.tiff");
  REQUIRE_FALSE(r);
  CHECK_THAT(r.error(), Catch::Contains("sparse.tiff: absurd TIFF size 4096 x 4096 for a file of " +
                                        std::to_string(bytes.size()) + " bytes"));
  std::remove(path.c_str());
}
