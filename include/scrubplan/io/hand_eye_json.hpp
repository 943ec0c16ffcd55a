// scrubplan/io/hand_eye_json.hpp — hand-eye pose pairs in, calibration out, as JSON (compiled:
// scrubplan::io).
//
// pairs.json: {"pairs": [{"base_T_flange": M, "camera_T_target": M}, ...]} with each M a 4×4
// rigid transform as four rows [[r00,r01,r02,tx],[r10,r11,r12,ty],[r20,r21,r22,tz],[0,0,0,1]],
// metres: the flange pose reported by the robot and the target pose seen by the camera at the
// same instant. Each M is checked as by parse_pose_json (4 × 4 finite numbers, last row 0 0 0 1,
// rotation orthonormal within kRigidTolerance and re-orthonormalized); other keys are ignored.
//
// The calibration (format_hand_eye_result_json), eye-to-hand:
//   {"base_T_camera": M, "flange_T_target": M, "setup": "eye-to-hand",
//    "method": "park|tsai|daniilidis|refine", "status": "ok", "pairs": n, "motions": m,
//    "iterations": k,
//    "residuals": {"rotation_rms_rad", "rotation_max_rad", "translation_rms_m",
//                  "translation_max_m", "per_pair": [{"rotation_rad", "translation_m"}, ...]},
//    "weights": {"rotation_sigma_rad", "translation_sigma_m"}}      (refine only)
// and eye-in-hand the same with "flange_T_camera" and "base_T_target",
// so that read_pose_json(path, "base_T_camera") — what scrubplan-plan --base-T-camera reads —
// takes the result as it is.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "scrubplan/frames/hand_eye.hpp"
#include "scrubplan/io/result.hpp"

namespace scrubplan::io {

/// Parses a pairs.json text (the fuzzer entry). `source` names it in errors, which also name the
/// pair index and key: "pairs.json: pairs[3]: \"camera_T_target\" row 3 must hold 4 numbers".
/// An empty list is accepted (the solver reports too few pairs).
Result<std::vector<HandEyePair<double>>> parse_hand_eye_pairs_json(std::string_view text,
                                                                   std::string_view source);

/// Reads a pairs.json file.
Result<std::vector<HandEyePair<double>>> read_hand_eye_pairs_json(const std::string& path);

/// The pairs.json text of `pairs`, doubles written to round-trip.
std::string format_hand_eye_pairs_json(const std::vector<HandEyePair<double>>& pairs);

/// Writes format_hand_eye_pairs_json to `path` (atomically: a temporary, then renamed).
Status write_hand_eye_pairs_json(const std::string& path,
                                 const std::vector<HandEyePair<double>>& pairs);

/// The JSON key of the calibration's X ("base_T_camera" or "flange_T_camera") and Y
/// ("flange_T_target" or "base_T_target") for a setup.
const char* hand_eye_camera_key(HandEyeSetup setup);
const char* hand_eye_target_key(HandEyeSetup setup);

/// The calibration JSON of `result` (see the header comment).
/// @throws Error if the result is not ok (a degenerate set has no calibration to write).
std::string format_hand_eye_result_json(const HandEyeResult<double>& result);

/// Writes format_hand_eye_result_json to `path`.
/// @throws Error if the result is not ok.
Status write_hand_eye_result_json(const std::string& path, const HandEyeResult<double>& result);

}  // namespace scrubplan::io
