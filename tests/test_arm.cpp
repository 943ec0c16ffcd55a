// Tests of scrubplan/arm.hpp: the planner's arm — RM-65 closed form and a generic chain (the
// RM-65-B's own MDH table as a SerialChain, solved by DLS) — against forward kinematics.
#include "scrubplan/arm.hpp"

#include <catch2/catch.hpp>
#include <random>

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
