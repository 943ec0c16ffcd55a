// scrubplan-handeye — hand-eye calibration from pose pairs (paper §3.1; docs/HAND_EYE.md).
//
// pairs.json in ({"pairs": [{"base_T_flange": M, "camera_T_target": M}, ...]}, metres), the
// calibration out: base_T_camera (eye-to-hand, the default) or flange_T_camera (eye-in-hand)
// with the nuisance transform and the residuals, as the JSON that scrubplan-plan --base-T-camera
// reads. Exit codes: 0 ok, 2 bad input or arguments (one line on stderr), 3 the pairs cannot
// determine the calibration (degenerate or inconsistent set, refinement not converged; one
// line, nothing written), 1 internal; out of memory is exit 2 with one line.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <map>
#include <new>
#include <string>

#include "plan_cli.hpp"  // positive()
#include "scrubplan/frames/hand_eye.hpp"
#include "scrubplan/io/hand_eye_json.hpp"

namespace {

using scrubplan::app::positive;

struct BadInput {
  std::string message;
};

int fail(int code, const std::string& message) {
  std::fprintf(stderr, "scrubplan-handeye: error: %s\n", message.c_str());
  return code;
}

int run(int argc, char** argv) {
  CLI::App app{
      "scrubplan-handeye: hand-eye calibration AX = XB from robot/camera pose pairs.\n"
      "Units: metres, radians. Input {\"pairs\": [{\"base_T_flange\": M, \"camera_T_target\": M}, "
      "...]}\nwith M a 4x4 rigid transform as four rows. Output: {\"base_T_camera\": M, "
      "\"flange_T_target\": M, \"residuals\": {...}} (eye-to-hand) or flange_T_camera and "
      "base_T_target (eye-in-hand)."};
  std::string in_path, out_path;
  scrubplan::HandEyeSetup setup = scrubplan::HandEyeSetup::eye_to_hand;
  scrubplan::HandEyeMethod method = scrubplan::HandEyeMethod::refined;
  scrubplan::HandEyeOptions<double> o;
  const std::map<std::string, scrubplan::HandEyeSetup> setups = {
      {"eye-to-hand", scrubplan::HandEyeSetup::eye_to_hand},
      {"eye-in-hand", scrubplan::HandEyeSetup::eye_in_hand}};
  const std::map<std::string, scrubplan::HandEyeMethod> methods = {
      {"park", scrubplan::HandEyeMethod::park_martin},
      {"tsai", scrubplan::HandEyeMethod::tsai_lenz},
      {"daniilidis", scrubplan::HandEyeMethod::daniilidis},
      {"refine", scrubplan::HandEyeMethod::refined}};
  const std::map<std::string, scrubplan::HandEyeMethod> seeds = {
      {"park", scrubplan::HandEyeMethod::park_martin},
      {"tsai", scrubplan::HandEyeMethod::tsai_lenz},
      {"daniilidis", scrubplan::HandEyeMethod::daniilidis}};
  app.add_option("--in", in_path, "pairs.json: robot flange poses and camera target poses, m")
      ->required();
  app.add_option("--setup", setup,
                 "eye-to-hand (camera fixed at the base, target on the flange) or eye-in-hand")
      ->transform(CLI::CheckedTransformer(setups, CLI::ignore_case))
      ->default_str("eye-to-hand");
  app.add_option("--method", method,
                 "park (Park-Martin), tsai (Tsai-Lenz), daniilidis (dual quaternions) or refine "
                 "(nonlinear least squares on SE(3), seeded by --seed)")
      ->transform(CLI::CheckedTransformer(methods, CLI::ignore_case))
      ->default_str("refine");
  app.add_option("--seed", o.seed, "closed form seeding the refinement: park, tsai or daniilidis")
      ->transform(CLI::CheckedTransformer(seeds, CLI::ignore_case))
      ->default_str("park");
  app.add_option("--rotation-sigma", o.rotation_sigma,
                 "refinement: rotation residual scale, rad (default: estimated; (0, 10])")
      ->check(positive(10.0));
  app.add_option("--translation-sigma", o.translation_sigma,
                 "refinement: translation residual scale, m (default: estimated; (0, 100])")
      ->check(positive(100.0));
  app.add_option("--out", out_path, "calibration JSON (base_T_camera.json)")->required();
  app.footer(
      "Output: '-' is standard output (the summary then goes to stderr); a symbolic link is\n"
      "followed, a device or FIFO written in place, a file replaced whole or not at all.\n"
      "Exit codes: 0 ok, 2 bad input or arguments or out of memory (one line on stderr; an\n"
      "output not written is named), 3 degenerate or inconsistent pairs (nothing written),\n"
      "1 internal error.");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    return fail(2, e.what());
  }

  auto pairs = scrubplan::io::read_hand_eye_pairs_json(in_path);
  if (!pairs) throw BadInput{pairs.error()};
  const auto r = scrubplan::calibrate_hand_eye<double>(pairs.value(), setup, method, o);
  if (!r.ok()) {
    return fail(3, in_path + ": " + scrubplan::to_string(r.status) + ": " + r.message);
  }
  const auto written = scrubplan::io::write_hand_eye_result_json(out_path, r);
  if (!written) throw BadInput{written.error};
  if (out_path == "-") {
    std::fflush(stdout);
    ::dup2(STDERR_FILENO, STDOUT_FILENO);  // the summary after the data: to stderr
  }

  const char* x_key = scrubplan::io::hand_eye_camera_key(setup);
  std::printf("scrubplan-handeye: %zu pairs (%zu motions), %s, %s%s\n", pairs.value().size(),
              r.motions, scrubplan::to_string(setup), scrubplan::to_string(method),
              method == scrubplan::HandEyeMethod::refined
                  ? (std::string(" (seed ") + scrubplan::to_string(o.seed) + ", " +
                     std::to_string(r.iterations) + " iterations)")
                        .c_str()
                  : "");
  const Eigen::Matrix4d X = r.camera_link_T_camera.matrix();
  std::printf("  %s\n", x_key);
  for (int i = 0; i < 4; ++i) {
    std::printf("    [% .9f % .9f % .9f % .9f]\n", X(i, 0), X(i, 1), X(i, 2), X(i, 3));
  }
  const auto& res = r.residuals;
  std::printf(
      "  residuals         rotation rms %.4g mrad, max %.4g mrad | translation rms %.4g mm, "
      "max %.4g mm\n",
      res.rotation_rms * 1e3, res.rotation_max * 1e3, res.translation_rms * 1e3,
      res.translation_max * 1e3);
  if (method == scrubplan::HandEyeMethod::refined) {
    std::printf("  weights           sigma rotation %.4g mrad, translation %.4g mm\n",
                r.rotation_sigma * 1e3, r.translation_sigma * 1e3);
  }
  for (std::size_t i = 0; i < res.per_pair.size(); ++i) {
    std::printf("  pair %-4zu         rotation %.4g mrad, translation %.4g mm\n", i,
                res.per_pair[i].rotation * 1e3, res.per_pair[i].translation * 1e3);
  }
  std::printf("  wrote             %s\n", out_path.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const BadInput& e) {
    return fail(2, e.message);
  } catch (const scrubplan::Error& e) {
    return fail(2, e.what());
  } catch (const std::bad_alloc&) {
    return fail(2, "out of memory");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scrubplan-handeye: internal error: %s\n", e.what());
    return 1;
  }
}
