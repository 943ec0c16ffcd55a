// The scrubplan-handeye app end to end: pairs generated from a known X (OpenCV's protocol),
// written with the io writer, calibrated by the app, the output read back with the pose reader
// that scrubplan-plan --base-T-camera uses, and compared with the truth and with the library.
// Also writes app_handeye/pairs.json for the command-line tests registered beside it.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <random>
#include <string>

#include "scrubplan/io/hand_eye_json.hpp"
#include "scrubplan/io/pose_json.hpp"
#include "support/hand_eye_data.hpp"

using scrubplan::HandEyeMethod;
using scrubplan::HandEyeSetup;
namespace io = scrubplan::io;

namespace {

const std::string kDir = SCRUBPLAN_APP_DIR;

int run_app(const std::string& args) {
  const std::string cmd = std::string("\"") + SCRUBPLAN_HANDEYE_APP + "\" " + args + " > \"" +
                          kDir + "/last_stdout.txt\" 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

TEST_CASE("scrubplan-handeye round trip: known X -> pairs.json -> app -> pose reader") {
  for (const auto setup : {HandEyeSetup::eye_to_hand, HandEyeSetup::eye_in_hand}) {
    const std::string name = setup == HandEyeSetup::eye_to_hand ? "eye-to-hand" : "eye-in-hand";
    std::mt19937_64 rng(77);
    const auto exact = scrubplan::test::opencv_protocol_scene(rng, 10, setup, false);
    const std::string pairs_path = kDir + "/pairs_" + name + ".json";
    REQUIRE(io::write_hand_eye_pairs_json(pairs_path, exact.pairs));
    if (setup == HandEyeSetup::eye_to_hand) {
      REQUIRE(io::write_hand_eye_pairs_json(kDir + "/pairs.json", exact.pairs));
    }
    for (const std::string method : {"park", "tsai", "daniilidis", "refine"}) {
      const std::string out = kDir + "/X_" + name + "_" + method + ".json";
      INFO(name << " " << method);
      REQUIRE(run_app("--in \"" + pairs_path + "\" --setup " + name + " --method " + method +
                      " --out \"" + out + "\"") == 0);
      const auto X = io::read_pose_json(out, io::hand_eye_camera_key(setup));
      const auto Y = io::read_pose_json(out, io::hand_eye_target_key(setup));
      REQUIRE(X);
      REQUIRE(Y);
      const auto ex = scrubplan::test::pose_error(X.value(), exact.X);
      const auto ey = scrubplan::test::pose_error(Y.value(), exact.Y);
      CHECK(ex.rotation <= 1e-9);
      CHECK(ex.translation <= 1e-9);
      CHECK(ey.rotation <= 1e-9);
      CHECK(ey.translation <= 1e-9);
    }
    // Noisy pairs: the app's answer is the library's, to the digits written.
    const auto noisy = scrubplan::test::opencv_protocol_scene(rng, 10, setup, true);
    const std::string noisy_path = kDir + "/pairs_noisy_" + name + ".json";
    REQUIRE(io::write_hand_eye_pairs_json(noisy_path, noisy.pairs));
    const std::string out = kDir + "/X_noisy_" + name + ".json";
    REQUIRE(run_app("--in \"" + noisy_path + "\" --setup " + name + " --out \"" + out + "\"") == 0);
    const auto X = io::read_pose_json(out, io::hand_eye_camera_key(setup));
    REQUIRE(X);
    const auto back = io::read_hand_eye_pairs_json(noisy_path);
    REQUIRE(back);
    const auto lib =
        scrubplan::calibrate_hand_eye<double>(back.value(), setup, HandEyeMethod::refined);
    REQUIRE(lib.ok());
    CHECK((X.value().matrix() - lib.camera_link_T_camera.matrix()).cwiseAbs().maxCoeff() < 1e-14);
    CHECK(scrubplan::test::pose_error(X.value(), noisy.X).rotation < 12e-3);
  }
}
