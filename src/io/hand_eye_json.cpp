// Hand-eye pairs and calibrations as JSON (see scrubplan/io/hand_eye_json.hpp).
#include "scrubplan/io/hand_eye_json.hpp"

#include "json_text.hpp"

#include <nlohmann/json.hpp>
#include <utility>

#include "scrubplan/io/csv.hpp"
#include "scrubplan/io/pose_json.hpp"

namespace scrubplan::io {

namespace {

nlohmann::json rows(const Eigen::Isometry3d& T) {
  nlohmann::json m = nlohmann::json::array();
  const Eigen::Matrix4d M = T.matrix();
  for (int r = 0; r < 4; ++r) m.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
  return m;
}

}  // namespace

Result<std::vector<HandEyePair<double>>> parse_hand_eye_pairs_json(std::string_view text,
                                                                   std::string_view source) {
  using R = Result<std::vector<HandEyePair<double>>>;
  const std::string where = std::string(source) + ": ";
  auto parsed = internal::parse_json_text(text, where);
  if (!parsed) return R::failure(parsed.error());
  const nlohmann::json j = std::move(parsed).value();
  if (!j.is_object() || !j.contains("pairs")) return R::failure(where + "no \"pairs\" key");
  const auto& list = j["pairs"];
  if (!list.is_array()) return R::failure(where + "\"pairs\" must be a list");
  std::vector<HandEyePair<double>> pairs;
  pairs.reserve(list.size());
  for (std::size_t i = 0; i < list.size(); ++i) {
    const auto& item = list[i];
    const std::string at = std::string(source) + ": pairs[" + std::to_string(i) + "]";
    if (!item.is_object()) return R::failure(at + ": must be an object");
    HandEyePair<double> p;
    const std::pair<const char*, Eigen::Isometry3d*> fields[] = {
        {"base_T_flange", &p.base_T_flange}, {"camera_T_target", &p.camera_T_target}};
    for (const auto& [key, field] : fields) {
      if (!item.contains(key)) return R::failure(at + ": no \"" + key + "\" key");
      // One checker for every 4 × 4 pose in the project: parse_pose_json on {key: M}.
      nlohmann::json one;
      one[key] = item[key];
      auto T = parse_pose_json(one.dump(), at, key);
      if (!T) return R::failure(T.error());
      *field = T.value();
    }
    pairs.push_back(p);
  }
  return R::success(std::move(pairs));
}

Result<std::vector<HandEyePair<double>>> read_hand_eye_pairs_json(const std::string& path) {
  auto text = read_text_file(path);
  if (!text) return Result<std::vector<HandEyePair<double>>>::failure(text.error());
  return parse_hand_eye_pairs_json(text.value(), path);
}

std::string format_hand_eye_pairs_json(const std::vector<HandEyePair<double>>& pairs) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& p : pairs) {
    nlohmann::json item;
    item["base_T_flange"] = rows(p.base_T_flange);
    item["camera_T_target"] = rows(p.camera_T_target);
    list.push_back(item);
  }
  nlohmann::json j;
  j["pairs"] = list;
  return j.dump(1) + "\n";
}

Status write_hand_eye_pairs_json(const std::string& path,
                                 const std::vector<HandEyePair<double>>& pairs) {
  return write_text_file(path, format_hand_eye_pairs_json(pairs));
}

const char* hand_eye_camera_key(HandEyeSetup setup) {
  return setup == HandEyeSetup::eye_to_hand ? "base_T_camera" : "flange_T_camera";
}

const char* hand_eye_target_key(HandEyeSetup setup) {
  return setup == HandEyeSetup::eye_to_hand ? "flange_T_target" : "base_T_target";
}

std::string format_hand_eye_result_json(const HandEyeResult<double>& result) {
  detail::require(result.ok(), "format_hand_eye_result_json: the calibration is not ok (",
                  to_string(result.status), ": ", result.message, ")");
  nlohmann::json j;
  j[hand_eye_camera_key(result.setup)] = rows(result.camera_link_T_camera);
  j[hand_eye_target_key(result.setup)] = rows(result.target_link_T_target);
  j["setup"] = to_string(result.setup);
  j["method"] = to_string(result.method);
  j["status"] = to_string(result.status);
  j["pairs"] = result.residuals.per_pair.size();
  j["motions"] = result.motions;
  j["iterations"] = result.iterations;
  nlohmann::json res;
  res["rotation_rms_rad"] = result.residuals.rotation_rms;
  res["rotation_max_rad"] = result.residuals.rotation_max;
  res["translation_rms_m"] = result.residuals.translation_rms;
  res["translation_max_m"] = result.residuals.translation_max;
  nlohmann::json per = nlohmann::json::array();
  for (const auto& p : result.residuals.per_pair) {
    per.push_back({{"rotation_rad", p.rotation}, {"translation_m", p.translation}});
  }
  res["per_pair"] = per;
  j["residuals"] = res;
  if (result.method == HandEyeMethod::refined) {
    j["weights"] = {{"rotation_sigma_rad", result.rotation_sigma},
                    {"translation_sigma_m", result.translation_sigma}};
  }
  return j.dump(1) + "\n";
}

Status write_hand_eye_result_json(const std::string& path, const HandEyeResult<double>& result) {
  return write_text_file(path, format_hand_eye_result_json(result));
}

}  // namespace scrubplan::io
