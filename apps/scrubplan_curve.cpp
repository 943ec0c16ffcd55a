// scrubplan-curve — one scan line in, constant arc-length samples out.
//
// Reads points (CSV, metres), fits the global cubic B-spline (paper eq. 1–4), samples it at
// constant step l (eq. 5–6 or the corrected stepper) and prints the summary. Exit codes: 0 ok,
// 2 bad input or arguments or out of memory (one line on stderr; an output that could not be
// written is named, the old file kept), 1 unexpected internal error.
#include <unistd.h>
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <map>
#include <new>
#include <string>

#include "plan_cli.hpp"  // bounded(), the step bounds
#include "scrubplan/io/csv.hpp"
#include "scrubplan/io/spline_json.hpp"
#include "scrubplan/scrubplan.hpp"

namespace {

using scrubplan::app::bounded;
using scrubplan::app::kMaxStep;
using scrubplan::app::kMinStep;
using scrubplan::app::short_number;

/// Most samples on the curve (checked from its arc length / step before sampling).
constexpr std::size_t kMaxCurveSamples = 2'000'000;

int bad_input(const std::string& message) {
  std::fprintf(stderr, "scrubplan-curve: error: %s\n", message.c_str());
  return 2;
}

int run(int argc, char** argv) {
  CLI::App app{
      "scrubplan-curve: fit a cubic B-spline through one scan line and sample it at constant "
      "arc length.\nUnits: metres for points, lengths and steps; the curve parameter u is "
      "dimensionless, on [0, 1]."};
  std::string in_path;
  std::string out_path;
  std::string json_path;
  double step = 0.002;
  double dup_tol = 1e-6;
  bool strict = false;
  scrubplan::Stepper stepper = scrubplan::Stepper::corrected;
  scrubplan::Parametrization param = scrubplan::Parametrization::chord_length;
  const std::map<std::string, scrubplan::Stepper> steppers{
      {"first-order", scrubplan::Stepper::first_order},
      {"second-order", scrubplan::Stepper::second_order},
      {"corrected", scrubplan::Stepper::corrected}};
  const std::map<std::string, scrubplan::Parametrization> params{
      {"chord", scrubplan::Parametrization::chord_length},
      {"centripetal", scrubplan::Parametrization::centripetal},
      {"uniform", scrubplan::Parametrization::uniform}};
  app.add_option("--in", in_path, "input points CSV: header x,y,z, one point per row, metres")
      ->required();
  app.add_option("--out", out_path,
                 "output samples CSV: s,u,x,y,z,tx,ty,tz (arc length m, parameter, point m, "
                 "unit tangent)")
      ->required();
  app.add_option("--step", step,
                 "sampling step l along the curve, metres (default 0.002; " +
                     short_number(kMinStep) + ".." + short_number(kMaxStep) + "; at most " +
                     std::to_string(kMaxCurveSamples) + " samples: length / step is checked first)")
      ->check(bounded(kMinStep, kMaxStep));
  app.add_option("--stepper", stepper,
                 "first-order (paper eq. 5-6), second-order, or corrected (chord = l to "
                 "round-off; default)")
      ->transform(CLI::CheckedTransformer(steppers, CLI::ignore_case));
  app.add_option("--param", param, "data-point parameters: chord (default), centripetal, uniform")
      ->transform(CLI::CheckedTransformer(params, CLI::ignore_case));
  app.add_option("--spline-json", json_path,
                 "also write the spline: degree, params, knots, control_points (metres)");
  app.add_option("--duplicate-tolerance", dup_tol,
                 "consecutive points closer than this (metres) are duplicates (default 1e-6; 0..1)")
      ->check(bounded(0.0, 1.0));
  app.add_flag("--strict", strict, "reject duplicate points instead of merging them");
  app.footer(
      "Outputs: '-' is standard output (the summary then goes to stderr); a symbolic link is\n"
      "followed, a device or FIFO written in place, a file replaced whole or not at all.\n"
      "Exit codes: 0 ok, 2 bad input or arguments or out of memory (one line on stderr; an\n"
      "output not written is named), 1 internal error.");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) {
      return app.exit(e);  // --help
    }
    return bad_input(e.what());
  }

  auto points = scrubplan::io::read_points_csv(in_path);
  if (!points) {
    return bad_input(points.error());
  }
  scrubplan::InterpolationOptions<double> options;
  options.parametrization = param;
  options.duplicate_tolerance = dup_tol;
  options.duplicates =
      strict ? scrubplan::DuplicatePolicy::reject : scrubplan::DuplicatePolicy::merge;
  const auto fit = scrubplan::interpolate(points.value(), options);
  if (!fit) {
    return bad_input(in_path + ": " + fit.message);
  }
  const auto& spline = *fit.spline;
  const double length = scrubplan::arc_length(spline);
  if (length / step > double(kMaxCurveSamples)) {
    return bad_input(in_path + ": --step " + short_number(step) + " m on the " +
                     short_number(length) + " m curve would take " + short_number(length / step) +
                     " samples (at most " + std::to_string(kMaxCurveSamples) + ")");
  }
  scrubplan::StepperOptions<double> sopt;
  sopt.method = stepper;
  sopt.max_samples = kMaxCurveSamples + 2;  // the arc length above, to quadrature tolerance
  const auto sampling = scrubplan::sample_arc_length(spline, step, sopt);
  if (!sampling.ok()) {
    return bad_input(in_path + ": " + sampling.message);
  }
  const auto error = scrubplan::interpolation_error(fit, sampling);

  if (auto st = scrubplan::io::write_samples_csv(out_path, sampling); !st) {
    return bad_input(st.error);
  }
  if (!json_path.empty()) {
    if (auto st = scrubplan::io::write_spline_json(json_path, spline, fit.params); !st) {
      return bad_input(st.error + " (" + out_path + " was written)");
    }
  }
  if (out_path == "-" || json_path == "-") {
    std::fflush(stdout);
    ::dup2(STDERR_FILENO, STDOUT_FILENO);  // the summary after the data: to stderr
  }

  std::printf("scrubplan-curve  %s\n", in_path.c_str());
  std::printf("  points            %lld read, %lld kept, %zu duplicate(s) merged\n",
              static_cast<long long>(points.value().cols()),
              static_cast<long long>(fit.points.cols()), fit.merged.size());
  std::printf("  spline            degree %d, %lld control points, %s parameters\n",
              spline.degree(), static_cast<long long>(spline.num_control_points()),
              scrubplan::to_string(param));
  std::printf("  length            %.6f m\n", length);
  std::printf("  samples           %zu at step %.4g mm (%s), final step %.4g mm\n",
              sampling.samples.size(), step * 1e3, scrubplan::to_string(stepper),
              sampling.final_step * 1e3);
  std::printf("  step fluctuation  max %.3g, mean %.3g  (|chord - l| / l)\n",
              sampling.max_fluctuation, sampling.mean_fluctuation);
  std::printf(
      "  max deviation     %.4g mm at the data points (sampled polyline), "
      "mean %.4g mm; spline residual %.3g m\n",
      error.max * 1e3, error.mean * 1e3, error.max_at_params);
  std::printf("  wrote             %s%s%s\n", out_path.c_str(), json_path.empty() ? "" : ", ",
              json_path.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const scrubplan::Error& e) {
    return bad_input(e.what());
  } catch (const std::bad_alloc&) {
    return bad_input("out of memory");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scrubplan-curve: internal error: %s\n", e.what());
    return 1;
  }
}
