// Tests of scrubplan/arm/arm.hpp: the planner's arm — RM-65 closed form and a generic chain (the
// RM-65-B's own MDH table or its URDF as a SerialChain, solved by DLS) — against forward
// kinematics and against the closed form.
#include "scrubplan/arm/arm.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "scrubplan/io/urdf.hpp"

namespace {

Eigen::VectorXd random_q(const scrubplan::ArmLimits<double>& L, std::mt19937& rng, double shrink) {
  Eigen::VectorXd q(L.dof());
  for (Eigen::Index j = 0; j < q.size(); ++j) {
    const double mid = (L.lower[j] + L.upper[j]) / 2, half = (L.upper[j] - L.lower[j]) / 2;
    std::uniform_real_distribution<double> u(mid - shrink * half, mid + shrink * half);
    q[j] = u(rng);
  }
  return q;
}

double pose_gap(const scrubplan::Pose3d& a, const scrubplan::Pose3d& b) {
  const Eigen::AngleAxisd d(a.linear().transpose() * b.linear());
  return (a.translation() - b.translation()).norm() + std::abs(d.angle());
}

}  // namespace

TEST_CASE("RM-65 arm: limits with accelerations 1.5 x speed, IK continuing the previous joints") {
  const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  const auto& L = arm.limits();
  REQUIRE(arm.dof() == 6);
  CHECK(arm.closed_form());
  CHECK((L.max_accel - 1.5 * L.max_speed).norm() == 0.0);
  CHECK(L.max_speed[0] == Approx(3.14159265358979 * 180.0 / 180.0));  // 180°/s
  std::mt19937 rng(3);
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::VectorXd q = random_q(L, rng, 0.8);
    const auto T = arm.forward(q);
    // Continuing from a nearby previous solution returns (close to) that solution.
    Eigen::VectorXd near = q;
    near.array() += 0.01;
    const auto back = arm.inverse(T, &near);
    REQUIRE(back);
    CHECK(pose_gap(arm.forward(*back), T) <= 1e-9);
    CHECK((*back - q).cwiseAbs().maxCoeff() <= 1e-6);
    // Every start candidate reaches the pose, within the limits, and they are distinct.
    const auto all = arm.inverse_all(T);
    REQUIRE(!all.empty());
    CHECK(all.size() <= 8);
    for (std::size_t i = 0; i < all.size(); ++i) {
      CHECK(pose_gap(arm.forward(all[i]), T) <= 1e-9);
      CHECK((all[i].array() >= L.lower.array()).all());
      CHECK((all[i].array() <= L.upper.array()).all());
      for (std::size_t k = 0; k < i; ++k) CHECK((all[i] - all[k]).cwiseAbs().maxCoeff() > 1e-6);
    }
  }
  // Far out of reach: no solution, no candidate.
  scrubplan::Pose3d far = scrubplan::Pose3d::Identity();
  far.translation() = Eigen::Vector3d(2.0, 0.0, 0.0);
  CHECK_FALSE(arm.inverse(far, nullptr));
  CHECK(arm.inverse_all(far).empty());
}

TEST_CASE("RM-65 arm with narrower limits: no IK solution outside them") {
  const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  auto L = arm.limits();
  L.lower[0] = -0.5;  // joint 1 within ±0.5 rad (a controller's tighter range)
  L.upper[0] = 0.5;
  L.max_speed[4] = 1.0;
  const auto narrow = arm.with_limits(L);
  CHECK(narrow.limits().upper[0] == 0.5);
  CHECK(narrow.limits().max_speed[4] == 1.0);
  std::mt19937 rng(5);
  int outside = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Eigen::VectorXd q = random_q(arm.limits(), rng, 0.8);
    const auto T = arm.forward(q);
    for (const auto& s : narrow.inverse_all(T)) {  // every candidate within the narrow range
      CHECK(std::abs(s[0]) <= 0.5 + 1e-12);
      CHECK(pose_gap(narrow.forward(s), T) <= 1e-9);
    }
    if (std::abs(q[0]) > 0.5) {
      ++outside;
      const auto wide = arm.inverse_all(T);
      std::size_t inside = 0;
      for (const auto& s : wide) inside += std::abs(s[0]) <= 0.5 ? 1 : 0;
      CHECK(narrow.inverse_all(T).size() == inside);
    }
  }
  CHECK(outside > 50);
  auto bad = L;
  bad.lower[2] = bad.upper[2];
  CHECK_THROWS_AS(arm.with_limits(bad), scrubplan::Error);
}

TEST_CASE("chain arm: DLS from the previous joints and from no reference") {
  const auto model = scrubplan::rm65::rm65_b();
  const auto arm = scrubplan::Arm<double>::from_chain("RM-65-B (MDH chain)", model.chain());
  const auto closed = scrubplan::Arm<double>::from_rm65(model);
  CHECK_FALSE(arm.closed_form());
  CHECK(arm.dof() == 6);
  std::mt19937 rng(5);
  int first_ok = 0;
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::VectorXd q = random_q(arm.limits(), rng, 0.7);
    const auto T = arm.forward(q);
    CHECK(pose_gap(T, closed.forward(q)) <= 1e-12);  // the same arm
    Eigen::VectorXd seed = q;
    seed.array() += 0.05;
    const auto back = arm.inverse(T, &seed);
    REQUIRE(back);
    CHECK(pose_gap(arm.forward(*back), T) <= 1e-8);
    if (const auto cold = arm.inverse(T, nullptr)) {
      ++first_ok;
      CHECK(pose_gap(arm.forward(*cold), T) <= 1e-8);
    }
  }
  CHECK(first_ok >= 90);
  // A chain without speed limits cannot be timed: misuse.
  std::vector<scrubplan::MdhRow<double>> rows{{0, 0, 0.1, 0}};
  std::vector<scrubplan::JointLimits<double>> lim{{-1.0, 1.0, 0.0}};
  CHECK_THROWS_AS(scrubplan::Arm<double>::from_chain(
                      "no speed", scrubplan::SerialChain<double>::from_mdh(rows, lim)),
                  scrubplan::Error);
  std::vector<scrubplan::JointLimits<double>> unlimited{{-1.0, 1.0}};  // speed: none (∞)
  CHECK_THROWS_AS(scrubplan::Arm<double>::from_chain(
                      "unlimited", scrubplan::SerialChain<double>::from_mdh(rows, unlimited)),
                  scrubplan::Error);
  CHECK_THROWS_AS(arm.forward(Eigen::VectorXd::Zero(5)), scrubplan::Error);
}

// ---- a chain from the RM-65-B URDF against the closed form (issue 4: the default scene) ------

namespace {

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in.good());
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The RM-65-B URDF as a chain arm; `exact`: with its literal 1.5708 replaced by π/2, so that it
// is the MDH model to round-off (docs/KINEMATICS.md, "The URDF's 1.5708").
scrubplan::Arm<double> urdf_arm(bool exact) {
  const std::string path = std::string(SCRUBPLAN_DATA_DIR) + "/rm65/RM65-B.urdf";
  std::string text = read_text(path);
  if (exact) {
    const std::string from = "1.5708", to = "1.5707963267948966";
    int replaced = 0;
    for (std::size_t at = text.find(from); at != std::string::npos;
         at = text.find(from, at + to.size())) {
      text.replace(at, from.size(), to);
      ++replaced;
    }
    REQUIRE(replaced == 6);
  }
  auto urdf = scrubplan::io::parse_urdf(text, path);
  REQUIRE(urdf.ok());
  return scrubplan::Arm<double>::from_chain("RM65-B.urdf", std::move(urdf).value().chain);
}

bool within(const scrubplan::ArmLimits<double>& L, const Eigen::VectorXd& q) {
  return (q.array() >= L.lower.array()).all() && (q.array() <= L.upper.array()).all();
}

// Two configurations of the default scene (scrubplan-plan --robot rm65-b): the closed form's
// start (the first approach's standoff pose, its most central branch) and its joints at line 1,
// sample 44, where the URDF chain used to lose the path.
Eigen::VectorXd scene_start() {
  Eigen::VectorXd q(6);
  q << 0.135272, -0.527830, -1.748552, 1.123940, 0.918592, 0.887291;
  return q;
}
Eigen::VectorXd scene_line1_sample44() {
  Eigen::VectorXd q(6);
  q << -0.618645, -0.599392, -1.965742, -0.150564, 0.988573, 1.651190;
  return q;
}

}  // namespace

TEST_CASE("URDF chain arm: the start candidates hold every closed-form branch within the limits") {
  const auto arm = urdf_arm(false);
  const auto closed = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  const auto& L = arm.limits();
  // Each closed-form solution of the chain's pose (the URDF is the MDH model to 17 µrad, so the
  // same branch is within ~1e-4 rad away from the wrist singularity) is among the chain's
  // candidates; each candidate reaches the pose within the limits; the first is the most central.
  const auto check_pose = [&](const Eigen::VectorXd& q, long& found, long& total) {
    const auto T = arm.forward(q);
    const auto all = arm.inverse_all(T);
    REQUIRE(!all.empty());
    const auto margin = [&](const Eigen::VectorXd& v) {
      return (v - L.lower).cwiseMin(L.upper - v).minCoeff();
    };
    for (std::size_t i = 0; i < all.size(); ++i) {
      CHECK(pose_gap(arm.forward(all[i]), T) <= 1e-8);
      CHECK(within(L, all[i]));
      CHECK(margin(all.front()) >= margin(all[i]) - 1e-6);
      for (std::size_t k = 0; k < i; ++k) CHECK((all[i] - all[k]).cwiseAbs().maxCoeff() > 1e-6);
    }
    for (const auto& want : closed.inverse_all(T)) {
      if (!within(L, want)) continue;  // the URDF's limits are the datasheet's rounded down
      ++total;
      for (const auto& got : all) {
        if ((got - want).cwiseAbs().maxCoeff() <= 1e-3) {
          ++found;
          break;
        }
      }
    }
  };
  long found = 0, total = 0;
  check_pose(scene_start(), found, total);
  CHECK(total == 8);
  CHECK(found == total);  // before: 6 of 8, the closed form's start among the missing
  found = total = 0;
  std::mt19937 rng(17);
  for (int trial = 0; trial < 40; ++trial) {
    const Eigen::VectorXd q = random_q(L, rng, 0.85);
    check_pose(q, found, total);
  }
  INFO(found << " of " << total << " closed-form branches found");
  CHECK(double(found) >= 0.97 * double(total));  // measured 300 poses: 99.4 %; before: 70 %
}

TEST_CASE("URDF chain arm follows a default-scene joint curve as the closed form does") {
  const auto closed = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  // The chain of the URDF file (17 µrad from the MDH model: the same joints within 1e-4 rad)
  // and the exact one (within 1e-6 rad, the DLS tolerance).
  for (const bool exact : {false, true}) {
    const auto arm = urdf_arm(exact);
    const double agree = exact ? 1e-6 : 1e-4;
    INFO((exact ? "URDF with pi/2" : "URDF as written"));
    const auto& L = arm.limits();
    // A smooth joint curve from the scene's start to line 1 sample 44 with a wrist bulge,
    // 400 flange poses by the chain's FK: what the planner's key pass meets.
    const Eigen::VectorXd q0 = scene_start(), q1 = scene_line1_sample44();
    Eigen::VectorXd bulge(6);
    bulge << 0.1, 0.05, -0.05, 0.4, 0.2, 0.3;
    std::vector<scrubplan::Pose3d> path;
    const int n = 400;
    for (int k = 0; k <= n; ++k) {
      const double s = double(k) / n;
      const Eigen::VectorXd q = q0 + s * (q1 - q0) + std::sin(EIGEN_PI * s) * bulge;
      REQUIRE(within(L, q));
      path.push_back(arm.forward(q));
    }
    // The planner's start choice: every candidate followed along the path; the one without a
    // failure and with the smallest largest step (time_parameterize's key pass).
    const auto follow = [&](const scrubplan::Arm<double>& a, const Eigen::VectorXd& start,
                            double& max_step) {
      std::vector<Eigen::VectorXd> qs{start};
      max_step = 0;
      for (int k = 1; k <= n; ++k) {
        const auto q = a.inverse(path[std::size_t(k)], &qs.back());
        if (!q) return std::vector<Eigen::VectorXd>{};
        max_step = std::max(max_step, (*q - qs.back()).cwiseAbs().maxCoeff());
        qs.push_back(*q);
      }
      return qs;
    };
    const auto best_of = [&](const scrubplan::Arm<double>& a) {
      std::vector<Eigen::VectorXd> best;
      double best_step = std::numeric_limits<double>::infinity();
      for (const auto& start : a.inverse_all(path.front())) {
        double step = 0;
        auto qs = follow(a, start, step);
        if (!qs.empty() && step < best_step) {
          best_step = step;
          best = std::move(qs);
        }
      }
      return best;
    };
    const auto chain_qs = best_of(arm);
    const auto closed_qs = best_of(closed);
    REQUIRE(closed_qs.size() == path.size());
    REQUIRE(chain_qs.size() == path.size());  // before: every candidate left the limits
    double worst = 0, worst_step = 0;
    for (std::size_t k = 0; k < path.size(); ++k) {
      CHECK(within(L, chain_qs[k]));
      CHECK(pose_gap(arm.forward(chain_qs[k]), path[k]) <= 1e-8);
      worst = std::max(worst, (chain_qs[k] - closed_qs[k]).cwiseAbs().maxCoeff());
      if (k > 0) {
        worst_step = std::max(worst_step, (chain_qs[k] - chain_qs[k - 1]).cwiseAbs().maxCoeff());
      }
    }
    INFO("max |q_chain - q_closed| " << worst << " rad, largest step " << worst_step << " rad");
    CHECK(worst <= agree);
    CHECK(worst_step <= 0.02);  // one branch all along: no flip
    // Without a reference both take the most central solution: the scene's start.
    const auto cold = arm.inverse(path.front(), nullptr);
    REQUIRE(cold);
    CHECK((*cold - q0).cwiseAbs().maxCoeff() <= 1e-4);
  }
}

TEST_CASE(
    "chain arm: where the branch leaves the limits, the continuation switches like the "
    "closed form, out of reach is nullopt") {
  const auto model = scrubplan::rm65::rm65_b();
  const auto arm = scrubplan::Arm<double>::from_chain("RM-65-B (MDH chain)", model.chain());
  const auto closed = scrubplan::Arm<double>::from_rm65(model);
  const auto& L = arm.limits();
  // One joint driven past its limit: the closed form moves to the branch inside the limits with
  // the smallest largest joint change; the chain's DLS, blocked by the limit, must do the same.
  // J2 past −130°: one best branch (same joints); J6 past +360°: the other wrist and the
  // other shoulder tie at a π step (the same step).
  struct Case {
    int joint;
    double from, to;
    bool same_joints;
  };
  for (const Case& cs : {Case{1, -2.0, -2.5, true}, Case{5, 5.9, 6.6, false}}) {
    INFO("J" << cs.joint + 1 << " from " << cs.from << " to " << cs.to);
    Eigen::VectorXd base(6);
    base << 0.3, 0.4, 0.6, 0.5, 0.6, 0.4;
    base[cs.joint] = cs.from;
    std::vector<scrubplan::Pose3d> path;
    for (int k = 0; k <= 100; ++k) {
      Eigen::VectorXd q = base;
      q[cs.joint] += (cs.to - cs.from) * k / 100.0;
      path.push_back(arm.forward(q));
    }
    Eigen::VectorXd q_chain = base, q_closed = base;
    int jumps = 0;
    for (std::size_t k = 1; k < path.size(); ++k) {
      const auto c = arm.inverse(path[k], &q_chain);
      const auto r = closed.inverse(path[k], &q_closed);
      REQUIRE(r);
      REQUIRE(c);  // before: nullopt from the first sample past the limit
      CHECK(within(L, *c));
      CHECK(pose_gap(arm.forward(*c), path[k]) <= 1e-8);
      const double step = (*c - q_chain).cwiseAbs().maxCoeff();
      CHECK(step == Approx((*r - q_closed).cwiseAbs().maxCoeff()).margin(1e-6));
      if (cs.same_joints) CHECK((*c - *r).cwiseAbs().maxCoeff() <= 1e-6);
      if (step > 0.3) ++jumps;
      q_chain = *c;
      q_closed = *r;
    }
    CHECK(jumps == 1);
  }
  // Out of reach: no solution from a reference, none without, no candidate, no NaN.
  scrubplan::Pose3d far = scrubplan::Pose3d::Identity();
  far.translation() = Eigen::Vector3d(2.0, 0.0, 0.0);
  const Eigen::VectorXd ref = Eigen::VectorXd::Constant(6, 0.2);
  CHECK_FALSE(arm.inverse(far, &ref));
  CHECK_FALSE(arm.inverse(far, nullptr));
  CHECK(arm.inverse_all(far).empty());
  // The arm straight up (q = 0: the reach bound, a2 + d4 + d6 = 0.61 m above joint 1, is met
  // with equality) is still solved; 1 mm higher is out of reach.
  const Eigen::VectorXd stretched = Eigen::VectorXd::Zero(6);
  const auto T_str = arm.forward(stretched);
  const Eigen::VectorXd near = stretched + Eigen::VectorXd::Constant(6, 0.01);
  const auto q_str = arm.inverse(T_str, &near);
  REQUIRE(q_str);
  CHECK(pose_gap(arm.forward(*q_str), T_str) <= 1e-8);
  scrubplan::Pose3d beyond = T_str;
  beyond.translation().z() += 0.001;
  CHECK_FALSE(arm.inverse(beyond, &stretched));
  CHECK(arm.inverse_all(beyond).empty());
}

TEST_CASE("solve_joints: a line's joints sample to sample, as Arm::inverse gives them") {
  // Truth: a smooth joint curve inside the limits, its flange poses by forward kinematics; two
  // samples without a pose and one out of reach in the middle of the line. Both the closed form
  // and the DLS chain.
  const auto model = scrubplan::rm65::rm65_b();
  for (const auto& arm :
       {scrubplan::Arm<double>::from_rm65(model),
        scrubplan::Arm<double>::from_chain("RM-65-B (MDH chain)", model.chain())}) {
    INFO(arm.name());
    const Eigen::Index n = 120;
    Eigen::VectorXd q0(6), dq(6);
    q0 << 0.3, -0.4, 1.1, 0.2, 0.9, -0.5;
    dq << 0.004, 0.003, -0.002, 0.005, -0.003, 0.006;
    std::vector<scrubplan::PathFrames<double>> lines(2);
    std::vector<Eigen::VectorXd> truth;
    for (Eigen::Index k = 0; k < n; ++k) {
      const Eigen::VectorXd q = q0 + double(k) * dq + 0.02 * std::sin(0.1 * double(k)) * dq;
      truth.push_back(q);
      scrubplan::PathSample<double> s;
      s.has_pose = k != 40 && k != 41;
      s.base_T_flange = arm.forward(q);
      if (k == 70) s.base_T_flange.translation() = Eigen::Vector3d(2.0, 0.0, 0.0);  // out of reach
      lines[std::size_t(k % 2)].samples.push_back(s);  // two interleaved lines of 60
    }
    const auto joints = scrubplan::solve_joints(lines, arm);
    REQUIRE(joints.size() == 2);
    for (std::size_t i = 0; i < 2; ++i) {
      const auto& smp = lines[i].samples;
      const auto& lj = joints[i];
      REQUIRE(lj.q.rows() == 6);
      REQUIRE(lj.q.cols() == Eigen::Index(smp.size()));
      // The same joints as Arm::inverse() sample to sample, to the last bit.
      std::optional<Eigen::VectorXd> prev;
      std::size_t solved = 0;
      for (std::size_t k = 0; k < smp.size(); ++k) {
        const auto c = Eigen::Index(k);
        const std::size_t index = 2 * k + i;
        const bool expect = index != 40 && index != 41 && index != 70;
        CHECK(bool(lj.solved[k]) == expect);
        if (!smp[k].has_pose) {
          CHECK(lj.q.col(c).hasNaN());
          continue;
        }
        auto next = arm.inverse(smp[k].base_T_flange, prev ? &*prev : nullptr);
        CHECK(bool(next) == bool(lj.solved[k]));
        if (!next) {
          CHECK(lj.q.col(c).hasNaN());
          continue;
        }
        ++solved;
        CHECK((lj.q.col(c) - *next).cwiseAbs().maxCoeff() == 0.0);
        // And the pose, and the true joints (the curve's own branch, followed).
        CHECK(pose_gap(arm.forward(lj.q.col(c)), smp[k].base_T_flange) <= 1e-8);
        CHECK((lj.q.col(c) - truth[index]).cwiseAbs().maxCoeff() <= 1e-6);
        prev = std::move(next);
      }
      CHECK(lj.solved_count == solved);
    }
  }
  // inverse_into checks the output size.
  const auto arm = scrubplan::Arm<double>::from_rm65(model);
  Eigen::VectorXd five(5);
  CHECK_THROWS_AS(arm.inverse_into(scrubplan::Pose3d::Identity(), nullptr, five), scrubplan::Error);
}

TEST_CASE("Arm::lifted: the flange moved back along its own z by the first lift the IK reaches") {
  const auto arm = scrubplan::Arm<double>::from_rm65(scrubplan::rm65::rm65_b());
  const Eigen::VectorXd q = (Eigen::VectorXd(6) << 0.1, 0.4, 1.1, 0.05, 0.9, -0.2).finished();
  const auto T = arm.forward(q);
  const auto via = arm.lifted(q, {0.05});
  REQUIRE(via.has_value());
  const auto V = arm.forward(*via);
  // Same orientation, the position 50 mm back along the flange's z (FK round trip).
  CHECK((V.linear() - T.linear()).cwiseAbs().maxCoeff() < 1e-9);
  CHECK((V.translation() - (T.translation() - 0.05 * T.linear().col(2))).norm() < 1e-9);
  CHECK((*via - q).cwiseAbs().maxCoeff() < 0.5);  // the branch continued, not flipped
  // A lift far beyond the reach is skipped for the next; none reachable gives nullopt.
  const auto second = arm.lifted(q, {5.0, 0.05});
  REQUIRE(second.has_value());
  CHECK((*second - *via).cwiseAbs().maxCoeff() < 1e-12);
  CHECK_FALSE(arm.lifted(q, {5.0}).has_value());
}
