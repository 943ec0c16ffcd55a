// bench/bench_normals.cpp — normal estimation on a 640 × 480 organized cloud and on a scan-line
// grid, with PCL's estimators timed beside ours on the same cloud when PCL is installed.
//
//  * BM_Normals/dense_dual/r4          dual triangulation at every pixel, neighbours 4 px away
//  * BM_Normals/dense_dual_smooth/r4s2 the same on a box-smoothed cloud (5 × 5 mean)
//  * BM_Normals/*_ws/...               the same with a DenseNormalWorkspace and output kept
//                                      across frames; *_ws_out_float: double cloud, float
//                                      normals out; *_ws_float on the cloud in float; r8s4:
//                                      the accurate variant of docs/ACCURACY.md
//  * BM_Normals/*_sse2/r4s2           the smoothed workspace variants with the SSE2 kernels
//                                      forced (the default runs AVX2 where the CPU has it)
//  * BM_Normals/dense_pca/r4           PCA over 9 × 9 windows by integral images
//  * BM_Normals/grid_dual, grid_pca    the scan-line grid of the same cloud (30 lines, 2 mm step)
//  * BM_Normals/pcl_*                  PCL NormalEstimation (k = 16, kd-tree, 1 thread) and
//                                      IntegralImageNormalEstimation COVARIANCE and
//                                      AVERAGE_3D_GRADIENT (smoothing 10, depth change 0.02),
//                                      fresh per call and *_stream: one estimator and output
//                                      kept across frames (setInputCloud per frame)
// The cloud is data/pcl_kinect/five_people.pcd (the PEERS.md input, 239,075 valid points), read
// with scrubplan::io::read_pcd. Items are points (pixels or samples) processed.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <string>
#include <vector>

#include "real_data.hpp"
#include "scrubplan/io/pcd.hpp"
#include "scrubplan/surface/dense_normals.hpp"
#include "scrubplan/surface/normals.hpp"
#include "scrubplan/surface/region.hpp"
#include "scrubplan/surface/scan_lines.hpp"

#ifdef SCRUBPLAN_BENCH_HAVE_PCL
#include <pcl/features/integral_image_normal.h>
#include <pcl/features/normal_3d.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#endif

namespace {

using scrubplan_bench::five_people;

const std::vector<Eigen::Matrix3Xd>& grid() {
  static const std::vector<Eigen::Matrix3Xd> g = [] {
    const auto& c = five_people();
    // The nearest person's back (right of the image, 1.8 m): a fixed rectangle.
    const auto region = scrubplan::region_from_rect(c, {470, 150, 600, 330});
    scrubplan::ScanLineOptions<double> o;
    o.lines = 30;
    o.step = 0.002;
    return scrubplan::sample_grid(scrubplan::extract_scan_lines(c, region, o));
  }();
  return g;
}

std::size_t grid_size() {
  std::size_t n = 0;
  for (const auto& l : grid()) n += static_cast<std::size_t>(l.cols());
  return n;
}

void BM_dense_dual(benchmark::State& state, int radius, int smoothing) {
  const auto& c = five_people();
  scrubplan::DenseNormalOptions<double> o;
  o.radius = radius;
  o.smoothing = smoothing;
  for (auto _ : state) {
    auto n = scrubplan::dense_dual_triangulation_normals(c, o);
    benchmark::DoNotOptimize(n.normals.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * c.size()));
}

// The same with one workspace and output kept across frames (a camera stream): no allocation.
// Out = float: from the double cloud into float normals (DenseNormals<float>: 12 B a pixel out,
// as PCL's pcl::Normal holds float normals; PCL writes 32 B a pixel). Sse2: the smoothed path's
// SSE2 kernels forced (what a CPU without AVX2 runs; the default picks AVX2 where the CPU has it,
// with identical results).
template <typename Out, bool Sse2 = false>
void BM_dense_dual_ws_out(benchmark::State& state, int radius, int smoothing) {
  const auto& c = five_people();
  scrubplan::DenseNormalOptions<double> o;
  o.radius = radius;
  o.smoothing = smoothing;
  scrubplan::DenseNormalWorkspace<double> ws;
  scrubplan::DenseNormals<Out> n;
  if constexpr (Sse2) scrubplan::detail::prepare_dense_output(n, c.width, c.height);
  for (auto _ : state) {
    if constexpr (Sse2) {
      scrubplan::detail::dense_dual_smoothed(c, o, ws.rows, n, scrubplan::detail::DenseSimd::sse2);
    } else {
      scrubplan::dense_dual_triangulation_normals(c, o, ws, n);
    }
    benchmark::DoNotOptimize(n.normals.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * c.size()));
}
void BM_dense_dual_ws(benchmark::State& state, int radius, int smoothing) {
  BM_dense_dual_ws_out<double>(state, radius, smoothing);
}
void BM_dense_dual_ws_out_float(benchmark::State& state, int radius, int smoothing) {
  BM_dense_dual_ws_out<float>(state, radius, smoothing);
}
void BM_dense_dual_ws_sse2(benchmark::State& state, int radius, int smoothing) {
  BM_dense_dual_ws_out<double, true>(state, radius, smoothing);
}
void BM_dense_dual_ws_out_float_sse2(benchmark::State& state, int radius, int smoothing) {
  BM_dense_dual_ws_out<float, true>(state, radius, smoothing);
}

// The same on the cloud in single precision (PointCloud<float>, the points PCL is given): half
// the memory traffic of the double cloud (12 B in, 12 B out per pixel).
void BM_dense_dual_ws_float(benchmark::State& state, int radius, int smoothing) {
  static const scrubplan::PointCloud<float> c = five_people().cast<float>();
  scrubplan::DenseNormalOptions<float> o;
  o.radius = radius;
  o.smoothing = smoothing;
  scrubplan::DenseNormalWorkspace<float> ws;
  scrubplan::DenseNormals<float> n;
  for (auto _ : state) {
    scrubplan::dense_dual_triangulation_normals(c, o, ws, n);
    benchmark::DoNotOptimize(n.normals.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * c.size()));
}

void BM_dense_pca(benchmark::State& state, int radius) {
  const auto& c = five_people();
  scrubplan::DenseNormalOptions<double> o;
  o.radius = radius;
  for (auto _ : state) {
    auto n = scrubplan::dense_pca_normals(c, o);
    benchmark::DoNotOptimize(n.normals.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * c.size()));
}

void BM_grid_dual(benchmark::State& state) {
  const auto& g = grid();
  for (auto _ : state) {
    auto n = scrubplan::dual_triangulation_normals(g);
    benchmark::DoNotOptimize(n.normals.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * grid_size()));
}

void BM_grid_pca(benchmark::State& state) {
  const auto& g = grid();
  for (auto _ : state) {
    auto n = scrubplan::pca_grid_normals(g);
    benchmark::DoNotOptimize(n.normals.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * grid_size()));
}

BENCHMARK_CAPTURE(BM_dense_dual, r4, 4, 0)
    ->Name("BM_Normals/dense_dual/r4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_dual, r4s2, 4, 2)
    ->Name("BM_Normals/dense_dual_smooth/r4s2")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_dual_ws, r4, 4, 0)
    ->Name("BM_Normals/dense_dual_ws/r4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_dual_ws, r4s2, 4, 2)
    ->Name("BM_Normals/dense_dual_smooth_ws/r4s2")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_dual_ws, r8s4, 8, 4)
    ->Name("BM_Normals/dense_dual_smooth_ws/r8s4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_dual_ws_out_float, r4, 4, 0)
    ->Name("BM_Normals/dense_dual_ws_out_float/r4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_dual_ws_out_float, r4s2, 4, 2)
    ->Name("BM_Normals/dense_dual_smooth_ws_out_float/r4s2")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_dual_ws_out_float, r8s4, 8, 4)
    ->Name("BM_Normals/dense_dual_smooth_ws_out_float/r8s4")
    ->Unit(benchmark::kMillisecond);
#if defined(__SSE2__)
BENCHMARK_CAPTURE(BM_dense_dual_ws_sse2, r4s2, 4, 2)
    ->Name("BM_Normals/dense_dual_smooth_ws_sse2/r4s2")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_dual_ws_out_float_sse2, r4s2, 4, 2)
    ->Name("BM_Normals/dense_dual_smooth_ws_out_float_sse2/r4s2")
    ->Unit(benchmark::kMillisecond);
#endif
BENCHMARK_CAPTURE(BM_dense_dual_ws_float, r4, 4, 0)
    ->Name("BM_Normals/dense_dual_ws_float/r4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_dual_ws_float, r4s2, 4, 2)
    ->Name("BM_Normals/dense_dual_smooth_ws_float/r4s2")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_dual_ws_float, r8s4, 8, 4)
    ->Name("BM_Normals/dense_dual_smooth_ws_float/r8s4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_dense_pca, r4, 4)
    ->Name("BM_Normals/dense_pca/r4")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_grid_dual)->Name("BM_Normals/grid_dual")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_grid_pca)->Name("BM_Normals/grid_pca")->Unit(benchmark::kMicrosecond);

#ifdef SCRUBPLAN_BENCH_HAVE_PCL
pcl::PointCloud<pcl::PointXYZ>::Ptr pcl_cloud() {
  static pcl::PointCloud<pcl::PointXYZ>::Ptr c = [] {
    const auto& s = five_people();
    pcl::PointCloud<pcl::PointXYZ>::Ptr p(new pcl::PointCloud<pcl::PointXYZ>);
    p->width = static_cast<std::uint32_t>(s.width);
    p->height = static_cast<std::uint32_t>(s.height);
    p->is_dense = false;
    p->points.resize(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
      const Eigen::Vector3f q = s.points[i].cast<float>();
      p->points[i].x = q.x();
      p->points[i].y = q.y();
      p->points[i].z = q.z();
    }
    return p;
  }();
  return c;
}

void BM_pcl_normal_estimation(benchmark::State& state) {
  auto cloud = pcl_cloud();
  // NormalEstimation needs finite points: the valid ones, as an unorganized cloud (built once,
  // outside the timing). A new frame needs a new kd-tree, so the tree is built in the loop; the
  // estimator and its output are kept across frames (no fresh 9.8 MB output per call).
  pcl::PointCloud<pcl::PointXYZ>::Ptr valid(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : cloud->points) {
    if (std::isfinite(p.x)) valid->points.push_back(p);
  }
  valid->width = static_cast<std::uint32_t>(valid->points.size());
  valid->height = 1;
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setKSearch(16);
  pcl::PointCloud<pcl::Normal> out;
  for (auto _ : state) {
    ne.setInputCloud(valid);
    ne.setSearchMethod(
        pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
    ne.compute(out);
    benchmark::DoNotOptimize(out.points.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * cloud->size()));
}

using PclIntegral = pcl::IntegralImageNormalEstimation<pcl::PointXYZ, pcl::Normal>;

void configure(PclIntegral& ne, int method) {
  ne.setNormalEstimationMethod(static_cast<PclIntegral::NormalEstimationMethod>(method));
  ne.setMaxDepthChangeFactor(0.02f);
  ne.setNormalSmoothingSize(10.0f);
}

// A fresh estimator and output per call (as our fresh overload): PCL then allocates and zeroes
// ~35 MB a call (difference images, integral images, distance map, output), mostly page faults.
void BM_pcl_integral(benchmark::State& state, int method) {
  auto cloud = pcl_cloud();
  for (auto _ : state) {
    PclIntegral ne;
    configure(ne, method);
    ne.setInputCloud(cloud);
    pcl::PointCloud<pcl::Normal> out;
    ne.compute(out);
    benchmark::DoNotOptimize(out.points.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * cloud->size()));
}

// One estimator and output kept across frames (a camera stream, as our workspace overload):
// setInputCloud per frame, which recomputes the difference and integral images of the frame.
void BM_pcl_integral_stream(benchmark::State& state, int method) {
  auto cloud = pcl_cloud();
  PclIntegral ne;
  configure(ne, method);
  pcl::PointCloud<pcl::Normal> out;
  for (auto _ : state) {
    ne.setInputCloud(cloud);
    ne.compute(out);
    benchmark::DoNotOptimize(out.points.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * cloud->size()));
}

BENCHMARK(BM_pcl_normal_estimation)
    ->Name("BM_Normals/pcl_normal_estimation_k16")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_pcl_integral, covariance, int(PclIntegral::COVARIANCE_MATRIX))
    ->Name("BM_Normals/pcl_integral_covariance")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_pcl_integral, average_3d_gradient, int(PclIntegral::AVERAGE_3D_GRADIENT))
    ->Name("BM_Normals/pcl_integral_average_3d_gradient")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_pcl_integral_stream, covariance, int(PclIntegral::COVARIANCE_MATRIX))
    ->Name("BM_Normals/pcl_integral_covariance_stream")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_pcl_integral_stream, average_3d_gradient,
                  int(PclIntegral::AVERAGE_3D_GRADIENT))
    ->Name("BM_Normals/pcl_integral_average_3d_gradient_stream")
    ->Unit(benchmark::kMillisecond);
#endif

}  // namespace
