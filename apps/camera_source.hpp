// apps/camera_source.hpp — scrubplan-run's --camera: virtual (the virtual depth camera on the
// default scene or --mesh), file:PATH (a cloud or a 16-bit depth image), openni2[:URI] (a
// PrimeSense / Orbbec Astra class device or an .oni recording, when built with libopenni2-dev).
#pragma once

#include <string>

#include "plan_cli.hpp"

namespace scrubplan::app {

/// One frame from `camera` (see above). The file and virtual sources go through load_frame(),
/// so the --cloud/--depth/--mesh options keep working. @throws BadInput (no device, a build
/// without OpenNI2, a bad file).
Frame acquire_frame(const std::string& camera, PlanCli& c);

/// One depth frame from an OpenNI2 device or recording (`uri` empty: the first device) as an
/// organized camera-frame cloud, pinhole intrinsics from the stream's fields of view.
/// @throws BadInput when OpenNI2 is not compiled in, no device opens, or no frame arrives.
Frame grab_openni2(const std::string& uri);

}  // namespace scrubplan::app
