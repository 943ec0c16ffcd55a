// bench/bench_kinematics.cpp — RM-65 kinematics (scrubplan/arm/rm65.hpp, arm/kinematics.hpp)
// against KDL (Debian liborocos-kdl-dev, optional: SCRUBPLAN_BENCH_HAVE_KDL) on the same poses and
// seeds.
//
// The poses: 10,000 flange poses of the RM-65-B from joint vectors drawn uniformly inside the
// datasheet limits (seed 4401), so every pose is reachable within the limits. Warm seeds are
// the true joints + N(0, 0.05 rad) per joint (as along a path); random seeds are uniform in
// the limits. One iteration = one pose (items/s = poses/s).
//
//  * BM_FK/{rm65,chain,kdl}            flange pose: the closed form, the generic SerialChain (MDH
//                                      table), KDL ChainFkSolverPos_recursive;
//  * BM_Jacobian/{chain,kdl}           6×6 geometric Jacobian (KDL ChainJntToJacSolver);
//  * BM_IK/rm65_all                    all 8 closed-form branches (inverse());
//  * BM_IK/rm65_select                 inverse() + select_branch() against the warm seed: the
//                                      per-sample cost along a path;
//  * BM_IK/rm65_nearest                inverse_nearest() against the warm seed: the same choice
//                                      as rm65_select, previous's branch solved first;
//  * BM_IK/dls_warm                    inverse_dls() on the MDH chain from the warm seed;
//  * BM_IK/kdl_nr_jl_{warm,random}     KDL ChainIkSolverPos_NR_JL (maxiter 100, eps 1e-6) with
//                                      the datasheet limits, from the warm / random seed.
//  * BM_Atan2/{glibc,scrubplan}        std::atan2 and detail::atan2 (the IK's and the RPY's) on
//                                      2¹⁴ random directions (items = calls), and _chained: each
//                                      call waits for the previous one's result (latency).
// Counters: success = the fraction of poses solved to ≤ 1e-5 m and ≤ 1e-5 rad (rotation
// angle by the atan2 form, not KDL's diff(), which rounds small errors to 0) with the
// solution inside the limits; for rm65_select also the worst FK(IK(T)) error over the run.
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "scrubplan/arm/kinematics.hpp"
#include "scrubplan/arm/rm65.hpp"
#include "scrubplan/frames/detail/atan2.hpp"

#if defined(SCRUBPLAN_BENCH_HAVE_KDL)
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wold-style-cast"
#pragma GCC diagnostic ignored "-Wnon-virtual-dtor"
#endif
#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_nr_jl.hpp>
#include <kdl/chainiksolvervel_pinv.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#endif

namespace {

namespace rm65 = scrubplan::rm65;
using scrubplan::Pose3d;

constexpr int kPoses = 10000;
constexpr double kTolerance = 1e-5;  // m and rad: the success test of PEERS.md

struct Data {
  rm65::Model<double> model = rm65::rm65_b();
  std::vector<rm65::Jointsd> q_true, warm, random_seed;
  std::vector<Pose3d> poses;
};

const Data& data() {
  static const Data d = [] {
    Data out;
    std::mt19937_64 rng(4401);
    std::normal_distribution<double> noise(0.0, 0.05);
    const auto& m = out.model;
    for (int k = 0; k < kPoses; ++k) {
      rm65::Jointsd q, w, r;
      for (int i = 0; i < 6; ++i) {
        std::uniform_real_distribution<double> u(m.lower()[i], m.upper()[i]);
        q[i] = u(rng);
        w[i] = std::min(std::max(q[i] + noise(rng), m.lower()[i]), m.upper()[i]);
        r[i] = u(rng);
      }
      out.q_true.push_back(q);
      out.warm.push_back(w);
      out.random_seed.push_back(r);
      out.poses.push_back(rm65::forward(m, q));
    }
    return out;
  }();
  return d;
}

bool solved(const rm65::Model<double>& m, const rm65::Jointsd& q, const Pose3d& target) {
  const auto e = scrubplan::pose_error<double>(rm65::forward(m, q), target);
  return e.first <= kTolerance && e.second <= kTolerance && m.within_limits(q);
}

void BM_FK_rm65(benchmark::State& state) {
  const Data& d = data();
  std::size_t i = 0;
  for (auto _ : state) {
    Pose3d T = rm65::forward(d.model, d.q_true[i]);
    benchmark::DoNotOptimize(T);
    i = (i + 1) % kPoses;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()));
}
BENCHMARK(BM_FK_rm65)->Name("BM_FK/rm65");

void BM_FK_chain(benchmark::State& state) {
  const Data& d = data();
  std::size_t i = 0;
  for (auto _ : state) {
    Pose3d T = d.model.chain().forward(d.q_true[i]);
    benchmark::DoNotOptimize(T);
    i = (i + 1) % kPoses;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()));
}
BENCHMARK(BM_FK_chain)->Name("BM_FK/chain");

void BM_Jacobian_chain(benchmark::State& state) {
  const Data& d = data();
  std::size_t i = 0;
  Eigen::Matrix<double, 6, 6> J;
  for (auto _ : state) {
    d.model.chain().jacobian_into(d.q_true[i], J);
    benchmark::DoNotOptimize(J);
    i = (i + 1) % kPoses;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()));
}
BENCHMARK(BM_Jacobian_chain)->Name("BM_Jacobian/chain");

void BM_IK_rm65_all(benchmark::State& state) {
  const Data& d = data();
  std::size_t i = 0;
  for (auto _ : state) {
    auto r = rm65::inverse(d.model, d.poses[i]);
    benchmark::DoNotOptimize(r);
    i = (i + 1) % kPoses;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()));
}
BENCHMARK(BM_IK_rm65_all)->Name("BM_IK/rm65_all");

void BM_IK_rm65_select(benchmark::State& state) {
  const Data& d = data();
  std::size_t i = 0;
  for (auto _ : state) {
    const auto r = rm65::inverse(d.model, d.poses[i], d.warm[i]);
    auto c = rm65::select_branch(d.model, r, d.warm[i]);
    benchmark::DoNotOptimize(c);
    i = (i + 1) % kPoses;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()));
  // Accuracy and success over all poses (outside the timed loop).
  double worst_p = 0, worst_r = 0;
  int ok = 0, branches_ok = 0;
  for (int k = 0; k < kPoses; ++k) {
    const auto r = rm65::inverse(d.model, d.poses[std::size_t(k)], d.warm[std::size_t(k)]);
    const auto c = rm65::select_branch(d.model, r, d.warm[std::size_t(k)]);
    if (c.ok()) ok += solved(d.model, c.q, d.poses[std::size_t(k)]) ? 1 : 0;
    for (const auto& s : r.solutions) {
      const auto e =
          scrubplan::pose_error<double>(rm65::forward(d.model, s.q), d.poses[std::size_t(k)]);
      worst_p = std::max(worst_p, e.first);
      worst_r = std::max(worst_r, e.second);
      branches_ok += (e.first <= 1e-10 && e.second <= 1e-10) ? 1 : 0;
    }
  }
  state.counters["success"] = double(ok) / kPoses;
  state.counters["branches_1e-10"] = double(branches_ok) / (8.0 * kPoses);
  state.counters["worst_m"] = worst_p;
  state.counters["worst_rad"] = worst_r;
}
BENCHMARK(BM_IK_rm65_select)->Name("BM_IK/rm65_select");

void BM_IK_rm65_nearest(benchmark::State& state) {
  const Data& d = data();
  std::size_t i = 0;
  for (auto _ : state) {
    auto c = rm65::inverse_nearest(d.model, d.poses[i], d.warm[i]);
    benchmark::DoNotOptimize(c);
    i = (i + 1) % kPoses;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()));
  int ok = 0, same = 0;
  for (int k = 0; k < kPoses; ++k) {
    const auto& w = d.warm[std::size_t(k)];
    const auto& T = d.poses[std::size_t(k)];
    const auto c = rm65::inverse_nearest(d.model, T, w);
    const auto full = rm65::select_branch(d.model, rm65::inverse(d.model, T, w), w);
    if (c.ok()) ok += solved(d.model, c.q, T) ? 1 : 0;
    same += (c.index == full.index && c.q == full.q) ? 1 : 0;
  }
  state.counters["success"] = double(ok) / kPoses;
  state.counters["same_as_select"] = double(same) / kPoses;
}
BENCHMARK(BM_IK_rm65_nearest)->Name("BM_IK/rm65_nearest");

void BM_IK_dls_warm(benchmark::State& state) {
  const Data& d = data();
  std::size_t i = 0;
  int ok = 0, n = 0;
  for (auto _ : state) {
    const auto r = scrubplan::inverse_dls(d.model.chain(), d.poses[i], d.warm[i]);
    state.PauseTiming();
    ok += r.ok() && solved(d.model, r.q, d.poses[i]) ? 1 : 0;
    ++n;
    state.ResumeTiming();
    i = (i + 1) % kPoses;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()));
  state.counters["success"] = double(ok) / std::max(n, 1);
}
BENCHMARK(BM_IK_dls_warm)->Name("BM_IK/dls_warm");

const std::vector<std::pair<double, double>>& directions() {
  static const auto yx = [] {
    std::mt19937_64 rng(2026);
    std::normal_distribution<double> n;
    std::vector<std::pair<double, double>> v(1 << 14);
    for (auto& p : v) p = {n(rng), n(rng)};
    return v;
  }();
  return yx;
}

template <double (*F)(double, double)>
void BM_atan2(benchmark::State& state) {
  const auto& yx = directions();
  std::vector<double> out(yx.size());
  for (auto _ : state) {
    for (std::size_t i = 0; i < yx.size(); ++i) out[i] = F(yx[i].first, yx[i].second);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations() * yx.size()));
}

template <double (*F)(double, double)>
void BM_atan2_chained(benchmark::State& state) {
  const auto& yx = directions();
  double acc = 0.1;
  for (auto _ : state) {
    for (const auto& [y, x] : yx) acc = F(y + acc * 1e-3, x);
    benchmark::DoNotOptimize(acc);
  }
  state.SetItemsProcessed(std::int64_t(state.iterations() * yx.size()));
}

double glibc_atan2(double y, double x) {
  return std::atan2(y, x);
}
double our_atan2(double y, double x) {
  return scrubplan::detail::atan2(y, x);
}

BENCHMARK(BM_atan2<glibc_atan2>)->Name("BM_Atan2/glibc");
BENCHMARK(BM_atan2<our_atan2>)->Name("BM_Atan2/scrubplan");
BENCHMARK(BM_atan2_chained<glibc_atan2>)->Name("BM_Atan2/glibc_chained");
BENCHMARK(BM_atan2_chained<our_atan2>)->Name("BM_Atan2/scrubplan_chained");

#if defined(SCRUBPLAN_BENCH_HAVE_KDL)

struct Kdl {
  KDL::Chain chain;
  KDL::JntArray q_min{6}, q_max{6};
};

KDL::Frame to_kdl(const Pose3d& T) {
  const Eigen::Matrix3d& R = T.linear();
  return KDL::Frame(KDL::Rotation(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0),
                                  R(2, 1), R(2, 2)),
                    KDL::Vector(T.translation().x(), T.translation().y(), T.translation().z()));
}

// The same MDH arm as a KDL chain: a fixed segment for joint 1's origin, then one RotZ segment
// per joint whose tip is the next joint's origin (the last one's tip is the flange).
const Kdl& kdl() {
  static const Kdl k = [] {
    Kdl out;
    const auto& c = data().model.chain();
    out.chain.addSegment(KDL::Segment("origin1", KDL::Joint(KDL::Joint::None),
                                      to_kdl(c.joints()[0].parent_T_joint)));
    for (int i = 0; i < 6; ++i) {
      const Pose3d tip =
          i + 1 < 6 ? c.joints()[std::size_t(i + 1)].parent_T_joint : c.last_T_flange();
      out.chain.addSegment(
          KDL::Segment("link" + std::to_string(i + 1), KDL::Joint(KDL::Joint::RotZ), to_kdl(tip)));
      out.q_min(unsigned(i)) = data().model.lower()[i];
      out.q_max(unsigned(i)) = data().model.upper()[i];
    }
    return out;
  }();
  return k;
}

KDL::JntArray to_jnt(const rm65::Jointsd& q) {
  KDL::JntArray a(6);
  for (unsigned i = 0; i < 6; ++i) a(i) = q[int(i)];
  return a;
}

rm65::Jointsd from_jnt(const KDL::JntArray& a) {
  rm65::Jointsd q;
  for (unsigned i = 0; i < 6; ++i) q[int(i)] = a(i);
  return q;
}

void BM_FK_kdl(benchmark::State& state) {
  const Data& d = data();
  KDL::ChainFkSolverPos_recursive fk(kdl().chain);
  std::vector<KDL::JntArray> q;
  for (const auto& x : d.q_true) q.push_back(to_jnt(x));
  // Check once that KDL's chain is our arm.
  KDL::Frame F;
  fk.JntToCart(q[0], F);
  const Pose3d T = rm65::forward(d.model, d.q_true[0]);
  state.counters["vs_rm65_m"] =
      (Eigen::Vector3d(F.p.x(), F.p.y(), F.p.z()) - T.translation()).norm();
  std::size_t i = 0;
  for (auto _ : state) {
    fk.JntToCart(q[i], F);
    benchmark::DoNotOptimize(F);
    i = (i + 1) % kPoses;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()));
}
BENCHMARK(BM_FK_kdl)->Name("BM_FK/kdl");

void BM_Jacobian_kdl(benchmark::State& state) {
  const Data& d = data();
  KDL::ChainJntToJacSolver jac(kdl().chain);
  std::vector<KDL::JntArray> q;
  for (const auto& x : d.q_true) q.push_back(to_jnt(x));
  KDL::Jacobian J(6);
  std::size_t i = 0;
  for (auto _ : state) {
    jac.JntToJac(q[i], J);
    benchmark::DoNotOptimize(J);
    i = (i + 1) % kPoses;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()));
}
BENCHMARK(BM_Jacobian_kdl)->Name("BM_Jacobian/kdl");

void kdl_nr_jl(benchmark::State& state, const std::vector<rm65::Jointsd>& seeds) {
  const Data& d = data();
  const Kdl& k = kdl();
  KDL::ChainFkSolverPos_recursive fk(k.chain);
  KDL::ChainIkSolverVel_pinv vel(k.chain);
  KDL::ChainIkSolverPos_NR_JL ik(k.chain, k.q_min, k.q_max, fk, vel, 100, 1e-6);
  std::vector<KDL::Frame> targets;
  std::vector<KDL::JntArray> init;
  for (int j = 0; j < kPoses; ++j) {
    targets.push_back(to_kdl(d.poses[std::size_t(j)]));
    init.push_back(to_jnt(seeds[std::size_t(j)]));
  }
  KDL::JntArray out(6);
  std::size_t i = 0;
  int ok = 0, n = 0;
  for (auto _ : state) {
    const int rc = ik.CartToJnt(init[i], targets[i], out);
    state.PauseTiming();
    ok += rc >= 0 && solved(d.model, from_jnt(out), d.poses[i]) ? 1 : 0;
    ++n;
    state.ResumeTiming();
    i = (i + 1) % kPoses;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()));
  state.counters["success"] = double(ok) / std::max(n, 1);
}

void BM_IK_kdl_warm(benchmark::State& state) {
  kdl_nr_jl(state, data().warm);
}
BENCHMARK(BM_IK_kdl_warm)->Name("BM_IK/kdl_nr_jl_warm");

void BM_IK_kdl_random(benchmark::State& state) {
  kdl_nr_jl(state, data().random_seed);
}
BENCHMARK(BM_IK_kdl_random)->Name("BM_IK/kdl_nr_jl_random");

#endif

}  // namespace
