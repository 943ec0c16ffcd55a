// scrubplan/io/frame_source.hpp — one depth frame from where a user has it (compiled:
// scrubplan::io): a file (a PCD or PLY cloud, a 16-bit PNG or TIFF depth image with its
// intrinsics), or the virtual camera on a mesh — the default scene (the MakeHuman back,
// scene/default_scene.hpp) or a given OBJ at a given pose. Every app, bench, test and example
// that needs a frame gets it here: one recipe (OBJ → Loop subdivision → render → depth noise).
//
// Failures are values (io::Result with one line naming the file or the option); the frame is
// always an organized cloud in the camera frame (m), NaN where nothing was measured.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "scrubplan/io/depth_image.hpp"
#include "scrubplan/io/intrinsics.hpp"
#include "scrubplan/io/result.hpp"
#include "scrubplan/scene/depth_noise.hpp"
#include "scrubplan/scene/mesh.hpp"
#include "scrubplan/surface/camera.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace scrubplan::io {

/// The 16-bit image of a frame that came as one (a depth file, a device), with its camera: the
/// planner can read it directly (DepthView), the same plan as its cloud's bit for bit.
struct DepthFrame {
  DepthImage image;
  PinholeIntrinsics<double> K;  ///< sized as the image
  double scale = 0.001;         ///< m per raw unit
};

/// One depth frame.
struct Frame {
  PointCloud<double> cloud;                           ///< organized, camera frame, m
  std::optional<DepthFrame> depth;                    ///< the raw image, when there is one
  std::optional<std::vector<Eigen::Vector3d>> truth;  ///< per-pixel true normals (virtual)
  std::optional<Eigen::AlignedBox3d> default_crop;    ///< default scene: the back, camera frame
  std::string description;                            ///< where it came from, one line
};

/// A data file of the project (the default scene's mesh): $SCRUBPLAN_DATA_DIR, then
/// <prefix>/share/scrubplan/data beside the running program, then the source tree's data/;
/// an error naming the file and SCRUBPLAN_DATA_DIR when none has it.
Result<std::string> find_data_file(const std::string& relative);

/// The default scene's mesh: data/makehuman/base.obj (found by find_data_file), group `body`,
/// in metres (makehuman::kScale); as read, not subdivided.
Result<TriangleMesh<double>> read_default_mesh();

/// A cloud file (.ply by its suffix, else PCD) or a 16-bit depth image (.png, .tif, .tiff) as a
/// frame. A depth image needs `intrinsics` (its size, when given, must match the image); an
/// unorganized cloud is organized by projection through `intrinsics` (with width and height);
/// an organized cloud must match a sized `intrinsics`.
Result<Frame> read_frame(const std::string& path,
                         const std::optional<CameraIntrinsics>& intrinsics = std::nullopt);

/// Depth noise of the virtual camera (scene/depth_noise.hpp).
enum class NoiseModel { d435, kinect, none };
/// "d435", "kinect", "none"; nullopt otherwise.
std::optional<NoiseModel> parse_noise_model(const std::string& name);
const char* to_string(NoiseModel m);
DepthNoiseModel<double> noise_model(NoiseModel m);

/// The virtual camera (see the file comment).
struct VirtualCameraOptions {
  /// An OBJ file to render, with its scale to metres and the groups kept (empty: all); no path:
  /// the default scene (read_default_mesh, the camera default_back_camera(distance), the back's
  /// box as Frame::default_crop).
  std::string mesh_path;
  double mesh_scale = 1.0;
  std::vector<std::string> mesh_groups;
  /// The camera's optical frame in the mesh frame (required with mesh_path).
  std::optional<Eigen::Isometry3d> mesh_T_camera;
  /// Default scene: the camera's distance behind the back (m, finite and > 0).
  double distance = 0.7;
  /// Loop subdivision levels (0..4); −1: 2 for the default scene, 0 for a given mesh.
  int subdivide = -1;
  NoiseModel noise = NoiseModel::d435;
  std::uint64_t seed = 1;
  /// The camera (with width and height); none: PinholeIntrinsics::d435_like().
  std::optional<PinholeIntrinsics<double>> K;
};

/// The frame the virtual camera sees (scene/default_scene.hpp's render_scene), with the true
/// normal of every pixel (outward, toward the camera) as Frame::truth.
Result<Frame> render_frame(const VirtualCameraOptions& options);

}  // namespace scrubplan::io
