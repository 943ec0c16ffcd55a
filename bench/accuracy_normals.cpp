// bench/accuracy_normals.cpp — scrubplan-accuracy: the normal-accuracy study of docs/ACCURACY.md.
//
// The MakeHuman body (data/makehuman/base.obj, group `body`, metres), smoothed by two levels of
// Loop subdivision (MakeHuman itself shows its base mesh subdivided; the raw quads are ~1.7 cm
// and their facets alone differ from the smooth skin by up to ~10°), rendered by the virtual
// depth camera from the default pose (0.7 m behind the back at shoulder-blade height, 640 × 480,
// D435-like intrinsics), with each noise model. The region is the automatic region cropped to
// the back box. Truth: the render's smooth normal at each pixel (for the grid estimators: at the
// pixel each sample projects to). Printed as Markdown tables: mean, median, p95, max (degrees).
//
//   scrubplan-accuracy [--levels 2] [--seeds 3]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "scrubplan/io/frame_source.hpp"
#include "scrubplan/plan/plan.hpp"
#include "scrubplan/scene/default_scene.hpp"
#include "scrubplan/scene/depth_noise.hpp"
#include "scrubplan/surface/dense_normals.hpp"
#include "scrubplan/surface/normal_error.hpp"

#ifdef SCRUBPLAN_BENCH_HAVE_PCL
#include <pcl/features/integral_image_normal.h>
#include <pcl/features/normal_3d.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#endif

namespace {

using Vec = Eigen::Vector3d;

struct Row {
  std::string variant;
  scrubplan::NormalErrorStats s;
};

void print_table(const char* title, const std::vector<Row>& rows) {
  std::printf("\n### %s\n\n| variant | compared | mean ° | median ° | p95 ° | max ° |\n", title);
  std::printf("|---|---:|---:|---:|---:|---:|\n");
  for (const auto& r : rows) {
    std::printf("| %s | %zu | %.2f | %.2f | %.2f | %.1f |\n", r.variant.c_str(), r.s.compared,
                r.s.mean_deg, r.s.median_deg, r.s.p95_deg, r.s.max_deg);
  }
}

// Pools the per-seed errors by averaging the statistics (each seed has the same pixels).
scrubplan::NormalErrorStats pool(const std::vector<scrubplan::NormalErrorStats>& v) {
  scrubplan::NormalErrorStats s;
  for (const auto& x : v) {
    s.compared += x.compared;
    s.mean_deg += x.mean_deg / double(v.size());
    s.median_deg += x.median_deg / double(v.size());
    s.p95_deg += x.p95_deg / double(v.size());
    s.max_deg = std::max(s.max_deg, x.max_deg);
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  int levels = 2, seeds = 3;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--levels")) levels = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--seeds")) seeds = std::atoi(argv[i + 1]);
  }
  auto obj = scrubplan::io::read_default_mesh();
  if (!obj) {
    std::fprintf(stderr, "%s\n", obj.error().c_str());
    return 2;
  }
  const auto K = scrubplan::PinholeIntrinsics<double>::d435_like();
  const auto mesh_T_camera = scrubplan::default_back_camera(0.7);
  const auto scene = scrubplan::render_scene(obj.value(), levels, K, mesh_T_camera,
                                             scrubplan::DepthNoiseModel<double>::none(), 0);
  const auto& mesh = scene.skin;
  const auto& render = scene.render;
  const Eigen::AlignedBox3d crop = scrubplan::makehuman::back_box_in_camera(mesh_T_camera);
  std::printf(
      "scrubplan-accuracy: MakeHuman body, %d Loop level(s), %zu triangles; %zu valid "
      "pixels; %d seed(s) per noisy model\n",
      levels, mesh.triangle_count(), render.valid_count(), seeds);

  struct Model {
    const char* name;
    scrubplan::DepthNoiseModel<double> m;
  };
  const Model models[] = {
      {"no noise", scrubplan::DepthNoiseModel<double>::none()},
      {"D435-like (sigma = 1.85 mm at 0.7 m)", scrubplan::DepthNoiseModel<double>::d435_like()},
      {"Kinect v1-like", scrubplan::DepthNoiseModel<double>::kinect_v1()}};
  for (const auto& model : models) {
    const int runs = model.m.depth_unit == 0 ? 1 : seeds;
    std::vector<std::string> names;
    std::vector<std::vector<scrubplan::NormalErrorStats>> per_variant;
    const auto add = [&](const std::string& name, const scrubplan::NormalErrorStats& s) {
      for (std::size_t k = 0; k < names.size(); ++k) {
        if (names[k] == name) {
          per_variant[k].push_back(s);
          return;
        }
      }
      names.push_back(name);
      per_variant.push_back({s});
    };
    for (int seed = 1; seed <= runs; ++seed) {
      const auto cloud =
          scrubplan::apply_depth_noise(render, model.m, std::uint64_t(seed)).camera_p;
      scrubplan::AutoRegionOptions<double> ao;
      ao.box = crop;
      const auto region = scrubplan::auto_region(cloud, ao);
      if (!region.region) {
        std::fprintf(stderr, "no region: %s\n", region.message.c_str());
        return 1;
      }
      const auto& mask = region.region->mask;
      std::vector<Vec> truth(cloud.size(), Vec::Zero());
      for (std::size_t i = 0; i < cloud.size(); ++i) {
        if (mask[i] && render.smooth_normals[i].allFinite()) truth[i] = render.smooth_normals[i];
      }
      // Dense estimators over the region's pixels.
      for (const auto& [r, sm] : std::vector<std::pair<int, int>>{{2, 0}, {4, 0}, {4, 2}, {8, 4}}) {
        scrubplan::DenseNormalOptions<double> d;
        d.radius = r;
        d.smoothing = sm;
        add("dense dual triangulation, r " + std::to_string(r) + ", smoothing " +
                std::to_string(2 * sm + 1) + "²",
            scrubplan::compare_normals(
                scrubplan::dense_dual_triangulation_normals(cloud, d).normals, truth));
      }
      for (int r : {3, 8}) {
        scrubplan::DenseNormalOptions<double> d;
        d.radius = r;
        add("dense PCA, " + std::to_string(2 * r + 1) + "² window",
            scrubplan::compare_normals(scrubplan::dense_pca_normals(cloud, d).normals, truth));
      }
#ifdef SCRUBPLAN_BENCH_HAVE_PCL
      {
        pcl::PointCloud<pcl::PointXYZ>::Ptr p(new pcl::PointCloud<pcl::PointXYZ>);
        p->width = std::uint32_t(cloud.width);
        p->height = std::uint32_t(cloud.height);
        p->is_dense = false;
        p->points.resize(cloud.size());
        for (std::size_t i = 0; i < cloud.size(); ++i) {
          p->points[i].x = float(cloud.points[i].x());
          p->points[i].y = float(cloud.points[i].y());
          p->points[i].z = float(cloud.points[i].z());
        }
        using IINE = pcl::IntegralImageNormalEstimation<pcl::PointXYZ, pcl::Normal>;
        for (const auto& [method, name] :
             std::vector<std::pair<IINE::NormalEstimationMethod, std::string>>{
                 {IINE::AVERAGE_3D_GRADIENT, "PCL IntegralImage AVERAGE_3D_GRADIENT (10, 0.02)"},
                 {IINE::COVARIANCE_MATRIX, "PCL IntegralImage COVARIANCE_MATRIX (10, 0.02)"}}) {
          IINE ne;
          ne.setNormalEstimationMethod(method);
          ne.setMaxDepthChangeFactor(0.02f);
          ne.setNormalSmoothingSize(10.0f);
          ne.setInputCloud(p);
          pcl::PointCloud<pcl::Normal> out;
          ne.compute(out);
          std::vector<Vec> est(cloud.size(), Vec::Zero());
          for (std::size_t i = 0; i < cloud.size(); ++i) {
            const auto& n = out.points[i];
            if (std::isfinite(n.normal_x)) est[i] = Vec(n.normal_x, n.normal_y, n.normal_z);
          }
          add(name, scrubplan::compare_normals(est, truth, true));
        }
      }
#endif
      // The scan-line grid (20 lines, s = 10 mm, l = 2 mm, median 5) and its estimators.
      scrubplan::PlanOptions<double> po;
      po.box = crop;
      for (const auto& [method, stride, name] :
           std::vector<std::tuple<scrubplan::GridNormalMethod, int, std::string>>{
               {scrubplan::GridNormalMethod::dual_triangulation, 1,
                "grid dual triangulation, paper stride (P(i,j±1))"},
               {scrubplan::GridNormalMethod::dual_triangulation, 0,
                "grid dual triangulation, matched stride (default)"},
               {scrubplan::GridNormalMethod::pca, 0, "grid PCA (±2 samples, 3 lines)"},
               {scrubplan::GridNormalMethod::dense, 0,
                "dense dual triangulation r 8, 9² smoothing, at the samples"}}) {
        po.normals = method;
        po.normal_options.along_line_stride = stride;
        po.intrinsics = K;
        const auto plan = scrubplan::plan_frame(cloud, po);
        if (!plan.ok()) {
          std::fprintf(stderr, "plan failed: %s\n", plan.message.c_str());
          return 1;
        }
        std::vector<Vec> est, tru;
        for (std::size_t i = 0; i < plan.lines.lines.size(); ++i) {
          const auto& smp = plan.lines.lines[i].samples.samples;
          for (std::size_t k = 0; k < smp.size(); ++k) {
            const auto uv = K.project(smp[k].point);
            if (!uv) continue;
            const long u = std::lround((*uv)(0)), v = std::lround((*uv)(1));
            if (u < 0 || v < 0 || u >= long(K.width) || v >= long(K.height)) continue;
            Vec n = render.smooth_normals[std::size_t(v) * K.width + std::size_t(u)];
            if (!n.allFinite()) continue;
            est.push_back(plan.normals.normals[i].col(Eigen::Index(k)));
            tru.push_back(n);
          }
        }
        add(name, scrubplan::compare_normals(est, tru));
      }
    }
    std::vector<Row> rows;
    for (std::size_t k = 0; k < names.size(); ++k) rows.push_back({names[k], pool(per_variant[k])});
    print_table(model.name, rows);
  }
  return 0;
}
