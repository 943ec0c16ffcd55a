// CSV readers and writers of scrubplan::io (see scrubplan/io/csv.hpp).
#include "scrubplan/io/csv.hpp"

#include <fcntl.h>
#include <limits.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include <system_error>
#include <vector>

namespace scrubplan::io {
namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) {
    s.remove_prefix(1);
  }
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

std::string where(std::string_view source, std::size_t line) {
  std::ostringstream os;
  os << source << ":" << line << ": ";
  return os.str();
}

void append_number(std::string& out, double v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out.append(buf.data(), r.ptr);
}

std::string errno_text(int e) {
  return std::strerror(e);
}

// Writes all of `text` to `fd` (restarting after signals and short writes); "" or the reason.
std::string write_all(int fd, std::string_view text) {
  const char* p = text.data();
  std::size_t left = text.size();
  while (left > 0) {
    const ::ssize_t n = ::write(fd, p, std::min<std::size_t>(left, std::size_t{1} << 30));
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno_text(errno);
    }
    if (n == 0) return "short write";
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  return {};
}

std::string parent_of(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

// Follows `path` through symbolic links (relative ones against the link's folder) to what is
// written: an existing file of any type (`st`, exists) or a new path (a dangling link's target).
std::string resolve_target(const std::string& path, std::string& target, struct stat& st,
                           bool& exists) {
  target = path;
  for (int hops = 0; hops < 40; ++hops) {
    if (::lstat(target.c_str(), &st) != 0) {
      if (errno != ENOENT) return "cannot open for writing (" + errno_text(errno) + ")";
      exists = false;
      return {};
    }
    if (!S_ISLNK(st.st_mode)) {
      exists = true;
      return {};
    }
    std::string link(PATH_MAX, '\0');
    const ::ssize_t n = ::readlink(target.c_str(), link.data(), link.size());
    if (n < 0 || static_cast<std::size_t>(n) >= link.size()) {
      return "cannot read the symbolic link " + target;
    }
    link.resize(static_cast<std::size_t>(n));
    target = link.front() == '/' ? link : parent_of(target) + "/" + link;
  }
  return "cannot open for writing (too many levels of symbolic links)";
}

// A device, FIFO or socket: opened and written as it is (no temporary, no rename).
Status write_in_place(const std::string& name, const std::string& target, std::string_view text) {
  const int fd = ::open(target.c_str(), O_WRONLY | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) {
    return Status::failure(name + ": cannot open for writing (" + errno_text(errno) +
                           "); not written");
  }
  std::string e = write_all(fd, text);
  if (::close(fd) != 0 && e.empty()) e = errno_text(errno);
  if (!e.empty()) return Status::failure(name + ": write failed (" + e + "); not written");
  return Status::success();
}

// The permission bits of a new file: 0666 less the umask (read without changing it where the
// kernel reports it, so that no other thread sees a changed umask).
mode_t new_file_mode() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("Umask:", 0) == 0) {
      return static_cast<mode_t>(0666 & ~std::stoul(line.substr(6), nullptr, 8));
    }
  }
  const mode_t mask = ::umask(022);
  ::umask(mask);
  return static_cast<mode_t>(0666 & ~mask);
}

// A regular file or a new path: a unique temporary beside it, written, flushed to the disk,
// given the old file's permissions (`mode`) or the umask default, then renamed over it. On any
// failure the temporary is removed and the old file is left as it was.
Status replace_file(const std::string& name, const std::string& target, std::string_view text,
                    std::optional<mode_t> mode) {
  const std::string kept = mode ? "; the old file is kept" : "; not written";
  const std::size_t slash = target.rfind('/');
  const std::string dir = parent_of(target);
  const std::string base = slash == std::string::npos ? target : target.substr(slash + 1);
  std::string tmp =
      (slash == std::string::npos ? std::string() : dir + "/") + "." + base + ".tmp.XXXXXX";
  const int fd = ::mkostemp(tmp.data(), O_CLOEXEC);
  if (fd < 0) {
    return Status::failure(name + ": cannot open for writing (cannot create a file in " + dir +
                           ": " + errno_text(errno) + ")" + kept);
  }
  std::string e = write_all(fd, text);
  if (e.empty() && ::fchmod(fd, mode ? *mode : new_file_mode()) != 0) e = errno_text(errno);
  if (e.empty() && ::fsync(fd) != 0) e = errno_text(errno);
  if (::close(fd) != 0 && e.empty()) e = errno_text(errno);
  if (e.empty() && ::rename(tmp.c_str(), target.c_str()) != 0) {
    e = "cannot rename the temporary file into place: " + errno_text(errno);
  }
  if (!e.empty()) {
    ::unlink(tmp.c_str());
    return Status::failure(name + ": write failed (" + e + ")" + kept);
  }
  // The rename itself on the disk (best effort: some file systems refuse fsync on a folder).
  if (const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return Status::success();
}

}  // namespace

Result<Eigen::Matrix3Xd> parse_points_csv(std::string_view text, std::string_view source) {
  using R = Result<Eigen::Matrix3Xd>;
  if (text.size() > kMaxTextFileBytes) {
    return R::failure(std::string(source) + ": file too large (" + std::to_string(text.size()) +
                      " bytes)");
  }
  if (text.substr(0, 3) == "\xEF\xBB\xBF") {
    text.remove_prefix(3);
  }
  std::vector<double> values;
  values.reserve(text.size() / 8);
  std::size_t line_no = 0;
  bool header_seen = false;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    const std::string_view raw = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    const std::string_view line = trim(raw);
    if (line.empty()) {
      continue;
    }
    if (!header_seen) {
      // The header: x,y,z (blanks around names allowed).
      std::array<std::string_view, 3> names{};
      std::size_t count = 0;
      std::size_t p = 0;
      bool good = true;
      while (p <= line.size()) {
        const std::size_t c = std::min(line.find(',', p), line.size());
        if (count < 3) {
          names[count] = trim(line.substr(p, c - p));
        }
        ++count;
        p = c + 1;
      }
      good = count == 3 && names[0] == "x" && names[1] == "y" && names[2] == "z";
      if (!good) {
        return R::failure(where(source, line_no) + "expected the header 'x,y,z', got '" +
                          std::string(line.substr(0, 80)) + "'");
      }
      header_seen = true;
      continue;
    }
    std::size_t field = 0;
    std::size_t p = 0;
    while (p <= line.size()) {
      const std::size_t c = std::min(line.find(',', p), line.size());
      const std::string_view cell = trim(line.substr(p, c - p));
      if (field >= 3) {
        return R::failure(where(source, line_no) + "more than 3 values in a row");
      }
      double v = 0.0;
      const char* first = cell.data();
      const char* last = cell.data() + cell.size();
      if (!cell.empty() && *first == '+') {
        ++first;
      }
      const auto r = std::from_chars(first, last, v);
      if (cell.empty() || r.ec != std::errc() || r.ptr != last) {
        return R::failure(where(source, line_no) + "'" + std::string(cell.substr(0, 40)) +
                          "' in column " + "xyz"[field] + " is not a number");
      }
      if (!std::isfinite(v)) {
        return R::failure(where(source, line_no) + "non-finite value '" + std::string(cell) +
                          "' in column " + "xyz"[field]);
      }
      values.push_back(v);
      ++field;
      p = c + 1;
    }
    if (field != 3) {
      return R::failure(where(source, line_no) + "expected 3 values (x,y,z), got " +
                        std::to_string(field));
    }
  }
  if (!header_seen) {
    return R::failure(std::string(source) + ": empty file (expected the header 'x,y,z')");
  }
  Eigen::Matrix3Xd points(3, static_cast<Eigen::Index>(values.size() / 3));
  std::copy(values.begin(), values.end(), points.data());
  return R::success(std::move(points));
}

Result<std::string> read_text_file(const std::string& path) {
  using R = Result<std::string>;
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    return R::failure(path + ": is a directory, not a file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return R::failure(path + ": cannot open for reading");
  }
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) {
    return R::failure(path + ": cannot read (not a regular file?)");
  }
  if (static_cast<std::size_t>(size) > kMaxTextFileBytes) {
    return R::failure(path + ": file too large (" + std::to_string(size) + " bytes, at most " +
                      std::to_string(kMaxTextFileBytes) + ")");
  }
  in.seekg(0, std::ios::beg);
  std::string text(static_cast<std::size_t>(size), '\0');
  if (!in.read(text.data(), size)) {
    return R::failure(path + ": read error");
  }
  return R::success(std::move(text));
}

Result<Eigen::Matrix3Xd> read_points_csv(const std::string& path) {
  auto text = read_text_file(path);
  if (!text) {
    return Result<Eigen::Matrix3Xd>::failure(text.error());
  }
  return parse_points_csv(text.value(), path);
}

Status write_text_file(const std::string& path, std::string_view text) {
  if (path.empty()) return Status::failure("empty output path; nothing written");
  if (path == "-") {
    std::fflush(stdout);
    if (const std::string e = write_all(STDOUT_FILENO, text); !e.empty()) {
      return Status::failure("-: cannot write to stdout (" + e + "); not written");
    }
    return Status::success();
  }
  std::string target;
  struct stat st {};
  bool exists = false;
  if (const std::string e = resolve_target(path, target, st, exists); !e.empty()) {
    return Status::failure(path + ": " + e + "; not written");
  }
  const std::string name = target == path ? path : path + " (-> " + target + ")";
  if (exists && S_ISDIR(st.st_mode)) {
    return Status::failure(name + ": is a directory; not written");
  }
  if (exists && !S_ISREG(st.st_mode)) return write_in_place(name, target, text);
  return replace_file(name, target, text,
                      exists ? std::optional<mode_t>(st.st_mode & 07777) : std::nullopt);
}

Status write_points_csv(const std::string& path, const Eigen::Matrix3Xd& points) {
  std::string out = "x,y,z\n";
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    for (int c = 0; c < 3; ++c) {
      append_number(out, points(c, i));
      out += c < 2 ? ',' : '\n';
    }
  }
  return write_text_file(path, out);
}

std::string format_samples_csv(const ArcLengthSampling<double, 3>& sampling) {
  std::string out = "s,u,x,y,z,tx,ty,tz\n";
  out.reserve(out.size() + sampling.samples.size() * 160);
  for (const auto& s : sampling.samples) {
    const std::array<double, 8> row{s.s,         s.u,           s.point.x(),   s.point.y(),
                                    s.point.z(), s.tangent.x(), s.tangent.y(), s.tangent.z()};
    for (std::size_t i = 0; i < row.size(); ++i) {
      append_number(out, row[i]);
      out += i + 1 < row.size() ? ',' : '\n';
    }
  }
  return out;
}

Status write_samples_csv(const std::string& path, const ArcLengthSampling<double, 3>& sampling) {
  return write_text_file(path, format_samples_csv(sampling));
}

}  // namespace scrubplan::io
