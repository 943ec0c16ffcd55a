// scrubplan/scene/default_scene.hpp — the default scene of the apps, demos, tests and benches:
// the MakeHuman body (data/makehuman/base.obj, CC0; group `body`, decimetres) seen from behind by
// the virtual camera, and the robot placed to reach it — and the one recipe that turns a mesh into
// a frame (Loop subdivision → render → depth noise), used everywhere a scene is rendered.
// Reading the OBJ file is io's (io/frame_source.hpp: io::read_default_mesh, io::render_frame).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "scrubplan/error.hpp"
#include "scrubplan/scene/depth_noise.hpp"
#include "scrubplan/scene/mesh.hpp"
#include "scrubplan/scene/subdivision.hpp"
#include "scrubplan/scene/virtual_camera.hpp"

namespace scrubplan {

/// The default scene: the MakeHuman "hm08" base mesh (data/makehuman/base.obj, group `body`,
/// quads split into triangles) in metres. Figures measured on the file (docs/CAMERA.md).
namespace makehuman {
/// Metres per MakeHuman unit (the file is in decimetres).
inline constexpr double kScale = 0.1;
/// Shoulder-blade height (m, mesh +Y): the midpoint of the `joint-spine-1` landmark
/// (y = 4.3286 dm) and the clavicle landmarks (y = 5.1914 dm).
inline constexpr double kShoulderBladeHeight = 0.4760;
/// Mesh z (m) of the back surface on the spine (x = 0) at kShoulderBladeHeight: the first hit
/// of the ray along +Z through (0, 0.4760, ·) on group `body` (the back faces −Z).
inline constexpr double kBackSurfaceZ = -0.0477;
/// The back, pelvis to clavicles (mesh frame, m; data/README.md §1): |x| < 0.13, y from 0.07 to
/// 0.52, on the back side (z < 0.05).
template <typename Scalar = double>
Eigen::AlignedBox<Scalar, 3> back_box() {
  return {Eigen::Matrix<Scalar, 3, 1>(Scalar(-0.13), Scalar(0.07), Scalar(-0.5)),
          Eigen::Matrix<Scalar, 3, 1>(Scalar(0.13), Scalar(0.52), Scalar(0.05))};
}
/// back_box() in the frame of a camera at `mesh_T_camera`: the axis-aligned box around its
/// eight transformed corners (exact for the default camera, whose axes are the mesh's).
template <typename Scalar = double>
Eigen::AlignedBox<Scalar, 3> back_box_in_camera(
    const Eigen::Transform<Scalar, 3, Eigen::Isometry>& mesh_T_camera) {
  using Box = Eigen::AlignedBox<Scalar, 3>;
  const Box box = back_box<Scalar>();
  const auto camera_T_mesh = mesh_T_camera.inverse();
  Box out;
  for (int c = 0; c < 8; ++c) {
    out.extend(camera_T_mesh * box.corner(static_cast<typename Box::CornerType>(c)));
  }
  return out;
}
}  // namespace makehuman

/// The default camera of the demos and tests: behind the MakeHuman body (mesh in metres) at
/// shoulder-blade height, looking along mesh +Z at the back, `distance` metres from the back
/// surface on the spine. The optical frame is z = +Z, y = −Y (image down = body down),
/// x = y × z = −X: the person's left (+X) appears on the image's left, as seen from behind.
/// Use it with PinholeIntrinsics::d435_like() (640 × 480); at 0.7 m the image spans about
/// 0.73 m × 0.55 m of the back. Returns mesh_T_camera.
/// @throws scrubplan::Error unless distance is finite and > 0.
template <typename Scalar = double>
Eigen::Transform<Scalar, 3, Eigen::Isometry> default_back_camera(Scalar distance = Scalar(0.7)) {
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  detail::require(std::isfinite(distance) && distance > Scalar(0),
                  "default_back_camera: distance must be finite and > 0, got ", distance);
  const auto h = static_cast<Scalar>(makehuman::kShoulderBladeHeight);
  const auto zb = static_cast<Scalar>(makehuman::kBackSurfaceZ);
  return look_at<Scalar>(Point(0, h, zb - distance), Point(0, h, zb), Point(0, -1, 0));
}

/// The default scene's robot: the camera fixed at the robot base (eye-to-hand) looking
/// horizontally at the person; the base `reach_distance` in front of the back along the camera
/// axis, `camera_height` below the camera, and turned by `base_yaw` about its vertical axis
/// (the arm then reaches the back from the side of its workspace, away from the wrist
/// singularity J5 = 0 that a brush pointing straight along the forearm would meet, and away
/// from the ±178° limit of J4). Base frame: z up; camera optical frame: z forward, x right,
/// y down. The defaults (0.50 m, 0.25 m, −0.5 rad) let the RM-65-B follow every scan line of
/// the default scene's camera-facing back (incidence ≤ 60°) without a branch change, with a
/// symmetric 0.10 m brush (PlanOptions::symmetric_tool). Returns base_T_camera (m).
/// @throws scrubplan::Error unless 0 < reach_distance < camera_distance and all are finite.
template <typename Scalar = double>
Eigen::Transform<Scalar, 3, Eigen::Isometry> default_base_T_camera(
    Scalar camera_distance = Scalar(0.7), Scalar reach_distance = Scalar(0.50),
    Scalar camera_height = Scalar(0.25), Scalar base_yaw = Scalar(-0.5)) {
  detail::require(std::isfinite(camera_distance) && std::isfinite(reach_distance) &&
                      std::isfinite(camera_height) && std::isfinite(base_yaw) &&
                      reach_distance > Scalar(0) && reach_distance < camera_distance,
                  "default_base_T_camera: need 0 < reach_distance < camera_distance, got ",
                  reach_distance, ", ", camera_distance);
  Eigen::Transform<Scalar, 3, Eigen::Isometry> unturned =
      Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity();
  Eigen::Matrix<Scalar, 3, 3> R;
  R << 0, 0, 1,  //
      -1, 0, 0,  //
      0, -1, 0;
  unturned.linear() = R;
  unturned.translation() =
      Eigen::Matrix<Scalar, 3, 1>(-(camera_distance - reach_distance), 0, camera_height);
  const Eigen::Transform<Scalar, 3, Eigen::Isometry> turn(
      Eigen::AngleAxis<Scalar>(base_yaw, Eigen::Matrix<Scalar, 3, 1>::UnitZ()));
  return turn * unturned;
}

/// A mesh as the virtual camera sees it: the skin (the mesh Loop-subdivided `levels` times: the
/// MakeHuman body's 1.7 cm quads are a coarse cage of the skin), its exact render by `K` at
/// `mesh_T_camera` (true points and normals), and the frame with the depth noise of `noise`
/// (seeded: the same seed, the same frame).
template <typename Scalar = double>
struct SceneFrame {
  TriangleMesh<Scalar> skin;
  DepthRender<Scalar> render;
  NoisyDepth<Scalar> noisy;
};

/// The recipe (see the file comment). @throws scrubplan::Error on levels outside 0..4 or what
/// render_depth and apply_depth_noise refuse.
template <typename Scalar = double>
SceneFrame<Scalar> render_scene(const TriangleMesh<Scalar>& mesh, int levels,
                                const PinholeIntrinsics<Scalar>& K,
                                const Eigen::Transform<Scalar, 3, Eigen::Isometry>& mesh_T_camera,
                                const DepthNoiseModel<Scalar>& noise, std::uint64_t seed) {
  detail::require(levels >= 0 && levels <= 4, "render_scene: levels must be 0..4, got ", levels);
  SceneFrame<Scalar> out;
  out.skin = levels > 0 ? loop_subdivide(mesh, levels) : mesh;
  out.render = render_depth(out.skin, K, mesh_T_camera);
  out.noisy = apply_depth_noise(out.render, noise, seed);
  return out;
}

}  // namespace scrubplan
