// The normal-accuracy target of issue 3 as a test: on the virtual-camera render of the
// (Loop-smoothed) MakeHuman back with the D435-like noise model on, the best estimator is within
// mean ≤ 2°, p95 ≤ 5° of the mesh's true normals; the paper's grid estimator is reported too
// and must stay within a looser bound. Truth: the render's smooth normals (independent of every
// estimator). docs/ACCURACY.md has the full table (bench/accuracy_normals.cpp).
#include <catch2/catch.hpp>
#include <string>

#include "scrubplan/depth_noise.hpp"
#include "scrubplan/io/obj.hpp"
#include "scrubplan/normals.hpp"
#include "scrubplan/plan.hpp"
#include "scrubplan/subdivision.hpp"
#include "scrubplan/virtual_camera.hpp"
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
    const auto stats_of = [&](scrubplan::GridNormalMethod m) {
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
        }
      }
      return scrubplan::compare_normals(est, tru);
    };
    const auto dense = stats_of(scrubplan::GridNormalMethod::dense);
    const auto grid = stats_of(scrubplan::GridNormalMethod::dual_triangulation);
    INFO("seed " << seed << ": dense mean " << dense.mean_deg << " p95 " << dense.p95_deg
                 << "; grid mean " << grid.mean_deg << " p95 " << grid.p95_deg);
    CHECK(dense.compared > 2000);
    CHECK(dense.mean_deg <= 2.0);
    CHECK(dense.p95_deg <= 5.0);
    CHECK(grid.mean_deg <= 5.0);
    CHECK(grid.p95_deg <= 12.0);
  }
}
