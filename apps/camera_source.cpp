// apps/camera_source.cpp — see camera_source.hpp.
#include "camera_source.hpp"

#include <cmath>
#include <limits>
#include <utility>

#ifdef SCRUBPLAN_HAVE_OPENNI2
#include <OpenNI.h>
#endif

namespace scrubplan::app {

Frame acquire_frame(const std::string& camera, PlanCli& c) {
  const bool has_source = !c.cloud_path.empty() || !c.depth_path.empty() || !c.mesh_path.empty();
  if (camera == "virtual") return load_frame(c);
  if (has_source) throw BadInput{"--camera " + camera + " and --cloud/--depth/--mesh: give one"};
  if (camera.rfind("file:", 0) == 0) {
    const std::string path = camera.substr(5);
    if (path.empty()) throw BadInput{"--camera file:PATH needs a path"};
    if (has_suffix(path, ".png") || has_suffix(path, ".tif") || has_suffix(path, ".tiff")) {
      c.depth_path = path;
    } else {
      c.cloud_path = path;
    }
    return load_frame(c);
  }
  if (camera == "openni2" || camera.rfind("openni2:", 0) == 0) {
    const std::string uri = camera.size() > 8 ? camera.substr(8) : std::string();
    check_source_options(c, FrameSource::device);
    return grab_openni2(uri);
  }
  throw BadInput{"--camera: expected virtual, file:PATH or openni2[:URI], got '" + camera + "'"};
}

#ifdef SCRUBPLAN_HAVE_OPENNI2

Frame grab_openni2(const std::string& uri) {
  using namespace openni;
  const auto t0 = std::chrono::steady_clock::now();
  const auto fail = [](const std::string& what) {
    std::string detail = OpenNI::getExtendedError();  // may hold tabs and newlines
    for (auto& ch : detail) {
      if (ch == '\n' || ch == '\t' || ch == '\r') ch = ' ';
    }
    while (!detail.empty() && detail.back() == ' ') detail.pop_back();
    while (!detail.empty() && detail.front() == ' ') detail.erase(detail.begin());
    OpenNI::shutdown();
    throw BadInput{"openni2: " + what + (detail.empty() ? "" : ": " + detail)};
  };
  if (OpenNI::initialize() != STATUS_OK) fail("cannot initialize OpenNI2");
  Device device;
  if (device.open(uri.empty() ? ANY_DEVICE : uri.c_str()) != STATUS_OK) {
    fail(uri.empty() ? "no depth camera found" : "cannot open '" + uri + "'");
  }
  VideoStream depth;
  if (depth.create(device, SENSOR_DEPTH) != STATUS_OK) fail("the device has no depth sensor");
  if (depth.start() != STATUS_OK) fail("cannot start the depth stream");
  VideoStream* streams[] = {&depth};
  int ready = -1;
  VideoFrameRef f;
  if (OpenNI::waitForAnyStream(streams, 1, &ready, 5000) != STATUS_OK ||
      depth.readFrame(&f) != STATUS_OK || !f.isValid()) {
    fail("no depth frame within 5 s");
  }
  const int W = f.getWidth(), H = f.getHeight();
  const PixelFormat pf = f.getVideoMode().getPixelFormat();
  if (pf != PIXEL_FORMAT_DEPTH_1_MM && pf != PIXEL_FORMAT_DEPTH_100_UM) {
    fail("unsupported depth pixel format " + std::to_string(int(pf)));
  }
  const double scale = pf == PIXEL_FORMAT_DEPTH_1_MM ? 1e-3 : 1e-4;
  // Pinhole from the fields of view (OpenNI2 reports no calibrated intrinsics).
  const double fx = 0.5 * W / std::tan(0.5 * double(depth.getHorizontalFieldOfView()));
  const double fy = 0.5 * H / std::tan(0.5 * double(depth.getVerticalFieldOfView()));
  const double cx = 0.5 * (W - 1), cy = 0.5 * (H - 1);
  // The raw image as it came (planned from directly), and its cloud by scrubplan::deproject.
  io::DepthFrame d;
  d.image.width = std::size_t(W);
  d.image.height = std::size_t(H);
  d.image.data.resize(d.image.width * d.image.height);
  const auto* row0 = static_cast<const unsigned char*>(f.getData());
  for (int v = 0; v < H; ++v) {
    const auto* row = reinterpret_cast<const DepthPixel*>(
        row0 + std::size_t(v) * std::size_t(f.getStrideInBytes()));
    for (int u = 0; u < W; ++u)
      d.image.data[std::size_t(v) * d.image.width + std::size_t(u)] = row[u];
  }
  d.K = {std::size_t(W), std::size_t(H), fx, fy, cx, cy};
  d.scale = scale;
  Frame frame;
  frame.cloud = deproject(d.image, d.K, d.scale);
  frame.depth = std::move(d);
  frame.description = "openni2 " + (uri.empty() ? std::string("device") : uri) + ", " +
                      std::to_string(W) + " x " + std::to_string(H);
  depth.stop();
  depth.destroy();
  device.close();
  OpenNI::shutdown();
  frame.load_seconds = seconds_since(t0);
  return frame;
}

#else

Frame grab_openni2(const std::string& uri) {
  (void)uri;
  throw BadInput{
      "openni2: this scrubplan-run was built without OpenNI2 (install libopenni2-dev and "
      "rebuild)"};
}

#endif

}  // namespace scrubplan::app
