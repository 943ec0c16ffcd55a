// scrubplan/scrubplan.hpp — the umbrella header of the header-only core (scrubplan::core), every
// stage in the paper's order: camera → surface → curve → frames → arm → plan → realtime, and the
// virtual scene the tests and the demo see.
#pragma once

#include "scrubplan/error.hpp"
#include "scrubplan/math.hpp"
#include "scrubplan/version.hpp"

#include "scrubplan/surface/camera.hpp"
#include "scrubplan/surface/cloud.hpp"
#include "scrubplan/surface/dense_normals.hpp"
#include "scrubplan/surface/normal_error.hpp"
#include "scrubplan/surface/normals.hpp"
#include "scrubplan/surface/region.hpp"
#include "scrubplan/surface/scan_lines.hpp"

#include "scrubplan/curve/arc_length.hpp"
#include "scrubplan/curve/bspline.hpp"
#include "scrubplan/curve/interpolation.hpp"

#include "scrubplan/frames/hand_eye.hpp"
#include "scrubplan/frames/pose.hpp"
#include "scrubplan/frames/tool_frame.hpp"

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/arm/clearance.hpp"
#include "scrubplan/arm/kinematics.hpp"
#include "scrubplan/arm/rm65.hpp"
#include "scrubplan/arm/timing.hpp"

#include "scrubplan/plan/plan.hpp"
#include "scrubplan/plan/segmented_plan.hpp"
#include "scrubplan/plan/tracking.hpp"

#include "scrubplan/realtime/realtime_memory.hpp"
#include "scrubplan/realtime/spsc_queue.hpp"
#include "scrubplan/realtime/streaming.hpp"

#include "scrubplan/scene/default_scene.hpp"
#include "scrubplan/scene/depth_noise.hpp"
#include "scrubplan/scene/mesh.hpp"
#include "scrubplan/scene/subdivision.hpp"
#include "scrubplan/scene/virtual_camera.hpp"
