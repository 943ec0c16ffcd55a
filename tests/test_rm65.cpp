// Tests of scrubplan/arm/rm65.hpp: the built-in models against FACTS.md's FK test poses (q = 0:
// flange at z = 0.8505 m), the closed-form FK against the MDH chain and against RealMan's URDF
// (the 1.5708 literal bound derived below), the Jacobian against differences, the closed-form
// inverse (every branch FK(IK(T)) = T at thousands of random q, both variants, float and
// double), singular configurations and their defined splits, unreachable poses and limits,
// minimax branch selection with 2π unwrapping, and a scrub path solved with no branch flip.
#include "scrubplan/arm/rm65.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "scrubplan/io/csv.hpp"
#include "scrubplan/io/urdf.hpp"
#include "scrubplan/math.hpp"
#include "support/random_curves.hpp"
#include "support/tolerance.hpp"

namespace rm65 = scrubplan::rm65;
namespace test = scrubplan::test;
using scrubplan::Pose3;
using scrubplan::Pose3d;

namespace {

using scrubplan::kPi;
constexpr double kDeg = kPi / 180;

template <typename T>
rm65::Joints<T> deg(double a, double b, double c, double d, double e, double f) {
  return (rm65::Joints<double>() << a, b, c, d, e, f).finished().cast<T>() * T(kDeg);
}

template <typename T>
rm65::Joints<T> random_q(std::mt19937_64& rng, const rm65::Model<T>& m, double scale = 1.0) {
  rm65::Joints<T> q;
  for (int i = 0; i < 6; ++i) {
    std::uniform_real_distribution<double> u(scale * double(m.lower()[i]),
                                             scale * double(m.upper()[i]));
    q[i] = T(u(rng));
  }
  return q;
}

// max |a_j − b_j| with each difference wrapped to [−π, π].
template <typename T>
double wrapped_distance(const rm65::Joints<T>& a, const rm65::Joints<T>& b) {
  double d = 0;
  for (int j = 0; j < 6; ++j) {
    d = std::max(d, std::abs(std::remainder(double(a[j]) - double(b[j]), 2 * kPi)));
  }
  return d;
}

template <typename T>
std::pair<double, double> error(const Pose3<T>& a, const Pose3<T>& b) {
  const auto e =
      scrubplan::pose_error<double>(a.template cast<double>(), b.template cast<double>());
  return {e.first, e.second};
}

std::string read_data(const std::string& name) {
  auto t = scrubplan::io::read_text_file(std::string(SCRUBPLAN_DATA_DIR) + "/rm65/" + name);
  REQUIRE(t.ok());
  return t.value();
}

}  // namespace

TEST_CASE("The built-in models: lengths, datasheet limits and speeds", "[rm65]") {
  const auto b = rm65::rm65_b();
  const auto f = rm65::rm65_6f();
  CHECK(b.d6() == 0.144);
  CHECK(f.d6() == 0.1725);
  CHECK(b.name() == "RM65-B");
  CHECK(f.name() == "RM65-6F");
  for (const auto* m : {&b, &f}) {
    CHECK(m->d1() == 0.2405);
    CHECK(m->a2() == 0.256);
    CHECK(m->d4() == 0.210);
    CHECK_THAT(m->upper(), test::IsNear(deg<double>(178, 130, 135, 178, 128, 360), 1e-15));
    CHECK_THAT(m->lower(), test::IsNear(-m->upper(), 0.0));
    CHECK_THAT(m->max_speed(), test::IsNear(deg<double>(180, 180, 225, 225, 225, 225), 1e-15));
    CHECK(m->chain().dof() == 6);
  }
  CHECK_THROWS_AS(
      rm65::Model<double>("bad", 0.2405, 0.256, 0.21, -0.1, b.lower(), b.upper(), b.max_speed()),
      scrubplan::Error);
}

TEST_CASE("FK reproduces the FACTS.md test poses", "[rm65][fk]") {
  const auto b = rm65::rm65_b();
  // FACTS.md §1.4, computed from the MDH table by the facts' author (6 decimals: 1e-6 m/rad,
  // checked at 6e-7).
  struct Case {
    rm65::Jointsd q;
    scrubplan::XyzRpy<double> pose;
  };
  const std::vector<Case> cases{
      {deg<double>(0, 20, 70, 0, 90, 0),
       (scrubplan::XyzRpy<double>() << -0.297557, 0, 0.337061, kPi, 0, 0).finished()},
      {deg<double>(0, 0, 90, 0, 90, 0),
       (scrubplan::XyzRpy<double>() << -0.210, 0, 0.3525, kPi, 0, 0).finished()},
      {deg<double>(10, 20, 30, 40, 50, 60), (scrubplan::XyzRpy<double>() << -0.355661, -0.134713,
                                             0.610811, 1.607163, 0.008369, -0.880735)
                                                .finished()},
      {deg<double>(-30, 45, 60, -20, 70, 15), (scrubplan::XyzRpy<double>() << -0.321994, 0.239343,
                                               0.231598, -2.831463, 0.151020, -0.655700)
                                                  .finished()},
      {deg<double>(90, -30, 100, 45, -60, 120),
       (scrubplan::XyzRpy<double>() << -0.088182, -0.106833, 0.641516, -0.383327, -0.635349,
        0.998928)
           .finished()},
  };
  for (const Case& c : cases) {
    const Pose3d T = rm65::forward(b, c.q);
    const Pose3d expected = scrubplan::pose_from_xyz_rpy<double>(c.pose);
    INFO("q = " << c.q.transpose() / kDeg);
    CHECK_THAT(T.translation(), test::IsNear(expected.translation(), 6e-7));
    // Orientation compared as matrices (the RPY of a pose at roll = ±π is ambiguous).
    CHECK(scrubplan::rotation_angle_between<double>(T.linear(), expected.linear()) < 2e-6);
  }
  // q = 0: straight up, flange at z = d1 + a2 + d4 + d6 = 0.8505 m, R = Rz(π) (X6 = −X0).
  const Pose3d T0 = rm65::forward(b, rm65::Jointsd::Zero());
  CHECK_THAT(T0.translation(), test::IsNear(Eigen::Vector3d(0, 0, 0.8505), 1e-15));
  CHECK_THAT(T0.linear(), test::IsNear(scrubplan::rot_z<double>(kPi), 1e-15));
  // 6F: q = 0 → z = 0.879; (0,20,70,0,90,0) → (−0.297557, 0, 0.308561).
  const auto f = rm65::rm65_6f();
  CHECK(rm65::forward(f, rm65::Jointsd::Zero()).translation().z() == Approx(0.879).margin(1e-15));
  CHECK_THAT(rm65::forward(f, deg<double>(0, 20, 70, 0, 90, 0)).translation(),
             test::IsNear(Eigen::Vector3d(-0.297557, 0, 0.308561), 6e-7));
  // The documented shoulder-singular sample: z6 ∥ z0, flange at x = 0.010 m.
  const Pose3d Ts = rm65::forward(b, deg<double>(0, 43.4, -105.7, 0, 62.3, 0));
  CHECK(std::abs(Ts.linear()(2, 2)) > 1 - 1e-3);
  CHECK(Ts.translation().x() == Approx(0.010).margin(1e-3));
}

TEMPLATE_TEST_CASE("Closed-form FK equals the MDH chain product", "[rm65][fk]", float, double) {
  using T = TestType;
  std::mt19937_64 rng(2);
  for (const auto& m : {rm65::rm65_b<T>(), rm65::rm65_6f<T>()}) {
    double worst = 0;
    for (int trial = 0; trial < 2000; ++trial) {
      const rm65::Joints<T> q = random_q<T>(rng, m, 1.1);
      worst = std::max(
          worst, test::max_abs_diff(rm65::forward(m, q).matrix(), m.chain().forward(q).matrix()));
    }
    // Both are ~20 flops deep in unit-size values: 64ε.
    CHECK(worst <= 64 * double(test::eps<T>()));
  }
}

TEST_CASE("The MDH model and RealMan's URDF agree within the 1.5708 bound", "[rm65][urdf]") {
  // The URDF writes π/2 as 1.5708: δ = 1.5708 − π/2 = 3.67e-6 rad, six times (joint2 rpy has
  // two, joints 3–6 one each). An origin is Trans(xyz)·Rot(rpy), so an angle error δ at joint k
  // turns everything after that joint's frame origin: to first order the flange moves by
  // δ·(distance from that origin to the flange), at most
  //   joint 2 (shoulder, 2×): a2 + d4 + d6   joint 3 (elbow): d4 + d6
  //   joints 4, 5 (wrist centre): d6          joint 6 (at the flange): 0
  // so |Δp| ≤ δ·(2(a2 + d4 + d6) + d4 + 3d6) (1.862·δ = 6.8 µm for the B) and the rotation
  // error ≤ 6δ = 22 µrad. With the literal replaced by π/2 both models agree to round-off.
  const double delta = 1.5708 - kPi / 2;
  for (const auto& [file, m] :
       {std::pair<const char*, rm65::Model<double>>{"RM65-B.urdf", rm65::rm65_b()},
        {"RM65-6F.urdf", rm65::rm65_6f()},
        {"rm_65.urdf", rm65::rm65_b()}}) {
    INFO(file);
    const std::string text = read_data(file);
    const auto u = scrubplan::io::parse_urdf(text, file);
    REQUIRE(u.ok());
    std::string exact = text;
    for (std::size_t at = exact.find("1.5708"); at != std::string::npos;
         at = exact.find("1.5708", at + 1)) {
      exact.replace(at, 6, "1.5707963267948966");
    }
    const auto ue = scrubplan::io::parse_urdf(exact, file);
    REQUIRE(ue.ok());
    const double p_bound = delta * (2 * (m.a2() + m.d4() + m.d6()) + m.d4() + 3 * m.d6());
    const double r_bound = 6 * delta;
    std::mt19937_64 rng(4);
    double worst_p = 0, worst_r = 0, worst_exact = 0;
    for (int trial = 0; trial < 5000; ++trial) {
      const rm65::Jointsd q = random_q<double>(rng, m);
      const Pose3d Tm = rm65::forward(m, q);
      const auto e = scrubplan::pose_error<double>(Tm, u.value().chain.forward(q));
      worst_p = std::max(worst_p, e.first);
      worst_r = std::max(worst_r, e.second);
      worst_exact = std::max(worst_exact,
                             test::max_abs_diff(Tm.matrix(), ue.value().chain.forward(q).matrix()));
    }
    INFO("URDF vs MDH: max " << worst_p * 1e6 << " um (bound " << p_bound * 1e6 << "), "
                             << worst_r * 1e6 << " urad (bound " << r_bound * 1e6 << ")");
    CHECK(worst_p <= p_bound * 1.01);  // 1 %: the second-order terms (δ² ~ 1e-11)
    CHECK(worst_r <= r_bound * 1.01);
    CHECK(worst_p > 0.2 * p_bound);  // the effect is real, not an identical model
    CHECK(worst_exact <= 1e-15 * 64);
  }
}

TEST_CASE("rm65::jacobian matches central differences of the closed-form FK", "[rm65][fk]") {
  const auto m = rm65::rm65_b();
  std::mt19937_64 rng(8);
  const double h = 1e-6;
  for (int trial = 0; trial < 200; ++trial) {
    const rm65::Jointsd q = random_q<double>(rng, m);
    const Eigen::Matrix<double, 6, 6> J = rm65::jacobian(m, q);
    for (int i = 0; i < 6; ++i) {
      rm65::Jointsd qp = q, qm = q;
      qp[i] += h;
      qm[i] -= h;
      const Pose3d Tp = rm65::forward(m, qp), Tm = rm65::forward(m, qm);
      Eigen::Matrix<double, 6, 1> num;
      num.head<3>() = (Tp.translation() - Tm.translation()) / (2 * h);
      const Eigen::AngleAxisd aa(Tp.linear() * Tm.linear().transpose());
      num.tail<3>() = aa.angle() * aa.axis() / (2 * h);
      // Truncation h²·0.6 m/6 ~ 1e-13; rounding ε/h ~ 2e-10.
      CHECK_THAT(J.col(i).eval(), test::IsNear(num, 1e-8));
    }
  }
}

TEMPLATE_TEST_CASE("Every IK branch reproduces the pose, the original q is among them",
                   "[rm65][ik]", float, double) {
  using T = TestType;
  // Double: 1e-10 m and 1e-10 rad (the bound). Float: ~250ε (the float FK alone
  // rounds to ~10ε; the limit clamp and singular splits of 64ε add a few times that).
  const bool is_float = std::is_same<T, float>::value;
  const double tol = is_float ? 3e-5 : 1e-10;
  const double same_q = std::is_same<T, float>::value ? 5e-2 : 1e-6;
  const auto count = test::env_or("SCRUBPLAN_STRESS_COUNT", 5000);
  std::mt19937_64 rng(test::env_or("SCRUBPLAN_STRESS_SEED", 1));
  for (const auto& m : {rm65::rm65_b<T>(), rm65::rm65_6f<T>()}) {
    double worst_p = 0, worst_r = 0;
    std::size_t found = 0, singular = 0;
    for (std::uint64_t trial = 0; trial < count; ++trial) {
      const rm65::Joints<T> q = random_q<T>(rng, m);
      const Pose3<T> target = rm65::forward(m, q);
      const auto r = rm65::inverse(m, target);
      REQUIRE(r.count == 8);
      REQUIRE(r.ok());
      bool has_q = false;
      for (int i = 0; i < 8; ++i) {
        const auto& s = r.solutions[std::size_t(i)];
        REQUIRE(s.q.allFinite());
        CHECK(int(s.branch) == i);
        const auto e = error<T>(rm65::forward(m, s.q), target);
        worst_p = std::max(worst_p, e.first);
        worst_r = std::max(worst_r, e.second);
        if (s.within_limits) {
          CHECK(m.within_limits(s.q));
        }
        has_q |= wrapped_distance<T>(s.q, q) <= same_q;
        singular += s.singular != 0 ? 1 : 0;
      }
      if (!has_q && !is_float) {
        FAIL_CHECK("q " << q.transpose() << " not among the solutions (seed "
                        << test::env_or("SCRUBPLAN_STRESS_SEED", 1) << ", trial " << trial << ")");
      }
      found += has_q ? 1 : 0;
    }
    INFO(m.name() << ": worst " << worst_p << " m, " << worst_r << " rad over " << count);
    CHECK(worst_p <= tol);
    CHECK(worst_r <= tol);
    // In double random q are never singular; in float the 64ε tolerances flag ~1 % of them
    // (|q3| ≲ 4 mrad or |sin q5| ≲ 8e-6), where q is then recovered only up to the split.
    CHECK(found >= (is_float ? count - count / 100 : count));
    CHECK(singular <= (is_float ? 8 * count / 50 : 0));
  }
}

TEST_CASE("Branch numbering: shoulder, elbow and wrist bits", "[rm65][ik]") {
  const auto m = rm65::rm65_b();
  // (0, 20, 70, 0, 90, 0): the arm leans to −x (u < 0), q3 > 0, q5 > 0: branch 0.
  const rm65::Jointsd q = deg<double>(0, 20, 70, 0, 90, 0);
  const auto r = rm65::inverse(m, rm65::forward(m, q));
  REQUIRE(r.ok());
  CHECK(wrapped_distance<double>(r.solutions[0].q, q) < 1e-12);
  for (int i = 0; i < 8; ++i) {
    const auto& s = r.solutions[std::size_t(i)];
    CHECK(((i & 2) != 0) == (s.q[2] < 0));
    CHECK(((i & 4) != 0) == (s.q[4] < 0));
    // shoulder bit: the wrist centre on the +x1 side (u > 0) of the turned J1 frame.
    const Pose3d T = rm65::forward(m, s.q);
    const Eigen::Vector3d C = T.translation() - m.d6() * T.linear().col(2);
    const double u = C.x() * std::cos(s.q[0]) + C.y() * std::sin(s.q[0]);
    CHECK(((i & 1) != 0) == (u > 0));
  }
}

TEST_CASE("Singular configurations are flagged, with the defined split", "[rm65][ik]") {
  const auto m = rm65::rm65_b();
  SECTION("wrist: q5 = 0, q4 from the reference, q6 takes the rest") {
    const rm65::Jointsd q = deg<double>(20, 30, 40, 35, 0, -50);
    const Pose3d T = rm65::forward(m, q);
    rm65::Jointsd ref = q;
    ref[3] = 0.3;  // a different q4: the solution keeps it, q4 + q6 unchanged
    const auto r = rm65::inverse(m, T, ref);
    REQUIRE(r.ok());
    int flagged = 0;
    for (const auto& s : r.solutions) {
      CHECK(error<double>(rm65::forward(m, s.q), T).first <= 1e-10);
      CHECK(error<double>(rm65::forward(m, s.q), T).second <= 1e-10);
      // The shoulder/elbow combination of q has q5 = 0 (both wrist bits); the others do not.
      const bool singular = (s.singular & rm65::Singularity::wrist) != 0;
      CHECK(singular == (std::abs(s.q[4]) < 1e-12));
      if (singular) {
        CHECK(s.q[3] == ref[3]);
        ++flagged;
      }
    }
    CHECK(flagged == 4);
    CHECK((r.solutions[0].singular & rm65::Singularity::wrist) != 0);
    CHECK_THAT(r.solutions[0].q, test::IsNear(r.solutions[4].q, 1e-12));
    CHECK(r.solutions[0].q[3] + r.solutions[0].q[5] == Approx(q[3] + q[5]).margin(1e-12));
    // Documented sample [0,60,30,0,0,0].
    const auto r2 = rm65::inverse(m, rm65::forward(m, deg<double>(0, 60, 30, 0, 0, 0)));
    CHECK((r2.solutions[0].singular & rm65::Singularity::wrist) != 0);
  }
  SECTION("elbow: q3 = 0, both elbow branches equal") {
    const rm65::Jointsd q = deg<double>(-90, 60, 0, 0, 90, 0);  // the documented sample
    const Pose3d T = rm65::forward(m, q);
    const auto r = rm65::inverse(m, T);
    REQUIRE(r.ok());
    for (int i = 0; i < 8; ++i) {
      const auto& s = r.solutions[std::size_t(i)];
      CHECK((s.singular & rm65::Singularity::elbow) != 0);
      CHECK(s.q[2] == 0.0);
      CHECK(error<double>(rm65::forward(m, s.q), T).first <= 1e-10);
      CHECK(error<double>(rm65::forward(m, s.q), T).second <= 1e-10);
    }
    CHECK_THAT(r.solutions[0].q, test::IsNear(r.solutions[2].q, 1e-12));
    CHECK(wrapped_distance<double>(r.solutions[0].q, q) < 1e-9);
  }
  SECTION("shoulder: wrist centre on the J1 axis, q1 from the reference") {
    // q2 such that u = −a2 sin q2 − d4 sin(q2 + q3) = 0 for q3 = −105.7° (Newton on q2).
    const double q3 = -105.7 * kDeg;
    double q2 = 43.4 * kDeg;
    for (int it = 0; it < 50; ++it) {
      const double f = -m.a2() * std::sin(q2) - m.d4() * std::sin(q2 + q3);
      const double df = -m.a2() * std::cos(q2) - m.d4() * std::cos(q2 + q3);
      q2 -= f / df;
    }
    const rm65::Jointsd q = (rm65::Jointsd() << 0.4, q2, q3, 0.2, -30 * kDeg, 0.1).finished();
    const Pose3d T = rm65::forward(m, q);
    rm65::Jointsd ref = rm65::Jointsd::Zero();
    ref[0] = -0.7;
    const auto r = rm65::inverse(m, T, ref);
    REQUIRE(r.ok());
    for (int i = 0; i < 8; ++i) {
      const auto& s = r.solutions[std::size_t(i)];
      CHECK((s.singular & rm65::Singularity::shoulder) != 0);
      CHECK(error<double>(rm65::forward(m, s.q), T).first <= 1e-10);
      CHECK(error<double>(rm65::forward(m, s.q), T).second <= 1e-10);
    }
    CHECK(r.solutions[1].q[0] == Approx(-0.7).margin(1e-15));  // shoulder = 1: θ1 = reference
    CHECK(std::abs(std::remainder(r.solutions[0].q[0] - (-0.7 + kPi), 2 * kPi)) < 1e-15);
  }
}

TEST_CASE("Unreachable poses are a status, never NaN, limits are never left", "[rm65][ik]") {
  const auto m = rm65::rm65_b();
  Pose3d far = rm65::forward(m, rm65::Jointsd::Zero());
  far.translation() = Eigen::Vector3d(0.5, 0.4, 0.9);
  const auto r = rm65::inverse(m, far);
  CHECK(r.status == rm65::IkStatus::unreachable);
  CHECK(r.count == 0);
  CHECK(std::string(rm65::to_string(r.status)) == "unreachable");
  // Wrist centre on the J2 axis: closer than |a2 − d4| = 46 mm, unreachable too.
  Pose3d inner = scrubplan::make_pose<double>(Eigen::Matrix3d::Identity(),
                                              Eigen::Vector3d(0.01, 0, m.d1() + m.d6()));
  CHECK(rm65::inverse(m, inner).status == rm65::IkStatus::unreachable);
  // A non-rigid pose is misuse.
  Pose3d bad = far;
  bad.linear()(0, 0) = 2;
  CHECK_THROWS_AS(rm65::inverse(m, bad), scrubplan::Error);

  // Random poses from joints up to 1.3× the limits: every reported in-limit solution is in the
  // limits, and a status says when none is.
  std::mt19937_64 rng(9);
  int outside = 0;
  for (int trial = 0; trial < 5000; ++trial) {
    const rm65::Jointsd q = random_q<double>(rng, m, 1.3);
    const auto res = rm65::inverse(m, rm65::forward(m, q), q);
    REQUIRE(res.count == 8);
    for (const auto& s : res.solutions) {
      if (s.within_limits) {
        CHECK(m.within_limits(s.q));
      }
    }
    const auto c = rm65::select_branch(m, res, q);
    if (res.ok()) {
      REQUIRE(c.ok());
      CHECK(m.within_limits(c.q));
      CHECK(error<double>(rm65::forward(m, c.q), rm65::forward(m, q)).first <= 1e-10);
      if (m.within_limits(q)) {
        CHECK(c.max_step <= 1e-7);  // the original q is the nearest solution
      }
    } else {
      CHECK(res.status == rm65::IkStatus::outside_limits);
      CHECK_FALSE(c.ok());
      ++outside;
    }
  }
  INFO(outside << " poses with every branch outside the limits");
  CHECK(outside > 0);  // the case occurs and is reported as a status
}

TEST_CASE("2π variants: J6 keeps the turn it is on", "[rm65][ik]") {
  const auto m = rm65::rm65_b();
  const rm65::Jointsd q = (rm65::Jointsd() << 0.1, 0.4, 1.0, 0.2, 0.8, 5.0).finished();
  const Pose3d T = rm65::forward(m, q);
  const auto r = rm65::inverse(m, T, q);
  CHECK(r.solutions[0].q[5] == Approx(5.0).margin(1e-12));        // not 5 − 2π
  const auto c = rm65::select_branch(m, rm65::inverse(m, T), q);  // unwrapped by the selector
  REQUIRE(c.ok());
  CHECK(c.q[5] == Approx(5.0).margin(1e-12));
  CHECK(c.max_step <= 1e-12);
  // From −5, branch 0 reaches the pose at 5 − 2π = −1.28 (the nearest value in the limits).
  rm65::Jointsd from = q;
  from[5] = -5.0;
  auto only0 = rm65::inverse(m, T);
  only0.count = 1;
  const auto c2 = rm65::select_branch(m, only0, from);
  CHECK(c2.q[5] == Approx(5.0 - 2 * kPi).margin(1e-12));
}

TEST_CASE("select_branch minimizes the largest joint change, not the sum", "[rm65][ik]") {
  const auto m = rm65::rm65_b();
  rm65::IkResult<double> r;
  r.status = rm65::IkStatus::ok;
  r.count = 3;
  const rm65::Jointsd prev = rm65::Jointsd::Constant(0.1);
  // A: one joint moves 0.5 (sum 0.5); B: four joints move 0.3 (sum 1.2); C: outside the limits.
  r.solutions[0].q = prev;
  r.solutions[0].q[1] += 0.5;
  r.solutions[1].q = prev;
  r.solutions[1].q.head<4>().array() += 0.3;
  r.solutions[2].q = prev;
  r.solutions[2].q[1] = 3.0;  // beyond 130°
  for (auto& s : r.solutions) s.within_limits = true;
  const auto c = rm65::select_branch(m, r, prev);
  REQUIRE(c.ok());
  CHECK(c.index == 1);
  CHECK(c.max_step == Approx(0.3));
  // Speed bound: 0.3 rad in 10 ms on J1 (π rad/s) is 9.5× the limit.
  CHECK(rm65::speed_ratio(m, prev, c.q, 0.01) == Approx(0.3 / (kPi * 0.01)));
  CHECK_THROWS_AS(rm65::speed_ratio(m, prev, c.q, 0.0), scrubplan::Error);
}

namespace {

// A scrub-like flange path: a back lying prone in front of the robot (the −x side, where the
// arm leans for q2 > 0), scanned across in one continuous serpentine (40 mm line pitch, the
// line changes at the same spacing). The back is a doubly curved patch: transverse radius
// 0.5 m, longitudinal radius 0.8 m, top at (−0.26, 0, 0.20) m, 0.12 × 0.12 m. The brush axis K
// follows the inward normal, the tool x axis the back's lateral direction (a round brush needs
// no yaw along a line), the flange 0.10 m behind the contact point along K (eq. 15).
std::vector<Pose3d> scrub_path(double step) {
  const double x0 = -0.26, z0 = 0.20, rh = 0.5, rv = 0.8, half_width = 0.06, half_len = 0.06;
  const auto pose = [&](double phi, double y) {
    const double tilt = std::asin(y / rv);
    const Eigen::Vector3d normal(std::sin(phi) * std::cos(tilt), std::sin(tilt),
                                 std::cos(phi) * std::cos(tilt));
    const Eigen::Vector3d P(x0 + rh * std::sin(phi), y,
                            z0 - rh * (1 - std::cos(phi)) - (rv - std::sqrt(rv * rv - y * y)));
    const Eigen::Vector3d K = -normal;
    const Eigen::Vector3d t(std::cos(phi), 0, -std::sin(phi));
    const Eigen::Vector3d I = (t - t.dot(K) * K).normalized();
    Eigen::Matrix3d R;
    R << I, K.cross(I), K;
    return scrubplan::make_pose<double>(R, P - 0.10 * K);
  };
  std::vector<Pose3d> out;
  const double half = half_width / rh, pitch = 0.04;
  const int n = int(std::ceil(2 * half_width / step));
  const int lines = int(std::round(2 * half_len / pitch)) + 1;
  const int m = int(std::ceil(pitch / step));
  for (int line = 0; line < lines; ++line) {
    const double y = -half_len + pitch * line;
    const double dir = line % 2 == 0 ? 1 : -1;
    for (int i = 0; i <= n; ++i) out.push_back(pose(dir * (-half + 2 * half * i / n), y));
    for (int k = 1; k < m && line + 1 < lines; ++k) {
      out.push_back(pose(dir * half, y + pitch * k / m));
    }
  }
  return out;
}

}  // namespace

// inverse_nearest's shortcut (previous's branch alone) must choose exactly what select_branch
// chooses among all 8 — the same index, the same joints to the last bit, the same step and
// joint — whether the step is small (the shortcut), large (a branch switch), near the elbow,
// wrist or shoulder singularity, or past a limit. Truth: the full 8-branch selection.
TEMPLATE_TEST_CASE("inverse_nearest chooses what select_branch chooses among all 8 branches",
                   "[rm65][ik]", float, double) {
  using T = TestType;
  const auto m = rm65::rm65_b<T>();
  std::mt19937_64 rng(31);
  std::normal_distribution<double> n01(0, 1);
  int same_branch = 0, switched = 0, failed = 0;
  const auto check = [&](const rm65::Joints<T>& target, const rm65::Joints<T>& prev) {
    const Pose3<T> pose = rm65::forward(m, target);
    const auto full = rm65::select_branch(m, rm65::inverse(m, pose, prev), prev);
    const auto fast = rm65::inverse_nearest(m, pose, prev);
    REQUIRE(fast.index == full.index);
    if (!full.ok()) {
      ++failed;
      return;
    }
    for (int j = 0; j < 6; ++j) REQUIRE(fast.q[j] == full.q[j]);
    REQUIRE(fast.max_step == full.max_step);
    REQUIRE(fast.max_step_joint == full.max_step_joint);
    (full.max_step < 0.5 ? same_branch : switched) += 1;
  };
  for (int trial = 0; trial < 4000; ++trial) {
    rm65::Joints<T> q = random_q<T>(rng, m, 1.05);
    // Near a singularity in a quarter of the trials: q3, q5 or the wrist centre's distance
    // from the J1 axis close to zero.
    switch (trial % 8) {
      case 1:
        q[2] = T(1e-4 * n01(rng));
        break;
      case 3:
        q[4] = T(1e-5 * n01(rng));
        break;
      case 5:
        q[4] = 0;
        break;
      case 7: {  // the wrist centre near the J1 axis: u = −a2·sin q2 − d4·sin(q2 + q3) ≈ 0
        q[1] = T(0.3 * n01(rng));
        const double r = -double(m.a2()) * std::sin(double(q[1])) / double(m.d4());
        q[2] = T(std::asin(std::max(-1.0, std::min(1.0, r))) - double(q[1]));
        break;
      }
      default:
        break;
    }
    for (double sigma : {1e-4, 1e-2, 0.2, 1.0, 3.0}) {
      rm65::Joints<T> prev = q;
      for (int j = 0; j < 6; ++j) prev[j] += T(sigma * n01(rng));
      check(q, prev);
    }
  }
  INFO(same_branch << " small steps, " << switched << " large, " << failed << " unsolved");
  CHECK(same_branch > 6000);
  CHECK(switched > 6000);
  CHECK(failed > 0);
}

TEST_CASE("A scrub path is solved sample to sample with no branch flip", "[rm65][ik][path]") {
  // 0.05 m/s at a 10 ms period: 0.5 mm between samples.
  const std::vector<Pose3d> path = scrub_path(0.0005);
  REQUIRE(path.size() > 1000);
  for (const auto& m : {rm65::rm65_b(), rm65::rm65_6f()}) {
    INFO(m.name());
    // Start from the solution of the first pose with the most room to the limits.
    const auto start = rm65::select_most_central(m, rm65::inverse(m, path.front()));
    REQUIRE(start.ok());
    CHECK(start.max_step > 0.3);  // ≥ 17° from every limit
    {
      // The margin is the smallest distance to a limit, and no in-limit solution has more.
      const auto all = rm65::inverse(m, path.front());
      const rm65::Jointsd& q0 = all.solutions[std::size_t(start.index)].q;
      CHECK(start.max_step == (q0 - m.lower()).cwiseMin(m.upper() - q0).minCoeff());
      for (const auto& s : all.solutions) {
        if (s.within_limits) {
          CHECK((s.q - m.lower()).cwiseMin(m.upper() - s.q).minCoeff() <= start.max_step);
        }
      }
    }
    const auto s = rm65::solve_path(m, path, start.q, 0.01);
    INFO(rm65::to_string(s.status) << " at sample " << s.failed_index);
    REQUIRE(s.ok());
    REQUIRE(s.q.size() == path.size());
    CHECK(s.branch_changes == 0);
    double worst_err = 0, worst_rot = 0;
    for (std::size_t i = 0; i < s.q.size(); ++i) {
      CHECK(m.within_limits(s.q[i]));
      const auto e = error<double>(rm65::forward(m, s.q[i]), path[i]);
      worst_err = std::max(worst_err, e.first);
      worst_rot = std::max(worst_rot, e.second);
    }
    INFO("max joint step " << s.max_step << " rad at sample " << s.max_step_index);
    CHECK(worst_err <= 1e-10);
    CHECK(worst_rot <= 1e-10);
    // 0.5 mm and ≤ 1.3 mrad of tool turn per sample: ≲ 10 mrad on any joint, a third of the
    // 10 ms speed bound (π rad/s · 10 ms = 31 mrad), so nothing is reported.
    CHECK(s.max_step < 0.01);
    CHECK(s.over_speed.empty());
    // The same path at a 0.1 ms period is far too fast: most steps are reported.
    const auto fast = rm65::solve_path(m, path, start.q, 1e-4);
    CHECK(fast.over_speed.size() > path.size() / 2);
    CHECK(fast.branch_changes == 0);
  }
}

TEST_CASE("solve_path names the first unreachable sample", "[rm65][ik][path]") {
  const auto m = rm65::rm65_b();
  std::vector<Pose3d> path = scrub_path(0.002);
  path.resize(40);
  path[25].translation() += Eigen::Vector3d(-0.5, 0, 0);  // 0.5 m further away: out of reach
  const auto start = rm65::select_most_central(m, rm65::inverse(m, path.front()));
  const auto s = rm65::solve_path(m, path, start.q, 0.01);
  CHECK(s.status == rm65::IkStatus::unreachable);
  CHECK(s.failed_index == 25);
  CHECK(s.q.size() == 25);
}
