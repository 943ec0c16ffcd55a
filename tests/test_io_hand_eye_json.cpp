// Tests of scrubplan/io/hand_eye_json.hpp: pairs round-trip, hostile input with errors naming
// the file, pair and key, and a calibration output that the pose reader takes as it is.
#include "scrubplan/io/hand_eye_json.hpp"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "scrubplan/io/pose_json.hpp"
#include "support/hand_eye_data.hpp"

using scrubplan::HandEyeMethod;
using scrubplan::HandEyeSetup;
namespace io = scrubplan::io;

TEST_CASE("hand-eye pairs JSON round-trips exactly, in memory and through a file") {
  std::mt19937_64 rng(3);
  const auto scene =
      scrubplan::test::opencv_protocol_scene(rng, 12, HandEyeSetup::eye_to_hand, true);
  const std::string text = io::format_hand_eye_pairs_json(scene.pairs);
  const auto back = io::parse_hand_eye_pairs_json(text, "mem");
  REQUIRE(back);
  REQUIRE(back.value().size() == scene.pairs.size());
  for (std::size_t i = 0; i < scene.pairs.size(); ++i) {
    // The reader re-orthonormalizes; on an orthonormal input that moves entries by ~ε.
    CHECK((back.value()[i].base_T_flange.matrix() - scene.pairs[i].base_T_flange.matrix())
              .cwiseAbs()
              .maxCoeff() < 1e-15);
    CHECK((back.value()[i].camera_T_target.matrix() - scene.pairs[i].camera_T_target.matrix())
              .cwiseAbs()
              .maxCoeff() < 1e-15);
  }
  const std::string path = std::string(SCRUBPLAN_TEST_TMPDIR) + "/pairs_roundtrip.json";
  REQUIRE(io::write_hand_eye_pairs_json(path, scene.pairs));
  const auto file = io::read_hand_eye_pairs_json(path);
  REQUIRE(file);
  CHECK(file.value().size() == 12);
  // The documented form by hand, with an extra key; and an empty list.
  const auto hand = io::parse_hand_eye_pairs_json(
      R"({"comment": "x", "pairs": [{"base_T_flange": [[1,0,0,0.5],[0,1,0,0],[0,0,1,0.3],[0,0,0,1]],
          "camera_T_target": [[0,-1,0,0.1],[1,0,0,0],[0,0,1,1.2],[0,0,0,1]], "t": 1.5}]})",
      "hand.json");
  REQUIRE(hand);
  REQUIRE(hand.value().size() == 1);
  CHECK(hand.value()[0].base_T_flange.translation() == Eigen::Vector3d(0.5, 0, 0.3));
  CHECK(hand.value()[0].camera_T_target * Eigen::Vector3d(1, 0, 0) == Eigen::Vector3d(0.1, 1, 1.2));
  const auto empty = io::parse_hand_eye_pairs_json(R"({"pairs": []})", "e.json");
  REQUIRE(empty);
  CHECK(empty.value().empty());
}

TEST_CASE("hand-eye pairs JSON rejects malformed input with one line naming file, pair, key") {
  const std::string I = "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]";
  const auto pair = [&](const std::string& a, const std::string& b) {
    return R"({"base_T_flange": )" + a + R"(, "camera_T_target": )" + b + "}";
  };
  const std::pair<std::string, std::string> bad[] = {
      {"", "bad.json: not JSON"},
      {"{", "bad.json: not JSON"},
      {"[]", "bad.json: no \"pairs\" key"},
      {R"({"pairs": 3})", "bad.json: \"pairs\" must be a list"},
      {R"({"pairs": [3]})", "bad.json: pairs[0]: must be an object"},
      {R"({"pairs": [)" + pair(I, I) + R"(, {"base_T_flange": )" + I + "}]}",
       "bad.json: pairs[1]: no \"camera_T_target\" key"},
      {R"({"pairs": [)" + pair(I, "[[1,0,0,0],[0,1,0,0],[0,0,1,0]]") + "]}",
       "bad.json: pairs[0]: \"camera_T_target\" must be a list of 4 rows"},
      {R"({"pairs": [)" + pair("[[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]", I) + "]}",
       "bad.json: pairs[0]: \"base_T_flange\" rotation block is not a rotation"},
      {R"({"pairs": [)" + pair(I, "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]") + "]}",
       "bad.json: pairs[0]: \"camera_T_target\" last row must be 0 0 0 1"},
      {R"({"pairs": [)" + pair(I, "[[1,0,0,\"a\"],[0,1,0,0],[0,0,1,0],[0,0,0,1]]") + "]}",
       "bad.json: pairs[0]: \"camera_T_target\"[0][3] is not a finite number"},
      {R"({"pairs": [)" + pair("[[1,0,0,1e999],[0,1,0,0],[0,0,1,0],[0,0,0,1]]", I) + "]}",
       "bad.json: not JSON"},
  };
  for (const auto& [text, expected] : bad) {
    const auto r = io::parse_hand_eye_pairs_json(text, "bad.json");
    INFO(text);
    REQUIRE_FALSE(r);
    CHECK(r.error().rfind(expected, 0) == 0);
    CHECK(r.error().find('\n') == std::string::npos);
  }
  const auto missing = io::read_hand_eye_pairs_json("/nonexistent/pairs.json");
  REQUIRE_FALSE(missing);
  CHECK(missing.error().find("/nonexistent/pairs.json") != std::string::npos);
}

TEST_CASE("the calibration JSON is what the pose reader takes, plus the residuals") {
  std::mt19937_64 rng(4);
  for (const auto setup : {HandEyeSetup::eye_to_hand, HandEyeSetup::eye_in_hand}) {
    const auto scene = scrubplan::test::opencv_protocol_scene(rng, 10, setup, true);
    for (const auto method : {HandEyeMethod::park_martin, HandEyeMethod::tsai_lenz,
                              HandEyeMethod::daniilidis, HandEyeMethod::refined}) {
      const auto r = scrubplan::calibrate_hand_eye<double>(scene.pairs, setup, method);
      REQUIRE(r.ok());
      const std::string text = io::format_hand_eye_result_json(r);
      const auto X = io::parse_pose_json(text, "out.json", io::hand_eye_camera_key(setup));
      const auto Y = io::parse_pose_json(text, "out.json", io::hand_eye_target_key(setup));
      REQUIRE(X);
      REQUIRE(Y);
      // Written to round-trip; the reader's re-orthonormalization moves entries by a few ε.
      CHECK((X.value().matrix() - r.camera_link_T_camera.matrix()).cwiseAbs().maxCoeff() < 1e-14);
      CHECK((Y.value().matrix() - r.target_link_T_target.matrix()).cwiseAbs().maxCoeff() < 1e-14);
      const auto j = nlohmann::json::parse(text);
      CHECK(j["setup"] == to_string(setup));
      CHECK(j["method"] == to_string(method));
      CHECK(j["pairs"] == 10);
      CHECK(j["motions"] == 45);
      CHECK(j["residuals"]["rotation_rms_rad"].get<double>() == r.residuals.rotation_rms);
      CHECK(j["residuals"]["translation_max_m"].get<double>() == r.residuals.translation_max);
      REQUIRE(j["residuals"]["per_pair"].size() == 10);
      CHECK(j["residuals"]["per_pair"][3]["translation_m"].get<double>() ==
            r.residuals.per_pair[3].translation);
      CHECK(j.contains("weights") == (method == HandEyeMethod::refined));
    }
  }
  // Through a file, with the key scrubplan-plan --base-T-camera reads.
  const auto scene =
      scrubplan::test::opencv_protocol_scene(rng, 10, HandEyeSetup::eye_to_hand, false);
  const auto r = scrubplan::calibrate_hand_eye<double>(scene.pairs, HandEyeSetup::eye_to_hand,
                                                       HandEyeMethod::refined);
  const std::string path = std::string(SCRUBPLAN_TEST_TMPDIR) + "/base_T_camera_io.json";
  REQUIRE(io::write_hand_eye_result_json(path, r));
  const auto T = io::read_pose_json(path, "base_T_camera");
  REQUIRE(T);
  CHECK((T.value().matrix() - scene.X.matrix()).cwiseAbs().maxCoeff() < 1e-9);
  // A degenerate result has no calibration to write.
  const auto degenerate = scrubplan::calibrate_hand_eye<double>(
      {scene.pairs[0], scene.pairs[1]}, HandEyeSetup::eye_to_hand, HandEyeMethod::park_martin);
  REQUIRE_FALSE(degenerate.ok());
  CHECK_THROWS_AS(io::format_hand_eye_result_json(degenerate), scrubplan::Error);
}
