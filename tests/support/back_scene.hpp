// The default scene of the apps, for tests: the MakeHuman back (CC0, data/makehuman) rendered by
// the D435-like virtual camera 0.7 m behind it, and the back's box in the camera frame.
#pragma once

#include <catch2/catch.hpp>
#include <utility>

#include "scrubplan/io/frame_source.hpp"
#include "scrubplan/scene/default_scene.hpp"

namespace scrubplan::test {

struct BackScene {
  DepthRender<double> render;
  Eigen::AlignedBox3d crop;  ///< the back (pelvis to clavicles), camera frame
};

/// Rendered once per process (Loop-subdivided twice, as the apps' default scene).
inline const BackScene& back_scene() {
  static const BackScene s = [] {
    auto mesh = io::read_default_mesh();
    REQUIRE(mesh);
    const auto T = default_back_camera(0.7);
    auto scene = render_scene(mesh.value(), 2, PinholeIntrinsics<double>::d435_like(), T,
                              DepthNoiseModel<double>::none(), 0);
    return BackScene{std::move(scene.render), makehuman::back_box_in_camera(T)};
  }();
  return s;
}

}  // namespace scrubplan::test
