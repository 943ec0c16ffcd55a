// bench/bench_hand_eye.cpp — hand-eye calibration (scrubplan/frames/hand_eye.hpp), with OpenCV's
// calibrateHandEye in the same binary when it is installed (SCRUBPLAN_BENCH_HAVE_OPENCV).
//
// Data: the protocol of OpenCV's own hand-eye test (tests/support/hand_eye_data.hpp; noise σ
// 2 mrad / 5 mm on camera_T_target, 1 mrad / 1 mm on the robot), eye-to-hand, n = 10 and 30
// pairs. OpenCV gets the same pairs in its documented eye-to-hand form (gripper2base ←
// flange_T_base = base_T_flange⁻¹; its cam2gripper is then base_T_camera), converted to cv::Mat
// outside the timed loop.
//
//   BM_HandEye/<solver>/<n>   one calibration per iteration, cycling over 64 noisy scenes.
//                             solver: park, tsai, daniilidis, refine (scrubplan), opencv_park,
//                             opencv_tsai,
//                             opencv_daniilidis.
// Counters (the error table of docs/ACCURACY.md; computed once, outside the timing, over 500
// seeds): rot_err_mrad_mean / _median / _p95 and trans_err_mm_mean / _median / _p95 of X
// against the truth.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstddef>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "scrubplan/frames/hand_eye.hpp"
#include "support/hand_eye_data.hpp"

#ifdef SCRUBPLAN_BENCH_HAVE_OPENCV
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#endif

namespace {

using scrubplan::HandEyeMethod;
using scrubplan::HandEyeSetup;
using scrubplan::Pose3d;
namespace test = scrubplan::test;

constexpr int kTimedScenes = 64;
constexpr int kAccuracyScenes = 500;
constexpr std::uint64_t kSeed = 4100;
constexpr HandEyeSetup kSetup = HandEyeSetup::eye_to_hand;

std::vector<test::HandEyeScene> scenes(int n, int count) {
  std::vector<test::HandEyeScene> out;
  for (int s = 0; s < count; ++s) {
    std::mt19937_64 rng(kSeed + static_cast<std::uint64_t>(s));
    out.push_back(test::opencv_protocol_scene(rng, n, kSetup, true));
  }
  return out;
}

const std::vector<test::HandEyeScene>& cached_scenes(int n, int count) {
  static std::map<std::pair<int, int>, std::vector<test::HandEyeScene>> cache;
  auto it = cache.find({n, count});
  if (it == cache.end()) it = cache.emplace(std::make_pair(n, count), scenes(n, count)).first;
  return it->second;
}

// Error statistics of a solver over the accuracy scenes, as counters.
template <typename Solve>
void error_counters(benchmark::State& state, int n, Solve solve) {
  std::vector<double> r, t;
  for (const auto& s : cached_scenes(n, kAccuracyScenes)) {
    const auto e = test::pose_error(solve(s), s.X);
    r.push_back(e.rotation * 1e3);
    t.push_back(e.translation * 1e3);
  }
  const auto stats = [](std::vector<double> v, const char* name, benchmark::State& st) {
    std::sort(v.begin(), v.end());
    double mean = 0;
    for (double x : v) mean += x / static_cast<double>(v.size());
    st.counters[std::string(name) + "_mean"] = mean;
    st.counters[std::string(name) + "_median"] = v[v.size() / 2];
    st.counters[std::string(name) + "_p95"] = v[v.size() * 95 / 100];
  };
  stats(r, "rot_err_mrad", state);
  stats(t, "trans_err_mm", state);
}

Pose3d solve_scrubplan(const test::HandEyeScene& s, HandEyeMethod m) {
  const auto r = scrubplan::calibrate_hand_eye<double>(s.pairs, kSetup, m);
  if (!r.ok()) throw scrubplan::Error("bench: unexpected status " + r.message);
  return r.camera_link_T_camera;
}

void BM_HandEye_scrubplan(benchmark::State& state, HandEyeMethod m) {
  const int n = static_cast<int>(state.range(0));
  const auto& data = cached_scenes(n, kTimedScenes);
  std::size_t i = 0;
  for (auto _ : state) {
    auto r = scrubplan::calibrate_hand_eye<double>(data[i].pairs, kSetup, m);
    benchmark::DoNotOptimize(r);
    i = (i + 1) % data.size();
  }
  error_counters(state, n, [m](const test::HandEyeScene& s) { return solve_scrubplan(s, m); });
}
BENCHMARK_CAPTURE(BM_HandEye_scrubplan, park, HandEyeMethod::park_martin)
    ->Name("BM_HandEye/park")
    ->Arg(10)
    ->Arg(30)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_HandEye_scrubplan, tsai, HandEyeMethod::tsai_lenz)
    ->Name("BM_HandEye/tsai")
    ->Arg(10)
    ->Arg(30)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_HandEye_scrubplan, daniilidis, HandEyeMethod::daniilidis)
    ->Name("BM_HandEye/daniilidis")
    ->Arg(10)
    ->Arg(30)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_HandEye_scrubplan, refine, HandEyeMethod::refined)
    ->Name("BM_HandEye/refine")
    ->Arg(10)
    ->Arg(30)
    ->Unit(benchmark::kMicrosecond);

#ifdef SCRUBPLAN_BENCH_HAVE_OPENCV
struct CvInput {
  std::vector<cv::Mat> R_gripper2base, t_gripper2base, R_target2cam, t_target2cam;
};

cv::Mat rotation_to_cv(const Eigen::Matrix3d& R) {
  cv::Mat m(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.at<double>(r, c) = R(r, c);
  return m;
}

cv::Mat translation_to_cv(const Eigen::Vector3d& t) {
  cv::Mat m(3, 1, CV_64F);
  for (int r = 0; r < 3; ++r) m.at<double>(r, 0) = t[r];
  return m;
}

CvInput cv_input(const test::HandEyeScene& s) {
  CvInput in;
  for (const auto& p : s.pairs) {
    const Pose3d flange_T_base = p.base_T_flange.inverse();  // eye-to-hand: roles swapped
    in.R_gripper2base.push_back(rotation_to_cv(flange_T_base.linear()));
    in.t_gripper2base.push_back(translation_to_cv(Eigen::Vector3d(flange_T_base.translation())));
    in.R_target2cam.push_back(rotation_to_cv(p.camera_T_target.linear()));
    in.t_target2cam.push_back(translation_to_cv(Eigen::Vector3d(p.camera_T_target.translation())));
  }
  return in;
}

Pose3d solve_opencv(const CvInput& in, cv::HandEyeCalibrationMethod m) {
  cv::Mat R, t;
  cv::calibrateHandEye(in.R_gripper2base, in.t_gripper2base, in.R_target2cam, in.t_target2cam, R, t,
                       m);
  Pose3d X = Pose3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = R.at<double>(r, c);
    X.translation()[r] = t.at<double>(r, 0);
  }
  return X;
}

void BM_HandEye_opencv(benchmark::State& state, cv::HandEyeCalibrationMethod m) {
  const int n = static_cast<int>(state.range(0));
  std::vector<CvInput> data;
  for (const auto& s : cached_scenes(n, kTimedScenes)) data.push_back(cv_input(s));
  std::size_t i = 0;
  for (auto _ : state) {
    cv::Mat R, t;
    cv::calibrateHandEye(data[i].R_gripper2base, data[i].t_gripper2base, data[i].R_target2cam,
                         data[i].t_target2cam, R, t, m);
    benchmark::DoNotOptimize(R.data);
    i = (i + 1) % data.size();
  }
  error_counters(state, n,
                 [m](const test::HandEyeScene& s) { return solve_opencv(cv_input(s), m); });
}
BENCHMARK_CAPTURE(BM_HandEye_opencv, park, cv::CALIB_HAND_EYE_PARK)
    ->Name("BM_HandEye/opencv_park")
    ->Arg(10)
    ->Arg(30)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_HandEye_opencv, tsai, cv::CALIB_HAND_EYE_TSAI)
    ->Name("BM_HandEye/opencv_tsai")
    ->Arg(10)
    ->Arg(30)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_HandEye_opencv, daniilidis, cv::CALIB_HAND_EYE_DANIILIDIS)
    ->Name("BM_HandEye/opencv_daniilidis")
    ->Arg(10)
    ->Arg(30)
    ->Unit(benchmark::kMicrosecond);
#endif

}  // namespace
