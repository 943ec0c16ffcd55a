// bench/bench_virtual_camera.cpp — the virtual depth camera and the noise model on the default
// scene (MakeHuman body, 26,756 triangles, seen from default_back_camera(0.7)).
//
//  * BM_Render/raster/<S>/<W>       VirtualCamera::render at W × 3W/4 (intrinsics d435_like()
//                                   scaled to W), reusing the camera and the output;
//  * BM_Render/brute_force/80       the baseline: per pixel, a Möller–Trumbore ray cast against
//                                   every triangle (with the same back-face culling), at 80 × 60
//                                   only (at 640 × 480 it would take seconds); compare its time
//                                   per pixel (items/s) with BM_Render/raster/double/80 in the
//                                   same run;
//  * BM_Noise/d435/640              apply_depth_noise on the rendered 640 × 480 frame.
// Items are pixels.
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "scrubplan/scene/default_scene.hpp"
#include "scrubplan/scene/depth_noise.hpp"

namespace {

// Bench utility, not the library's OBJ reader: the `v` lines of base.obj and the `f` lines of
// group `body` (quads split into two triangles), scaled to metres.
const scrubplan::TriangleMesh<double>& makehuman_body() {
  static const scrubplan::TriangleMesh<double> mesh = [] {
    scrubplan::TriangleMesh<double> m;
    std::ifstream in(std::string(SCRUBPLAN_DATA_DIR) + "/makehuman/base.obj");
    std::string line, group;
    while (std::getline(in, line)) {
      std::istringstream is(line);
      std::string tag;
      is >> tag;
      if (tag == "v") {
        double x, y, z;
        is >> x >> y >> z;
        m.vertices.emplace_back(0.1 * x, 0.1 * y, 0.1 * z);
      } else if (tag == "g") {
        is >> group;
      } else if (tag == "f" && group == "body") {
        std::vector<std::uint32_t> idx;
        std::string tok;
        while (is >> tok) idx.push_back(static_cast<std::uint32_t>(std::stoul(tok) - 1));
        for (std::size_t k = 1; k + 1 < idx.size(); ++k) {
          m.triangles.push_back({idx[0], idx[k], idx[k + 1]});
        }
      }
    }
    return m;
  }();
  return mesh;
}

template <typename S>
scrubplan::PinholeIntrinsics<S> intrinsics(std::size_t width) {
  auto K = scrubplan::PinholeIntrinsics<S>::d435_like();
  const S k = S(width) / S(640);
  K.width = width;
  K.height = width * 3 / 4;
  K.fx *= k;
  K.fy *= k;
  K.cx = (K.cx + S(0.5)) * k - S(0.5);
  K.cy = (K.cy + S(0.5)) * k - S(0.5);
  return K;
}

template <typename S>
void BM_Render_raster(benchmark::State& state) {
  const auto width = static_cast<std::size_t>(state.range(0));
  scrubplan::TriangleMesh<S> mesh;
  for (const auto& v : makehuman_body().vertices) mesh.vertices.push_back(v.template cast<S>());
  mesh.triangles = makehuman_body().triangles;
  const auto K = intrinsics<S>(width);
  scrubplan::VirtualCamera<S> camera(mesh, K);
  const auto pose = scrubplan::default_back_camera<S>(S(0.7));
  scrubplan::DepthRender<S> frame;
  for (auto _ : state) {
    camera.render(pose, frame);
    benchmark::DoNotOptimize(frame.camera_p.points.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(K.width * K.height));
  state.counters["valid"] = static_cast<double>(frame.valid_count());
  state.counters["triangles"] = static_cast<double>(mesh.triangle_count());
}
BENCHMARK_TEMPLATE(BM_Render_raster, double)
    ->Name("BM_Render/raster/double")
    ->Arg(80)
    ->Arg(640)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_Render_raster, float)
    ->Name("BM_Render/raster/float")
    ->Arg(640)
    ->Unit(benchmark::kMillisecond);

void BM_Render_brute_force(benchmark::State& state) {
  const auto width = static_cast<std::size_t>(state.range(0));
  const auto K = intrinsics<double>(width);
  auto mesh = makehuman_body();
  const auto pose = scrubplan::default_back_camera(0.7);
  mesh.transform(Eigen::Isometry3d(pose.inverse()));
  std::vector<double> depth(K.width * K.height);
  std::size_t valid = 0;
  for (auto _ : state) {
    valid = 0;
    for (std::size_t v = 0; v < K.height; ++v) {
      for (std::size_t u = 0; u < K.width; ++u) {
        const Eigen::Vector3d d((double(u) - K.cx) / K.fx, (double(v) - K.cy) / K.fy, 1);
        double best = std::numeric_limits<double>::infinity();
        for (const auto& tri : mesh.triangles) {
          const Eigen::Vector3d& a = mesh.vertices[tri[0]];
          const Eigen::Vector3d e1 = mesh.vertices[tri[1]] - a, e2 = mesh.vertices[tri[2]] - a;
          if (e1.cross(e2).dot(a) >= 0) continue;  // back face
          const Eigen::Vector3d pv = d.cross(e2);
          const double det = e1.dot(pv);
          const Eigen::Vector3d tv = -a;
          const double b = tv.dot(pv) / det;
          if (b < 0 || b > 1) continue;
          const Eigen::Vector3d qv = tv.cross(e1);
          const double c = d.dot(qv) / det;
          if (c < 0 || b + c > 1) continue;
          const double t = e2.dot(qv) / det;
          if (t >= 0.05 && t < best) best = t;
        }
        depth[v * K.width + u] = best;
        valid += best < std::numeric_limits<double>::infinity() ? 1U : 0U;
      }
    }
    benchmark::DoNotOptimize(depth.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(K.width * K.height));
  state.counters["valid"] = static_cast<double>(valid);
}
BENCHMARK(BM_Render_brute_force)
    ->Name("BM_Render/brute_force")
    ->Arg(80)
    ->Unit(benchmark::kMillisecond);

void BM_Noise_d435(benchmark::State& state) {
  const auto K = intrinsics<double>(static_cast<std::size_t>(state.range(0)));
  scrubplan::VirtualCamera<double> camera(makehuman_body(), K);
  const auto frame = camera.render(scrubplan::default_back_camera(0.7));
  const auto model = scrubplan::DepthNoiseModel<double>::d435_like();
  std::uint64_t seed = 1;
  for (auto _ : state) {
    auto noisy = scrubplan::apply_depth_noise(frame, model, seed++);
    benchmark::DoNotOptimize(noisy.camera_p.points.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(K.width * K.height));
}
BENCHMARK(BM_Noise_d435)->Name("BM_Noise/d435")->Arg(640)->Unit(benchmark::kMillisecond);

}  // namespace
