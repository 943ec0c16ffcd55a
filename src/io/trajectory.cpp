// traj.csv and traj.json of scrubplan::io (see scrubplan/io/trajectory.hpp).
#include "scrubplan/io/trajectory.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <nlohmann/json.hpp>

#include "scrubplan/io/csv.hpp"

namespace scrubplan::io {
namespace {

constexpr const char* kHeader = "line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz";
constexpr std::size_t kColumns = 15;

void append_number(std::string& out, double v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out.append(buf.data(), r.ptr);
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

nlohmann::json vec(const Eigen::Vector3d& v) {
  return nlohmann::json::array({v.x(), v.y(), v.z()});
}

}  // namespace

std::vector<TrajectoryRow> trajectory_rows(const Plan<double>& plan) {
  std::vector<TrajectoryRow> rows;
  rows.reserve(plan.samples());
  for (std::size_t i = 0; i < plan.frames.size(); ++i) {
    const auto& smp = plan.lines.lines[i].samples.samples;
    const auto& fr = plan.frames[i].samples;
    for (std::size_t k = 0; k < fr.size(); ++k) {
      if (!fr[k].has_pose) continue;
      rows.push_back(
          {i, k, smp[k].s, fr[k].point, fr[k].normal, fr[k].tool_rpy, fr[k].flange_position()});
    }
  }
  return rows;
}

std::string format_trajectory_csv(const std::vector<TrajectoryRow>& rows) {
  std::string out = std::string(kHeader) + "\n";
  out.reserve(out.size() + rows.size() * 260);
  for (const auto& r : rows) {
    out += std::to_string(r.line);
    out += ',';
    out += std::to_string(r.index);
    const std::array<double, 13> v{
        r.s,       r.point.x(), r.point.y(), r.point.z(),  r.normal.x(), r.normal.y(), r.normal.z(),
        r.rpy.x(), r.rpy.y(),   r.rpy.z(),   r.flange.x(), r.flange.y(), r.flange.z()};
    for (double x : v) {
      out += ',';
      append_number(out, x);
    }
    out += '\n';
  }
  return out;
}

Status write_trajectory_csv(const std::string& path, const Plan<double>& plan) {
  return write_text_file(path, format_trajectory_csv(trajectory_rows(plan)));
}

Result<std::vector<TrajectoryRow>> parse_trajectory_csv(std::string_view text,
                                                        std::string_view source) {
  using R = Result<std::vector<TrajectoryRow>>;
  std::vector<TrajectoryRow> rows;
  std::size_t pos = 0, line_no = 0;
  bool header = false;
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    const std::string_view line = trim(text.substr(pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (line.empty()) continue;
    const std::string at = std::string(source) + ":" + std::to_string(line_no) + ": ";
    if (!header) {
      if (line != kHeader) {
        return R::failure(at + "expected the header '" + kHeader + "', got '" +
                          std::string(line.substr(0, 100)) + "'");
      }
      header = true;
      continue;
    }
    std::array<double, kColumns> v{};
    std::size_t count = 0, p = 0;
    while (p <= line.size()) {
      const std::size_t c = std::min(line.find(',', p), line.size());
      const std::string_view cell = trim(line.substr(p, c - p));
      p = c + 1;
      if (count >= kColumns) {
        ++count;
        break;
      }
      const auto r = std::from_chars(cell.data(), cell.data() + cell.size(), v[count]);
      if (r.ec != std::errc() || r.ptr != cell.data() + cell.size() || !std::isfinite(v[count])) {
        return R::failure(at + "column " + std::to_string(count + 1) +
                          " is not a finite number: '" + std::string(cell.substr(0, 40)) + "'");
      }
      ++count;
    }
    if (count != kColumns) {
      return R::failure(at + "expected " + std::to_string(kColumns) + " columns, got " +
                        (count > kColumns ? "more" : std::to_string(count)));
    }
    if (v[0] < 0 || v[1] < 0 || v[0] != std::floor(v[0]) || v[1] != std::floor(v[1]) ||
        v[0] > 1e9 || v[1] > 1e9) {
      return R::failure(at + "line and index must be non-negative integers");
    }
    rows.push_back({static_cast<std::size_t>(v[0]), static_cast<std::size_t>(v[1]), v[2],
                    Eigen::Vector3d(v[3], v[4], v[5]), Eigen::Vector3d(v[6], v[7], v[8]),
                    Eigen::Vector3d(v[9], v[10], v[11]), Eigen::Vector3d(v[12], v[13], v[14])});
  }
  if (!header) return R::failure(std::string(source) + ": empty file (no header)");
  return R::success(std::move(rows));
}

std::vector<SetpointRow> setpoint_rows(const JointTrajectory<double>& trajectory,
                                       const Pose3d& flange_T_tool) {
  std::vector<SetpointRow> rows;
  rows.reserve(trajectory.setpoints.size());
  for (const auto& sp : trajectory.setpoints) {
    const Pose3d base_T_tool = sp.base_T_flange * flange_T_tool;
    SetpointRow r;
    r.pose = {sp.line,
              sp.index,
              sp.sigma,
              base_T_tool.translation(),
              -base_T_tool.linear().col(2),
              rotation_to_rpy(Eigen::Matrix3d(base_T_tool.linear())),
              sp.base_T_flange.translation()};
    r.t = sp.t;
    r.phase = sp.phase;
    r.press = sp.press;
    r.q = sp.q;
    rows.push_back(std::move(r));
  }
  return rows;
}

std::string format_setpoint_csv(const std::vector<SetpointRow>& rows) {
  const Eigen::Index n = rows.empty() ? 6 : rows.front().q.size();
  std::string out = std::string(kHeader) + ",t,phase,press";
  for (Eigen::Index j = 0; j < n; ++j) out += ",q" + std::to_string(j + 1);
  out += '\n';
  out.reserve(out.size() + rows.size() * (300 + 24 * std::size_t(n)));
  for (const auto& r : rows) {
    detail::require(r.q.size() == n, "format_setpoint_csv: rows with ", r.q.size(), " and ", n,
                    " joints");
    std::string line = format_trajectory_csv({r.pose});
    line.erase(0, line.find('\n') + 1);  // the row without the header
    line.pop_back();
    out += line;
    out += ',';
    append_number(out, r.t);
    out += ',';
    out += to_string(r.phase);
    out += ',';
    append_number(out, r.press);
    for (Eigen::Index j = 0; j < n; ++j) {
      out += ',';
      append_number(out, r.q[j]);
    }
    out += '\n';
  }
  return out;
}

Result<std::vector<SetpointRow>> parse_setpoint_csv(std::string_view text,
                                                    std::string_view source) {
  using R = Result<std::vector<SetpointRow>>;
  std::vector<SetpointRow> rows;
  std::size_t pos = 0, line_no = 0;
  std::size_t joints = 0;
  const std::string prefix = std::string(kHeader) + ",t,phase,press";
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    const std::string_view line = trim(text.substr(pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (line.empty()) continue;
    const std::string at = std::string(source) + ":" + std::to_string(line_no) + ": ";
    if (joints == 0) {
      std::string expect = prefix;
      bool ok = line.substr(0, prefix.size()) == prefix;
      std::size_t n = 0;
      if (ok) {
        while (expect.size() < line.size() && n < 64) expect += ",q" + std::to_string(++n);
        ok = n > 0 && line == expect;
      }
      if (!ok) {
        return R::failure(at + "expected the header '" + prefix + ",q1,…,qN', got '" +
                          std::string(line.substr(0, 120)) + "'");
      }
      joints = n;
      continue;
    }
    // Split: 15 pose columns, t, phase, press, q1..qN.
    std::vector<std::string_view> cells;
    std::size_t p = 0;
    while (p <= line.size() && cells.size() <= kColumns + 3 + joints) {
      const std::size_t c = std::min(line.find(',', p), line.size());
      cells.push_back(trim(line.substr(p, c - p)));
      p = c + 1;
    }
    if (cells.size() != kColumns + 3 + joints) {
      return R::failure(
          at + "expected " + std::to_string(kColumns + 3 + joints) + " columns, got " +
          (cells.size() > kColumns + 3 + joints ? "more" : std::to_string(cells.size())));
    }
    std::string pose_row;
    for (std::size_t k = 0; k < kColumns; ++k) {
      if (k) pose_row += ',';
      pose_row += cells[k];
    }
    auto pose = parse_trajectory_csv(std::string(kHeader) + "\n" + pose_row, source);
    if (!pose) {
      // Re-point the message at this line of this file.
      const std::string& e = pose.error();
      const std::size_t cut = e.find(": ", source.size() + 1);
      return R::failure(at + (cut == std::string::npos ? e : e.substr(cut + 2)));
    }
    SetpointRow r;
    r.pose = pose.value().front();
    const auto number = [](std::string_view cell, double& v) {
      const auto res = std::from_chars(cell.data(), cell.data() + cell.size(), v);
      return res.ec == std::errc() && res.ptr == cell.data() + cell.size() && std::isfinite(v);
    };
    const auto bad = [&](std::size_t column, std::string_view cell) {
      return R::failure(at + "column " + std::to_string(column + 1) + " is not a finite number: '" +
                        std::string(cell.substr(0, 40)) + "'");
    };
    if (!number(cells[kColumns], r.t)) return bad(kColumns, cells[kColumns]);
    const std::string_view ph = cells[kColumns + 1];
    bool known = false;
    for (Phase cand : {Phase::scrub, Phase::approach, Phase::retreat, Phase::travel}) {
      if (ph == to_string(cand)) {
        r.phase = cand;
        known = true;
      }
    }
    if (!known) {
      return R::failure(at + "unknown phase '" + std::string(ph.substr(0, 40)) +
                        "' (scrub, approach, retreat, travel)");
    }
    if (!number(cells[kColumns + 2], r.press)) {
      return bad(kColumns + 2, cells[kColumns + 2]);
    }
    r.q.resize(Eigen::Index(joints));
    for (std::size_t j = 0; j < joints; ++j) {
      if (!number(cells[kColumns + 3 + j], r.q[Eigen::Index(j)])) {
        return bad(kColumns + 3 + j, cells[kColumns + 3 + j]);
      }
    }
    rows.push_back(std::move(r));
  }
  if (joints == 0) return R::failure(std::string(source) + ": empty file (no header)");
  return R::success(std::move(rows));
}

Result<std::vector<SetpointRow>> read_setpoint_csv(const std::string& path) {
  auto text = read_text_file(path);
  if (!text) return Result<std::vector<SetpointRow>>::failure(text.error());
  return parse_setpoint_csv(text.value(), path);
}

Result<std::vector<TrajectoryRow>> read_trajectory_csv(const std::string& path) {
  auto text = read_text_file(path);
  if (!text) return Result<std::vector<TrajectoryRow>>::failure(text.error());
  return parse_trajectory_csv(text.value(), path);
}

std::string format_trajectory_json(const Plan<double>& plan) {
  nlohmann::json j;
  j["format"] = "scrubplan-trajectory";
  j["version"] = 1;
  j["summary"] = {{"lines", plan.lines.lines.size()},
                  {"dropped_lines", plan.lines.dropped.size()},
                  {"samples", plan.samples()},
                  {"with_pose", plan.with_pose()},
                  {"orientation_updates", plan.updates()},
                  {"orientation_held", plan.held()},
                  {"max_axis_error_rad", plan.max_axis_error()},
                  {"max_interpolation_error_m", plan.max_interpolation_error()},
                  {"normals_missing", plan.normals.missing},
                  {"timings_s",
                   {{"region", plan.timings.region},
                    {"scan_lines", plan.timings.scan_lines},
                    {"normals", plan.timings.normals},
                    {"frames", plan.timings.frames},
                    {"total", plan.timings.total}}}};
  nlohmann::json dropped = nlohmann::json::array();
  for (const auto& d : plan.lines.dropped)
    dropped.push_back({{"level", d.level}, {"reason", d.reason}});
  j["dropped"] = dropped;
  nlohmann::json lines = nlohmann::json::array();
  for (std::size_t i = 0; i < plan.frames.size(); ++i) {
    const auto& L = plan.lines.lines[i];
    const auto& F = plan.frames[i];
    nlohmann::json samples = nlohmann::json::array();
    for (std::size_t k = 0; k < F.samples.size(); ++k) {
      const auto& f = F.samples[k];
      if (!f.has_pose) continue;
      const Eigen::Matrix4d T = f.base_T_flange.matrix();
      nlohmann::json M = nlohmann::json::array();
      for (int r = 0; r < 4; ++r) M.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
      samples.push_back({{"index", k},
                         {"s", L.samples.samples[k].s},
                         {"point", vec(f.point)},
                         {"normal", vec(f.normal)},
                         {"rpy", vec(f.tool_rpy)},
                         {"flange", vec(f.flange_position())},
                         {"base_T_flange", M}});
    }
    const double length = L.samples.samples.empty() ? 0.0 : L.samples.samples.back().s;
    lines.push_back({{"line", i},
                     {"level", L.level},
                     {"reversed", L.reversed},
                     {"length", length},
                     {"interpolation_error_max", L.error.max},
                     {"updates", F.report.updates},
                     {"held", F.report.held},
                     {"max_axis_error", F.report.max_axis_error},
                     {"samples", samples}});
  }
  j["lines"] = lines;
  return j.dump(1) + "\n";
}

Status write_trajectory_json(const std::string& path, const Plan<double>& plan) {
  return write_text_file(path, format_trajectory_json(plan));
}

}  // namespace scrubplan::io
