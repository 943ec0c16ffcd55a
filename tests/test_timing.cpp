// Tests of scrubplan/arm/timing.hpp: joint setpoints at the controller period, on an analytic back
// (a vertical cylinder facing the camera) and an arm with an exact inverse: a Cartesian gantry
// with a roll-pitch-yaw wrist (q = x, y, z, roll, pitch, yaw of the flange), so that every
// number can be checked against the geometry itself.
#include "scrubplan/arm/timing.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <optional>
#include <vector>

#include "scrubplan/frames/pose.hpp"
#include "scrubplan/frames/tool_frame.hpp"
#include "scrubplan/math.hpp"

namespace {

using Vec = Eigen::VectorXd;
constexpr double kR = 0.2;                      // cylinder radius (m)
const Eigen::Vector3d kAxis(0.0, 0.0, 0.9);     // axis along y through (0, ·, 0.9)
constexpr double kPress = 0.005, kTool = 0.10;  // δ, d
using scrubplan::kPi;

// Lines y = const over the front of the cylinder, x in [−w, w] (arc step h). `reverse` flips
// every other line (serpentine); false keeps them all left to right.
std::vector<scrubplan::PathFrames<double>> cylinder_lines(
    int n_lines, double w, double h, bool serpentine,
    scrubplan::OrientationMode mode = scrubplan::OrientationMode::smooth) {
  std::vector<scrubplan::PathFrames<double>> out;
  scrubplan::PathFrameOptions<double> fo;
  fo.mode = mode;
  fo.smooth_half_window = 0;
  fo.flange_T_tool = scrubplan::flange_T_tool(scrubplan::ToolGeometry<double>{kTool, kPress});
  const double phi_max = std::asin(w / kR);
  const int m = static_cast<int>(std::ceil(2 * phi_max * kR / h));
  for (int i = 0; i < n_lines; ++i) {
    const double y = -0.1 + 0.2 * i / std::max(1, n_lines - 1);
    std::vector<Eigen::Vector3d> p, t, n;
    for (int k = 0; k <= m; ++k) {
      double phi = -phi_max + 2 * phi_max * k / m;
      if (serpentine && (i % 2 == 1)) phi = -phi;
      const double dir = (serpentine && (i % 2 == 1)) ? -1.0 : 1.0;
      p.emplace_back(kR * std::sin(phi), y, kAxis.z() - kR * std::cos(phi));
      t.emplace_back(dir * std::cos(phi), 0.0, dir * std::sin(phi));
      n.emplace_back(std::sin(phi), 0.0, -std::cos(phi));  // outward, toward the camera
    }
    out.push_back(scrubplan::plan_tool_frames(p, t, n, fo));
  }
  return out;
}

// Signed distance of a point from the cylinder surface (outside > 0).
double surface_distance(const Eigen::Vector3d& p) {
  return std::hypot(p.x() - kAxis.x(), p.z() - kAxis.z()) - kR;
}

// The gantry: exact inverse, the wrist angles continued from the previous solution.
struct Gantry {
  std::optional<Vec> operator()(const scrubplan::Pose3d& base_T_flange, const Vec* previous) const {
    Vec q(6);
    q.head<3>() = base_T_flange.translation();
    const Eigen::Vector3d ref =
        previous ? Eigen::Vector3d(previous->tail<3>()) : Eigen::Vector3d::Zero();
    q.tail<3>() = scrubplan::rotation_to_rpy_near(Eigen::Matrix3d(base_T_flange.linear()), ref);
    return q;
  }
};

scrubplan::ArmLimits<double> gantry_limits() {
  scrubplan::ArmLimits<double> l;
  l.lower = Vec::Constant(6, -10.0);
  l.upper = Vec::Constant(6, 10.0);
  l.max_speed = (Vec(6) << 0.5, 0.5, 0.5, 2.0, 2.0, 2.0).finished();
  l.max_accel = (Vec(6) << 2.0, 2.0, 2.0, 8.0, 8.0, 8.0).finished();
  return l;
}

scrubplan::TimingOptions<double> options(double period) {
  scrubplan::TimingOptions<double> o;
  o.period = period;
  o.tool = {kTool, kPress};
  return o;
}

Eigen::Vector3d tool_origin(const scrubplan::Setpoint<double>& s) {
  return (s.base_T_flange *
          scrubplan::flange_T_tool(scrubplan::ToolGeometry<double>{kTool, kPress}))
      .translation();
}

Eigen::Vector3d brush_tip(const scrubplan::Setpoint<double>& s) {
  return s.base_T_flange.translation() + kTool * s.base_T_flange.linear().col(2);
}

// The largest joint speed and acceleration of the setpoints by finite differences (the
// acceleration from three consecutive setpoints), as fractions of the limits.
std::pair<double, double> limit_ratios(const std::vector<scrubplan::Setpoint<double>>& sp,
                                       const scrubplan::ArmLimits<double>& L) {
  double vr = 0, ar = 0;
  for (std::size_t k = 2; k < sp.size(); ++k) {
    const double dt1 = sp[k - 1].t - sp[k - 2].t, dt2 = sp[k].t - sp[k - 1].t;
    const Vec v = (sp[k].q - sp[k - 1].q) / dt2;
    const Vec a =
        2.0 * ((sp[k].q - sp[k - 1].q) / dt2 - (sp[k - 1].q - sp[k - 2].q) / dt1) / (dt1 + dt2);
    vr = std::max(vr, (v.cwiseAbs().array() / L.max_speed.array()).maxCoeff());
    ar = std::max(ar, (a.cwiseAbs().array() / L.max_accel.array()).maxCoeff());
  }
  return {vr, ar};
}

}  // namespace

TEST_CASE("setpoints at the period follow the skin at the scrub speed, within the limits") {
  const auto lines = cylinder_lines(4, 0.1, 0.002, true);
  for (double period : {0.002, 0.005, 0.01, 0.02}) {
    CAPTURE(period);
    const auto o = options(period);
    const auto traj = scrubplan::time_parameterize(lines, Gantry{}, gantry_limits(), o);
    REQUIRE(traj.ok());
    const auto& sp = traj.setpoints;
    REQUIRE(sp.size() > 100);
    // Uniform period, the last one at the end of the motion.
    for (std::size_t k = 1; k + 1 < sp.size(); ++k) {
      REQUIRE(sp[k].t - sp[k - 1].t == Approx(period).margin(1e-12));
    }
    CHECK(sp.back().t == Approx(traj.duration).margin(1e-12));
    CHECK(sp.back().t - sp[sp.size() - 2].t <= period + 1e-12);
    // Phases in order: approach, scrub, retreat, (travel, approach, scrub, retreat)…
    std::vector<scrubplan::Phase> order;
    for (const auto& s : sp) {
      if (order.empty() || order.back() != s.phase) order.push_back(s.phase);
    }
    using P = scrubplan::Phase;
    REQUIRE(order.size() == 4 * 3 + 3);
    for (std::size_t k = 0; k < order.size(); ++k) {
      const P expect[4] = {P::approach, P::scrub, P::retreat, P::travel};
      CHECK(order[k] == expect[k % 4]);
    }
    // Scrub setpoints lie on the skin (the tool origin is the contact point): the chord error of
    // 2 mm samples on R = 0.2 m is h²/(8R) = 2.5 µm.
    double worst_surface = 0, worst_press = 0;
    std::vector<double> speeds;
    for (std::size_t k = 0; k < sp.size(); ++k) {
      if (sp[k].phase != P::scrub) continue;
      worst_surface = std::max(worst_surface, std::abs(surface_distance(tool_origin(sp[k]))));
      worst_press = std::max(worst_press, std::abs(sp[k].press - kPress));
      // The press measured geometrically: the brush tip below the skin along K.
      CHECK(-surface_distance(brush_tip(sp[k])) == Approx(kPress).margin(5e-6));
      if (k > 0 && sp[k - 1].phase == P::scrub) {
        speeds.push_back((tool_origin(sp[k]) - tool_origin(sp[k - 1])).norm() / period);
      }
    }
    CHECK(worst_surface <= 5e-6);
    CHECK(worst_press <= 1e-9);
    std::sort(speeds.begin(), speeds.end());
    CHECK(speeds[speeds.size() / 2] == Approx(o.scrub_speed).epsilon(1e-3));
    // Never faster than the scrub speed, to the 1e-4 the flange-linear interpolation between
    // nodes 0.5 mm apart leaves in the tool origin's speed (K turns by 2.5 mrad per node).
    CHECK(speeds.back() <= o.scrub_speed * (1 + 1e-4));
    // Joint speed and acceleration by finite differences, against the limits.
    const auto L = gantry_limits();
    const auto [vr, ar] = limit_ratios(sp, L);
    CHECK(vr <= 1.0);
    CHECK(ar <= 1.0);
    CHECK(traj.max_speed_ratio == Approx(vr).margin(1e-12));
    CHECK(traj.max_accel_ratio == Approx(ar).margin(1e-12));
    // While travelling the tip stays at least the standoff above the skin (analytic distance;
    // the planner's estimate uses the samples' tangent planes).
    double min_air = 1e9;
    for (const auto& s : sp) {
      if (s.phase == P::travel) min_air = std::min(min_air, surface_distance(brush_tip(s)));
    }
    CHECK(min_air >= o.standoff - 1e-4);
    CHECK(traj.min_travel_clearance >= o.standoff * 0.999);
    CHECK(traj.min_press == Approx(kPress).margin(1e-9));
    CHECK(traj.max_press == Approx(kPress).margin(1e-9));
  }
}

TEST_CASE("approach and retreat move along the tool axis between the standoff and the press") {
  const auto lines = cylinder_lines(1, 0.08, 0.002, false);
  const auto o = options(0.01);
  const auto traj = scrubplan::time_parameterize(lines, Gantry{}, gantry_limits(), o);
  REQUIRE(traj.ok());
  const auto& sp = traj.setpoints;
  REQUIRE(sp.front().phase == scrubplan::Phase::approach);
  CHECK(sp.front().press == Approx(-o.standoff).margin(1e-12));
  CHECK(surface_distance(brush_tip(sp.front())) == Approx(o.standoff).margin(1e-6));
  CHECK(sp.back().phase == scrubplan::Phase::retreat);
  CHECK(surface_distance(brush_tip(sp.back())) == Approx(o.standoff).margin(1e-6));
  // Along the approach the tool origin stays on the line through the first contact point along
  // K, and the orientation does not change.
  const auto& first = lines[0].samples.front();
  const Eigen::Vector3d K = first.base_T_tool.linear().col(2);
  for (const auto& s : sp) {
    if (s.phase != scrubplan::Phase::approach) break;
    const Eigen::Vector3d off = tool_origin(s) - first.point;
    CHECK((off - off.dot(K) * K).norm() <= 1e-9);
    CHECK((s.base_T_flange.linear() - first.base_T_flange.linear()).norm() <= 1e-9);
    CHECK(s.press >= -o.standoff - 1e-12);
    CHECK(s.press <= kPress + 1e-12);
  }
}

TEST_CASE("joint limits slow the path down locally, the checks stay within the limits") {
  const auto lines = cylinder_lines(2, 0.1, 0.002, true);
  const auto o = options(0.01);
  const auto fast = scrubplan::time_parameterize(lines, Gantry{}, gantry_limits(), o);
  auto tight = gantry_limits();
  // The wrist's pitch turns by 1/R rad per metre along the skin: 0.25 rad/s at 0.05 m/s. Cap it
  // at 0.1 rad/s: the scrub must slow to ≤ 0.1·R·margin = 0.018 m/s.
  tight.max_speed[4] = 0.1;
  const auto slow = scrubplan::time_parameterize(lines, Gantry{}, tight, o);
  REQUIRE(fast.ok());
  REQUIRE(slow.ok());
  CHECK(fast.slowed_fraction < 0.2);
  CHECK(slow.slowed_fraction > 0.95);
  CHECK(slow.max_speed_ratio <= 1.0);
  CHECK(slow.max_accel_ratio <= 1.0);
  CHECK(slow.scrub_time > 2.5 * fast.scrub_time);
  double vmax = 0;
  for (std::size_t k = 1; k < slow.setpoints.size(); ++k) {
    const auto& a = slow.setpoints[k - 1];
    const auto& b = slow.setpoints[k];
    if (a.phase == scrubplan::Phase::scrub && b.phase == scrubplan::Phase::scrub) {
      vmax = std::max(vmax, (tool_origin(b) - tool_origin(a)).norm() / (b.t - a.t));
    }
  }
  CHECK(vmax <= 0.1 * kR * o.speed_margin * 1.01);
}

TEST_CASE("a motion the joint limits hold almost still fails as too long, allocating nothing") {
  const auto lines = cylinder_lines(2, 0.1, 0.002, true);
  auto o = options(0.01);
  auto crawl = gantry_limits();
  // The wrist pitch at 1e-9 rad/s: the scrub would crawl at ≈ 1.8e-10 m/s, ≈ 10⁹ s for the
  // 0.2 m of skin, 10¹¹ setpoints at 10 ms (without the bound: std::bad_alloc, or worse).
  crawl.max_speed[4] = 1e-9;
  const auto slow = scrubplan::time_parameterize(lines, Gantry{}, crawl, o);
  CHECK(slow.status == scrubplan::TimingStatus::too_long);
  CHECK(slow.setpoints.empty());
  CHECK(slow.duration > 1e8);
  CHECK(slow.failed_phase == scrubplan::Phase::scrub);  // the slowest node is on the skin
  CHECK_THAT(slow.message, Catch::Contains("max_duration") && Catch::Contains("m/s"));
  CHECK(std::string(scrubplan::to_string(slow.status)) == "too long");
  // The bound itself: the normal motion passes under the default hour and fails under 1 s.
  const auto fast = scrubplan::time_parameterize(lines, Gantry{}, gantry_limits(), o);
  REQUIRE(fast.ok());
  CHECK(fast.duration > 1.0);
  o.max_duration = 1.0;
  const auto bounded = scrubplan::time_parameterize(lines, Gantry{}, gantry_limits(), o);
  CHECK(bounded.status == scrubplan::TimingStatus::too_long);
  CHECK(bounded.duration == Approx(fast.duration).epsilon(1e-9));
  o.max_duration = 0;
  CHECK_THROWS_AS(scrubplan::time_parameterize(lines, Gantry{}, gantry_limits(), o),
                  scrubplan::Error);
}

TEST_CASE("a straight hop that would cut toward the body is lifted to keep the standoff") {
  // Not serpentine: each line ends at x = +w and the next starts at x = −w. The straight chord
  // between the two standoff points passes within R + standoff − (R + s)(1 − cos φ) of the axis.
  const auto lines = cylinder_lines(2, 0.15, 0.002, false);
  const auto o = options(0.01);
  const auto traj = scrubplan::time_parameterize(lines, Gantry{}, gantry_limits(), o);
  REQUIRE(traj.ok());
  double min_air = 1e9;
  std::size_t travelling = 0;
  for (const auto& s : traj.setpoints) {
    if (s.phase != scrubplan::Phase::travel) continue;
    ++travelling;
    min_air = std::min(min_air, surface_distance(brush_tip(s)));
  }
  REQUIRE(travelling > 10);
  CHECK(min_air >= o.standoff - 1e-4);
}

// The forward kinematics of the gantry: the flange at q[0..2], oriented by the RPY q[3..5].
scrubplan::Pose3d gantry_forward(const Vec& q) {
  scrubplan::Pose3d T = scrubplan::Pose3d::Identity();
  T.translation() = q.head<3>();
  T.linear() = scrubplan::rpy_to_rotation(Eigen::Vector3d(q.tail<3>()));
  return T;
}

// The gantry's IK that, past flange x = x_f, answers with the other wrist branch of the same
// rotation, (roll + π, π − pitch, yaw + π): 3 joints jump by about π there.
struct FlippingGantry {
  double x_f;
  std::optional<Vec> operator()(const scrubplan::Pose3d& T, const Vec*) const {
    auto q = Gantry{}(T, nullptr);
    if (T.translation().x() > x_f) {
      (*q)[3] += kPi;
      (*q)[4] = kPi - (*q)[4];
      (*q)[5] += kPi;
    }
    return q;
  }
};

namespace {

// Flange x of sample k's contact and standoff poses.
std::pair<double, double> contact_and_standoff_x(const scrubplan::PathFrames<double>& line,
                                                 std::size_t k,
                                                 const scrubplan::TimingOptions<double>& o) {
  const auto& s = line.samples[k];
  return {s.base_T_flange.translation().x(),
          scrubplan::at_press(s, -o.standoff, o.tool.tool_length).translation().x()};
}

// The samples the skipped ranges of line `line` cover.
std::vector<std::size_t> skipped_samples(const scrubplan::JointTrajectory<double>& j,
                                         std::size_t line) {
  std::vector<std::size_t> out;
  for (const auto& r : j.skipped) {
    if (r.line != line) continue;
    for (std::size_t k = r.first; k < r.end; ++k) out.push_back(k);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<scrubplan::Phase> phase_order(const std::vector<scrubplan::Setpoint<double>>& sp) {
  std::vector<scrubplan::Phase> order;
  for (const auto& s : sp) {
    if (order.empty() || order.back() != s.phase) order.push_back(s.phase);
  }
  return order;
}

// Every phase starts and ends at rest: across a phase change at time t_b (σ̇ = 0 there) the
// joints move by at most ½·q̈max·((t_b − t₀)² + (t₁ − t_b)²) ≤ ½·q̈max·T² between setpoints.
double worst_rest_ratio(const std::vector<scrubplan::Setpoint<double>>& sp,
                        const scrubplan::ArmLimits<double>& L, double T) {
  double worst = 0;
  for (std::size_t k = 1; k < sp.size(); ++k) {
    if (sp[k].phase == sp[k - 1].phase) continue;
    const Vec dq = (sp[k].q - sp[k - 1].q).cwiseAbs();
    worst = std::max(worst, (dq.array() / (0.5 * L.max_accel.array() * T * T)).maxCoeff());
  }
  return worst;
}

}  // namespace

TEST_CASE("an unreachable stretch in the middle of a line: two pieces, the stretch reported") {
  const auto lines = cylinder_lines(1, 0.1, 0.002, false);
  const auto o = options(0.01);
  const auto L = gantry_limits();
  // The gantry refuses a slab of flange x in the middle of the line, near the skin only (the
  // flange within r_cut of the cylinder's axis: the contact poses, not the standoff, so that the
  // arm can travel over it in the air).
  const double x_lo = 0.01, x_hi = 0.03, r_cut = kR + kTool + 0.02;
  const auto radial = [](const Eigen::Vector3d& p) {
    return std::hypot(p.x() - kAxis.x(), p.z() - kAxis.z());
  };
  const auto in_slab = [&](const scrubplan::Pose3d& T) {
    return T.translation().x() >= x_lo && T.translation().x() <= x_hi &&
           radial(T.translation()) < r_cut;
  };
  const auto holed = [&](const scrubplan::Pose3d& T, const Vec* prev) -> std::optional<Vec> {
    if (in_slab(T)) return std::nullopt;
    return Gantry{}(T, prev);
  };
  // Truth: a sample is out when its approach (radial on the cylinder: the flange moves along K
  // from the standoff to the contact, x and the radius linear along it) enters the slab below
  // r_cut.
  std::vector<std::size_t> out;
  for (std::size_t k = 0; k < lines[0].samples.size(); ++k) {
    const auto& smp = lines[0].samples[k];
    const Eigen::Vector3d c = smp.base_T_flange.translation();
    const Eigen::Vector3d a =
        scrubplan::at_press(smp, -o.standoff, o.tool.tool_length).translation();
    const double w = (r_cut - radial(c)) / (radial(a) - radial(c));
    REQUIRE((w > 0 && w < 1));
    const double x_cut = c.x() + w * (a.x() - c.x());
    if (std::max(c.x(), x_cut) >= x_lo && std::min(c.x(), x_cut) <= x_hi) out.push_back(k);
  }
  REQUIRE(out.size() >= 5);
  REQUIRE(out.front() > 10);
  REQUIRE(out.back() + 10 < lines[0].samples.size());
  for (std::size_t k = 1; k < out.size(); ++k) REQUIRE(out[k] == out[k - 1] + 1);

  const auto j = scrubplan::time_parameterize(lines, holed, L, o);
  INFO(j.message);
  REQUIRE(j.ok());
  CHECK(j.pieces == 2);
  CHECK(skipped_samples(j, 0) == out);
  // One range (the pieces of it found one cut at a time are merged).
  REQUIRE(j.skipped.size() == 1);
  CHECK(j.skipped[0].first == out.front());
  CHECK(j.skipped[0].end == out.back() + 1);
  for (const auto& r : j.skipped) {
    CHECK(r.reason == scrubplan::SkipReason::unreachable);
    CHECK(r.posed == r.end - r.first);
  }
  CHECK(scrubplan::summarize(j.skipped).samples == out.size());
  using P = scrubplan::Phase;
  CHECK(phase_order(j.setpoints) == std::vector<P>{P::approach, P::scrub, P::retreat, P::travel,
                                                   P::approach, P::scrub, P::retreat});
  // Both pieces scrub right up to the stretch: the first retreats from the last sample before
  // it, the second approaches the first after it.
  std::size_t before = SIZE_MAX, after = SIZE_MAX;
  bool second = false;
  for (std::size_t k = 0; k < j.setpoints.size(); ++k) {
    const auto& sp = j.setpoints[k];
    CHECK_FALSE(in_slab(sp.base_T_flange));
    if (sp.phase == P::travel) second = true;
    if (sp.phase == P::retreat && !second) before = sp.index;
    if (sp.phase == P::approach && second && after == SIZE_MAX) after = sp.index;
    if (sp.phase != P::scrub) continue;
    CHECK(!std::binary_search(out.begin(), out.end(), sp.index));
    CHECK(std::abs(surface_distance(tool_origin(sp))) <= 5e-6);
  }
  CHECK(before == out.front() - 1);
  CHECK(after == out.back() + 1);
  // Uniform period; within the limits by finite differences; every phase from rest to rest;
  // the tip keeps the standoff while travelling.
  for (std::size_t k = 1; k + 1 < j.setpoints.size(); ++k) {
    REQUIRE(j.setpoints[k].t - j.setpoints[k - 1].t == Approx(o.period).margin(1e-12));
  }
  const auto [vr, ar] = limit_ratios(j.setpoints, L);
  CHECK(vr <= 1.0);
  CHECK(ar <= 1.0);
  CHECK(worst_rest_ratio(j.setpoints, L, o.period) <= 1.0 + 1e-6);
  for (const auto& sp : j.setpoints) {
    if (sp.phase == P::travel) CHECK(surface_distance(brush_tip(sp)) >= o.standoff - 1e-4);
  }
  // Pieces cut shorter than the minimum are skipped too: a second slab 16 mm (flange x) past
  // the first leaves a piece of about 4 samples (8 mm of skin) between them, below the 1 cm
  // minimum; with no minimum length it is scrubbed.
  const double x2 = x_hi + 0.016;
  const auto two_holes = [&](const scrubplan::Pose3d& T, const Vec* prev) -> std::optional<Vec> {
    const double x = T.translation().x();
    if (in_slab(T) || (x >= x2 && x <= x2 + 0.01 && radial(T.translation()) < r_cut)) {
      return std::nullopt;
    }
    return Gantry{}(T, prev);
  };
  const auto j2 = scrubplan::time_parameterize(lines, two_holes, L, o);
  INFO(j2.message);
  REQUIRE(j2.ok());
  CHECK(j2.pieces == 2);
  const auto s2 = scrubplan::summarize(j2.skipped);
  CHECK(s2.too_short == 1);
  CHECK(s2.unreachable == 2);
  auto o_short = o;
  o_short.min_piece_length = 0;
  const auto j3 = scrubplan::time_parameterize(lines, two_holes, L, o_short);
  REQUIRE(j3.ok());
  CHECK(j3.pieces == 3);
  CHECK(scrubplan::summarize(j3.skipped).too_short == 0);
}

TEST_CASE("a branch flip in a line: retreat, change the branch in the air, approach again") {
  const auto lines = cylinder_lines(1, 0.1, 0.002, false);
  const auto o = options(0.01);
  const auto L = gantry_limits();
  // Past flange x = x_f the solver answers with the other wrist branch of the same rotation,
  // (roll + π, π − pitch, yaw + π): 3 joints jump by about π.
  const double x_f = 0.0123;
  const FlippingGantry flipping{x_f};
  // The twin is the same pose.
  {
    const auto& T = lines[0].samples.back().base_T_flange;
    REQUIRE(T.translation().x() > x_f);
    const auto q = flipping(T, nullptr);
    CHECK((gantry_forward(*q).matrix() - T.matrix()).norm() <= 1e-9);
  }
  // Without forward kinematics no joint-space travel: a flip ends the motion, as it did.
  const auto refused = scrubplan::time_parameterize(lines, flipping, L, o);
  CHECK(refused.status == scrubplan::TimingStatus::discontinuous);
  CHECK(refused.setpoints.empty());
  // Truth: the piece before ends at the last sample whose approach stays on the first branch,
  // the one after starts at the first whose approach is on the second; samples between (the
  // approach crosses x_f) cannot be reached on either without a flip.
  std::size_t last_first = 0, first_second = SIZE_MAX;
  for (std::size_t k = 0; k < lines[0].samples.size(); ++k) {
    const auto [cx, sx] = contact_and_standoff_x(lines[0], k, o);
    if (std::max(cx, sx) <= x_f) last_first = k;
    if (std::min(cx, sx) > x_f && first_second == SIZE_MAX) first_second = k;
  }
  REQUIRE(last_first > 10);
  REQUIRE(first_second + 10 < lines[0].samples.size());
  const auto j = scrubplan::time_parameterize(lines, flipping, L, o, {}, gantry_forward);
  INFO(j.message);
  REQUIRE(j.ok());
  CHECK(j.pieces == 2);
  REQUIRE(!j.skipped.empty());
  for (const auto& r : j.skipped) CHECK(r.reason == scrubplan::SkipReason::branch_flip);
  std::vector<std::size_t> between;
  for (std::size_t k = last_first + 1; k < first_second; ++k) between.push_back(k);
  CHECK(skipped_samples(j, 0) == between);
  if (between.empty()) {
    REQUIRE(j.skipped.size() == 1);
    CHECK(j.skipped[0].first == first_second);
    CHECK(j.skipped[0].end == first_second);
  }
  using P = scrubplan::Phase;
  CHECK(phase_order(j.setpoints) == std::vector<P>{P::approach, P::scrub, P::retreat, P::travel,
                                                   P::approach, P::scrub, P::retreat});
  std::size_t before = SIZE_MAX, after = SIZE_MAX;
  bool second = false;
  Vec travel_lo = Vec::Constant(6, 1e9), travel_hi = Vec::Constant(6, -1e9);
  for (const auto& sp : j.setpoints) {
    // The joints are the pose's (the solver's for the path, the FK's in the air).
    CHECK((gantry_forward(sp.q).matrix() - sp.base_T_flange.matrix()).norm() <= 1e-9);
    if (sp.phase == P::travel) {
      second = true;
      travel_lo = travel_lo.cwiseMin(sp.q);
      travel_hi = travel_hi.cwiseMax(sp.q);
      CHECK(surface_distance(brush_tip(sp)) >= o.standoff - 1e-4);
    }
    if (sp.phase == P::retreat && !second) before = sp.index;
    if (sp.phase == P::approach && second && after == SIZE_MAX) after = sp.index;
  }
  std::string skipped_text;
  for (const auto& r : j.skipped) skipped_text += scrubplan::to_string(r) + "; ";
  CAPTURE(skipped_text, last_first, first_second);
  CHECK(before == last_first);
  CHECK(after == first_second);
  // The travel turns the wrist by about π on three joints, within the limits.
  CHECK((travel_hi - travel_lo).tail<3>().minCoeff() >= 2.5);
  const auto [vr, ar] = limit_ratios(j.setpoints, L);
  CHECK(vr <= 1.0);
  CHECK(ar <= 1.0);
  CHECK(j.max_speed_ratio == Approx(vr).margin(1e-12));
  CHECK(worst_rest_ratio(j.setpoints, L, o.period) <= 1.0 + 1e-6);
  for (std::size_t k = 1; k + 1 < j.setpoints.size(); ++k) {
    REQUIRE(j.setpoints[k].t - j.setpoints[k - 1].t == Approx(o.period).margin(1e-12));
  }
}

TEST_CASE("a joint-space travel that would take the brush near the skin is not taken") {
  const auto lines = cylinder_lines(1, 0.1, 0.002, false);
  const auto L = gantry_limits();
  const double x_f = 0.0123;
  const FlippingGantry flipping{x_f};
  // Forward kinematics that lower the flange, against the outward normal of the nearest sample,
  // until the brush tip is 5 mm above the skin, at every pitch the path itself never has (both
  // branches of every sample, ± 0.3 rad): the middle of the wrist flip, where the joint-space
  // travel turns the pitch from p to π − p.
  std::vector<double> pitches;
  for (const auto& smp : lines[0].samples) {
    if (!smp.has_pose) continue;
    const double p = (*Gantry{}(smp.base_T_flange, nullptr))[4];
    REQUIRE(std::abs(kPi - 2 * p) > 1.0);  // the flip crosses pitches far from both
    pitches.push_back(p);
    pitches.push_back(kPi - p);
  }
  const auto sinking = [&](const Vec& q) {
    scrubplan::Pose3d T = gantry_forward(q);
    double nearest = 1e9;
    for (const double p : pitches) nearest = std::min(nearest, std::abs(q[4] - p));
    if (nearest > 0.3) {
      const Eigen::Vector3d tip = T.translation() + kTool * T.linear().col(2);
      const scrubplan::PathSample<double>* closest = nullptr;
      for (const auto& smp : lines[0].samples) {
        if (!closest || (smp.point - tip).squaredNorm() < (closest->point - tip).squaredNorm()) {
          closest = &smp;
        }
      }
      const double height = (tip - closest->point).dot(closest->normal);
      T.translation() -= (height - 0.005) * closest->normal;
    }
    return T;
  };
  auto o = options(0.01);
  const auto fine = scrubplan::time_parameterize(lines, flipping, L, o, {}, gantry_forward);
  REQUIRE(fine.ok());
  REQUIRE(fine.pieces == 2);
  // The guard off: the sinking travel is taken, and its brush tip passes 5 mm above the skin.
  o.joint_travel_clearance = 0;
  const auto unguarded = scrubplan::time_parameterize(lines, flipping, L, o, {}, sinking);
  REQUIRE(unguarded.ok());
  CHECK(unguarded.pieces == 2);
  CHECK(unguarded.min_travel_clearance == Approx(0.005).margin(1e-4));
  // The default (half the standoff): no such travel; the rest of the line is skipped instead.
  o = options(0.01);
  const auto guarded = scrubplan::time_parameterize(lines, flipping, L, o, {}, sinking);
  INFO(guarded.message);
  REQUIRE(guarded.ok());
  CHECK(guarded.pieces == 1);
  using P = scrubplan::Phase;
  CHECK(phase_order(guarded.setpoints) == std::vector<P>{P::approach, P::scrub, P::retreat});
  const auto skipped = skipped_samples(guarded, 0);
  REQUIRE(!skipped.empty());
  // Everything after the first piece, and nothing of it.
  const std::size_t n = lines[0].samples.size();
  std::size_t last_scrubbed = 0;  // the retreat leaves from the piece's last sample
  for (const auto& sp : guarded.setpoints) {
    if (sp.phase == P::retreat) last_scrubbed = sp.index;
  }
  CHECK(skipped.front() == last_scrubbed + 1);
  CHECK(skipped.back() == n - 1);
  CHECK(skipped.size() == n - 1 - last_scrubbed);
  bool unreachable = false;
  for (const auto& r : guarded.skipped)
    unreachable |= r.reason == scrubplan::SkipReason::unreachable;
  CHECK(unreachable);
  CHECK(guarded.min_travel_clearance >= 0.5 * o.standoff);
  // Misuse: a fraction outside [0, 1].
  o.joint_travel_clearance = 1.5;
  CHECK_THROWS_AS(scrubplan::time_parameterize(lines, flipping, L, o, {}, sinking),
                  scrubplan::Error);
}

TEST_CASE("an unreachable line end is skipped and reported, nothing reachable is unreachable") {
  const auto lines = cylinder_lines(3, 0.1, 0.002, true);
  const auto o = options(0.01);
  // Nothing beyond flange x = 0.05 m is reachable: each line loses its +x end.
  const auto limited = [](const scrubplan::Pose3d& T, const Vec* prev) -> std::optional<Vec> {
    if (T.translation().x() > 0.05) return std::nullopt;
    return Gantry{}(T, prev);
  };
  const auto j = scrubplan::time_parameterize(lines, limited, gantry_limits(), o);
  INFO(j.message);
  REQUIRE(j.ok());
  CHECK(j.pieces == 3);
  for (std::size_t li = 0; li < lines.size(); ++li) {
    std::vector<std::size_t> out;
    for (std::size_t k = 0; k < lines[li].samples.size(); ++k) {
      const auto [cx, sx] = contact_and_standoff_x(lines[li], k, o);
      if (std::max(cx, sx) > 0.05) out.push_back(k);
    }
    REQUIRE(!out.empty());
    CAPTURE(li);
    CHECK(skipped_samples(j, li) == out);
  }
  for (const auto& sp : j.setpoints) CHECK(sp.base_T_flange.translation().x() <= 0.05);
  // Nothing reachable: unreachable, nothing returned.
  const auto none = [](const scrubplan::Pose3d&, const Vec*) { return std::optional<Vec>(); };
  const auto bad = scrubplan::time_parameterize(lines, none, gantry_limits(), o);
  CHECK(bad.status == scrubplan::TimingStatus::unreachable);
  CHECK(bad.failed_line == 0);
  CHECK(bad.failed_index == 0);
  CHECK(bad.setpoints.empty());
  CHECK(bad.skipped.empty());
  CHECK(bad.message.find("line 0, sample 0") != std::string::npos);
  // A solver that jumps its yaw by 3 rad past x = 0 (not a branch: no joint-space travel
  // without forward kinematics): discontinuous.
  const auto flipping = [](const scrubplan::Pose3d& T, const Vec* prev) -> std::optional<Vec> {
    auto q = Gantry{}(T, prev);
    if (q && T.translation().x() > 0.0) (*q)[5] += 3.0;
    return q;
  };
  const auto flip = scrubplan::time_parameterize(lines, flipping, gantry_limits(), o);
  CHECK(flip.status == scrubplan::TimingStatus::discontinuous);
  CHECK(flip.setpoints.empty());
  // No line with a pose at all.
  const auto empty = scrubplan::time_parameterize(std::vector<scrubplan::PathFrames<double>>{},
                                                  Gantry{}, gantry_limits(), o);
  CHECK(empty.status == scrubplan::TimingStatus::empty);
}

TEST_CASE("skipped ranges print their line, samples and reason") {
  using R = scrubplan::SkipReason;
  CHECK(scrubplan::to_string(scrubplan::SkippedRange{2, 40, 53, 13, R::unreachable}) ==
        "line 2, samples 40-52 (13 posed): unreachable");
  CHECK(scrubplan::to_string(scrubplan::SkippedRange{0, 7, 8, 1, R::too_short}) ==
        "line 0, sample 7: piece too short");
  CHECK(scrubplan::to_string(scrubplan::SkippedRange{1, 30, 30, 0, R::branch_flip}) ==
        "line 1, between samples 29 and 30: branch flip");
}

// trim_to_reach against the reach itself: a gantry that reaches only a slab of x, so the
// samples it must trim are exactly those whose contact or standoff pose leaves the slab.
TEST_CASE("trim_to_reach takes the unreachable ends off a line and keeps its reachable middle") {
  auto lines = cylinder_lines(2, 0.1, 0.002, true);
  const auto o = options(0.01);
  const double x_lo = -0.06, x_hi = 0.04;
  const auto in_slab = [&](const scrubplan::Pose3d& T) {
    return T.translation().x() >= x_lo && T.translation().x() <= x_hi;
  };
  std::size_t calls = 0;
  const auto slab = [&](const scrubplan::Pose3d& T, const Vec* prev) -> std::optional<Vec> {
    ++calls;
    if (!in_slab(T)) return std::nullopt;
    return Gantry{}(T, prev);
  };
  for (std::size_t li = 0; li < lines.size(); ++li) {
    auto& line = lines[li];
    // Truth: each sample reachable in contact and at the standoff.
    std::vector<bool> reach;
    for (const auto& smp : line.samples) {
      reach.push_back(in_slab(smp.base_T_flange) &&
                      in_slab(scrubplan::at_press(smp, -o.standoff, o.tool.tool_length)));
    }
    const auto first = std::find(reach.begin(), reach.end(), true) - reach.begin();
    const auto last = reach.rend() - std::find(reach.rbegin(), reach.rend(), true);  // one past
    REQUIRE(first > 0);
    REQUIRE(last < std::ptrdiff_t(reach.size()));
    const std::size_t posed = line.report.with_pose;
    calls = 0;
    const auto t = scrubplan::trim_to_reach(line, slab, o);
    INFO("line " << li);
    CHECK(t.front + t.back == reach.size() - std::size_t(last - first));
    CHECK(line.report.with_pose == posed - t.total());
    CHECK(line.report.out_of_reach == t.total());
    for (std::size_t k = 0; k < line.samples.size(); ++k) {
      CHECK(line.samples[k].has_pose == (std::ptrdiff_t(k) >= first && std::ptrdiff_t(k) < last));
    }
    // The serpentine's second line runs right to left: its front is the +x end.
    CHECK((li == 0 ? t.back : t.front) > (li == 0 ? t.front : t.back));
    CHECK(calls <= 2 * (t.total() + 2));  // two poses per sample tested, from the ends only
  }
  // The trimmed lines time within the slab.
  const auto j = scrubplan::time_parameterize(lines, slab, gantry_limits(), o);
  REQUIRE(j.ok());
  for (const auto& sp : j.setpoints) CHECK(in_slab(sp.base_T_flange));
  // A line wholly out of reach keeps no pose; one wholly within loses nothing.
  auto far = cylinder_lines(1, 0.1, 0.002, false);
  const auto none = [](const scrubplan::Pose3d&, const Vec*) { return std::optional<Vec>(); };
  const auto all_out = scrubplan::trim_to_reach(far[0], none, o);
  CHECK(all_out.total() == far[0].samples.size());
  CHECK(far[0].report.with_pose == 0);
  auto near = cylinder_lines(1, 0.1, 0.002, false);
  CHECK(scrubplan::trim_to_reach(near[0], Gantry{}, o).total() == 0);
  CHECK(near[0].report.with_pose == near[0].samples.size());
}

TEST_CASE("invalid timing options and limits are misuse") {
  const auto lines = cylinder_lines(1, 0.05, 0.002, false);
  auto o = options(0.0);
  CHECK_THROWS_AS(scrubplan::time_parameterize(lines, Gantry{}, gantry_limits(), o),
                  scrubplan::Error);
  o = options(0.01);
  o.speed_margin = 1.5;
  CHECK_THROWS_AS(scrubplan::time_parameterize(lines, Gantry{}, gantry_limits(), o),
                  scrubplan::Error);
  auto L = gantry_limits();
  L.max_accel.resize(5);
  CHECK_THROWS_AS(scrubplan::time_parameterize(lines, Gantry{}, L, options(0.01)),
                  scrubplan::Error);
}

TEST_CASE("the motion time does not depend on the controller period, every period within limits") {
  // The Cartesian axes' acceleration limit is tight: 0.2 m/s², 0.18 with the margin. The real
  // acceleration of the scrub is the centripetal v²/R = 0.0125 m/s² at 0.05 m/s on R = 0.2 m,
  // well within it, so the scrub runs at the scrub speed between its ends at any period. Joined
  // by chords, the samples 2 mm apart would be corners where the velocity turns by h/R = 10 mrad:
  // setpoints T apart straddling one see v·(h/R)/T, 0.25 m/s² at 2 ms and 0.05 m/s² at 10 ms,
  // and a speed bounded by that would shrink with the period. With the orientation in steps
  // (deviation threshold: the frame turns by 5° at one sample in nine) the wrist's rate varies
  // sharply along the curve; that too must not make the time depend on the period.
  using Mode = scrubplan::OrientationMode;
  const Mode mode = GENERATE(Mode::smooth, Mode::deviation_threshold);
  CAPTURE(static_cast<int>(mode));
  const auto lines = cylinder_lines(4, 0.1, 0.002, true, mode);
  auto L = gantry_limits();
  L.max_accel.head<3>().setConstant(0.2);
  L.max_accel.tail<3>().setConstant(1.0);
  std::vector<double> durations;
  for (double period : {0.001, 0.002, 0.005, 0.01, 0.02}) {
    CAPTURE(period);
    const auto o = options(period);
    const auto traj = scrubplan::time_parameterize(lines, Gantry{}, L, o);
    REQUIRE(traj.ok());
    const auto& sp = traj.setpoints;
    REQUIRE(sp.size() > 100);
    durations.push_back(traj.duration);
    // The setpoints themselves, by finite differences at the period, against the limits.
    const auto [vr, ar] = limit_ratios(sp, L);
    CHECK(vr <= 1.0);
    CHECK(ar <= 1.0);
    CHECK(traj.max_speed_ratio == Approx(vr).margin(1e-12));
    CHECK(traj.max_accel_ratio == Approx(ar).margin(1e-12));
    // Between its ends the scrub runs at the scrub speed (the median over the scrub setpoints;
    // the orientation steps slow the wrist down, so only in smooth mode), never faster.
    std::vector<double> speeds;
    for (std::size_t k = 1; k < sp.size(); ++k) {
      if (sp[k].phase == scrubplan::Phase::scrub && sp[k - 1].phase == scrubplan::Phase::scrub) {
        speeds.push_back((tool_origin(sp[k]) - tool_origin(sp[k - 1])).norm() /
                         (sp[k].t - sp[k - 1].t));
      }
    }
    REQUIRE(!speeds.empty());
    std::sort(speeds.begin(), speeds.end());

    if (mode == Mode::smooth)
      CHECK(speeds[speeds.size() / 2] == Approx(o.scrub_speed).epsilon(1e-3));
    CHECK(speeds.back() <= o.scrub_speed * (1 + 1e-4));
  }
  // The same path takes (nearly) the same time at every period.
  const auto [lo, hi] = std::minmax_element(durations.begin(), durations.end());
  CAPTURE(durations);
  CHECK(*hi <= 1.1 * *lo);
}
