// Example 3 — plan a depth frame from a file: the scan lines and tool frames of a back.
//
//   example_03_plan_a_frame [CLOUD.pcd|CLOUD.ply|DEPTH.png INTRINSICS.json]
//
// The frame is read by io::read_frame (a PCD/PLY cloud, or a 16-bit depth image with its
// intrinsics); without arguments the default scene is rendered (io::render_frame: the MakeHuman
// back, the D435-like camera 0.7 m behind it) and its back box is the crop. plan_frame() finds the
// region (the nearest camera-facing surface), 12 scan lines, their normals and tool frames.
#include <cstdio>
#include <optional>
#include <string>

#include "scrubplan/io/frame_source.hpp"
#include "scrubplan/io/intrinsics.hpp"
#include "scrubplan/plan/plan.hpp"

int main(int argc, char** argv) {
  namespace io = scrubplan::io;
  std::optional<io::CameraIntrinsics> intrinsics;
  if (argc > 2) {
    auto k = io::read_intrinsics(argv[2]);
    if (!k) {
      std::fprintf(stderr, "%s\n", k.error().c_str());
      return 2;
    }
    intrinsics = k.value();
  }
  auto frame = argc > 1 ? io::read_frame(argv[1], intrinsics) : io::render_frame({});
  if (!frame) {
    std::fprintf(stderr, "%s\n", frame.error().c_str());
    return 2;
  }
  const io::Frame& f = frame.value();
  scrubplan::PlanOptions<double> o;  // the automatic region, dual-triangulation normals
  if (f.default_crop) o.box = *f.default_crop;
  o.scan.lines = 12;
  o.normals = scrubplan::GridNormalMethod::dense;
  o.intrinsics = scrubplan::estimate_intrinsics(f.cloud);
  o.frames.mode = scrubplan::OrientationMode::smooth;
  o.frames.smooth_half_window = 10;
  const auto plan = scrubplan::plan_frame(f.cloud, o);
  std::printf("%s\n", f.description.c_str());
  if (!plan.ok()) {
    std::fprintf(stderr, "no plan: %s\n", plan.message.c_str());
    return 3;
  }
  std::size_t posed = 0;
  for (const auto& line : plan.frames) {
    for (const auto& s : line.samples) posed += s.has_pose ? 1 : 0;
  }
  std::printf("region %zu px, %zu lines, %zu tool frames, planned in %.2f ms\n", plan.region.count,
              plan.frames.size(), posed, plan.timings.total * 1e3);
  const auto& first = plan.frames.front().samples.front();
  std::printf("first sample at (%.4f, %.4f, %.4f) m, tool axis (%.3f, %.3f, %.3f)\n",
              first.point.x(), first.point.y(), first.point.z(), first.base_T_tool.linear()(0, 2),
              first.base_T_tool.linear()(1, 2), first.base_T_tool.linear()(2, 2));
  return posed > 0 ? 0 : 1;
}
