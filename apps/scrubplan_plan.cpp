// scrubplan-plan — one depth frame in, the scrubbing tool path out (paper §3.2, §4.2).
//
// Sources: a cloud file (PCD or PLY; an unorganized cloud is organized by projection through
// --intrinsics), a 16-bit depth image with its intrinsics, or a mesh seen by the virtual depth
// camera (with the noise model). Without a source: the embedded default scene, the MakeHuman
// back seen from 0.7 m behind at shoulder-blade height by a 640 × 480 D435-like camera with
// D435-like noise. Exit codes: 0 ok, 2 bad input or arguments (one line on stderr), 1 internal.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "scrubplan/arm.hpp"
#include "scrubplan/depth_noise.hpp"
#include "scrubplan/io/csv.hpp"
#include "scrubplan/io/depth_image.hpp"
#include "scrubplan/io/intrinsics.hpp"
#include "scrubplan/io/obj.hpp"
#include "scrubplan/io/pcd.hpp"
#include "scrubplan/io/ply.hpp"
#include "scrubplan/io/pose_json.hpp"
#include "scrubplan/io/trajectory.hpp"
#include "scrubplan/io/urdf.hpp"
#include "scrubplan/plan.hpp"
#include "scrubplan/pose.hpp"
#include "scrubplan/subdivision.hpp"
#include "scrubplan/virtual_camera.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

struct BadInput {
  std::string message;
};

int bad_input(const std::string& message) {
  std::fprintf(stderr, "scrubplan-plan: error: %s\n", message.c_str());
  return 2;
}

// A region the arm cannot follow: exit code 3, nothing written.
struct Unreachable {
  std::string message;
};

template <typename T>
T value_or_throw(scrubplan::io::Result<T> r) {
  if (!r) throw BadInput{r.error()};
  return std::move(r).value();
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The data directory: $SCRUBPLAN_DATA_DIR, the install tree (<prefix>/share/scrubplan/data
// beside <prefix>/bin), or the source tree this binary was built from.
std::string find_data(const std::string& relative, const char* argv0) {
  std::vector<std::filesystem::path> roots;
  if (const char* env = std::getenv("SCRUBPLAN_DATA_DIR")) roots.emplace_back(env);
  std::error_code ec;
  const auto exe = std::filesystem::canonical("/proc/self/exe", ec);
  if (!ec) roots.push_back(exe.parent_path().parent_path() / "share" / "scrubplan" / "data");
  (void)argv0;
#ifdef SCRUBPLAN_SOURCE_DATA_DIR
  roots.emplace_back(SCRUBPLAN_SOURCE_DATA_DIR);
#endif
  for (const auto& r : roots) {
    const auto p = r / relative;
    if (std::filesystem::is_regular_file(p, ec)) return p.string();
  }
  throw BadInput{"cannot find the default scene's data file " + relative +
                 " (set SCRUBPLAN_DATA_DIR to the data/ directory)"};
}

template <std::size_t N>
std::array<double, N> parse_list(const std::string& text, const char* what) {
  std::array<double, N> v{};
  std::size_t count = 0, pos = 0;
  while (pos <= text.size()) {
    const std::size_t c = std::min(text.find(',', pos), text.size());
    const std::string cell = text.substr(pos, c - pos);
    pos = c + 1;
    if (count >= N)
      throw BadInput{std::string(what) + ": expected " + std::to_string(N) + " numbers"};
    char* end = nullptr;
    v[count] = std::strtod(cell.c_str(), &end);
    if (cell.empty() || end != cell.c_str() + cell.size() || !std::isfinite(v[count])) {
      throw BadInput{std::string(what) + ": '" + cell + "' is not a finite number"};
    }
    ++count;
  }
  if (count != N)
    throw BadInput{std::string(what) + ": expected " + std::to_string(N) + " numbers"};
  return v;
}

bool has_suffix(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  std::string tail = s.substr(s.size() - suffix.size());
  for (auto& ch : tail) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return tail == suffix;
}

struct Frame {
  scrubplan::PointCloud<double> cloud;                // organized, camera frame
  std::optional<std::vector<Eigen::Vector3d>> truth;  // per-pixel true normals (virtual)
  std::optional<Eigen::AlignedBox3d> default_crop;    // default scene: the back, camera frame
  std::string description;
  double load_seconds = 0;
};

int run(int argc, char** argv) {
  CLI::App app{
      "scrubplan-plan: plan the scrubbing tool path over a back seen by a depth camera.\n"
      "Units: metres, radians (degrees where the option says deg). Without --cloud, --depth or\n"
      "--mesh it plans on the default scene: the MakeHuman back seen from 0.7 m behind by a\n"
      "640 x 480 D435-like virtual camera (fx = fy = 615, cx = 319.5, cy = 239.5) with\n"
      "D435-like depth noise."};
  std::string cloud_path, depth_path, intrinsics_path, mesh_path, camera_pose_text, roi_text;
  std::string box_camera_text, box_base_text, base_T_camera_path, out_path, json_path, ply_path;
  std::vector<std::string> mesh_groups;
  double mesh_scale = 1.0, distance = 0.7;
  int subdivide = -1;
  std::string noise = "d435";
  std::uint64_t seed = 1;
  bool auto_region_flag = false, serpentine = false;
  scrubplan::PlanOptions<double> o;
  double contour_deg = 5.0;
  double tool_length = 0.10, press_depth = 0.005;
  int median = 5;
  std::size_t lines = 20;
  std::string normals = "dense", orientation, line_orientation = "rows";
  std::string robot;
  int smooth_window = -1;
  double speed = 0.05, period_ms = 10.0, standoff = 0.03, max_incidence_deg = -1;

  auto* src = app.add_option_group("source",
                                   "one of --cloud, --depth, --mesh (default: the built-in scene)");
  src->add_option("--cloud", cloud_path,
                  "PCD (ascii/binary/binary_compressed) or PLY cloud, camera frame, m");
  src->add_option("--depth", depth_path, "16-bit depth image (PNG or TIFF); needs --intrinsics");
  src->add_option("--mesh", mesh_path, "OBJ mesh seen by the virtual depth camera");
  src->require_option(0, 1);
  app.add_option("--intrinsics", intrinsics_path,
                 "camera intrinsics (JSON fx,fy,cx,cy,depth_scale[,width,height] or Kinect XML)");
  app.add_option("--mesh-scale", mesh_scale, "mesh units to metres (MakeHuman: 0.1)")
      ->check(CLI::PositiveNumber);
  app.add_option("--mesh-group", mesh_groups, "OBJ groups to keep (default: all)");
  app.add_option("--camera-pose", camera_pose_text,
                 "virtual camera optical frame in the mesh frame: x,y,z,roll,pitch,yaw (m, rad; "
                 "R = Rz(yaw) Ry(pitch) Rx(roll))");
  app.add_option(
         "--subdivide", subdivide,
         "virtual camera: Loop-subdivide the mesh this many times first (default: 2 for "
         "the default scene, whose 1.7 cm quads are a coarse cage of the skin; 0 for --mesh)")
      ->check(CLI::Range(0, 4));
  app.add_option("--distance", distance, "default scene: camera distance behind the back (m, 0.7)")
      ->check(CLI::PositiveNumber);
  app.add_option("--noise", noise, "virtual camera noise: d435 (default), kinect, none")
      ->check(CLI::IsMember({"d435", "kinect", "none"}));
  app.add_option("--seed", seed, "noise seed (default 1)");
  auto* reg = app.add_option_group("region", "one of --roi, --auto-region (default), --box-*");
  reg->add_option("--roi", roi_text, "pixel rectangle u0,v0,u1,v1 (u0 <= u < u1, v0 <= v < v1)");
  reg->add_flag("--auto-region", auto_region_flag,
                "the connected camera-facing surface nearest the camera (default; with a --box-* "
                "option: within that box)");
  reg->add_option("--box-camera", box_camera_text,
                  "3-D box in the camera frame: x0,y0,z0,x1,y1,z1 (m)");
  reg->add_option("--box-base", box_base_text, "3-D box in the base frame: x0,y0,z0,x1,y1,z1 (m)");
  reg->require_option(0, 2);
  app.add_option("--max-incidence", max_incidence_deg,
                 "auto region: leave out surface seen at more than this incidence (deg; default "
                 "70, 60 with --robot: the flanks)")
      ->check(CLI::Range(1.0, 90.0));
  app.add_option("--inset", o.auto_region.inset, "auto region: inset margin (px, default 4)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--lines", lines, "number of scan lines N (default 20)")
      ->check(CLI::PositiveNumber);
  app.add_option("--point-spacing", o.scan.point_spacing, "data-point spacing s (m, default 0.01)")
      ->check(CLI::PositiveNumber);
  app.add_option("--step", o.scan.step, "arc-length step l (m, default 0.002)")
      ->check(CLI::PositiveNumber);
  app.add_option("--median-window", median, "median filter window w (odd, default 5; 1 = off)")
      ->check(CLI::PositiveNumber);
  app.add_option("--line-orientation", line_orientation,
                 "rows (image rows, default) or horizontal (constant base z)")
      ->check(CLI::IsMember({"rows", "horizontal"}));
  app.add_flag("--serpentine", serpentine, "every other line runs the other way");
  app.add_option("--normals", normals,
                 "dense (dual triangulation over the organized cloud, 9x9 box-smoothed, read "
                 "at the samples' pixels; default, the most accurate), dual (the paper's dual "
                 "triangulation on the scan-line grid), or pca (PCA on the grid)")
      ->check(CLI::IsMember({"dual", "pca", "dense"}));
  app.add_option("--tool-length", tool_length, "tool length d, flange to brush tip (m, 0.10)")
      ->check(CLI::PositiveNumber);
  app.add_option("--press-depth", press_depth,
                 "press depth into the skin (m, 0..0.010, default 0.005)")
      ->check(CLI::Range(0.0, 0.010));
  app.add_option("--contour-threshold", contour_deg, "contour-angle threshold (deg, default 5)")
      ->check(CLI::Range(0.0, 180.0));
  app.add_option("--orientation", orientation,
                 "deviation (update where the frame turned by the threshold since the last "
                 "update; default), threshold (paper eq. 18 literally: consecutive chords), or "
                 "smooth (centred moving average of the frames; default with --robot: the arm "
                 "follows it without orientation steps)")
      ->check(CLI::IsMember({"deviation", "threshold", "smooth"}));
  app.add_option("--smooth-window", smooth_window,
                 "smooth orientation: half-window in samples (default 3; 10 with --robot)")
      ->check(CLI::Range(0, 1000));
  app.add_option("--base-T-camera", base_T_camera_path,
                 "JSON {\"base_T_camera\": 4x4 rows, m}; default: base frame = camera frame");
  app.add_option("--out", out_path,
                 "trajectory CSV: line,index,s,x,y,z,nx,ny,nz,roll,pitch,yaw,fx,fy,fz")
      ->required();
  app.add_option("--robot", robot,
                 "rm65-b, rm65-6f or a URDF file: write joint setpoints at the controller period "
                 "(t, phase, press, q1..qN columns; serpentine order)");
  app.add_option("--speed", speed, "with --robot: scrub speed of the brush (m/s, default 0.05)")
      ->check(CLI::PositiveNumber);
  app.add_option(
         "--period-ms", period_ms,
         "with --robot: controller period (ms, default 10; RM-65 pass-through 2, 5, 10, 20)")
      ->check(CLI::Range(0.5, 1000.0));
  app.add_option("--standoff", standoff,
                 "with --robot: brush-tip clearance above the skin between lines (m, default 0.03)")
      ->check(CLI::PositiveNumber);
  app.add_option("--json", json_path, "also write the trajectory as JSON");
  app.add_option("--ply", ply_path, "also write the contact points with normals as PLY");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    return bad_input(e.what());
  }

  // ---- the frame ----
  const auto t_load = std::chrono::steady_clock::now();
  Frame frame;
  std::optional<scrubplan::io::CameraIntrinsics> intrinsics;
  if (!intrinsics_path.empty())
    intrinsics = value_or_throw(scrubplan::io::read_intrinsics(intrinsics_path));
  if (!cloud_path.empty()) {
    auto cloud = has_suffix(cloud_path, ".ply")
                     ? value_or_throw(scrubplan::io::read_ply(cloud_path))
                     : value_or_throw(scrubplan::io::read_pcd(cloud_path));
    if (!cloud.organized()) {
      if (!intrinsics || !intrinsics->has_size) {
        throw BadInput{cloud_path +
                       ": the cloud is unorganized; give --intrinsics with width and "
                       "height to organize it by projection"};
      }
      cloud = scrubplan::organize(cloud, intrinsics->K);
    }
    frame.cloud = std::move(cloud);
    frame.description = cloud_path;
  } else if (!depth_path.empty()) {
    if (!intrinsics) throw BadInput{"--depth needs --intrinsics"};
    const auto image = value_or_throw(scrubplan::io::read_depth_image(depth_path));
    frame.cloud = value_or_throw(scrubplan::io::depth_cloud(image, *intrinsics, depth_path));
    frame.description = depth_path + " + " + intrinsics_path;
  } else {
    // The virtual camera: a given mesh and pose, or the default scene.
    const bool default_scene = mesh_path.empty();
    scrubplan::io::ObjOptions oo;
    Eigen::Isometry3d mesh_T_camera;
    if (default_scene) {
      mesh_path = find_data("makehuman/base.obj", argv[0]);
      oo.scale = scrubplan::makehuman::kScale;
      oo.groups = {"body"};
      mesh_T_camera = scrubplan::default_back_camera(distance);
      // The back (pelvis to clavicles) as a camera-frame box: the automatic region's crop.
      frame.default_crop = scrubplan::makehuman::back_box_in_camera(mesh_T_camera);
      frame.description = "default scene: MakeHuman back (" + mesh_path + "), camera " +
                          std::to_string(distance) + " m behind";
    } else {
      if (camera_pose_text.empty())
        throw BadInput{"--mesh needs --camera-pose x,y,z,roll,pitch,yaw"};
      const auto v = parse_list<6>(camera_pose_text, "--camera-pose");
      mesh_T_camera = scrubplan::make_pose(scrubplan::rpy_to_rotation(v[3], v[4], v[5]),
                                           Eigen::Vector3d(v[0], v[1], v[2]));
      oo.scale = mesh_scale;
      oo.groups = mesh_groups;
      frame.description = mesh_path;
    }
    const auto mesh = value_or_throw(scrubplan::io::read_obj(mesh_path, oo));
    auto K = scrubplan::PinholeIntrinsics<double>::d435_like();
    if (intrinsics) {
      if (!intrinsics->has_size)
        throw BadInput{intrinsics_path + ": the virtual camera needs width and height"};
      K = intrinsics->K;
    }
    const int levels = subdivide >= 0 ? subdivide : (default_scene ? 2 : 0);
    const auto skin = levels > 0 ? scrubplan::loop_subdivide(mesh.mesh, levels) : mesh.mesh;
    const auto render = scrubplan::render_depth(skin, K, mesh_T_camera);
    const auto model = noise == "none"     ? scrubplan::DepthNoiseModel<double>::none()
                       : noise == "kinect" ? scrubplan::DepthNoiseModel<double>::kinect_v1()
                                           : scrubplan::DepthNoiseModel<double>::d435_like();
    auto noisy = scrubplan::apply_depth_noise(render, model, seed);
    frame.cloud = std::move(noisy.camera_p);
    // The true normal of each pixel, outward = toward the camera for a visible surface.
    frame.truth = render.smooth_normals;
    frame.description += ", " + std::to_string(skin.triangle_count()) + " triangles (" +
                         std::to_string(levels) + " Loop level(s)), " + noise + " noise, seed " +
                         std::to_string(seed);
  }
  frame.load_seconds = seconds_since(t_load);
  if (!frame.cloud.organized()) throw BadInput{frame.description + ": the cloud is not organized"};

  // ---- options ----
  if (!roi_text.empty()) {
    const auto v = parse_list<4>(roi_text, "--roi");
    for (double x : v) {
      if (x < 0 || x != std::floor(x))
        throw BadInput{"--roi: pixel coordinates must be integers >= 0"};
    }
    o.region = scrubplan::RegionMode::rect;
    o.roi = {static_cast<std::size_t>(v[0]), static_cast<std::size_t>(v[1]),
             static_cast<std::size_t>(v[2]), static_cast<std::size_t>(v[3])};
    if (o.roi.empty()) throw BadInput{"--roi: u0 < u1 and v0 < v1 required"};
  } else if (!box_camera_text.empty() || !box_base_text.empty()) {
    if (!box_camera_text.empty() && !box_base_text.empty()) {
      throw BadInput{"give --box-camera or --box-base, not both"};
    }
    const bool base = !box_base_text.empty();
    const auto v =
        parse_list<6>(base ? box_base_text : box_camera_text, base ? "--box-base" : "--box-camera");
    o.region = auto_region_flag ? scrubplan::RegionMode::automatic : scrubplan::RegionMode::box;
    o.box_in_base = base;
    o.box =
        Eigen::AlignedBox3d(Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector3d(v[3], v[4], v[5]));
    if (o.box.isEmpty()) throw BadInput{"the box is empty (x0 <= x1, y0 <= y1, z0 <= z1 required)"};
  } else if (frame.default_crop) {
    o.region = scrubplan::RegionMode::automatic;
    o.box = *frame.default_crop;
  }
  if (max_incidence_deg > 0) {
    o.auto_region.max_incidence = max_incidence_deg * kPi / 180.0;
  } else if (!robot.empty()) {
    o.auto_region.max_incidence = 60.0 * kPi / 180.0;
  }
  if (median % 2 == 0) throw BadInput{"--median-window must be odd"};
  o.scan.lines = lines;
  o.scan.median_window = median;
  o.scan.serpentine = serpentine || !robot.empty();
  o.symmetric_tool = !robot.empty();
  o.scan.orientation = line_orientation == "horizontal" ? scrubplan::LineOrientation::horizontal
                                                        : scrubplan::LineOrientation::image_rows;
  o.normals = normals == "pca"     ? scrubplan::GridNormalMethod::pca
              : normals == "dense" ? scrubplan::GridNormalMethod::dense
                                   : scrubplan::GridNormalMethod::dual_triangulation;
  if (intrinsics) o.intrinsics = intrinsics->K;
  if (!cloud_path.empty() || !depth_path.empty()) {
    if (intrinsics && !intrinsics->has_size) {
      o.intrinsics->width = frame.cloud.width;
      o.intrinsics->height = frame.cloud.height;
    }
  } else if (!intrinsics) {
    o.intrinsics = scrubplan::PinholeIntrinsics<double>::d435_like();
  }
  if (press_depth >= tool_length) throw BadInput{"--press-depth must be below --tool-length"};
  o.frames.flange_T_tool =
      scrubplan::flange_T_tool(scrubplan::ToolGeometry<double>{tool_length, press_depth});
  o.frames.contour_threshold = contour_deg * kPi / 180.0;
  const std::map<std::string, scrubplan::OrientationMode> modes{
      {"deviation", scrubplan::OrientationMode::deviation_threshold},
      {"threshold", scrubplan::OrientationMode::contour_threshold},
      {"smooth", scrubplan::OrientationMode::smooth}};
  if (orientation.empty()) orientation = robot.empty() ? "deviation" : "smooth";
  o.frames.mode = modes.at(orientation);
  o.frames.smooth_half_window = smooth_window >= 0 ? smooth_window : (robot.empty() ? 3 : 10);
  bool default_placement = false;
  if (!base_T_camera_path.empty()) {
    o.base_T_camera =
        value_or_throw(scrubplan::io::read_pose_json(base_T_camera_path, "base_T_camera"));
  } else if (!robot.empty() && frame.default_crop) {
    // The default scene's robot (default_base_T_camera).
    o.base_T_camera = scrubplan::default_base_T_camera(distance);
    default_placement = true;
  }
  std::optional<scrubplan::Arm<double>> arm;
  if (robot == "rm65-b") {
    arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  } else if (robot == "rm65-6f") {
    arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_6f());
  } else if (!robot.empty()) {
    auto urdf = value_or_throw(scrubplan::io::read_urdf(robot));
    arm = scrubplan::Arm<double>::from_chain(urdf.robot_name + " (" + robot + ")",
                                             std::move(urdf.chain));
  }
  if (o.scan.orientation == scrubplan::LineOrientation::horizontal && base_T_camera_path.empty()) {
    throw BadInput{"--line-orientation horizontal needs --base-T-camera (z up in the base frame)"};
  }

  // ---- plan ----
  const auto plan = scrubplan::plan_frame(frame.cloud, o);
  if (!plan.ok()) throw BadInput{frame.description + ": " + plan.message};

  // ---- joints: setpoints at the controller period ----
  std::optional<scrubplan::JointTrajectory<double>> joints;
  double timing_seconds = 0;
  scrubplan::TimingOptions<double> to;
  if (arm) {
    to.scrub_speed = speed;
    to.period = period_ms * 1e-3;
    to.standoff = standoff;
    to.tool = {tool_length, press_depth};
    const auto t_timing = std::chrono::steady_clock::now();
    // Every IK branch of the first pose is a start candidate: the one that follows the whole
    // back with the smallest largest joint step is kept.
    std::vector<Eigen::VectorXd> starts;
    for (const auto& f : plan.frames) {
      for (const auto& smp : f.samples) {
        if (!smp.has_pose || !starts.empty()) continue;
        Eigen::Isometry3d air = smp.base_T_flange;
        air.translation() -= (standoff + press_depth) * smp.base_T_tool.linear().col(2);
        starts = arm->inverse_all(air);
      }
    }
    joints = scrubplan::time_parameterize(plan.frames, arm->ik(), arm->limits(), to, starts);
    timing_seconds = seconds_since(t_timing);
    if (!joints->ok()) {
      throw Unreachable{arm->name() + ": " + joints->message +
                        (default_placement || !base_T_camera_path.empty()
                             ? ""
                             : " (no --base-T-camera: the base frame is the camera frame)")};
    }
  }

  // ---- against the truth (virtual camera): the true normal at each sample is the render's
  // smooth normal at the pixel its ray passes through (samples lie within a pixel of the
  // rendered surface). ----
  std::optional<scrubplan::NormalErrorStats> normal_error;
  std::vector<std::vector<Eigen::Vector3d>> base_truth;  // per line, per sample; zero = unknown
  if (frame.truth) {
    const auto Kv = intrinsics ? intrinsics->K : scrubplan::PinholeIntrinsics<double>::d435_like();
    std::vector<Eigen::Vector3d> est, truth;
    for (std::size_t i = 0; i < plan.lines.lines.size(); ++i) {
      const auto& smp = plan.lines.lines[i].samples.samples;
      base_truth.emplace_back(smp.size(), Eigen::Vector3d::Zero());
      for (std::size_t k = 0; k < smp.size(); ++k) {
        const auto uv = Kv.project(smp[k].point);
        if (!uv) continue;
        const long u = std::lround((*uv)(0)), v = std::lround((*uv)(1));
        if (u < 0 || v < 0 || u >= long(Kv.width) || v >= long(Kv.height)) continue;
        Eigen::Vector3d n = (*frame.truth)[std::size_t(v) * Kv.width + std::size_t(u)];
        if (!n.allFinite()) continue;
        if (n.dot(-smp[k].point) < 0) n = -n;
        est.push_back(plan.normals.normals[i].col(Eigen::Index(k)));
        truth.push_back(n);
        base_truth[i][k] = o.base_T_camera.linear() * n;
      }
    }
    normal_error = scrubplan::compare_normals(est, truth);
  }
  // The three orientation modes on the same samples (the chosen one is what is written).
  struct ModeReport {
    scrubplan::OrientationMode mode;
    std::size_t updates = 0, held = 0;
    double max_axis_est = 0;  // vs the estimated normal (rad)
    std::optional<scrubplan::NormalErrorStats> vs_truth;
  };
  std::vector<ModeReport> mode_reports;
  for (const auto m :
       {scrubplan::OrientationMode::deviation_threshold,
        scrubplan::OrientationMode::contour_threshold, scrubplan::OrientationMode::smooth}) {
    ModeReport r{m, 0, 0, 0.0, std::nullopt};
    auto fo = o.frames;
    fo.mode = m;
    std::vector<Eigen::Vector3d> axis, neg_truth;
    for (std::size_t i = 0; i < plan.lines.lines.size(); ++i) {
      const auto& smp = plan.lines.lines[i].samples.samples;
      Eigen::Matrix3Xd P(3, Eigen::Index(smp.size())), T(3, Eigen::Index(smp.size()));
      for (std::size_t k = 0; k < smp.size(); ++k) {
        P.col(Eigen::Index(k)) = smp[k].point;
        T.col(Eigen::Index(k)) = smp[k].tangent;
      }
      const auto f = m == o.frames.mode ? plan.frames[i]
                                        : scrubplan::plan_tool_frames(P, T, plan.normals.normals[i],
                                                                      fo, o.base_T_camera);
      r.updates += f.report.updates;
      r.held += f.report.held;
      r.max_axis_est = std::max(r.max_axis_est, double(f.report.max_axis_error));
      if (!base_truth.empty()) {
        for (std::size_t k = 0; k < f.samples.size(); ++k) {
          if (!f.samples[k].has_pose || base_truth[i][k].isZero()) continue;
          axis.push_back(f.samples[k].base_T_tool.linear().col(2));
          neg_truth.push_back(-base_truth[i][k]);
        }
      }
    }
    if (!base_truth.empty()) r.vs_truth = scrubplan::compare_normals(axis, neg_truth);
    mode_reports.push_back(r);
  }

  // ---- outputs ----
  if (joints) {
    const auto rows = scrubplan::io::setpoint_rows(*joints, o.frames.flange_T_tool);
    if (auto st =
            scrubplan::io::write_text_file(out_path, scrubplan::io::format_setpoint_csv(rows));
        !st)
      throw BadInput{st.error};
  } else if (auto st = scrubplan::io::write_trajectory_csv(out_path, plan); !st) {
    throw BadInput{st.error};
  }
  if (!json_path.empty()) {
    if (auto st = scrubplan::io::write_trajectory_json(json_path, plan); !st)
      throw BadInput{st.error};
  }
  if (!ply_path.empty()) {
    scrubplan::PointCloud<double> pts;
    for (const auto& f : plan.frames) {
      for (const auto& s : f.samples) {
        if (!s.has_pose) continue;
        pts.points.push_back(s.point);
        pts.normals.push_back(s.normal);
      }
    }
    pts.width = pts.points.size();
    pts.height = 1;
    if (auto st = scrubplan::io::write_ply(ply_path, pts); !st) throw BadInput{st.error};
  }

  // ---- summary ----
  std::printf("scrubplan-plan  %s\n", frame.description.c_str());
  std::printf("  cloud             %zu x %zu, %zu valid points\n", frame.cloud.width,
              frame.cloud.height, frame.cloud.valid_count());
  std::printf("  region            %zu pixels, columns %zu..%zu, rows %zu..%zu\n",
              plan.region.count, plan.region.bounds.u0, plan.region.bounds.u1,
              plan.region.bounds.v0, plan.region.bounds.v1);
  std::printf("  lines             %zu kept, %zu dropped%s\n", plan.lines.lines.size(),
              plan.lines.dropped.size(), serpentine ? " (serpentine)" : "");
  for (const auto& d : plan.lines.dropped) {
    std::printf("                    dropped at %g: %s\n", d.level, d.reason.c_str());
  }
  double max_fluct = 0, length = 0;
  for (const auto& l : plan.lines.lines) {
    max_fluct = std::max(max_fluct, l.samples.max_fluctuation);
    length += l.samples.samples.empty() ? 0.0 : l.samples.samples.back().s;
  }
  std::printf(
      "  samples           %zu at step %.4g mm over %.4f m of path; step fluctuation max %.3g\n",
      plan.samples(), o.scan.step * 1e3, length, max_fluct);
  std::printf("  interpolation     max deviation %.4g mm at the data points (paper Fig. 4)\n",
              plan.max_interpolation_error() * 1e3);
  std::printf("  normals           %s, %zu without a normal\n", scrubplan::to_string(o.normals),
              plan.normals.missing);
  if (normal_error) {
    std::printf(
        "                    vs the mesh: mean %.3g deg, p95 %.3g deg, max %.3g deg (%zu "
        "samples)\n",
        normal_error->mean_deg, normal_error->p95_deg, normal_error->max_deg,
        normal_error->compared);
  }
  std::printf("  tool frames       tool length %.3g m, press depth %.3g mm, threshold %.3g deg\n",
              tool_length, press_depth * 1e3, contour_deg);
  for (const auto& r : mode_reports) {
    const std::string name =
        std::string(scrubplan::to_string(r.mode)) + (r.mode == o.frames.mode ? " *" : "");
    std::printf("    %-21s %5zu updates, %5zu held; tool axis vs estimated normal max %.3g deg",
                name.c_str(), r.updates, r.held, r.max_axis_est * 180.0 / kPi);
    if (r.vs_truth) {
      std::printf("; vs true normal mean %.3g, max %.3g deg", r.vs_truth->mean_deg,
                  r.vs_truth->max_deg);
    }
    std::printf("\n");
  }
  if (joints) {
    const auto& j = *joints;
    std::size_t scrub_rows = 0;
    for (const auto& sp : j.setpoints) scrub_rows += sp.phase == scrubplan::Phase::scrub ? 1 : 0;
    std::printf("  robot             %s%s\n", arm->name().c_str(),
                default_placement ? " (default placement: base 0.50 m in front of the back, 0.25 m "
                                    "below the camera, turned -0.5 rad)"
                                  : "");
    std::printf(
        "  setpoints         %zu at %.3g ms (%zu scrubbing); motion %.2f s, scrubbing %.2f s at "
        "%.3g m/s (%.1f%% of it slowed for joint limits or line ends)\n",
        j.setpoints.size(), to.period * 1e3, scrub_rows, j.duration, j.scrub_time, speed,
        j.slowed_fraction * 100);
    std::printf(
        "  joint limits      max speed %.1f%%, max acceleration %.1f%% of the limits "
        "(acceleration limit = 1.5 x speed limit per second)\n",
        j.max_speed_ratio * 100, j.max_accel_ratio * 100);
    std::printf(
        "  contact           press %.3g..%.3g mm while scrubbing (brush range 0..10 mm); "
        "travel clearance >= %.3g mm (standoff %.3g mm)\n",
        j.min_press * 1e3, j.max_press * 1e3, j.min_travel_clearance * 1e3, standoff * 1e3);
  }
  std::printf(
      "  time              load %.2f ms | region %.3f ms, scan lines %.3f ms, normals %.3f ms, "
      "frames %.3f ms, plan total %.3f ms\n",
      frame.load_seconds * 1e3, plan.timings.region * 1e3, plan.timings.scan_lines * 1e3,
      plan.timings.normals * 1e3, plan.timings.frames * 1e3, plan.timings.total * 1e3);
  if (joints) {
    std::printf("                    joints (IK + timing, %zu IK calls) %.3f ms\n",
                joints->ik_calls, timing_seconds * 1e3);
  }
  std::printf("  wrote             %s%s%s%s%s\n", out_path.c_str(), json_path.empty() ? "" : ", ",
              json_path.c_str(), ply_path.empty() ? "" : ", ", ply_path.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const BadInput& e) {
    return bad_input(e.message);
  } catch (const Unreachable& e) {
    std::fprintf(stderr, "scrubplan-plan: unreachable: %s\n", e.message.c_str());
    return 3;
  } catch (const scrubplan::Error& e) {
    return bad_input(e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scrubplan-plan: internal error: %s\n", e.what());
    return 1;
  }
}
