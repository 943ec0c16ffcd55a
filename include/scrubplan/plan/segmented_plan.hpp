// scrubplan/plan/segmented_plan.hpp — the paper's segmented interpolation (§4.1, Fig. 8): the frame
// is planned piece by piece so that the arm can move after the first piece while the rest is still
// being planned.
//
// Geometry. Every scan line's data points are cut into segments of N points (the last segment
// takes a short remainder); consecutive segments share their join point. Segment k is fitted by
// the global cubic interpolation through its own points and `overlap` more points past its end
// (so that its end tangent sees the curve ahead), with its start tangent clamped to segment k−1's
// tangent at the join; it is sampled at the constant step l from the join up to its last own
// point. At every join the position is the shared data point (C0 exactly) and the unit tangent is
// the same on both sides (G1 exactly); the step before a join may be shorter, never longer. The
// normals (dual triangulation over the neighbouring lines, or PCA) and the tool frames of a line
// are computed from its samples and its two neighbours' as soon as the line below it is sampled, so
// orientations are continuous across joins exactly as along a single fitted line.
//
// Motion. Every phase of the joint trajectory (approach, scrub, retreat, travel; arm/timing.hpp)
// starts and ends at rest, so the motion can be cut between phases without changing it: chunk 0
// is the start joints alone, the first command (line 0's first air pose, its branch chosen among
// every IK solution by following line 0's poses, the smallest largest joint step winning — what
// time_parameterize() judges its start candidates by); it needs the region, line 0's data
// points and line 0's geometry only, the other lines come after it. Chunk 1 is the rest of line
// 0's approach, chunk 2 its scrub and retreat; chunk i+2 (i ≥ 1) is the travel from line i−1
// plus line i's approach, scrub and retreat, its IK continuing from the joints where the
// previous chunk ended. Chunks are sampled at the controller period; each chunk's first
// setpoint follows the previous chunk's last by one period (both at rest), so the streamed
// setpoints are uniform in time.
//
// Reach. Each line's ends are trimmed to the arm's reach (trim_to_reach: posed samples whose
// contact or standoff pose has no IK solution, from each end inward; trimmed_samples() counts
// them), and a line the arm reaches nowhere is dropped; none within reach is `unreachable`.
// Inside a line, time_parameterize cuts it into pieces where the arm cannot follow it (an
// unreachable stretch, a branch flip: retreat, travel — in joint space through the arm's
// forward kinematics where the branch changes — and approach again; arm/timing.hpp, "Pieces"); a
// chunk then holds every piece of its line, skipped() lists what was left out, and a line
// whose pieces are all skipped gives a chunk without setpoints.
//
// A line that cannot be fitted or sampled is dropped (reported); a failure the pieces cannot
// absorb (a press out of range, an unreachable setpoint) ends the planning with its status and
// message, after the chunks already returned (which end at rest, at the standoff). Units: m,
// rad, s.
#pragma once

#include <chrono>
#include <cstddef>
#include <limits>
#include <numeric>
#include <optional>
#include <string>
#include <vector>

#include "scrubplan/arm/arm.hpp"
#include "scrubplan/arm/timing.hpp"
#include "scrubplan/plan/plan.hpp"

namespace scrubplan {

/// How the data points of a line are cut into segments.
struct SegmentOptions {
  std::size_t points = 16;  ///< N data points per segment (≥ 4)
  std::size_t overlap = 4;  ///< data points past a segment's end included in its fit
};

/// One line sampled segment by segment.
template <typename Scalar>
struct SegmentedSampling {
  bool ok = true;
  std::string message;                        ///< why not, when !ok
  std::vector<ArcSample<Scalar, 3>> samples;  ///< s continuous over the whole line
  std::vector<std::size_t> joins;             ///< sample index of every interior join
  std::size_t segments = 0;
  Scalar max_join_tangent_angle = 0;   ///< rad, between the two sides of a join
  Scalar max_join_gap = 0;             ///< m, between the two sides of a join
  Scalar max_interpolation_error = 0;  ///< Fig. 4 over the segments (m)
};

/// Samples the polyline `data` (3 × n, n ≥ 2) segment by segment (see the file comment).
/// @throws scrubplan::Error if options.points < 4.
template <typename Scalar>
SegmentedSampling<Scalar> sample_segmented(const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& data,
                                           Scalar step, const SegmentOptions& options,
                                           InterpolationOptions<Scalar, 3> interpolation = {},
                                           const StepperOptions<Scalar>& stepper = {}) {
  detail::require(options.points >= 4, "sample_segmented: segments need at least 4 points, got ",
                  options.points);
  SegmentedSampling<Scalar> out;
  const auto n = static_cast<std::size_t>(data.cols());
  if (n < 2) {
    out.ok = false;
    out.message = "fewer than 2 data points";
    return out;
  }
  std::optional<Eigen::Vector3<Scalar>> tangent_in;
  Eigen::Vector3<Scalar> point_in = Eigen::Vector3<Scalar>::Zero();
  Scalar s0 = 0;
  std::size_t a = 0;
  const std::size_t stride = options.points - 1;
  while (a + 1 < n) {
    std::size_t b = std::min(n - 1, a + stride);
    if (n - 1 - b < options.points / 2) b = n - 1;  // a short remainder joins this segment
    const std::size_t e = std::min(n - 1, b + options.overlap);
    InterpolationOptions<Scalar, 3> io = interpolation;
    io.start_tangent = tangent_in;
    io.end_tangent.reset();
    const auto fit = interpolate(data.middleCols(Eigen::Index(a), Eigen::Index(e - a + 1)), io);
    if (!fit.ok()) {
      out.ok = false;
      out.message = "segment " + std::to_string(out.segments) + ": " + fit.message;
      return out;
    }
    // ū of the segment's own last point (b − a points in, counting merged duplicates out).
    Scalar u_end = 1;
    for (std::size_t k = 0; k < fit.kept.size(); ++k) {
      if (std::size_t(fit.kept[k]) <= b - a) u_end = fit.params[k];
    }
    auto smp = sample_arc_length(*fit.spline, step, stepper);
    if (!smp.ok()) {
      out.ok = false;
      out.message = "segment " + std::to_string(out.segments) + ": " + smp.message;
      return out;
    }
    if (e > b) {
      // Cut at ū_end: keep the samples before it and end exactly there.
      std::size_t keep = 0;
      while (keep < smp.samples.size() && smp.samples[keep].u < u_end) ++keep;
      smp.samples.resize(keep);
      const auto d = fit.spline->template derivatives<1>(u_end);
      ArcSample<Scalar, 3> last;
      last.u = u_end;
      last.point = d[0];
      last.tangent = d[1].normalized();
      last.s =
          smp.samples.empty()
              ? Scalar(0)
              : smp.samples.back().s + arc_length_between(*fit.spline, smp.samples.back().u, u_end);
      smp.samples.push_back(last);
    }
    const auto err = interpolation_error(fit, smp);
    out.max_interpolation_error = std::max(out.max_interpolation_error, err.max);
    if (tangent_in) {
      const auto& first = smp.samples.front();
      out.max_join_gap = std::max(out.max_join_gap, (first.point - point_in).norm());
      out.max_join_tangent_angle = std::max(
          out.max_join_tangent_angle,
          std::atan2(first.tangent.cross(*tangent_in).norm(), first.tangent.dot(*tangent_in)));
      out.joins.push_back(out.samples.size() - 1);
    }
    for (std::size_t k = tangent_in ? 1 : 0; k < smp.samples.size(); ++k) {
      ArcSample<Scalar, 3> x = smp.samples[k];
      x.s += s0;
      out.samples.push_back(x);
    }
    s0 = out.samples.back().s;
    point_in = out.samples.back().point;
    tangent_in = out.samples.back().tangent;
    ++out.segments;
    a = b;
  }
  return out;
}

/// One piece of the motion: the setpoints of one scan line (and the travel to it).
template <typename Scalar>
struct MotionChunk {
  std::size_t line = 0;                     ///< kept-line index
  std::vector<Setpoint<Scalar>> setpoints;  ///< t from the start of the whole motion
  /// The line's tool frames (base frame), on the chunk that scrubs it (empty on chunk 0, the
  /// approach to line 0).
  PathFrames<Scalar> frames;
  double planning_seconds = 0;  ///< wall time spent on this chunk (geometry + timing)
  double geometry_seconds = 0;  ///< of which fit, samples, normals, frames
  std::size_t segments = 0;     ///< geometry segments of its line
};

enum class SegmentedStatus {
  ok,
  no_region,
  no_lines,
  no_intrinsics,
  unreachable,
  discontinuous,
  bad_press,
  too_long,   ///< a line's motion would take longer than TimingOptions::max_duration
  obstructed  ///< a setpoint would bring the tool or forearm too near the observed scene
};

inline const char* to_string(SegmentedStatus s) {
  switch (s) {
    case SegmentedStatus::ok:
      return "ok";
    case SegmentedStatus::no_region:
      return "no region";
    case SegmentedStatus::no_lines:
      return "no scan line";
    case SegmentedStatus::no_intrinsics:
      return "no intrinsics";
    case SegmentedStatus::unreachable:
      return "unreachable";
    case SegmentedStatus::discontinuous:
      return "discontinuous";
    case SegmentedStatus::bad_press:
      return "press out of range";
    case SegmentedStatus::too_long:
      return "too long";
    case SegmentedStatus::obstructed:
      return "obstructed";
  }
  return "unknown";
}

/// The segmented planner of one frame: prepare() once, then next() until it returns nullopt.
/// `Source` is the organized cloud: a PointCloud<Scalar>, or a DepthView<Scalar> (the camera's
/// depth image, planned without deprojecting it: the same chunks, bit for bit).
/// Not thread-safe; the producer thread owns it. Keeps references to the cloud and the arm.
template <typename Scalar, typename Source = PointCloud<Scalar>>
class SegmentedPlanner {
 public:
  using Vec = Eigen::VectorX<Scalar>;

  /// Dense normals are computed per line on the band of image rows its samples cover (plus the
  /// estimator's reach), so they equal plan_frame's at the samples.
  /// @throws scrubplan::Error if the segment options are invalid.
  SegmentedPlanner(const Source& camera_cloud, PlanOptions<Scalar> plan, const Arm<Scalar>& arm,
                   TimingOptions<Scalar> timing, SegmentOptions segments = {})
      : cloud_(camera_cloud),
        plan_(std::move(plan)),
        arm_(arm),
        timing_(std::move(timing)),
        seg_(segments) {
    detail::require(seg_.points >= 4, "SegmentedPlanner: segments need at least 4 data points");
  }
  // The line extractor refers to the region: the planner stays where it was built.
  SegmentedPlanner(const SegmentedPlanner&) = delete;
  SegmentedPlanner& operator=(const SegmentedPlanner&) = delete;

  /// The region and line 0's data points (the other lines come with the second next(), after
  /// the first command). false: status() and message() say why.
  bool prepare() {
    const auto t0 = std::chrono::steady_clock::now();
    PlanOptions<Scalar> o = plan_;
    o.scan.fit = false;
    if (o.region == RegionMode::automatic) {
      // The automatic region's rows are filled as the lines read them: line 0 needs its own
      // row (and the region's first and last), the other lines come after the first command.
      region_rows_.emplace(cloud_, detail::auto_region_options(o));
      if (!region_rows_->ok()) return fail(SegmentedStatus::no_region, region_rows_->message());
    } else {
      std::string why;
      auto region = plan_region(cloud_, o, why);
      if (!region) return fail(SegmentedStatus::no_region, why);
      region_ = std::move(*region);
    }
    if (o.normals == GridNormalMethod::dense) {
      K_ = detail::intrinsics_of(cloud_, o);
      if (!K_) {
        return fail(
            SegmentedStatus::no_intrinsics,
            "dense normals need the camera intrinsics, and the cloud is not a pinhole grid");
      }
    }
    ScanLineOptions<Scalar> scan = o.scan;
    if (scan.orientation == LineOrientation::horizontal) scan.frame_T_camera = o.base_T_camera;
    if (region_rows_) {
      extractor_.emplace(cloud_, *region_rows_, scan);
    } else {
      extractor_.emplace(cloud_, region_, scan);
    }
    if (!have_line(0)) {
      return fail(SegmentedStatus::no_lines,
                  "no scan line kept (" + std::to_string(lines_.dropped.size()) + " dropped)");
    }
    prepare_seconds_ = seconds_since(t0);
    prepared_ = true;
    return true;
  }

  /// The next chunk, or nullopt when the motion is complete (status() ok) or planning failed.
  std::optional<MotionChunk<Scalar>> next() {
    detail::require(prepared_, "SegmentedPlanner::next: call prepare() first");
    if (status_ != SegmentedStatus::ok) return std::nullopt;
    const auto t0 = std::chrono::steady_clock::now();
    // After the first command: every other line's data points.
    if (last_q_) have_line(std::numeric_limits<std::size_t>::max());
    std::optional<PathFrames<Scalar>> next_frames;
    if (!rest_of_line_) {
      next_frames = next_line();
      if (!next_frames) return std::nullopt;
    }
    const std::size_t i = rest_of_line_ ? cursor_ - 1 : cursor_++;
    PathFrames<Scalar> frames = rest_of_line_ ? std::move(*rest_of_line_) : std::move(*next_frames);
    rest_of_line_.reset();
    const double geometry = seconds_since(t0);
    MotionChunk<Scalar> chunk;
    chunk.line = i;
    chunk.segments = sampled_[i]->segments;
    if (!last_q_) {
      if (!first_command(chunk, frames, i)) return std::nullopt;
      return timed(std::move(chunk), t0, geometry);
    }
    JointTrajectory<Scalar> tp;
    Keep keep = Keep::all;
    if (!time_chunk(frames, i, tp, keep)) return std::nullopt;
    take_setpoints(tp, keep, i, chunk);
    // Where the arm is: the last sample the chunk retreats from (the end of its last piece).
    for (auto it = chunk.setpoints.rbegin(); it != chunk.setpoints.rend(); ++it) {
      if (it->phase == Phase::retreat && it->index < frames.samples.size()) {
        last_sample_ = frames.samples[it->index];
        break;
      }
    }
    if (!rest_of_line_) chunk.frames = std::move(frames);
    return timed(std::move(chunk), t0, geometry);
  }

  SegmentedStatus status() const { return status_; }
  const std::string& message() const { return message_; }
  /// The kept scan lines: line 0 alone after prepare(), all of them from the second next() on.
  std::size_t line_count() const { return lines_.lines.size(); }
  const ScanLines<Scalar>& lines() const { return lines_; }
  const std::vector<DroppedLine>& dropped() const { return dropped_; }
  /// The segmented sampling of kept line i, once next() has reached it (nullopt before, or if
  /// the line was dropped).
  const std::optional<SegmentedSampling<Scalar>>& sampling(std::size_t i) const {
    return sampled_.at(i);
  }
  std::size_t setpoints_emitted() const { return emitted_; }
  double prepare_seconds() const { return prepare_seconds_; }
  double planning_seconds() const { return planning_seconds_; }  ///< next() time, summed
  double geometry_seconds() const { return geometry_seconds_; }  ///< its geometry part
  Scalar max_speed_ratio() const { return max_speed_ratio_; }
  Scalar max_accel_ratio() const { return max_accel_ratio_; }
  std::size_t ik_calls() const { return ik_calls_; }
  /// Posed samples taken off line ends out of the arm's reach (trim_to_reach), and on how many
  /// lines.
  std::size_t trimmed_samples() const { return trimmed_samples_; }
  std::size_t trimmed_lines() const { return trimmed_lines_; }
  /// What the motion left out inside the lines so far (by kept-line index; see "Pieces" in
  /// arm/timing.hpp): unreachable stretches, branch flips, pieces too short. Lines dropped whole
  /// are in dropped(), trimmed ends in trimmed_samples().
  const std::vector<SkippedRange>& skipped() const { return skipped_; }
  /// Pieces scrubbed so far (one per line the arm follows whole).
  std::size_t pieces() const { return pieces_; }
  /// The contact point below the first command (chunk 0's setpoint; nullopt before it): the
  /// target surface of the move to start (check_joint_move).
  const std::optional<Eigen::Vector3<Scalar>>& first_contact() const { return first_contact_; }
  /// The observed scene every motion is checked against (built on the first call; nullptr when
  /// TimingOptions::clearance is off) — for check_joint_move of the move to start.
  const ClearanceMap<Scalar>* clearance_map() { return scene().map; }

 private:
  // Which setpoints of a chunk's timing (time_chunk) the chunk keeps.
  enum class Keep {
    all,
    approach,        ///< chunk 1: the approach to line 0 after its setpoint 0
    after_approach,  ///< chunk 2: line 0 after its approach
    from_travel,     ///< a later chunk: from the travel to its line on
  };

  // The frames of the next line with a usable geometry (cursor_ on it), dropping those that
  // cannot be sampled and those the arm reaches nowhere (reported in dropped_). nullopt when no
  // line is left: the motion is complete, or (no first command yet) failed for want of a line.
  std::optional<PathFrames<Scalar>> next_line() {
    std::optional<PathFrames<Scalar>> next_frames;
    for (; have_line(cursor_); ++cursor_) {
      if (!sample(cursor_)) continue;
      next_frames = frames_of(cursor_);
      if (next_frames->report.with_pose > 0) break;
      const std::size_t out = next_frames->report.out_of_reach;
      dropped_.push_back({double(lines_.lines[cursor_].level),
                          out > 0 ? std::to_string(out) + " samples, all out of the arm's reach"
                                  : std::string("no sample with a pose")});
      next_frames.reset();
    }
    if (!next_frames) {
      if (!last_q_ && trimmed_lines_ > 0) {
        fail(SegmentedStatus::unreachable, "no line within the arm's reach: every sample of " +
                                               std::to_string(trimmed_lines_) + " lines trimmed (" +
                                               std::to_string(trimmed_samples_) + " samples)");
      } else if (!last_q_) {
        fail(SegmentedStatus::no_lines,
             "no line with a pose (" + std::to_string(dropped_.size()) + " dropped)");
      }
    }
    return next_frames;
  }

  // Chunk 0 (line i = 0, `frames`): the start joints alone (the first air pose), the first
  // command (a controller moves there with a planned move before streaming). The start branch:
  // every IK solution of the first air pose, followed over the line's poses; the one with the
  // smallest largest joint step wins (as time_parameterize judges its start candidates). Keeps
  // the line's frames for chunks 1 and 2. false (the status set) without a start.
  bool first_command(MotionChunk<Scalar>& chunk, PathFrames<Scalar>& frames, std::size_t i) {
    const PathSample<Scalar>* first_pose = nullptr;
    for (const auto& smp : frames.samples) {
      if (smp.has_pose) {
        first_pose = &smp;
        break;
      }
    }
    if (!first_pose) {
      fail(SegmentedStatus::unreachable, "line " + std::to_string(i) + ": no sample with a pose");
      return false;
    }
    const auto start = choose_start(frames, *first_pose, i);
    if (!start) return false;
    Setpoint<Scalar> sp;
    sp.t = 0;
    sp.phase = Phase::approach;
    sp.line = i;
    sp.base_T_flange = at_press(*first_pose, -timing_.standoff, timing_.tool.tool_length);
    sp.q = *start;
    sp.press = -timing_.standoff;
    chunk.setpoints.push_back(std::move(sp));
    ++emitted_;
    last_q_ = start_q_ = *start;
    first_pose_ = *first_pose;
    first_contact_ = first_pose->point;
    rest_of_line_ = std::move(frames);
    return true;
  }

  // The timing of the chunk after the first command for line i (`frames`), and which of its
  // setpoints the chunk keeps:
  //   chunk 1  the approach to line 0 from the start joints (its setpoint 0 is chunk 0's, the
  //            same joints); line 0's frames kept for chunk 2;
  //   chunk 2  the rest of line 0 (its scrub and retreat), from the same start;
  //   later    from where the arm is: the previous line's last pose alone (its phases are cut
  //            off), the travel, then this line.
  // false (the status set) where the timing fails.
  bool time_chunk(PathFrames<Scalar>& frames, std::size_t i, JointTrajectory<Scalar>& tp,
                  Keep& keep) {
    if (first_pose_) {
      PathFrames<Scalar> one;
      one.samples.push_back(*first_pose_);
      one.report.samples = one.report.with_pose = 1;
      first_pose_.reset();
      const Vec q0 = *start_q_;
      tp = time_parameterize(std::vector<PathFrames<Scalar>>{one}, ik_from(q0), arm_.limits(),
                             timing_, std::vector<Vec>{q0}, fk(), scene());
      keep = Keep::approach;
      rest_of_line_ = std::move(frames);
      if (tp.status == TimingStatus::ok &&
          (tp.setpoints.empty() || (tp.setpoints[0].q - q0).cwiseAbs().maxCoeff() > Scalar(1e-9))) {
        status_ = SegmentedStatus::discontinuous;
        message_ =
            "line " + std::to_string(i) + ": the approach does not start at the start joints";
        return false;
      }
    } else if (start_q_) {
      const Vec q0 = *start_q_;
      tp = time_parameterize(std::vector<PathFrames<Scalar>>{frames}, ik_from(q0), arm_.limits(),
                             timing_, std::vector<Vec>{q0}, fk(), scene());
      keep = Keep::after_approach;
      start_q_.reset();
    } else {
      PathFrames<Scalar> from;
      from.samples.push_back(last_sample_);
      from.report.samples = from.report.with_pose = 1;
      tp = time_parameterize(std::vector<PathFrames<Scalar>>{from, frames}, ik_from(*last_q_),
                             arm_.limits(), timing_, {}, fk(), scene());
      keep = Keep::from_travel;
    }
    if (tp.status != TimingStatus::ok) {
      status_ = tp.status == TimingStatus::unreachable     ? SegmentedStatus::unreachable
                : tp.status == TimingStatus::discontinuous ? SegmentedStatus::discontinuous
                : tp.status == TimingStatus::too_long      ? SegmentedStatus::too_long
                : tp.status == TimingStatus::obstructed    ? SegmentedStatus::obstructed
                                                           : SegmentedStatus::bad_press;
      message_ = "line " + std::to_string(i) + ": " + tp.message;
      return false;
    }
    return true;
  }

  // Moves the setpoints `keep` selects from `tp` (line i's timing) into `chunk`, renumbered in
  // time after those emitted so far (one period apart), and adds what the timing left out, its
  // pieces and figures to the planner's totals.
  void take_setpoints(JointTrajectory<Scalar>& tp, Keep keep, std::size_t i,
                      MotionChunk<Scalar>& chunk) {
    // Which setpoints of `tp` this chunk keeps: [first, last).
    std::size_t first = 0, last = tp.setpoints.size();
    const auto phase_at = [&](std::size_t k) { return tp.setpoints[k].phase; };
    switch (keep) {
      case Keep::all:
        break;
      case Keep::approach:
        // The approach after its setpoint 0 (chunk 0). Both calls time it identically from
        // t = 0, so chunk 2 picks up at the very next period of the same motion.
        first = 1;
        last = 0;
        while (last < tp.setpoints.size() && phase_at(last) == Phase::approach) ++last;
        last = std::max(last, first);
        break;
      case Keep::after_approach:
        while (first < tp.setpoints.size() && phase_at(first) == Phase::approach) ++first;
        break;
      case Keep::from_travel:
        // No travel: every piece of this line was skipped (the chunk has no setpoints).
        while (first < tp.setpoints.size() && phase_at(first) != Phase::travel) ++first;
        break;
    }
    // What this line's timing left out, and its pieces (in {from, line}: line 1; the approach
    // alone, chunk 1, scrubs nothing: chunk 2 reports line 0).
    if (keep != Keep::approach) {
      const std::size_t own = keep == Keep::from_travel ? 1 : 0;
      for (SkippedRange r : tp.skipped) {
        if (r.line != own) continue;
        r.line = i;
        skipped_.push_back(r);
      }
      pieces_ += tp.pieces - std::min<std::size_t>(tp.pieces, own);
    }
    max_speed_ratio_ = std::max(max_speed_ratio_, tp.max_speed_ratio);
    max_accel_ratio_ = std::max(max_accel_ratio_, tp.max_accel_ratio);
    ik_calls_ += tp.ik_calls;
    chunk.setpoints.reserve(last > first ? last - first : 0);
    for (std::size_t k = first; k < last; ++k) {
      Setpoint<Scalar> sp = std::move(tp.setpoints[k]);
      sp.t = Scalar(emitted_) * timing_.period;
      if (sp.line > 0 || last_q_) sp.line = i;  // time_parameterize numbered {from, line} 0, 1
      chunk.setpoints.push_back(std::move(sp));
      ++emitted_;
    }
    if (!chunk.setpoints.empty()) last_q_ = chunk.setpoints.back().q;
  }

  static double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  // Stamps a finished chunk with its planning times and adds them to the totals.
  MotionChunk<Scalar> timed(MotionChunk<Scalar> chunk, std::chrono::steady_clock::time_point t0,
                            double geometry) {
    chunk.planning_seconds = seconds_since(t0);
    chunk.geometry_seconds = geometry;
    planning_seconds_ += chunk.planning_seconds;
    geometry_seconds_ += geometry;
    return chunk;
  }
  bool fail(SegmentedStatus s, std::string why) {
    status_ = s;
    message_ = std::move(why);
    return false;
  }

  // The arm's forward kinematics (time_parameterize's joint-space travel between pieces).
  auto fk() const {
    return [this](const Vec& q) { return arm_.forward(q); };
  }

  // The observed scene (the whole cloud, in the base frame) and the arm's forearm that every
  // motion keeps its clearance from (TimingOptions::clearance): the map is built at the first
  // timing, after the first command.
  SceneClearance<Scalar> scene() {
    if (!timing_.clearance.enabled) return {};
    if (!scene_map_) {
      scene_map_ = ClearanceMap<Scalar>::build(cloud_, plan_.base_T_camera, timing_.clearance);
    }
    return {&*scene_map_, arm_.forearm_fn()};
  }

  // The arm's IK, continuing from `q0` where time_parameterize has no reference (its first pose).
  auto ik_from(Vec q0) const {
    return [this, q0 = std::move(q0)](const Pose3<Scalar>& T, const Vec* previous) {
      return arm_.inverse(T, previous ? previous : &q0);
    };
  }

  // The start joints for line i: the IK solution of its first air pose from which following the
  // line's poses (IK continuation) has the smallest largest single-joint step. nullopt (and the
  // status set) when no solution follows the whole line.
  std::optional<Vec> choose_start(const PathFrames<Scalar>& frames, const PathSample<Scalar>& first,
                                  std::size_t i) {
    const auto starts =
        arm_.inverse_all(at_press(first, -timing_.standoff, timing_.tool.tool_length));
    std::vector<std::size_t> follow;  // the posed samples
    for (std::size_t k = 0; k < frames.samples.size(); ++k) {
      if (frames.samples[k].has_pose) follow.push_back(k);
    }
    if (starts.empty()) {
      fail(SegmentedStatus::unreachable, "line " + std::to_string(i) +
                                             ": unreachable pose at line " + std::to_string(i) +
                                             ", sample " + std::to_string(follow.front()) +
                                             " (the first pose has no IK solution)");
      return std::nullopt;
    }
    // A candidate is judged by how many of the posed samples it follows (up to the first without
    // a solution: a line cut into pieces is followed up to its first cut), then by its largest
    // step, then by its place in inverse_all's order (ties are common — wrist-flip twins have
    // equal steps — and time_parameterize breaks them by that order). The winner is exactly the
    // one following every candidate in full would give; to get there with fewer IK calls, every
    // candidate first follows the first few samples (a probe), then the candidates go on in the
    // order of their probes, and once one has followed every sample, each later pass stops as
    // soon as its largest step makes it lose (branch and bound).
    struct Follow {
      Vec q;
      Scalar worst = 0;
      std::size_t reached = 0;  // samples of `follow` followed
      bool stopped = false;     // no solution at follow[reached]
    };
    std::vector<Follow> cands(starts.size());
    const auto advance = [&](Follow& c, std::size_t until, const auto& stop_early) {
      while (!c.stopped && c.reached < until) {
        ++ik_calls_;
        const auto next = arm_.inverse(frames.samples[follow[c.reached]].base_T_flange, &c.q);
        if (!next) {
          c.stopped = true;
          break;
        }
        c.worst = std::max(c.worst, (*next - c.q).cwiseAbs().maxCoeff());
        c.q = *next;
        ++c.reached;
        if (stop_early(c)) return false;
      }
      return true;
    };
    const std::size_t probe = std::min<std::size_t>(8, follow.size());
    for (std::size_t j = 0; j < starts.size(); ++j) {
      cands[j].q = starts[j];
      advance(cands[j], probe, [](const Follow&) { return false; });
    }
    std::vector<std::size_t> order(starts.size());
    std::iota(order.begin(), order.end(), std::size_t(0));
    // a before b: more samples followed, then the smaller largest step, then inverse_all's order.
    const auto before = [&](std::size_t a, std::size_t b) {
      if (cands[a].reached != cands[b].reached) return cands[a].reached > cands[b].reached;
      if (cands[a].worst != cands[b].worst) return cands[a].worst < cands[b].worst;
      return a < b;
    };
    std::sort(order.begin(), order.end(), before);
    std::optional<std::size_t> best_j;
    for (std::size_t j : order) {
      Follow& c = cands[j];
      const bool full = best_j && cands[*best_j].reached == follow.size();
      // Once the best has followed every sample, a candidate loses as soon as its largest step
      // passes the best's (or equals it, when it comes later in inverse_all's order).
      const auto loses = [&](const Follow& f) {
        if (!full) return false;
        const Follow& b = cands[*best_j];
        return f.worst > b.worst || (f.worst == b.worst && j > *best_j);
      };
      if (loses(c)) continue;
      if (!advance(c, follow.size(), loses)) continue;
      if (!best_j || before(j, *best_j)) best_j = j;
    }
    return starts[*best_j];  // set: the first candidate in `order` never loses
  }

  // Samples line i (once); false if it cannot be (then it is dropped).
  bool sample(std::size_t i) {
    if (!have_line(i)) return false;
    if (sampled_[i]) return sampled_[i]->ok;
    const auto& line = lines_.lines[i];
    sampled_[i] = sample_segmented(line.data, plan_.scan.step, seg_, plan_.scan.interpolation,
                                   plan_.scan.stepper);
    if (!sampled_[i]->ok) {
      dropped_.push_back({double(line.level), sampled_[i]->message});
      return false;
    }
    return true;
  }
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> points_of(std::size_t i) const {
    const auto& smp = sampled_[i]->samples;
    Eigen::Matrix<Scalar, 3, Eigen::Dynamic> P(3, Eigen::Index(smp.size()));
    for (std::size_t k = 0; k < smp.size(); ++k) P.col(Eigen::Index(k)) = smp[k].point;
    return P;
  }
  // Normals and frames of line i from its samples and its kept neighbours'.
  PathFrames<Scalar> frames_of(std::size_t i) {
    std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>> grid;
    std::size_t own = 0;
    const bool dense = plan_.normals == GridNormalMethod::dense;
    for (std::size_t j = i > 0 ? i - 1 : 0; j <= i + 1 && have_line(j); ++j) {
      if (j != i && (dense || !sample(j))) continue;
      if (j == i) own = grid.size();
      grid.push_back(points_of(j));
    }
    GridNormalOptions<Scalar> no = plan_.normal_options;
    no.viewpoint.setZero();
    GridNormals<Scalar> normals;
    if (plan_.normals == GridNormalMethod::dense) {
      // The rows the line's samples fall on, widened by the smoothing window's reach.
      // (The region's rows are exact; its columns may be a superset while it fills.)
      const PixelRect& bounds = region().bounds;
      std::size_t v_lo = bounds.v1, v_hi = bounds.v0;
      for (Eigen::Index k = 0; k < grid[own].cols(); ++k) {
        if (const auto uv = K_->project(grid[own].col(k))) {
          const double v = std::round(double((*uv)(1)));
          if (v < 0) continue;
          v_lo = std::min(v_lo, std::size_t(v));
          v_hi = std::max(v_hi, std::size_t(v));
        }
      }
      PixelRect band = bounds;
      const std::size_t reach = std::size_t(std::max(0, plan_.dense.smoothing)) + 2;
      if (v_lo <= v_hi) {
        band.v0 = std::max(band.v0, v_lo > reach ? v_lo - reach : 0);
        band.v1 = std::min(band.v1, v_hi + reach + 1);
      }
      const std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>> one{grid[own]};
      normals = detail::dense_at_samples(cloud_, band, one, *K_, plan_.dense);
      own = 0;
    } else {
      normals = plan_.normals == GridNormalMethod::pca ? pca_grid_normals(grid, no)
                                                       : dual_triangulation_normals(grid, no);
    }
    const auto& smp = sampled_[i]->samples;
    Eigen::Matrix<Scalar, 3, Eigen::Dynamic> tangents(3, Eigen::Index(smp.size()));
    for (std::size_t k = 0; k < smp.size(); ++k) tangents.col(Eigen::Index(k)) = smp[k].tangent;
    PathFrames<Scalar> f = plan_tool_frames(grid[own], tangents, normals.normals[own], plan_.frames,
                                            plan_.base_T_camera);
    if (plan_.symmetric_tool && lines_.lines[i].reversed) turn_symmetric_tool(f);
    const ReachTrim t = trim_to_reach(
        f,
        [this](const Pose3<Scalar>& T, const Vec* previous) {
          ++ik_calls_;
          return arm_.inverse(T, previous);
        },
        timing_);
    if (t.total() > 0) ++trimmed_lines_;
    trimmed_samples_ += t.total();
    return f;
  }

  // Extracts kept lines until line i exists (or every level is done); false if there is none.
  bool have_line(std::size_t i) {
    while (lines_.lines.size() <= i && extractor_ && !extractor_->done()) {
      auto line = extractor_->next();
      lines_.dropped = extractor_->dropped();
      if (!line) break;
      lines_.lines.push_back(std::move(*line));
      sampled_.emplace_back();
    }
    return i < lines_.lines.size();
  }

  const Source& cloud_;
  PlanOptions<Scalar> plan_;
  const Arm<Scalar>& arm_;
  TimingOptions<Scalar> timing_;
  SegmentOptions seg_;
  ScanLines<Scalar> lines_;
  // The region: filled row by row as the lines need it (automatic), or whole (rect, box).
  const RegionMask& region() const { return region_rows_ ? region_rows_->mask() : region_; }
  RegionMask region_;
  std::optional<AutoRegionRows<Scalar, Source>> region_rows_;
  std::optional<ScanLineExtractor<Scalar, Source>> extractor_;  // over region()
  std::optional<PinholeIntrinsics<Scalar>> K_;
  std::optional<ClearanceMap<Scalar>> scene_map_;
  std::optional<Eigen::Vector3<Scalar>> first_contact_;
  std::vector<std::optional<SegmentedSampling<Scalar>>> sampled_;
  std::vector<DroppedLine> dropped_;
  bool prepared_ = false;
  SegmentedStatus status_ = SegmentedStatus::ok;
  std::string message_;
  std::size_t cursor_ = 0, emitted_ = 0, ik_calls_ = 0, trimmed_samples_ = 0, trimmed_lines_ = 0;
  std::size_t pieces_ = 0;
  std::vector<SkippedRange> skipped_;
  std::optional<Vec> last_q_;
  std::optional<Vec> start_q_;                      // chunks 1, 2 continue line 0 from here
  std::optional<PathSample<Scalar>> first_pose_;    // line 0's first pose, for chunk 1
  std::optional<PathFrames<Scalar>> rest_of_line_;  // line 0's frames between chunks 0 and 1
  PathSample<Scalar> last_sample_{};
  double prepare_seconds_ = 0, planning_seconds_ = 0, geometry_seconds_ = 0;
  Scalar max_speed_ratio_ = 0, max_accel_ratio_ = 0;
};

}  // namespace scrubplan
