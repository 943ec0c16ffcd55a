// Private helper of scrubplan::io: a JSON document from text, bounded and with the file's name.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "scrubplan/io/csv.hpp"
#include "scrubplan/io/result.hpp"

namespace scrubplan::io::internal {

// `where` is "source: "; the text must be at most kMaxTextFileBytes.
inline Result<nlohmann::json> parse_json_text(std::string_view text, const std::string& where) {
  using R = Result<nlohmann::json>;
  if (text.size() > kMaxTextFileBytes) return R::failure(where + "file too large");
  try {
    return R::success(nlohmann::json::parse(text.begin(), text.end()));
  } catch (const nlohmann::json::exception& e) {  // parse_error, out_of_range (1e999)
    return R::failure(where + "not JSON: " + e.what());
  }
}

}  // namespace scrubplan::io::internal
