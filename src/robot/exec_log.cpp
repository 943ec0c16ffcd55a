// parse_exec_log / read_exec_log: see include/scrubplan/robot/simulator.hpp.
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "scrubplan/robot/simulator.hpp"

namespace scrubplan::robot {

namespace {

constexpr std::string_view kHeader = "t,mode,q1,q2,q3,q4,q5,q6,x,y,z,roll,pitch,yaw";
constexpr std::size_t kMaxLogBytes = std::size_t(1) << 30;

Status bad(std::string_view source, std::size_t line, const std::string& what) {
  return Status::failure(StatusCode::protocol,
                         std::string(source) + ":" + std::to_string(line) + ": " + what);
}

}  // namespace

Result<std::vector<ExecRecord>> parse_exec_log(std::string_view text, std::string_view source) {
  std::vector<ExecRecord> out;
  std::size_t pos = 0, line_no = 0;
  bool header = false;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty()) continue;
    if (!header) {
      if (line != kHeader)
        return bad(source, line_no, "expected the header " + std::string(kHeader));
      header = true;
      continue;
    }
    // 14 cells: t, mode, 12 numbers.
    std::array<std::string_view, 14> cells{};
    std::size_t n = 0, c0 = 0;
    while (n < cells.size()) {
      const std::size_t c = line.find(',', c0);
      cells[n++] = line.substr(c0, c == std::string_view::npos ? std::string_view::npos : c - c0);
      if (c == std::string_view::npos) break;
      c0 = c + 1;
      if (n == cells.size()) return bad(source, line_no, "more than 14 cells");
    }
    if (n != cells.size())
      return bad(source, line_no, "expected 14 cells, got " + std::to_string(n));
    std::array<double, 13> v{};
    for (std::size_t k = 0; k < 14; ++k) {
      if (k == 1) continue;
      const std::string cell(cells[k]);
      char* e = nullptr;
      errno = 0;
      const double x = std::strtod(cell.c_str(), &e);
      if (cell.empty() || e != cell.c_str() + cell.size() || errno == ERANGE || !std::isfinite(x))
        return bad(source, line_no,
                   "cell " + std::to_string(k + 1) + " '" + cell + "' is not a finite number");
      v[k == 0 ? 0 : k - 1] = x;
    }
    ExecRecord r;
    r.t = v[0];
    r.mode = std::string(cells[1]);
    for (int i = 0; i < 6; ++i) r.q[i] = v[std::size_t(1 + i)];
    r.base_T_flange = pose_from_xyz_rpy(v[7], v[8], v[9], v[10], v[11], v[12]);
    if (!out.empty() && r.t < out.back().t) return bad(source, line_no, "time goes backwards");
    out.push_back(std::move(r));
  }
  if (!header) return bad(source, line_no, "empty log (no header)");
  return out;
}

Result<std::vector<ExecRecord>> read_exec_log(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::failure(StatusCode::protocol, path + ": cannot open");
  in.seekg(0, std::ios::end);
  const auto size = in.tellg();
  if (size < 0 || std::size_t(size) > kMaxLogBytes)
    return Status::failure(StatusCode::protocol, path + ": unreadable or larger than 1 GiB");
  in.seekg(0);
  std::string text(std::size_t(size), '\0');
  in.read(text.data(), size);
  if (!in) return Status::failure(StatusCode::protocol, path + ": read failed");
  return parse_exec_log(text, path);
}

}  // namespace scrubplan::robot
