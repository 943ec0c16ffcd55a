// Depth PNG and TIFF of scrubplan::io (see scrubplan/io/depth_image.hpp), with libpng and libtiff.
//
// libpng reports errors by longjmp. Every setjmp here sits in a small function whose frame (and
// every frame libpng may jump over: libpng's own C frames and our C-style callbacks) holds no
// object with a destructor, so the jump never skips one ([csetjmp.syn]); the C++ objects (the
// pixel buffer, the row pointers, the output string) live in the caller and outlive the jump
// (a function that calls setjmp is never inlined into its caller by GCC or Clang).
// libtiff reports through per-handle handlers (TIFFOpenOptions, libtiff ≥ 4.5) that collect the
// messages into the context of the call; nothing reaches stderr.
#include "scrubplan/io/depth_image.hpp"

#include <png.h>
#include <tiffio.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <csetjmp>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "scrubplan/io/csv.hpp"

namespace scrubplan::io {
namespace {

bool host_little_endian() {
  const std::uint16_t one = 1;
  unsigned char first = 0;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

/// One line: newlines and tabs become blanks, trailing blanks and separators go.
std::string one_line(std::string s) {
  for (char& c : s) {
    if (c == '\n' || c == '\r' || c == '\t') c = ' ';
  }
  while (!s.empty() && (s.back() == ' ' || s.back() == ';')) s.pop_back();
  return s;
}

// The largest expansion of deflate (RFC 1951: 258 bytes from a 2-bit code ~ 1032:1).
constexpr std::size_t kMaxDeflateRatio = 1032;

bool absurd_size(std::size_t w, std::size_t h) {
  return w == 0 || h == 0 || w > kMaxDepthPixels / h;
}

std::string size_text(std::size_t w, std::size_t h) {
  return std::to_string(w) + " x " + std::to_string(h);
}

void check_image(const DepthImage& image, const char* who) {
  detail::require(image.width > 0 && image.height > 0 && !absurd_size(image.width, image.height),
                  who, ": image size ", image.width, " x ", image.height,
                  " must be positive and at most ", kMaxDepthPixels, " pixels");
  detail::require(image.data.size() == image.width * image.height, who, ": ", image.data.size(),
                  " depth values for ", image.width, " x ", image.height);
}

// ---- PNG ----------------------------------------------------------------------------------------

/// State shared with the libpng callbacks: plain data only (see the file comment).
struct PngContext {
  const unsigned char* data = nullptr;  // reader: the encoded bytes
  std::size_t size = 0;
  std::size_t pos = 0;
  std::string* out = nullptr;  // writer: the encoded bytes so far
  char error[256] = {};
  char warning[256] = {};
};

void png_error_cb(png_structp png, png_const_charp message) {
  auto* ctx = static_cast<PngContext*>(png_get_error_ptr(png));
  if (ctx->error[0] == '\0') std::snprintf(ctx->error, sizeof ctx->error, "%s", message);
  png_longjmp(png, 1);
}

void png_warning_cb(png_structp png, png_const_charp message) {
  auto* ctx = static_cast<PngContext*>(png_get_error_ptr(png));
  if (ctx->warning[0] == '\0') std::snprintf(ctx->warning, sizeof ctx->warning, "%s", message);
}

void png_read_cb(png_structp png, png_bytep dst, png_size_t n) {
  auto* ctx = static_cast<PngContext*>(png_get_io_ptr(png));
  if (n > ctx->size - ctx->pos) png_error(png, "truncated file");
  std::memcpy(dst, ctx->data + ctx->pos, n);
  ctx->pos += n;
}

void png_write_cb(png_structp png, png_bytep src, png_size_t n) {
  auto* ctx = static_cast<PngContext*>(png_get_io_ptr(png));
  bool failed = false;
  try {
    ctx->out->append(reinterpret_cast<const char*>(src), n);
  } catch (...) {
    failed = true;
  }
  if (failed) png_error(png, "out of memory");  // outside the handler: no live exception object
}

void png_flush_cb(png_structp) {}

// The setjmp steps: parameters only, nothing with a destructor.
bool png_step_info(png_structp png, png_infop info) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_info(png, info);
  return true;
}

bool png_step_transforms(png_structp png, png_infop info, bool swap) {
  if (setjmp(png_jmpbuf(png))) return false;
  if (swap) png_set_swap(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  return true;
}

bool png_step_rows(png_structp png, png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  // Extra compressed data after the image's rows, or garbage after the zlib stream, are
  // libpng's "benign" errors (warnings by default): errors here.
  png_set_benign_errors(png, 0);
  png_read_image(png, rows);
  png_read_end(png, nullptr);
  return true;
}

bool png_step_write(png_structp png, png_infop info, png_uint_32 w, png_uint_32 h, bool swap,
                    png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_set_IHDR(png, info, w, h, 16, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (swap) png_set_swap(png);
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  return true;
}

// libpng stops at the end of the image's zlib stream and skips any IDAT after it: the stream
// must end exactly with the last IDAT's data. "" or the problem.
std::string png_idat_trailing(std::string_view bytes) {
  z_stream z{};
  if (inflateInit(&z) != Z_OK) return "zlib could not start";
  bool ended = false;
  std::string problem;
  std::array<unsigned char, 16384> scratch{};
  for (std::size_t pos = 8; pos + 12 <= bytes.size() && problem.empty();) {
    const auto* p = reinterpret_cast<const unsigned char*>(bytes.data()) + pos;
    const std::size_t len = (std::size_t{p[0]} << 24) | (std::size_t{p[1]} << 16) |
                            (std::size_t{p[2]} << 8) | std::size_t{p[3]};
    if (len > bytes.size() - pos - 12) break;  // libpng has reported it already
    if (std::memcmp(p + 4, "IDAT", 4) == 0 && len > 0) {
      if (ended) {
        problem = "an IDAT after the end of the image's compressed stream";
        break;
      }
      z.next_in = const_cast<unsigned char*>(p + 8);
      z.avail_in = static_cast<uInt>(len);
      while (z.avail_in > 0) {
        z.next_out = scratch.data();
        z.avail_out = static_cast<uInt>(scratch.size());
        const int r = inflate(&z, Z_NO_FLUSH);
        if (r == Z_STREAM_END) {
          ended = true;
          if (z.avail_in > 0) problem = "data after the end of the image's compressed stream";
          break;
        }
        if (r != Z_OK) {
          problem = "corrupt compressed stream";
          break;
        }
      }
    }
    pos += 12 + len;
  }
  inflateEnd(&z);
  return problem;
}

struct PngReadGuard {
  png_structp png = nullptr;
  png_infop info = nullptr;
  PngReadGuard() = default;
  PngReadGuard(const PngReadGuard&) = delete;
  PngReadGuard& operator=(const PngReadGuard&) = delete;
  ~PngReadGuard() {
    if (png != nullptr) png_destroy_read_struct(&png, info != nullptr ? &info : nullptr, nullptr);
  }
};

struct PngWriteGuard {
  png_structp png = nullptr;
  png_infop info = nullptr;
  PngWriteGuard() = default;
  PngWriteGuard(const PngWriteGuard&) = delete;
  PngWriteGuard& operator=(const PngWriteGuard&) = delete;
  ~PngWriteGuard() {
    if (png != nullptr) png_destroy_write_struct(&png, info != nullptr ? &info : nullptr);
  }
};

std::string png_message(const PngContext& ctx, const char* fallback) {
  std::string m = ctx.error[0] != '\0' ? ctx.error : fallback;
  if (ctx.warning[0] != '\0') m += std::string(" (warning: ") + ctx.warning + ")";
  return one_line(m);
}

const char* png_colour_name(int colour_type) {
  switch (colour_type) {
    case PNG_COLOR_TYPE_GRAY:
      return "grey";
    case PNG_COLOR_TYPE_GRAY_ALPHA:
      return "grey + alpha";
    case PNG_COLOR_TYPE_RGB:
      return "RGB";
    case PNG_COLOR_TYPE_RGB_ALPHA:
      return "RGBA";
    case PNG_COLOR_TYPE_PALETTE:
      return "palette";
    default:
      return "unknown colour type";
  }
}

// ---- TIFF ---------------------------------------------------------------------------------------

/// State shared with the libtiff client procedures and message handlers.
struct TiffContext {
  const unsigned char* data = nullptr;  // reader: the encoded bytes
  std::size_t size = 0;
  std::string* out = nullptr;  // writer: the file so far
  std::uint64_t pos = 0;
  std::string errors;
  std::string warnings;
};

TiffContext& tiff_ctx(thandle_t h) {
  return *static_cast<TiffContext*>(h);
}

std::size_t tiff_file_size(const TiffContext& c) {
  return c.out != nullptr ? c.out->size() : c.size;
}

tmsize_t tiff_read(thandle_t h, void* dst, tmsize_t n) {
  TiffContext& c = tiff_ctx(h);
  const std::size_t size = tiff_file_size(c);
  if (n <= 0 || c.pos >= size) return 0;
  const std::size_t take =
      std::min(static_cast<std::size_t>(n), static_cast<std::size_t>(size - c.pos));
  const unsigned char* src =
      c.out != nullptr ? reinterpret_cast<const unsigned char*>(c.out->data()) : c.data;
  std::memcpy(dst, src + c.pos, take);
  c.pos += take;
  return static_cast<tmsize_t>(take);
}

tmsize_t tiff_write(thandle_t h, void* src, tmsize_t n) {
  TiffContext& c = tiff_ctx(h);
  if (c.out == nullptr || n < 0) return -1;  // the reader is read-only
  const auto len = static_cast<std::size_t>(n);
  try {
    if (c.pos + len > c.out->size()) c.out->resize(static_cast<std::size_t>(c.pos + len));
  } catch (...) {
    return -1;
  }
  std::memcpy(c.out->data() + c.pos, src, len);
  c.pos += len;
  return n;
}

toff_t tiff_seek(thandle_t h, toff_t off, int whence) {
  TiffContext& c = tiff_ctx(h);
  const std::uint64_t size = tiff_file_size(c);
  std::uint64_t base = 0;
  if (whence == SEEK_CUR) base = c.pos;
  if (whence == SEEK_END) base = size;
  // libtiff passes negative SEEK_CUR/SEEK_END offsets as wrapped unsigned values.
  const std::uint64_t target = base + off;
  if (target > (std::uint64_t{1} << 40)) return static_cast<toff_t>(-1);
  c.pos = target;
  return target;
}

int tiff_close(thandle_t) {
  return 0;
}
toff_t tiff_size(thandle_t h) {
  return tiff_file_size(tiff_ctx(h));
}
int tiff_map(thandle_t, void**, toff_t*) {
  return 0;
}
void tiff_unmap(thandle_t, void*, toff_t) {}

void tiff_append(std::string& to, const char* module, const char* fmt, va_list ap) {
  char buf[512];
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  try {
    if (to.size() < 2000) {
      if (!to.empty()) to += "; ";
      if (module != nullptr && module[0] != '\0') to += std::string(module) + ": ";
      to += buf;
    }
  } catch (...) {
  }
}

int tiff_error_handler(TIFF*, void* user, const char* module, const char* fmt, va_list ap) {
  tiff_append(static_cast<TiffContext*>(user)->errors, module, fmt, ap);
  return 1;  // handled: the global handler (stderr) is not called
}

int tiff_warning_handler(TIFF*, void* user, const char* module, const char* fmt, va_list ap) {
  tiff_append(static_cast<TiffContext*>(user)->warnings, module, fmt, ap);
  return 1;
}

/// Owns the open options and the TIFF handle.
class TiffHandle {
 public:
  TiffHandle(TiffContext& ctx, const std::string& name, const char* mode) {
    opts_ = TIFFOpenOptionsAlloc();
    if (opts_ == nullptr) return;
    TIFFOpenOptionsSetErrorHandlerExtR(opts_, tiff_error_handler, &ctx);
    TIFFOpenOptionsSetWarningHandlerExtR(opts_, tiff_warning_handler, &ctx);
    // No single libtiff allocation larger than the largest image we accept (plus slack).
    TIFFOpenOptionsSetMaxSingleMemAlloc(
        opts_, static_cast<tmsize_t>(kMaxDepthPixels * sizeof(std::uint16_t) + (1 << 20)));
    tif_ = TIFFClientOpenExt(name.c_str(), mode, &ctx, tiff_read, tiff_write, tiff_seek, tiff_close,
                             tiff_size, tiff_map, tiff_unmap, opts_);
  }
  TiffHandle(const TiffHandle&) = delete;
  TiffHandle& operator=(const TiffHandle&) = delete;
  ~TiffHandle() {
    if (tif_ != nullptr) TIFFClose(tif_);
    if (opts_ != nullptr) TIFFOpenOptionsFree(opts_);
  }
  TIFF* get() const { return tif_; }
  /// Closes the handle now (a writer flushes its directory here).
  void close() {
    if (tif_ != nullptr) TIFFClose(tif_);
    tif_ = nullptr;
  }

 private:
  TIFFOpenOptions* opts_ = nullptr;
  TIFF* tif_ = nullptr;
};

std::string tiff_message(const TiffContext& ctx) {
  std::string m;
  if (!ctx.errors.empty()) m += " (libtiff: " + ctx.errors + ")";
  if (!ctx.warnings.empty()) m += " (libtiff warning: " + ctx.warnings + ")";
  return one_line(m);
}

const char* sample_format_name(std::uint16_t sf) {
  switch (sf) {
    case SAMPLEFORMAT_UINT:
      return "unsigned integer";
    case SAMPLEFORMAT_INT:
      return "signed integer";
    case SAMPLEFORMAT_IEEEFP:
      return "floating point";
    default:
      return "unusual";
  }
}

}  // namespace

// ---- readers ------------------------------------------------------------------------------------

Result<DepthImage> parse_depth_png(std::string_view bytes, std::string_view source) {
  using R = Result<DepthImage>;
  const std::string src(source);
  if (bytes.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, 8) != 0) {
    return R::failure(src + ": not a PNG file (bad signature)");
  }
  PngContext ctx;
  ctx.data = reinterpret_cast<const unsigned char*>(bytes.data());
  ctx.size = bytes.size();
  PngReadGuard g;
  g.png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &ctx, png_error_cb, png_warning_cb);
  if (g.png == nullptr) return R::failure(src + ": libpng could not start (out of memory?)");
  g.info = png_create_info_struct(g.png);
  if (g.info == nullptr) return R::failure(src + ": libpng could not start (out of memory?)");
  png_set_read_fn(g.png, &ctx, png_read_cb);
  if (!png_step_info(g.png, g.info)) {
    return R::failure(src + ": bad PNG header: " + png_message(ctx, "libpng error"));
  }
  const png_uint_32 w = png_get_image_width(g.png, g.info);
  const png_uint_32 h = png_get_image_height(g.png, g.info);
  const int depth = png_get_bit_depth(g.png, g.info);
  const int colour = png_get_color_type(g.png, g.info);
  if (colour != PNG_COLOR_TYPE_GRAY || depth != 16) {
    return R::failure(src + ": PNG is " + std::to_string(depth) + "-bit " +
                      png_colour_name(colour) +
                      "; a depth image must be 16-bit single-channel grey");
  }
  if (absurd_size(w, h)) {
    return R::failure(src + ": absurd PNG size " + size_text(w, h));
  }
  // Deflate expands at most 1032:1: more pixel bytes than that cannot be in the file.
  if ((std::size_t{w} * 2 + 1) * h > kMaxDeflateRatio * bytes.size()) {
    return R::failure(src + ": absurd PNG size " + size_text(w, h) + " for a file of " +
                      std::to_string(bytes.size()) + " bytes");
  }
  if (!png_step_transforms(g.png, g.info, host_little_endian())) {
    return R::failure(src + ": " + png_message(ctx, "libpng error"));
  }
  if (png_get_rowbytes(g.png, g.info) != std::size_t{w} * 2) {
    return R::failure(src + ": unexpected PNG row size " +
                      std::to_string(png_get_rowbytes(g.png, g.info)) + " for width " +
                      std::to_string(w));
  }
  DepthImage image;
  image.width = w;
  image.height = h;
  image.data.assign(std::size_t{w} * h, 0);
  std::vector<png_bytep> rows(h);
  for (std::size_t v = 0; v < h; ++v) {
    rows[v] = reinterpret_cast<png_bytep>(image.data.data() + v * w);
  }
  if (!png_step_rows(g.png, rows.data())) {
    return R::failure(src + ": corrupt PNG data: " + png_message(ctx, "libpng error"));
  }
  if (const std::string trailing = png_idat_trailing(bytes); !trailing.empty()) {
    return R::failure(src + ": corrupt PNG data: " + trailing);
  }
  if (ctx.pos != ctx.size) {
    return R::failure(src + ": " + std::to_string(ctx.size - ctx.pos) +
                      " bytes after the PNG's IEND");
  }
  return R::success(std::move(image));
}

Result<DepthImage> parse_depth_tiff(std::string_view bytes, std::string_view source) {
  using R = Result<DepthImage>;
  const std::string src(source);
  TiffContext ctx;
  ctx.data = reinterpret_cast<const unsigned char*>(bytes.data());
  ctx.size = bytes.size();
  TiffHandle handle(ctx, src, "rm");
  TIFF* tif = handle.get();
  if (tif == nullptr) {
    return R::failure(src + ": not a readable TIFF" + tiff_message(ctx));
  }
  std::uint32_t w = 0;
  std::uint32_t h = 0;
  if (TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &w) != 1 ||
      TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &h) != 1) {
    return R::failure(src + ": TIFF without ImageWidth/ImageLength" + tiff_message(ctx));
  }
  std::uint16_t bps = 0;
  std::uint16_t spp = 0;
  std::uint16_t sf = 0;
  TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &bps);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &sf);
  if (spp != 1) {
    return R::failure(src + ": TIFF has " + std::to_string(spp) +
                      " samples per pixel; a depth image must have 1");
  }
  if (sf != SAMPLEFORMAT_UINT || bps != 16) {
    return R::failure(src + ": TIFF holds " + std::to_string(bps) + "-bit " +
                      sample_format_name(sf) +
                      " samples; a depth image must hold 16-bit unsigned integers");
  }
  std::uint16_t photometric = 0;
  if (TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photometric) == 1 &&
      photometric != PHOTOMETRIC_MINISBLACK) {
    return R::failure(src + ": TIFF photometric interpretation " + std::to_string(photometric) +
                      "; a depth image must be MinIsBlack (1)");
  }
  if (absurd_size(w, h)) {
    return R::failure(src + ": absurd TIFF size " + size_text(w, h));
  }
  // Where the codec bounds its expansion, the pixels must fit in the file's bytes: 1:1
  // uncompressed, 64:1 PackBits (2 bytes for 128), 1032:1 Deflate.
  std::uint16_t codec = COMPRESSION_NONE;
  TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &codec);
  const std::size_t ratio = codec == COMPRESSION_NONE       ? 1
                            : codec == COMPRESSION_PACKBITS ? 64
                            : (codec == COMPRESSION_ADOBE_DEFLATE || codec == COMPRESSION_DEFLATE)
                                ? kMaxDeflateRatio
                                : 0;
  if (ratio > 0 && std::size_t{w} * h * 2 > ratio * bytes.size()) {
    return R::failure(src + ": absurd TIFF size " + size_text(w, h) + " for a file of " +
                      std::to_string(bytes.size()) + " bytes");
  }
  DepthImage image;
  image.width = w;
  image.height = h;
  image.data.assign(std::size_t{w} * h, 0);
  if (TIFFIsTiled(tif) != 0) {
    std::uint32_t tw = 0;
    std::uint32_t th = 0;
    if (TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tw) != 1 ||
        TIFFGetField(tif, TIFFTAG_TILELENGTH, &th) != 1 || tw == 0 || th == 0 ||
        absurd_size(tw, th) || std::size_t{tw} * th > 4 * image.data.size() + 65536) {
      return R::failure(src + ": absurd TIFF tile size " + size_text(tw, th) + tiff_message(ctx));
    }
    const std::size_t tile_bytes = std::size_t{tw} * th * 2;
    if (TIFFTileSize(tif) != static_cast<tmsize_t>(tile_bytes)) {
      return R::failure(src + ": unexpected TIFF tile size " + std::to_string(TIFFTileSize(tif)) +
                        " bytes" + tiff_message(ctx));
    }
    std::vector<std::uint16_t> tile(std::size_t{tw} * th);
    for (std::uint32_t y0 = 0; y0 < h; y0 += th) {
      for (std::uint32_t x0 = 0; x0 < w; x0 += tw) {
        const std::uint32_t index = TIFFComputeTile(tif, x0, y0, 0, 0);
        const tmsize_t got =
            TIFFReadEncodedTile(tif, index, tile.data(), static_cast<tmsize_t>(tile_bytes));
        if (got != static_cast<tmsize_t>(tile_bytes)) {
          return R::failure(src + ": cannot decode TIFF tile " + std::to_string(index) +
                            tiff_message(ctx));
        }
        const std::uint32_t cols = std::min(tw, w - x0);
        const std::uint32_t nrows = std::min(th, h - y0);
        for (std::uint32_t r = 0; r < nrows; ++r) {
          std::copy_n(tile.data() + std::size_t{r} * tw, cols,
                      image.data.data() + (std::size_t{y0} + r) * w + x0);
        }
      }
    }
  } else {
    std::uint32_t rps = 0;
    TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rps);
    rps = std::clamp<std::uint32_t>(rps, 1, h);
    const std::uint32_t strips = (h - 1) / rps + 1;
    if (TIFFNumberOfStrips(tif) < strips) {
      return R::failure(src + ": TIFF has " + std::to_string(TIFFNumberOfStrips(tif)) +
                        " strips, " + std::to_string(strips) + " needed" + tiff_message(ctx));
    }
    if (TIFFScanlineSize(tif) != static_cast<tmsize_t>(std::size_t{w} * 2)) {
      return R::failure(src + ": unexpected TIFF scanline size " +
                        std::to_string(TIFFScanlineSize(tif)) + tiff_message(ctx));
    }
    for (std::uint32_t s = 0; s < strips; ++s) {
      const std::size_t row0 = std::size_t{s} * rps;
      const std::size_t nrows = std::min<std::size_t>(rps, h - row0);
      const auto want = static_cast<tmsize_t>(nrows * w * 2);
      const tmsize_t got = TIFFReadEncodedStrip(tif, s, image.data.data() + row0 * w, want);
      if (got != want) {
        return R::failure(src + ": cannot decode TIFF strip " + std::to_string(s) +
                          (got >= 0 ? " (short: " + std::to_string(got) + " of " +
                                          std::to_string(want) + " bytes)"
                                    : std::string()) +
                          tiff_message(ctx));
      }
    }
  }
  if (!ctx.errors.empty()) {
    return R::failure(src + ": TIFF decoding reported errors" + tiff_message(ctx));
  }
  return R::success(std::move(image));
}

Result<DepthImage> parse_depth_image(std::string_view bytes, std::string_view source) {
  if (bytes.substr(0, 8) == std::string_view("\x89PNG\r\n\x1a\n", 8)) {
    return parse_depth_png(bytes, source);
  }
  const std::string_view head = bytes.substr(0, 4);
  if (head == std::string_view("II*\0", 4) || head == std::string_view("MM\0*", 4) ||
      head == std::string_view("II+\0", 4) || head == std::string_view("MM\0+", 4)) {
    return parse_depth_tiff(bytes, source);
  }
  return Result<DepthImage>::failure(std::string(source) +
                                     ": neither a PNG nor a TIFF (unknown signature)");
}

Result<DepthImage> read_depth_image(const std::string& path) {
  auto bytes = read_text_file(path);
  if (!bytes) return Result<DepthImage>::failure(bytes.error());
  return parse_depth_image(bytes.value(), path);
}

// ---- writers ------------------------------------------------------------------------------------

Result<std::string> encode_depth_png(const DepthImage& image) {
  using R = Result<std::string>;
  check_image(image, "encode_depth_png");
  std::string out;
  PngContext ctx;
  ctx.out = &out;
  PngWriteGuard g;
  g.png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &ctx, png_error_cb, png_warning_cb);
  if (g.png == nullptr) return R::failure("libpng could not start (out of memory?)");
  g.info = png_create_info_struct(g.png);
  if (g.info == nullptr) return R::failure("libpng could not start (out of memory?)");
  png_set_write_fn(g.png, &ctx, png_write_cb, png_flush_cb);
  std::vector<png_bytep> rows(image.height);
  for (std::size_t v = 0; v < image.height; ++v) {
    // libpng transforms (the byte swap) work on its own copy of each row: the data stays intact.
    rows[v] = reinterpret_cast<png_bytep>(const_cast<std::uint16_t*>(image.data.data()) +
                                          v * image.width);
  }
  if (!png_step_write(g.png, g.info, static_cast<png_uint_32>(image.width),
                      static_cast<png_uint_32>(image.height), host_little_endian(), rows.data())) {
    return R::failure("PNG encoding failed: " + png_message(ctx, "libpng error"));
  }
  return R::success(std::move(out));
}

Result<std::string> encode_depth_tiff(const DepthImage& image, TiffCompression compression) {
  using R = Result<std::string>;
  check_image(image, "encode_depth_tiff");
  std::string out;
  TiffContext ctx;
  ctx.out = &out;
  TiffHandle handle(ctx, "depth.tiff", "w");
  TIFF* tif = handle.get();
  if (tif == nullptr) return R::failure("TIFF encoding failed" + tiff_message(ctx));
  const auto w = static_cast<std::uint32_t>(image.width);
  const auto h = static_cast<std::uint32_t>(image.height);
  const std::uint32_t rps = std::clamp<std::uint32_t>(8192 / (2 * w), 1, h);  // ~8 KiB strips
  int codec = COMPRESSION_NONE;
  if (compression == TiffCompression::packbits) codec = COMPRESSION_PACKBITS;
  if (compression == TiffCompression::deflate) codec = COMPRESSION_ADOBE_DEFLATE;
  bool ok = TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, w) == 1 &&
            TIFFSetField(tif, TIFFTAG_IMAGELENGTH, h) == 1 &&
            TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 16) == 1 &&
            TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 1) == 1 &&
            TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_UINT) == 1 &&
            TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK) == 1 &&
            TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG) == 1 &&
            TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, rps) == 1 &&
            TIFFSetField(tif, TIFFTAG_COMPRESSION, codec) == 1;
  if (ok && codec == COMPRESSION_ADOBE_DEFLATE) {
    ok = TIFFSetField(tif, TIFFTAG_PREDICTOR, PREDICTOR_HORIZONTAL) == 1;
  }
  // Codecs may modify the strip buffer in place (predictor, byte order): write from a copy.
  std::vector<std::uint16_t> strip;
  for (std::uint32_t s = 0; ok && s * std::size_t{rps} < h; ++s) {
    const std::size_t row0 = std::size_t{s} * rps;
    const std::size_t n = std::min<std::size_t>(rps, h - row0) * w;
    strip.assign(image.data.begin() + static_cast<std::ptrdiff_t>(row0 * w),
                 image.data.begin() + static_cast<std::ptrdiff_t>(row0 * w + n));
    ok = TIFFWriteEncodedStrip(tif, s, strip.data(), static_cast<tmsize_t>(n * 2)) >= 0;
  }
  ok = ok && TIFFWriteDirectory(tif) == 1;
  handle.close();
  if (!ok || !ctx.errors.empty()) return R::failure("TIFF encoding failed" + tiff_message(ctx));
  return R::success(std::move(out));
}

Status write_depth_png(const std::string& path, const DepthImage& image) {
  auto bytes = encode_depth_png(image);
  if (!bytes) return Status::failure(path + ": " + bytes.error());
  return write_text_file(path, bytes.value());
}

Status write_depth_tiff(const std::string& path, const DepthImage& image,
                        TiffCompression compression) {
  auto bytes = encode_depth_tiff(image, compression);
  if (!bytes) return Status::failure(path + ": " + bytes.error());
  return write_text_file(path, bytes.value());
}

// ---- deprojection -------------------------------------------------------------------------------

Result<PointCloud<double>> depth_cloud(const DepthImage& image, const CameraIntrinsics& intrinsics,
                                       std::string_view source) {
  using R = Result<PointCloud<double>>;
  const std::string src(source);
  if (image.width == 0 || image.height == 0 || image.data.size() != image.width * image.height) {
    return R::failure(src + ": empty or inconsistent depth image (" +
                      size_text(image.width, image.height) + ", " +
                      std::to_string(image.data.size()) + " values)");
  }
  PinholeIntrinsics<double> K = intrinsics.K;
  if (intrinsics.has_size) {
    if (K.width != image.width || K.height != image.height) {
      return R::failure(src + ": intrinsics for " + size_text(K.width, K.height) +
                        " but the depth image is " + size_text(image.width, image.height));
    }
  } else {
    K.width = image.width;
    K.height = image.height;
  }
  try {
    return R::success(deproject(image, K, intrinsics.depth_scale));
  } catch (const Error& e) {
    return R::failure(src + ": " + e.what());
  }
}

Result<PointCloud<double>> read_depth_cloud(const std::string& depth_path,
                                            const std::string& intrinsics_path) {
  using R = Result<PointCloud<double>>;
  auto image = read_depth_image(depth_path);
  if (!image) return R::failure(image.error());
  auto intrinsics = read_intrinsics(intrinsics_path);
  if (!intrinsics) return R::failure(intrinsics.error());
  return depth_cloud(image.value(), intrinsics.value(), depth_path + " with " + intrinsics_path);
}

}  // namespace scrubplan::io
