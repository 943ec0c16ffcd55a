// Tests of scrubplan/frames/hand_eye.hpp on the protocol of OpenCV's own hand-eye test (10 poses;
// noise σ 2 mrad / 5 mm on camera_T_target and 1 mrad / 1 mm on the robot; see
// support/hand_eye_data.hpp), both setups, every solver: exact recovery without noise, bounded
// errors with noise, refinement better than the closed forms on average, degenerate and
// inconsistent sets as a status, misuse as scrubplan::Error, the Jacobian against central
// differences and the residuals against known perturbations.
#include "scrubplan/frames/hand_eye.hpp"

#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <iterator>
#include <random>
#include <vector>

#include "support/hand_eye_data.hpp"
#include "support/random_curves.hpp"

using scrubplan::HandEyeMethod;
using scrubplan::HandEyeOptions;
using scrubplan::HandEyePair;
using scrubplan::HandEyeSetup;
using scrubplan::HandEyeStatus;
using scrubplan::Pose3d;
namespace test = scrubplan::test;

namespace {

constexpr HandEyeMethod kMethods[] = {HandEyeMethod::park_martin, HandEyeMethod::tsai_lenz,
                                      HandEyeMethod::daniilidis, HandEyeMethod::refined};
constexpr int kRefined = 3;  // index of the refinement in kMethods
constexpr HandEyeSetup kSetups[] = {HandEyeSetup::eye_to_hand, HandEyeSetup::eye_in_hand};

std::uint64_t base_seed() {
  return test::env_or("SCRUBPLAN_HAND_EYE_SEED", 20240);
}

Pose3d pose(const Eigen::Vector3d& rotation_vector, const Eigen::Vector3d& t) {
  Pose3d T = Pose3d::Identity();
  T.linear() = scrubplan::so3_exp<double>(rotation_vector);
  T.translation() = t;
  return T;
}

// Exact pairs for given robot poses (base_T_flange) and truths X, Y.
std::vector<HandEyePair<double>> exact_pairs(const std::vector<Pose3d>& base_T_flange,
                                             HandEyeSetup setup, const Pose3d& X, const Pose3d& Y) {
  std::vector<HandEyePair<double>> pairs;
  for (const auto& G : base_T_flange) {
    const Pose3d D = setup == HandEyeSetup::eye_to_hand ? G : Pose3d(G.inverse());
    pairs.push_back({G, Pose3d(X.inverse() * D * Y)});
  }
  return pairs;
}

}  // namespace

TEST_CASE("hand-eye: noise-free pairs give X and Y to 1e-9 for every solver and setup") {
  const std::uint64_t seed = base_seed();
  const int count = static_cast<int>(test::env_or("SCRUBPLAN_HAND_EYE_COUNT", 200));
  double worst = 0;
  for (const auto setup : kSetups) {
    for (int s = 0; s < count; ++s) {
      std::mt19937_64 rng(seed + static_cast<std::uint64_t>(s));
      const auto scene = test::opencv_protocol_scene(rng, 10, setup, false);
      for (const auto method : kMethods) {
        const auto r = scrubplan::calibrate_hand_eye<double>(scene.pairs, setup, method);
        INFO("seed " << seed + static_cast<std::uint64_t>(s) << ", " << to_string(setup) << ", "
                     << to_string(method) << ": " << r.message);
        REQUIRE(r.ok());
        CHECK(r.motions == 45);
        const auto ex = test::pose_error(r.camera_link_T_camera, scene.X);
        const auto ey = test::pose_error(r.target_link_T_target, scene.Y);
        CHECK(ex.rotation <= 1e-9);
        CHECK(ex.translation <= 1e-9);
        CHECK(ey.rotation <= 1e-9);
        CHECK(ey.translation <= 1e-9);
        CHECK(r.residuals.rotation_max <= 1e-9);
        CHECK(r.residuals.translation_max <= 1e-9);
        REQUIRE(r.residuals.per_pair.size() == 10);
        worst = std::max({worst, ex.rotation, ex.translation, ey.rotation, ey.translation});
      }
    }
  }
  INFO("worst noise-free error " << worst);
  CHECK(worst <= 1e-9);
}

TEST_CASE("hand-eye: the result accessors name the setup's frames") {
  std::mt19937_64 rng(base_seed());
  const auto scene = test::opencv_protocol_scene(rng, 10, HandEyeSetup::eye_to_hand, false);
  const auto r = scrubplan::calibrate_hand_eye<double>(scene.pairs, HandEyeSetup::eye_to_hand,
                                                       HandEyeMethod::park_martin);
  REQUIRE(r.ok());
  CHECK(r.base_T_camera().isApprox(scene.X, 1e-9));
  CHECK_THROWS_AS(r.flange_T_camera(), scrubplan::Error);
}

TEMPLATE_TEST_CASE("hand-eye: float instantiation recovers noise-free X", "", float, double) {
  using T = TestType;
  std::mt19937_64 rng(base_seed() + 7);
  // float: the closed forms work on rotation vectors and 3×3 normal equations whose condition
  // number on this protocol is ~10²; 1e-3 rad / 1e-3 m is ~10⁴ ε(float) × that margin.
  const double tol = std::is_same<T, float>::value ? 1e-3 : 1e-9;
  for (int s = 0; s < 20; ++s) {
    for (const auto setup : kSetups) {
      const auto scene = test::opencv_protocol_scene(rng, 10, setup, false);
      std::vector<HandEyePair<T>> pairs;
      for (const auto& p : scene.pairs) {
        HandEyePair<T> q;
        q.base_T_flange = p.base_T_flange.cast<T>();
        q.camera_T_target = p.camera_T_target.cast<T>();
        // Re-orthonormalize in T so that the rigidity precondition holds at T's precision.
        q.base_T_flange.linear() = scrubplan::nearest_rotation<T>(q.base_T_flange.linear());
        q.camera_T_target.linear() = scrubplan::nearest_rotation<T>(q.camera_T_target.linear());
        pairs.push_back(q);
      }
      for (const auto method : kMethods) {
        const auto r = scrubplan::calibrate_hand_eye<T>(pairs, setup, method);
        INFO(to_string(setup) << ", " << to_string(method) << ": " << r.message);
        REQUIRE(r.ok());
        const auto e = test::pose_error(r.camera_link_T_camera.template cast<double>(), scene.X);
        CHECK(e.rotation <= tol);
        CHECK(e.translation <= tol);
      }
    }
  }
}

TEST_CASE("hand-eye: OpenCV protocol with noise — bounded errors, refinement better on average") {
  const std::uint64_t seed = base_seed() + 1000;
  const int count = static_cast<int>(test::env_or("SCRUBPLAN_HAND_EYE_COUNT", 200));
  for (const auto setup : kSetups) {
    constexpr int kCount = static_cast<int>(std::size(kMethods));
    std::array<double, kCount> mean_r{}, mean_t{}, max_r{}, max_t{};
    for (int s = 0; s < count; ++s) {
      std::mt19937_64 rng(seed + static_cast<std::uint64_t>(s));
      const auto scene = test::opencv_protocol_scene(rng, 10, setup, true);
      for (int k = 0; k < kCount; ++k) {
        const auto r = scrubplan::calibrate_hand_eye<double>(scene.pairs, setup, kMethods[k]);
        INFO("seed " << seed + static_cast<std::uint64_t>(s) << ", " << to_string(setup) << ", "
                     << to_string(kMethods[k]) << ": " << r.message);
        REQUIRE(r.ok());
        const auto e = test::pose_error(r.camera_link_T_camera, scene.X);
        mean_r[k] += e.rotation / count;
        mean_t[k] += e.translation / count;
        max_r[k] = std::max(max_r[k], e.rotation);
        max_t[k] = std::max(max_t[k], e.translation);
      }
    }
    for (int k = 0; k < kCount; ++k) {
      INFO(to_string(setup) << " " << to_string(kMethods[k]) << ": mean " << mean_r[k] * 1e3
                            << " mrad, " << mean_t[k] * 1e3 << " mm; max " << max_r[k] * 1e3
                            << " mrad, " << max_t[k] * 1e3 << " mm");
      // Measured over 500 seeds (docs/ACCURACY.md): closed forms 2.9–3.4 mrad / 12–14 mm mean,
      // 14 mrad / 70 mm worst; refined 1.8 mrad / 10 mm mean, 5.5 mrad / 33 mm worst. Bounds:
      // ~1.4× the mean, ~2× the worst case.
      const bool refined = kMethods[k] == HandEyeMethod::refined;
      CHECK(mean_r[k] <= (refined ? 2.6e-3 : 4.8e-3));
      CHECK(mean_t[k] <= (refined ? 14e-3 : 20e-3));
      CHECK(max_r[k] <= (refined ? 12e-3 : 30e-3));
      CHECK(max_t[k] <= (refined ? 70e-3 : 0.14));
      CHECK(mean_r[k] > 0);  // the noise reached the solvers
    }
    // The refinement beats every closed form on average, by a clear margin; Daniilidis (which
    // uses the translations for the rotation too) beats Park–Martin and Tsai–Lenz.
    const double best_r = std::min({mean_r[0], mean_r[1], mean_r[2]});
    const double best_t = std::min({mean_t[0], mean_t[1], mean_t[2]});
    CHECK(mean_r[kRefined] < 0.8 * best_r);
    CHECK(mean_t[kRefined] < 0.9 * best_t);
    CHECK(mean_r[2] < std::min(mean_r[0], mean_r[1]));
  }
}

TEST_CASE("hand-eye: 30 poses are more accurate than 10") {
  const std::uint64_t seed = base_seed() + 3000;
  double e10 = 0, e30 = 0;
  for (int s = 0; s < 100; ++s) {
    std::mt19937_64 rng(seed + static_cast<std::uint64_t>(s));
    const auto a = test::opencv_protocol_scene(rng, 10, HandEyeSetup::eye_to_hand, true);
    const auto b = test::opencv_protocol_scene(rng, 30, HandEyeSetup::eye_to_hand, true);
    const auto ra = scrubplan::calibrate_hand_eye<double>(a.pairs, HandEyeSetup::eye_to_hand,
                                                          HandEyeMethod::refined);
    const auto rb = scrubplan::calibrate_hand_eye<double>(b.pairs, HandEyeSetup::eye_to_hand,
                                                          HandEyeMethod::refined);
    REQUIRE(ra.ok());
    REQUIRE(rb.ok());
    CHECK(rb.motions == 435);
    e10 += test::pose_error(ra.camera_link_T_camera, a.X).rotation;
    e30 += test::pose_error(rb.camera_link_T_camera, b.X).rotation;
  }
  // √(30/10) ≈ 1.7 fewer error expected for independent noise; ask for 1.4.
  CHECK(e30 * 1.4 < e10);
}

TEST_CASE(
    "hand-eye: refinement with given sigmas, and a starved refinement reports not_converged") {
  std::mt19937_64 rng(base_seed() + 11);
  const auto scene = test::opencv_protocol_scene(rng, 10, HandEyeSetup::eye_in_hand, true);
  HandEyeOptions<double> o;
  o.rotation_sigma = 0.002;
  o.translation_sigma = 0.005;
  const auto r = scrubplan::calibrate_hand_eye<double>(scene.pairs, HandEyeSetup::eye_in_hand,
                                                       HandEyeMethod::refined, o);
  REQUIRE(r.ok());
  CHECK(r.rotation_sigma == 0.002);
  CHECK(r.translation_sigma == 0.005);
  CHECK(test::pose_error(r.camera_link_T_camera, scene.X).rotation < 12e-3);
  // The refinement lowers the weighted cost it minimizes below the seed's.
  const auto seed = scrubplan::calibrate_hand_eye<double>(scene.pairs, HandEyeSetup::eye_in_hand,
                                                          HandEyeMethod::park_martin, o);
  const auto cost = [&](const scrubplan::HandEyeResult<double>& x) {
    double c = 0;
    Eigen::Matrix<double, 6, 1> res;
    for (const auto& p : scene.pairs) {
      scrubplan::detail::hand_eye::residual_and_jacobian<double>(
          Pose3d(p.base_T_flange.inverse()), p.camera_T_target, x.camera_link_T_camera,
          x.target_link_T_target, res, nullptr);
      c += res.head<3>().squaredNorm() / (0.002 * 0.002) + res.tail<3>().squaredNorm() / 25e-6;
    }
    return c;
  };
  CHECK(cost(r) < cost(seed));
  o.max_iterations = 1;
  const auto starved = scrubplan::calibrate_hand_eye<double>(scene.pairs, HandEyeSetup::eye_in_hand,
                                                             HandEyeMethod::refined, o);
  CHECK(starved.status == HandEyeStatus::not_converged);
  CHECK(starved.camera_link_T_camera.matrix().allFinite());
  CHECK_FALSE(starved.message.empty());
  // A refinement seeded by Tsai–Lenz reaches the same minimum.
  o.max_iterations = 100;
  o.seed = HandEyeMethod::tsai_lenz;
  const auto via_tsai = scrubplan::calibrate_hand_eye<double>(
      scene.pairs, HandEyeSetup::eye_in_hand, HandEyeMethod::refined, o);
  REQUIRE(via_tsai.ok());
  CHECK(test::pose_error(via_tsai.camera_link_T_camera, r.camera_link_T_camera).rotation < 1e-9);
}

TEST_CASE("hand-eye: Tsai–Lenz near and at a half-turn X (the Gibbs-vector singularity)") {
  std::mt19937_64 rng(base_seed() + 5);
  constexpr double pi = 3.14159265358979323846;
  for (const double angle : {pi - 1e-3, pi, 2.5}) {
    const Pose3d X = pose(angle * Eigen::Vector3d(1, -1, 1).normalized(), {0.8, -0.2, 0.5});
    const Pose3d Y = pose({0.1, 0.2, -0.3}, {0.02, 0.03, 0.1});
    std::vector<Pose3d> robot;
    for (int i = 0; i < 8; ++i) {
      robot.push_back(test::random_protocol_pose(rng, 0.1, 0.8, 0.2, 0.6));
    }
    for (const auto setup : kSetups) {
      const auto pairs = exact_pairs(robot, setup, X, Y);
      for (const auto method : kMethods) {
        const auto r = scrubplan::calibrate_hand_eye<double>(pairs, setup, method);
        INFO("angle " << angle << ", " << to_string(setup) << ", " << to_string(method));
        REQUIRE(r.ok());
        const auto e = test::pose_error(r.camera_link_T_camera, X);
        CHECK(e.rotation <= 1e-9);
        CHECK(e.translation <= 1e-9);
      }
    }
  }
}

TEST_CASE("hand-eye: degenerate sets come back as a status, not a guess") {
  std::mt19937_64 rng(base_seed() + 9);
  const Pose3d X = pose({0.3, -0.2, 1.1}, {1.0, 0.1, 0.6});
  const Pose3d Y = pose({-0.4, 0.1, 0.2}, {0.0, 0.05, 0.12});
  std::uniform_real_distribution<double> U(-1, 1);
  const auto check_status = [&](const std::vector<Pose3d>& robot, HandEyeStatus expected) {
    for (const auto setup : kSetups) {
      const auto pairs = exact_pairs(robot, setup, X, Y);
      for (const auto method : kMethods) {
        const auto r = scrubplan::calibrate_hand_eye<double>(pairs, setup, method);
        INFO(to_string(setup) << ", " << to_string(method) << ": " << r.message);
        CHECK(r.status == expected);
        CHECK_FALSE(r.ok());
        CHECK_FALSE(r.message.empty());
        CHECK(r.camera_link_T_camera.isApprox(Pose3d::Identity()));
        std::string message;
        CHECK(scrubplan::check_hand_eye_pairs<double>(pairs, setup, {}, &message) == expected);
        CHECK(message == r.message);
      }
    }
  };
  SECTION("fewer than three pairs") {
    check_status({}, HandEyeStatus::too_few_pairs);
    check_status({pose({0, 0, 0}, {0.3, 0, 0.5})}, HandEyeStatus::too_few_pairs);
    check_status({pose({0, 0, 0}, {0.3, 0, 0.5}), pose({0.5, 0.2, 0}, {0.3, 0.1, 0.5})},
                 HandEyeStatus::too_few_pairs);
  }
  SECTION("all rotations about parallel axes (planar motion)") {
    std::vector<Pose3d> robot;
    for (int i = 0; i < 10; ++i) {
      robot.push_back(pose({0, 0, 1.5 * U(rng)}, {0.4 + 0.2 * U(rng), 0.2 * U(rng), 0.3}));
    }
    check_status(robot, HandEyeStatus::parallel_axes);
  }
  SECTION("axes only 1e-4 rad apart") {
    // (Not much more: the motions D_j D_i⁻¹ of rotations about axes s apart have axes up to
    // ~s·θ/|θ_i − θ_j| apart.)
    std::vector<Pose3d> robot;
    for (int i = 0; i < 10; ++i) {
      const Eigen::Vector3d axis = Eigen::Vector3d(1e-4 * U(rng), 0, 1).normalized();
      robot.push_back(pose(U(rng) * axis, {0.4 + 0.2 * U(rng), 0.2 * U(rng), 0.3}));
    }
    check_status(robot, HandEyeStatus::parallel_axes);
  }
  SECTION("pure translations and tiny rotations") {
    std::vector<Pose3d> robot;
    for (int i = 0; i < 10; ++i) {
      robot.push_back(pose(0.01 * Eigen::Vector3d(U(rng), U(rng), U(rng)),
                           {0.4 + 0.2 * U(rng), 0.2 * U(rng), 0.3}));
    }
    check_status(robot, HandEyeStatus::small_rotations);
  }
  SECTION("two distinct axes suffice (three poses, exact)") {
    const std::vector<Pose3d> robot = {pose({0, 0, 0}, {0.4, 0, 0.3}),
                                       pose({0, 0, 0.6}, {0.5, 0.1, 0.3}),
                                       pose({0.5, 0, 0}, {0.4, -0.1, 0.4})};
    for (const auto setup : kSetups) {
      for (const auto method : kMethods) {
        const auto r =
            scrubplan::calibrate_hand_eye<double>(exact_pairs(robot, setup, X, Y), setup, method);
        REQUIRE(r.ok());
        CHECK(r.motions == 3);
        CHECK(test::pose_error(r.camera_link_T_camera, X).rotation <= 1e-9);
        CHECK(test::pose_error(r.camera_link_T_camera, X).translation <= 1e-9);
      }
    }
  }
}

TEST_CASE("hand-eye: sets inconsistent with rigid motion are reported") {
  std::mt19937_64 rng(base_seed() + 13);
  const auto scene = test::opencv_protocol_scene(rng, 10, HandEyeSetup::eye_to_hand, true);
  SECTION("camera poses in millimetres") {
    auto pairs = scene.pairs;
    for (auto& p : pairs) p.camera_T_target.translation() *= 1000.0;
    std::string message;
    CHECK(scrubplan::check_hand_eye_pairs<double>(pairs, HandEyeSetup::eye_to_hand, {}, &message) ==
          HandEyeStatus::inconsistent);
    CHECK(message.find("along its axis") != std::string::npos);
  }
  SECTION("camera poses paired with the wrong robot poses") {
    auto pairs = scene.pairs;
    std::rotate(pairs.begin(), pairs.begin() + 1, pairs.end());
    for (std::size_t i = 0; i + 1 < pairs.size(); ++i) {
      pairs[i].base_T_flange = scene.pairs[i].base_T_flange;
    }
    pairs.back().base_T_flange = scene.pairs.back().base_T_flange;
    const auto r = scrubplan::calibrate_hand_eye<double>(pairs, HandEyeSetup::eye_to_hand,
                                                         HandEyeMethod::refined);
    CHECK(r.status == HandEyeStatus::inconsistent);
    CHECK(r.message.find("rotates the flange by") != std::string::npos);
  }
  SECTION("the wrong setup") {
    // Eye-to-hand data solved as eye-in-hand: the robot motions become G_j⁻¹ G_i instead of
    // G_j G_i⁻¹, with the same rotation angles, so the screw test need not catch it; the
    // residuals do.
    const auto right = scrubplan::calibrate_hand_eye<double>(scene.pairs, HandEyeSetup::eye_to_hand,
                                                             HandEyeMethod::park_martin);
    const auto wrong = scrubplan::calibrate_hand_eye<double>(scene.pairs, HandEyeSetup::eye_in_hand,
                                                             HandEyeMethod::park_martin);
    REQUIRE(right.ok());
    INFO(wrong.message);
    if (wrong.ok()) {
      CHECK(wrong.residuals.translation_rms > 10 * right.residuals.translation_rms);
      CHECK(wrong.residuals.rotation_rms > 10 * right.residuals.rotation_rms);
    } else {
      CHECK(wrong.status == HandEyeStatus::inconsistent);
    }
  }
}

TEST_CASE("hand-eye: misuse throws scrubplan::Error") {
  std::mt19937_64 rng(base_seed() + 17);
  const auto scene = test::opencv_protocol_scene(rng, 5, HandEyeSetup::eye_to_hand, false);
  const auto throws = [](std::vector<HandEyePair<double>> pairs, const HandEyeOptions<double>& o) {
    CHECK_THROWS_AS(scrubplan::calibrate_hand_eye<double>(pairs, HandEyeSetup::eye_to_hand,
                                                          HandEyeMethod::park_martin, o),
                    scrubplan::Error);
  };
  auto scaled = scene.pairs;
  scaled[2].camera_T_target.linear() *= 2.0;
  throws(scaled, {});
  auto reflected = scene.pairs;
  reflected[1].base_T_flange.linear().col(0) *= -1.0;
  throws(reflected, {});
  auto nan = scene.pairs;
  nan[3].base_T_flange.translation().x() = std::nan("");
  throws(nan, {});
  HandEyeOptions<double> o;
  o.min_rotation = -1;
  throws(scene.pairs, o);
  o = {};
  o.rotation_sigma = -0.1;
  throws(scene.pairs, o);
  o = {};
  o.seed = HandEyeMethod::refined;
  throws(scene.pairs, o);
  o = {};
  o.max_iterations = 0;
  throws(scene.pairs, o);
  CHECK_THROWS_AS(scrubplan::refine_hand_eye<double>({}, HandEyeSetup::eye_to_hand,
                                                     Pose3d::Identity(), Pose3d::Identity()),
                  scrubplan::Error);
  CHECK_THROWS_WITH(scrubplan::calibrate_hand_eye<double>(scaled, HandEyeSetup::eye_to_hand,
                                                          HandEyeMethod::park_martin),
                    Catch::Contains("pair 2: camera_T_target is not rigid"));
}

TEST_CASE("hand-eye: residuals of known perturbations of Y") {
  std::mt19937_64 rng(base_seed() + 19);
  for (const auto setup : kSetups) {
    const auto scene = test::opencv_protocol_scene(rng, 10, setup, false);
    // Y·Exp(δ): every predicted camera_T_target turns by |δ| about its own origin.
    const Eigen::Vector3d delta(0.003, -0.004, 0.012);  // |δ| = 0.013
    Pose3d Yr = scene.Y;
    Yr.linear() = Yr.linear() * scrubplan::so3_exp<double>(delta);
    const auto rr = scrubplan::hand_eye_residuals<double>(scene.pairs, setup, scene.X, Yr);
    REQUIRE(rr.per_pair.size() == 10);
    for (const auto& p : rr.per_pair) {
      CHECK(p.rotation == Approx(0.013).epsilon(1e-9));
      CHECK(p.translation <= 1e-12);
    }
    CHECK(rr.rotation_rms == Approx(0.013).epsilon(1e-9));
    CHECK(rr.rotation_max == Approx(0.013).epsilon(1e-9));
    // Y's origin moved by v in Y's frame: every prediction moves by |v| = 0.005.
    Pose3d Yt = scene.Y;
    Yt.translation() += scene.Y.linear() * Eigen::Vector3d(0.003, 0.0, -0.004);
    const auto rt = scrubplan::hand_eye_residuals<double>(scene.pairs, setup, scene.X, Yt);
    for (const auto& p : rt.per_pair) {
      CHECK(p.translation == Approx(0.005).epsilon(1e-9));
      CHECK(p.rotation <= 1e-12);
    }
    CHECK(rt.translation_rms == Approx(0.005).epsilon(1e-9));
  }
}

TEST_CASE("hand-eye: the refinement's Jacobian matches central differences") {
  namespace he = scrubplan::detail::hand_eye;
  std::mt19937_64 rng(base_seed() + 23);
  for (int s = 0; s < 50; ++s) {
    const Pose3d D = test::random_protocol_pose(rng, 0.1, 2.5, 0.1, 1.0);
    const Pose3d X = test::random_protocol_pose(rng, 0.1, 2.5, 0.1, 1.0);
    const Pose3d Y = test::random_protocol_pose(rng, 0.1, 2.5, 0.1, 1.0);
    // A measurement 0.05–1.5 rad off the prediction, so that Jr⁻¹ matters.
    const Pose3d B = X.inverse() * D * Y * test::random_protocol_pose(rng, 0.05, 1.5, 0.01, 0.2);
    Eigen::Matrix<double, 6, 1> r;
    Eigen::Matrix<double, 6, 12> J;
    he::residual_and_jacobian<double>(D, B, X, Y, r, &J);
    // h = 1e-6: truncation error O(h²·|r'''|) ~ 1e-12, round-off ~ ε/h ~ 1e-10; tolerance 1e-7.
    const double h = 1e-6;
    Eigen::Matrix<double, 6, 12> N;
    for (int k = 0; k < 12; ++k) {
      Eigen::Matrix<double, 12, 1> d = Eigen::Matrix<double, 12, 1>::Zero();
      d[k] = h;
      Pose3d Xp = X, Yp = Y, Xm = X, Ym = Y;
      he::retract<double>(Xp, Yp, d);
      he::retract<double>(Xm, Ym, Eigen::Matrix<double, 12, 1>(-d));
      Eigen::Matrix<double, 6, 1> rp, rm;
      he::residual_and_jacobian<double>(D, B, Xp, Yp, rp, nullptr);
      he::residual_and_jacobian<double>(D, B, Xm, Ym, rm, nullptr);
      N.col(k) = (rp - rm) / (2 * h);
    }
    INFO("seed index " << s << "\nanalytic\n" << J << "\nnumeric\n" << N);
    CHECK((J - N).cwiseAbs().maxCoeff() <= 1e-7);
  }
}

TEST_CASE("hand-eye: the atan2 angle and the inverse right Jacobian of SO(3)") {
  // The angle at 1e-9 rad (acos would give 0 or 2.1e-8) and near π.
  for (const double a : {1e-9, 1e-5, 0.3, 3.0, 3.14159}) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(a, Eigen::Vector3d(1, 2, 2) / 3).toRotationMatrix();
    CHECK(scrubplan::rotation_angle<double>(R) == Approx(a).epsilon(1e-7));
  }
  // Jr⁻¹ on both sides of the series switch (θ = 1e-2) against central differences of
  // Log(Exp(r)·Exp(δ)).
  for (const double theta : {1e-4, 0.0099, 0.0101, 0.5, 2.0}) {
    const Eigen::Vector3d r = theta * Eigen::Vector3d(0.6, -0.0, 0.8);
    const Eigen::Matrix3d Jinv = scrubplan::so3_right_jacobian_inverse<double>(r);
    Eigen::Matrix3d N;
    const double h = 1e-6;
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      d[k] = h;
      const Eigen::Matrix3d E = scrubplan::so3_exp<double>(r);
      N.col(k) = (scrubplan::so3_log<double>(Eigen::Matrix3d(E * scrubplan::so3_exp<double>(d))) -
                  scrubplan::so3_log<double>(Eigen::Matrix3d(E * scrubplan::so3_exp<double>(-d)))) /
                 (2 * h);
    }
    INFO("theta " << theta);
    CHECK((Jinv - N).cwiseAbs().maxCoeff() <= 1e-8);
  }
}
