// The normal-accuracy target of issue 3 as a test: on the virtual-camera render of the
// (Loop-smoothed) MakeHuman back with the D435-like noise model on, the best estimator is within
// mean ≤ 2°, p95 ≤ 5° of the mesh's true normals; the paper's grid estimator is reported too
// and must stay within a looser bound, and at most 1 % of the samples may lack a normal. Truth:
// the render's smooth normals (independent of every estimator). docs/ACCURACY.md has the full table
// (bench/accuracy_normals.cpp).
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "scrubplan/io/frame_source.hpp"
#include "scrubplan/math.hpp"
#include "scrubplan/plan/plan.hpp"
#include "scrubplan/scene/default_scene.hpp"
#include "scrubplan/scene/depth_noise.hpp"
#include "scrubplan/surface/normal_error.hpp"
#include "support/back_scene.hpp"

namespace {

const scrubplan::test::BackScene& scene() {
  return scrubplan::test::back_scene();
}

}  // namespace

TEST_CASE("normal accuracy on the noisy MakeHuman back meets the target") {
  const auto& sc = scene();
  const auto K = scrubplan::PinholeIntrinsics<double>::d435_like();
  for (std::uint64_t seed : {1u, 2u}) {
    const auto cloud = scrubplan::apply_depth_noise(
                           sc.render, scrubplan::DepthNoiseModel<double>::d435_like(), seed)
                           .camera_p;
    scrubplan::PlanOptions<double> o;
    o.box = sc.crop;
    o.intrinsics = K;
    struct Counts {
      std::size_t samples = 0, missing = 0, truth_missing = 0;
    };
    const auto stats_of = [&](scrubplan::GridNormalMethod m, Counts& n) {
      o.normals = m;
      const auto plan = scrubplan::plan_frame(cloud, o);
      REQUIRE(plan.ok());
      std::vector<Eigen::Vector3d> est, tru;
      for (std::size_t i = 0; i < plan.lines.lines.size(); ++i) {
        const auto& smp = plan.lines.lines[i].samples.samples;
        for (std::size_t k = 0; k < smp.size(); ++k) {
          const auto uv = *K.project(smp[k].point);
          const auto u = std::size_t(std::lround(uv(0))), v = std::size_t(std::lround(uv(1)));
          est.push_back(plan.normals.normals[i].col(Eigen::Index(k)));
          tru.push_back(sc.render.smooth_normals[v * K.width + u]);
          ++n.samples;
          if (!(est.back().squaredNorm() > 0) || !est.back().allFinite()) ++n.missing;
          if (!(tru.back().squaredNorm() > 0)) ++n.truth_missing;
        }
      }
      return scrubplan::compare_normals(est, tru);
    };
    Counts dn, gn;
    const auto dense = stats_of(scrubplan::GridNormalMethod::dense, dn);
    const auto grid = stats_of(scrubplan::GridNormalMethod::dual_triangulation, gn);
    INFO("seed " << seed << ": dense mean " << dense.mean_deg << " p95 " << dense.p95_deg
                 << "; grid mean " << grid.mean_deg << " p95 " << grid.p95_deg);
    INFO("samples without a normal: dense " << dn.missing << " of " << dn.samples << ", grid "
                                            << gn.missing << " of " << gn.samples
                                            << "; without a true normal " << dn.truth_missing);
    // Missing normals: every sample is a valid pixel of the region, and an estimator leaves it
    // without a normal only when no triangle of valid neighbours surrounds it — its neighbours
    // along the line and on the lines beside it dropped (the noise model drops 0.1 % of the
    // pixels independently: ≈ 1e-6 of the samples) or beyond the region, which only a line's end
    // can be (2 of ≈ 120 samples a line, 1.7 %, were every end to lose it). Measured: 0 of 2,377
    // (seed 1) and 0 of 2,402 (seed 2) for both estimators. Bound: 1 %. The truth covers every
    // sample (the render's smooth normal at the sample's pixel).
    CHECK(dn.missing * 100 <= dn.samples);
    CHECK(gn.missing * 100 <= gn.samples);
    CHECK(dn.truth_missing == 0);
    CHECK(dense.compared == dn.samples - dn.missing);
    CHECK(grid.compared == gn.samples - gn.missing);
    CHECK(dense.compared > 2000);
    CHECK(dense.mean_deg <= 2.0);
    CHECK(dense.p95_deg <= 5.0);
    CHECK(grid.mean_deg <= 5.0);
    CHECK(grid.p95_deg <= 12.0);
  }
}

// The apps' default tool orientation (issue 23 §8): on views of the MakeHuman back the default
// scene does not use — the camera moved sideways and up, nearer and farther, turned — the tool
// axis K of every sample is compared with the true inward normal −n at the sample's pixel (the
// render's smooth normal). `smooth` with a half-window of 2 samples (the default of scrubplan-plan
// and scrubplan-run) keeps within 2° mean (6° max on the default scene, app.plan.default_scene);
// `deviation` (the former scrubplan-plan default)
// and `smooth` over ±10 samples (the former scrubplan-run default, 2.7° mean and 10° max here: a
// ±20 mm average on a curved back) are reported beside it. The noise is the D435-like model.
TEST_CASE("the default tool orientation keeps the axis near the true normal on new views") {
  auto mesh = scrubplan::io::read_default_mesh();
  REQUIRE(mesh);
  const auto K = scrubplan::PinholeIntrinsics<double>::d435_like();
  const double h = scrubplan::makehuman::kShoulderBladeHeight;
  const double zb = scrubplan::makehuman::kBackSurfaceZ;
  struct View {
    double dx, dy, distance, look_dx;
  };
  // Sideways, up and down, nearer and farther, looking past the spine.
  const View views[] = {{0.05, 0.0, 0.70, 0.0},
                        {-0.06, 0.04, 0.65, 0.02},
                        {0.0, -0.05, 0.80, -0.03},
                        {0.09, 0.02, 0.75, 0.04}};
  std::uint64_t seed = 11;
  for (const auto& v : views) {
    const Eigen::Vector3d eye(v.dx, h + v.dy, zb - v.distance);
    const Eigen::Vector3d at(v.look_dx, h, zb);
    const auto mesh_T_camera = scrubplan::look_at<double>(eye, at, Eigen::Vector3d(0, -1, 0));
    const auto sc = scrubplan::render_scene(
        mesh.value(), 2, K, mesh_T_camera, scrubplan::DepthNoiseModel<double>::d435_like(), seed++);
    scrubplan::PlanOptions<double> o;
    o.region = scrubplan::RegionMode::automatic;
    o.box = scrubplan::makehuman::back_box_in_camera(mesh_T_camera);
    o.intrinsics = K;
    o.normals = scrubplan::GridNormalMethod::dense;
    const auto axis_error = [&](scrubplan::OrientationMode mode, int half_window) {
      o.frames.mode = mode;
      o.frames.smooth_half_window = half_window;
      const auto plan = scrubplan::plan_frame(sc.noisy.camera_p, o);
      REQUIRE(plan.ok());
      double sum = 0, worst = 0;
      std::size_t n = 0;
      for (const auto& line : plan.frames) {
        for (const auto& s : line.samples) {
          if (!s.has_pose) continue;
          const auto uv = K.project(s.point);  // base frame = camera frame here
          REQUIRE(uv);
          const auto u = std::size_t(std::lround((*uv)(0))), w = std::size_t(std::lround((*uv)(1)));
          Eigen::Vector3d n_true = sc.render.smooth_normals[w * K.width + u];
          if (!n_true.allFinite()) continue;
          if (n_true.dot(-s.point) < 0) n_true = -n_true;  // outward: toward the camera
          const Eigen::Vector3d axis = s.base_T_tool.linear().col(2);
          const double deg = std::acos(std::clamp(axis.dot(-n_true.normalized()), -1.0, 1.0)) *
                             180.0 / scrubplan::kPi;
          sum += deg;
          worst = std::max(worst, deg);
          ++n;
        }
      }
      REQUIRE(n > 1000);
      return std::make_pair(sum / double(n), worst);
    };
    const auto smooth = axis_error(scrubplan::OrientationMode::smooth, 2);
    const auto wide = axis_error(scrubplan::OrientationMode::smooth, 10);
    const auto deviation = axis_error(scrubplan::OrientationMode::deviation_threshold, 3);
    INFO("view dx " << v.dx << " dy " << v.dy << " distance " << v.distance << ": smooth mean "
                    << smooth.first << " max " << smooth.second << " deg; deviation mean "
                    << deviation.first << " max " << deviation.second << " deg");
    // Mean within 2° on every view. The largest errors are the normal estimator's, not the
    // orientation's: on the last image rows (the dense estimator's box cut by the image border,
    // rows 475 of 480) and at the line ends on the flanks (50° incidence) — 5.4° on the view
    // nearest the default scene's, 6.4–8.6° on the others (measured); the bound is 9°, and the
    // ±10-sample average of the former scrubplan-run default is 10–14° there.
    CHECK(smooth.first <= 2.0);
    CHECK(smooth.second <= 9.0);
    CHECK(smooth.first < wide.first);
    CHECK(smooth.first < deviation.first);
    std::printf(
        "orientation on a new view (dx %.2f, dy %.2f, %.2f m): smooth(2) %.2f / %.2f deg, "
        "smooth(10) %.2f / %.2f deg, deviation %.2f / %.2f deg (mean / max)\n",
        v.dx, v.dy, v.distance, smooth.first, smooth.second, wide.first, wide.second,
        deviation.first, deviation.second);
  }
}
