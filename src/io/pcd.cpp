// PCD v0.7 reader and writer of scrubplan::io (see scrubplan/io/pcd.hpp). LZF through liblzf.
#include "scrubplan/io/pcd.hpp"

#include <lzf.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <system_error>

#include "cloud_text.hpp"
#include "scrubplan/io/csv.hpp"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "scrubplan's PCD reader assumes a little-endian host (PCD binary data is little-endian)"
#endif

namespace scrubplan::io {
namespace {

using namespace cloud_text;  // NOLINT(google-build-using-namespace): private helpers

/// Largest COUNT of one field, and largest point record; both far beyond any real file, they
/// keep every size computation below 2^60.
constexpr std::size_t kMaxCount = std::size_t{1} << 20;
constexpr std::size_t kMaxPointStep = std::size_t{1} << 24;
/// An LZF back reference emits at most 264 bytes from 3 input bytes.
constexpr std::uint64_t kMaxLzfRatio = 88;
constexpr std::size_t kMaxLzfChunk = 264;

/// What the body reader needs beyond the public header: the roles of the fields.
struct Layout {
  PcdHeader header;
  std::size_t first_data_line = 0;
  /// Field indices of x y z and normal_x normal_y normal_z (-1 when absent).
  std::array<int, 6> role{{-1, -1, -1, -1, -1, -1}};
  bool has_normals() const { return role[3] >= 0; }
};

constexpr std::array<const char*, 6> kRoleNames{
    {"x", "y", "z", "normal_x", "normal_y", "normal_z"}};

// The FIELDS, SIZE, TYPE and COUNT lines as read (their values and line numbers; 0: absent).
struct FieldLines {
  std::vector<std::string_view> names, sizes, types, counts;
  std::size_t line_fields = 0, line_size = 0, line_type = 0, line_count = 0;
};

// The fields of the header (out.header.fields, point_step, out.role) from its field lines.
// nullopt, or the failure.
std::optional<Result<Layout>> parse_fields(std::string_view source, const FieldLines& lines,
                                           Layout& out) {
  using R = Result<Layout>;
  PcdHeader& h = out.header;
  const auto& [names, sizes, types, counts, line_fields, line_size, line_type, line_count] = lines;
  if (line_fields == 0) return R::failure(at(source) + "no FIELDS line");
  if (line_size == 0) return R::failure(at(source) + "no SIZE line");
  if (line_type == 0) return R::failure(at(source) + "no TYPE line");
  const std::size_t nf = names.size();
  const auto length_check = [&](const std::vector<std::string_view>& v, std::size_t ln,
                                const char* what) -> std::string {
    if (v.size() == nf) return {};
    return at_line(source, ln) + what + " has " + std::to_string(v.size()) + " values for " +
           std::to_string(nf) + " FIELDS";
  };
  for (const auto& e :
       {length_check(sizes, line_size, "SIZE"), length_check(types, line_type, "TYPE"),
        line_count ? length_check(counts, line_count, "COUNT") : std::string()}) {
    if (!e.empty()) return R::failure(e);
  }
  h.fields.resize(nf);
  std::size_t step = 0;
  for (std::size_t i = 0; i < nf; ++i) {
    PcdField& f = h.fields[i];
    f.name = std::string(names[i]);
    if (!parse_size(sizes[i], f.size) ||
        !(f.size == 1 || f.size == 2 || f.size == 4 || f.size == 8)) {
      return R::failure(at_line(source, line_size) + "SIZE '" + clip(sizes[i]) + "' of field " +
                        clip(f.name) + " is not 1, 2, 4 or 8");
    }
    if (types[i].size() != 1 || !(types[i][0] == 'F' || types[i][0] == 'I' || types[i][0] == 'U')) {
      return R::failure(at_line(source, line_type) + "unknown TYPE '" + clip(types[i]) +
                        "' of field " + clip(f.name) + " (expected F, I or U)");
    }
    f.type = types[i][0];
    if (f.type == 'F' && f.size != 4 && f.size != 8) {
      return R::failure(at_line(source, line_size) + "float field " + clip(f.name) + " has SIZE " +
                        std::to_string(f.size) + " (expected 4 or 8)");
    }
    if (line_count != 0) {
      if (!parse_size(counts[i], f.count) || f.count == 0 || f.count > kMaxCount) {
        return R::failure(at_line(source, line_count) + "COUNT '" + clip(counts[i]) +
                          "' of field " + clip(f.name) + " is not in 1.." +
                          std::to_string(kMaxCount));
      }
    }
    f.offset = step;
    step += f.size * f.count;
    if (step > kMaxPointStep) {
      return R::failure(at_line(source, line_fields) + "a point record exceeds " +
                        std::to_string(kMaxPointStep) + " bytes");
    }
    for (std::size_t r = 0; r < kRoleNames.size(); ++r) {
      if (f.name != kRoleNames[r]) continue;
      if (out.role[r] >= 0) {
        return R::failure(at_line(source, line_fields) + "field " + f.name + " appears twice");
      }
      if (f.type != 'F' || f.count != 1) {
        return R::failure(at_line(source, line_type) + "field " + f.name +
                          " must be TYPE F (SIZE 4 or 8) with COUNT 1, got TYPE " + f.type +
                          " COUNT " + std::to_string(f.count));
      }
      out.role[r] = static_cast<int>(i);
    }
  }
  h.point_step = step;
  for (std::size_t r = 0; r < 3; ++r) {
    if (out.role[r] < 0) {
      return R::failure(at_line(source, line_fields) + "no field " + kRoleNames[r] +
                        " (x, y and z are required)");
    }
  }
  if (out.role[3] < 0 || out.role[4] < 0 || out.role[5] < 0) {
    out.role[3] = out.role[4] = out.role[5] = -1;  // partial normals: skipped like any field
  }

  return std::nullopt;
}

Result<Layout> parse_header_impl(std::string_view bytes, std::string_view source) {
  using R = Result<Layout>;
  Layout out;
  PcdHeader& h = out.header;

  std::vector<std::string_view> tok;
  FieldLines lines;
  auto& [names, sizes, types, counts, line_fields, line_size, line_type, line_count] = lines;
  std::size_t line_dims = 0;
  bool seen_width = false, seen_height = false, seen_points = false, seen_view = false;
  bool seen_version = false, seen_data = false;
  std::size_t points = 0;
  std::size_t pos = bytes.substr(0, 3) == "\xEF\xBB\xBF" ? 3 : 0;  // a UTF-8 BOM
  std::size_t line_no = 0;
  while (pos < bytes.size() && !seen_data) {
    const std::size_t nl = bytes.find('\n', pos);
    const std::size_t end = nl == std::string_view::npos ? bytes.size() : nl;
    const std::string_view line = bytes.substr(pos, end - pos);
    pos = nl == std::string_view::npos ? bytes.size() : nl + 1;
    ++line_no;
    split_blanks(line, tok);
    if (tok.empty() || tok[0][0] == '#') continue;
    const std::string_view key = tok[0];
    const auto here = [&] { return at_line(source, line_no); };
    const auto once = [&](bool& seen) {
      const bool again = seen;
      seen = true;
      return again;
    };
    const auto values = std::vector<std::string_view>(tok.begin() + 1, tok.end());
    if (key == "VERSION") {
      if (once(seen_version)) return R::failure(here() + "second VERSION line");
      if (values.size() != 1) return R::failure(here() + "VERSION needs one value");
      h.version = std::string(values[0]);
    } else if (key == "FIELDS" || key == "COLUMNS") {
      if (line_fields != 0) return R::failure(here() + "second FIELDS line");
      if (values.empty()) return R::failure(here() + "FIELDS without names");
      names = values;
      line_fields = line_no;
    } else if (key == "SIZE" || key == "TYPE" || key == "COUNT") {
      auto& dst = key == "SIZE" ? sizes : key == "TYPE" ? types : counts;
      auto& ln = key == "SIZE" ? line_size : key == "TYPE" ? line_type : line_count;
      if (ln != 0) return R::failure(here() + "second " + std::string(key) + " line");
      dst = values;
      ln = line_no;
    } else if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS") {
      auto& seen = key == "WIDTH" ? seen_width : key == "HEIGHT" ? seen_height : seen_points;
      auto& dst = key == "WIDTH" ? h.width : key == "HEIGHT" ? h.height : points;
      if (once(seen)) return R::failure(here() + "second " + std::string(key) + " line");
      if (values.size() != 1 || !parse_size(values[0], dst)) {
        return R::failure(here() + std::string(key) + " needs one unsigned integer, got '" +
                          clip(line) + "'");
      }
      if (dst > kMaxPcdPoints) {
        return R::failure(here() + std::string(key) + " " + std::to_string(dst) +
                          " exceeds the maximum of " + std::to_string(kMaxPcdPoints) + " points");
      }
      line_dims = line_no;
    } else if (key == "VIEWPOINT") {
      if (once(seen_view)) return R::failure(here() + "second VIEWPOINT line");
      std::array<double, 7> v{};
      bool good = values.size() == 7;
      for (std::size_t i = 0; good && i < 7; ++i) {
        good = parse_real(values[i], v[i]) && std::isfinite(v[i]);
      }
      if (!good) {
        return R::failure(here() + "VIEWPOINT needs 7 finite numbers (tx ty tz qw qx qy qz)");
      }
      h.viewpoint.origin = Eigen::Vector3d(v[0], v[1], v[2]);
      h.viewpoint.orientation = Eigen::Quaterniond(v[3], v[4], v[5], v[6]);
    } else if (key == "DATA") {
      if (values.size() != 1) return R::failure(here() + "DATA needs one value");
      if (values[0] == "ascii") {
        h.encoding = PcdEncoding::ascii;
      } else if (values[0] == "binary") {
        h.encoding = PcdEncoding::binary;
      } else if (values[0] == "binary_compressed") {
        h.encoding = PcdEncoding::binary_compressed;
      } else {
        return R::failure(here() + "unknown DATA '" + clip(values[0]) +
                          "' (expected ascii, binary or binary_compressed)");
      }
      seen_data = true;
    } else {
      return R::failure(here() + "unknown header line '" + clip(line) + "'");
    }
  }
  if (!seen_data) {
    return R::failure(at(source) +
                      (line_no == 0 ? "empty file" : "no DATA line (truncated header?)"));
  }
  h.data_offset = pos;
  out.first_data_line = line_no + 1;

  if (auto e = parse_fields(source, lines, out)) return std::move(*e);

  // Dimensions.
  if (!seen_width && !seen_height) {
    if (!seen_points) return R::failure(at(source) + "neither WIDTH nor POINTS given");
    h.width = points;
    h.height = 1;
  } else if (!seen_width) {
    return R::failure(at_line(source, line_dims) + "HEIGHT given without WIDTH");
  } else if (!seen_height) {
    h.height = 1;
  }
  const std::uint64_t wh = std::uint64_t{h.width} * std::uint64_t{h.height};  // both <= 2^28
  if (wh > kMaxPcdPoints) {
    return R::failure(at(source) + "WIDTH " + std::to_string(h.width) + " x HEIGHT " +
                      std::to_string(h.height) + " exceeds the maximum of " +
                      std::to_string(kMaxPcdPoints) + " points");
  }
  if (!seen_points) points = static_cast<std::size_t>(wh);
  if (points != wh) {
    return R::failure(at(source) + "POINTS " + std::to_string(points) + " != WIDTH " +
                      std::to_string(h.width) + " x HEIGHT " + std::to_string(h.height));
  }
  h.points = points;
  return R::success(std::move(out));
}

/// Reads one float field element (F4 or F8) at p.
inline double load_real(const unsigned char* p, std::size_t size) {
  if (size == 4) {
    float f;
    std::memcpy(&f, p, 4);
    return static_cast<double>(f);
  }
  double d;
  std::memcpy(&d, p, 8);
  return d;
}

/// Fills cloud (points, normals) from per-role streams: element i of role r is at
/// base[r] + i * stride[r], of size size[r].
void gather(PointCloud<double>& cloud, const std::array<const unsigned char*, 6>& base,
            const std::array<std::size_t, 6>& stride, const std::array<std::size_t, 6>& size,
            bool normals) {
  const std::size_t n = cloud.points.size();
  const bool all_f4 = size[0] == 4 && size[1] == 4 && size[2] == 4;
  if (all_f4) {
    const unsigned char* px = base[0];
    const unsigned char* py = base[1];
    const unsigned char* pz = base[2];
    const std::size_t sx = stride[0], sy = stride[1], sz = stride[2];
    for (std::size_t i = 0; i < n; ++i) {
      float x, y, z;
      std::memcpy(&x, px + i * sx, 4);
      std::memcpy(&y, py + i * sy, 4);
      std::memcpy(&z, pz + i * sz, 4);
      cloud.points[i] = Eigen::Vector3d(x, y, z);
    }
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      cloud.points[i] = Eigen::Vector3d(load_real(base[0] + i * stride[0], size[0]),
                                        load_real(base[1] + i * stride[1], size[1]),
                                        load_real(base[2] + i * stride[2], size[2]));
    }
  }
  if (normals) {
    for (std::size_t i = 0; i < n; ++i) {
      cloud.normals[i] = Eigen::Vector3d(load_real(base[3] + i * stride[3], size[3]),
                                         load_real(base[4] + i * stride[4], size[4]),
                                         load_real(base[5] + i * stride[5], size[5]));
    }
  }
}

Result<PointCloud<double>> parse_ascii(std::string_view bytes, std::string_view source,
                                       const Layout& layout, PointCloud<double>& cloud) {
  using R = Result<PointCloud<double>>;
  const PcdHeader& h = layout.header;
  // Per-token roles: 0..5 = x y z nx ny nz, -1 = skipped (still checked to be a number).
  std::vector<int> role;
  std::vector<unsigned char> is_f4;
  for (std::size_t f = 0; f < h.fields.size(); ++f) {
    int r = -1;
    for (int k = 0; k < 6; ++k) {
      if (layout.role[static_cast<std::size_t>(k)] == static_cast<int>(f)) r = k;
    }
    for (std::size_t c = 0; c < h.fields[f].count; ++c) {
      role.push_back(r);
      is_f4.push_back(h.fields[f].size == 4 ? 1 : 0);
    }
  }
  const std::size_t ntok = role.size();
  const std::string_view data = bytes.substr(h.data_offset);
  // Each row holds ntok numbers, each at least one character and a separator.
  if (h.points > 0 && (data.size() + 1) / 2 / ntok < h.points) {
    return R::failure(at(source) + "ascii data too short for " + std::to_string(h.points) +
                      " points of " + std::to_string(ntok) + " values (truncated?)");
  }
  cloud.points.resize(h.points);
  if (layout.has_normals()) cloud.normals.resize(h.points);
  std::size_t pos = 0;
  std::size_t line_no = layout.first_data_line - 1;
  std::size_t row = 0;
  std::array<double, 6> v{};
  while (pos < data.size()) {
    const std::size_t nl = data.find('\n', pos);
    const std::size_t end = nl == std::string_view::npos ? data.size() : nl;
    const std::string_view line = data.substr(pos, end - pos);
    pos = nl == std::string_view::npos ? data.size() : nl + 1;
    ++line_no;
    std::size_t i = 0;
    std::size_t t = 0;
    while (true) {
      while (i < line.size() && is_blank(line[i])) ++i;
      if (i == line.size()) break;
      const std::size_t b = i;
      while (i < line.size() && !is_blank(line[i])) ++i;
      const std::string_view cell = line.substr(b, i - b);
      if (t == 0 && row == h.points) {
        return R::failure(at_line(source, line_no) + "more rows than POINTS " +
                          std::to_string(h.points));
      }
      if (t >= ntok) {
        return R::failure(at_line(source, line_no) + "more than " + std::to_string(ntok) +
                          " values in a row");
      }
      bool good;
      const int r = role[t];
      if (r >= 0 && is_f4[t]) {
        float f = 0.0F;
        good = parse_real(cell, f);
        v[static_cast<std::size_t>(r)] = static_cast<double>(f);
      } else {
        double d = 0.0;
        good = parse_real(cell, d);
        if (r >= 0) v[static_cast<std::size_t>(r)] = d;
      }
      if (!good) {
        return R::failure(at_line(source, line_no) + "'" + clip(cell) + "' (value " +
                          std::to_string(t + 1) + ") is not a number");
      }
      ++t;
    }
    if (t == 0) continue;  // blank line
    if (t != ntok) {
      return R::failure(at_line(source, line_no) + "expected " + std::to_string(ntok) +
                        " values, got " + std::to_string(t));
    }
    cloud.points[row] = Eigen::Vector3d(v[0], v[1], v[2]);
    if (layout.has_normals()) cloud.normals[row] = Eigen::Vector3d(v[3], v[4], v[5]);
    ++row;
  }
  if (row != h.points) {
    return R::failure(at(source) + "ascii data has " + std::to_string(row) + " rows, POINTS says " +
                      std::to_string(h.points) + " (truncated?)");
  }
  return R::success(std::move(cloud));
}

std::uint32_t load_u32(const char* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}

// ---- writing ---------------------------------------------------------------------------------

}  // namespace

const char* to_string(PcdEncoding encoding) {
  switch (encoding) {
    case PcdEncoding::ascii:
      return "ascii";
    case PcdEncoding::binary:
      return "binary";
    case PcdEncoding::binary_compressed:
      return "binary_compressed";
  }
  return "?";
}

Result<PcdHeader> parse_pcd_header(std::string_view bytes, std::string_view source) {
  auto layout = parse_header_impl(bytes, source);
  if (!layout) return Result<PcdHeader>::failure(layout.error());
  return Result<PcdHeader>::success(std::move(layout).value().header);
}

Result<PointCloud<double>> parse_pcd(std::string_view bytes, std::string_view source,
                                     PcdHeader* header) {
  using R = Result<PointCloud<double>>;
  auto parsed = parse_header_impl(bytes, source);
  if (!parsed) return R::failure(parsed.error());
  const Layout& layout = parsed.value();
  const PcdHeader& h = layout.header;
  const std::size_t n = h.points;
  const bool normals = layout.has_normals();
  PointCloud<double> cloud;
  cloud.width = h.width;
  cloud.height = h.height;

  const std::uint64_t data_bytes = std::uint64_t{n} * h.point_step;  // <= 2^52
  const std::string_view data = bytes.substr(h.data_offset);
  std::array<const unsigned char*, 6> base{};
  std::array<std::size_t, 6> stride{};
  std::array<std::size_t, 6> size{};
  const int nroles = normals ? 6 : 3;

  if (h.encoding == PcdEncoding::ascii) {
    auto r = parse_ascii(bytes, source, layout, cloud);
    if (r && header != nullptr) *header = h;
    return r;
  }
  if (h.encoding == PcdEncoding::binary) {
    if (data.size() < data_bytes) {
      return R::failure(at(source) + "binary data has " + std::to_string(data.size()) +
                        " bytes, expected " + std::to_string(data_bytes) + " (" +
                        std::to_string(n) + " points of " + std::to_string(h.point_step) +
                        " bytes; truncated?)");
    }
    const auto* p = reinterpret_cast<const unsigned char*>(data.data());
    for (int r = 0; r < nroles; ++r) {
      const PcdField& f =
          h.fields[static_cast<std::size_t>(layout.role[static_cast<std::size_t>(r)])];
      base[static_cast<std::size_t>(r)] = p + f.offset;
      stride[static_cast<std::size_t>(r)] = h.point_step;
      size[static_cast<std::size_t>(r)] = f.size;
    }
    cloud.points.resize(n);
    if (normals) cloud.normals.resize(n);
    if (n > 0) gather(cloud, base, stride, size, normals);
    if (header != nullptr) *header = h;
    return R::success(std::move(cloud));
  }

  // binary_compressed
  if (data.size() < 8) {
    return R::failure(at(source) + "binary_compressed data has " + std::to_string(data.size()) +
                      " bytes, less than its 8-byte size header (truncated?)");
  }
  const std::uint32_t csize = load_u32(data.data());
  const std::uint32_t usize = load_u32(data.data() + 4);
  if (csize > data.size() - 8) {
    return R::failure(at(source) + "compressed size " + std::to_string(csize) + " exceeds the " +
                      std::to_string(data.size() - 8) + " bytes after the header (truncated?)");
  }
  if (usize > kMaxPcdLzfBytes) {
    return R::failure(at(source) + "uncompressed size " + std::to_string(usize) +
                      " exceeds the maximum of " + std::to_string(kMaxPcdLzfBytes) + " bytes");
  }
  if (usize != data_bytes) {
    return R::failure(at(source) + "uncompressed size " + std::to_string(usize) +
                      " != " + std::to_string(data_bytes) + " expected for " + std::to_string(n) +
                      " points of " + std::to_string(h.point_step) + " bytes");
  }
  // Field-major: field f occupies n · size · count bytes starting at n · offset. Only the
  // prefix up to the end of the last field we return is decoded: liblzf stops with E2BIG, before
  // writing, at the first chunk that would pass the end of the output buffer, and a chunk is at
  // most kMaxLzfChunk bytes, so with that margin every byte of the prefix has been written.
  std::size_t needed = 0;
  for (int r = 0; r < nroles; ++r) {
    const PcdField& f =
        h.fields[static_cast<std::size_t>(layout.role[static_cast<std::size_t>(r)])];
    needed = std::max(needed, n * (f.offset + f.size));
  }
  std::unique_ptr<unsigned char[]> buffer;
  if (usize > 0) {
    if (std::uint64_t{usize} > kMaxLzfRatio * csize) {
      return R::failure(at(source) + "uncompressed size " + std::to_string(usize) +
                        " cannot come from " + std::to_string(csize) + " bytes of LZF data");
    }
    const bool partial = needed + kMaxLzfChunk < usize;
    const auto out_len = static_cast<unsigned int>(partial ? needed + kMaxLzfChunk : usize);
    buffer.reset(new unsigned char[out_len]);
    errno = 0;
    const unsigned int got = lzf_decompress(data.data() + 8, csize, buffer.get(), out_len);
    const bool good = partial ? (got == 0 && errno == E2BIG) : got == usize;
    if (!good) {
      return R::failure(at(source) + "corrupt LZF data (" +
                        (got == 0 ? std::string("decoding failed")
                                  : "decompressed " + std::to_string(got) + " of " +
                                        std::to_string(usize) + " bytes") +
                        ")");
    }
  }
  for (int r = 0; r < nroles; ++r) {
    const PcdField& f =
        h.fields[static_cast<std::size_t>(layout.role[static_cast<std::size_t>(r)])];
    base[static_cast<std::size_t>(r)] = buffer.get() + n * f.offset;
    stride[static_cast<std::size_t>(r)] = f.size;
    size[static_cast<std::size_t>(r)] = f.size;
  }
  cloud.points.resize(n);
  if (normals) cloud.normals.resize(n);
  if (n > 0) gather(cloud, base, stride, size, normals);
  if (header != nullptr) *header = h;
  return R::success(std::move(cloud));
}

Result<PointCloud<double>> read_pcd(const std::string& path, PcdHeader* header) {
  auto bytes = read_text_file(path);
  if (!bytes) return Result<PointCloud<double>>::failure(bytes.error());
  return parse_pcd(bytes.value(), path, header);
}

std::string format_pcd(const PointCloud<double>& cloud, PcdEncoding encoding,
                       const PcdWriteOptions& options) {
  cloud.check();
  const std::size_t n = cloud.size();
  detail::require(n <= kMaxPcdPoints, "format_pcd: ", n, " points exceed the maximum of ",
                  kMaxPcdPoints);
  const bool normals = cloud.has_normals();
  const std::size_t nv = normals ? 6 : 3;
  const bool f8 = options.double_precision;
  const std::size_t es = f8 ? 8 : 4;
  const std::size_t step = nv * es;

  std::string out = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z";
  if (normals) out += " normal_x normal_y normal_z";
  out += "\nSIZE";
  for (std::size_t i = 0; i < nv; ++i) out += f8 ? " 8" : " 4";
  out += "\nTYPE";
  for (std::size_t i = 0; i < nv; ++i) out += " F";
  out += "\nCOUNT";
  for (std::size_t i = 0; i < nv; ++i) out += " 1";
  out += "\nWIDTH " + std::to_string(cloud.width) + "\nHEIGHT " + std::to_string(cloud.height) +
         "\nVIEWPOINT";
  const auto& vp = options.viewpoint;
  for (const double v : {vp.origin.x(), vp.origin.y(), vp.origin.z(), vp.orientation.w(),
                         vp.orientation.x(), vp.orientation.y(), vp.orientation.z()}) {
    out += ' ';
    append_real(out, v);
  }
  out += "\nPOINTS " + std::to_string(n) + "\nDATA " + to_string(encoding) + "\n";

  const auto value = [&](std::size_t i, std::size_t k) {
    return k < 3 ? cloud.points[i][static_cast<Eigen::Index>(k)]
                 : cloud.normals[i][static_cast<Eigen::Index>(k - 3)];
  };
  const auto store = [&](char* p, double v) {
    if (f8) {
      std::memcpy(p, &v, 8);
    } else {
      const float f = to_float(v);
      std::memcpy(p, &f, 4);
    }
  };

  if (encoding == PcdEncoding::ascii) {
    out.reserve(out.size() + n * nv * (f8 ? 20 : 12));
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < nv; ++k) {
        if (f8) {
          append_real(out, value(i, k));
        } else {
          append_real(out, to_float(value(i, k)));
        }
        out += k + 1 < nv ? ' ' : '\n';
      }
    }
    return out;
  }
  if (encoding == PcdEncoding::binary) {
    const std::size_t head = out.size();
    out.resize(head + n * step);
    char* p = out.data() + head;
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < nv; ++k) store(p + i * step + k * es, value(i, k));
    }
    return out;
  }
  // binary_compressed: field-major payload, LZF.
  const std::uint64_t usize64 = std::uint64_t{n} * step;
  detail::require(usize64 <= std::numeric_limits<std::uint32_t>::max(), "format_pcd: ", n,
                  " points are too many for binary_compressed (", usize64, " bytes > 2^32)");
  const auto usize = static_cast<std::uint32_t>(usize64);
  std::unique_ptr<char[]> raw(new char[std::max<std::size_t>(usize, 1)]);
  for (std::size_t k = 0; k < nv; ++k) {
    char* p = raw.get() + k * n * es;
    for (std::size_t i = 0; i < n; ++i) store(p + i * es, value(i, k));
  }
  const std::size_t cap = std::size_t{usize} + usize / 16 + 64;
  std::unique_ptr<char[]> packed(new char[cap]);
  std::uint32_t csize = 0;
  if (usize > 0) {
    csize = lzf_compress(raw.get(), usize, packed.get(), static_cast<unsigned int>(cap));
    detail::require(csize > 0, "format_pcd: lzf_compress failed on ", usize, " bytes");
  }
  const std::size_t head = out.size();
  out.resize(head + 8 + csize);
  std::memcpy(out.data() + head, &csize, 4);
  std::memcpy(out.data() + head + 4, &usize, 4);
  if (csize > 0) std::memcpy(out.data() + head + 8, packed.get(), csize);
  return out;
}

Status write_pcd(const std::string& path, const PointCloud<double>& cloud, PcdEncoding encoding,
                 const PcdWriteOptions& options) {
  return write_text_file(path, format_pcd(cloud, encoding, options));
}

}  // namespace scrubplan::io
