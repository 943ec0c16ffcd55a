// scrubplan/arm/detail/timing_state.hpp — what time_parameterize's stages share: the inputs, the
// pieces, the phases' key poses, the fine nodes and their speed caps, and the result being built.
//
// Part of arm/timing.hpp, which includes it after its public types: not a header of its own.
//
// The stages, in order (time_parameterize's body; each in its own header):
//   timing_pieces.hpp  the pieces of the lines (runs of posed samples) and their cuts;
//   timing_phases.hpp  the phases' key poses per piece (travel, approach, scrub, retreat), the
//                      lifted Cartesian hops, and the start branch judged over the key poses;
//   timing_fine.hpp    fine nodes along each phase's pose curve, solved by IK; where the arm
//                      cannot follow, the pieces are cut and the phases rebuilt;
//   timing_speed.hpp   the speed caps per fine node and the rest-to-rest speed passes;
//   timing_sample.hpp  setpoints at the controller period, the caps lowered where the setpoints'
//                      acceleration exceeds the margin;
//   timing_checks.hpp  the checks and figures over the setpoints.
#pragma once

#include <array>
#include <cstdio>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "scrubplan/arm/detail/timing_scene.hpp"

namespace scrubplan {
namespace detail {

// A run of consecutive posed samples of a line scrubbed in one contact. At first a line is one
// piece; where the arm cannot follow it, it is cut (timing_pieces.hpp).
struct ScrubPiece {
  std::size_t line;
  std::vector<std::size_t> idx;  ///< posed samples, in order
  bool cut = false;              ///< bounded by a cut at either end (the minimum applies)
  bool joint_travel = false;     ///< reached by a joint-space travel (a branch change)
};

// One phase as a pose polyline (its key poses) and its speed.
template <typename Scalar>
struct PhaseKeys {
  std::vector<PathNode<Scalar>> nodes;
  Scalar speed;
  std::size_t piece = 0;
  bool joint = false;  ///< a joint-space travel: the nodes are its end poses only
};

// A Cartesian travel between two pieces: its nodes and the lowest clearance seen along it.
template <typename Scalar>
struct TravelHop {
  std::vector<PathNode<Scalar>> nodes;
  Scalar worst;
};

// A node of the fine path: a pose on its phase's curve, its joints, σ and the speed there.
template <typename Scalar>
struct FineNode {
  Pose3<Scalar> pose;
  Eigen::VectorX<Scalar> q;
  Scalar sigma, v, press;
  const PathNode<Scalar>* key;
  Scalar u;                 ///< on the phase's pose curve
  Scalar du_dsigma;         ///< its rate along σ (0: unknown, the interval's secant)
  std::size_t key_pos = 0;  ///< the key's position in its phase
  bool on_key = false;      ///< the node is the key pose itself
};

// The state of one time_parameterize() call. Built once the lines have a posed sample; every
// stage reads the inputs and fills its own part.
template <typename Scalar>
struct TimingState {
  using Vec = Eigen::VectorX<Scalar>;

  // Inputs.
  const std::vector<PathFrames<Scalar>>& lines;
  const ArmLimits<Scalar>& limits;
  const TimingOptions<Scalar>& o;
  const Scalar d;             ///< tool length
  const Pose3<Scalar> f_T_t;  ///< flange_T_tool
  const SceneCheck<Scalar> scene;
  /// Every posed sample of every line (the skin, for detail::clearance).
  const std::vector<const PathSample<Scalar>*> body;
  const Vec qd, qdd;  ///< joint speed and acceleration limits × speed_margin

  /// The result (its IK count, skipped ranges and failure are filled on the way).
  JointTrajectory<Scalar>& out;

  /// Pieces (timing_pieces.hpp).
  std::vector<ScrubPiece> pieces;
  /// The phases of the current pieces, and the lowest tip clearance of their travels
  /// (timing_phases.hpp; a joint-space travel's is added by timing_fine.hpp).
  std::vector<PhaseKeys<Scalar>> phases;
  Scalar travel_clearance = std::numeric_limits<Scalar>::infinity();
  /// The Cartesian hops built so far, by their ends (line, index → line, index): a cut rebuilds
  /// the phases, and the hops it does not touch stay as they were.
  std::map<std::array<std::size_t, 4>, TravelHop<Scalar>> hops;
  /// Fine nodes and pose curves per phase, and the start joints of the first node (nullopt:
  /// the IK's own choice) (timing_fine.hpp).
  std::optional<Vec> start;
  std::vector<std::vector<FineNode<Scalar>>> fine;
  std::vector<PoseCurve<Scalar>> curves;
  /// Per fine node: the cap on σ̇ and on |σ̈| (timing_speed.hpp).
  std::vector<std::vector<Scalar>> caps, accs;

  // @throws scrubplan::Error on an invalid tool geometry or clearance options.
  TimingState(const std::vector<PathFrames<Scalar>>& frames, const ArmLimits<Scalar>& arm,
              const TimingOptions<Scalar>& options, const SceneClearance<Scalar>& observed,
              std::vector<const PathSample<Scalar>*> skin, std::vector<ScrubPiece> initial,
              JointTrajectory<Scalar>& result)
      : lines(frames),
        limits(arm),
        o(options),
        d(options.tool.tool_length),
        f_T_t(flange_T_tool(options.tool)),
        scene(frames, options, observed),
        body(std::move(skin)),
        qd(arm.max_speed * options.speed_margin),
        qdd(arm.max_accel * options.speed_margin),
        out(result),
        pieces(std::move(initial)) {}

  // Fails the motion with `st` at node `n` (`what`, where): out's status, place and message set,
  // its setpoints and skipped ranges cleared.
  void fail(TimingStatus st, const PathNode<Scalar>& n, const std::string& what) {
    out.status = st;
    out.failed_line = n.line;
    out.failed_index = n.index;
    out.failed_phase = n.phase;
    const Eigen::Vector3<Scalar> f = n.base_T_flange.translation();
    char where[96];
    std::snprintf(where, sizeof where, "; flange at (%.4f, %.4f, %.4f) m", double(f.x()),
                  double(f.y()), double(f.z()));
    out.message = what + " at line " + std::to_string(n.line) + ", sample " +
                  std::to_string(n.index) + " (" + to_string(n.phase) + ")" + where;
    out.setpoints.clear();
    out.skipped.clear();
  }
};

}  // namespace detail
}  // namespace scrubplan
