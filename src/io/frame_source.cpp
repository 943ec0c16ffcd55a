// src/io/frame_source.cpp — see scrubplan/io/frame_source.hpp.
#include "scrubplan/io/frame_source.hpp"

#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <utility>

#include "scrubplan/io/obj.hpp"
#include "scrubplan/io/pcd.hpp"
#include "scrubplan/io/ply.hpp"
#include "scrubplan/scene/default_scene.hpp"

namespace scrubplan::io {
namespace {

bool has_suffix(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  std::string tail = s.substr(s.size() - suffix.size());
  for (auto& ch : tail) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return tail == suffix;
}

std::string size_text(std::size_t w, std::size_t h) {
  return std::to_string(w) + " x " + std::to_string(h);
}

Result<Frame> cloud_frame(const std::string& path, const std::optional<CameraIntrinsics>& in) {
  auto read = has_suffix(path, ".ply") ? read_ply(path) : read_pcd(path);
  if (!read) return Result<Frame>::failure(read.error());
  auto cloud = std::move(read).value();
  if (!cloud.organized()) {
    if (!in || !in->has_size) {
      return Result<Frame>::failure(path +
                                    ": the cloud is unorganized; give --intrinsics with width and "
                                    "height to organize it by projection");
    }
    cloud = organize(cloud, in->K);
  } else if (in && in->has_size && (in->K.width != cloud.width || in->K.height != cloud.height)) {
    return Result<Frame>::failure(path + ": intrinsics for " +
                                  size_text(in->K.width, in->K.height) + " but the cloud is " +
                                  size_text(cloud.width, cloud.height));
  }
  Frame frame;
  frame.cloud = std::move(cloud);
  frame.description = path;
  return Result<Frame>::success(std::move(frame));
}

Result<Frame> depth_frame(const std::string& path, const std::optional<CameraIntrinsics>& in) {
  if (!in) return Result<Frame>::failure(path + ": a depth image needs --intrinsics");
  auto image = read_depth_image(path);
  if (!image) return Result<Frame>::failure(image.error());
  auto cloud = depth_cloud(image.value(), *in, path);
  if (!cloud) return Result<Frame>::failure(cloud.error());
  Frame frame;
  frame.cloud = std::move(cloud).value();
  DepthFrame d{std::move(image).value(), in->K, in->depth_scale};
  d.K.width = frame.cloud.width;  // depth_cloud checked a given size against the image's
  d.K.height = frame.cloud.height;
  frame.depth = std::move(d);
  frame.description = path;
  return Result<Frame>::success(std::move(frame));
}

}  // namespace

Result<std::string> find_data_file(const std::string& relative) {
  std::vector<std::filesystem::path> roots;
  if (const char* env = std::getenv("SCRUBPLAN_DATA_DIR")) roots.emplace_back(env);
  std::error_code ec;
  const auto exe = std::filesystem::canonical("/proc/self/exe", ec);
  if (!ec) roots.push_back(exe.parent_path().parent_path() / "share" / "scrubplan" / "data");
#ifdef SCRUBPLAN_SOURCE_DATA_DIR
  roots.emplace_back(SCRUBPLAN_SOURCE_DATA_DIR);
#endif
  for (const auto& r : roots) {
    const auto p = r / relative;
    if (std::filesystem::is_regular_file(p, ec)) return Result<std::string>::success(p.string());
  }
  return Result<std::string>::failure("cannot find the default scene's data file " + relative +
                                      " (set SCRUBPLAN_DATA_DIR to the data/ directory)");
}

namespace {
Result<TriangleMesh<double>> read_default_mesh_at(const std::string& path) {
  ObjOptions oo;
  oo.scale = makehuman::kScale;
  oo.groups = {"body"};
  auto obj = read_obj(path, oo);
  if (!obj) return Result<TriangleMesh<double>>::failure(obj.error());
  return Result<TriangleMesh<double>>::success(std::move(obj).value().mesh);
}
}  // namespace

Result<TriangleMesh<double>> read_default_mesh() {
  const auto path = find_data_file("makehuman/base.obj");
  if (!path) return Result<TriangleMesh<double>>::failure(path.error());
  return read_default_mesh_at(path.value());
}

Result<Frame> read_frame(const std::string& path, const std::optional<CameraIntrinsics>& in) {
  if (has_suffix(path, ".png") || has_suffix(path, ".tif") || has_suffix(path, ".tiff")) {
    return depth_frame(path, in);
  }
  return cloud_frame(path, in);
}

std::optional<NoiseModel> parse_noise_model(const std::string& name) {
  if (name == "d435") return NoiseModel::d435;
  if (name == "kinect") return NoiseModel::kinect;
  if (name == "none") return NoiseModel::none;
  return std::nullopt;
}

const char* to_string(NoiseModel m) {
  switch (m) {
    case NoiseModel::d435:
      return "d435";
    case NoiseModel::kinect:
      return "kinect";
    case NoiseModel::none:
      return "none";
  }
  return "?";
}

DepthNoiseModel<double> noise_model(NoiseModel m) {
  switch (m) {
    case NoiseModel::kinect:
      return DepthNoiseModel<double>::kinect_v1();
    case NoiseModel::none:
      return DepthNoiseModel<double>::none();
    case NoiseModel::d435:
      break;
  }
  return DepthNoiseModel<double>::d435_like();
}

Result<Frame> render_frame(const VirtualCameraOptions& o) {
  const bool default_scene = o.mesh_path.empty();
  Frame frame;
  Eigen::Isometry3d mesh_T_camera;
  TriangleMesh<double> mesh;
  if (default_scene) {
    if (!(o.distance > 0 && o.distance <= 1e3)) {
      return Result<Frame>::failure("default scene: the camera distance must be in (0, 1000] m");
    }
    const auto path = find_data_file("makehuman/base.obj");
    if (!path) return Result<Frame>::failure(path.error());
    auto m = read_default_mesh_at(path.value());
    if (!m) return Result<Frame>::failure(m.error());
    mesh = std::move(m).value();
    mesh_T_camera = default_back_camera(o.distance);
    // The back (pelvis to clavicles) as a camera-frame box: the automatic region's crop.
    frame.default_crop = makehuman::back_box_in_camera(mesh_T_camera);
    frame.description = "default scene: MakeHuman back (" + path.value() + "), camera " +
                        std::to_string(o.distance) + " m behind";
  } else {
    if (!o.mesh_T_camera)
      return Result<Frame>::failure(o.mesh_path + ": the camera pose is needed");
    ObjOptions oo;
    oo.scale = o.mesh_scale;
    oo.groups = o.mesh_groups;
    auto obj = read_obj(o.mesh_path, oo);
    if (!obj) return Result<Frame>::failure(obj.error());
    mesh = std::move(obj).value().mesh;
    mesh_T_camera = *o.mesh_T_camera;
    frame.description = o.mesh_path;
  }
  const int levels = o.subdivide >= 0 ? o.subdivide : (default_scene ? 2 : 0);
  if (levels > 4) return Result<Frame>::failure("the subdivision levels must be 0..4");
  const auto K = o.K ? *o.K : PinholeIntrinsics<double>::d435_like();
  if (K.width == 0 || K.height == 0) {
    return Result<Frame>::failure("the virtual camera needs intrinsics with width and height");
  }
  auto scene = render_scene(mesh, levels, K, mesh_T_camera, noise_model(o.noise), o.seed);
  frame.cloud = std::move(scene.noisy.camera_p);
  // The true normal of each pixel, outward = toward the camera for a visible surface.
  frame.truth = std::move(scene.render.smooth_normals);
  frame.description += ", " + std::to_string(scene.skin.triangle_count()) + " triangles (" +
                       std::to_string(levels) + " Loop level(s)), " + to_string(o.noise) +
                       " noise, seed " + std::to_string(o.seed);
  return Result<Frame>::success(std::move(frame));
}

}  // namespace scrubplan::io
