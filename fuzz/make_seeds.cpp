// fuzz/make_seeds: writes the seed corpora of the fuzz targets into OUT/<target>/ from the real
// files in data/ (the Kinect PCDs, depth TIFF and XML, the MakeHuman OBJ, the RM-65 URDFs, the
// points CSV) — each file as it is and, for the large ones, small versions in every encoding the
// reader takes (a slow seed makes a slow fuzzer) — and from the library's own writers and the
// simulator (trajectory and setpoint CSV, pose, hand-eye and spline JSON, an executed log, every
// reply the simulator sends, command streams). Usage: make_seeds DATA_DIR OUT_DIR.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "scrubplan/io/csv.hpp"
#include "scrubplan/io/depth_image.hpp"
#include "scrubplan/io/hand_eye_json.hpp"
#include "scrubplan/io/intrinsics.hpp"
#include "scrubplan/io/obj.hpp"
#include "scrubplan/io/pcd.hpp"
#include "scrubplan/io/ply.hpp"
#include "scrubplan/io/pose_json.hpp"
#include "scrubplan/io/spline_json.hpp"
#include "scrubplan/io/trajectory.hpp"
#include "scrubplan/robot/arm_model.hpp"
#include "scrubplan/robot/protocol.hpp"
#include "scrubplan/robot/simulator.hpp"

namespace fs = std::filesystem;
using namespace scrubplan;

namespace {

fs::path g_out;

void put(const std::string& target, const std::string& name, const std::string& bytes) {
  fs::create_directories(g_out / target);
  std::ofstream(g_out / target / name, std::ios::binary) << bytes;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  if (!f) throw std::runtime_error("make_seeds: cannot read " + p.string());
  return s.str();
}

template <typename T>
T must(io::Result<T> r) {
  if (!r.ok()) throw std::runtime_error("make_seeds: " + r.error());
  return std::move(r).value();
}

// The cols x rows block of an organized cloud at (u0, v0).
PointCloud<double> crop(const PointCloud<double>& c, std::size_t u0, std::size_t v0,
                        std::size_t cols, std::size_t rows) {
  PointCloud<double> out;
  out.width = cols;
  out.height = rows;
  for (std::size_t v = v0; v < v0 + rows; ++v) {
    for (std::size_t u = u0; u < u0 + cols; ++u) out.points.push_back(c.at(u, v));
  }
  return out;
}

DepthImage crop(const DepthImage& im, std::size_t u0, std::size_t v0, std::size_t w,
                std::size_t h) {
  DepthImage out;
  out.width = w;
  out.height = h;
  for (std::size_t v = v0; v < v0 + h; ++v) {
    for (std::size_t u = u0; u < u0 + w; ++u) out.data.push_back(im.at(u, v));
  }
  return out;
}

void clouds(const fs::path& data) {
  for (const char* f : {"pcl_kinect/person.pcd", "pcl_kinect/five_people.pcd",
                        "pcl_kinect/frame_20121214T142256.332395.pcd"}) {
    put("pcd", fs::path(f).filename().string(), slurp(data / f));
  }
  const auto frame = must(io::read_pcd((data / "pcl_kinect/person.pcd").string()));
  PointCloud<double> small = crop(frame, 300, 200, 8, 6);  // the person's back: NaN and points
  PointCloud<double> flat;
  flat.points.assign(small.points.begin(), small.points.end());
  flat.width = flat.points.size();
  flat.height = 1;
  PointCloud<double> normals = flat;
  normals.normals.assign(flat.size(), Eigen::Vector3d(0, 0, -1));
  int k = 0;
  for (const auto* c : {&small, &flat, &normals}) {
    for (const auto e :
         {io::PcdEncoding::ascii, io::PcdEncoding::binary, io::PcdEncoding::binary_compressed}) {
      put("pcd", "small" + std::to_string(k) + "_" + io::to_string(e) + ".pcd",
          io::format_pcd(*c, e));
    }
    for (const auto e : {io::PlyEncoding::ascii, io::PlyEncoding::binary_little_endian,
                         io::PlyEncoding::binary_big_endian}) {
      put("ply", "small" + std::to_string(k) + "_" + io::to_string(e) + ".ply",
          io::format_ply(*c, e));
    }
    ++k;
  }
  put("ply", "frame.ply", io::format_ply(crop(frame, 0, 0, 640, 48)));
}

void mesh_and_depth(const fs::path& data) {
  const std::string obj = slurp(data / "makehuman/base.obj");
  put("obj", "base.obj", obj);
  // The first 400 vertices and the faces among them only: a small real mesh.
  std::istringstream in(obj);
  std::string line, small;
  int v = 0;
  while (std::getline(in, line)) {
    if (line.rfind("v ", 0) == 0 && ++v > 400) continue;
    if (line.rfind("f ", 0) == 0) {
      std::istringstream f(line.substr(2));
      std::string corner;
      bool keep = true;
      while (f >> corner) keep = keep && std::stoi(corner) <= 400;
      if (!keep) continue;
    }
    if (line.rfind("vt ", 0) == 0 || line.rfind("vn ", 0) == 0) continue;
    small += line + "\n";
  }
  put("obj", "base_400.obj", small);

  const std::string tiff = slurp(data / "pcl_kinect/frame_20121214T142256.332395_depth.tiff");
  put("tiff", "kinect_depth.tiff", tiff);
  const DepthImage depth = must(io::parse_depth_tiff(tiff, "tiff"));
  const DepthImage small_depth = crop(depth, 300, 200, 16, 12);
  put("tiff", "crop_none.tiff",
      must(io::encode_depth_tiff(small_depth, io::TiffCompression::none)));
  put("tiff", "crop_packbits.tiff",
      must(io::encode_depth_tiff(small_depth, io::TiffCompression::packbits)));
  put("tiff", "crop_deflate.tiff", must(io::encode_depth_tiff(small_depth)));
  put("png", "crop.png", must(io::encode_depth_png(small_depth)));
  put("png", "band.png", must(io::encode_depth_png(crop(depth, 0, 200, 640, 8))));

  const std::string xml = slurp(data / "pcl_kinect/frame_20121214T142256.332395.xml");
  put("intrinsics", "kinect.xml", xml);
  io::CameraIntrinsics K = must(io::parse_intrinsics(xml, "xml"));
  put("intrinsics", "kinect_nosize.json", io::format_intrinsics_json(K));
  K.has_size = true;
  K.K.width = 640;
  K.K.height = 480;
  put("intrinsics", "kinect.json", io::format_intrinsics_json(K));

  for (const char* f : {"RM65-B.urdf", "RM65-6F.urdf", "rm_65.urdf"}) {
    put("urdf", f, slurp(data / "rm65" / f));
  }
  put("points_csv", "five_people_row.csv", slurp(data / "five_people_row.csv"));
}

void documents() {
  Pose3d T = Pose3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  T.translation() << 0.72, -0.05, 1.1;
  put("pose_json", "base_T_camera.json", io::format_pose_json(T, "base_T_camera"));
  std::vector<HandEyePair<double>> pairs;
  for (int i = 0; i < 3; ++i) {
    Pose3d A = T;
    A.rotate(Eigen::AngleAxisd(0.2 * i, Eigen::Vector3d::UnitZ()));
    pairs.push_back({A, T.inverse() * A});
  }
  put("hand_eye_json", "pairs.json", io::format_hand_eye_pairs_json(pairs));

  const BSpline3d spline(3, {0, 0, 0, 0, 0.5, 1, 1, 1, 1},
                         (Eigen::Matrix3Xd(3, 5) << 0, 0.1, 0.2, 0.3, 0.4, 0, 0.05, 0.02, 0, 0, 0.9,
                          0.91, 0.93, 0.92, 0.9)
                             .finished());
  put("spline_json", "spline.json", io::format_spline_json(spline, {0, 0.25, 0.5, 0.75, 1}));

  std::vector<io::TrajectoryRow> rows(4);
  std::vector<io::SetpointRow> setpoints(4);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    rows[i].line = i / 2;
    rows[i].index = i % 2;
    rows[i].s = 0.01 * double(i);
    rows[i].point << 0.1 * double(i), -0.05, 0.9;
    rows[i].normal << 0, 0, -1;
    rows[i].rpy << 3.14159, 0.01, -0.2;
    rows[i].flange = rows[i].point + Eigen::Vector3d(0, 0, -0.12);
    setpoints[i].pose = rows[i];
    setpoints[i].t = 0.01 * double(i);
    setpoints[i].phase = static_cast<Phase>(i % 4);
    setpoints[i].press = 0.005 - 0.002 * double(i);
    setpoints[i].q = Eigen::VectorXd::Constant(6, 0.1 * double(i));
  }
  put("trajectory_csv", "traj.csv", io::format_trajectory_csv(rows));
  put("setpoint_csv", "traj_joints.csv", io::format_setpoint_csv(setpoints));
}

// A command stream for fuzz_sim: byte 0 the generation and form, then (time step, line) records.
std::string sim_stream(char config, const std::vector<std::pair<int, std::string>>& msgs) {
  std::string s(1, config);
  for (const auto& [dt_ms, m] : msgs) {
    s += static_cast<char>(dt_ms);
    s += m.substr(0, m.size() - 2) + "\n";  // without the CRLF
  }
  return s;
}

void protocol(const fs::path& out) {
  using namespace robot;
  constexpr double kDeg = wire::kPi / 180.0;
  Joints home, target;
  home << 0, 20 * kDeg, 70 * kDeg, 0, 90 * kDeg, 0;
  target = home + Joints::Constant(0.05);
  const Pose3d flange_T_tool(Eigen::Translation3d(0, 0, 0.12));
  const std::vector<std::pair<int, std::string>> msgs = {
      {0, encode_command("get_current_arm_state")},
      {1, encode_set_manual_tool_frame("brush", flange_T_tool, 0.4, Eigen::Vector3d(0, 0, 0.06))},
      {1, encode_change_tool_frame("brush")},
      {2, encode_command("get_current_tool_frame")},
      {2, encode_movej(target, 20)},
      {200, encode_command("get_joint_degree")},
      {250, encode_movej_canfd(target, true)},
      {10, encode_movej_canfd(target + Joints::Constant(0.001), true)},
      {10, encode_movej_canfd(target + Joints::Constant(0.002), false)},
      {5, encode_command("set_arm_slow_stop")},
      {5, encode_command("clear_system_err")},
      {5, encode_command("set_arm_stop")},
  };
  std::string framed;
  for (const int gen : {2, 3}) {
    SimConfig c;
    c.generation = gen;
    c.arm = rm65_arm();
    c.initial_q = home;
    c.exec_log_path = (out / ("exec_gen" + std::to_string(gen) + ".csv")).string();
    {
      SimCore core(c);
      double t = 0;
      int k = 0;
      for (const auto& [dt_ms, m] : msgs) {
        t += dt_ms * 1e-3;
        for (const auto& r : core.handle(m.substr(0, m.size() - 2), t)) {
          put("decode", "gen" + std::to_string(gen) + "_" + std::to_string(k++) + ".json", r);
          framed += r + "\r\n";
        }
      }
      for (const auto& r : core.advance(t + 3.0)) put("decode", "push" + std::to_string(gen), r);
      core.flush_logs();
    }
    put("exec_log", "exec_gen" + std::to_string(gen) + ".csv", slurp(c.exec_log_path));
    fs::remove(c.exec_log_path);
    put("sim", "session_gen" + std::to_string(gen), sim_stream(gen == 2 ? 1 : 0, msgs));
  }
  put("framing", "replies", framed);
  std::string commands;
  for (const auto& m : msgs) commands += m.second;
  put("framing", "commands", commands);
  put("sim", "movel",
      sim_stream(
          4, {{0, encode_movel(Pose3d(Eigen::Translation3d(-0.3, 0.05, 0.3)) *
                                   Eigen::AngleAxisd(wire::kPi, Eigen::Vector3d::UnitX()),
                               30)},
              {100, encode_movep_canfd(Pose3d(Eigen::Translation3d(-0.3, 0, 0.33)) *
                                           Eigen::AngleAxisd(wire::kPi, Eigen::Vector3d::UnitX()),
                                       true)},
              {255, encode_command("get_current_arm_state")}}));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: make_seeds DATA_DIR OUT_DIR\n");
    return 2;
  }
  try {
    const fs::path data = argv[1];
    g_out = argv[2];
    fs::create_directories(g_out);
    clouds(data);
    mesh_and_depth(data);
    documents();
    protocol(g_out);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
