// The normal-accuracy target of issue 3 as a test: on the virtual-camera render of the
// (Loop-smoothed) MakeHuman back with the D435-like noise model on, the best estimator is within
// mean ≤ 2°, p95 ≤ 5° of the mesh's true normals; the paper's grid estimator is reported too
// and must stay within a looser bound, and at most 1 % of the samples may lack a normal. Truth:
// the render's smooth normals (independent of every estimator). docs/ACCURACY.md has the full table
// (bench/accuracy_normals.cpp).
#include <catch2/catch.hpp>
#include <string>

#include "scrubplan/io/obj.hpp"
#include "scrubplan/plan/plan.hpp"
#include "scrubplan/scene/depth_noise.hpp"
#include "scrubplan/scene/subdivision.hpp"
#include "scrubplan/scene/virtual_camera.hpp"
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
