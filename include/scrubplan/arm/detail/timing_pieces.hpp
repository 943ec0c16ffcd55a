// scrubplan/arm/detail/timing_pieces.hpp — time_parameterize's pieces: runs of consecutive posed
// samples of a line scrubbed in one contact, how a cut changes them, and what it leaves out
// (JointTrajectory::skipped). See "Pieces" in arm/timing.hpp's file comment.
//
// Part of arm/timing.hpp, which includes it after its public types: not a header of its own.
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

#include "scrubplan/arm/detail/timing_state.hpp"

namespace scrubplan {
namespace detail {

// One piece per line with a posed sample (its posed samples, in order); `body` gets every posed
// sample of every line.
template <typename Scalar>
std::vector<ScrubPiece> whole_lines(const std::vector<PathFrames<Scalar>>& lines,
                                    std::vector<const PathSample<Scalar>*>& body) {
  std::vector<ScrubPiece> pieces;
  for (std::size_t li = 0; li < lines.size(); ++li) {
    ScrubPiece pc{li, {}, false, false};
    for (std::size_t k = 0; k < lines[li].samples.size(); ++k) {
      if (lines[li].samples[k].has_pose) {
        body.push_back(&lines[li].samples[k]);
        pc.idx.push_back(k);
      }
    }
    if (!pc.idx.empty()) pieces.push_back(std::move(pc));
  }
  return pieces;
}

// The posed samples of `line` in [a, b).
template <typename Scalar>
std::size_t posed_in(const TimingState<Scalar>& st, std::size_t line, std::size_t a,
                     std::size_t b) {
  std::size_t n = 0;
  for (std::size_t k = a; k < b && k < st.lines[line].samples.size(); ++k) {
    n += st.lines[line].samples[k].has_pose ? 1 : 0;
  }
  return n;
}

// Reports samples [a, b) of `line` as left out for `why`.
template <typename Scalar>
void report_skip(TimingState<Scalar>& st, std::size_t line, std::size_t a, std::size_t b,
                 SkipReason why) {
  st.out.skipped.push_back({line, a, b, posed_in(st, line, a, b), why});
}

// Erases piece pi if it is empty, or cut and shorter than the minimum (reported too_short).
template <typename Scalar>
void keep_or_drop(TimingState<Scalar>& st, std::size_t pi) {
  auto& pieces = st.pieces;
  const ScrubPiece& pc = pieces[pi];
  bool drop = pc.idx.empty();
  if (!drop && pc.cut) {
    Scalar len = 0;
    const auto& smp = st.lines[pc.line].samples;
    for (std::size_t k = 1; k < pc.idx.size(); ++k) {
      len += (smp[pc.idx[k]].point - smp[pc.idx[k - 1]].point).norm();
    }
    drop = pc.idx.size() < std::max<std::size_t>(st.o.min_piece_samples, 1) ||
           len < st.o.min_piece_length;
    if (drop) report_skip(st, pc.line, pc.idx.front(), pc.idx.back() + 1, SkipReason::too_short);
  }
  if (drop) {
    // Whatever reached the dropped piece in joint space reaches the next one so.
    if (pi + 1 < pieces.size() && pc.joint_travel && pieces[pi + 1].line == pc.line) {
      pieces[pi + 1].joint_travel = true;
    }
    pieces.erase(pieces.begin() + std::ptrdiff_t(pi));
  }
}

// Piece pi starts at its sample at position `pos` or the first after it that `reachable` (its
// contact and standoff poses have an IK solution); the samples from `gap_first` (a sample index)
// to there are skipped for `why` (unreachable, if any sample was passed over).
template <typename Scalar, typename Reachable>
void start_at(TimingState<Scalar>& st, std::size_t pi, std::size_t pos, std::size_t gap_first,
              SkipReason why, Reachable&& reachable) {
  ScrubPiece& pc = st.pieces[pi];
  const std::size_t pos0 = pos;
  while (pos < pc.idx.size() && !reachable(st.lines[pc.line].samples[pc.idx[pos]])) ++pos;
  if (pos > pos0) why = SkipReason::unreachable;
  const std::size_t gap_end = pos < pc.idx.size() ? pc.idx[pos] : pc.idx.back() + 1;
  report_skip(st, pc.line, gap_first, gap_end, why);
  pc.idx.erase(pc.idx.begin(), pc.idx.begin() + std::ptrdiff_t(pos));
  pc.cut = true;
  keep_or_drop(st, pi);
}

// The arm cannot follow phase p at its fine node `at` (no IK solution; `flip`: a step beyond
// max_node_step; `obstructed`: too near the observed scene). Changes the pieces so that the
// rebuilt phases avoid it and returns true, or returns false where no cut helps (the motion then
// fails as it did before pieces, e.g. a branch flip without forward kinematics, `has_fk` false).
//   travel    obstructed: a Cartesian hop goes to joint space, else the next piece starts a
//             sample later; the next piece's first sample out of reach: it starts at the first
//             within; a Cartesian hop the arm cannot follow: joint space;
//   approach  a flip after a Cartesian hop: joint space; else the piece starts a sample later;
//   retreat   the piece's last sample is dropped;
//   scrub     the piece ends at the last key solved, the next starts after it.
// The pieces left too short are dropped (keep_or_drop).
template <typename Scalar, typename Reachable>
bool cut_pieces(TimingState<Scalar>& st, std::size_t p, const FineNode<Scalar>& at, bool flip,
                bool obstructed, bool has_fk, Reachable&& reachable) {
  auto& pieces = st.pieces;
  const PhaseKeys<Scalar>& ph = st.phases[p];
  const std::size_t pi = ph.piece;
  ScrubPiece& pc = pieces[pi];
  const SkipReason why = obstructed ? SkipReason::obstructed
                         : flip     ? SkipReason::branch_flip
                                    : SkipReason::unreachable;
  const Phase kind = ph.nodes.front().phase;
  if (kind == Phase::travel && obstructed) {
    // A Cartesian hop through the scene: joint space; a joint-space travel (or none without
    // forward kinematics): the next piece starts a sample later.
    if (has_fk && !ph.joint) {
      pc.joint_travel = true;
      return true;
    }
    start_at(st, pi, 1, pc.idx.front(), why, reachable);
    return true;
  }
  if (kind == Phase::travel) {
    // The next piece's first sample out of reach: it starts at the first within.
    if (!reachable(st.lines[pc.line].samples[pc.idx.front()])) {
      start_at(st, pi, 0, pc.idx.front(), SkipReason::unreachable, reachable);
      return true;
    }
    // A Cartesian hop the arm cannot follow: joint space (a joint-space travel calls no IK
    // between its ends).
    if (!has_fk || ph.joint) return false;
    pc.joint_travel = true;
    return true;
  }
  if (kind == Phase::approach) {
    if (flip && pi > 0) {
      if (!has_fk) return false;
      if (!pc.joint_travel) {
        pc.joint_travel = true;
        return true;
      }
    }
    start_at(st, pi, 1, pc.idx.front(), why, reachable);
    return true;
  }
  if (kind == Phase::retreat) {
    const std::size_t last = pc.idx.back();
    pc.idx.pop_back();
    pc.cut = true;
    report_skip(st, pc.line, last, last + 1, why);
    keep_or_drop(st, pi);
    return true;
  }
  // Scrub: the piece ends at the last key solved; the next starts after it.
  if (flip && !has_fk) return false;
  const std::size_t m = at.key_pos;
  if (at.on_key && m == 0) {
    start_at(st, pi, 1, pc.idx.front(), why, reachable);
    return true;
  }
  const std::size_t e = at.on_key ? m - 1 : m;  // last position kept
  ScrubPiece next{pc.line,
                  std::vector<std::size_t>(pc.idx.begin() + std::ptrdiff_t(e + 1), pc.idx.end()),
                  true, flip && has_fk};
  const std::size_t gap_first = pc.idx[e] + 1;
  pc.idx.resize(e + 1);
  pc.cut = true;
  if (!next.idx.empty()) {
    pieces.insert(pieces.begin() + std::ptrdiff_t(pi + 1), std::move(next));
    start_at(st, pi + 1, 0, gap_first, why, reachable);
  } else {
    report_skip(st, pieces[pi].line, gap_first, gap_first, why);
  }
  keep_or_drop(st, pi);
  return true;
}

// The skipped ranges by line and sample; neighbouring ranges for the same reason as one (a
// stretch skipped sample by sample, each approach failing in turn).
template <typename Scalar>
void merge_skipped(TimingState<Scalar>& st) {
  auto& skipped = st.out.skipped;
  std::sort(skipped.begin(), skipped.end(), [](const SkippedRange& a, const SkippedRange& b) {
    return a.line != b.line ? a.line < b.line : a.first < b.first;
  });
  std::vector<SkippedRange> merged;
  for (const auto& r : skipped) {
    if (!merged.empty() && merged.back().line == r.line && merged.back().reason == r.reason &&
        r.first <= merged.back().end) {
      auto& m = merged.back();
      m.end = std::max(m.end, r.end);
      m.posed = posed_in(st, m.line, m.first, m.end);
    } else {
      merged.push_back(r);
    }
  }
  skipped = std::move(merged);
}

}  // namespace detail
}  // namespace scrubplan
