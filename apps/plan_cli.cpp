// apps/plan_cli.cpp — see plan_cli.hpp.
#include "plan_cli.hpp"

#include <cctype>
#include <cstdio>
#include <exception>
#include <map>
#include <new>

#include "scrubplan/arm/rm65.hpp"
#include "scrubplan/io/frame_source.hpp"
#include "scrubplan/io/pose_json.hpp"
#include "scrubplan/io/urdf.hpp"
#include "scrubplan/scene/default_scene.hpp"

namespace scrubplan::app {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

bool has_suffix(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  std::string tail = s.substr(s.size() - suffix.size());
  for (auto& ch : tail) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return tail == suffix;
}

void add_plan_options(CLI::App& app, PlanCli& c) {
  c.app = &app;
  auto* src = app.add_option_group("source",
                                   "one of --cloud, --depth, --mesh (default: the built-in scene)");
  src->add_option("--cloud", c.cloud_path,
                  "PCD (ascii/binary/binary_compressed) or PLY cloud, camera frame, m");
  src->add_option("--depth", c.depth_path, "16-bit depth image (PNG or TIFF); needs --intrinsics");
  src->add_option("--mesh", c.mesh_path, "OBJ mesh seen by the virtual depth camera");
  src->require_option(0, 1);
  app.add_option("--intrinsics", c.intrinsics_path,
                 "camera intrinsics (JSON fx,fy,cx,cy,depth_scale[,width,height] or Kinect XML)");
  app.add_option("--mesh-scale", c.mesh_scale, "mesh units to metres (MakeHuman: 0.1; (0, 1000])")
      ->check(positive(1000.0));
  app.add_option("--mesh-group", c.mesh_groups, "OBJ groups to keep (default: all)");
  app.add_option("--camera-pose", c.camera_pose_text,
                 "virtual camera optical frame in the mesh frame: x,y,z,roll,pitch,yaw (m, rad; "
                 "R = Rz(yaw) Ry(pitch) Rx(roll))");
  app.add_option(
         "--subdivide", c.subdivide,
         "virtual camera: Loop-subdivide the mesh this many times first (default: 2 for "
         "the default scene, whose 1.7 cm quads are a coarse cage of the skin; 0 for --mesh)")
      ->check(CLI::Range(0, 4));
  app.add_option("--distance", c.distance,
                 "default scene: camera distance behind the back (m, 0.7; (0, 10])")
      ->check(positive(10.0));
  app.add_option("--noise", c.noise, "virtual camera noise: d435 (default), kinect, none")
      ->check(CLI::IsMember({"d435", "kinect", "none"}));
  app.add_option("--seed", c.seed, "noise seed (default 1)");
  auto* reg = app.add_option_group("region", "one of --roi, --auto-region (default), --box-*");
  reg->add_option("--roi", c.roi_text, "pixel rectangle u0,v0,u1,v1 (u0 <= u < u1, v0 <= v < v1)");
  reg->add_flag("--auto-region", c.auto_region_flag,
                "the connected camera-facing surface nearest the camera (default; with a --box-* "
                "option: within that box)");
  reg->add_option("--box-camera", c.box_camera_text,
                  "3-D box in the camera frame: x0,y0,z0,x1,y1,z1 (m)");
  reg->add_option("--box-base", c.box_base_text,
                  "3-D box in the base frame: x0,y0,z0,x1,y1,z1 (m)");
  reg->require_option(0, 2);
  app.add_option("--max-incidence", c.max_incidence_deg,
                 "auto region: leave out surface seen at more than this incidence (deg; default "
                 "70, 60 with --robot: the flanks)")
      ->check(bounded(1.0, 90.0));
  app.add_option("--inset", c.o.auto_region.inset,
                 "auto region: inset margin (px, default 4; 0..1000)")
      ->check(bounded(0.0, 1000.0));
  app.add_option("--region-stride", c.region_stride,
                 "auto region: lattice stride (px; default 1 = every pixel, 4 with --robot: about "
                 "5x faster, fuller on noisy depth, line ends out of reach are trimmed)")
      ->check(CLI::Range(1, 16));
  app.add_option("--lines", c.lines,
                 "number of scan lines N (default 20; 1.." + std::to_string(kMaxLines) +
                     "; all the lines together at most " + std::to_string(kMaxSamples) +
                     " samples, checked from each line's length / step before it is sampled)")
      ->check(CLI::Range(std::size_t{1}, kMaxLines));
  app.add_option("--point-spacing", c.o.scan.point_spacing,
                 "data-point spacing s (m, default 0.01; " + short_number(kMinPointSpacing) + ".." +
                     short_number(kMaxPointSpacing) + ")")
      ->check(bounded(kMinPointSpacing, kMaxPointSpacing));
  app.add_option("--step", c.o.scan.step,
                 "arc-length step l (m, default 0.002; " + short_number(kMinStep) + ".." +
                     short_number(kMaxStep) + ")")
      ->check(bounded(kMinStep, kMaxStep));
  app.add_option("--median-window", c.median,
                 "median filter window w (odd, default 5; 1 = off; at most 101)")
      ->check(CLI::Range(1, 101));
  app.add_option("--line-orientation", c.line_orientation,
                 "rows (image rows, default) or horizontal (constant base z)")
      ->check(CLI::IsMember({"rows", "horizontal"}));
  app.add_flag("--serpentine", c.serpentine, "every other line runs the other way");
  app.add_option("--normals", c.normals,
                 "dense (dual triangulation over the organized cloud, 9x9 box-smoothed, read "
                 "at the samples' pixels; default, the most accurate), dual (the paper's dual "
                 "triangulation on the scan-line grid), or pca (PCA on the grid)")
      ->check(CLI::IsMember({"dual", "pca", "dense"}));
  app.add_option("--tool-length", c.tool_length,
                 "tool length d, flange to brush tip (m, 0.10; (0, 1])")
      ->check(positive(1.0));
  app.add_option("--press-depth", c.press_depth,
                 "press depth into the skin (m, 0..0.010, default 0.005)")
      ->check(bounded(0.0, 0.010));
  app.add_option("--contour-threshold", c.contour_deg,
                 "contour-angle threshold (deg, default 5; 0..180)")
      ->check(bounded(0.0, 180.0));
  app.add_option("--orientation", c.orientation,
                 "smooth (centred moving average of the frames; default: the axis nearest the "
                 "true normal, and the arm follows it without orientation steps), deviation "
                 "(update where the frame turned by the threshold since the last update), or "
                 "threshold (paper eq. 18 literally: consecutive chords)")
      ->check(CLI::IsMember({"deviation", "threshold", "smooth"}));
  app.add_option("--smooth-window", c.smooth_window,
                 "smooth orientation: half-window in samples (default 2)")
      ->check(CLI::Range(0, 1000));
  app.add_option("--base-T-camera", c.base_T_camera_path,
                 "JSON {\"base_T_camera\": 4x4 rows, m}; default: base frame = camera frame");
}

void add_motion_options(CLI::App& app, PlanCli& c, const std::string& what) {
  app.add_option("--speed", c.speed, what + "scrub speed of the brush (m/s, default 0.05; (0, 1])")
      ->check(positive(1.0));
  app.add_option("--period-ms", c.period_ms,
                 what + "controller period (ms, default 10; RM-65 pass-through 2, 5, 10, 20)")
      ->check(bounded(0.5, 1000.0));
  app.add_option(
         "--standoff", c.standoff,
         what + "brush-tip clearance above the skin between lines (m, default 0.03; (0, 0.5])")
      ->check(positive(0.5));
}

void check_source_options(const PlanCli& c, FrameSource source) {
  if (c.app == nullptr) return;
  const bool virtual_camera = source == FrameSource::mesh || source == FrameSource::default_scene;
  const char* what = source == FrameSource::cloud           ? "--cloud"
                     : source == FrameSource::depth         ? "--depth"
                     : source == FrameSource::mesh          ? "--mesh"
                     : source == FrameSource::default_scene ? "the default scene"
                                                            : "a depth camera";
  struct Use {
    const char* option;
    bool applies;
    const char* why;
  };
  const Use uses[] = {
      {"--mesh-scale", source == FrameSource::mesh, "only --mesh uses it"},
      {"--mesh-group", source == FrameSource::mesh, "only --mesh uses it"},
      {"--camera-pose", source == FrameSource::mesh, "only --mesh uses it"},
      {"--distance", source == FrameSource::default_scene, "only the default scene uses it"},
      {"--subdivide", virtual_camera,
       "only the virtual camera (--mesh, the default scene) uses it"},
      {"--noise", virtual_camera, "only the virtual camera (--mesh, the default scene) uses it"},
      {"--seed", virtual_camera, "only the virtual camera (--mesh, the default scene) uses it"},
      {"--intrinsics", source != FrameSource::device, "the device reports its own"},
  };
  for (const auto& u : uses) {
    if (!u.applies && c.app->count(u.option) > 0) {
      throw BadInput{std::string(u.option) + " does not apply to " + what + " (" + u.why + ")"};
    }
  }
}

void check_placement(const Eigen::Isometry3d& T, const std::string& what) {
  const Eigen::Matrix3d R = T.linear();
  if (!T.matrix().allFinite()) throw BadInput{what + ": absurd placement (not finite)"};
  if (T.translation().cwiseAbs().maxCoeff() > kMaxPlacementMetres ||
      T.translation().norm() > kMaxPlacementMetres) {
    throw BadInput{what + ": absurd placement: a translation of " +
                   short_number(T.translation().cwiseAbs().maxCoeff()) + " m (at most " +
                   short_number(kMaxPlacementMetres) + " m from the origin)"};
  }
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0) {
    throw BadInput{what + ": absurd placement (not a rotation)"};
  }
}

Frame load_frame(PlanCli& c) {
  const auto t_load = std::chrono::steady_clock::now();
  Frame frame;
  if (!c.intrinsics_path.empty())
    c.intrinsics = value_or_throw(io::read_intrinsics(c.intrinsics_path));
  if (!c.cloud_path.empty() || !c.depth_path.empty()) {
    const bool cloud = !c.cloud_path.empty();
    check_source_options(c, cloud ? FrameSource::cloud : FrameSource::depth);
    if (!cloud && !c.intrinsics) throw BadInput{"--depth needs --intrinsics"};
    static_cast<io::Frame&>(frame) =
        value_or_throw(io::read_frame(cloud ? c.cloud_path : c.depth_path, c.intrinsics));
    if (!cloud) frame.description += " + " + c.intrinsics_path;
  } else {
    // The virtual camera: a given mesh and pose, or the default scene.
    const bool default_scene = c.mesh_path.empty();
    check_source_options(c, default_scene ? FrameSource::default_scene : FrameSource::mesh);
    io::VirtualCameraOptions vo;
    vo.distance = c.distance;
    vo.subdivide = c.subdivide;
    vo.noise = *io::parse_noise_model(c.noise);  // CLI11 checked the name
    vo.seed = c.seed;
    if (!default_scene) {
      if (c.camera_pose_text.empty())
        throw BadInput{"--mesh needs --camera-pose x,y,z,roll,pitch,yaw"};
      const auto v = parse_list<6>(c.camera_pose_text, "--camera-pose");
      for (int k = 3; k < 6; ++k) {
        if (std::abs(v[std::size_t(k)]) > 4 * kPi)
          throw BadInput{"--camera-pose: absurd placement (angles beyond 4 pi rad)"};
      }
      vo.mesh_T_camera =
          make_pose(rpy_to_rotation(v[3], v[4], v[5]), Eigen::Vector3d(v[0], v[1], v[2]));
      check_placement(*vo.mesh_T_camera, "--camera-pose");
      vo.mesh_path = c.mesh_path;
      vo.mesh_scale = c.mesh_scale;
      vo.mesh_groups = c.mesh_groups;
    }
    if (c.intrinsics) {
      if (!c.intrinsics->has_size)
        throw BadInput{c.intrinsics_path + ": the virtual camera needs width and height"};
      vo.K = c.intrinsics->K;
    }
    static_cast<io::Frame&>(frame) = value_or_throw(io::render_frame(vo));
  }
  frame.load_seconds = seconds_since(t_load);
  if (!frame.cloud.organized()) throw BadInput{frame.description + ": the cloud is not organized"};
  return frame;
}

void configure(PlanCli& c, const Frame& frame, bool robot) {
  // ---- options ----
  if (!c.roi_text.empty()) {
    for (const char* opt : {"--inset", "--region-stride", "--max-incidence"}) {
      if (c.app != nullptr && c.app->count(opt) > 0)
        throw BadInput{std::string(opt) + " does not apply to --roi (only the automatic region)"};
    }
    const auto v = parse_list<4>(c.roi_text, "--roi");
    for (double x : v) {
      if (x < 0 || x != std::floor(x))
        throw BadInput{"--roi: pixel coordinates must be integers >= 0"};
    }
    c.o.region = RegionMode::rect;
    c.o.roi = {static_cast<std::size_t>(v[0]), static_cast<std::size_t>(v[1]),
               static_cast<std::size_t>(v[2]), static_cast<std::size_t>(v[3])};
    if (c.o.roi.empty()) throw BadInput{"--roi: u0 < u1 and v0 < v1 required"};
  } else if (!c.box_camera_text.empty() || !c.box_base_text.empty()) {
    if (!c.box_camera_text.empty() && !c.box_base_text.empty()) {
      throw BadInput{"give --box-camera or --box-base, not both"};
    }
    const bool base = !c.box_base_text.empty();
    const auto v = parse_list<6>(base ? c.box_base_text : c.box_camera_text,
                                 base ? "--box-base" : "--box-camera");
    c.o.region = c.auto_region_flag ? RegionMode::automatic : RegionMode::box;
    for (const char* opt : {"--inset", "--region-stride", "--max-incidence"}) {
      if (!c.auto_region_flag && c.app != nullptr && c.app->count(opt) > 0)
        throw BadInput{
            std::string(opt) +
            " does not apply to a box without --auto-region (only the automatic region)"};
    }
    c.o.box_in_base = base;
    c.o.box =
        Eigen::AlignedBox3d(Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector3d(v[3], v[4], v[5]));
    if (c.o.box.isEmpty())
      throw BadInput{"the box is empty (x0 <= x1, y0 <= y1, z0 <= z1 required)"};
  } else if (frame.default_crop) {
    c.o.region = RegionMode::automatic;
    c.o.box = *frame.default_crop;
  }
  if (c.max_incidence_deg > 0) {
    c.o.auto_region.max_incidence = c.max_incidence_deg * kPi / 180.0;
  } else if (robot) {
    c.o.auto_region.max_incidence = 60.0 * kPi / 180.0;
  }
  c.o.auto_region.stride = c.region_stride > 0 ? c.region_stride : robot ? 4 : 1;
  if (c.median % 2 == 0) throw BadInput{"--median-window must be odd"};
  c.o.scan.lines = c.lines;
  c.o.scan.max_samples = kMaxSamples;
  c.o.scan.median_window = c.median;
  c.o.scan.serpentine = c.serpentine || robot;
  c.o.symmetric_tool = robot;
  c.o.scan.orientation = c.line_orientation == "horizontal" ? LineOrientation::horizontal
                                                            : LineOrientation::image_rows;
  c.o.normals = c.normals == "pca"     ? GridNormalMethod::pca
                : c.normals == "dense" ? GridNormalMethod::dense
                                       : GridNormalMethod::dual_triangulation;
  if (c.intrinsics) c.o.intrinsics = c.intrinsics->K;
  if (!c.cloud_path.empty() || !c.depth_path.empty()) {
    if (c.intrinsics && !c.intrinsics->has_size) {
      c.o.intrinsics->width = frame.cloud.width;
      c.o.intrinsics->height = frame.cloud.height;
    }
  } else if (!c.intrinsics) {
    c.o.intrinsics = PinholeIntrinsics<double>::d435_like();
  }
  if (c.press_depth >= c.tool_length) throw BadInput{"--press-depth must be below --tool-length"};
  c.o.frames.flange_T_tool = flange_T_tool(ToolGeometry<double>{c.tool_length, c.press_depth});
  c.o.frames.contour_threshold = c.contour_deg * kPi / 180.0;
  const std::map<std::string, OrientationMode> modes{
      {"deviation", OrientationMode::deviation_threshold},
      {"threshold", OrientationMode::contour_threshold},
      {"smooth", OrientationMode::smooth}};
  if (c.orientation.empty()) c.orientation = "smooth";
  c.o.frames.mode = modes.at(c.orientation);
  const bool smooth = c.o.frames.mode == OrientationMode::smooth;
  const char* unused_orientation = smooth ? "--contour-threshold" : "--smooth-window";
  if (c.app != nullptr && c.app->count(unused_orientation) > 0) {
    throw BadInput{std::string(unused_orientation) + " does not apply to --orientation " +
                   c.orientation + (smooth ? " (only deviation, threshold)" : " (only smooth)")};
  }
  c.o.frames.smooth_half_window = c.smooth_window >= 0 ? c.smooth_window : 2;
  if (!c.base_T_camera_path.empty()) {
    c.o.base_T_camera = value_or_throw(io::read_pose_json(c.base_T_camera_path, "base_T_camera"));
    check_placement(c.o.base_T_camera, c.base_T_camera_path);
  } else if (robot && frame.default_crop) {
    // The default scene's robot (default_base_T_camera).
    c.o.base_T_camera = default_base_T_camera(c.distance);
    c.default_placement = true;
  }
  if (c.o.scan.orientation == LineOrientation::horizontal && c.base_T_camera_path.empty()) {
    throw BadInput{"--line-orientation horizontal needs --base-T-camera (z up in the base frame)"};
  }
}

Arm<double> make_arm(const std::string& robot) {
  if (robot == "rm65-b") return Arm<double>::from_rm65(rm65::rm65_b());
  if (robot == "rm65-6f") return Arm<double>::from_rm65(rm65::rm65_6f());
  auto urdf = value_or_throw(io::read_urdf(robot));
  return Arm<double>::from_chain(urdf.robot_name + " (" + robot + ")", std::move(urdf.chain));
}

TimingOptions<double> timing_options(const PlanCli& c) {
  TimingOptions<double> to;
  to.scrub_speed = c.speed;
  to.period = c.period_ms * 1e-3;
  to.standoff = c.standoff;
  to.tool = {c.tool_length, c.press_depth};
  return to;
}

void print_skipped(const std::vector<SkippedRange>& skipped, std::size_t pieces, int width) {
  if (skipped.empty()) return;
  const SkipSummary s = summarize(skipped);
  std::printf(
      "  %-*s%zu samples in %zu ranges left out inside lines, scrubbed in %zu pieces (%zu "
      "unreachable, %zu branch flips, %zu pieces too short)\n",
      width - 2, "skipped", s.samples, s.ranges, pieces, s.unreachable, s.branch_flip, s.too_short);
  const std::size_t shown = std::min<std::size_t>(skipped.size(), 12);
  for (std::size_t k = 0; k < shown; ++k) {
    std::printf("  %-*s%s\n", width - 2, "", to_string(skipped[k]).c_str());
  }
  if (shown < skipped.size()) {
    std::printf("  %-*s... and %zu more\n", width - 2, "", skipped.size() - shown);
  }
}

int guarded_main(const char* name, int (*run)(int, char**), int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const AppError& e) {
    if (e.label().empty()) {
      std::fprintf(stderr, "%s: %s\n", name, e.what());
    } else {
      std::fprintf(stderr, "%s: %s: %s\n", name, e.label().c_str(), e.what());
    }
    return e.exit_code();
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: error: %s\n", name, e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s: error: out of memory\n", name);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: internal error: %s\n", name, e.what());
    return 1;
  }
}

}  // namespace scrubplan::app
