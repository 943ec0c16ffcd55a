// Rigid transforms as JSON (see scrubplan/io/pose_json.hpp).
#include "scrubplan/io/pose_json.hpp"

#include "json_text.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <nlohmann/json.hpp>

#include "scrubplan/io/csv.hpp"

namespace scrubplan::io {

Result<Eigen::Isometry3d> parse_pose_json(std::string_view text, std::string_view source,
                                          std::string_view key) {
  using R = Result<Eigen::Isometry3d>;
  const std::string where = std::string(source) + ": ";
  auto parsed = internal::parse_json_text(text, where);
  if (!parsed) return R::failure(parsed.error());
  const nlohmann::json j = std::move(parsed).value();
  const std::string k(key);
  if (!j.is_object() || !j.contains(k)) return R::failure(where + "no \"" + k + "\" key");
  const auto& m = j[k];
  if (!m.is_array() || m.size() != 4) {
    return R::failure(where + "\"" + k + "\" must be a list of 4 rows");
  }
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r) {
    const auto& row = m[static_cast<std::size_t>(r)];
    if (!row.is_array() || row.size() != 4) {
      return R::failure(where + "\"" + k + "\" row " + std::to_string(r) + " must hold 4 numbers");
    }
    for (int c = 0; c < 4; ++c) {
      const auto& v = row[static_cast<std::size_t>(c)];
      if (!v.is_number() || !std::isfinite(v.get<double>())) {
        return R::failure(where + "\"" + k + "\"[" + std::to_string(r) + "][" + std::to_string(c) +
                          "] is not a finite number");
      }
      M(r, c) = v.get<double>();
    }
  }
  if (M(3, 0) != 0 || M(3, 1) != 0 || M(3, 2) != 0 || M(3, 3) != 1) {
    return R::failure(where + "\"" + k + "\" last row must be 0 0 0 1");
  }
  const Eigen::Matrix3d Rm = M.topLeftCorner<3, 3>();
  const double ortho = (Rm.transpose() * Rm - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (ortho > kRigidTolerance || Rm.determinant() < 0) {
    return R::failure(where + "\"" + k + "\" rotation block is not a rotation (RᵀR − I off by " +
                      std::to_string(ortho) + ", det " + std::to_string(Rm.determinant()) + ")");
  }
  // Nearest rotation: U Vᵀ of the SVD (det +1 here since det(R) > 0 and R is near-orthogonal).
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(Rm, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
  T.translation() = M.topRightCorner<3, 1>();
  return R::success(T);
}

Result<Eigen::Isometry3d> read_pose_json(const std::string& path, std::string_view key) {
  auto text = read_text_file(path);
  if (!text) return Result<Eigen::Isometry3d>::failure(text.error());
  return parse_pose_json(text.value(), path, key);
}

std::string format_pose_json(const Eigen::Isometry3d& T, std::string_view key) {
  nlohmann::json rows = nlohmann::json::array();
  const Eigen::Matrix4d M = T.matrix();
  for (int r = 0; r < 4; ++r) rows.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
  nlohmann::json j;
  j[std::string(key)] = rows;
  return j.dump(1) + "\n";
}

Status write_pose_json(const std::string& path, const Eigen::Isometry3d& T, std::string_view key) {
  return write_text_file(path, format_pose_json(T, key));
}

}  // namespace scrubplan::io
