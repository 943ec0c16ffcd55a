// The default scene of the apps, for tests: the MakeHuman back (CC0, data/makehuman) rendered by
// the D435-like virtual camera 0.7 m behind it, and the back's box in the camera frame.
#pragma once

#include <catch2/catch.hpp>
#include <string>

#include "scrubplan/io/obj.hpp"
#include "scrubplan/scene/subdivision.hpp"
#include "scrubplan/scene/virtual_camera.hpp"

namespace scrubplan::test {

struct BackScene {
  DepthRender<double> render;
  Eigen::AlignedBox3d crop;  ///< the back (pelvis to clavicles), camera frame
};

/// Rendered once per process (Loop-subdivided twice, as the apps' default scene).
inline const BackScene& back_scene() {
  static const BackScene s = [] {
    io::ObjOptions oo;
    oo.scale = makehuman::kScale;
    oo.groups = {"body"};
    auto obj = io::read_obj(std::string(SCRUBPLAN_DATA_DIR) + "/makehuman/base.obj", oo);
    REQUIRE(obj);
    const auto mesh = loop_subdivide(obj.value().mesh, 2);
    const auto T = default_back_camera(0.7);
    return BackScene{render_depth(mesh, PinholeIntrinsics<double>::d435_like(), T),
                     makehuman::back_box_in_camera(T)};
  }();
  return s;
}

}  // namespace scrubplan::test
