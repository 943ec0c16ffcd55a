// apps/plan_cli.hpp — what scrubplan-plan and scrubplan-run share: the frame sources (cloud
// file, depth image, mesh or the default scene through the virtual camera), the planning
// options and their checks, the arm models, the timing options, and the apps' exit codes.
//   exit 0 ok, 2 bad input or arguments (one line on stderr), 3 unreachable (nothing written or
//   sent), 4 (scrubplan-run) the link or the controller failed, 1 internal.
#pragma once

#include <CLI/CLI.hpp>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/arm/timing.hpp"
#include "scrubplan/io/frame_source.hpp"
#include "scrubplan/io/intrinsics.hpp"
#include "scrubplan/io/result.hpp"
#include "scrubplan/plan/plan.hpp"

namespace scrubplan::app {

using scrubplan::kPi;

/// An app's failure: a scrubplan::Error (the one exception type) with its exit code and the
/// word guarded_main() prints before it ("error", "unreachable"; empty: none).
class AppError : public Error {
 public:
  AppError(int exit_code, std::string label, const std::string& message)
      : Error(message), exit_code_(exit_code), label_(std::move(label)) {}
  int exit_code() const { return exit_code_; }
  const std::string& label() const { return label_; }

 private:
  int exit_code_;
  std::string label_;
};
/// Bad input or arguments: exit code 2.
struct BadInput : AppError {
  explicit BadInput(const std::string& message) : AppError(2, "error", message) {}
};
/// A region the arm cannot follow: exit code 3, nothing written.
struct Unreachable : AppError {
  explicit Unreachable(const std::string& message) : AppError(3, "unreachable", message) {}
};
/// The link or the controller failed (scrubplan-run): exit code 4.
struct LinkFailure : AppError {
  explicit LinkFailure(const std::string& message) : AppError(4, "", message) {}
};

/// The apps' exit codes, for their --help footers (see the file comment).
inline constexpr const char* kPlanExitCodes =
    "Exit codes: 0 ok, 2 bad input or arguments or out of memory (one line on stderr, nothing "
    "written), 3 unreachable (nothing written), 1 internal error.";

/// Bounds of the size options (in their --help texts and the README), checked before any work:
/// --step (m), --lines, the samples of all the lines together (ScanLineOptions::max_samples,
/// checked from each line's length / step before it is sampled), --point-spacing (m).
inline constexpr double kMinStep = 1e-5, kMaxStep = 1.0;
inline constexpr std::size_t kMaxLines = 10000;
inline constexpr std::size_t kMaxSamples = 2'000'000;
inline constexpr double kMinPointSpacing = 1e-4, kMaxPointSpacing = 1.0;

/// A number in the shortest form ("1e-05", "0.01", "10000").
inline std::string short_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

/// A CLI11 check: a finite number in [lo, hi] (lo excluded when `open_low`), with a short
/// message ("--step: 1e-09 is outside [1e-05, 1]") instead of CLI::Range's 309-digit bounds.
inline CLI::Validator bounded(double lo, double hi, bool open_low = false) {
  const std::string range =
      (open_low ? "(" : "[") + short_number(lo) + ", " + short_number(hi) + "]";
  return CLI::Validator(
      [lo, hi, open_low, range](std::string& in) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(in.c_str(), &end);
        if (in.empty() || end != in.c_str() + in.size() || !std::isfinite(v))
          return "'" + in.substr(0, 40) + "' is not a finite number";
        if (v < lo || v > hi || (open_low && v == lo)) return in + " is outside " + range;
        return {};
      },
      range);
}
/// The same for positive numbers up to `hi`: (0, hi].
inline CLI::Validator positive(double hi) {
  return bounded(0.0, hi, true);
}

template <typename T>
T value_or_throw(io::Result<T> r) {
  if (!r) throw BadInput{r.error()};
  return std::move(r).value();
}

double seconds_since(std::chrono::steady_clock::time_point t0);
bool has_suffix(const std::string& s, const std::string& suffix);

/// "a,b,c" → N finite numbers. @throws BadInput naming `what`.
template <std::size_t N>
std::array<double, N> parse_list(const std::string& text, const char* what) {
  std::array<double, N> v{};
  std::size_t count = 0, pos = 0;
  while (pos <= text.size()) {
    const std::size_t c = std::min(text.find(',', pos), text.size());
    const std::string cell = text.substr(pos, c - pos);
    pos = c + 1;
    if (count >= N)
      throw BadInput{std::string(what) + ": expected " + std::to_string(N) + " numbers"};
    char* end = nullptr;
    v[count] = std::strtod(cell.c_str(), &end);
    if (cell.empty() || end != cell.c_str() + cell.size() || !std::isfinite(v[count])) {
      throw BadInput{std::string(what) + ": '" + cell + "' is not a finite number"};
    }
    ++count;
  }
  if (count != N)
    throw BadInput{std::string(what) + ": expected " + std::to_string(N) + " numbers"};
  return v;
}

/// One depth frame (io/frame_source.hpp) and how long it took to get (s).
struct Frame : io::Frame {
  double load_seconds = 0;
};

/// plan_frame on the frame as it came: its depth image (DepthView, no cloud needed; the same
/// plan as the cloud's, bit for bit) when it has one, else its cloud.
inline Plan<double> plan_as_acquired(const Frame& frame, const PlanOptions<double>& o) {
  if (frame.depth) {
    return plan_frame(DepthView<double>(frame.depth->image, frame.depth->K, frame.depth->scale), o);
  }
  return plan_frame(frame.cloud, o);
}

/// The planning command line (the option values, then what configure() derives).
struct PlanCli {
  std::string cloud_path, depth_path, intrinsics_path, mesh_path, camera_pose_text, roi_text;
  std::string box_camera_text, box_base_text, base_T_camera_path;
  std::vector<std::string> mesh_groups;
  double mesh_scale = 1.0, distance = 0.7;
  int subdivide = -1;
  std::string noise = "d435";
  std::uint64_t seed = 1;
  bool auto_region_flag = false, serpentine = false;
  PlanOptions<double> o;
  double contour_deg = 5.0;
  double tool_length = 0.10, press_depth = 0.005;
  int median = 5;
  int region_stride = -1;  // --region-stride; unset: 4 with a robot, else 1
  std::size_t lines = 20;
  std::string normals = "dense", orientation, line_orientation = "rows";
  int smooth_window = -1;
  double speed = 0.05, period_ms = 10.0, standoff = 0.03, max_incidence_deg = -1;
  CLI::App* app = nullptr;  // set by add_plan_options: which options were given
  // Derived.
  std::optional<io::CameraIntrinsics> intrinsics;
  bool default_placement = false;
};

/// The frame sources (--cloud | --depth | --mesh, --intrinsics, the virtual camera's options)
/// and the planning options (region, scan lines, normals, tool frames, --base-T-camera).
void add_plan_options(CLI::App& app, PlanCli& c);
/// --speed, --period-ms, --standoff; `what` prefixes their help ("with --robot: ").
void add_motion_options(CLI::App& app, PlanCli& c, const std::string& what);
/// Where the frame comes from; the options that only some sources use.
enum class FrameSource { cloud, depth, mesh, default_scene, device };
/// Refuses an option given on the command line that `source` does not use (--camera-pose on
/// the default scene, --noise/--seed/--subdivide/--mesh-scale with --cloud or --depth, ...),
/// naming it. @throws BadInput.
void check_source_options(const PlanCli& c, FrameSource source);
/// Placements (--base-T-camera, --camera-pose) farther than this from the origin (m) are absurd.
inline constexpr double kMaxPlacementMetres = 100.0;
/// Refuses a non-finite or absurd placement (|t| > kMaxPlacementMetres, a rotation that is not
/// one), naming `what`. @throws BadInput.
void check_placement(const Eigen::Isometry3d& T, const std::string& what);
/// Loads or renders the frame (sets c.intrinsics). @throws BadInput.
Frame load_frame(PlanCli& c);
/// Turns the option values into c.o; `robot`: a robot follows the plan (serpentine, symmetric
/// tool, 60° region bound, region stride 4, the default placement).
/// @throws BadInput.
void configure(PlanCli& c, const Frame& frame, bool robot);
/// rm65-b, rm65-6f or a URDF file. @throws BadInput.
Arm<double> make_arm(const std::string& spec);
TimingOptions<double> timing_options(const PlanCli& c);
/// Prints what the motion left out inside the lines (time_parameterize's pieces): a summary
/// line labelled "skipped" in a label column `width` wide, then one line per range (at most
/// 12, then how many more). Nothing when nothing was skipped.
void print_skipped(const std::vector<SkippedRange>& skipped, std::size_t pieces, int width);
/// The shared main(): runs `run`, maps an AppError to its exit code, another scrubplan::Error to
/// 2 and other exceptions to 1, with one line on stderr prefixed by `name`; out of memory
/// (std::bad_alloc) is exit 2 too.
int guarded_main(const char* name, int (*run)(int, char**), int argc, char** argv);

}  // namespace scrubplan::app
