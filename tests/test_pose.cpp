// Tests of scrubplan/frames/pose.hpp: the ZYX roll-pitch-yaw convention against hand-built
// matrices, round trips over seeded random rotations including near and exactly at the gimbal lock,
// the documented lock branch (roll = 0), angle continuity, and the pose helpers.
#include "scrubplan/frames/pose.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "scrubplan/math.hpp"
#include "support/random_curves.hpp"
#include "support/tolerance.hpp"

namespace test = scrubplan::test;
using scrubplan::rotation_to_rpy;
using scrubplan::rpy_to_rotation;

namespace {

using scrubplan::kPi;

template <typename T>
Eigen::Matrix3<T> random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  return q.toRotationMatrix().cast<T>();
}

// Hand-built elementary rotations from the textbook formulas, entry by entry.
Eigen::Matrix3d hand_x(double a) {
  Eigen::Matrix3d m;
  m(0, 0) = 1, m(0, 1) = 0, m(0, 2) = 0;
  m(1, 0) = 0, m(1, 1) = std::cos(a), m(1, 2) = -std::sin(a);
  m(2, 0) = 0, m(2, 1) = std::sin(a), m(2, 2) = std::cos(a);
  return m;
}
Eigen::Matrix3d hand_y(double a) {
  Eigen::Matrix3d m;
  m(0, 0) = std::cos(a), m(0, 1) = 0, m(0, 2) = std::sin(a);
  m(1, 0) = 0, m(1, 1) = 1, m(1, 2) = 0;
  m(2, 0) = -std::sin(a), m(2, 1) = 0, m(2, 2) = std::cos(a);
  return m;
}
Eigen::Matrix3d hand_z(double a) {
  Eigen::Matrix3d m;
  m(0, 0) = std::cos(a), m(0, 1) = -std::sin(a), m(0, 2) = 0;
  m(1, 0) = std::sin(a), m(1, 1) = std::cos(a), m(1, 2) = 0;
  m(2, 0) = 0, m(2, 1) = 0, m(2, 2) = 1;
  return m;
}

template <typename T>
double reconstruction_error(const Eigen::Matrix3<T>& R) {
  return test::max_abs_diff(rpy_to_rotation<T>(rotation_to_rpy<T>(R)), R);
}

}  // namespace

TEST_CASE("Elementary rotations and Rz*Ry*Rx match hand-built matrices", "[pose]") {
  for (double a : {0.0, 0.3, -1.2, 2.9, kPi / 2}) {
    CHECK_THAT(scrubplan::rot_x(a), test::IsNear(hand_x(a), 0.0));
    CHECK_THAT(scrubplan::rot_y(a), test::IsNear(hand_y(a), 0.0));
    CHECK_THAT(scrubplan::rot_z(a), test::IsNear(hand_z(a), 0.0));
  }
  const double r = 0.4, p = -0.7, y = 2.1;
  const Eigen::Matrix3d expected = hand_z(y) * hand_y(p) * hand_x(r);
  const Eigen::Matrix3d R = rpy_to_rotation(r, p, y);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      INFO("element " << i << "," << j);
      CHECK(R(i, j) == Approx(expected(i, j)).margin(1e-15));
    }
  }
  // The order is not X·Y·Z: the two differ for these angles.
  CHECK(test::max_abs_diff(R, hand_x(r) * hand_y(p) * hand_z(y)) > 0.1);
  // Exact axis maps that discriminate the order: roll = pitch = π/2 sends e_y to e_x
  // (Rx: y → z, then Ry: z → x); Rx·Ry would send it to e_z.
  const Eigen::Matrix3d Q = rpy_to_rotation(kPi / 2, kPi / 2, 0.0);
  CHECK_THAT(Eigen::Vector3d(Q * Eigen::Vector3d::UnitY()),
             test::IsNear(Eigen::Vector3d::UnitX(), 1e-15));
  // yaw = π/2 alone: x → y; roll = π (RM-65 demo pose euler {3.14, 0, 0}): z → −z.
  CHECK_THAT(Eigen::Vector3d(rpy_to_rotation(0.0, 0.0, kPi / 2) * Eigen::Vector3d::UnitX()),
             test::IsNear(Eigen::Vector3d::UnitY(), 1e-15));
  CHECK_THAT(Eigen::Vector3d(rpy_to_rotation(kPi, 0.0, 0.0) * Eigen::Vector3d::UnitZ()),
             test::IsNear(Eigen::Vector3d(-Eigen::Vector3d::UnitZ()), 1e-15));
  // The vector overload is the same function.
  CHECK_THAT(rpy_to_rotation(Eigen::Vector3d(r, p, y)), test::IsNear(R, 0.0));
}

TEMPLATE_TEST_CASE("RPY round trip over random rotations", "[pose]", float, double) {
  using T = TestType;
  std::mt19937_64 rng(test::env_or("SCRUBPLAN_SEED", 1601));
  const int count = static_cast<int>(test::env_or("SCRUBPLAN_COUNT", 20000));
  const double tolerance = test::tol<T>(32);  // 7e-15 in double, 4e-6 in float
  double worst = 0;
  for (int k = 0; k < count; ++k) {
    const Eigen::Matrix3<T> R = random_rotation<T>(rng);
    const Eigen::Vector3<T> rpy = rotation_to_rpy<T>(R);
    INFO("case " << k << " R = " << R.row(0) << "; " << R.row(1) << "; " << R.row(2));
    REQUIRE(std::abs(rpy.x()) <= T(kPi));
    REQUIRE(std::abs(rpy.y()) <= T(kPi / 2));
    REQUIRE(std::abs(rpy.z()) <= T(kPi));
    const double e = reconstruction_error<T>(R);
    worst = std::max(worst, e);
    REQUIRE(e <= tolerance);
  }
  INFO("worst reconstruction error " << worst);
  CHECK(worst <= tolerance);
  // Angles → R → angles gives the same angles away from the lock (pitch well inside ±π/2).
  std::uniform_real_distribution<double> ang(-3.1, 3.1), half(-1.5, 1.5);
  for (int k = 0; k < 1000; ++k) {
    const Eigen::Vector3<T> rpy(static_cast<T>(ang(rng)), static_cast<T>(half(rng)),
                                static_cast<T>(ang(rng)));
    CHECK_THAT(rotation_to_rpy<T>(rpy_to_rotation<T>(rpy)), test::IsNear(rpy, test::tol<T>(512)));
  }
}

TEMPLATE_TEST_CASE("RPY near and at the gimbal lock reconstruct R", "[pose]", float, double) {
  using T = TestType;
  std::mt19937_64 rng(1602);
  std::uniform_real_distribution<double> ang(-kPi, kPi);
  const double tolerance = test::tol<T>(32);
  for (double sign : {1.0, -1.0}) {
    for (double delta : {1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12, 1e-14, 1e-16, 0.0}) {
      for (int k = 0; k < 200; ++k) {
        const T pitch = static_cast<T>(sign * (kPi / 2 - delta));
        const Eigen::Matrix3<T> R =
            rpy_to_rotation<T>(static_cast<T>(ang(rng)), pitch, static_cast<T>(ang(rng)));
        INFO("sign " << sign << " delta " << delta << " case " << k);
        const Eigen::Vector3<T> rpy = rotation_to_rpy<T>(R);
        CHECK(reconstruction_error<T>(R) <= tolerance);
        CHECK(std::abs(rpy.y()) <= T(kPi / 2));
        if (scrubplan::is_gimbal_lock<T>(R)) {
          CHECK(rpy.x() == T(0));
          CHECK(std::abs(rpy.y()) == static_cast<T>(kPi / 2));
        }
      }
    }
  }
}

TEST_CASE("Exact gimbal lock: roll = 0, pitch = ±pi/2, yaw carries the rest", "[pose]") {
  for (double sign : {1.0, -1.0}) {
    for (double combined : {-3.0, -1.0, 0.0, 0.5, 2.5, kPi}) {
      // pitch = +π/2: R = [[0, sin(r−y), cos(r−y)], [0, cos(r−y), −sin(r−y)], [−1, 0, 0]];
      // pitch = −π/2: R = [[0, −sin(r+y), −cos(r+y)], [0, cos(r+y), −sin(r+y)], [1, 0, 0]].
      // `combined` is r − y (or r + y); with roll = 0 the expected yaw is −combined (or +).
      const double s = std::sin(combined), c = std::cos(combined);
      Eigen::Matrix3d R;
      if (sign > 0) {
        R << 0, s, c, 0, c, -s, -1, 0, 0;
      } else {
        R << 0, -s, -c, 0, c, -s, 1, 0, 0;
      }
      REQUIRE(scrubplan::is_rotation(R));
      REQUIRE(scrubplan::is_gimbal_lock(R));
      const Eigen::Vector3d rpy = rotation_to_rpy(R);
      INFO("sign " << sign << " combined " << combined);
      CHECK(rpy.x() == 0.0);
      CHECK(rpy.y() == sign * kPi / 2);
      const double expected_yaw = std::remainder(sign > 0 ? -combined : combined, 2 * kPi);
      CHECK(std::abs(std::remainder(rpy.z() - expected_yaw, 2 * kPi)) <= 1e-15);
      CHECK(reconstruction_error<double>(R) <= 1e-15);
    }
  }
  // One ulp away from the lock is handled by the general branch and still reconstructs.
  const Eigen::Matrix3d near = rpy_to_rotation(0.3, kPi / 2 - 1e-13, -0.8);
  CHECK_FALSE(scrubplan::is_gimbal_lock(near));
  CHECK(reconstruction_error<double>(near) <= 1e-15);
}

TEST_CASE("rotation_to_rpy_near follows a reference", "[pose]") {
  std::mt19937_64 rng(1603);
  std::uniform_real_distribution<double> ang(-kPi, kPi), half(-1.4, 1.4), small(-0.05, 0.05);
  std::uniform_int_distribution<int> turns(-2, 2);
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector3d rpy(ang(rng), half(rng), ang(rng));
    const Eigen::Matrix3d R = rpy_to_rotation(rpy);
    // A reference near rpy + 2π·(k1, k2, k3): the answer is that shifted triple.
    const Eigen::Vector3d shift = 2 * kPi * Eigen::Vector3d(turns(rng), turns(rng), turns(rng));
    const Eigen::Vector3d ref = rpy + shift + Eigen::Vector3d(small(rng), small(rng), small(rng));
    const Eigen::Vector3d got = scrubplan::rotation_to_rpy_near(R, ref);
    INFO("case " << k);
    CHECK_THAT(got, test::IsNear(Eigen::Vector3d(rpy + shift), 1e-12));
    // The other solution family (roll + π, π − pitch, yaw + π) is chosen when it is nearer.
    const Eigen::Vector3d other(rpy.x() + kPi, kPi - rpy.y(), rpy.z() + kPi);
    CHECK_THAT(scrubplan::rotation_to_rpy_near(R, other), test::IsNear(other, 1e-12));
  }
  // At the lock: the split of roll − yaw nearest to the reference.
  const Eigen::Matrix3d L = rpy_to_rotation(0.3, kPi / 2, 0.5);  // roll − yaw = −0.2
  REQUIRE(scrubplan::is_gimbal_lock(L));
  const Eigen::Vector3d got = scrubplan::rotation_to_rpy_near(L, Eigen::Vector3d(0.4, 1.5, 0.5));
  CHECK_THAT(got, test::IsNear(Eigen::Vector3d(0.35, kPi / 2, 0.55), 1e-15));
  CHECK_THAT(rpy_to_rotation(got), test::IsNear(L, 1e-15));
  const Eigen::Matrix3d M = rpy_to_rotation(0.3, -kPi / 2, 0.5);  // roll + yaw = 0.8
  REQUIRE(scrubplan::is_gimbal_lock(M));
  const Eigen::Vector3d gm = scrubplan::rotation_to_rpy_near(M, Eigen::Vector3d(0.4, -1.5, 0.6));
  CHECK_THAT(gm, test::IsNear(Eigen::Vector3d(0.3, -kPi / 2, 0.5), 1e-15));
  // A yaw sweep through ±π: canonical angles jump by 2π once, the near ones never.
  Eigen::Vector3d prev = rotation_to_rpy(rpy_to_rotation(0.2, 0.1, 3.0));
  Eigen::Vector3d prev_canonical = prev;
  int jumps = 0;
  for (int i = 1; i <= 100; ++i) {
    const Eigen::Matrix3d R = rpy_to_rotation(0.2, 0.1, 3.0 + 0.01 * i);
    const Eigen::Vector3d c = rotation_to_rpy(R);
    const Eigen::Vector3d n = scrubplan::rotation_to_rpy_near(R, prev);
    CHECK((n - prev).cwiseAbs().maxCoeff() <= 0.0100001);
    jumps += (c - prev_canonical).cwiseAbs().maxCoeff() > 1.0 ? 1 : 0;
    prev = n;
    prev_canonical = c;
  }
  CHECK(jumps == 1);
  CHECK(prev.z() == Approx(4.0).margin(1e-12));
}

TEMPLATE_TEST_CASE("Poses from and to xyz + rpy", "[pose]", float, double) {
  using T = TestType;
  std::mt19937_64 rng(1604);
  std::uniform_real_distribution<double> pos(-1, 1), ang(-3, 3), half(-1.5, 1.5);
  for (int k = 0; k < 500; ++k) {
    scrubplan::XyzRpy<T> v;
    v << static_cast<T>(pos(rng)), static_cast<T>(pos(rng)), static_cast<T>(pos(rng)),
        static_cast<T>(ang(rng)), static_cast<T>(half(rng)), static_cast<T>(ang(rng));
    const scrubplan::Pose3<T> X = scrubplan::pose_from_xyz_rpy<T>(v);
    CHECK_THAT(X.translation(), test::IsNear(v.template head<3>(), 0.0));
    CHECK_THAT(X.linear(), test::IsNear(rpy_to_rotation<T>(v[3], v[4], v[5]), 0.0));
    CHECK_THAT(scrubplan::pose_to_xyz_rpy<T>(X), test::IsNear(v, test::tol<T>(512)));
    // A pose times its inverse is the identity.
    CHECK_THAT((X * X.inverse()).matrix(),
               test::IsNear(Eigen::Matrix<T, 4, 4>::Identity(), test::tol<T>(16)));
  }
  const Eigen::Matrix3<T> R = random_rotation<T>(rng);
  const Eigen::Vector3<T> p(T(0.1), T(-0.2), T(0.7));
  const scrubplan::Pose3<T> X = scrubplan::make_pose<T>(R, p);
  CHECK_THAT(X.linear(), test::IsNear(R, 0.0));
  CHECK_THAT(X.translation(), test::IsNear(p, 0.0));
  CHECK_THAT(Eigen::Vector3<T>(X * Eigen::Vector3<T>::UnitX()),
             test::IsNear(Eigen::Vector3<T>(R.col(0) + p), test::tol<T>(4)));
}

TEST_CASE("Non-rotations are misuse", "[pose]") {
  Eigen::Matrix3d reflection = Eigen::Matrix3d::Identity();
  reflection(2, 2) = -1;
  CHECK_FALSE(scrubplan::is_rotation(reflection));
  CHECK_FALSE(scrubplan::is_rotation(Eigen::Matrix3d(1.001 * Eigen::Matrix3d::Identity())));
  Eigen::Matrix3d nan = Eigen::Matrix3d::Identity();
  nan(1, 0) = std::nan("");
  CHECK_FALSE(scrubplan::is_rotation(nan));
  CHECK(scrubplan::is_rotation(Eigen::Matrix3d(rpy_to_rotation(0.1, 0.2, 0.3))));
  CHECK_THROWS_AS(rotation_to_rpy(reflection), scrubplan::Error);
  CHECK_THROWS_WITH(rotation_to_rpy(nan), Catch::Contains("not a rotation"));
  CHECK_THROWS_AS(scrubplan::make_pose(reflection, Eigen::Vector3d(0, 0, 0)), scrubplan::Error);
  CHECK_THROWS_WITH(
      scrubplan::make_pose(Eigen::Matrix3d::Identity().eval(), Eigen::Vector3d(0, std::nan(""), 0)),
      Catch::Contains("translation must be finite"));
  CHECK_THROWS_WITH(rpy_to_rotation(0.0, std::nan(""), 0.0), Catch::Contains("pitch nan"));
  CHECK_THROWS_AS(scrubplan::rotation_to_rpy_near(
                      Eigen::Matrix3d::Identity().eval(),
                      Eigen::Vector3d(0, 0, std::numeric_limits<double>::infinity())),
                  scrubplan::Error);
  scrubplan::Pose3d bad = scrubplan::Pose3d::Identity();
  bad.linear() = reflection;
  CHECK_FALSE(scrubplan::is_rigid(bad));
  CHECK(scrubplan::is_rigid(scrubplan::Pose3d::Identity()));
}
