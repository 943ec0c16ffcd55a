// Tests of scrubplan/arm/kinematics.hpp: FK against hand-multiplied transforms (URDF form and
// modified DH), the geometric Jacobian against central differences of FK, link poses, misuse,
// the atan2 rotation angle, and the damped-least-squares inverse (convergence from a warm seed
// on a generic 7R chain and on the RM-65 URDF chain, non-convergence on unreachable poses,
// limits never left).
#include "scrubplan/arm/kinematics.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <vector>

#include "scrubplan/io/urdf.hpp"
#include "scrubplan/math.hpp"
#include "support/random_curves.hpp"
#include "support/tolerance.hpp"

namespace test = scrubplan::test;
using scrubplan::JointLimits;
using scrubplan::MdhRow;
using scrubplan::Pose3;
using scrubplan::RevoluteJoint;
using scrubplan::SerialChain;

namespace {

using scrubplan::kPi;

Eigen::Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  return Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
}

// A chain with arbitrary axes and origins (no special structure), joint limits ±2.5 rad.
SerialChain<double> random_chain(std::mt19937_64& rng, int n) {
  std::uniform_real_distribution<double> len(-0.2, 0.2), ang(-kPi, kPi);
  std::vector<RevoluteJoint<double>> js(static_cast<std::size_t>(n));
  for (auto& j : js) {
    j.parent_T_joint = scrubplan::pose_from_xyz_rpy<double>(len(rng), len(rng), len(rng), ang(rng),
                                                            ang(rng) / 2, ang(rng));
    j.axis = random_unit(rng);
    j.limits = {-2.5, 2.5, 3.0};
  }
  const Pose3<double> flange = scrubplan::pose_from_xyz_rpy<double>(0.01, 0.02, 0.1, 0.3, 0, 0);
  return SerialChain<double>(js, flange);
}

Eigen::VectorXd random_q(std::mt19937_64& rng, const SerialChain<double>& c, double scale = 1.0) {
  Eigen::VectorXd q(c.dof());
  for (int i = 0; i < c.dof(); ++i) {
    const auto& l = c.joints()[std::size_t(i)].limits;
    std::uniform_real_distribution<double> u(scale * l.lower, scale * l.upper);
    q[i] = u(rng);
  }
  return q;
}

// FK by multiplying Eigen transforms: origin · AngleAxis(q, axis), then the flange.
template <typename T>
Pose3<T> hand_fk(const SerialChain<T>& c, const Eigen::Matrix<T, Eigen::Dynamic, 1>& q) {
  Pose3<T> X = Pose3<T>::Identity();
  for (int i = 0; i < c.dof(); ++i) {
    const auto& j = c.joints()[std::size_t(i)];
    X = X * j.parent_T_joint * Eigen::AngleAxis<T>(q[i], j.axis);
  }
  return X * c.last_T_flange();
}

// The rotation vector ω with exp([ω]) = R (angle ≤ π).
Eigen::Vector3d log_so3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

}  // namespace

TEST_CASE("FK of a chain with arbitrary axes equals the product of its transforms",
          "[kinematics]") {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const SerialChain<double> c = random_chain(rng, 1 + trial % 8);
    const Eigen::VectorXd q = random_q(rng, c);
    const Pose3<double> T = c.forward(q);
    // A few products of unit-size transforms: ~16ε per element.
    CHECK_THAT(T.matrix(), test::IsNear(hand_fk(c, q).matrix(), 1e-14));
    const auto links = c.forward_links(q);
    REQUIRE(links.size() == std::size_t(c.dof()) + 1);
    CHECK_THAT(links.back().matrix(), test::IsNear(T.matrix(), 0.0));
    // Link k equals the chain truncated after joint k.
    const int k = trial % c.dof();
    Pose3<double> X = Pose3<double>::Identity();
    for (int i = 0; i <= k; ++i) {
      const auto& j = c.joints()[std::size_t(i)];
      X = X * j.parent_T_joint * Eigen::AngleAxisd(q[i], j.axis);
    }
    CHECK_THAT(links[std::size_t(k)].matrix(), test::IsNear(X.matrix(), 1e-14));
  }
}

TEST_CASE("A modified-DH row is RotX(alpha) TransX(a) RotZ(q + offset) TransZ(d)", "[kinematics]") {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> len(-0.3, 0.3), ang(-kPi, kPi);
  for (int trial = 0; trial < 100; ++trial) {
    std::vector<MdhRow<double>> rows(6);
    for (auto& r : rows) r = {ang(rng), len(rng), len(rng), ang(rng)};
    const auto c = SerialChain<double>::from_mdh(rows, std::vector<JointLimits<double>>(6));
    Eigen::VectorXd q(6);
    for (int i = 0; i < 6; ++i) q[i] = ang(rng);
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    for (int i = 0; i < 6; ++i) {
      const auto& r = rows[std::size_t(i)];
      X = X * Eigen::AngleAxisd(r.alpha, Eigen::Vector3d::UnitX()) *
          Eigen::Translation3d(r.a, 0, 0) *
          Eigen::AngleAxisd(q[i] + r.offset, Eigen::Vector3d::UnitZ()) *
          Eigen::Translation3d(0, 0, r.d);
    }
    CHECK_THAT(c.forward(q).matrix(), test::IsNear(X.matrix(), 1e-14));
  }
}

TEMPLATE_TEST_CASE("The geometric Jacobian matches central differences of FK", "[kinematics]",
                   float, double) {
  using T = TestType;
  std::mt19937_64 rng(3);
  // Central differences: truncation ~h²·|f'''|/6 with |f'''| ≲ 1 m (lengths ≤ 0.35 m per link),
  // rounding ~ε/h. Double: h = 1e-5 → ≲ 1e-10 + 1e-11, checked at 1e-8. Float: h = 3e-3 →
  // ~1.5e-6 + 4e-5 (ε = 1.2e-7), checked at 3e-4.
  const T h = std::is_same<T, float>::value ? T(3e-3) : T(1e-5);
  const double tol = std::is_same<T, float>::value ? 3e-4 : 1e-8;
  for (int trial = 0; trial < 100; ++trial) {
    const SerialChain<double> cd = random_chain(rng, 2 + trial % 6);
    const SerialChain<T> c = cd.template cast<T>();
    const Eigen::Matrix<T, Eigen::Dynamic, 1> q = random_q(rng, cd).template cast<T>();
    const auto J = c.jacobian(q);
    REQUIRE(J.rows() == 6);
    REQUIRE(J.cols() == c.dof());
    for (int i = 0; i < c.dof(); ++i) {
      Eigen::Matrix<T, Eigen::Dynamic, 1> qp = q, qm = q;
      qp[i] += h;
      qm[i] -= h;
      const Pose3<T> Tp = c.forward(qp), Tm = c.forward(qm);
      Eigen::Matrix<double, 6, 1> num;
      num.template head<3>() =
          ((Tp.translation() - Tm.translation()) / (T(2) * h)).template cast<double>();
      // ω from R(q+h)·R(q−h)ᵀ = exp([ω]·2h) (base frame).
      num.template tail<3>() =
          log_so3((Tp.linear() * Tm.linear().transpose()).template cast<double>()) /
          (2.0 * double(h));
      INFO("trial " << trial << " joint " << i);
      CHECK_THAT(J.col(i).template cast<double>().eval(), test::IsNear(num, tol));
    }
  }
}

TEST_CASE("jacobian_into writes a fixed-size matrix and returns the flange pose", "[kinematics]") {
  std::mt19937_64 rng(5);
  const SerialChain<double> c = random_chain(rng, 6);
  const Eigen::VectorXd q = random_q(rng, c);
  Eigen::Matrix<double, 6, 6> J;
  const Pose3<double> T = c.jacobian_into(q, J);
  CHECK_THAT(T.matrix(), test::IsNear(c.forward(q).matrix(), 0.0));
  CHECK_THAT(J, test::IsNear(Eigen::Matrix<double, 6, 6>(c.jacobian(q)), 0.0));
  Eigen::Matrix<double, 6, 5> wrong;
  CHECK_THROWS_AS(c.jacobian_into(q, wrong), scrubplan::Error);
}

TEST_CASE("Chain misuse throws scrubplan::Error naming the joint", "[kinematics]") {
  std::vector<RevoluteJoint<double>> js(2);
  js[1].name = "elbow";
  js[1].axis = Eigen::Vector3d(0, 0, 2);
  CHECK_THROWS_WITH(SerialChain<double>(js), Catch::Contains("'elbow'") && Catch::Contains("unit"));
  js[1].axis = Eigen::Vector3d::UnitY();
  js[1].limits = {1.0, -1.0, 1.0};
  CHECK_THROWS_WITH(SerialChain<double>(js), Catch::Contains("above upper"));
  js[1].limits = {-1.0, 1.0, 0.0};
  CHECK_THROWS_WITH(SerialChain<double>(js), Catch::Contains("max_speed"));
  js[1].limits = {-1.0, 1.0, 1.0};
  const SerialChain<double> c(js);
  CHECK_THROWS_WITH(c.forward(Eigen::VectorXd::Zero(3)), Catch::Contains("3 joint values for 2"));
  CHECK_THROWS_AS(c.forward(Eigen::Vector2d(0, std::nan(""))), scrubplan::Error);
  CHECK(c.within_limits(Eigen::Vector2d(5, 1)));
  CHECK_FALSE(c.within_limits(Eigen::Vector2d(0, 1.0000001)));
  CHECK(c.within_limits(Eigen::Vector2d(0, 1.0000001), 1e-6));
  CHECK_THROWS_AS(SerialChain<double>::from_mdh(std::vector<MdhRow<double>>(2),
                                                std::vector<JointLimits<double>>(3)),
                  scrubplan::Error);
}

TEST_CASE("rotation_angle_between is accurate for tiny and large angles", "[kinematics]") {
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 3).normalized();
  for (double a : {1e-12, 1e-9, 1e-6, 0.3, 2.0, 3.1}) {
    const Eigen::Matrix3d R0 = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Matrix3d R1 = R0 * Eigen::AngleAxisd(a, axis).toRotationMatrix();
    // Relative accuracy a few ε for small angles (acos(trace) would give 0 below ~1e-8).
    CHECK(scrubplan::rotation_angle_between<double>(R0, R1) ==
          Approx(a).epsilon(1e-6).margin(1e-15));
  }
}

TEST_CASE("DLS converges from warm seeds on a generic 7R chain, within the limits",
          "[kinematics][dls]") {
  std::mt19937_64 rng(21);
  int converged = 0;
  const int n = 200;
  std::normal_distribution<double> noise(0.0, 0.05);
  for (int trial = 0; trial < n; ++trial) {
    const SerialChain<double> c = random_chain(rng, 7);
    const Eigen::VectorXd q_true = random_q(rng, c, 0.9);
    const Pose3<double> target = c.forward(q_true);
    Eigen::VectorXd seed = q_true;
    for (int i = 0; i < seed.size(); ++i) seed[i] += noise(rng);
    const auto r = scrubplan::inverse_dls(c, target, seed);
    REQUIRE(r.q.size() == 7);
    CHECK(c.within_limits(r.q));
    CHECK(r.q.allFinite());
    if (r.ok()) {
      ++converged;
      const auto e = scrubplan::pose_error(c.forward(r.q), target);
      CHECK(e.first <= 1e-10);
      CHECK(e.second <= 1e-10);
    }
  }
  // A warm start 0.05 rad off on a redundant arm: every run converges.
  CHECK(converged == n);
}

TEST_CASE("DLS on the RM-65 URDF chain: converges, and reports unreachable poses",
          "[kinematics][dls]") {
  const auto u = scrubplan::io::read_urdf(std::string(SCRUBPLAN_DATA_DIR) + "/rm65/RM65-B.urdf");
  REQUIRE(u.ok());
  const SerialChain<double>& c = u.value().chain;
  REQUIRE(c.dof() == 6);
  std::mt19937_64 rng(test::env_or("SCRUBPLAN_STRESS_SEED", 1));
  std::normal_distribution<double> noise(0.0, 0.05);
  int converged = 0;
  const int n = 500;
  for (int trial = 0; trial < n; ++trial) {
    const Eigen::VectorXd q_true = random_q(rng, c, 0.95);
    const Pose3<double> target = c.forward(q_true);
    Eigen::VectorXd seed = q_true;
    for (int i = 0; i < 6; ++i) seed[i] += noise(rng);
    const auto r = scrubplan::inverse_dls(c, target, seed);
    CHECK(c.within_limits(r.q));
    converged += r.ok() ? 1 : 0;
    if (r.ok()) {
      CHECK(r.position_error <= 1e-10);
      CHECK(r.rotation_error <= 1e-10);
      CHECK(scrubplan::pose_error(c.forward(r.q), target).first <= 1e-10);
    }
  }
  INFO(converged << " of " << n << " converged");
  // Seeds 0.05 rad from the truth: at most a handful near singular poses may stall.
  CHECK(converged >= n - 2);

  // 1.5 m away: beyond the 0.61 m reach. A status, the iterate finite and within the limits.
  Pose3<double> far = c.forward(Eigen::VectorXd::Zero(6));
  far.translation() = Eigen::Vector3d(1.0, 0.5, 1.0);
  const auto r = scrubplan::inverse_dls(c, far, Eigen::VectorXd::Zero(6));
  CHECK(r.status == scrubplan::DlsStatus::not_converged);
  CHECK(std::string(scrubplan::to_string(r.status)) == "not converged");
  CHECK(r.q.allFinite());
  CHECK(c.within_limits(r.q));
  CHECK(r.position_error > 0.5);
  CHECK_THROWS_AS(scrubplan::inverse_dls(c, far, Eigen::VectorXd::Zero(5)), scrubplan::Error);
}
