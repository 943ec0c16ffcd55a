// scrubplan/surface/scan_lines.hpp — scan lines over a region of an organized cloud (paper §3.2.1).
//
// N lines are spread evenly over the region, either along image rows or horizontal in another
// frame (the robot base: lines of constant base z). Along each line:
//  1. the raw points in order (image rows: the region's valid pixels of the row, left to right;
//     horizontal lines: per image column, the point where the height crosses the line's
//     height, interpolated linearly between the two vertically adjacent pixels that bracket it);
//  2. a median filter on the raw points (window w, per coordinate; the paper median-filters the
//     raw data before fitting), shrinking at the line ends;
//  3. the data points ("型值点") at point spacing s: the first point, then each point at least s
//     (3-D distance) from the last one kept, and the last point;
//  4. the global cubic interpolation through them and constant arc-length samples at step l
//     (curve core), with the interpolation error report (paper Fig. 4).
// A line splits where consecutive raw points are more than max_gap apart; the longest piece is
// kept. Lines with fewer than min_points data points or shorter than min_length are dropped and
// reported. With `serpentine`, every other line runs the other way (the order the brush takes);
// samples still carry their direction so normals can merge across lines.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "scrubplan/curve/arc_length.hpp"
#include "scrubplan/curve/interpolation.hpp"
#include "scrubplan/error.hpp"
#include "scrubplan/surface/cloud.hpp"
#include "scrubplan/surface/region.hpp"

namespace scrubplan {

enum class LineOrientation {
  image_rows,  ///< lines along image rows
  horizontal,  ///< lines of constant z in the frame of `frame_T_camera` (e.g. the robot base)
};

template <typename Scalar>
struct ScanLineOptions {
  std::size_t lines = 20;               ///< N
  Scalar point_spacing = Scalar(0.01);  ///< s (m)
  Scalar step = Scalar(0.002);          ///< l (m)
  int median_window = 5;                ///< w (odd; 1 = off)
  bool serpentine = false;
  LineOrientation orientation = LineOrientation::image_rows;
  /// Frame of horizontal lines: its z axis is "up" (the base frame).
  Eigen::Transform<Scalar, 3, Eigen::Isometry> frame_T_camera =
      Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity();
  Scalar max_gap = Scalar(0.03);     ///< raw points farther apart split the line (m)
  std::size_t min_points = 4;        ///< data points a kept line needs
  Scalar min_length = Scalar(0.05);  ///< data-polygon length a kept line needs (m)
  /// Horizontal lines: vertically adjacent pixels more than this apart in depth do not bracket
  /// a crossing (a depth edge).
  Scalar max_depth_jump = Scalar(0.02);
  InterpolationOptions<Scalar, 3> interpolation{};
  StepperOptions<Scalar> stepper{};
  /// Most arc-length samples over all the lines together (2·10⁶: 20 lines of 1 m at 10 µm),
  /// checked from each line's data-polygon length / step before it is sampled, and by the
  /// stepper while it samples: past it extraction stops and ScanLines::too_many_samples says
  /// why (memory and time stay bounded whatever the step).
  std::size_t max_samples = 2'000'000;
  /// false: stop after the data points (no fit, no samples, no error report) — for callers
  /// that fit the lines themselves (segmented planning).
  bool fit = true;
};

template <typename Scalar>
struct ScanLine {
  using Points = Eigen::Matrix<Scalar, 3, Eigen::Dynamic>;
  std::size_t index = 0;  ///< position among the kept lines (0 = first)
  Scalar level = 0;       ///< image row (image_rows) or height in the frame (horizontal)
  bool reversed = false;  ///< runs right to left (serpentine)
  Points raw;             ///< raw points of the kept piece, in order
  Points filtered;        ///< after the median filter
  Points data;            ///< the data points at spacing s
  Interpolation<Scalar, 3> fit;
  ArcLengthSampling<Scalar, 3> samples;
  InterpolationError<Scalar> error;
  /// The samples' points as columns (for the normal estimators).
  Points sample_points() const {
    Points P(3, static_cast<Eigen::Index>(samples.samples.size()));
    for (std::size_t k = 0; k < samples.samples.size(); ++k) {
      P.col(static_cast<Eigen::Index>(k)) = samples.samples[k].point;
    }
    return P;
  }
};

struct DroppedLine {
  double level = 0;
  std::string reason;
};

template <typename Scalar>
struct ScanLines {
  std::vector<ScanLine<Scalar>> lines;
  std::vector<DroppedLine> dropped;
  /// Non-empty when the lines would pass ScanLineOptions::max_samples: why extraction stopped.
  std::string too_many_samples;
  std::size_t samples() const {
    std::size_t n = 0;
    for (const auto& l : lines) n += l.samples.samples.size();
    return n;
  }
};

namespace detail {

template <typename Scalar>
Eigen::Matrix<Scalar, 3, Eigen::Dynamic> median_filter(
    const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& raw, int window) {
  const Eigen::Index n = raw.cols();
  if (window <= 1 || n < 3) return raw;
  const Eigen::Index h = window / 2;
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> out(3, n);
  std::vector<Scalar> buf(static_cast<std::size_t>(window));
  // The median of 3 and of 5 by min/max (no sorting): med3(a, b, c) = max(min(a, b),
  // min(max(a, b), c)); med5(a, b, c, d, e) = med3(e, max(min(a, b), min(c, d)),
  // min(max(a, b), max(c, d))) — the outer pair's larger low and smaller high bracket the
  // median with e.
  const auto med3 = [](Scalar a, Scalar b, Scalar c) {
    return std::max(std::min(a, b), std::min(std::max(a, b), c));
  };
  const auto med5 = [&med3](Scalar a, Scalar b, Scalar c, Scalar d, Scalar e) {
    return med3(e, std::max(std::min(a, b), std::min(c, d)),
                std::min(std::max(a, b), std::max(c, d)));
  };
  for (Eigen::Index j = 0; j < n; ++j) {
    // Symmetric window shrinking at the ends, so the end points stay end points.
    const Eigen::Index r = std::min({h, j, n - 1 - j});
    if (r == 1 || (r == 2 && h == 2)) {
      for (int c = 0; c < 3; ++c) {
        out(c, j) =
            r == 1 ? med3(raw(c, j - 1), raw(c, j), raw(c, j + 1))
                   : med5(raw(c, j - 2), raw(c, j - 1), raw(c, j), raw(c, j + 1), raw(c, j + 2));
      }
      continue;
    }
    const auto len = static_cast<std::size_t>(2 * r + 1);
    for (int c = 0; c < 3; ++c) {
      for (Eigen::Index k = -r; k <= r; ++k) buf[static_cast<std::size_t>(k + r)] = raw(c, j + k);
      if (len <= 15) {
        // Insertion sort: for the usual windows (3 to 15) several times cheaper than
        // nth_element's introselect.
        for (std::size_t a = 1; a < len; ++a) {
          const Scalar x = buf[a];
          std::size_t b = a;
          for (; b > 0 && x < buf[b - 1]; --b) buf[b] = buf[b - 1];
          buf[b] = x;
        }
      } else {
        std::nth_element(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(len / 2),
                         buf.begin() + static_cast<std::ptrdiff_t>(len));
      }
      out(c, j) = buf[len / 2];
    }
  }
  return out;
}

template <typename Scalar>
Eigen::Matrix<Scalar, 3, Eigen::Dynamic> space_points(
    const Eigen::Matrix<Scalar, 3, Eigen::Dynamic>& pts, Scalar s) {
  const Eigen::Index n = pts.cols();
  std::vector<Eigen::Index> keep;
  if (n == 0) return pts;
  keep.push_back(0);
  for (Eigen::Index j = 1; j < n; ++j) {
    if ((pts.col(j) - pts.col(keep.back())).norm() >= s) keep.push_back(j);
  }
  if (keep.back() != n - 1) {
    // The last point ends the line: it replaces a kept point closer than s/2.
    if (keep.size() > 1 && (pts.col(n - 1) - pts.col(keep.back())).norm() < s / 2) {
      keep.back() = n - 1;
    } else {
      keep.push_back(n - 1);
    }
  }
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> out(3, static_cast<Eigen::Index>(keep.size()));
  for (std::size_t k = 0; k < keep.size(); ++k) {
    out.col(static_cast<Eigen::Index>(k)) = pts.col(keep[k]);
  }
  return out;
}

// The longest run of consecutive points with gaps ≤ max_gap.
template <typename Scalar>
Eigen::Matrix<Scalar, 3, Eigen::Dynamic> longest_piece(
    const std::vector<Eigen::Matrix<Scalar, 3, 1>>& pts, Scalar max_gap, std::size_t& pieces) {
  std::size_t best_lo = 0, best_len = 0, lo = 0;
  pieces = pts.empty() ? 0 : 1;
  for (std::size_t j = 1; j <= pts.size(); ++j) {
    if (j == pts.size() || (pts[j] - pts[j - 1]).norm() > max_gap) {
      if (j - lo > best_len) {
        best_len = j - lo;
        best_lo = lo;
      }
      if (j < pts.size()) ++pieces;
      lo = j;
    }
  }
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> out(3, static_cast<Eigen::Index>(best_len));
  for (std::size_t k = 0; k < best_len; ++k)
    out.col(static_cast<Eigen::Index>(k)) = pts[best_lo + k];
  return out;
}

}  // namespace detail

/// The scan lines over `region` of `cloud` (camera frame) one at a time, in order (see the file
/// comment): the constructor places the levels, each next() extracts the next kept line (the
/// ones before it that are dropped are reported in dropped()), nullopt after the last. A caller
/// that needs line 0 before the others (segmented planning: the first command) takes it alone.
/// `Source` is the organized cloud: a PointCloud<Scalar>, or a DepthView<Scalar> (the lines of
/// its deprojected cloud, bit for bit). Keeps references to the cloud and the region.
template <typename Scalar, typename Source = PointCloud<Scalar>>
class ScanLineExtractor {
 public:
  using Point = Eigen::Matrix<Scalar, 3, 1>;

  /// @throws scrubplan::Error for a cloud that is not organized, a region of another size, or
  ///         options out of range (no lines, spacing or step ≤ 0, an even median window).
  ScanLineExtractor(const Source& cloud, const RegionMask& region,
                    ScanLineOptions<Scalar> options = {})
      : cloud_(cloud), region_(region), o_(std::move(options)) {
    init();
  }

  /// The same over an automatic region filled on demand: image-row lines fill each row just
  /// before they read it (so the first line needs the region's first rows only); horizontal
  /// lines, which read the whole mask, fill every row first. The lines are those of the
  /// complete region. Keeps a reference to `region_rows`.
  /// @throws scrubplan::Error as above, or if `region_rows` holds no region.
  ScanLineExtractor(const Source& cloud, AutoRegionRows<Scalar, Source>& region_rows,
                    ScanLineOptions<Scalar> options = {})
      : cloud_(cloud), region_(region_rows.mask()), o_(std::move(options)), rows_(&region_rows) {
    detail::require(region_rows.ok(), "extract_scan_lines: no region (", region_rows.message(),
                    ")");
    if (!rows()) region_rows.fill_all();
    init();
  }

  /// The next kept line, or nullopt when every level is done.
  std::optional<ScanLine<Scalar>> next() {
    while (cursor_ < levels_.size()) {
      if (auto line = extract(levels_[cursor_++])) return line;
    }
    return std::nullopt;
  }
  bool done() const { return cursor_ >= levels_.size(); }
  const std::vector<Scalar>& levels() const { return levels_; }
  const std::vector<DroppedLine>& dropped() const { return dropped_; }
  std::size_t kept() const { return kept_; }
  /// Non-empty once the lines would pass ScanLineOptions::max_samples (extraction stopped).
  const std::string& too_many_samples() const { return too_many_samples_; }

 private:
  void init() {
    const auto& region = region_;
    const auto& cloud = cloud_;
    const auto& o = o_;
    cloud.check();
    detail::require(cloud.organized(), "extract_scan_lines: the cloud is not organized");
    detail::require(region.width == cloud.width && region.height == cloud.height &&
                        region.mask.size() == cloud.size(),
                    "extract_scan_lines: region ", region.width, " x ", region.height,
                    " for a cloud ", cloud.width, " x ", cloud.height);
    detail::require(o.lines >= 1, "extract_scan_lines: lines must be >= 1");
    detail::require(o.point_spacing > Scalar(0) && o.step > Scalar(0) && std::isfinite(o.step) &&
                        std::isfinite(o.point_spacing),
                    "extract_scan_lines: point spacing and step must be finite and > 0, got ",
                    o.point_spacing, ", ", o.step);
    detail::require(o.median_window >= 1 && o.median_window % 2 == 1,
                    "extract_scan_lines: the median window must be odd and >= 1, got ",
                    o.median_window);
    detail::require(o.max_gap > Scalar(0), "extract_scan_lines: max_gap must be > 0");
    if (region.count == 0) return;
    // Levels: image rows evenly over the region's rows, or heights evenly over its height
    // range.
    if (rows()) {
      const double v0 = double(region.bounds.v0), v1 = double(region.bounds.v1 - 1);
      for (std::size_t i = 0; i < o.lines; ++i) {
        const double f = o.lines == 1 ? 0.5 : double(i) / double(o.lines - 1);
        levels_.push_back(Scalar(std::round(v0 + f * (v1 - v0))));
      }
      levels_.erase(std::unique(levels_.begin(), levels_.end()), levels_.end());
    } else {
      Scalar lo = std::numeric_limits<Scalar>::infinity(), hi = -lo;
      for (std::size_t v = 0, i = 0; v < cloud.height; ++v) {
        for (std::size_t u = 0; u < cloud.width; ++u, ++i) {
          if (!region.mask[i]) continue;
          const Scalar h = height_of(cloud.point(u, v));
          lo = std::min(lo, h);
          hi = std::max(hi, h);
        }
      }
      // Top to bottom (decreasing height), like image rows; inset half a spacing from the ends.
      const Scalar gap = (hi - lo) / Scalar(o.lines);
      for (std::size_t i = 0; i < o.lines; ++i)
        levels_.push_back(hi - gap * (Scalar(i) + Scalar(0.5)));
    }
  }

  bool rows() const { return o_.orientation == LineOrientation::image_rows; }
  Scalar height_of(const Point& p) const { return (o_.frame_T_camera * p).z(); }

  std::optional<ScanLine<Scalar>> extract(Scalar level) {
    const auto& o = o_;
    const auto& region = region_;
    const auto& cloud = cloud_;
    const std::size_t W = cloud.width;
    raw_.clear();
    if (rows()) {
      const auto v = static_cast<std::size_t>(level);
      if (rows_) rows_->fill_row(v);
      for (std::size_t u = region.bounds.u0; u < region.bounds.u1; ++u) {
        if (region.mask[v * W + u]) raw_.push_back(cloud.point(u, v));
      }
    } else {
      for (std::size_t u = region.bounds.u0; u < region.bounds.u1; ++u) {
        for (std::size_t v = region.bounds.v0; v + 1 < region.bounds.v1; ++v) {
          const std::size_t a = v * W + u, b = a + W;
          if (!region.mask[a] || !region.mask[b]) continue;
          const Point pa = cloud.point(u, v);
          const Point pb = cloud.point(u, v + 1);
          if (std::abs(pa.z() - pb.z()) > o.max_depth_jump) continue;
          const Scalar ha = height_of(pa) - level, hb = height_of(pb) - level;
          if ((ha > Scalar(0)) == (hb > Scalar(0)) || ha == hb) continue;
          const Scalar t = ha / (ha - hb);
          raw_.push_back(pa + t * (pb - pa));
          break;  // one crossing per column: the topmost
        }
      }
    }
    std::size_t pieces = 0;
    ScanLine<Scalar> line;
    line.level = level;
    line.raw = detail::longest_piece(raw_, o.max_gap, pieces);
    const auto drop = [&](std::string why) {
      dropped_.push_back({double(level), std::move(why)});
      return std::nullopt;
    };
    if (line.raw.cols() < 2) return drop("fewer than 2 raw points");
    line.filtered = detail::median_filter(line.raw, o.median_window);
    line.data = detail::space_points(line.filtered, o.point_spacing);
    Scalar polygon = 0;
    for (Eigen::Index j = 1; j < line.data.cols(); ++j) {
      polygon += (line.data.col(j) - line.data.col(j - 1)).norm();
    }
    if (static_cast<std::size_t>(line.data.cols()) < o.min_points) {
      return drop(std::to_string(line.data.cols()) + " data points, fewer than " +
                  std::to_string(o.min_points));
    }
    if (polygon < o.min_length) {
      return drop("length " + std::to_string(polygon) + " m below " + std::to_string(o.min_length));
    }
    line.reversed = o.serpentine && (kept_ % 2 == 1);
    if (line.reversed) {
      line.raw = line.raw.rowwise().reverse().eval();
      line.filtered = line.filtered.rowwise().reverse().eval();
      line.data = line.data.rowwise().reverse().eval();
    }
    if (o.fit) {
      line.fit = interpolate(line.data, o.interpolation);
      if (!line.fit.ok()) return drop("interpolation: " + line.fit.message);
      // The sample budget, from the polygon's length (the arc length is at least that) before
      // sampling, and as the stepper's own bound while it samples.
      const double expected = double(polygon) / double(o.step);
      auto so = o.stepper;
      so.max_samples = std::min(so.max_samples, o.max_samples - std::min(o.max_samples, total_));
      if (double(total_) + expected > double(o.max_samples) || so.max_samples == 0) {
        return over_budget(expected);
      }
      line.samples = sample_arc_length(*line.fit.spline, o.step, so);
      if (line.samples.status == StepStatus::too_many_samples) return over_budget(expected);
      if (!line.samples.ok()) return drop("sampling: " + line.samples.message);
      total_ += line.samples.samples.size();
      line.error = interpolation_error(line.fit, line.samples);
    }
    line.index = kept_++;
    return line;
  }

  std::optional<ScanLine<Scalar>> over_budget(double expected) {
    std::ostringstream os;
    os << "too many samples: " << total_ << " on " << kept_ << " line(s) and about "
       << std::llround(expected) << " on the next at step " << o_.step << " m pass the maximum of "
       << o_.max_samples;
    too_many_samples_ = os.str();
    cursor_ = levels_.size();
    return std::nullopt;
  }

  const Source& cloud_;
  const RegionMask& region_;
  ScanLineOptions<Scalar> o_;
  std::size_t total_ = 0;  // samples of the kept lines
  std::string too_many_samples_;
  std::vector<Scalar> levels_;
  std::size_t cursor_ = 0, kept_ = 0;
  std::vector<DroppedLine> dropped_;
  std::vector<Point> raw_;
  AutoRegionRows<Scalar, Source>* rows_ = nullptr;  // the region filled on demand, if any
};

namespace detail {

template <typename Scalar, typename Extractor>
ScanLines<Scalar> all_lines(Extractor&& x) {
  ScanLines<Scalar> out;
  while (auto line = x.next()) out.lines.push_back(std::move(*line));
  out.dropped = x.dropped();
  out.too_many_samples = x.too_many_samples();
  return out;
}

}  // namespace detail

/// Scan lines over `region` of `cloud` (camera frame), all of them. See the file comment.
/// @throws scrubplan::Error for a cloud that is not organized, a region of another size, or
///         options out of range (no lines, spacing or step ≤ 0, an even median window).
template <typename Scalar>
ScanLines<Scalar> extract_scan_lines(const PointCloud<Scalar>& cloud, const RegionMask& region,
                                     const ScanLineOptions<Scalar>& o = {}) {
  return detail::all_lines<Scalar>(ScanLineExtractor<Scalar>(cloud, region, o));
}

/// The same lines straight from a depth image (bit for bit those of its deprojected cloud).
template <typename Scalar>
ScanLines<Scalar> extract_scan_lines(const DepthView<Scalar>& depth, const RegionMask& region,
                                     const ScanLineOptions<Scalar>& o = {}) {
  return detail::all_lines<Scalar>(ScanLineExtractor<Scalar, DepthView<Scalar>>(depth, region, o));
}

/// The sample points of every line (the input of the grid normal estimators).
template <typename Scalar>
std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>> sample_grid(const ScanLines<Scalar>& s) {
  std::vector<Eigen::Matrix<Scalar, 3, Eigen::Dynamic>> grid;
  grid.reserve(s.lines.size());
  for (const auto& l : s.lines) grid.push_back(l.sample_points());
  return grid;
}

}  // namespace scrubplan
